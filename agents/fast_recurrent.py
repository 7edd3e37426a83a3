"""Recurrent PPO over the native vector env: ``python -m agents.fast_recurrent``.

    python -m agents.fast_recurrent --env-id graspgym/ThreeFingerBlind-v0 --seed 0 --out runs/fast/blind_lstm

The memory of sb3-contrib's ``RecurrentPPO`` (``MlpLstmPolicy``: an actor
LSTM and a critic LSTM on the normalized observation, MLP heads on their
hidden states) at the fast PPO's speed: the same vector env, rollouts,
normalization, evaluation, stopping rule, sidecar and checkpoints as
:mod:`agents.fast_ppo` (its :class:`~agents.fast_ppo.Args`, plus
``lstm_hidden``), written here because sb3-contrib's runs at about 120 env
steps/s on this env (1M steps: 2.4 h per seed) and the fast PPO acts on one
observation.

The cell (torch's ``nn.LSTM``, gates in its order ``i, f, g, o``)::

    z = W_ih x_t + b_ih + W_hh h + b_hh,   c <- s(f) c + s(i) tanh(g),   h <- s(o) tanh(c)

with ``(h, c)`` zeroed where an episode starts (``s`` the logistic function).
Rollouts run the cells in numpy, in this process; each rollout keeps the
states it started from, and the update runs both cells over the rollout's
``num_steps`` again, from those states and with the same resets, on
minibatches of whole sub-envs (``num_envs / num_minibatches`` sequences
each), then the PPO loss of :mod:`agents.fast_ppo` (advantages normalized
per minibatch, the ratios against the policy at the update's start). As the
fast PPO writes its MLPs' gradient by hand (:class:`~agents.fast_ppo.TwinMLP`),
this backend writes the cells' (:class:`TwinLSTM`: truncated
backpropagation through time), both nets batched as one. The safe policy
holds the actor LSTM and its head (the format's ``recurrent`` entry), which
:func:`agents.evaluate.vector_actor` steps: training evaluates the very
policy it writes. On CPU with one torch thread the same arguments give
the same learning curve.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import checkpoint
from . import fast_ppo as fp
from .safe_policy import normalize

__all__ = ["Args", "PRESETS", "RecurrentActorCritic", "train", "check_args", "main"]

PRESETS: dict[str, dict] = {}
"""Per env id, the :class:`Args` fields that differ from the defaults (none: the defaults
hold for every task, Uncertain included: its seeds 0-2 hold 0.99-1.00 on the env's reward)."""


@dataclass
class Args(fp.Args):
    lstm_hidden: int = 64
    """hidden units of the actor's LSTM and of the critic's"""
    net_arch: tuple[int, ...] = (64,)
    """hidden layers of the heads on the LSTMs"""
    num_minibatches: int = 2
    """minibatches of whole sub-envs' sequences (must divide num_envs; 2 of 32: the update's
    steps cost the same at 16 and 32 rows, so 4 of 16 take twice as long)"""
    out: str = "runs/fast_recurrent/policy"


def check_args(args: Args) -> Args:
    """:func:`agents.fast_ppo.check_args`, and this backend's own: ``ValueError`` naming the argument."""
    fp.check_args(args)
    if args.warm_start != "none":
        what = f"got {args.warm_start!r}"
        raise ValueError(f"warm_start must be 'none' for the recurrent backend (it clones no expert), {what}")
    if isinstance(args.lstm_hidden, bool) or not isinstance(args.lstm_hidden, int) or args.lstm_hidden < 1:
        raise ValueError(f"lstm_hidden must be a whole number >= 1, got {args.lstm_hidden!r}")
    if args.num_envs % args.num_minibatches:
        n, m = args.num_envs, args.num_minibatches
        raise ValueError(f"num_minibatches must divide num_envs = {n} (whole sequences), got {m}")
    if args.frame_stack != 1:
        raise ValueError(
            f"frame_stack must be 1 for the recurrent backend (its LSTM remembers), got {args.frame_stack}"
        )
    if args.workers != 1 or args.overlap:
        raise ValueError(
            "the recurrent backend collects in this process: workers must be 1, without --overlap"
        )
    return args


class TwinLSTM:
    """The actor's and the critic's LSTM cells (module docstring) as one batched pair, as
    :class:`agents.fast_ppo.TwinMLP` batches their heads: ``W_ih`` (2, n_obs, 4H), ``W_hh``
    (2, H, 4H) and ``b`` (2, 1, 4H) (torch's ``b_ih + b_hh``), views of one flat float32
    ``theta`` and their gradients views of ``theta.grad``; initialized as two ``nn.LSTM``. The
    gradient is written by hand (:meth:`backward`, backpropagation through time): about ten
    times faster than autograd through ``nn.LSTM`` on these sizes."""

    def __init__(self, n_obs: int, hidden: int):
        import torch
        import torch.nn as nn

        shapes = [(2, n_obs, 4 * hidden), (2, hidden, 4 * hidden), (2, 1, 4 * hidden)]
        numel = [math.prod(s) for s in shapes]
        self.hidden, self.theta = hidden, torch.zeros(sum(numel))
        self.theta.grad = torch.zeros_like(self.theta)
        self.W_ih, self.W_hh, self.b = (t.view(s) for t, s in zip(self.theta.split(numel), shapes))
        self.grads = [t.view(s) for t, s in zip(self.theta.grad.split(numel), shapes)]
        with torch.no_grad():
            for k in range(2):
                cell = nn.LSTM(n_obs, hidden)
                self.W_ih[k], self.W_hh[k] = cell.weight_ih_l0.T, cell.weight_hh_l0.T
                self.b[k, 0] = cell.bias_ih_l0 + cell.bias_hh_l0

    def forward(self, x, starts, h, c) -> tuple:
        """Both cells over ``x`` (T, B, n_obs) from ``(h, c)`` (2, B, H), the states zeroed
        before the steps where ``starts`` (T, B) is 1: the hidden states (2, T, B, H) and
        what :meth:`backward` needs (the gates ``s(i), s(f), tanh(g), s(o)``, ``tanh(c)``,
        the states each step starts from; time first, so that each step's are contiguous)."""
        import torch

        T, B = starts.shape
        H = self.hidden
        zx = torch.matmul(x.unsqueeze(1), self.W_ih).add_(self.b)  # (T, 2, B, 4H)
        keep = (1.0 - starts).view(T, 1, B, 1)
        out, h_in, c_in, tanh_c = (x.new_empty(T, 2, B, H) for _ in range(4))
        gates = x.new_empty(T, 2, B, 4 * H)
        for t in range(T):
            hp, cp = torch.mul(h, keep[t], out=h_in[t]), torch.mul(c, keep[t], out=c_in[t])
            a = torch.baddbmm(zx[t], hp, self.W_hh, out=gates[t])
            g = torch.tanh(a[..., 2 * H : 3 * H])
            a.sigmoid_()[..., 2 * H : 3 * H] = g
            c = torch.addcmul(a[..., :H] * g, cp, a[..., H : 2 * H])
            h = torch.mul(a[..., 3 * H :], torch.tanh(c, out=tanh_c[t]), out=out[t])
        return out.transpose(0, 1), (x, keep, h_in, c_in, gates, tanh_c)

    def backward(self, cache: tuple, grad_h) -> None:
        """``theta.grad`` from ``grad_h = dL/dh_t`` (2, T, B, H) (:meth:`forward`'s ``cache``),
        backwards in time: ``dc = (dh o (1 - tanh^2 c) + dc_{t+1}``, the gates'
        ``dz = (dc g i (1 - i), dc c_{t-1} f (1 - f), dc i (1 - g^2), dh tanh(c) o (1 - o))``,
        then ``dh_{t-1} = dz W_hh^T`` and ``dc_{t-1} = dc f``, zeroed where the step started an
        episode; ``dW_ih = x^T dz``, ``dW_hh = h_{t-1}^T dz``, ``db = sum dz``."""
        import torch

        x, keep, h_in, c_in, gates, tanh_c = cache
        T, _, B, H = h_in.shape
        dz_all, W_hh_T = torch.empty_like(gates), self.W_hh.transpose(1, 2)
        dh, dc = grad_h.new_zeros(2, B, H), grad_h.new_zeros(2, B, H)
        for t in reversed(range(T)):
            a, tc, dz = gates[t], tanh_c[t], dz_all[t]
            i, f, g, o = a[..., :H], a[..., H : 2 * H], a[..., 2 * H : 3 * H], a[..., 3 * H :]
            dh = dh.add_(grad_h[:, t])
            dc = torch.addcmul(dc, dh * o, tc.mul(tc).neg_().add_(1.0))
            sig = a.mul(a.neg().add_(1.0))  # s (1 - s) of every gate (g's slot unused)
            torch.mul(dc * g, sig[..., :H], out=dz[..., :H])
            torch.mul(dc * c_in[t], sig[..., H : 2 * H], out=dz[..., H : 2 * H])
            torch.mul(dc * i, g.mul(g).neg_().add_(1.0), out=dz[..., 2 * H : 3 * H])
            torch.mul(dh * tc, sig[..., 3 * H :], out=dz[..., 3 * H :])
            dh = torch.bmm(dz, W_hh_T).mul_(keep[t])
            dc = dc.mul_(f).mul_(keep[t])
        dz = dz_all.transpose(0, 1).reshape(2, T * B, 4 * H)
        torch.matmul(x.reshape(T * B, -1).T, dz, out=self.grads[0])
        torch.bmm(h_in.transpose(0, 1).reshape(2, T * B, H).transpose(1, 2), dz, out=self.grads[1])
        torch.sum(dz, 1, keepdim=True, out=self.grads[2])

    def state_dict(self, k: int) -> dict:
        """Cell ``k`` (0 the actor's) as ``nn.LSTM``'s state dict (``b`` as ``bias_ih``)."""
        return {
            "weight_ih_l0": self.W_ih[k].T.contiguous(),
            "weight_hh_l0": self.W_hh[k].T.contiguous(),
            "bias_ih_l0": self.b[k, 0].clone(),
            "bias_hh_l0": self.b.new_zeros(self.b.shape[2]),
        }


class RecurrentActorCritic:
    """The actor and critic LSTMs (:class:`TwinLSTM`) and the ``tanh`` MLP heads on their
    hidden states (:class:`agents.fast_ppo.TwinMLP`: initialized as SB3's, the actor's
    output bias ``action_init``, the state-independent ``log_std``)."""

    def __init__(self, n_obs: int, n_act: int, args: Args):
        self.lstm = TwinLSTM(n_obs, args.lstm_hidden)
        self.heads = fp.TwinMLP(args.lstm_hidden, n_act, args.net_arch, args.log_std_init, args.action_init)

    @property
    def thetas(self) -> tuple:
        return self.lstm.theta, self.heads.theta

    def numpy_cells(self) -> tuple:
        """``(W_ih, W_hh, b, head layers)`` of both nets (stacked: net 0 the actor) as numpy
        copies (:func:`_cells_numpy`, :func:`agents.fast_ppo._mlp_numpy`)."""
        lstm = self.lstm
        return (*(t.numpy().copy() for t in (lstm.W_ih, lstm.W_hh, lstm.b)), self.heads.numpy_layers())

    def policy(self, norm, low, high, n_obs: int, env_id: str, env_kwargs: dict) -> tuple[list, dict]:
        """The actor as :func:`agents.safe_policy.policy_parts`'s ``(layers, arguments)``."""
        lstm = {"hidden_size": self.lstm.hidden, "num_layers": 1, "weights": self.lstm.state_dict(0)}
        return self.heads.actor_layers(), dict(
            algo="recurrent_ppo", activation="tanh", squash=False, action_low=low, action_high=high,
            obs_shape=(n_obs,), env_id=env_id, env_kwargs=env_kwargs, obs_norm=norm.spec(),
            log_std=self.heads.log_std, lstm=lstm,
        )  # fmt: skip


def _sigmoid(z: np.ndarray) -> np.ndarray:
    return 0.5 * (np.tanh(0.5 * z) + 1.0)


def _cells_numpy(cells: tuple, x: np.ndarray, h: np.ndarray, c: np.ndarray) -> tuple:
    """One step of both LSTMs (module docstring) in numpy on ``x`` (N, n_obs) from ``(h, c)``
    (2, N, H): the new ``(h, c)``."""
    w_ih, w_hh, b = cells[:3]
    H = h.shape[2]
    z = x @ w_ih + h @ w_hh + b
    c = _sigmoid(z[..., H : 2 * H]) * c + _sigmoid(z[..., :H]) * np.tanh(z[..., 2 * H : 3 * H])
    return _sigmoid(z[..., 3 * H :]) * np.tanh(c), c


class Rollout:
    """``num_steps`` steps of every sub-env under the Gaussian policy on the actor's
    hidden state, the critic's values, GAE advantages and returns (as
    :class:`agents.fast_ppo.Rollout`), the episode starts and the cells' states the
    rollout began from."""

    def __init__(self, envs, model: RecurrentActorCritic, norm, args: Args, generator):
        self.envs, self.model, self.norm, self.args, self.generator = envs, model, norm, args, generator
        self.raw = None

    def start(self, seed: int) -> None:
        self.raw, _ = self.envs.reset(seed=seed)
        self.norm.update(self.raw)
        shape = (2, self.args.num_envs, self.args.lstm_hidden)
        self.h, self.c = np.zeros(shape, np.float32), np.zeros(shape, np.float32)
        self.first = np.ones(self.args.num_envs, bool)

    def collect(self) -> None:
        import torch

        args, env = self.args, self.envs
        T, N = args.num_steps, args.num_envs
        (n_act,) = env.single_action_space.shape
        low, high = env.single_action_space.low, env.single_action_space.high
        noise = torch.randn((T, N, n_act), generator=self.generator).numpy()
        cells = self.model.numpy_cells()
        log_std = self.model.heads.log_std.numpy().copy()
        std, const = np.exp(log_std), (log_std + 0.5 * math.log(2 * math.pi)).sum()
        stats, gamma, lam = self.norm.stats(), args.gamma, args.gae_lambda
        self.initial = torch.from_numpy(self.h.copy()), torch.from_numpy(self.c.copy())
        h, c, raw, first = self.h, self.c, self.raw, self.first
        obs, starts = np.zeros((T, N, raw.shape[1]), np.float32), np.zeros((T, N), np.float32)
        actions, logp = np.zeros((T, N, n_act), np.float32), np.zeros((T, N), np.float32)
        values, rewards = np.zeros((T + 1, N), np.float32), np.zeros((T, N), np.float32)
        alive, raws = np.zeros((T, N), np.float32), np.zeros((T, *raw.shape), raw.dtype)
        for t in range(T):
            keep = (~first)[:, None].astype(np.float32)
            x = normalize(raw, *stats)
            h, c = _cells_numpy(cells, x, h * keep, c * keep)
            mu, value = fp._mlp_numpy(cells[3], h)
            a = mu + noise[t] * std
            obs[t], starts[t], actions[t], values[t] = x, first, a, value[:, 0]
            logp[t] = -0.5 * (noise[t] ** 2).sum(-1) - const
            raw, reward, term, trunc, info = env.step(np.clip(a, low, high))
            rewards[t] = reward
            cut = trunc & ~term
            if cut.any():  # bootstrap the time limit from the final observation: one more step
                hf, _ = _cells_numpy(cells, normalize(info["final_obs"][cut], *stats), h[:, cut], c[:, cut])
                rewards[t, cut] += gamma * fp._mlp_numpy(cells[3], hf)[1, :, 0]
            first = term | trunc
            alive[t], raws[t] = ~first, raw
        keep = (~first)[:, None].astype(np.float32)
        last_h = _cells_numpy(cells, normalize(raw, *stats), h * keep, c * keep)[0]
        values[T] = fp._mlp_numpy(cells[3], last_h)[1, :, 0]
        advantages = fp.gae_advantages(rewards, values, alive, gamma, lam)
        self.h, self.c, self.raw, self.first = h, c, raw, first
        self.norm.update(raws.reshape(-1, raw.shape[1]))
        cat = {"obs": obs, "starts": starts, "actions": actions, "logp": logp}
        cat.update(advantages=advantages, returns=advantages + values[:T])
        for key, value in cat.items():
            setattr(self, key, torch.from_numpy(value))


def _update(model: RecurrentActorCritic, adams: tuple, rollout: Rollout, args: Args, generator, remaining):
    """``update_epochs`` passes of Adam on the PPO loss of :mod:`agents.fast_ppo`
    (:func:`agents.fast_ppo.ppo_gradient` on the heads, through the hidden states into
    :meth:`TwinLSTM.backward`) over minibatches of whole sequences, the ratios against the
    policy at the update's start, the gradient clipped to ``max_grad_norm`` over both nets;
    the last loss and the fraction of clipped ratios."""
    import torch

    N, M, T = args.num_envs, args.num_minibatches, args.num_steps
    lr, ent_coef, lstm, heads = (
        args.learning_rate * remaining,
        args.ent_coef * remaining,
        model.lstm,
        model.heads,
    )
    h0, c0 = rollout.initial

    def sequences(envs) -> tuple:
        x = rollout.obs[:, envs]
        hidden, cache = lstm.forward(x, rollout.starts[:, envs], h0[:, envs], c0[:, envs])
        rows = lambda v: v[:, envs].reshape(-1, *v.shape[2:])  # noqa: E731 - (T, b, ...) -> (T b, ...)
        return hidden.reshape(2, -1, lstm.hidden), cache, rows

    everything = sequences(slice(None))
    logp_prox = fp._log_prob(heads, everything[0], everything[2](rollout.actions))[0].view(T, N)
    weight = torch.exp(logp_prox - rollout.logp)  # decoupled PPO's weight (1 but for rounding here)
    clipped, total, loss = 0, 0, None
    for epoch in range(args.update_epochs):
        order = torch.randperm(N, generator=generator)
        for k, envs in enumerate(order.reshape(M, N // M)):
            features, cache, rows = sequences(envs)
            adv = rows(rollout.advantages)
            adv = (adv - adv.mean()) / (adv.std() + 1e-8) * rows(weight)
            minibatch = (features, rows(rollout.actions), rows(logp_prox), adv, rows(rollout.returns))
            last = epoch == args.update_epochs - 1 and k == M - 1
            ratio = torch.empty(len(adv))
            loss, grad_h = fp.ppo_gradient(
                heads, minibatch, args, ent_coef, ratio, loss=last, grad_input=True
            )
            lstm.backward(cache, grad_h.view(2, T, len(envs), lstm.hidden))
            norm = math.sqrt(sum(float(theta.grad.square().sum()) for theta in model.thetas))
            scale = args.max_grad_norm / (norm + 1e-6)
            for theta, adam in zip(model.thetas, adams):
                if scale < 1:
                    theta.grad.mul_(scale)
                adam.step(lr)
            clipped += int(((ratio - 1).abs() > args.clip_coef).sum())
            total += len(ratio)
    return {"loss": loss, "clip_fraction": clipped / total}


def _save_checkpoint(folder: Path, model: RecurrentActorCritic, adams: tuple, generator, state: dict) -> None:
    tensors = {"torch_generator": generator.get_state()}
    for name, theta, adam in zip(("lstm", "heads"), model.thetas, adams):
        tensors.update({name: theta, f"{name}.adam.m": adam.m, f"{name}.adam.v": adam.v})
    checkpoint.save(folder, tensors, {**state, "adam_step": adams[0].t})


@checkpoint.reading
def _resume(folder: Path, args: Args, model, adams: tuple, generator, keeper, norm, run: dict) -> float:
    """Load the checkpoint in ``folder`` into the run's state; the wall time it had taken."""
    tensors, state = checkpoint.load(folder)
    checkpoint.check_same_run(state["args"], fp._run_args(args), folder)
    for name, theta, adam in zip(("lstm", "heads"), model.thetas, adams):
        if name not in tensors or tensors[name].shape != theta.shape:
            raise ValueError(f"the checkpoint {folder} holds other networks: rerun with another --out")
        theta.copy_(tensors[name])
        adam.m.copy_(tensors[f"{name}.adam.m"]), adam.v.copy_(tensors[f"{name}.adam.v"])
        adam.t = state["adam_step"]
    return fp.restore_run(tensors, state, generator, keeper, norm, run)


def train(args: Args) -> dict:
    """Train (or resume) recurrent PPO by ``args``; write the policy and sidecar; return the sidecar."""
    import torch

    from .best import BestKeeper
    from .evaluate import vector_actor
    from .safe_policy import SafePolicy, policy_parts, policy_stem, write_policy, write_sidecar

    check_args(args)
    t_start = time.perf_counter()
    generator, envs, eval_env = fp.setup(args)
    (n_obs,), (n_act,) = envs.single_observation_space.shape, envs.single_action_space.shape
    low, high = envs.single_action_space.low, envs.single_action_space.high
    model = RecurrentActorCritic(n_obs, n_act, args)
    adams = tuple(fp.Adam(theta, eps=1e-5) for theta in model.thetas)
    norm = fp.RunningNorm(n_obs)
    rollout = Rollout(envs, model, norm, args, generator)
    stem, ckpt = policy_stem(args.out), checkpoint.checkpoint_dir(args.out)
    env_kwargs = {"objective": args.objective, **args.env_kwargs}
    stem.parent.mkdir(parents=True, exist_ok=True)
    log = fp._Scalars(args.tensorboard)
    offset = 0.0

    def wall() -> float:
        return offset + time.perf_counter() - t_start

    def actor() -> tuple[list, dict]:
        return model.policy(norm, low, high, n_obs, args.env_id, env_kwargs)

    def act_deterministic():
        """``act(obs)`` of the policy as written, from zero states (a fresh one per run of episodes)."""
        layers, spec = actor()
        return vector_actor(SafePolicy(*policy_parts(layers, **spec)))

    def save_best() -> None:
        layers, spec = actor()
        write_policy(
            stem, layers, **spec, meta={"algo": "recurrent_ppo", "backend": "fast", "env_id": args.env_id}
        )

    target = (args.target_success, args.target_ratio) if args.early_stop else None
    evaluation, close_evaluator = fp._evaluator(args, act_deterministic, eval_env, target)
    keeper = BestKeeper(evaluation, save_best, wall, target)
    run = fp.new_run(args)
    if checkpoint.exists(ckpt):
        offset = _resume(ckpt, args, model, adams, generator, keeper, norm, run)
    else:
        keeper.evaluate(0)
        run["stopped"] = keeper.done()

    def iteration(remaining: float) -> dict:
        if rollout.raw is None:  # new episodes: the run's first, or after a resume
            rollout.start(args.seed + 7919 * run["iteration"])
        t0 = time.perf_counter()
        rollout.collect()
        t1 = time.perf_counter()
        with torch.inference_mode():  # every gradient is written by hand
            stats = _update(model, adams, rollout, args, generator, remaining)
        run["elapsed"]["collect"] += t1 - t0
        run["elapsed"]["update"] += time.perf_counter() - t1
        return {**stats, "std": float(model.heads.log_std.exp().mean())}

    save = lambda state: _save_checkpoint(ckpt, model, adams, generator, state)  # noqa: E731
    fp.iterate(args, run, keeper, norm, log, iteration, save)
    envs.close(), eval_env.close(), log.close(), close_evaluator()
    meta = {**fp._sidecar(args, run, keeper, wall(), env_kwargs), "algo": "recurrent_ppo"}
    write_sidecar(stem, meta)
    return meta


def main(argv=None) -> int:
    return fp.cli("fast_recurrent", __doc__, Args, train, argv, presets=PRESETS)


if __name__ == "__main__":
    sys.exit(main())

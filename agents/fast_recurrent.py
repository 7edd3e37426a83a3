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
states it started from, and the update unrolls both cells over the
rollout's ``num_steps`` again, from those states and with the same resets
(truncated backpropagation through time), on minibatches of whole sub-envs
(``num_envs / num_minibatches`` sequences each), then the PPO loss of
:mod:`agents.fast_ppo` (advantages normalized per minibatch, the ratios
against the policy at the update's start) by autograd and Adam. The safe
policy holds the actor LSTM and its head (the format's ``recurrent`` entry),
which :func:`agents.evaluate.vector_actor` steps: training evaluates the
very policy it writes. On CPU with one torch thread the same arguments give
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

__all__ = ["Args", "RecurrentActorCritic", "train", "check_args", "main"]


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
    if isinstance(args.lstm_hidden, bool) or not isinstance(args.lstm_hidden, int) or args.lstm_hidden < 1:
        raise ValueError(f"lstm_hidden must be a whole number >= 1, got {args.lstm_hidden!r}")
    if args.num_envs % args.num_minibatches:
        n, m = args.num_envs, args.num_minibatches
        raise ValueError(f"num_minibatches must divide num_envs = {n} (whole sequences), got {m}")
    if args.workers != 1 or args.overlap:
        raise ValueError(
            "the recurrent backend collects in this process: workers must be 1, without --overlap"
        )
    return args


def _linear(n_in: int, n_out: int, gain: float):
    import torch.nn as nn

    layer = nn.Linear(n_in, n_out)
    nn.init.orthogonal_(layer.weight, gain)
    nn.init.zeros_(layer.bias)
    return layer


def _head(n_in: int, net_arch, n_out: int, out_gain: float):
    import torch.nn as nn

    sizes, modules = [n_in, *net_arch], []
    for a, b in zip(sizes[:-1], sizes[1:]):
        modules += [_linear(a, b, math.sqrt(2)), nn.Tanh()]
    return nn.Sequential(*modules, _linear(sizes[-1], n_out, out_gain))


def _module_base():
    import torch.nn as nn

    return nn.Module


class RecurrentActorCritic(_module_base()):
    """An actor LSTM and head (the mean action) and a critic LSTM and head (the
    value), each head ``tanh`` MLPs initialized as SB3's (orthogonal, gains
    ``sqrt(2)``, 0.01 on the actor's last layer and 1 on the critic's), the
    actor's output bias ``action_init``; and the state-independent ``log_std``."""

    def __init__(self, n_obs: int, n_act: int, args: Args):
        import torch
        import torch.nn as nn

        super().__init__()
        self.actor_lstm, self.critic_lstm = nn.LSTM(n_obs, args.lstm_hidden), nn.LSTM(n_obs, args.lstm_hidden)
        self.actor = _head(args.lstm_hidden, args.net_arch, n_act, 0.01)
        self.critic = _head(args.lstm_hidden, args.net_arch, 1, 1.0)
        with torch.no_grad():
            self.actor[-1].bias.fill_(float(args.action_init))
        self.log_std = nn.Parameter(torch.full((n_act,), float(args.log_std_init)))

    @staticmethod
    def unroll(lstm, x, starts, h, c, chunked: bool | None = None):
        """The hidden states (T, B, H) of ``lstm`` over ``x`` (T, B, n_obs) from
        ``(h, c)`` (B, H), zeroed before the steps where ``starts`` (T, B) is 1.
        ``chunked``: one ``nn.LSTM`` call per stretch of steps without a start
        (about 5 times faster than a step at a time where they are few); else
        torch's cell a step at a time (faster from about 16 stretches); None:
        whichever is faster."""
        import torch

        T, B = starts.shape
        times = np.flatnonzero(starts[1:].numpy().any(1)) + 1
        keep = (1.0 - starts).unsqueeze(-1)
        if chunked or (chunked is None and len(times) < 16):
            bounds, out, h, c = [0, *times.tolist(), T], [], h[None], c[None]
            for a, b in zip(bounds[:-1], bounds[1:]):
                y, (h, c) = lstm(x[a:b], (h * keep[a], c * keep[a]))
                out.append(y)
            return torch.cat(out)
        weights, out = (lstm.weight_ih_l0, lstm.weight_hh_l0, lstm.bias_ih_l0, lstm.bias_hh_l0), []
        for t in range(T):
            h, c = torch._VF.lstm_cell(x[t], (h * keep[t], c * keep[t]), *weights)
            out.append(h)
        return torch.stack(out)

    def numpy_cells(self) -> tuple:
        """``(actor, critic)``, each ``(W_ih^T, W_hh^T, b_ih + b_hh, head layers [(W^T, b)])``
        as float32 numpy copies (:func:`_cell_numpy`, :func:`_head_numpy`)."""

        def parts(lstm, head):
            w = lambda t: t.detach().numpy().copy()  # noqa: E731
            layers = [(w(m.weight).T.copy(), w(m.bias)) for m in head if hasattr(m, "weight")]
            return (
                w(lstm.weight_ih_l0).T.copy(),
                w(lstm.weight_hh_l0).T.copy(),
                w(lstm.bias_ih_l0 + lstm.bias_hh_l0),
                layers,
            )

        return parts(self.actor_lstm, self.actor), parts(self.critic_lstm, self.critic)

    def policy(self, norm, low, high, n_obs: int, env_id: str, env_kwargs: dict) -> tuple[list, dict]:
        """The actor as :func:`agents.safe_policy.policy_parts`'s ``(layers, arguments)``."""
        layers = [(m.weight, m.bias) for m in self.actor if hasattr(m, "weight")]
        lstm = {
            "hidden_size": self.actor_lstm.hidden_size,
            "num_layers": 1,
            "weights": self.actor_lstm.state_dict(),
        }
        stats = {"mean": norm.mean, "var": norm.var, "epsilon": norm.epsilon, "clip": norm.clip}
        return layers, dict(
            algo="recurrent_ppo", activation="tanh", squash=False, action_low=low, action_high=high,
            obs_shape=(n_obs,), env_id=env_id, env_kwargs=env_kwargs, obs_norm=stats,
            log_std=self.log_std.detach(), lstm=lstm,
        )  # fmt: skip


def _sigmoid(z: np.ndarray) -> np.ndarray:
    return 0.5 * (np.tanh(0.5 * z) + 1.0)


def _cell_numpy(cell: tuple, x: np.ndarray, h: np.ndarray, c: np.ndarray) -> tuple:
    """One step of the LSTM (module docstring) in numpy: the new ``(h, c)``."""
    w_ih, w_hh, b = cell[:3]
    H = h.shape[1]
    z = x @ w_ih + h @ w_hh + b
    c = _sigmoid(z[:, H : 2 * H]) * c + _sigmoid(z[:, :H]) * np.tanh(z[:, 2 * H : 3 * H])
    return _sigmoid(z[:, 3 * H :]) * np.tanh(c), c


def _head_numpy(cell: tuple, h: np.ndarray) -> np.ndarray:
    layers = cell[3]
    for i, (w, b) in enumerate(layers):
        h = h @ w + b
        h = np.tanh(h) if i < len(layers) - 1 else h
    return h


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
        N, H = self.args.num_envs, self.args.lstm_hidden
        self.state = [np.zeros((N, H), np.float32) for _ in range(4)]  # actor (h, c), critic (h, c)
        self.first = np.ones(N, bool)

    def collect(self) -> None:
        import torch

        args, env = self.args, self.envs
        T, N = args.num_steps, args.num_envs
        (n_act,) = env.single_action_space.shape
        low, high = env.single_action_space.low, env.single_action_space.high
        noise = torch.randn((T, N, n_act), generator=self.generator).numpy()
        actor, critic = self.model.numpy_cells()
        log_std = self.model.log_std.detach().numpy().copy()
        std, const = np.exp(log_std), (log_std + 0.5 * math.log(2 * math.pi)).sum()
        stats, gamma, lam = self.norm.stats(), args.gamma, args.gae_lambda
        self.initial = [torch.from_numpy(s.copy()) for s in self.state]
        ha, ca, hc, cc = self.state
        raw, first = self.raw, self.first
        obs, starts = np.zeros((T, N, raw.shape[1]), np.float32), np.zeros((T, N), np.float32)
        actions, logp = np.zeros((T, N, n_act), np.float32), np.zeros((T, N), np.float32)
        values, rewards = np.zeros((T + 1, N), np.float32), np.zeros((T, N), np.float32)
        alive, raws = np.zeros((T, N), np.float32), np.zeros((T, *raw.shape), raw.dtype)
        for t in range(T):
            keep = (~first)[:, None].astype(np.float32)
            x = normalize(raw, *stats)
            ha, ca = _cell_numpy(actor, x, ha * keep, ca * keep)
            hc, cc = _cell_numpy(critic, x, hc * keep, cc * keep)
            a = _head_numpy(actor, ha) + noise[t] * std
            obs[t], starts[t], actions[t], values[t] = x, first, a, _head_numpy(critic, hc)[:, 0]
            logp[t] = -0.5 * (noise[t] ** 2).sum(-1) - const
            raw, reward, term, trunc, info = env.step(np.clip(a, low, high))
            rewards[t] = reward
            cut = trunc & ~term
            if cut.any():  # bootstrap the time limit from the final observation, one more critic step
                xf = normalize(info["final_obs"][cut], *stats)
                hf, _ = _cell_numpy(critic, xf, hc[cut], cc[cut])
                rewards[t, cut] += gamma * _head_numpy(critic, hf)[:, 0]
            first = term | trunc
            alive[t], raws[t] = ~first, raw
        keep = (~first)[:, None].astype(np.float32)
        values[T] = _head_numpy(critic, _cell_numpy(critic, normalize(raw, *stats), hc * keep, cc * keep)[0])[
            :, 0
        ]
        advantages, last = np.zeros((T, N), np.float32), np.zeros(N, np.float32)
        for t in reversed(range(T)):
            delta = rewards[t] + gamma * values[t + 1] * alive[t] - values[t]
            last = advantages[t] = delta + gamma * lam * alive[t] * last
        self.state, self.raw, self.first = [ha, ca, hc, cc], raw, first
        self.norm.update(raws.reshape(-1, raw.shape[1]))
        cat = {"obs": obs, "starts": starts, "actions": actions, "logp": logp}
        cat.update(advantages=advantages, returns=advantages + values[:T])
        for key, value in cat.items():
            setattr(self, key, torch.from_numpy(value))


def _evaluate_sequences(model: RecurrentActorCritic, rollout: Rollout, envs) -> tuple:
    """``(log pi(a), V, entropy)`` over the rollout's sequences of sub-envs ``envs``."""
    import torch

    x, starts = rollout.obs[:, envs], rollout.starts[:, envs]
    ha, ca, hc, cc = (s[envs] for s in rollout.initial)
    mu = model.actor(model.unroll(model.actor_lstm, x, starts, ha, ca))
    value = model.critic(model.unroll(model.critic_lstm, x, starts, hc, cc))[..., 0]
    log_std = model.log_std
    z = (rollout.actions[:, envs] - mu) * torch.exp(-log_std)
    logp = -0.5 * (z * z).sum(-1) - log_std.sum() - 0.5 * mu.shape[-1] * math.log(2 * math.pi)
    entropy = log_std.sum() + 0.5 * mu.shape[-1] * math.log(2 * math.pi * math.e)
    return logp, value, entropy


def _update(model, optimizer, rollout: Rollout, args: Args, generator, remaining: float) -> dict:
    """``update_epochs`` passes of Adam on the PPO loss of :mod:`agents.fast_ppo` over
    minibatches of whole sequences; the last loss and the fraction of clipped ratios."""
    import torch

    N, M = args.num_envs, args.num_minibatches
    lr, ent_coef = args.learning_rate * remaining, args.ent_coef * remaining
    for group in optimizer.param_groups:
        group["lr"] = lr
    with torch.no_grad():
        logp_prox = _evaluate_sequences(model, rollout, slice(None))[0]
    weight = torch.exp(logp_prox - rollout.logp)  # decoupled PPO's weight (1 but for rounding here)
    clipped, total = 0, 0
    for _ in range(args.update_epochs):
        order = torch.randperm(N, generator=generator)
        for envs in order.reshape(M, N // M):
            adv = rollout.advantages[:, envs]
            adv = (adv - adv.mean()) / (adv.std() + 1e-8) * weight[:, envs]
            logp, value, entropy = _evaluate_sequences(model, rollout, envs)
            ratio = torch.exp(logp - logp_prox[:, envs])
            surrogate = -torch.minimum(ratio * adv, ratio.clamp(1 - args.clip_coef, 1 + args.clip_coef) * adv)
            loss = surrogate.mean() + args.vf_coef * ((value - rollout.returns[:, envs]) ** 2).mean()
            loss = loss - ent_coef * entropy
            optimizer.zero_grad(set_to_none=False)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), args.max_grad_norm)
            optimizer.step()
            clipped += int(((ratio.detach() - 1).abs() > args.clip_coef).sum())
            total += ratio.numel()
    return {"loss": float(loss.detach()), "clip_fraction": clipped / total}


def _save_checkpoint(folder: Path, model, optimizer, generator, state: dict) -> None:
    tensors, rest = checkpoint.optimizer_tensors("adam", optimizer)
    tensors.update({f"model.{k}": v for k, v in model.state_dict().items()})
    tensors["torch_generator"] = generator.get_state()
    checkpoint.save(folder, tensors, {**state, "adam": rest})


def _resume(folder: Path, args: Args, model, optimizer, generator, keeper, norm, run: dict) -> float:
    tensors, state = checkpoint.load(folder)
    checkpoint.check_same_run(state["args"], fp._run_args(args), folder)
    weights = {k[len("model.") :]: v for k, v in tensors.items() if k.startswith("model.")}
    try:
        model.load_state_dict(weights)
    except RuntimeError:
        raise ValueError(f"the checkpoint {folder} holds other networks: rerun with another --out") from None
    checkpoint.load_optimizer("adam", optimizer, tensors, state["adam"])
    generator.set_state(tensors["torch_generator"])
    keeper.load(state["keeper"])
    norm.load(state["norm"])
    run.update({k: state[k] for k in run if k != "resumed_from"}, resumed_from=state["step"])
    return state["wall_time_s"]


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
    optimizer = torch.optim.Adam(model.parameters(), lr=args.learning_rate, eps=1e-5)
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

    def act_deterministic(obs: np.ndarray) -> np.ndarray:
        """The policy's actions, from zero states on an evaluation's first step: the stages of an
        evaluation (:func:`agents.fast_ppo._evaluator`) each run once, on envs of different sizes."""
        if len(obs) != act_deterministic.rows:
            act_deterministic.act, act_deterministic.rows = vector_actor(act_deterministic.policy), len(obs)
        return act_deterministic.act(obs)

    def save_best() -> None:
        layers, spec = actor()
        write_policy(
            stem, layers, **spec, meta={"algo": "recurrent_ppo", "backend": "fast", "env_id": args.env_id}
        )

    target = (args.target_success, args.target_ratio) if args.early_stop else None
    evaluation, close_evaluator = fp._evaluator(args, act_deterministic, eval_env, target)

    def evaluate() -> dict:  # the policy as written
        layers, spec = actor()
        act_deterministic.policy, act_deterministic.rows = SafePolicy(*policy_parts(layers, **spec)), None
        return evaluation()

    keeper = BestKeeper(evaluate, save_best, wall, target)
    run = fp.new_run(args)
    if (ckpt / "state.json").is_file():
        offset = _resume(ckpt, args, model, optimizer, generator, keeper, norm, run)
    else:
        keeper.evaluate(0)
        run["stopped"] = keeper.done()

    def iteration(remaining: float) -> dict:
        if rollout.raw is None:  # new episodes: the run's first, or after a resume
            rollout.start(args.seed + 7919 * run["iteration"])
        t0 = time.perf_counter()
        rollout.collect()
        t1 = time.perf_counter()
        stats = _update(model, optimizer, rollout, args, generator, remaining)
        run["elapsed"]["collect"] += t1 - t0
        run["elapsed"]["update"] += time.perf_counter() - t1
        return {**stats, "std": float(model.log_std.detach().exp().mean())}

    save = lambda state: _save_checkpoint(ckpt, model, optimizer, generator, state)  # noqa: E731
    fp.iterate(args, run, keeper, norm, log, iteration, save)
    envs.close(), eval_env.close(), log.close(), close_evaluator()
    meta = {**fp._sidecar(args, run, keeper, wall(), env_kwargs), "algo": "recurrent_ppo"}
    write_sidecar(stem, meta)
    return meta


def main(argv=None) -> int:
    return fp.cli("fast_recurrent", __doc__, Args, train, argv)


if __name__ == "__main__":
    sys.exit(main())

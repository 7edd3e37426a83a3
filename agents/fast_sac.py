"""SAC and TD3 in one file over the native vector env: ``python -m agents.fast_sac``.

    python -m agents.fast_sac --algo sac --seed 0 --out runs/fast/sac
    python -m agents.fast_sac --algo td3 --env-id graspgym/ThreeFingerDelay-v0 --out runs/fast/td3_delay

Off-policy learning from scratch with stable-baselines3's ``SAC`` and ``TD3``
losses and defaults (where not said here), stepping
:class:`graspgym.envs.vector_env.GraspVectorEnv` directly: ``num_envs``
sub-envs (same-step autoreset) step together, their transitions go into a
replay buffer of preallocated tensors, and after every vector step
``gradient_steps`` gradient steps follow on minibatches of ``batch_size``
(one gradient step per ``num_envs / gradient_steps`` env steps, 8 by
default). The buffer keeps raw observations; a minibatch is normalized by the
running statistics as they stand, ``x = clip((o - m) / sqrt(v + 1e-8), -10, 10)``
(SB3's ``VecNormalize`` under its replay buffer). The first
``learning_starts`` env steps act uniformly at random.

SAC: the actor is a ReLU MLP (``net_arch``) with a head of ``2 n_act`` outputs,
the mean ``mu`` and ``log sigma`` (clamped to [-20, 2]); it acts by
``a = tanh(mu + sigma eps)``, ``log pi(a) = sum(log N(eps) - log sigma) - sum log(1 - a^2 + 1e-6)``.
Per gradient step, on a minibatch ``(x, a, r, x', d)`` (``d``: terminated;
a truncated episode bootstraps), with ``alpha = exp(log alpha)`` and the
actor's ``a~, log pi(a~)`` on ``x``, every loss at the networks' values
before the step (the original SAC's simultaneous updates; SB3 steps the
critics before it takes the actor's loss), one backward pass and one Adam step:

* temperature: ``L_alpha = -log alpha (log pi(a~) + H_target)`` (``target_entropy``);
* critics: ``y = r + gamma (1 - d) (min_i Q'_i(x', a') - alpha log pi(a'))``,
  ``L_Q = 1/2 sum_i mean (Q_i(x, a) - y)^2``;
* actor: ``L_pi = mean(alpha log pi(a~) - min_i Q_i(x, a~))`` (the critics held fixed);
* targets: ``Q' <- (1 - tau) Q' + tau Q``.

TD3: a ReLU MLP actor ending in ``tanh``, exploring with ``N(0, action_noise^2)``
added (clipped to [-1, 1]); ``a' = clip(pi'(x') + clip(N(0, s^2), -c, c), -1, 1)``
(``target_policy_noise`` ``s``, ``target_noise_clip`` ``c``),
``y = r + gamma (1 - d) min_i Q'_i(x', a')``, ``L_Q = sum_i mean (Q_i - y)^2``;
every ``policy_delay`` gradient steps ``L_pi = -mean Q_1(x, pi(x))`` and
both targets move by ``tau``.

The two critics are one batched computation (:class:`TwinQ`: layer ``l`` of
both one ``(2, in, out)`` weight, a ``torch.baddbmm``), and one fused Adam
steps every network (TD3: the actor has its own, stepped every
``policy_delay``). Actions live in [-1, 1] and reach the env as
``low + (a + 1) (high - low) / 2``, which is how the safe format
(:mod:`agents.safe_policy`, ``squash`` true) maps the deterministic
``tanh(mu(x))`` (SAC) or ``tanh(pi(x))`` (TD3) a loaded policy acts by.

Why own code beside the libraries, measured side by side on ThreeFinger-v0
(seed 0, 30k env steps, 100 unseen episodes; load average 2.1-3.2 on the two
cores): SB3 ``SAC`` as RL Zoo runs it (4 envs, 2 gradient steps per 4 env
steps) makes 314 env steps/s; SB3 ``SAC`` on the native vector env with 64
sub-envs and 1 gradient step per 8 env steps 1090; this file at that setting
1790; sbx-rl's ``SAC`` (SB3's JAX port) 2300, its gradient step 2.8 ms
against this file's 3.6 ms and SB3's 6.6 ms (TD3: 2.1, 2.5, 3.7 ms; one
process, interleaved). sbx is the faster learner, by about 1.3x; this file is
kept because it needs nothing beyond torch (sbx brings JAX, jaxlib, flax,
optax and a TensorFlow Probability nightly), checkpoints its replay buffer
without pickles (:mod:`agents.checkpoint`), and makes the benchmark's 300k
env steps in 3 to 3.5 minutes here while it learns: 100 of 100 unseen
episodes held at objective ratio 1.41 (SB3 ``SAC`` as RL Zoo runs it: 24
minutes, 99 at 3.29; TD3 here: 100 at 2.34).

Evaluation, the best snapshot, the stop at a confirmed target and the sidecar
are :mod:`agents.fast_ppo`'s (``eval_freq``, ``eval_episodes``,
``screen_episodes``, ``confirm_episodes``, ``target_success``,
``target_ratio``; ``train_wall_time_s``, ``rl_env_steps_per_s``, ``curve``).
Every ``checkpoint_freq`` env steps the whole training state (networks,
Adam's moments, the temperature, the replay buffer, the statistics, the
generator) goes to ``P.checkpoint/``; the same command resumes from it with
new episodes (seeded ``seed + 7919 * vector steps``) and ends at the same
step count. A finished run's checkpoint (the budget spent or the target
reached) keeps no replay buffer: nothing learns from it again, and the
benchmark's 40 runs would otherwise leave 50 MB each. On CPU with one
torch thread the same arguments give the same learning curve.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from graspgym import checks

from . import checkpoint
from .fast_ppo import (
    RunArgs,
    RunningNorm,
    _evaluator,
    _run_args,
    _Scalars,
    _sidecar,
    check_run_values,
    checkpoint_state,
    milestones,
    restore_run,
    setup,
)

__all__ = ["Args", "ALGOS", "PRESETS", "train", "check_args", "main", "TwinQ", "sac_losses", "td3_losses"]

ALGOS = ("sac", "td3")
LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0
"""SB3's clamp of the SAC actor's ``log sigma``"""
PRESETS: dict[str, dict] = {}
"""Per env id, the :class:`Args` fields that differ from the defaults (none yet)."""


@dataclass
class Args(RunArgs):
    algo: str = "sac"
    """sac or td3"""
    total_timesteps: int = 300_000
    """env steps budget"""
    num_envs: int = 32
    """sub-envs of the vector env"""
    gradient_steps: int = 4
    """gradient steps after each vector step (num_envs env steps)"""
    workers: int = 1
    """processes stepping the envs: 1 this one, W >= 2 W worker processes"""
    learning_starts: int = 5_000
    """env steps of uniformly random actions before the first gradient step"""
    buffer_size: int = 300_000
    """transitions the replay buffer keeps (the oldest go first)"""
    batch_size: int = 256
    learning_rate: float = 1e-3
    """Adam's learning rate (actor, critics, temperature)"""
    gamma: float = 0.8
    """a short discount, as the PPO runs' (a drop ends the episode)"""
    tau: float = 0.02
    """the targets' Polyak step"""
    net_arch: tuple[int, ...] = (128, 128)
    """hidden ReLU layers of the actor and of each critic"""
    target_entropy: float = -6.0
    """SAC: the entropy the temperature steers to (below SB3's -n_act: a precise force command)"""
    ent_coef_init: float = 1.0
    """SAC: the temperature alpha at the start"""
    action_noise: float = 0.1
    """TD3: std of the exploration noise"""
    policy_delay: int = 2
    """TD3: critic steps per actor step"""
    target_policy_noise: float = 0.2
    target_noise_clip: float = 0.5
    out: str = "runs/fast_sac/policy"
    """the policy's stem (P.safetensors, P.json; P.checkpoint/)"""

    overlap = False  # not a field: agents.fast_ppo's env maker asks (no collection runs ahead here)


def check_args(args: Args) -> Args:
    """``ValueError`` naming the first argument out of range."""
    from graspgym.envs.shards import max_workers
    from graspgym.objectives import OBJECTIVES

    from .cli import check_counts, check_env_id

    if args.algo not in ALGOS:
        raise ValueError(f"unknown algo {args.algo!r} for the fast off-policy backend; choose from sac, td3")
    check_env_id(args.env_id)
    if args.objective not in OBJECTIVES:
        raise ValueError(f"unknown objective {args.objective!r}; choose from {', '.join(OBJECTIVES)}")
    check_counts(
        seed=(args.seed, 0),
        total_timesteps=(args.total_timesteps, 1),
        num_envs=(args.num_envs, 1),
        gradient_steps=(args.gradient_steps, 1),
        workers=(args.workers, 1),
        learning_starts=(args.learning_starts, 0),
        buffer_size=(args.buffer_size, 1),
        batch_size=(args.batch_size, 1),
        policy_delay=(args.policy_delay, 1),
        eval_freq=(args.eval_freq, 1),
        eval_episodes=(args.eval_episodes, 1),
        screen_episodes=(args.screen_episodes, 0),
        confirm_episodes=(args.confirm_episodes, 0),
        eval_seed=(args.eval_seed, 0),
        checkpoint_freq=(args.checkpoint_freq, 0),
        torch_threads=(args.torch_threads, 1),
    )
    if args.workers > min(max_workers(), args.num_envs):
        limit = min(max_workers(), args.num_envs)
        raise ValueError(f"workers must be at most min(cores, num_envs) = {limit}, got {args.workers}")
    first = max(args.learning_starts, args.num_envs)
    first = args.num_envs * math.ceil(first / args.num_envs)  # the first vector step with an update
    if args.total_timesteps < first:
        raise ValueError(
            f"total_timesteps must reach an evaluation of a trained policy: at least "
            f"max(learning_starts, num_envs) = {first} env steps, got {args.total_timesteps}"
        )
    _check_values(args)
    return args


def _check_values(args: Args) -> None:
    """``ValueError`` for the first real-valued argument out of range."""
    if args.buffer_size < args.num_envs:
        raise ValueError(
            f"buffer_size must hold one vector step (num_envs = {args.num_envs}), got {args.buffer_size}"
        )
    for name in ("learning_rate", "ent_coef_init"):
        checks.finite(name, getattr(args, name), positive=True)
    checks.interval("gamma", args.gamma, 0.0, 1.0)
    checks.interval("tau", args.tau, 0.0, 1.0, open_lo=True)
    checks.finite("target_entropy", args.target_entropy)
    for name in ("action_noise", "target_policy_noise", "target_noise_clip"):
        checks.finite(name, getattr(args, name), minimum=0)
    check_run_values(args)
    if not args.net_arch or min(args.net_arch) < 1:
        raise ValueError(f"net_arch must be one or more layer widths >= 1, got {args.net_arch}")


# -- the networks --------------------------------------------------------------------------
def _linear_init(weight, bias, fan_in: int, generator) -> None:
    """``nn.Linear``'s default initialization: ``U(-1/sqrt(fan_in), 1/sqrt(fan_in))`` for both."""
    bound = 1 / math.sqrt(fan_in)
    for t in (weight, bias):
        t.uniform_(-bound, bound, generator=generator)


class MLP:
    """A ReLU MLP of widths ``sizes`` as plain leaf tensors ``W_l`` (out, in) and ``b_l``
    (``nn.Linear``'s layout: the safe format's), applied as ``F.linear`` in order."""

    def __init__(self, sizes, generator):
        import torch

        self.weights, self.biases = [], []
        for a, b in zip(sizes[:-1], sizes[1:]):
            w, bias = torch.empty(b, a), torch.empty(b)
            _linear_init(w, bias, a, generator)
            self.weights.append(w.requires_grad_()), self.biases.append(bias.requires_grad_())

    def parameters(self) -> list:
        return [*self.weights, *self.biases]

    def __call__(self, x, params=None):
        import torch.nn.functional as F

        weights, biases = params or (self.weights, self.biases)
        for i, (w, b) in enumerate(zip(weights, biases)):
            x = F.linear(x, w, b)
            x = x.relu_() if i < len(weights) - 1 else x
        return x


class TwinQ:
    """Two critics ``Q_i(x, a)``, ReLU MLPs of widths ``[n_obs + n_act, *net_arch, 1]``, as one
    batched computation: layer ``l`` of both is one ``(2, in, out)`` weight and one ``(2, 1, out)``
    bias (``h_l = relu(h_{l-1} W_l + b_l)``, a ``torch.baddbmm``), each net initialized as
    ``nn.Linear``. :meth:`__call__` gives both values, shape ``(2, B)``."""

    def __init__(self, n_in: int, net_arch, generator):
        import torch

        sizes = [n_in, *net_arch, 1]
        self.weights, self.biases = [], []
        for a, b in zip(sizes[:-1], sizes[1:]):
            w, bias = torch.empty(2, a, b), torch.empty(2, 1, b)
            for i in range(2):
                _linear_init(w[i], bias[i], a, generator)
            self.weights.append(w.requires_grad_()), self.biases.append(bias.requires_grad_())

    def parameters(self) -> list:
        return [*self.weights, *self.biases]

    def __call__(self, x, a, params=None):
        import torch

        weights, biases = params or (self.weights, self.biases)
        h = torch.cat([x, a], 1).expand(2, -1, -1)
        for i, (w, b) in enumerate(zip(weights, biases)):
            h = torch.baddbmm(b, h, w)
            h = h.relu_() if i < len(weights) - 1 else h
        return h[..., 0]


def _copy(params: list) -> list:
    return [p.detach().clone() for p in params]


def _split(params: list) -> tuple[list, list]:
    half = len(params) // 2
    return params[:half], params[half:]


def squashed_sample(out, noise):
    """SAC's action from the actor's head ``out = [mu, log sigma]`` and ``noise ~ N(0, 1)``:
    ``(a, log pi(a))``, ``a = tanh(u)``, ``u = mu + sigma noise`` (module docstring)."""
    import torch

    n_act = noise.shape[1]
    mu, log_std = out[:, :n_act], out[:, n_act:].clamp(LOG_STD_MIN, LOG_STD_MAX)
    a = torch.tanh(mu + log_std.exp() * noise)
    gauss = -0.5 * noise.pow(2) - log_std - 0.5 * math.log(2 * math.pi)
    return a, gauss.sum(1) - torch.log(1 - a.pow(2) + 1e-6).sum(1)


def sac_losses(actor: MLP, critic: TwinQ, target: list, log_alpha, batch: tuple, noise, args: Args) -> tuple:
    """SAC's losses ``(L_alpha, L_Q, L_pi)`` on ``batch = (x, a, r, x', d)`` with ``noise =
    (eps, eps')`` (the actions' on ``x`` and on ``x'``), every network at its value now (module
    docstring): ``L_alpha`` reaches only ``log alpha``, ``L_Q`` only the critics and ``L_pi``
    only the actor, so their sum's gradient is the three gradients side by side."""
    import torch

    x, a, r, x2, d = batch
    a_pi, logp = squashed_sample(actor(x), noise[0])
    alpha = log_alpha.detach().exp()
    with torch.no_grad():
        a2, logp2 = squashed_sample(actor(x2), noise[1])
        q2 = critic(x2, a2, _split(target)).min(0).values - alpha * logp2
        y = r + args.gamma * (1 - d) * q2
    alpha_loss = -(log_alpha * (logp.detach() + args.target_entropy)).mean()
    critic_loss = 0.5 * (critic(x, a) - y).pow(2).mean(1).sum()
    detached = _split([p.detach() for p in critic.parameters()])
    actor_loss = (alpha * logp - critic(x, a_pi, detached).min(0).values).mean()
    return alpha_loss, critic_loss, actor_loss


def td3_losses(actor: MLP, critic: TwinQ, targets: tuple, batch: tuple, noise, args: Args, policy: bool):
    """TD3's ``(L_Q, L_pi)`` on ``batch = (x, a, r, x', d)``, ``targets = (actor', critics')``
    parameter lists, ``noise ~ N(0, 1)`` for the target policy's smoothing; ``L_pi`` (only
    the actor's) is None unless ``policy``."""
    import torch

    x, a, r, x2, d = batch
    with torch.no_grad():
        smooth = (noise * args.target_policy_noise).clamp(-args.target_noise_clip, args.target_noise_clip)
        a2 = (torch.tanh(actor(x2, _split(targets[0]))) + smooth).clamp(-1, 1)
        y = r + args.gamma * (1 - d) * critic(x2, a2, _split(targets[1])).min(0).values
    critic_loss = (critic(x, a) - y).pow(2).mean(1).sum()
    if not policy:
        return critic_loss, None
    detached = _split([p.detach() for p in critic.parameters()])
    return critic_loss, -critic(x, torch.tanh(actor(x)), detached)[0].mean()


class Learner:
    """The networks, the targets and the temperature of ``args.algo`` and their fused Adams,
    with :meth:`update` (one gradient step on a minibatch: every loss at once, one backward
    pass, as the original SAC's simultaneous updates) and :meth:`explore` (the behaviour
    policy's actions in [-1, 1])."""

    def __init__(self, n_obs: int, n_act: int, args: Args, generator):
        import torch

        self.args, self.generator, self.n_act, self.steps = args, generator, n_act, 0
        sac = args.algo == "sac"
        self.actor = MLP([n_obs, *args.net_arch, 2 * n_act if sac else n_act], generator)
        self.critic = TwinQ(n_obs + n_act, args.net_arch, generator)
        self.critic_target = _copy(self.critic.parameters())
        self.actor_target = None if sac else _copy(self.actor.parameters())
        self.log_alpha = torch.tensor([math.log(args.ent_coef_init)], requires_grad=True)
        adam = lambda ps: torch.optim.Adam(ps, lr=args.learning_rate, fused=True)  # noqa: E731
        if sac:  # one Adam: the three losses' gradients never overlap
            self.optimizers = {
                "all": adam([*self.actor.parameters(), *self.critic.parameters(), self.log_alpha])
            }
        else:  # the actor steps every policy_delay only
            self.optimizers = {
                "actor": adam(self.actor.parameters()),
                "critic": adam(self.critic.parameters()),
            }

    def update(self, batch: tuple) -> dict:
        """One gradient step on ``batch``; its losses (tensors)."""
        import torch

        B, g = batch[0].shape[0], self.generator
        self.steps += 1
        if self.args.algo == "sac":
            noise = torch.randn(2, B, self.n_act, generator=g)
            losses = sac_losses(
                self.actor, self.critic, self.critic_target, self.log_alpha, batch, noise, self.args
            )
            names, stepping = ("alpha_loss", "critic_loss", "actor_loss"), ["all"]
        else:
            noise = torch.randn(B, self.n_act, generator=g)
            policy = self.steps % self.args.policy_delay == 0
            targets = (self.actor_target, self.critic_target)
            losses = td3_losses(self.actor, self.critic, targets, batch, noise, self.args, policy)
            names, stepping = ("critic_loss", "actor_loss"), ["critic", "actor"] if policy else ["critic"]
            losses = tuple(v for v in losses if v is not None)
        for name in stepping:
            self.optimizers[name].zero_grad(set_to_none=True)
        sum(losses).backward()
        for name in stepping:
            self.optimizers[name].step()
        if len(stepping) > 1 or self.args.algo == "sac":
            self._polyak(self.critic_target, self.critic.parameters())
            if self.actor_target is not None:
                self._polyak(self.actor_target, self.actor.parameters())
        return dict(zip(names, (v.detach() for v in losses)))

    def learn(self, replay: Replay, stats: tuple, steps: int) -> dict:
        """``steps`` gradient steps on minibatches of ``replay`` normalized by ``stats``;
        the last one's losses."""
        for _ in range(steps):
            losses = self.update(replay.sample(self.args.batch_size, stats, self.generator))
        return losses

    def _polyak(self, target: list, params: list) -> None:
        import torch

        with torch.no_grad():
            torch._foreach_lerp_(target, [p.detach() for p in params], self.args.tau)

    def explore(self, x):
        """Behaviour actions in [-1, 1] for the normalized observations ``x`` (a tensor)."""
        import torch

        with torch.no_grad():
            out = self.actor(x)
            noise = torch.randn(x.shape[0], self.n_act, generator=self.generator)
            if self.args.algo == "sac":
                return squashed_sample(out, noise)[0]
            return (torch.tanh(out) + self.args.action_noise * noise).clamp(-1, 1)

    def alpha(self) -> float:
        return float(self.log_alpha.detach().exp())

    def actor_layers(self) -> list:
        """The deterministic actor's ``[(W, b), ...]`` (SAC: the head's ``mu`` rows), pre-``tanh``."""
        layers = [
            (w.detach().clone(), b.detach().clone()) for w, b in zip(self.actor.weights, self.actor.biases)
        ]
        w, b = layers[-1]
        layers[-1] = (w[: self.n_act].contiguous(), b[: self.n_act].contiguous())
        return layers

    # -- checkpoints
    def tensors(self) -> dict:
        out = {f"actor.{i}": p for i, p in enumerate(self.actor.parameters())}
        out.update({f"critic.{i}": p for i, p in enumerate(self.critic.parameters())})
        out.update({f"critic_target.{i}": p for i, p in enumerate(self.critic_target)})
        out.update({f"actor_target.{i}": p for i, p in enumerate(self.actor_target or [])})
        out["log_alpha"] = self.log_alpha
        rest = {}
        for name, opt in self.optimizers.items():
            t, rest[name] = checkpoint.optimizer_tensors(f"adam_{name}", opt)
            out.update(t)
        return out, rest

    def load(self, tensors: dict, rest: dict) -> None:
        import torch

        with torch.no_grad():
            groups = [("actor", self.actor.parameters()), ("critic", self.critic.parameters())]
            groups += [("critic_target", self.critic_target), ("actor_target", self.actor_target or [])]
            for prefix, params in groups:
                for i, p in enumerate(params):
                    p.copy_(tensors[f"{prefix}.{i}"])
            self.log_alpha.copy_(tensors["log_alpha"])
        for name, opt in self.optimizers.items():
            checkpoint.load_optimizer(f"adam_{name}", opt, tensors, rest[name])


class Replay:
    """A ring buffer of ``capacity`` transitions as preallocated tensors: raw observations
    ``o`` and ``o'`` (a finished episode's final one), actions in [-1, 1], rewards and
    ``terminated`` flags; :meth:`sample` draws ``batch_size`` uniformly, normalized."""

    def __init__(self, capacity: int, n_obs: int, n_act: int):
        import torch

        self.capacity, self.pos, self.size = capacity, 0, 0
        self.obs, self.next_obs = torch.zeros(capacity, n_obs), torch.zeros(capacity, n_obs)
        self.actions, self.rewards, self.terminated = (
            torch.zeros(capacity, n_act),
            torch.zeros(capacity),
            torch.zeros(capacity),
        )

    def add(self, obs, actions, rewards, next_obs, terminated) -> None:
        import torch

        n = len(rewards)
        rows = (self.pos + torch.arange(n)) % self.capacity
        for buf, value in zip(self._fields(), (obs, next_obs, actions, rewards, terminated)):
            buf[rows] = torch.as_tensor(np.asarray(value, np.float32))
        self.pos, self.size = (self.pos + n) % self.capacity, min(self.size + n, self.capacity)

    def _fields(self) -> tuple:
        return self.obs, self.next_obs, self.actions, self.rewards, self.terminated

    def sample(self, batch_size: int, stats: tuple, generator) -> tuple:
        """``(x, a, r, x', d)``: ``batch_size`` rows, observations normalized by ``stats``
        (``(mean, std, clip)`` tensors)."""
        import torch

        idx = torch.randint(self.size, (batch_size,), generator=generator)
        mean, std, clip = stats
        x = torch.cat([self.obs[idx], self.next_obs[idx]]).sub_(mean).div_(std).clamp_(-clip, clip)
        return x[:batch_size], self.actions[idx], self.rewards[idx], x[batch_size:], self.terminated[idx]

    def state(self, keep: bool = True) -> tuple[dict, dict]:
        """The buffer's tensors and counters (``keep=False``: an empty buffer's)."""
        names, size = ("obs", "next_obs", "actions", "rewards", "terminated"), self.size if keep else 0
        tensors = {f"replay.{k}": v[:size] for k, v in zip(names, self._fields())}
        return tensors, {"pos": self.pos if keep else 0, "size": size}

    def load(self, tensors: dict, state: dict) -> None:
        names = ("obs", "next_obs", "actions", "rewards", "terminated")
        self.pos, self.size = state["pos"], state["size"]
        for k, buf in zip(names, self._fields()):
            buf[: self.size] = tensors[f"replay.{k}"]


def _torch_stats(norm: RunningNorm) -> tuple:
    import torch

    std = np.sqrt(norm.var + norm.epsilon)
    return (
        torch.as_tensor(norm.mean, dtype=torch.float32),
        torch.as_tensor(std, dtype=torch.float32),
        norm.clip,
    )


def _act_layers(layers: list, x):
    """The loaded safe policy's pre-squash output (``F.linear`` and ReLU in order), bit for bit."""
    import torch.nn.functional as F

    for i, (w, b) in enumerate(layers):
        x = F.linear(x, w, b)
        x = x.relu() if i < len(layers) - 1 else x
    return x


def _vector_step(envs, learner: Learner, replay: Replay, norm: RunningNorm, raw, random: bool, to_env):
    """One step of every sub-env from the raw observations ``raw``, uniformly at random
    (``random``) or by :meth:`Learner.explore`, its transitions into ``replay`` (a finished
    episode's with its final observation) and its observations into ``norm``; the next ``raw``."""
    import torch

    from .safe_policy import normalize

    n_act = envs.single_action_space.shape[0]
    if random:
        a = torch.rand(len(raw), n_act, generator=learner.generator).mul_(2).sub_(1)
    else:
        a = learner.explore(torch.as_tensor(normalize(raw, *norm.stats())))
    a = a.numpy()
    nxt, reward, term, trunc, info = envs.step(to_env(a))
    final, done = nxt.copy(), term | trunc
    if done.any():
        final[done] = info["final_obs"][done]
    replay.add(raw, a, reward, final, term)
    norm.update(nxt)
    return nxt


# -- checkpoints ------------------------------------------------------------------------------
# -- training -------------------------------------------------------------------------------
def _deterministic(layers: list, norm: RunningNorm, to_env):
    """``act(obs)`` of the deterministic policy ``tanh(pi(x))`` of ``layers`` on ``norm``-alized
    observations, in the env's units (``to_env``): what :func:`agents.fast_ppo._evaluator` runs."""
    import torch

    def act(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return to_env(torch.tanh(_act_layers(layers, torch.as_tensor(norm(obs)))).numpy())

    return act


def train(args: Args) -> dict:
    """Train (or resume) SAC or TD3 by ``args``; write the policy and sidecar; return the sidecar."""
    from .best import BestKeeper
    from .safe_policy import policy_stem, write_policy, write_sidecar

    check_args(args)
    t_start = time.perf_counter()
    generator, envs, eval_env = setup(args)
    (n_obs,), (n_act,) = envs.single_observation_space.shape, envs.single_action_space.shape
    low, high = envs.single_action_space.low, envs.single_action_space.high
    learner = Learner(n_obs, n_act, args, generator)
    replay = Replay(min(args.buffer_size, args.total_timesteps + args.num_envs), n_obs, n_act)
    norm = RunningNorm(n_obs)
    stem, ckpt = policy_stem(args.out), checkpoint.checkpoint_dir(args.out)
    env_kwargs = {"objective": args.objective, **args.env_kwargs}
    stem.parent.mkdir(parents=True, exist_ok=True)
    log = _Scalars(args.tensorboard)
    offset = 0.0

    def wall() -> float:
        return offset + time.perf_counter() - t_start

    def to_env(a: np.ndarray) -> np.ndarray:
        return low + (a + 1.0) * 0.5 * (high - low)

    def act_deterministic():
        return _deterministic(learner.actor_layers(), norm, to_env)

    def save_best() -> None:
        write_policy(
            stem, learner.actor_layers(), algo=args.algo, activation="relu", squash=True, action_low=low,
            action_high=high, obs_shape=(n_obs,), env_id=args.env_id, env_kwargs=env_kwargs,
            obs_norm=norm.spec(), meta={"algo": args.algo, "backend": "fast", "env_id": args.env_id},
        )  # fmt: skip

    target = (args.target_success, args.target_ratio) if args.early_stop else None
    evaluation, close_evaluator = _evaluator(args, act_deterministic, eval_env, target)
    keeper = BestKeeper(evaluation, save_best, wall, target)
    run = {"step": 0, "vector_steps": 0, "next_eval": args.eval_freq, "next_ckpt": args.checkpoint_freq}
    run.update(stopped=False, elapsed={"collect": 0.0, "update": 0.0}, resumed_from=None)
    offset = _resume(ckpt, args, learner, replay, generator, keeper, norm, run)
    raw = None
    while not run["stopped"] and run["step"] < args.total_timesteps:
        t0 = time.perf_counter()
        if raw is None:  # new episodes: the run's first, or after a resume
            raw, _ = envs.reset(seed=args.seed + 7919 * run["vector_steps"])
            norm.update(raw)
        raw = _vector_step(envs, learner, replay, norm, raw, run["step"] < args.learning_starts, to_env)
        run["step"] += args.num_envs
        run["vector_steps"] += 1
        t1 = time.perf_counter()
        learning = run["step"] >= args.learning_starts
        losses = learner.learn(replay, _torch_stats(norm), args.gradient_steps) if learning else {}
        run["elapsed"]["collect"] += t1 - t0
        run["elapsed"]["update"] += time.perf_counter() - t1
        step, end = run["step"], run["step"] >= args.total_timesteps
        if losses and (run["vector_steps"] % 100 == 0 or end):
            log("train", {**{k: float(v) for k, v in losses.items()}, "alpha": learner.alpha()}, step)
        save = lambda: _save_checkpoint(ckpt, args, learner, replay, generator, keeper, norm, run)  # noqa: E731
        milestones(args, run, keeper, log, save)
    envs.close(), eval_env.close(), log.close(), close_evaluator()
    meta = {**_sidecar(args, run, keeper, wall(), env_kwargs), "algo": args.algo}
    meta["alpha"] = learner.alpha() if args.algo == "sac" else None
    write_sidecar(stem, meta)
    return meta


def _save_checkpoint(folder: Path, args, learner: Learner, replay: Replay, generator, keeper, norm, run):
    tensors, optim = learner.tensors()
    buffer, buffer_state = replay.state(keep=not (run["stopped"] or run["step"] >= args.total_timesteps))
    state = {**checkpoint_state(args, run, keeper, norm), "optim": optim}
    state.update(replay=buffer_state, updates=learner.steps)
    checkpoint.save(folder, {**tensors, **buffer, "torch_generator": generator.get_state()}, state)


@checkpoint.reading
def _resume(
    folder: Path, args, learner: Learner, replay: Replay, generator, keeper, norm, run: dict
) -> float:
    """Load the checkpoint in ``folder`` into the run's state; the wall time it had taken
    (without one: the untrained policy evaluated, 0)."""
    if not checkpoint.exists(folder):
        keeper.evaluate(0)
        run["stopped"] = keeper.done()
        return 0.0
    tensors, state = checkpoint.load(folder)
    checkpoint.check_same_run(state["args"], _run_args(args), folder)
    try:
        learner.load(tensors, state["optim"])
    except (KeyError, RuntimeError) as exc:
        raise ValueError(
            f"the checkpoint {folder} holds other networks ({exc}): rerun with another --out"
        ) from None
    learner.steps = state["updates"]
    replay.load(tensors, state["replay"])
    return restore_run(tensors, state, generator, keeper, norm, run)


def main(argv=None) -> int:
    from .fast_ppo import cli

    return cli("fast_sac", __doc__, Args, train, argv, presets=PRESETS)


if __name__ == "__main__":
    sys.exit(main())

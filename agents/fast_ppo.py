"""PPO in one file over the native vector env: ``python -m agents.fast_ppo``.

    python -m agents.fast_ppo --seed 0 --out runs/fast/ppo_norm
    python -m agents.fast_ppo --env-id graspgym/ThreeFingerDelay-v0 --workers 2 --out runs/fast/delay
    python -m agents.fast_ppo --workers 2 --overlap --out runs/fast/both_cores   # the fastest

CleanRL's ``ppo_continuous_action.py`` in spirit (one file, a tyro
:class:`Args` dataclass, TensorBoard scalars with ``--tensorboard DIR``),
stepping :class:`graspgym.envs.vector_env.GraspVectorEnv` directly
(``--workers W`` from 2: :class:`graspgym.envs.shards.ShardedVectorEnv`,
``W`` worker processes) with same-step autoreset, so nothing sits between the learner and
the batched world: a rollout is one call per shard (:func:`_collect_shard`, the
policy in numpy where the envs are; ``--overlap``: the workers collect the next
one while this process updates). Per iteration, ``num_envs x num_steps`` transitions under
the Gaussian policy ``a ~ N(mu(x), exp(log_std)^2)`` (clipped to the action
box before the env sees it; the noise drawn here, so the shards' layout
changes nothing) on normalized observations
``x = clip((o - m) / sqrt(v + 1e-8), -10, 10)`` (running mean ``m`` and
variance ``v`` over every observation collected before the rollout, as SB3's ``VecNormalize``);
truncated episodes bootstrap ``r += gamma V(x_final)``; advantages by GAE
``A_t = sum_k (gamma lambda)^k delta_{t+k}``; then ``update_epochs`` passes
of minibatch Adam on the clipped surrogate
``-min(rho A, clip(rho, 1 - eps, 1 + eps) A) + vf_coef (V - R)^2 - ent_coef H``
(advantages normalized per minibatch), gradients clipped to
``max_grad_norm``, the learning rate and the entropy coefficient decaying
linearly to 0 over ``total_timesteps``. Actor and critic are separate ``tanh`` MLPs
(``net_arch``) computed as one batched pair (:class:`TwinMLP`, the loss's gradient
written by hand: :func:`ppo_gradient`; an update takes about 1/2.4 of autograd's time on
two ``nn.Module`` s), orthogonally initialized as SB3's ``MlpPolicy``, except
that the untrained policy's mean action is ``action_init`` (-0.6: every
finger pushes 20% of ``max_force``) instead of the middle of the box: there
the forces are about 4.5 times the optimum, where the quality cost
``d / (1 + d)`` is nearly flat, and PPO spends 100-200k env steps on that
plateau (seeds 1 and 2 had not reached the target after 200k steps from
the middle; from -0.6, seeds 0, 1 and 2 stop at 141k, 162k, 141k).

Each env id starts from its :data:`PRESETS` entry (:func:`preset_args`; arguments given
to ``agents.train``, and those the command line sets to other than their defaults,
override it): ThreeFingerUncertain-v0 trains wider networks on a larger batch and drop penalty.

Every ``eval_freq`` env steps the deterministic policy (``clip(mu(x))``) is
evaluated on ``eval_episodes`` episodes from ``eval_seed`` side by side
(:func:`agents.evaluate.evaluate_vector`: the paper's measures; its first
``screen_episodes`` alone when they are far from the target, and
``confirm_episodes`` from the same seed when the ``eval_episodes`` come close to
it); the best evaluation (one reaching the target first, then by success
rate and objective ratio) is written in the safe format at ``--out``'s stem
(:mod:`agents.safe_policy`), and the run stops once a confirmation reaches
``target_success`` and ``target_ratio``, by default a margin stricter
(``STOP_SUCCESS``, ``STOP_RATIO``) than the quality the run is for
(``TARGET_SUCCESS``, ``TARGET_RATIO`` on 100 other episodes). The sidecar holds
the arguments, the learning curve (every evaluation: env steps, wall time,
metrics), the best evaluation, ``train_wall_time_s`` (everything from the
first env made to the last file written), ``rl_env_steps_per_s`` (env steps
over that time, evaluations included) and where the time went.

Every ``checkpoint_freq`` env steps (at an iteration's end) the full training
state goes to ``P.checkpoint/`` (``state.safetensors``: networks, Adam's
moments, torch's generator; ``state.json``: step counts, normalization, the
curve so far; replaced as a whole); rerunning the same
command with the same ``--out`` resumes from it (``resumed_from`` in the
sidecar) and ends at the same total step count. The environments cannot be
saved mid-episode, so a resumed run starts new episodes, seeded
``seed + 7919 * iteration``: it continues the curve, not bit for bit the run
that was killed. On CPU with one torch thread the same arguments give the
same learning curve.
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Annotated

import numpy as np
from tyro.constructors import PrimitiveConstructorSpec

from graspgym import checks

from . import checkpoint
from .cli import parse_env_kwargs
from .safe_policy import normalize

__all__ = [
    "Args",
    "PRESETS",
    "preset_args",
    "train",
    "check_args",
    "main",
    "TARGET_SUCCESS",
    "TARGET_RATIO",
    "STOP_SUCCESS",
    "STOP_RATIO",
]

WARM_STARTS = ("none", "dagger")
TARGET_SUCCESS, TARGET_RATIO = 0.99, 1.10
"""The quality a run from scratch is for: success >= 0.99, objective ratio <= 1.10 on 100 unseen episodes."""
STOP_SUCCESS, STOP_RATIO = 0.995, 1.08
"""The stricter quality a run stops at by default (on ``confirm_episodes`` of its own evaluation
episodes): at most 1 drop in 300 and a margin of 0.02 on the ratio, so that 100 other episodes
reach ``TARGET_SUCCESS`` and ``TARGET_RATIO`` too (stopped at 0.99 and 1.10 on the 100 evaluation
episodes themselves, 2 of 3 seeds miss them on 100 unseen ones)."""


JSON_OBJECT = PrimitiveConstructorSpec(
    nargs=1,
    metavar="JSON",
    instance_from_str=lambda texts: parse_env_kwargs(texts[0]),
    is_instance=lambda value: isinstance(value, dict),
    str_from_instance=lambda value: [json.dumps(value)],
)
"""a command-line argument that is one JSON object (``--env-kwargs '{"sensor_delay": 3}'``)"""


@dataclass
class RunArgs:
    """What a run of every fast learner has: its task and seed, evaluations and stopping rule,
    checkpoints and files (each learner's :class:`Args` adds its own)."""

    env_id: str = "graspgym/ThreeFinger-v0"
    """Gymnasium id of a graspgym env"""
    objective: str = "norm"
    """the env's criterion"""
    env_kwargs: Annotated[dict, JSON_OBJECT] = field(default_factory=dict)
    """more env arguments (a JSON object on the command line)"""
    seed: int = 0
    """seeds torch, the sampler and the envs (sub-env i: seed + i)"""
    eval_freq: int = 20_000
    """env steps between evaluations"""
    eval_episodes: int = 100
    screen_episodes: int = 20
    """under a target, run these first episodes first and the rest only if they come close (0: off)"""
    confirm_episodes: int = 300
    """under a target, an evaluation reaching it is confirmed on this many episodes from eval_seed before
    the run stops (0 or at most eval_episodes: no confirmation)"""
    eval_seed: int = 1000
    """first evaluation episode seed (the final check uses others)"""
    target_success: float = STOP_SUCCESS
    target_ratio: float = STOP_RATIO
    """stop at a confirmed evaluation with success >= target_success and objective ratio <= target_ratio"""
    early_stop: bool = True
    checkpoint_freq: int = 100_000
    """env steps between checkpoints (0: none)"""
    out: str = "runs/fast/policy"
    """the policy's stem (P.safetensors, P.json; P.checkpoint/)"""
    tensorboard: str | None = None
    """TensorBoard log directory (none by default)"""
    torch_threads: int = 1
    """torch's intra-op threads (1: the same curve for the same seed)"""
    command: str = ""
    """recorded in the sidecar"""


@dataclass
class Args(RunArgs):
    total_timesteps: int = 250_000
    """env steps budget (the learning rate decays to 0 over it)"""
    num_envs: int = 64
    """sub-envs of the vector env"""
    workers: int = 1
    """processes stepping the envs: 1 this one (the one-process vector env), W >= 2 W worker processes"""
    overlap: bool = False
    """the workers (W of them, one for W = 1) collect the next rollout under the current policy while
    this process updates on the last one: both cores busy, the fastest (``--workers 2 --overlap``),
    with a policy one update behind (the update's ratio and weights correct for it: ``_update``)"""
    num_steps: int = 32
    """steps per sub-env per rollout"""
    learning_rate: float = 1e-3
    """Adam's learning rate at the start (decays linearly to 0)"""
    gamma: float = 0.9
    """a drop ends the episode: with 0.8 (a 5-step horizon) holding is worth too little against lighter
    forces, and one seed in three settles at about 1.5% drops; 0.9 holds (3 of 3 seeds on unseen episodes)"""
    gae_lambda: float = 0.8
    num_minibatches: int = 8
    update_epochs: int = 5
    clip_coef: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    log_std_init: float = -1.0
    action_init: float = -0.6
    """the untrained policy's mean action (the actor's output bias): -0.6 grips lightly (20% of max_force)"""
    net_arch: tuple[int, ...] = (64, 64)
    """hidden layers of the actor and of the critic"""
    warm_start: str = "none"
    """none: from scratch; dagger: the actor starts as a clone of the optimal-force expert
    (:func:`agents.imitation.clone_vector`: ``bc_states`` expert states, then ``bc_rounds`` DAgger
    rounds of ``bc_round_states``, ``bc_epochs`` passes each), its normalization the clone's data's,
    its ``log_std`` ``bc_log_std``; the critic starts untrained"""
    bc_states: int = 20_000
    bc_rounds: int = 3
    bc_round_states: int = 10_000
    bc_epochs: int = 30
    bc_log_std: float = -2.0
    frame_stack: int = 1
    """act on the k newest observations ``[o_{t-k+1}, ..., o_t]``, zeros before an episode's first
    (:mod:`agents.memory`; 1: the newest alone)"""
    out: str = "runs/fast_ppo/policy"
    """the policy's stem (P.safetensors, P.json; P.checkpoint/)"""


PRESETS: dict[str, dict] = {
    "graspgym/ThreeFingerUncertain-v0": {
        "net_arch": (128, 128),
        "num_envs": 128,
        "env_kwargs": {"reward_weights": {"pose": 0.1, "quality": 0.7, "drop": 3.0}},
    },
}
"""Per env id, the :class:`Args` fields that differ from the defaults (:func:`preset_args`).

Uncertain hides each episode's friction and mass and pays for less effort, so a learner
squeezes as little as it dares; its drops are rare, where the optimal forces switch
fingers or the object creeps out at low friction. Stopped at 300 of 300 evaluation
episodes held within 500k env steps and checked on 100 unseen ones (seeds 0-2): the
defaults stop 0 of 3, a frame stack of 4 too, (128, 128) networks 1 of 3; with a drop
penalty 3 times the env's (``reward_weights``: the training reward alone; success, forces
and ratios are the env's) they stop 3 of 3, 2 of them holding the 100 unseen episodes;
with a batch of 128 sub-envs x 32 steps as well, 3 of 3 hold them (seeds 0-5: 5 stop, 4
hold them; 256 sub-envs: 6 stop, 1 holds them). Frame stacks of 2 or 4 do not help."""


def preset_args(env_id: str = Args.env_id, args_type=None, presets: dict | None = None, **fields):
    """``args_type`` (default :class:`Args`) for ``env_id``: its entry of ``presets`` (default
    :data:`PRESETS`, the learner module's own) over the defaults, ``fields`` over both."""
    preset = (PRESETS if presets is None else presets).get(env_id, {})
    return (args_type or Args)(env_id=env_id, **{**preset, **fields})


def check_run_values(args: RunArgs) -> None:
    """``ValueError`` for a stopping target out of range (every fast learner's)."""
    checks.interval("target_success", args.target_success, 0.0, 1.0)
    if not checks.number("target_ratio", args.target_ratio) > 0:  # NaN fails; inf: no bound
        raise ValueError(f"target_ratio must be > 0 (inf: no bound), got {args.target_ratio!r}")


def check_args(args: Args) -> Args:
    """``ValueError`` naming the first argument out of range."""
    from graspgym.envs.shards import max_workers
    from graspgym.objectives import OBJECTIVES

    from .cli import check_choices, check_counts, check_env_id

    check_env_id(args.env_id)
    check_choices(warm_start=(args.warm_start, WARM_STARTS), objective=(args.objective, OBJECTIVES))
    check_counts(
        seed=(args.seed, 0),
        total_timesteps=(args.total_timesteps, 1),
        num_envs=(args.num_envs, 1),
        workers=(args.workers, 1),
        num_steps=(args.num_steps, 1),
        num_minibatches=(args.num_minibatches, 1),
        update_epochs=(args.update_epochs, 1),
        eval_freq=(args.eval_freq, 1),
        eval_episodes=(args.eval_episodes, 1),
        screen_episodes=(args.screen_episodes, 0),
        confirm_episodes=(args.confirm_episodes, 0),
        eval_seed=(args.eval_seed, 0),
        checkpoint_freq=(args.checkpoint_freq, 0),
        torch_threads=(args.torch_threads, 1),
        bc_states=(args.bc_states, 1),
        bc_rounds=(args.bc_rounds, 0),
        bc_round_states=(args.bc_round_states, 1),
        bc_epochs=(args.bc_epochs, 1),
        frame_stack=(args.frame_stack, 1),
    )
    if args.warm_start != "none" and args.frame_stack != 1:
        raise ValueError(
            f"frame_stack must be 1 with warm_start {args.warm_start!r} (the clone acts on one observation)"
        )
    cores = max_workers()
    if args.workers > min(cores, args.num_envs):
        raise ValueError(
            f"workers must be at most min(cores, num_envs) = {min(cores, args.num_envs)}, got {args.workers}"
        )
    batch = args.num_envs * args.num_steps
    if batch % args.num_minibatches:
        raise ValueError(
            f"num_minibatches must divide num_envs x num_steps = {batch}, got {args.num_minibatches}"
        )
    if args.total_timesteps < max(batch, args.eval_freq):
        raise ValueError(
            f"total_timesteps must reach an evaluation: at least max(num_envs x num_steps, eval_freq) = "
            f"{max(batch, args.eval_freq)}, got {args.total_timesteps}"
        )
    for name in ("learning_rate", "max_grad_norm", "clip_coef"):
        checks.finite(name, getattr(args, name), positive=True)
    for name in ("ent_coef", "vf_coef"):
        checks.finite(name, getattr(args, name), minimum=0)
    for name in ("log_std_init", "action_init", "bc_log_std"):
        checks.finite(name, getattr(args, name))
    for name in ("gamma", "gae_lambda"):
        checks.interval(name, getattr(args, name), 0.0, 1.0)
    check_run_values(args)
    if not args.net_arch or min(args.net_arch) < 1:
        raise ValueError(f"net_arch must be one or more layer widths >= 1, got {args.net_arch}")
    return args


# -- the networks --------------------------------------------------------------------------
class TwinMLP:
    """The actor and the critic as one batched computation: two ``tanh`` MLPs of widths
    ``[n_obs, *net_arch, n_act]``, layer ``l`` of both one weight ``W_l`` of shape
    ``(2, in, out)`` (``h_l = tanh(h_{l-1} W_l + b_l)``, a ``torch.baddbmm``) and one bias
    ``b_l`` of shape ``(2, 1, out)``; net 0 outputs the mean action ``mu(x)``, column 0 of
    net 1 the value ``V(x)`` (its other columns are 0 and stay 0: their gradient is 0).
    Every ``W_l``, ``b_l`` and ``log_std`` is a view of one flat float32 vector ``theta``
    and their gradients views of ``theta.grad``, so Adam and the gradient clip act on one
    tensor. Initialized as SB3's ``MlpPolicy``: orthogonal, gain ``sqrt(2)`` on hidden
    layers, 0.01 on the actor's last and 1 on the critic's, biases 0, except the actor's
    output bias ``action_init``."""

    def __init__(self, n_obs: int, n_act: int, net_arch, log_std_init: float, action_init: float):
        import torch
        import torch.nn as nn

        sizes = [n_obs, *net_arch, n_act]
        shapes = [s for a, b in zip(sizes[:-1], sizes[1:]) for s in ((2, a, b), (2, 1, b))] + [(n_act,)]
        numel = [math.prod(s) for s in shapes]
        self.theta = torch.zeros(sum(numel))
        self.theta.grad = torch.zeros_like(self.theta)
        params = [t.view(s) for t, s in zip(self.theta.split(numel), shapes)]
        grads = [t.view(s) for t, s in zip(self.theta.grad.split(numel), shapes)]
        self.weights, self.biases, self.log_std = params[0:-1:2], params[1:-1:2], params[-1]
        self.grad_weights, self.grad_biases, self.grad_log_std = grads[0:-1:2], grads[1:-1:2], grads[-1]
        last = len(self.weights) - 1
        for net, out_gain in ((0, 0.01), (1, 1.0)):
            for i, w in enumerate(self.weights):
                cols = 1 if net == 1 and i == last else w.shape[2]
                block = torch.empty(cols, w.shape[1])  # nn.Linear's (out, in)
                nn.init.orthogonal_(block, out_gain if i == last else math.sqrt(2))
                w[net, :, :cols] = block.T
        self.biases[-1][0] = float(action_init)
        self.log_std.fill_(float(log_std_init))

    def forward(self, x) -> tuple[list, object]:
        """Both nets on the rows of ``x``: ``([x, h_1, ..., h_{L-1}], out)``, the inputs of
        the layers (``x`` of shape ``(B, n_obs)`` broadcast to ``(2, B, n_obs)``, or each net's
        own rows, ``(2, B, n_obs)``) and ``out`` of shape ``(2, B, n_act)``."""
        import torch

        hs = [x if x.dim() == 3 else x.expand(2, *x.shape)]
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            z = torch.baddbmm(b, hs[-1], w)
            if i == len(self.weights) - 1:
                return hs, z
            hs.append(z.tanh_())

    def backward(self, hs: list, grad_out, grad_input: bool = False):
        """``theta.grad``'s weights and biases from ``grad_out = dL/d out`` (``forward``'s
        ``hs``): ``dW_l = h_{l-1}^T dz_l``, ``db_l = sum_rows dz_l``,
        ``dz_{l-1} = (dz_l W_l^T) (1 - h_{l-1}^2)``; with ``grad_input``, returns
        ``dL/dx = dz_1 W_1^T`` of shape ``(2, B, n_obs)`` (each net's own)."""
        import torch

        dz = grad_out
        for i in reversed(range(len(self.weights))):
            h = hs[i]
            torch.bmm(h.transpose(1, 2), dz, out=self.grad_weights[i])
            torch.sum(dz, 1, keepdim=True, out=self.grad_biases[i])
            if i:
                dh = torch.bmm(dz, self.weights[i].transpose(1, 2))
                dz = torch.addcmul(dh, dh * h, h, value=-1.0)
        return torch.bmm(dz, self.weights[0].transpose(1, 2)) if grad_input else None

    def numpy_layers(self) -> list:
        """``[(W_l, b_l), ...]`` as numpy copies (:func:`_mlp_numpy`)."""
        return [(w.numpy().copy(), b.numpy().copy()) for w, b in zip(self.weights, self.biases)]

    def actor_layers(self) -> list:
        """The actor's ``[(W, b), ...]``, ``W`` of shape (out, in) (``nn.Linear``'s; the safe format's)."""
        return [(w[0].T.contiguous(), b[0, 0].clone()) for w, b in zip(self.weights, self.biases)]

    def act(self, x):
        """The actor's mean action on the rows of ``x`` as a loaded safe policy computes it
        (``nn.Linear``'s ``F.linear`` on :meth:`actor_layers`), bit for bit."""
        import torch
        import torch.nn.functional as F

        layers = self.actor_layers()
        for i, (w, b) in enumerate(layers):
            x = F.linear(x, w, b)
            x = torch.tanh(x) if i < len(layers) - 1 else x
        return x


class Adam:
    """Adam (torch's defaults ``betas = (0.9, 0.999)``) on one flat tensor ``theta`` and its
    ``theta.grad`` ``g``: ``m <- b1 m + (1 - b1) g``, ``v <- b2 v + (1 - b2) g^2``,
    ``theta <- theta - lr (m / c1) / (sqrt(v / c2) + eps)`` with ``c_i = 1 - b_i^t`` at step ``t``,
    in six in-place ops (``torch.optim.Adam``'s step costs about 8 times its kernel on these sizes)."""

    def __init__(self, theta, eps: float, betas=(0.9, 0.999)):
        import torch

        self.theta, self.eps, self.betas = theta, eps, betas
        self.m, self.v, self.t = torch.zeros_like(theta), torch.zeros_like(theta), 0

    def step(self, lr: float) -> None:
        (b1, b2), g = self.betas, self.theta.grad
        self.t += 1
        c1, root_c2 = 1 - b1**self.t, math.sqrt(1 - b2**self.t)
        self.m.lerp_(g, 1 - b1)
        self.v.mul_(b2).addcmul_(g, g, value=1 - b2)
        self.theta.addcdiv_(self.m, self.v.sqrt().add_(self.eps * root_c2), value=-lr * root_c2 / c1)


class RunningNorm:
    """Running mean and variance of observations (Chan et al.'s parallel update, as
    SB3's ``RunningMeanStd``), and ``clip((o - m) / sqrt(v + eps), -clip, clip)``."""

    def __init__(self, n: int, epsilon: float = 1e-8, clip: float = 10.0):
        self.mean, self.var, self.count = np.zeros(n), np.ones(n), 1e-4
        self.epsilon, self.clip = epsilon, clip

    def update(self, x: np.ndarray) -> None:
        m, v, k = x.mean(axis=0), x.var(axis=0), x.shape[0]
        delta, total = m - self.mean, self.count + k
        self.mean = self.mean + delta * k / total
        self.var = (self.var * self.count + v * k + delta**2 * self.count * k / total) / total
        self.count = total

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return normalize(x, *self.stats())

    def stats(self) -> tuple:
        """``(mean, var, epsilon, clip)``: what :func:`agents.safe_policy.normalize` takes."""
        return self.mean, self.var, self.epsilon, self.clip

    def spec(self) -> dict:
        """The ``obs_norm`` entry of :func:`agents.safe_policy.write_policy`."""
        return {"mean": self.mean, "var": self.var, "epsilon": self.epsilon, "clip": self.clip}

    def state(self) -> dict:
        return {"mean": self.mean.tolist(), "var": self.var.tolist(), "count": self.count}

    def load(self, state: dict) -> None:
        self.mean, self.var, self.count = np.array(state["mean"]), np.array(state["var"]), state["count"]


# -- checkpoints ------------------------------------------------------------------------------
def _run_args(args: Args) -> dict:
    """The arguments a resumed run must share with the one that wrote its checkpoint."""
    return {k: v for k, v in asdict(args).items() if k not in ("command", "tensorboard")}


def _save_checkpoint(folder: Path, twin: TwinMLP, adam: Adam, generator, state: dict) -> None:
    tensors = {
        "theta": twin.theta,
        "adam.m": adam.m,
        "adam.v": adam.v,
        "torch_generator": generator.get_state(),
    }
    checkpoint.save(folder, tensors, {**state, "adam_step": adam.t})


@checkpoint.reading
def _resume(folder: Path, args: Args, twin: TwinMLP, adam: Adam, generator, keeper, norm, run: dict) -> float:
    """Load the checkpoint in ``folder`` into the run's state; the wall time it had taken."""
    tensors, state = checkpoint.load(folder)
    checkpoint.check_same_run(state["args"], _run_args(args), folder)
    if "theta" not in tensors or tensors["theta"].shape != twin.theta.shape:
        raise ValueError(f"the checkpoint {folder} holds other networks: rerun with another --out")
    twin.theta.copy_(tensors["theta"])
    adam.m.copy_(tensors["adam.m"]), adam.v.copy_(tensors["adam.v"])
    adam.t = state["adam_step"]
    return restore_run(tensors, state, generator, keeper, norm, run)


# -- training -------------------------------------------------------------------------------
def _make_env(args: Args, n: int, full_info: bool, mode):
    import gymnasium as gym

    import graspgym  # noqa: F401 - registers the ids

    kwargs = {"objective": args.objective, **args.env_kwargs}
    sharded = (args.workers > 1 or args.overlap) and not full_info
    workers = {"workers": args.workers} if sharded else {}
    return gym.make_vec(args.env_id, n, autoreset_mode=mode, full_info=full_info, **workers, **kwargs)


def _mlp_numpy(layers: list, x: np.ndarray) -> np.ndarray:
    """:class:`TwinMLP` in numpy on the rows of ``x``, ``layers = [(W, b), ...]`` of shapes
    ``(2, in, out)`` and ``(2, 1, out)``: the ``(2, rows, n_act)`` outputs (``mu``; ``V`` in column 0)."""
    for i, (w, b) in enumerate(layers):
        x = x @ w + b
        x = np.tanh(x, out=x) if i < len(layers) - 1 else x
    return x


def gae_advantages(
    rewards: np.ndarray, values: np.ndarray, alive: np.ndarray, gamma: float, lam: float
) -> np.ndarray:
    """Advantages (T, n) by GAE from ``rewards`` and ``alive`` (T, n) and ``values`` (T + 1, n):
    ``A_t = delta_t + gamma lambda alive_t A_{t+1}``, ``delta_t = r_t + gamma alive_t V_{t+1} - V_t``."""
    T, n = rewards.shape
    advantages, last = np.zeros((T, n), np.float32), np.zeros(n, np.float32)
    for t in reversed(range(T)):
        delta = rewards[t] + gamma * values[t + 1] * alive[t] - values[t]
        last = advantages[t] = delta + gamma * lam * alive[t] * last
    return advantages


def _collect_shard(
    env, start: int, stop: int, policy: tuple, stats: tuple, noise, gae: tuple, raw, k: int = 1
):
    """``len(noise)`` steps of sub-envs ``start..stop-1`` (``env`` holds just them, and
    ``raw`` and ``noise[t]`` their rows) under the Gaussian policy ``policy = (layers, log_std)``
    (:func:`_mlp_numpy`) on observations stacked ``k`` deep (``raw``: the stacks to act on;
    :class:`agents.memory.FrameStack`, restarted where an episode ends) and normalized by ``stats``:
    ``a_t = mu(x_t) + exp(log_std) noise_t`` and its log-probability, the raw observations
    stepped to and the last ones, and GAE (``gae = (gamma, lambda)``) on the critic's
    ``V(x_t)`` and the rewards (a truncated episode's with ``gamma V(x_final)`` added):
    ``A_t = delta_t + gamma lambda (1 - d_t) A_{t+1}``, ``delta_t = r_t + gamma (1 - d_t) V_{t+1} - V_t``,
    and the returns ``A_t + V_t``. Every sub-env's are its own, so the shards' concatenated
    are the whole env's."""
    from .memory import FrameStack

    (layers, log_std), (gamma, lam), frames = policy, gae, FrameStack(k, raw)
    low, high = env.single_action_space.low, env.single_action_space.high
    T, n = noise.shape[:2]
    values = np.zeros((T + 1, n), np.float32)  # V(x_0), ..., V(x_T)
    rewards, alive = np.zeros((T, n), np.float32), np.zeros((T, n), np.float32)
    out = {"logp": np.zeros((T, n), np.float32), "actions": np.zeros(noise.shape, np.float32)}
    out.update(obs=np.zeros((T, n, raw.shape[1]), np.float32), raw=np.zeros((T, *raw.shape), raw.dtype))
    std, const = np.exp(log_std), (log_std + 0.5 * math.log(2 * math.pi)).sum()
    for t in range(T):
        x = normalize(raw, *stats)
        mu, value = _mlp_numpy(layers, x)
        a = mu + noise[t] * std
        obs, reward, term, trunc, info = env.step(np.clip(a, low, high))
        rewards[t] = reward
        cut = trunc & ~term
        if cut.any():  # bootstrap the time limit from the final observation
            final = frames.peek(info["final_obs"][cut], cut)
            rewards[t, cut] += gamma * _mlp_numpy(layers, normalize(final, *stats))[1, :, 0]
        out["obs"][t], out["actions"][t], values[t] = x, a, value[:, 0]
        out["logp"][t] = -0.5 * (noise[t] ** 2).sum(-1) - const
        alive[t] = ~(term | trunc)
        raw = out["raw"][t] = frames.push(obs, term | trunc)
    values[T] = _mlp_numpy(layers, normalize(raw, *stats))[1, :, 0]
    advantages = gae_advantages(rewards, values, alive, gamma, lam)
    out.update(advantages=advantages, returns=advantages + values[:T], last_raw=raw)
    return out


class Rollout:
    """``num_steps`` steps of ``num_envs`` sub-envs under the Gaussian policy
    (:func:`_collect_shard` on every shard: in this process, or in each worker of a
    :class:`~graspgym.envs.shards.ShardedVectorEnv`, one message each way per rollout),
    with GAE advantages and returns (module docstring). A rollout acts on observations
    normalized by ``norm`` as it stood at :meth:`launch`; :meth:`finish` updates ``norm``
    with every observation collected. Between the two, this process is free
    (``overlap``: it updates on the rollout before while the workers collect)."""

    def __init__(self, envs, twin: TwinMLP, norm: RunningNorm, args: Args, generator):
        self.envs, self.twin, self.norm, self.args, self.generator = envs, twin, norm, args, generator
        self.sharded = hasattr(envs, "call_async")
        self.raw, self.pending = None, None  # the raw observations to act on next (None: reset first)

    def start(self, seed: int) -> None:
        from .memory import FrameStack

        raw, _ = self.envs.reset(seed=seed)
        self.raw = FrameStack(self.args.frame_stack).push(raw)
        self.norm.update(self.raw)

    def launch(self) -> None:
        """Start the next rollout under the current policy now (it runs here at once without workers)."""
        import torch

        from graspgym.envs.shards import PerShard

        T, N = self.args.num_steps, self.args.num_envs
        (n_act,) = self.envs.single_action_space.shape
        noise = torch.randn((T, N, n_act), generator=self.generator).numpy()
        policy = (self.twin.numpy_layers(), self.twin.log_std.numpy().copy())
        call = [policy, self.norm.stats(), noise, (self.args.gamma, self.args.gae_lambda), self.raw]
        call.append(self.args.frame_stack)
        if self.sharded:  # each shard gets its rows of the noise and of the observations
            call[2] = PerShard(noise[:, start:stop] for start, stop in self.envs.bounds)
            call[4] = PerShard(self.raw[start:stop] for start, stop in self.envs.bounds)
            self.envs.call_async(_collect_shard, *call)
            self.pending = True
        else:
            self.pending = [_collect_shard(self.envs, 0, N, *call)]

    def next(self, overlap: bool = False) -> None:
        """The next rollout (launched now unless it was); with ``overlap`` the one after it is
        launched before this returns: the workers collect it while this process updates."""
        if not self.pending:
            self.launch()
        self.finish()
        if overlap:
            self.launch()

    def drain(self) -> None:
        """Wait for a launched rollout nobody needs (the workers' answers out of the pipes)."""
        if self.pending is True:
            self.envs.call_wait()
        self.pending = None

    def finish(self) -> None:
        """Wait for the rollout :meth:`launch` started; its tensors, advantages and returns."""
        import torch

        parts = self.envs.call_wait() if self.pending is True else self.pending
        self.pending = None
        cat = {k: np.concatenate([p[k] for p in parts], axis=0 if k == "last_raw" else 1) for k in parts[0]}
        self.raw = cat["last_raw"]
        self.norm.update(cat["raw"].reshape(-1, self.raw.shape[1]))
        for key in ("obs", "actions", "logp", "advantages", "returns"):
            setattr(self, key, torch.from_numpy(cat[key]))


def _log_prob(twin: TwinMLP, x, a) -> tuple:
    """``log pi(a | x) = -|(a - mu(x)) / sigma|^2 / 2 - sum log sigma - n log(2 pi) / 2`` on the
    rows of ``x`` and ``a``, with what its gradient needs: ``(logp, hs, out, a - mu, z2, 1 / sigma^2)``
    (``hs``, ``out``: :meth:`TwinMLP.forward`'s; ``z2 = (a - mu)^2 / sigma^2``)."""
    import torch

    hs, out = twin.forward(x)
    diff, inv_var = a - out[0], torch.exp(-2 * twin.log_std)
    z2 = diff * diff * inv_var
    logp = z2.sum(1).mul_(-0.5).sub_(twin.log_std.sum() + a.shape[1] * 0.5 * math.log(2 * math.pi))
    return logp, hs, out, diff, z2, inv_var


def ppo_gradient(
    twin: TwinMLP, minibatch: tuple, args: Args, ent_coef: float, ratio=None, loss=False, grad_input=False
):
    """The gradient of the PPO loss ``L`` on ``minibatch = (x, a, logp_old, A, R)`` of ``B``
    rows into ``twin.theta.grad``, by hand: with ``rho_b`` the probability ratio (written into
    ``ratio`` if given) and ``g_b = dL/d log pi(a_b) = -rho_b A_b [rho_b A_b <= clip(rho_b) A_b] / B``,
    ``dL/d mu_b = g_b (a_b - mu_b) / sigma^2``, ``dL/d V_b = 2 vf_coef (V_b - R_b) / B`` and
    ``dL/d log sigma = sum_b g_b ((a_b - mu_b)^2 / sigma^2 - 1) - ent_coef``, then
    :meth:`TwinMLP.backward`: autograd's gradient, ties of the ``min`` included.
    Returns ``(L, dL/dx)``: ``L`` a float with ``loss``, else None; ``dL/dx`` with
    ``grad_input`` (:meth:`TwinMLP.backward`), else None."""
    import torch

    x, a, logp_old, adv, ret = minibatch
    B, n_act, eps, log_std = a.shape[0], a.shape[1], args.clip_coef, twin.log_std
    logp, hs, out, diff, z2, inv_var = _log_prob(twin, x, a)
    ratio = torch.exp(logp - logp_old, out=ratio)
    unclipped, clipped = ratio * adv, ratio.clamp(1 - eps, 1 + eps) * adv
    error = out[1, :, 0] - ret
    value = None
    if loss:
        entropy = float(log_std.sum()) + n_act * 0.5 * math.log(2 * math.pi * math.e)
        surrogate = -float(torch.minimum(unclipped, clipped).mean())
        value = surrogate + args.vf_coef * float((error**2).mean()) - ent_coef * entropy
    g = unclipped.mul_(unclipped <= clipped).mul_(-1.0 / B)[:, None]
    grad_out = torch.zeros_like(out)  # the critic's columns from 1 stay 0
    torch.mul(diff.mul_(inv_var), g, out=grad_out[0])
    torch.mul(error, 2 * args.vf_coef / B, out=grad_out[1, :, 0])
    torch.sum(z2.sub_(1).mul_(g), 0, out=twin.grad_log_std).sub_(ent_coef)
    return value, twin.backward(hs, grad_out, grad_input)


def _update(twin: TwinMLP, adam: Adam, rollout: Rollout, args: Args, generator, remaining: float) -> dict:
    """``update_epochs`` passes of minibatch Adam on the PPO loss (:func:`ppo_gradient`), the
    learning rate and the entropy coefficient ``remaining`` times theirs, the gradient clipped
    as ``clip_grad_norm_`` clips it; the last loss and the fraction of clipped ratios.

    The ratios are taken against the policy at the update's start, ``pi_prox``, and each
    sample's advantage weighted by ``pi_prox(a) / pi_behaviour(a)`` (decoupled PPO, Hilton et
    al. 2021): without ``overlap`` the two policies are the one (the weights 1 but for rounding);
    with it, a rollout collected one update behind starts its epochs at ratio 1, as one
    collected by this policy does, where clipping around the behaviour policy costs 100k env
    steps more to the target and misses it for 1 seed in 3. Each epoch gathers the shuffled
    batch once and normalizes the advantages of all its minibatches at once (rows of a
    ``(num_minibatches, size)`` view) before weighting them."""
    import torch

    n, M, E = args.num_envs * args.num_steps, args.num_minibatches, args.update_epochs
    size, lr, ent_coef = n // M, args.learning_rate * remaining, args.ent_coef * remaining
    obs, act = rollout.obs.reshape(n, -1), rollout.actions.reshape(n, -1)
    logp_old, adv, ret = rollout.logp.reshape(n), rollout.advantages.reshape(n), rollout.returns.reshape(n)
    ratios, grad = torch.empty(E, n), twin.theta.grad
    logp_prox = _log_prob(twin, obs, act)[0]
    weight = torch.exp(logp_prox - logp_old)
    for epoch in range(E):
        order = torch.randperm(n, generator=generator)
        a_all = adv[order].reshape(M, size)
        a_all = ((a_all - a_all.mean(1, keepdim=True)) / (a_all.std(1, keepdim=True) + 1e-8)).reshape(n)
        a_all *= weight[order]
        x_all, act_all, logp_all, ret_all = obs[order], act[order], logp_prox[order], ret[order]
        for start in range(0, n, size):
            mb = slice(start, start + size)
            minibatch = (x_all[mb], act_all[mb], logp_all[mb], a_all[mb], ret_all[mb])
            last = epoch == E - 1 and start + size == n
            loss = ppo_gradient(twin, minibatch, args, ent_coef, ratios[epoch, mb], loss=last)[0]
            scale = args.max_grad_norm / (float(grad.norm()) + 1e-6)
            if scale < 1:
                grad.mul_(scale)
            adam.step(lr)
    clip_fraction = float(((ratios - 1).abs() > args.clip_coef).float().mean())
    return {"loss": loss, "clip_fraction": clip_fraction}


class _Scalars:
    """TensorBoard scalars under ``directory`` (nothing for None)."""

    def __init__(self, directory: str | None):
        self.writer = None
        if directory:
            from torch.utils.tensorboard import SummaryWriter

            self.writer = SummaryWriter(directory)

    def __call__(self, group: str, values: dict, step: int) -> None:
        for key, value in values.items() if self.writer is not None else ():
            self.writer.add_scalar(f"{group}/{key}", value, step)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


def _evaluator(args: Args, actor, eval_env, target):
    """``evaluation() -> metrics`` of the policy ``actor()`` makes (a fresh ``act`` per run of
    episodes, its frame stack empty), and ``close()`` for the envs it made.

    Without a target: ``eval_episodes`` episodes from ``eval_seed`` (on
    ``eval_env``). Under one, up to three stages of episodes from
    ``eval_seed``, each only if the one before comes close, the last one run
    standing for the evaluation (``episodes`` says which): the first
    ``screen_episodes`` (close: their success rate at most 1.5 drops below
    the target's, at most one drop for 0.99 of 20, and their objective ratio
    at most 1.1 x the target's); the ``eval_episodes`` (close: their success
    rate at most 0.02 below the target's, their ratio at it); all
    ``confirm_episodes``. What reaches the target comes close, so a run stops
    only on its confirmation (or on the ``eval_episodes`` without one)."""
    from gymnasium.vector import AutoresetMode

    from .best import reached
    from .evaluate import evaluate_vector

    def stage(n):
        env = eval_env if n == args.eval_episodes else _make_env(args, n, True, AutoresetMode.NEXT_STEP)
        made.append(env) if env is not eval_env else None
        return env

    made, seed = [], args.eval_seed
    if target is None:
        return (lambda: evaluate_vector(actor(), eval_env, seed)), lambda: None
    n_screen, n_confirm = args.screen_episodes, args.confirm_episodes
    screen_env = stage(n_screen) if 0 < n_screen < args.eval_episodes else None
    confirm_env = None  # made at the first confirmation

    def evaluation() -> dict:
        nonlocal confirm_env
        if screen_env is not None:
            m = evaluate_vector(actor(), screen_env, seed)
            if m["success_rate"] < target[0] - 1.5 / n_screen or m["mean_objective_ratio"] > 1.1 * target[1]:
                return m
        m = evaluate_vector(actor(), eval_env, seed)
        if n_confirm > args.eval_episodes and reached(m, (target[0] - 0.02, target[1])):
            confirm_env = confirm_env or stage(n_confirm)
            m = evaluate_vector(actor(), confirm_env, seed)
        return m

    def close() -> None:
        for env in made:
            env.close()

    return evaluation, close


def _clone_expert(args: Args, twin: TwinMLP, norm: RunningNorm) -> dict:
    """The DAgger warm start (:class:`Args`' ``warm_start``) into the actor and ``norm``; its record."""
    from gymnasium.vector import AutoresetMode

    from .imitation import BCConfig, clone_vector

    cfg = BCConfig(args.bc_states, args.bc_rounds, args.bc_round_states, args.bc_epochs)
    venv = _make_env(args, args.num_envs, True, AutoresetMode.NEXT_STEP)  # one process: the experts read it
    net, obs_norm, record = clone_vector(venv, cfg, args.net_arch, "tanh", seed=args.seed)
    venv.close()
    for w, b, (W, bias) in zip(twin.weights, twin.biases, net.layers()):
        w[0].copy_(W.T)
        b[0, 0].copy_(bias)
    twin.log_std.fill_(args.bc_log_std)
    norm.mean, norm.var, norm.count = obs_norm.mean, obs_norm.var, float(record["states"])
    return record


def _next(mark: int, every: int, step: int) -> int:
    """The first multiple of ``every`` after ``mark`` that is above ``step``."""
    return mark + every * max(1, math.ceil((step - mark + 1) / every))


def new_run(args: Args) -> dict:
    """A run's counters: env steps, iterations, the next evaluation and checkpoint, the time spent."""
    run = {"step": 0, "iteration": 0, "next_eval": args.eval_freq, "next_ckpt": args.checkpoint_freq}
    run.update(stopped=False, elapsed={"collect": 0.0, "update": 0.0}, resumed_from=None, bc=None)
    return run


def iterate(args: Args, run: dict, keeper, norm: RunningNorm, log, iteration, save_checkpoint) -> None:
    """The fast backends' loop: ``iteration(remaining) -> scalars`` (one rollout and its update,
    ``remaining`` the share of the budget left, which scales the learning rate) until the budget
    or a stop, an evaluation every ``eval_freq`` env steps and at the end, a checkpoint
    (``save_checkpoint(state)``) every ``checkpoint_freq`` and at the end."""
    batch = args.num_envs * args.num_steps
    iterations = math.ceil(args.total_timesteps / batch)
    while not run["stopped"] and run["step"] < args.total_timesteps:
        remaining = 1.0 - run["iteration"] / iterations
        scalars = iteration(remaining)
        run["step"] += batch
        run["iteration"] += 1
        log("train", {**scalars, "lr": args.learning_rate * remaining}, run["step"])
        milestones(args, run, keeper, log, lambda: save_checkpoint(checkpoint_state(args, run, keeper, norm)))


def milestones(args, run: dict, keeper, log, save_checkpoint) -> None:
    """After an iteration that brought ``run["step"]`` env steps: the evaluation every
    ``eval_freq`` env steps and at the end (``run["stopped"]`` once one reaches the target),
    and ``save_checkpoint()`` every ``checkpoint_freq``, at a stop and at the end."""
    step = run["step"]
    end = step >= args.total_timesteps
    if step >= run["next_eval"] or end:
        run["next_eval"] = _next(run["next_eval"], args.eval_freq, step)
        m = keeper.evaluate(step)
        run["stopped"] = keeper.done()
        log("eval", {k: m[k] for k in ("success_rate", "mean_objective_ratio")}, step)
    if args.checkpoint_freq and (step >= run["next_ckpt"] or run["stopped"] or end):
        run["next_ckpt"] = _next(run["next_ckpt"], args.checkpoint_freq, step)
        save_checkpoint()


def checkpoint_state(args, run: dict, keeper, norm: RunningNorm) -> dict:
    """A checkpoint's JSON state: the run's counters, arguments, learning curve, normalization, wall time."""
    state = {**run, "args": _run_args(args), "keeper": keeper.state(), "norm": norm.state()}
    return {**state, "wall_time_s": keeper.clock()}


def restore_run(tensors: dict, state: dict, generator, keeper, norm: RunningNorm, run: dict) -> float:
    """What every checkpoint holds back into the run (the generator, the curve, the
    normalization, the counters); the wall time the run had taken."""
    generator.set_state(tensors["torch_generator"])
    keeper.load(state["keeper"])
    norm.load(state["norm"])
    run.update({k: state[k] for k in run if k != "resumed_from"}, resumed_from=state["step"])
    return state["wall_time_s"]


def setup(args: Args) -> tuple:
    """A run's torch threads and seeds, its generator, training envs and evaluation envs."""
    import torch
    from gymnasium.vector import AutoresetMode

    torch.set_num_threads(args.torch_threads)
    torch.manual_seed(args.seed)
    generator = torch.Generator().manual_seed(args.seed)
    envs = _make_env(args, args.num_envs, False, AutoresetMode.SAME_STEP)
    return generator, envs, _make_env(args, args.eval_episodes, True, AutoresetMode.NEXT_STEP)


def train(args: Args) -> dict:
    """Train (or resume) PPO by ``args``; write the policy and sidecar; return the sidecar."""
    import torch

    from .best import BestKeeper
    from .safe_policy import policy_stem, write_policy, write_sidecar

    check_args(args)
    t_start = time.perf_counter()
    generator, envs, eval_env = setup(args)
    (n_raw,), (n_act,) = envs.single_observation_space.shape, envs.single_action_space.shape
    n_obs = n_raw * args.frame_stack  # the policy's input: the stack
    low, high = envs.single_action_space.low, envs.single_action_space.high
    twin = TwinMLP(n_obs, n_act, args.net_arch, args.log_std_init, args.action_init)
    adam = Adam(twin.theta, eps=1e-5)
    norm = RunningNorm(n_obs)
    rollout = Rollout(envs, twin, norm, args, generator)
    batch = args.num_envs * args.num_steps
    stem, ckpt = policy_stem(args.out), checkpoint.checkpoint_dir(args.out)
    env_kwargs = {"objective": args.objective, **args.env_kwargs}
    stem.parent.mkdir(parents=True, exist_ok=True)
    log = _Scalars(args.tensorboard)
    offset = 0.0  # wall time of the runs before a resume

    def wall() -> float:
        return offset + time.perf_counter() - t_start

    def actor():
        """``act(obs)`` of the deterministic policy for episodes starting at its first call."""
        from .memory import FrameStack

        stack = FrameStack(args.frame_stack)

        def act(obs: np.ndarray) -> np.ndarray:
            with torch.no_grad():
                return np.clip(twin.act(torch.as_tensor(norm(stack.push(obs)))).numpy(), low, high)

        return act

    def save_best() -> None:
        layers = twin.actor_layers()
        write_policy(
            stem, layers, algo="ppo", activation="tanh", squash=False, action_low=low, action_high=high,
            obs_shape=(n_raw,), env_id=args.env_id, env_kwargs=env_kwargs, obs_norm=norm.spec(),
            log_std=twin.log_std, frame_stack=args.frame_stack,
            meta={"algo": "ppo", "backend": "fast", "env_id": args.env_id},
        )  # fmt: skip

    target = (args.target_success, args.target_ratio) if args.early_stop else None
    evaluation, close_evaluator = _evaluator(args, actor, eval_env, target)
    keeper = BestKeeper(evaluation, save_best, wall, target)
    run = new_run(args)
    if checkpoint.exists(ckpt):
        offset = _resume(ckpt, args, twin, adam, generator, keeper, norm, run)
    else:
        if args.warm_start == "dagger":
            run["bc"] = _clone_expert(args, twin, norm)
        keeper.evaluate(0)  # the untrained policy (or the clone)
        run["stopped"] = keeper.done()

    def iteration(remaining: float) -> dict:
        if rollout.raw is None:  # new episodes: the run's first, or after a resume
            rollout.start(args.seed + 7919 * run["iteration"])
        t0 = time.perf_counter()
        rollout.next(overlap=args.overlap and run["step"] + batch < args.total_timesteps)
        t1 = time.perf_counter()
        with torch.inference_mode():  # no autograd anywhere: this skips its bookkeeping (8% an update)
            stats = _update(twin, adam, rollout, args, generator, remaining)
        run["elapsed"]["collect"] += t1 - t0
        run["elapsed"]["update"] += time.perf_counter() - t1
        return {**stats, "std": float(twin.log_std.exp().mean())}

    iterate(
        args,
        run,
        keeper,
        norm,
        log,
        iteration,
        lambda state: _save_checkpoint(ckpt, twin, adam, generator, state),
    )
    rollout.drain()
    envs.close(), eval_env.close(), log.close(), close_evaluator()
    meta = _sidecar(args, run, keeper, wall(), env_kwargs)
    write_sidecar(stem, meta)
    return meta


def _sidecar(args: Args, run: dict, keeper, wall_time: float, env_kwargs: dict) -> dict:
    """The sidecar's metadata (agents.train's keys, and the fast backend's)."""
    bc = run.get("bc") or {"action_mse": [], "wall_time_s": 0.0, "states": 0}
    eval_cfg = {"freq": args.eval_freq, "episodes": args.eval_episodes, "seed": args.eval_seed}
    return {
        "algo": "ppo",
        "backend": "fast",
        "objective": args.objective,
        "seed": args.seed,
        "env_id": args.env_id,
        "env_kwargs": env_kwargs,
        "hyperparams": asdict(args),
        "normalize": True,
        "frame_stack": getattr(args, "frame_stack", 1),  # the off-policy learners: no stack,
        "warm_start": getattr(args, "warm_start", "none"),  # from scratch
        "warm_start_config": {"eval": eval_cfg},
        "timesteps": run["step"],
        "total_timesteps": args.total_timesteps,
        "stopped_at_target": bool(run["stopped"]),
        "bc_action_mse": bc["action_mse"],
        "best_step": keeper.best_step,
        "curve": keeper.curve,
        "eval": keeper.best,
        "train_wall_time_s": wall_time,
        "bc_wall_time_s": bc["wall_time_s"],
        "bc_env_steps": bc["states"],
        "rl_wall_time_s": wall_time - bc["wall_time_s"],
        "rl_env_steps_per_s": run["step"] / (wall_time - bc["wall_time_s"]),
        "time_breakdown_s": {**run["elapsed"], "evaluate": keeper.eval_time},
        "resumed_from": run["resumed_from"],
        "command": args.command,
    }


def cli_args(argv=None, args_type=None, doc: str = __doc__, presets: dict | None = None):
    """``args_type`` (default :class:`Args`) from the command line ``argv`` (``doc`` the module's
    docstring), the env id's entry of ``presets`` (default :data:`PRESETS`) in the fields it
    leaves at their defaults."""
    import tyro

    args_type = args_type or Args
    args, defaults = tyro.cli(args_type, args=argv, description=doc.split("\n")[0]), args_type()
    preset = (PRESETS if presets is None else presets).get(args.env_id, {})
    return replace(args, **{k: v for k, v in preset.items() if getattr(args, k) == getattr(defaults, k)})


def cli(module: str, doc: str, args_type, train, argv=None, presets: dict | None = None) -> int:
    """``python -m agents.<module>`` (``doc`` its docstring): ``train`` on the ``args_type`` read
    by :func:`cli_args`; one line at the end."""
    from .cli import command_line, fail

    args = cli_args(argv, args_type, doc, presets)
    args.command = args.command or command_line(f"agents.{module}")
    try:
        meta = train(args)
    except ValueError as exc:
        fail(f"python -m agents.{module}", exc)
    m = meta["eval"]
    print(
        f"saved {args.out}: success {m['success_rate']:.3f}, objective ratio {m['mean_objective_ratio']:.3f} "
        f"(best at step {meta['best_step']} of {meta['timesteps']}), "
        f"wall time {meta['train_wall_time_s']:.1f} s, {meta['rl_env_steps_per_s']:.0f} env steps/s"
    )
    return 0


def main(argv=None) -> int:
    return cli("fast_ppo", __doc__, Args, train, argv)


if __name__ == "__main__":
    sys.exit(main())

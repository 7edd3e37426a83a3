"""Evaluate policies by the paper's measures: ``python -m agents.evaluate``.

    python -m agents.evaluate --policy expert --policy experiments/policies/norm \
        --objective norm --episodes 100 --seed 0 --json results.json
    python -m agents.evaluate --policy expert --env graspgym/ThreeFingerUncertain-v0 \
        --env-kwargs '{"mu_range": [0.2, 0.3]}'

``--env`` is any registered id (:data:`graspgym.ENV_IDS`); ``--env-kwargs``
a JSON object merged into the env's arguments (over ``--objective`` and
``--disturbance``; a saved policy's action mode goes over it). A saved
policy is a safe policy's stem (:mod:`agents.safe_policy`); SB3 zips and
RLlib checkpoints are pickles and load only with ``--trust-pickle``.

Per policy, over ``episodes`` seeded episodes (seeds ``seed, seed+1, ...``):

* ``success_rate``: fraction of episodes in which the object is held to the end;
* ``mean_objective_ratio``: the criterion's value for the commanded forces
  over the optimum for the same disturbance, averaged over steps;
* ``mean_mu_ratio`` / ``max_mu_ratio``: measured normalized friction
  ``|f_t| / (mu f_n)`` over loaded contacts and steps;
* ``mean_pose_error``: mean ``|(dx, dy)|`` [m]; ``mean_force_norm``: mean
  ``||f_cmd||`` [N]; ``mean_return``, ``mean_length``; ``episodes``;
* ``step_time_us``: the policy's mean inference time per step.

With ``per_episode`` (``--per-episode``) the metrics also hold
``per_episode``: one list entry per episode of ``success``, ``return``,
``length``, ``force_norm`` (the episode's mean ``||f_cmd||``),
``objective_ratio`` (its mean over the steps where the ratio is finite) and
``ratio_steps`` (how many those are), so that confidence intervals can
resample episodes: the step-weighted means above are
``sum(force_norm * length) / sum(length)`` and
``sum(objective_ratio * ratio_steps) / sum(ratio_steps)``.

The same seed gives the same numbers. With one ``--policy`` the JSON's top
level holds these keys; with several, one entry per policy.
"""

from __future__ import annotations

import inspect
import json
import sys
import time

import gymnasium as gym
import numpy as np
from gymnasium.envs.registration import load_env_creator
from gymnasium.vector import AutoresetMode

from graspgym import (
    ENV_IDS,  # importing graspgym registers the environments
    checks,
)
from graspgym.objectives import OBJECTIVES

from .cli import Parser, check_env_id, parse_env_kwargs, writable
from .policies import BASELINES, TRUST_FLAG, load_policy, policy_env_kwargs

__all__ = [
    "evaluate",
    "evaluate_vector",
    "vector_actor",
    "pooled_means",
    "evaluate_specs",
    "check_fits",
    "make_env",
    "parse_env_kwargs",
    "markdown_table",
    "main",
    "METRICS",
]

ENV_ID = "graspgym/ThreeFinger-v0"
METRICS = (
    "success_rate",
    "mean_objective_ratio",
    "mean_mu_ratio",
    "max_mu_ratio",
    "mean_pose_error",
    "mean_force_norm",
    "mean_return",
    "mean_length",
    "episodes",
    "step_time_us",
)


def _check_seed(seed) -> None:
    checks.whole("seed", seed, 0)  # the episodes' seeds: seed, seed + 1, ...


def evaluate(
    policy, env, episodes: int = 20, seed: int = 0, progress: bool = False, per_episode: bool = False
) -> dict:
    """Run ``episodes`` episodes of ``policy`` (anything with SB3's
    ``predict``) deterministically; return the metrics of the module docstring."""
    checks.whole("episodes", episodes, 1)
    _check_seed(seed)
    successes, returns, lengths = [], [], []
    ratios, mus, poses, forces = [], [], [], []
    infer, state = 0.0, None
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=episodes, desc="episodes", leave=False)
    for ep in range(episodes):
        obs, info = env.reset(seed=seed + ep)
        total, held, length, state = 0.0, True, 0, None
        while True:  # a recurrent policy's state carried, reset by episode_start (agents.memory)
            t0 = time.perf_counter()
            start = np.array([length == 0])
            action, state = policy.predict(obs, state=state, episode_start=start, deterministic=True)
            infer += time.perf_counter() - t0
            obs, reward, term, trunc, info = env.step(action)
            length += 1
            total += float(reward)
            ratios.append(info["objective_ratio"])
            mus.append(info["mu_ratio"])
            poses.append(float(np.hypot(*info["pose_error"][:2])))
            forces.append(float(np.linalg.norm(info["normal_forces"])))
            if term or trunc:
                held = not term
                break
        successes.append(held)
        returns.append(total)
        lengths.append(length)
        if bar is not None:
            bar.update()
    if bar is not None:
        bar.close()
    return _summary(successes, returns, lengths, ratios, mus, poses, forces, infer, per_episode)


def _summary(
    successes, returns, lengths, ratios, mus, poses, forces, infer: float, per_episode: bool = False
) -> dict:
    """The metrics of the module docstring from per-episode outcomes and per-step
    records (episode after episode, step after step)."""
    mus = np.array(mus, dtype=float)
    finite = np.isfinite(mus)
    out = {
        "success_rate": float(np.mean(successes)),
        "mean_objective_ratio": float(np.nanmean(ratios)),
        "mean_mu_ratio": float(mus[finite].mean()) if finite.any() else float("nan"),
        "max_mu_ratio": float(mus[finite].max()) if finite.any() else float("nan"),
        "mean_pose_error": float(np.mean(poses)),
        "mean_force_norm": float(np.mean(forces)),
        "mean_return": float(np.mean(returns)),
        "mean_length": float(np.mean(lengths)),
        "episodes": len(successes),
        "step_time_us": 1e6 * infer / max(int(np.sum(lengths)), 1),
    }
    if per_episode:
        out["per_episode"] = _episodes(successes, returns, lengths, ratios, forces)
    return out


def _episodes(successes, returns, lengths, ratios, forces) -> dict:
    """The per-episode lists of the module docstring from the step records."""
    ends = np.cumsum(lengths)[:-1]
    ratio_parts = np.split(np.asarray(ratios, dtype=float), ends)
    force_parts = np.split(np.asarray(forces, dtype=float), ends)
    steps = [int(np.isfinite(r).sum()) for r in ratio_parts]
    return {
        "success": [bool(x) for x in successes],
        "return": [float(x) for x in returns],
        "length": [int(x) for x in lengths],
        "force_norm": [float(f.mean()) for f in force_parts],
        "objective_ratio": [float(np.nanmean(r)) if k else float("nan") for r, k in zip(ratio_parts, steps)],
        "ratio_steps": steps,
    }


def pooled_means(per_episode: dict, index=None) -> dict:
    """``success_rate``, ``mean_force_norm`` and ``mean_objective_ratio`` (the
    step-weighted means) of the episodes ``index`` (default all; repeats
    count again: a bootstrap resample) of a ``per_episode`` record."""
    take = (lambda k: np.asarray(per_episode[k], dtype=float)) if index is None else (
        lambda k: np.asarray(per_episode[k], dtype=float)[..., index]
    )  # fmt: skip
    length, steps = take("length"), take("ratio_steps")
    ratio = np.where(steps > 0, take("objective_ratio"), 0.0)
    return {
        "success_rate": take("success").mean(-1),
        "mean_force_norm": (take("force_norm") * length).sum(-1) / length.sum(-1),
        "mean_objective_ratio": (ratio * steps).sum(-1) / np.maximum(steps.sum(-1), 1),
    }


def vector_actor(policy):
    """``act(observations) -> actions`` for :func:`evaluate_vector` from a
    policy with SB3's ``predict`` (deterministic), carrying its recurrent
    state and telling it where the episodes start (the first call: every
    sub-env runs one episode there)."""
    state, first = None, [True]

    def act(obs):
        nonlocal state
        start = np.full(len(obs), first[0])
        first[0] = False
        actions, state = policy.predict(obs, state, episode_start=start, deterministic=True)
        return actions

    return act


def evaluate_vector(act, venv, seed: int = 0, per_episode: bool = False) -> dict:
    """:func:`evaluate` with the episodes side by side: episode ``e`` (seed
    ``seed + e``) is sub-env ``e`` of ``venv``, a native vector env (full
    infos, ``NEXT_STEP`` autoreset) of as many sub-envs as episodes, and
    ``act(observations) -> actions`` acts on all of them at once. Sub-env
    ``e`` is the single env seeded ``seed + e``, so the metrics are
    :func:`evaluate`'s wherever ``act``'s rows are ``predict``'s actions."""
    _check_seed(seed)
    if not getattr(venv, "full_info", True) or venv.metadata.get("autoreset_mode") != AutoresetMode.NEXT_STEP:
        raise ValueError("venv must give full infos and autoreset NEXT_STEP")
    obs, _ = venv.reset(seed=seed)
    E = venv.num_envs
    alive, held = np.ones(E, bool), np.ones(E, bool)
    lengths, totals = np.zeros(E, np.int64), np.zeros(E)
    ratio, mu, pose, force = [], [], [], []
    infer = 0.0
    while alive.any():
        t0 = time.perf_counter()
        actions = act(obs)
        infer += time.perf_counter() - t0
        obs, reward, term, trunc, info = venv.step(actions)
        lengths += alive
        totals[alive] += reward[alive]
        ratio.append(info["objective_ratio"])
        mu.append(info["mu_ratio"])
        pose.append(np.hypot(info["pose_error"][:, 0], info["pose_error"][:, 1]))
        force.append(np.linalg.norm(info["normal_forces"], axis=1))
        held &= ~(term & alive)
        alive &= ~(term | trunc)
    episodes = [slice(0, n) for n in lengths.tolist()]

    def by_episode(rows):  # (T, E, ...) -> episode after episode, step after step
        stacked = np.stack(rows)
        return np.concatenate([stacked[steps, e] for e, steps in enumerate(episodes)])

    return _summary(
        held.tolist(), totals.tolist(), lengths.tolist(), by_episode(ratio), by_episode(mu),
        by_episode(pose), by_episode(force), infer * E, per_episode,
    )  # fmt: skip


def make_env(env_id: str = ENV_ID, **kwargs):
    """``gym.make(env_id, **kwargs)`` with bad ids and unknown arguments as ``ValueError``."""
    check_env_id(env_id)
    params = inspect.signature(load_env_creator(gym.spec(env_id).entry_point)).parameters
    unknown = sorted(set(kwargs) - set(params))
    if unknown:
        raise ValueError(f"unknown env arguments {unknown} for {env_id}; choose from {', '.join(params)}")
    try:
        return gym.make(env_id, **kwargs)
    except TypeError as exc:  # an argument of the wrong type
        raise ValueError(f"bad env arguments for {env_id}: {exc}") from None


def check_fits(policy, spec: str, env):
    """``policy`` (loaded from ``spec``) if it takes ``env``'s observations, else ``ValueError``."""
    space = getattr(getattr(policy, "model", policy), "observation_space", None)
    if space is not None and space.shape != env.observation_space.shape:
        env_id = env.spec.id if env.spec is not None else type(env.unwrapped).__name__
        raise ValueError(
            f"policy {spec!r} takes observations of shape {space.shape}, "
            f"{env_id} gives {env.observation_space.shape}"
        )
    return policy


def evaluate_specs(
    specs,
    objective="norm",
    episodes=20,
    seed=0,
    env_kwargs=None,
    progress=False,
    env_id=ENV_ID,
    trust_pickle=False,
    per_episode=False,
) -> dict:
    """Evaluate every policy in ``specs`` (names or policy paths) on fresh
    ``env_id`` envs with ``env_kwargs`` merged into the env's arguments;
    pickle-based policies only with ``trust_pickle``. Every policy is
    loaded and checked before the first episode runs."""
    _check_seed(seed)
    loaded = {}
    for spec in specs:
        kwargs = {"objective": objective, **(env_kwargs or {}), **policy_env_kwargs(spec)}
        env = make_env(env_id, **kwargs)
        loaded[spec] = check_fits(load_policy(spec, env, seed, trust_pickle), spec, env), env
    out = {}
    for spec, (policy, env) in loaded.items():
        out[spec] = evaluate(policy, env, episodes, seed, progress, per_episode)
        env.close()
    return out


_TABLE = (  # (metric, column header, format)
    ("success_rate", "success", "{:.3f}"),
    ("mean_objective_ratio", "objective ratio", "{:.3f}"),
    ("mean_mu_ratio", "mean mu/mu_s", "{:.3f}"),
    ("max_mu_ratio", "max mu/mu_s", "{:.3f}"),
    ("mean_pose_error", "pose error [mm]", "{:.2f}"),
    ("mean_force_norm", "force norm [N]", "{:.2f}"),
    ("step_time_us", "inference [us]", "{:.0f}"),
)


def markdown_table(results: dict) -> str:
    """The policies side by side."""
    lines = ["| policy | " + " | ".join(h for _, h, _ in _TABLE) + " |", "|---" * (len(_TABLE) + 1) + "|"]
    for name, r in results.items():
        scale = {"mean_pose_error": 1000.0}
        cells = [fmt.format(r[k] * scale.get(k, 1.0)) for k, _, fmt in _TABLE]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = Parser(prog="python -m agents.evaluate", description=__doc__.split("\n")[0])
    p.add_argument(
        "--policy",
        action="append",
        required=True,
        help=f"{', '.join(BASELINES)}, a safe policy's stem, or (with {TRUST_FLAG}) an SB3 zip or an RLlib "
        "checkpoint directory (repeatable)",
    )
    p.add_argument(TRUST_FLAG, action="store_true", help="load pickle-based policies (they can run code)")
    p.add_argument("--objective", choices=OBJECTIVES, default="norm")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--disturbance", default=None, help="disturbance process (default: the env's)")
    p.add_argument("--env", default=ENV_ID, help=f"env id: {', '.join(ENV_IDS)} (default {ENV_ID})")
    p.add_argument(
        "--env-kwargs", default=None, help="JSON object of env arguments, e.g. '{\"sensor_delay\": 5}'"
    )
    p.add_argument("--json", help="write the metrics as JSON")
    p.add_argument("--per-episode", action="store_true", help="the JSON also holds every episode's outcome")
    args = p.parse_args(argv)
    env_kwargs = {"disturbance": args.disturbance} if args.disturbance else {}
    try:
        json_path = None if args.json is None else writable(args.json)  # before the episodes, not after
        env_kwargs.update(parse_env_kwargs(args.env_kwargs))
        results = evaluate_specs(
            args.policy,
            args.objective,
            args.episodes,
            args.seed,
            env_kwargs,
            progress=True,
            env_id=args.env,
            trust_pickle=args.trust_pickle,
            per_episode=args.per_episode,
        )
    except ValueError as exc:
        print(f"{p.prog}: error: {exc}", file=sys.stderr)
        return 2
    print(markdown_table(results))
    if json_path is not None:
        payload = results[args.policy[0]] if len(args.policy) == 1 else results
        try:
            json_path.write_text(json.dumps(payload, indent=2))
        except OSError as exc:
            print(f"{p.prog}: error: cannot write {json_path}: {exc.strerror}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())

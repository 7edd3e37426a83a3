"""Soak test (not in CI): long runs of the environment and of the solver.

    python experiments/soak.py [--env-steps 1000000] [--solver-calls 1000000]
                               [--wrenches-per-grasp 10] [--seed 0] [--json PATH]

Part 1 steps ``graspgym/ThreeFinger-v0`` with uniformly random actions
(resets on termination or truncation) and counts non-finite observations,
observations outside the observation space and non-finite rewards. Part 2
solves random grasps from the property tests' domain (``tests/domain.py``):
a fresh :class:`graspgym.ForceSolver` per grasp, ``--wrenches-per-grasp``
wrenches each, and counts statuses, optimal answers with a non-finite
value, and exceptions. The resident set size (``VmRSS`` of
``/proc/self/status``) is read at the start and after 10%, 50% and 100% of
each part: one-off growth (imports, compiled kernels) lands before 10%, a
leak keeps growing after it.
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/domain.py

import graspgym as gg  # noqa: E402
from tests.domain import RngSource, random_case, random_wrench  # noqa: E402


def rss_mb() -> float:
    """Resident set size [MB] from /proc/self/status."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def soak_env(steps: int, seed: int) -> dict:
    env = gym.make("graspgym/ThreeFinger-v0")
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    space = env.observation_space
    counts = collections.Counter()
    t0 = time.perf_counter()
    marks = _marks(steps)
    for i in tqdm(range(steps), desc="env steps", mininterval=5.0):
        if i in marks:
            counts[f"rss_mb_at_{marks[i]}"] = round(rss_mb(), 1)
        obs, reward, term, trunc, _ = env.step(env.action_space.sample())
        counts["non_finite_obs"] += not np.all(np.isfinite(obs))
        counts["obs_outside_space"] += not space.contains(obs)
        counts["non_finite_reward"] += not np.isfinite(reward)
        if term or trunc:
            counts["episodes"] += 1
            obs, _ = env.reset()
            counts["non_finite_obs"] += not np.all(np.isfinite(obs))
    counts["seconds"] = round(time.perf_counter() - t0, 1)
    counts["rss_mb_at_100%"] = round(rss_mb(), 1)
    return dict(counts)


def _marks(total: int) -> dict[int, str]:
    """Where to read the RSS: after 10% and 50% (a one-off growth, such as
    compiling or importing, lands before 10%; a leak keeps growing)."""
    return {int(total * f): f"{int(f * 100)}%" for f in (0.1, 0.5) if int(total * f) < total}


def soak_solver(calls: int, per_grasp: int, seed: int) -> dict:
    src = RngSource(np.random.default_rng(seed))
    status = collections.Counter()
    counts = collections.Counter()
    t0 = time.perf_counter()
    bar = tqdm(total=calls, desc="solver calls", mininterval=5.0)
    done = 0
    marks = _marks(calls)
    while done < calls:
        grasp, wrench, objective, f_ref, cone_edges = random_case(src)
        solver = gg.ForceSolver(grasp, objective, f_ref, cone_edges)
        for j in range(min(per_grasp, calls - done)):
            if done in marks:
                counts[f"rss_mb_at_{marks[done]}"] = round(rss_mb(), 1)
            w = wrench if j == 0 else random_wrench(src, grasp)
            try:
                sol = solver.solve(w)
            except Exception as exc:  # the point of a soak: count, do not stop
                counts[f"exception {type(exc).__name__}"] += 1
                continue
            finally:
                done += 1
                bar.update(1)
            status[sol.status] += 1
            if sol.found:
                values = np.concatenate(
                    [sol.normal, np.ravel(sol.tangential), [sol.objective, sol.violation]]
                )
                counts["optimal_non_finite"] += not np.all(np.isfinite(values))
            if sol.status == "inaccurate":
                counts["inaccurate_usable"] += sol.usable
    bar.close()
    counts["seconds"] = round(time.perf_counter() - t0, 1)
    counts["rss_mb_at_100%"] = round(rss_mb(), 1)
    return {"status": dict(status), **counts}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env-steps", type=int, default=1_000_000, help="environment steps")
    ap.add_argument("--solver-calls", type=int, default=1_000_000, help="solver calls")
    ap.add_argument("--wrenches-per-grasp", type=int, default=10, help="solver calls per random grasp")
    ap.add_argument("--seed", type=int, default=0, help="seed of the env, the actions and the grasps")
    ap.add_argument("--json", default=None, help="also write the figures as JSON")
    args = ap.parse_args(argv)
    for name in ("env_steps", "solver_calls", "wrenches_per_grasp"):
        if getattr(args, name) < (1 if name == "wrenches_per_grasp" else 0):
            ap.error(f"--{name.replace('_', '-')} must be >= 0 (>= 1 per grasp), got {getattr(args, name)}")
    report = {"args": vars(args), "rss_mb_start": round(rss_mb(), 1)}
    report["env"] = soak_env(args.env_steps, args.seed)
    report["rss_mb_after_env"] = round(rss_mb(), 1)
    report["solver"] = soak_solver(args.solver_calls, args.wrenches_per_grasp, args.seed)
    report["rss_mb_end"] = round(rss_mb(), 1)
    print(json.dumps(report, indent=2))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Sampling throughput of RLlib env runners on a graspgym env (needs ray).

    python experiments/bench_rllib.py --env-runners 1 2 --envs-per-runner 1 4 --steps 4000 \
        --json experiments/results/bench_rllib.json

Reference, measured in the same run: ``gym.make_vec(env, E)`` stepped with
random actions in this process (no policy, no RLlib). Then, per number of
env runners R and envs per runner E: PPO's env runners (agents.rllib's config)
each sample ``--steps`` env steps with the policy, all runners in parallel;
reported are the total env steps per second and their ratio to the
reference for the same E. Startup (Ray, actors) is not timed; a 200-step
warm-up per runner is done first.
"""

from __future__ import annotations

import json
import os
import sys
import time

import gymnasium as gym

import graspgym  # noqa: F401 - registers the environments
from agents.cli import Parser, check_env_id, fail


def reference(env_id: str, num_envs: int, steps: int, seed: int = 0) -> float:
    """Env steps per second of ``gym.make_vec(env_id, num_envs)`` under random actions."""
    vec = gym.make_vec(env_id, num_envs=num_envs)
    vec.reset(seed=seed)
    vec.action_space.seed(seed)
    n = max(1, steps // num_envs)
    t0 = time.perf_counter()
    for _ in range(n):
        vec.step(vec.action_space.sample())
    dt = time.perf_counter() - t0
    vec.close()
    return n * num_envs / dt


def _steps(episodes) -> int:
    return sum(len(e) for e in episodes)


def rllib_sampling(env_id: str, runners: int, envs: int, steps: int, seed: int = 0) -> float:
    """Env steps per second of ``runners`` RLlib env runners sampling ``steps`` each, in parallel."""
    from agents.rllib import ppo_config

    algo = ppo_config(env_id, runners, envs, train_batch=steps, seed=seed).build_algo()
    group = algo.env_runner_group
    group.foreach_env_runner(lambda r: _steps(r.sample(num_timesteps=200)), local_env_runner=False)
    t0 = time.perf_counter()
    counts = group.foreach_env_runner(lambda r: _steps(r.sample(num_timesteps=steps)), local_env_runner=False)
    dt = time.perf_counter() - t0
    algo.stop()
    return sum(counts) / dt


def main(argv=None) -> int:
    p = Parser(prog="python experiments/bench_rllib.py", description=__doc__.split("\n")[0])
    p.add_argument("--env", default="graspgym/ThreeFinger-v0")
    p.add_argument("--env-runners", type=int, nargs="+", default=[1, 2])
    p.add_argument("--envs-per-runner", type=int, nargs="+", default=[4])
    p.add_argument("--steps", type=int, default=4000, help="env steps per runner per measurement")
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    try:
        check_env_id(args.env)
        if min(args.env_runners) < 1 or min(args.envs_per_runner) < 1 or args.steps < 1:
            raise ValueError("env runners, envs per runner and steps must be >= 1")
        import ray
    except (ValueError, ImportError) as exc:
        fail(p.prog, exc)
    from agents.rllib import SETUP_HOOK

    ray.init(
        address="local",
        runtime_env={"worker_process_setup_hook": SETUP_HOOK},
        num_cpus=max(args.env_runners) + 1,
        include_dashboard=False,
        log_to_driver=False,
        configure_logging=False,
        object_store_memory=200 * 2**20,
    )
    rows = []
    try:
        for envs in args.envs_per_runner:
            ref = reference(args.env, envs, args.steps)
            for runners in args.env_runners:
                sps = rllib_sampling(args.env, runners, envs, args.steps)
                rows.append(
                    {
                        "env_runners": runners,
                        "envs_per_runner": envs,
                        "env_steps_per_s": sps,
                        "reference_steps_per_s": ref,
                        "ratio": sps / ref,
                    }
                )
                print(
                    f"R={runners} E={envs}: {sps:.0f} env steps/s sampling "
                    f"(bare make_vec, E={envs}, one process: {ref:.0f}; ratio {sps / ref:.2f})",
                    flush=True,
                )
    finally:
        ray.shutdown()
    if args.json:
        payload = {"env": args.env, "steps": args.steps, "cpus": os.cpu_count(), "rows": rows}
        with open(args.json, "w") as fh:
            json.dump(payload, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())

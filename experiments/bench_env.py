"""Environment throughput: ThreeFinger-v0 against LunarLanderContinuous-v3.

    python experiments/bench_env.py [--steps 5000]

Single-process steps per second with default settings (shaping on, random
actions, resets included) for both environments in the same run, their
ratio, and vectorized throughput (gym.make_vec, sync and async) for 2 and 4
envs. LunarLander needs ``pip install "gymnasium[box2d]"``; without it the
reference is skipped.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict, dataclass

import gymnasium as gym

import graspgym  # noqa: F401


@dataclass
class Config:
    steps: int = 5000
    """environment steps per measurement"""
    seed: int = 0
    """seed of the envs and of the action sampler"""


def single(env_id: str, cfg: Config, **kwargs) -> tuple[float, float]:
    env = gym.make(env_id, **kwargs)
    env.reset(seed=cfg.seed)
    env.action_space.seed(cfg.seed)
    episodes = 0
    t0 = time.perf_counter()
    for _ in range(cfg.steps):
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            env.reset()
            episodes += 1
    sps = cfg.steps / (time.perf_counter() - t0)
    env.close()
    return sps, cfg.steps / max(episodes, 1)


def vector(env_id: str, n: int, mode: str, cfg: Config) -> float:
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode=mode)
    venv.reset(seed=cfg.seed)
    venv.action_space.seed(cfg.seed)
    steps = max(cfg.steps // n, 100)
    t0 = time.perf_counter()
    for _ in range(steps):
        venv.step(venv.action_space.sample())
    sps = steps * n / (time.perf_counter() - t0)
    venv.close()
    return sps


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--steps", type=int, default=Config.steps)
    p.add_argument("--json", default=None)
    args = p.parse_args()
    cfg = Config(steps=args.steps)
    results = {"config": asdict(cfg)}
    ours, length = single("graspgym/ThreeFinger-v0", cfg)
    results["three_finger_sps"], results["three_finger_mean_episode_length"] = ours, length
    print(f"ThreeFinger-v0            {ours:8.0f} steps/s  (random actions: episodes of {length:.1f} steps)")
    try:
        ref, ref_len = single("LunarLanderContinuous-v3", cfg)
    except gym.error.DependencyNotInstalled:
        ref = float("nan")
        print("LunarLanderContinuous-v3  skipped (pip install 'gymnasium[box2d]')")
    else:
        results["lunar_lander_sps"] = ref
        print(f"LunarLanderContinuous-v3  {ref:8.0f} steps/s  (episodes of {ref_len:.1f} steps)")
        print(f"ratio                     {ours / ref:8.2f}x")
        results["ratio"] = ours / ref
    holding, hold_len = single("graspgym/ThreeFinger-v0", cfg, action_mode="residual", residual_scale=0.01)
    results["three_finger_holding_sps"] = holding
    print(
        f"ThreeFinger-v0, holding   {holding:8.0f} steps/s  (residual mode, small random residuals; "
        f"episodes of {hold_len:.0f} steps)"
    )
    for mode in ("sync", "async"):
        for n in (2, 4):
            sps = vector("graspgym/ThreeFinger-v0", n, mode, cfg)
            results[f"vector_{mode}_{n}_sps"] = sps
            print(f"make_vec {mode:<5} x{n}         {sps:8.0f} steps/s")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)


if __name__ == "__main__":
    main()

"""Environment throughput against LunarLanderContinuous-v3, measured in the same run.

    python experiments/bench_env.py [--steps 6000] [--repeats 3] [--json out.json]

Every figure is environment steps per second with random actions, resets
included, the best of ``--repeats`` rounds (each round measures every
figure once, so all see the same spells of load on a shared machine; the
best run is the least disturbed), and its ratio to
``LunarLanderContinuous-v3``'s single env measured the same way in the same
run:

* the single env ``gym.make("graspgym/ThreeFinger-v0")``;
* the native vector env ``gym.make_vec(..., num_envs=N)`` for N = 1, 8, 64,
  256, and gymnasium's ``SyncVectorEnv`` (``vectorization_mode="sync"``) for
  N = 8, 64;
* the pymunk floor: the Chipmunk calls alone of one control step of a world
  (4 substeps: set the force and torque, step the space; the spring
  commands), on a batch of 64 worlds driven by random forces with resets,
  as steps per second, and each figure's share of it;
* ``RandomGrasp-v0``: the native vector env x64 (a new level every
  episode: the process's caches of levels and their solvers are emptied
  before each round, as training on unlimited levels meets them) with
  random actions, and again holding the optimum (each action commands the
  env's own residual base, the optimal forces for the sensed wrench: no
  policy's cost, episodes as long as a grasp that holds makes them, as
  training meets them once a policy holds); ThreeFinger-v0 x64 holding the
  optimum beside it;
* single-env ``reset()`` times (medians, the smallest of ``--repeats``
  rounds): RandomGrasp-v0 with a new level
  and with a level seen before, and beside them what a new level's reset
  costs at the least: ThreeFinger-v0's reset (no level: the same MDP
  bookkeeping, world reset and first optimum from a warmed-up solver) and
  a level's draw alone (:func:`graspgym.envs.levels.draw_level`, its
  generator included);
* SB3 rollout collection: ``PPO("MlpPolicy")`` collecting 16 envs' rollouts
  (``collect_rollouts``, the policy acting) through
  :class:`agents.vec_env.SB3VecEnv` over the native vector env and through
  ``make_vec_env``'s ``DummyVecEnv`` (each env in ``Monitor``), and through
  a free ``VecEnv`` (constant observations, no work: PPO's own share, so the
  ceiling of any adapter's ratio to ``DummyVecEnv``).

LunarLander needs Box2D (``pip install "gymnasium[box2d]"``); without it the
ratios are skipped.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict, dataclass

import gymnasium as gym
import numpy as np

import graspgym  # noqa: F401
from graspgym.envs.core import clear_level_caches
from graspgym.envs.levels import draw_level

ENV_ID = "graspgym/ThreeFinger-v0"
RANDOM_ID = "graspgym/RandomGrasp-v0"
REFERENCE = "LunarLanderContinuous-v3"


@dataclass
class Config:
    steps: int = 6000
    """environment steps per measurement"""
    repeats: int = 3
    """runs per measurement (the best is reported)"""
    seed: int = 0
    """seed of the envs and of the action sampler"""


def single(env_id: str, cfg: Config) -> float:
    env = gym.make(env_id)
    env.reset(seed=cfg.seed)
    env.action_space.seed(cfg.seed)
    actions = [env.action_space.sample() for _ in range(cfg.steps)]
    t0 = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    sps = cfg.steps / (time.perf_counter() - t0)
    env.close()
    return sps


def vector(n: int, cfg: Config, mode: str | None = None, env_id: str = ENV_ID, hold: bool = False) -> float:
    """Steps per second of ``n`` sub-envs, random actions or (``hold``) the optimum commanded."""
    kwargs = {} if mode is None else {"vectorization_mode": mode}
    if env_id == RANDOM_ID:  # every level new, in every round (module docstring)
        clear_level_caches()
    venv = gym.make_vec(env_id, num_envs=n, **kwargs)
    venv.reset(seed=cfg.seed)
    venv.action_space.seed(cfg.seed)
    steps = max(cfg.steps // n, 20)
    actions = [venv.action_space.sample() for _ in range(steps)]
    if hold:  # the action that commands the residual base (the optimum for the sensed wrench)
        core = venv.unwrapped.core
        actions = [None] * steps
    for a in actions[:3]:  # first calls compile and allocate
        venv.step(core.force_to_action(core.base, core.base) if hold else a)
    t0 = time.perf_counter()
    for a in actions:
        # autoreset: ended sub-envs restart on their next step
        venv.step(core.force_to_action(core.base, core.base) if hold else a)
    sps = steps * n / (time.perf_counter() - t0)
    venv.close()
    return sps


def level_resets(cfg: Config, resets: int = 200) -> dict:
    """Median wall time [us] of one single-env ``reset()`` (module
    docstring): RandomGrasp-v0 with a new level every time (``num_levels=0``,
    levels never seen in this process: drawn, the world rebuilt, the level's
    solver deferred, the first optimum solved) and with levels seen before
    (``num_levels=10`` after a warm-up that meets all ten); ThreeFinger-v0's;
    and the draw of a new level alone. Each is the smallest median of
    ``cfg.repeats`` rounds of ``resets`` (the least disturbed, as the rates)."""
    out: dict = {}
    for r in range(cfg.repeats):
        clear_level_caches()
        for name, env_id, kwargs in (
            ("RandomGrasp-v0, new level", RANDOM_ID, {"start_level": 10**7 + 7919 * cfg.seed + 10**6 * r}),
            ("RandomGrasp-v0, seen level", RANDOM_ID, {"num_levels": 10}),
            ("ThreeFinger-v0 (no level)", ENV_ID, {}),
        ):
            env = gym.make(env_id, **kwargs)
            env.reset(seed=cfg.seed + r)
            if "seen" in name:
                for _ in range(200):
                    env.reset()
            times = []
            for _ in range(resets):
                t0 = time.perf_counter()
                env.reset()
                times.append(time.perf_counter() - t0)
            out[name] = min(out.get(name, np.inf), float(np.median(times) * 1e6))
            env.close()
        times = []
        first = 2 * 10**7 + r * resets
        for k in range(first, first + resets):  # levels no env of this run has met
            t0 = time.perf_counter()
            draw_level(k)
            times.append(time.perf_counter() - t0)
        out["a level's draw alone"] = min(
            out.get("a level's draw alone", np.inf), float(np.median(times) * 1e6)
        )
    return out


def pymunk_floor(cfg: Config, n: int = 64) -> float:
    """Steps per second of the Chipmunk calls alone (module docstring)."""
    from pymunk._chipmunk import lib as cp

    from graspgym.envs.world import SPRING_ANCHOR, SPRING_STIFFNESS, BatchWorld

    world = BatchWorld(n)
    rng = np.random.default_rng(cfg.seed)
    steps = max(cfg.steps // n, 20)
    spent = 0.0
    set_rest, set_force, set_torque, step = (
        cp.cpDampedSpringSetRestLength,
        cp.cpBodySetForce,
        cp.cpBodySetTorque,
        cp.cpSpaceStep,
    )
    dt, substeps = world.dt, range(world.substeps)
    for _ in range(steps):
        F = rng.uniform(0.0, 6.0, (n, world.n))
        W = np.column_stack([rng.uniform(-2.0, 2.0, (n, 2)), np.zeros(n)])
        rest = (SPRING_ANCHOR + F / SPRING_STIFFNESS).tolist()
        wl = W.tolist()
        t0 = time.perf_counter()
        for k in range(n):
            b, s = world._body_h[k], world._space_h[k]
            for h, r in zip(world._spring_h[k], rest[k]):
                set_rest(h, r)
            force, mz = (wl[k][0], wl[k][1]), wl[k][2]
            for _ in substeps:
                set_force(b, force)
                set_torque(b, mz)
                step(s, dt)
        spent += time.perf_counter() - t0
        pose = np.array([[b.position.x, b.position.y, b.angle] for b in world.bodies])
        dropped = (np.hypot(pose[:, 0], pose[:, 1]) > 0.01) | (np.abs(pose[:, 2]) > 0.15)
        if dropped.any():
            world.reset(dropped)
    return steps * n / spent


def _free_vec_env(n: int):
    """An SB3 ``VecEnv`` of ``n`` envs with the env's spaces that does nothing:
    constant zero observations and rewards, no episode ends."""
    from stable_baselines3.common.vec_env import VecEnv

    probe = gym.make(ENV_ID)
    observation_space, action_space = probe.observation_space, probe.action_space
    probe.close()

    class FreeVecEnv(VecEnv):
        def __init__(self):
            super().__init__(n, observation_space, action_space)
            self._obs = np.zeros((n, *observation_space.shape), np.float32)
            self._rew, self._done = np.zeros(n, np.float32), np.zeros(n, bool)
            self._infos = [{} for _ in range(n)]

        def reset(self):
            return self._obs

        def step_async(self, actions):
            pass

        def step_wait(self):
            return self._obs, self._rew, self._done, self._infos

        def close(self):
            pass

        def get_attr(self, attr_name, indices=None):
            return [None] * n

        def set_attr(self, attr_name, value, indices=None):
            pass

        def env_method(self, method_name, *args, indices=None, **kwargs):
            return [None] * n

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * n

    return FreeVecEnv()


def sb3_rollouts(kind: str, cfg: Config, n: int = 16, n_steps: int = 128) -> float:
    """Steps per second of PPO's ``collect_rollouts`` over 16 envs
    (``kind``: ``adapter``, ``dummy`` or ``free``)."""
    import torch as th
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    from agents.vec_env import make_vec_env as native_vec_env

    th.set_num_threads(1)
    if kind == "adapter":
        venv = native_vec_env(ENV_ID, n_envs=n, seed=cfg.seed)
    elif kind == "free":
        venv = _free_vec_env(n)
    else:
        venv = make_vec_env(ENV_ID, n_envs=n, seed=cfg.seed)
    model = PPO("MlpPolicy", venv, n_steps=n_steps, device="cpu", seed=cfg.seed)
    rounds = max(cfg.steps // (n * n_steps), 1) + 1
    _, callback = model._setup_learn(rounds * n * n_steps, callback=None)
    callback.on_training_start(locals(), globals())
    spent = 0.0
    for r in range(rounds):
        t0 = time.perf_counter()
        model.collect_rollouts(model.env, callback, model.rollout_buffer, n_rollout_steps=n_steps)
        if r:  # the first round warms up
            spent += time.perf_counter() - t0
    venv.close()
    return (rounds - 1) * n * n_steps / spent


def measurements(cfg: Config) -> dict:
    """Every figure's measurement, by row name (module docstring)."""
    rows = {
        f"{REFERENCE} (single env)": lambda: single(REFERENCE, cfg),
        "pymunk floor (Chipmunk calls alone)": lambda: pymunk_floor(cfg),
        "ThreeFinger-v0 single env": lambda: single(ENV_ID, cfg),
    }
    for n in (1, 8, 64, 256):
        rows[f"native vector env x{n}"] = lambda n=n: vector(n, cfg)
    for n in (8, 64):
        rows[f"gymnasium SyncVectorEnv x{n}"] = lambda n=n: vector(n, cfg, "sync")
    rows["RandomGrasp-v0 native vector env x64"] = lambda: vector(64, cfg, env_id=RANDOM_ID)
    rows["RandomGrasp-v0 x64, holding the optimum"] = lambda: vector(64, cfg, env_id=RANDOM_ID, hold=True)
    rows["ThreeFinger-v0 x64, holding the optimum"] = lambda: vector(64, cfg, hold=True)
    rows["SB3 PPO rollouts x16, SB3VecEnv adapter"] = lambda: sb3_rollouts("adapter", cfg)
    rows["SB3 PPO rollouts x16, make_vec_env DummyVecEnv"] = lambda: sb3_rollouts("dummy", cfg)
    rows["SB3 PPO rollouts x16, a free VecEnv"] = lambda: sb3_rollouts("free", cfg)
    return rows


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--steps", type=int, default=Config.steps)
    p.add_argument("--repeats", type=int, default=Config.repeats)
    p.add_argument("--json", default=None)
    args = p.parse_args()
    cfg = Config(steps=args.steps, repeats=args.repeats)
    # round robin: every repeat measures every row once, so the reference and the
    # rest see the same spells of load on a shared machine; the best of each is kept
    todo, best = measurements(cfg), {}
    ref_name = f"{REFERENCE} (single env)"
    for _ in range(cfg.repeats):
        for name, fn in todo.items():
            try:
                best[name] = max(best.get(name, 0.0), fn())
            except gym.error.DependencyNotInstalled:
                best[name] = float("nan")
    if not np.isfinite(best[ref_name]):
        print(f"{REFERENCE} skipped (pip install 'gymnasium[box2d]'): no ratios")
    ref, floor = best[ref_name], best["pymunk floor (Chipmunk calls alone)"]
    rows = list(best.items())
    adapter = best["SB3 PPO rollouts x16, SB3VecEnv adapter"]
    dummy = best["SB3 PPO rollouts x16, make_vec_env DummyVecEnv"]
    print(f"{'':50s} {'steps/s':>9s} {'x ' + REFERENCE[:11]:>15s} {'of floor':>9s}")
    results = {"config": asdict(cfg), "rows": {}}
    for name, sps in rows:
        print(f"{name:50s} {sps:9.0f} {sps / ref:14.2f}x {sps / floor:8.0%}")
        results["rows"][name] = {
            "steps_per_s": sps,
            "ratio_to_reference": sps / ref,
            "share_of_floor": sps / floor,
        }
    free = best["SB3 PPO rollouts x16, a free VecEnv"]
    print(f"{'SB3 adapter / DummyVecEnv':50s} {adapter / dummy:9.2f}x")
    print(f"{'SB3 ceiling: free VecEnv / DummyVecEnv':50s} {free / dummy:9.2f}x")
    results["sb3_adapter_over_dummy"] = adapter / dummy
    results["sb3_free_over_dummy"] = free / dummy
    resets = level_resets(cfg)
    for name, us in resets.items():
        print(f"{'reset, ' + name + ' (median)':50s} {us:9.0f} us")
    results["reset_median_us"] = resets
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)


if __name__ == "__main__":
    main()

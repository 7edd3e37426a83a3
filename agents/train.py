"""Train a policy: ``python -m agents.train``.

    python -m agents.train --algo ppo --objective norm --timesteps 20000 --seed 0 \
        --out experiments/policies/norm.zip

Hyperparameters come from ``experiments/configs/{algo}_{objective}.yaml``
(RL-Zoo style; ``--config`` picks another file). The run:

1. warm start: behaviour cloning and DAgger from the optimal-force expert
   (:mod:`agents.imitation`), with a progress bar;
2. RL fine-tuning with stable-baselines3 for ``--timesteps`` steps (0 skips
   it), logging to TensorBoard and CSV under ``runs/<name>/``, with periodic
   evaluation by :func:`agents.evaluate.evaluate`; the best model (the clone
   included) is kept;
3. the best model is written to ``--out`` with a ``.json`` sidecar: the
   algorithm, env arguments, config, evaluation, training wall time and
   environment steps per second (and ``VecNormalize`` statistics beside it
   when ``normalize: true``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import gymnasium as gym
import yaml

import graspgym  # noqa: F401 - registers the environments
from graspgym.objectives import OBJECTIVES

from .assets import config_file
from .evaluate import ENV_ID, evaluate
from .expert import OptimalForceExpert
from .imitation import BCConfig, dagger
from .policies import ALGOS, NormalizedPolicy

__all__ = ["train", "main", "load_config"]


def load_config(algo: str, objective: str, path: str | None = None) -> dict:
    """The YAML config for ``algo`` and ``objective`` (or the file ``path``)."""
    try:
        file = Path(path) if path else config_file(f"{algo}_{objective}.yaml")
    except FileNotFoundError as exc:
        raise ValueError(str(exc)) from None
    if not file.exists():
        raise ValueError(f"no config file {file}")
    return yaml.safe_load(file.read_text()) or {}


def training_env(env_kwargs: dict, n_envs: int, seed: int):
    """The training ``VecEnv``: ``n_envs`` sub-envs of the native vector env
    (:class:`graspgym.envs.vector_env.GraspVectorEnv`) through :class:`agents.vec_env.SB3VecEnv`,
    sub-env ``i`` seeded ``seed + i``."""
    from .vec_env import make_vec_env

    return make_vec_env(ENV_ID, n_envs=n_envs, seed=seed, env_kwargs=env_kwargs)


def _score(metrics: dict) -> tuple:
    """Higher is better: success first, then closeness to the optimal forces."""
    return (round(metrics["success_rate"], 3), -metrics["mean_objective_ratio"])


def train(
    algo: str,
    objective: str,
    timesteps: int | None,
    seed: int,
    out: str,
    config: dict,
    log_dir: str = "runs",
    progress: bool = True,
) -> dict:
    import torch as th
    from stable_baselines3 import PPO, SAC, TD3
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecNormalize

    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r}; choose from {', '.join(ALGOS)}")
    if objective not in OBJECTIVES:
        raise ValueError(f"unknown objective {objective!r}; choose from {', '.join(OBJECTIVES)}")
    th.manual_seed(seed)
    th.set_num_threads(max(1, int(config.get("torch_threads", 1))))
    env_kwargs = {"objective": objective, **config.get("env", {})}
    timesteps = int(config.get("timesteps", 0) if timesteps is None else timesteps)
    name = f"{algo}_{objective}_seed{seed}"
    run_dir = Path(log_dir) / name
    run_dir.mkdir(parents=True, exist_ok=True)
    venv = training_env(env_kwargs, int(config.get("n_envs", 1)), seed)
    if config.get("normalize"):
        venv = VecNormalize(venv, norm_reward=False)
    cls = {"ppo": PPO, "sac": SAC, "td3": TD3}[algo]
    model = cls("MlpPolicy", venv, seed=seed, verbose=0, device="cpu", **config.get("algo_kwargs", {}))
    formats = ["csv"] + (["tensorboard"] if _has_tensorboard() else [])
    model.set_logger(configure(str(run_dir), formats))

    eval_env = gym.make(ENV_ID, **env_kwargs)
    eval_cfg = config.get("eval", {})
    eval_episodes, eval_seed = int(eval_cfg.get("episodes", 20)), int(eval_cfg.get("seed", 1000))
    t_start = time.perf_counter()

    bc_env = gym.make(ENV_ID, **env_kwargs)
    bc_cfg = BCConfig(**config.get("bc", {}))
    normalizer = venv if config.get("normalize") else None
    errors = dagger(
        model, bc_env, OptimalForceExpert(bc_env), bc_cfg, seed=seed, progress=progress, normalizer=normalizer
    )
    acting = NormalizedPolicy(model, venv) if normalizer is not None else model
    bc_time = time.perf_counter() - t_start
    best = {"metrics": evaluate(acting, eval_env, eval_episodes, eval_seed), "step": 0}
    out_path = Path(out)
    out_path.parent.mkdir(parents=True, exist_ok=True)

    def save_best() -> None:  # the model and, when used, the normalization it was evaluated with
        model.save(out_path)
        if normalizer is not None:
            venv.save(str(out_path.with_suffix(".vecnormalize.pkl")))

    save_best()
    model.logger.record("eval/success_rate", best["metrics"]["success_rate"])
    model.logger.record("eval/mean_objective_ratio", best["metrics"]["mean_objective_ratio"])
    model.logger.dump(0)

    class KeepBest(BaseCallback):
        def __init__(self, every: int):
            super().__init__()
            self.every = every
            self.next = every

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next:
                self.next += self.every
                m = evaluate(acting, eval_env, eval_episodes, eval_seed)
                self.logger.record("eval/success_rate", m["success_rate"])
                self.logger.record("eval/mean_objective_ratio", m["mean_objective_ratio"])
                if _score(m) > _score(best["metrics"]):
                    best.update(metrics=m, step=self.num_timesteps)
                    save_best()
            return True

    rl_time, rl_sps = 0.0, float("nan")
    if timesteps > 0:
        t0 = time.perf_counter()
        model.learn(
            total_timesteps=timesteps,
            callback=KeepBest(int(eval_cfg.get("freq", 10000))),
            progress_bar=progress and _has_rich(),
        )
        rl_time = time.perf_counter() - t0
        rl_sps = timesteps / rl_time
        final = evaluate(acting, eval_env, eval_episodes, eval_seed)
        if _score(final) > _score(best["metrics"]):
            best.update(metrics=final, step=timesteps)
            save_best()
    wall = time.perf_counter() - t_start
    meta = {
        "algo": algo,
        "objective": objective,
        "seed": seed,
        "env_kwargs": env_kwargs,
        "config": config,
        "timesteps": timesteps,
        "bc_action_mse": errors,
        "best_step": best["step"],
        "eval": best["metrics"],
        "train_wall_time_s": wall,
        "bc_wall_time_s": bc_time,
        "bc_env_steps": bc_cfg.expert_steps + bc_cfg.dagger_iterations * bc_cfg.dagger_steps,
        "rl_wall_time_s": rl_time,
        "rl_env_steps_per_s": rl_sps,
        "command": " ".join(["python -m agents.train", *sys.argv[1:]])
        if sys.argv[0].endswith("train.py")
        else "",
    }
    out_path.with_suffix(".json").write_text(json.dumps(meta, indent=2, default=float))
    model.logger.close()
    for env in (venv, eval_env, bc_env):
        env.close()
    return meta


def _has_tensorboard() -> bool:
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        return False
    return True


def _has_rich() -> bool:
    try:
        import rich  # noqa: F401
        import tqdm  # noqa: F401
    except ImportError:
        return False
    return True


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m agents.train", description=__doc__.split("\n")[0])
    p.add_argument("--algo", choices=ALGOS, default="ppo")
    p.add_argument("--objective", choices=OBJECTIVES, default="norm")
    p.add_argument("--timesteps", type=int, default=None, help="RL fine-tuning steps (default: the config's)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="model path (default: experiments/policies/<objective>.zip)")
    p.add_argument(
        "--config", default=None, help="YAML config (default: experiments/configs/<algo>_<objective>.yaml)"
    )
    p.add_argument("--log-dir", default="runs")
    args = p.parse_args(argv)
    try:
        config = load_config(args.algo, args.objective, args.config)
    except ValueError as exc:
        print(f"agents.train: error: {exc}", file=sys.stderr)
        return 2
    out = args.out or f"experiments/policies/{args.objective}.zip"
    meta = train(args.algo, args.objective, args.timesteps, args.seed, out, config, args.log_dir)
    m = meta["eval"]
    print(
        f"saved {out}: success {m['success_rate']:.3f}, objective ratio {m['mean_objective_ratio']:.3f}, "
        f"wall time {meta['train_wall_time_s']:.0f} s (best at step {meta['best_step']})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""PPO on Ray RLlib (new API stack) over graspgym's envs: ``python -m agents.rllib``.

    python -m agents.rllib --env graspgym/ThreeFinger-v0 --iterations 20 --env-runners 2 --out runs/rllib

On a cluster (``ray start --head`` on one machine, ``ray start --address
HEAD:6379`` on the others, graspgym installed on each), the same command with
``--address auto`` joins it; without ``--address`` a new local Ray instance
is started (even when a cluster is running).

Every Ray worker imports graspgym when it starts (``worker_process_setup_hook``
registers the Gymnasium ids), so each env runner builds its envs with
``gym.make_vec`` on the id itself: the id's native vector env where it has a
``vector_entry_point``, else Gymnasium's ``SyncVectorEnv`` over
``--envs-per-runner`` copies (RLlib's per-step cost, about 3 ms here, is
shared by the runner's envs: more envs per runner sample faster). The learner
runs in this process.

Writes under ``--out``: ``checkpoint/`` (RLlib's: algorithm, learner,
RLModule), ``checkpoint.json`` (env id and arguments, read when evaluating)
and ``summary.json``: ``env_steps_sampled``, ``episode_return_mean`` (of the
last iteration), ``iterations``, ``wall_time_s`` (of the training
iterations), ``env_steps_per_s`` (sampled steps over that wall time, learner
updates included; ``experiments/bench_rllib.py`` times sampling alone), the
config and one record per iteration. Evaluate the checkpoint by the paper's measures with
``python -m agents.evaluate --policy DIR/checkpoint`` (:class:`RLlibPolicy`:
SB3-style ``predict``, the Gaussian's mean as the deterministic action).
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from .cli import Parser, check_counts, check_env_id, command_line, fail, require

__all__ = ["ppo_config", "train_rllib", "RLlibPolicy", "is_checkpoint", "main"]

SETUP_HOOK = "graspgym.envs.register_envs"


def _need_ray() -> None:
    require("RLlib", "rllib", "ray", "ray.rllib", note=" (in its own venv: Ray pins gymnasium)")


def ppo_config(
    env_id: str,
    env_runners: int = 2,
    envs_per_runner: int = 4,
    train_batch: int = 4000,
    minibatch: int = 500,
    epochs: int = 10,
    env_kwargs: dict | None = None,
    seed: int = 0,
):
    """RLlib's PPOConfig (new API stack) for ``env_id``; the env runners call
    ``gym.make_vec(env_id, envs_per_runner, **env_kwargs)``."""
    import gymnasium as gym
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    check_env_id(env_id)
    check_counts(
        env_runners=(env_runners, 0),
        envs_per_runner=(envs_per_runner, 1),
        train_batch=(train_batch, 1),
        minibatch=(minibatch, 1),
        epochs=(epochs, 1),
        seed=(seed, 0),
    )
    native = gym.spec(env_id).vector_entry_point is not None
    return (
        PPOConfig()
        .api_stack(enable_rl_module_and_learner=True, enable_env_runner_and_connector_v2=True)
        .environment(env=env_id, env_config=dict(env_kwargs or {}))
        .env_runners(
            num_env_runners=env_runners,
            num_envs_per_env_runner=envs_per_runner,
            gym_env_vectorize_mode="vector_entry_point" if native else "sync",
            num_cpus_per_env_runner=1,
        )
        .learners(num_learners=0)
        .training(
            train_batch_size_per_learner=train_batch,
            minibatch_size=min(minibatch, train_batch),
            num_epochs=epochs,
            lr=3e-4,
            gamma=0.99,
        )
        .rl_module(model_config=DefaultModelConfig(fcnet_hiddens=[128, 128]))
        .debugging(seed=seed, log_level="ERROR")
    )


def _get(result: dict, *path, default=math.nan):
    for key in path:
        if not isinstance(result, dict) or key not in result:
            return default
        result = result[key]
    return result


def train_rllib(
    env_id: str,
    iterations: int,
    env_runners: int,
    out: str,
    *,
    address: str | None = None,
    envs_per_runner: int = 4,
    train_batch: int = 4000,
    minibatch: int = 500,
    epochs: int = 10,
    env_kwargs: dict | None = None,
    seed: int = 0,
) -> dict:
    """Train ``iterations`` PPO iterations; write the checkpoint and the
    summary under ``out``; return the summary."""
    _need_ray()
    import ray

    if iterations < 1:
        raise ValueError(f"iterations must be >= 1, got {iterations}")
    config = ppo_config(
        env_id, env_runners, envs_per_runner, train_batch, minibatch, epochs, env_kwargs, seed
    )
    out_dir = Path(out).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    runtime_env = {"worker_process_setup_hook": SETUP_HOOK}
    local = {} if address else {"num_cpus": env_runners + 1, "object_store_memory": 200 * 2**20}
    ray.init(
        address=address or "local",  # "local": a new instance, never a cluster found by chance
        runtime_env=runtime_env,
        include_dashboard=False,
        log_to_driver=False,
        configure_logging=False,
        **local,
    )
    try:
        algo = config.build_algo()
        history = []
        t0 = time.perf_counter()
        for i in range(iterations):
            t_iter = time.perf_counter()
            result = algo.train()
            history.append(
                {
                    "iteration": i + 1,
                    "env_steps_sampled": int(
                        _get(result, "env_runners", "num_env_steps_sampled_lifetime", default=0)
                    ),
                    "episode_return_mean": float(_get(result, "env_runners", "episode_return_mean")),
                    "wall_time_s": time.perf_counter() - t_iter,
                }
            )
        wall = time.perf_counter() - t0
        checkpoint = out_dir / "checkpoint"
        algo.save_to_path(str(checkpoint))
        algo.stop()
    finally:
        ray.shutdown()
    last = history[-1]
    summary = {
        "env_id": env_id,
        "env_kwargs": dict(env_kwargs or {}),
        "iterations": iterations,
        "env_steps_sampled": last["env_steps_sampled"],
        "episode_return_mean": last["episode_return_mean"],
        "wall_time_s": wall,
        "env_steps_per_s": last["env_steps_sampled"] / wall,
        "env_runners": env_runners,
        "envs_per_runner": envs_per_runner,
        "train_batch": train_batch,
        "minibatch": minibatch,
        "epochs": epochs,
        "seed": seed,
        "address": address or "local",
        "checkpoint": str(checkpoint),
        "history": history,
        "command": command_line("agents.rllib"),
    }
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    sidecar = {"algo": "rllib-ppo", "env_id": env_id, "env_kwargs": summary["env_kwargs"]}
    checkpoint.with_suffix(".json").write_text(json.dumps(sidecar, indent=2))
    return summary


def is_checkpoint(path) -> bool:
    """Whether ``path`` is an RLlib algorithm checkpoint directory."""
    return (Path(path) / "rllib_checkpoint.json").is_file()


class RLlibPolicy:
    """The RLModule of an RLlib PPO checkpoint, with SB3's ``predict``: the
    action distribution's mode (the Gaussian's mean) when deterministic,
    clipped to the action box ``[-1, 1]`` as RLlib's env runner does."""

    def __init__(self, checkpoint):
        if not is_checkpoint(checkpoint):
            raise ValueError(
                f"{str(checkpoint)!r} is not an RLlib checkpoint directory (no rllib_checkpoint.json)"
            )
        _need_ray()
        from ray.rllib.core import (
            COMPONENT_LEARNER,
            COMPONENT_LEARNER_GROUP,
            COMPONENT_RL_MODULE,
            DEFAULT_MODULE_ID,
        )
        from ray.rllib.core.rl_module.rl_module import RLModule

        parts = (COMPONENT_LEARNER_GROUP, COMPONENT_LEARNER, COMPONENT_RL_MODULE, DEFAULT_MODULE_ID)
        import torch

        torch.set_num_threads(1)  # one observation per call: a single thread is ~10x faster on 2 cores
        self.module = RLModule.from_checkpoint(Path(checkpoint).resolve().joinpath(*parts))
        self.module.eval()
        self.observation_space = self.module.observation_space  # agents.evaluate checks its shape
        self.dist_cls = self.module.get_inference_action_dist_cls()

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        import torch

        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        with torch.no_grad():
            out = self.module.forward_inference({"obs": torch.as_tensor(obs[None] if single else obs)})
            dist = self.dist_cls.from_logits(out["action_dist_inputs"])
            action = (dist.to_deterministic() if deterministic else dist).sample().numpy()
        action = np.clip(action, -1.0, 1.0).astype(np.float32)
        return (action[0] if single else action), None


def main(argv=None) -> int:
    p = Parser(prog="python -m agents.rllib", description=__doc__.split("\n")[0])
    p.add_argument("--env", required=True, help="Gymnasium id, e.g. graspgym/ThreeFinger-v0")
    p.add_argument("--iterations", type=int, required=True)
    p.add_argument("--env-runners", type=int, default=2, help="Ray actors sampling in parallel")
    p.add_argument("--envs-per-runner", type=int, default=4, help="num_envs of each runner's gym.make_vec")
    p.add_argument("--address", default=None, help="a running Ray cluster ('auto'); default: a local Ray")
    p.add_argument("--out", required=True, help="directory for the checkpoint and summary.json")
    p.add_argument("--objective", default=None, help="the env's criterion (default: the env's)")
    p.add_argument("--train-batch", type=int, default=4000, help="env steps per iteration")
    p.add_argument("--minibatch", type=int, default=500)
    p.add_argument("--epochs", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    env_kwargs = {"objective": args.objective} if args.objective else {}
    try:
        _need_ray()
        check_env_id(args.env)
        if args.objective:
            from graspgym.objectives import OBJECTIVES

            if args.objective not in OBJECTIVES:
                raise ValueError(f"unknown objective {args.objective!r}; choose from {', '.join(OBJECTIVES)}")
        s = train_rllib(
            args.env,
            args.iterations,
            args.env_runners,
            args.out,
            address=args.address,
            envs_per_runner=args.envs_per_runner,
            train_batch=args.train_batch,
            minibatch=args.minibatch,
            epochs=args.epochs,
            env_kwargs=env_kwargs,
            seed=args.seed,
        )
    except ValueError as exc:
        fail(p.prog, exc)
    print(
        f"{s['iterations']} iterations, {s['env_steps_sampled']} env steps in {s['wall_time_s']:.1f} s "
        f"({s['env_steps_per_s']:.0f} steps/s), "
        f"episode return {s['episode_return_mean']:.2f}; "
        f"checkpoint {s['checkpoint']}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

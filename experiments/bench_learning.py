"""Learning at the environment's speed: ``python experiments/bench_learning.py``.

    python experiments/bench_learning.py                   # the full run (about 20 minutes here)
    python experiments/bench_learning.py --quick           # a smoke run (about 2 minutes)
    python experiments/bench_learning.py --sbx-python /path/to/venv/bin/python   # sbx too

In one run, so that ratios within it count:

1. **env alone**: env steps/s of the native vector env under random actions,
   in this process (64 and 256 sub-envs), and in 1 and ``--workers`` worker
   processes (:mod:`graspgym.envs.shards`, 256 sub-envs) alternately for 3
   rounds, one message per step and 32 steps per call (the learner's way);
   the speed-up is the median of the rounds' ratios, the load average is
   next to each figure;
2. **learner throughput**: env steps/s end to end (collection and updates,
   no evaluation) of SB3 PPO on SB3's ``make_vec_env`` (``DummyVecEnv``) and
   on :class:`agents.vec_env.SB3VecEnv` with the shipped scratch
   hyperparameters (``rlzoo_scratch.yml``: 8 envs x 64 steps, batch 256,
   10 epochs, gamma 0.8, ``VecNormalize``), SB3 PPO on ``SB3VecEnv`` with the fast
   path's batch (64 envs x 32 steps, 8 minibatches, 5 epochs: half the
   gradient work per env step of the scratch ones, and gamma 0.9), sbx's PPO on
   the same (``--sbx-python``: a venv with ``sbx-rl`` and graspgym), and the
   fast path (:mod:`agents.fast_ppo`) with the scratch hyperparameters in one
   process, and with its own in one process, on ``--workers``, and
   collecting during the update (``--overlap``) on 1 and ``--workers``, for
   ``--rounds`` rounds (3), each starting with the baseline (DummyVecEnv):
   a learner's figure is the median over the rounds of its ratio to its
   round's baseline, the load averages beside it;
3. **time to quality**: the default from-scratch command
   (``agents.train --algo ppo --warm-start none``, the fast path) for
   ``--seeds`` training seeds, and the same on ``--workers`` with ``--overlap``
   (the fastest throughput, its policy one update behind), each stopped by its own rule (300 episodes
   from seed 1000 at success >= 0.995 and objective ratio <= 1.08) and
   counted when :func:`agents.evaluate.evaluate` on 100 other episodes (from
   seed 0) gives success >= 0.99 and ratio <= 1.10; its time is the run's
   whole wall time. SB3 PPO on ``SB3VecEnv`` with the same batch, initial
   mean action and evaluation, stopped at 0.99 and 1.10 on 100 episodes
   from seed 1000, runs ``--sb3-seeds`` seeds for comparison
   (``--sb3-budget`` env steps at most);
4. **variants**: the default command on Blind, Delay and Uncertain (each
   with its preset, :data:`agents.fast_ppo.PRESETS`) for ``--variant-seeds``
   training seeds (3), ``--variant-budget`` env steps (500k: Uncertain needs
   more than 250k), stopped at the expert's success rate on the stopping
   rule's 300 episodes and counted when it matches the expert's on the
   check's 100.

Writes ``bench_learning.json`` and ``bench_learning.md`` under ``--out``
(``experiments/results/learning``), the trained policies under ``--work``
(``runs/bench_learning``): a rerun with the same ``--work`` resumes an
unfinished training from its checkpoint and reuses a finished one (its
sidecar's figures), so use a fresh one for fresh timings. Bad input (an unknown ``--only``
part, ``--workers`` below 1 or above the cores, a ``--budget`` or
``--variant-budget`` that cannot reach an evaluation) is one line and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # this checkout's packages first
import gymnasium as gym  # noqa: E402
from gymnasium.vector import AutoresetMode  # noqa: E402

import graspgym  # noqa: E402, F401 - registers the environments
from graspgym.envs.shards import max_workers  # noqa: E402

ENV_ID = "graspgym/ThreeFinger-v0"
VARIANTS = (
    "graspgym/ThreeFingerBlind-v0",
    "graspgym/ThreeFingerDelay-v0",
    "graspgym/ThreeFingerUncertain-v0",
)
PARTS = ("env", "throughput", "quality", "variants")
SCRATCH = dict(  # rlzoo_scratch.yml, as SB3 keywords
    n_steps=64, batch_size=256, n_epochs=10, gamma=0.8, gae_lambda=0.8, clip_range=0.2, ent_coef=0.0
)
FAST_BATCH = dict(n_envs=64, n_steps=32, batch_size=256, n_epochs=5)  # agents.fast_ppo.Args' defaults


def env_speed(num_envs: int, workers: int | None, seconds: float, per_call: int = 1) -> float:
    """Env steps/s under uniform random actions (same-step autoreset, learner infos): one
    :meth:`step` per message, or (``per_call`` > 1) ``per_call`` steps per call on every shard."""
    from graspgym.envs.shards import random_steps

    kwargs = {} if workers is None else {"workers": workers}
    env = gym.make_vec(ENV_ID, num_envs, autoreset_mode=AutoresetMode.SAME_STEP, full_info=False, **kwargs)
    try:
        env.reset(seed=0)
        rng = np.random.default_rng(0)
        actions = [rng.uniform(-1, 1, (num_envs, 3)) for _ in range(16)]
        for a in actions[:4]:  # warm up
            env.step(a)
        steps, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            if per_call == 1:
                env.step(actions[steps % 16])
                steps += num_envs
            elif workers is None:
                steps += random_steps(env, 0, num_envs, per_call, steps)
            else:
                env.call_async(random_steps, per_call, steps)
                steps += sum(env.call_wait())
        return steps / (time.perf_counter() - t0)
    finally:
        env.close()


def _sb3_model(kind: str, seed: int, n_envs: int, params: dict, algo_module=None):
    """PPO (SB3's, or ``algo_module``'s) on ``VecNormalize`` over SB3's DummyVecEnv or SB3VecEnv."""
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.vec_env import make_vec_env

    if kind == "dummy":
        venv = sb3_make_vec_env(ENV_ID, n_envs=n_envs, seed=seed)
    else:
        venv = make_vec_env(ENV_ID, n_envs=n_envs, seed=seed)
    venv = VecNormalize(venv, norm_obs=True, norm_reward=False)
    if algo_module is None:
        from stable_baselines3 import PPO
    else:
        PPO = algo_module.PPO  # noqa: N806
    start = 1e-3
    return PPO(
        "MlpPolicy",
        venv,
        learning_rate=lambda progress: start * progress,
        policy_kwargs={"net_arch": [64, 64], "log_std_init": -1.0},
        seed=seed,
        verbose=0,
        **({"device": "cpu"} if algo_module is None else {}),
        **params,
    )


def sb3_throughput(kind: str, n_envs: int, params: dict, steps: int) -> dict:
    import torch

    torch.set_num_threads(1)
    model = _sb3_model(kind, 0, n_envs, params)
    t0 = time.perf_counter()
    model.learn(steps)
    wall = time.perf_counter() - t0
    model.get_env().close()
    return {
        "env_steps": int(model.num_timesteps),
        "wall_time_s": wall,
        "env_steps_per_s": model.num_timesteps / wall,
    }


def sbx_throughput(python: str, steps: int) -> dict:
    """sbx's PPO in the venv of ``python`` (this script, run there with ``--sbx-worker``)."""
    done = subprocess.run(
        [python, __file__, "--sbx-worker", str(steps)], capture_output=True, text=True, timeout=1800
    )
    if done.returncode != 0:
        return {"error": done.stderr.strip().splitlines()[-1] if done.stderr.strip() else "failed"}
    return json.loads(done.stdout.strip().splitlines()[-1])


def _sbx_worker(steps: int) -> None:
    import jax
    import sbx

    p = {**FAST_BATCH}
    model = _sb3_model("native", 0, p.pop("n_envs"), {**SCRATCH, **p}, algo_module=sbx)
    model.learn(min(steps, 4096))  # compiles the update
    t0 = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    wall = time.perf_counter() - t0
    print(
        json.dumps(
            {"env_steps": steps, "wall_time_s": wall, "env_steps_per_s": steps / wall, "jax": jax.__version__}
        )
    )


def fast_throughput(steps: int, workers: int, out: Path, overlap: bool = False, **more) -> dict:
    """The fast path's env steps/s over collection and updates (``more``: other Args fields)."""
    from agents.fast_ppo import Args, train

    args = Args(total_timesteps=steps, eval_freq=steps, eval_episodes=1, early_stop=False, workers=workers)
    args.overlap = overlap
    for key, value in more.items():
        setattr(args, key, value)
    tag = f"w{workers}{'_overlap' if overlap else ''}{'_scratch' if more else ''}"
    args.out = str(out / f"throughput_{tag}" / "policy")
    args.checkpoint_freq = 0  # a fresh run each time
    meta = train(args)
    t = meta["time_breakdown_s"]
    learn = t["collect"] + t["update"]
    return {
        "env_steps": meta["timesteps"],
        "wall_time_s": learn,
        "env_steps_per_s": meta["timesteps"] / learn,
        **t,
    }


def _final_check(stem: str, env_id: str, episodes: int = 100, seed: int = 0) -> dict:
    from agents.evaluate import evaluate_specs

    m = evaluate_specs([stem], "norm", episodes, seed, env_id=env_id)[stem]
    return {k: m[k] for k in ("success_rate", "mean_objective_ratio", "mean_force_norm")}


def _run_summary(meta: dict, check: dict, target: tuple) -> dict:
    """A training's figures: it reached the quality when it stopped at its own target and the check
    on 100 other episodes reaches ``target``; its time to quality is then its whole wall time."""
    from agents.best import reached

    ok = bool(meta.get("stopped_at_target")) and reached(check, target)
    return {
        "seed": meta["seed"],
        "reached": ok,
        "stopped_at_target": bool(meta.get("stopped_at_target")),
        "time_to_target_s": meta["train_wall_time_s"] if ok else None,
        "steps_to_target": meta["timesteps"] if ok else None,
        "train_wall_time_s": meta["train_wall_time_s"],
        "env_steps": meta["timesteps"],
        "rl_env_steps_per_s": meta["rl_env_steps_per_s"],
        "best": {
            k: meta["eval"][k]
            for k in ("success_rate", "mean_objective_ratio", "episodes")
            if k in meta["eval"]
        },
        "check": check,
    }


def fast_quality(
    env_id: str,
    seeds: int,
    budget: int,
    workers: int,
    out: Path,
    target: tuple,
    stop: dict | None = None,
    overlap: bool = False,
) -> list[dict]:
    """The default command's training (agents.train.train_fast) per seed, stopped at ``stop``
    (``target_success`` / ``target_ratio``; default: the fast path's), then the check of ``target``;
    with ``overlap``, on ``workers`` collecting during the update."""
    from agents.train import train_fast

    runs, more = [], {**(stop or {}), "overlap": overlap}
    for seed in range(seeds):
        tag = f"fast_w{workers}_overlap_seed{seed}" if overlap else f"fast_seed{seed}"
        stem = out / "quality" / env_id.split("/")[-1] / tag
        meta = train_fast("norm", budget, seed, stem, env_id=env_id, workers=workers, **more)
        runs.append(_run_summary(meta, _final_check(str(stem), env_id), target))
        print(f"  fast {env_id} seed {seed}: {runs[-1]}", flush=True)
    return runs


def sb3_quality(seeds: int, budget: int, out: Path, target: tuple) -> list[dict]:
    """SB3 PPO on SB3VecEnv with the fast path's batch, initial mean action, evaluation
    (100 episodes side by side from seed 1000, every 20k env steps) and early stop."""
    import torch

    from agents.best import BestKeeper
    from agents.evaluate import evaluate_vector
    from agents.fast_ppo import Args
    from agents.policies import NormalizedPolicy
    from agents.safe_policy import from_sb3, write_sidecar

    torch.set_num_threads(1)
    fast = dict(FAST_BATCH)
    n_envs = fast.pop("n_envs")
    runs = []
    for seed in range(seeds):
        t0 = time.perf_counter()
        model = _sb3_model("native", seed, n_envs, {**SCRATCH, **fast})
        with torch.no_grad():
            model.policy.action_net.bias.fill_(Args.action_init)
        acting = NormalizedPolicy(model, model.get_vec_normalize_env())
        venv = gym.make_vec(ENV_ID, 100, objective="norm")
        stem = out / "quality" / "sb3" / f"seed{seed}"
        kw = {"env_id": ENV_ID, "env_kwargs": {"objective": "norm"}}
        keeper = BestKeeper(
            lambda: evaluate_vector(lambda o: acting.predict(o)[0], venv, 1000),  # noqa: B023
            lambda: from_sb3(stem, model, acting.normalizer, **kw),  # noqa: B023
            clock=lambda: time.perf_counter() - t0,  # noqa: B023
            target=target,
        )
        keeper.evaluate(0)
        model.learn(budget, callback=keeper.callback(20_000))
        wall = time.perf_counter() - t0
        meta = {"seed": seed, "curve": keeper.curve, "eval": keeper.best, "train_wall_time_s": wall}
        meta.update(timesteps=model.num_timesteps, rl_env_steps_per_s=model.num_timesteps / wall)
        write_sidecar(stem, {**meta, **kw, "backend": "sb3", "algo": "ppo"})
        meta["stopped_at_target"] = keeper.done()
        runs.append(_run_summary(meta, _final_check(str(stem), ENV_ID), target))
        print(f"  sb3 seed {seed}: {runs[-1]}", flush=True)
        venv.close()
        model.get_env().close()
    return runs


def expert_success(env_id: str, episodes: int, seed: int) -> float:
    """The expert's success rate on ``episodes`` episodes from ``seed``."""
    from agents.evaluate import evaluate

    env = gym.make(env_id, objective="norm")
    from agents.expert import make_baseline

    return evaluate(make_baseline("expert", env, 0), env, episodes, seed)["success_rate"]


def _median(values):
    values = [v for v in values if v is not None]
    return statistics.median(values) if values else None


def _row(*cells) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def _fmt(value, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def _provenance(results: dict, part: str) -> list[str]:
    """The run that measured ``part`` (partial runs update some parts of the results)."""
    run = results.get("runs", {}).get(part)
    return [f"Measured at {run}", ""] if run else []


def _throughput_table(results: dict) -> list[str]:
    """The throughput part's table: per learner the median over the rounds of its env steps/s
    and of its ratio to the round's baseline, the rounds' ratios and load averages beside them."""
    names = list(dict.fromkeys(r["name"] for r in results["throughput"]))
    lines = ["## Learner throughput (collection + updates, no evaluation)", ""]
    lines += [
        *_provenance(results, "throughput"),
        _row(
            "learner",
            "load averages",
            "env steps",
            "env steps/s (median)",
            "vs SB3 DummyVecEnv (median)",
            "the rounds' ratios",
        ),  # fmt: skip
        "|---" * 6 + "|",
    ]
    for name in names:
        rows = [r for r in results["throughput"] if r["name"] == name]
        loads = ", ".join(f"{r['load']:.1f}" for r in rows)
        ok = [r for r in rows if "ratio" in r]
        if not ok:
            lines.append(_row(name, loads, "-", rows[0].get("error", "-"), "-", "-"))
            continue
        sps = statistics.median(r["env_steps_per_s"] for r in ok)
        ratio = statistics.median(r["ratio"] for r in ok)
        each = ", ".join(f"{r['ratio']:.1f}x" for r in ok)
        lines.append(_row(name, loads, ok[0]["env_steps"], f"{sps:.0f}", f"**{ratio:.1f}x**", each))
    lines += ["", "Each round runs every learner once, the baseline (the first row) first.", ""]
    return lines


def markdown(results: dict) -> str:
    lines = ["# Learning benchmark (graspgym/ThreeFinger-v0 unless named)", ""]
    lines += [f"{results['machine']}; `{results['command']}`", ""]
    if results.get("env"):
        lines += ["## Env alone (random actions)", "", *_provenance(results, "env")]
        lines += [_row("vector env", "sub-envs", "round", "load average", "env steps/s"), "|---" * 5 + "|"]
        for r in results["env"]:
            cells = (r["name"], r["num_envs"], r.get("round", 0), f"{r.get('load', 0):.1f}")
            lines.append(_row(*cells, f"{r['env_steps_per_s']:.0f}"))
        w, speedup = results["workers"], results["workers_speedup"]
        lines += [
            "",
            f"{w} workers / 1 worker (256 sub-envs, median of the rounds): **{speedup:.2f}x** a message",
        ]
        if "workers_speedup_rollouts" in results:
            lines[-1] += f" per step, **{results['workers_speedup_rollouts']:.2f}x** in rollouts of 32 steps"
        lines.append("")
    if results.get("throughput"):
        lines += _throughput_table(results)

    titles = {"quality": "Time to quality", "variants": "Variants: time to the expert's success rate"}
    header = _row(
        "task / learner", "target (100 episodes from seed 0)", "seeds stopped and reaching it",
        "median wall time of those [s]", "median env steps", "median env steps/s",
        "check (success, ratio)",
    )  # fmt: skip
    for key, title in titles.items():
        if not results.get(key):
            continue
        lines += [f"## {title}", "", *_provenance(results, key), header, "|---" * 7 + "|"]
        for name, b in results[key].items():
            runs, (success, ratio) = b["runs"], b["target"]
            checks = "; ".join(
                f"{r['check']['success_rate']:.2f}, {r['check']['mean_objective_ratio']:.3f}" for r in runs
            )
            lines.append(
                _row(
                    name,
                    f"success >= {success:.2f}, ratio <= {ratio:.2f}",
                    f"{sum(r['reached'] for r in runs)}/{len(runs)}",
                    _fmt(_median([r["time_to_target_s"] for r in runs]), ".1f"),
                    _fmt(_median([r["steps_to_target"] for r in runs]), ".0f"),
                    _fmt(_median([r["rl_env_steps_per_s"] for r in runs]), ".0f"),
                    checks,
                )  # fmt: skip
            )
        lines.append("")
    return "\n".join(lines)


def _bad_input(args, budget: int, eval_freq: int) -> str | None:
    """The first bad argument's message (None if all are fine)."""
    cores, only = max_workers(), args.only or []
    sbx = args.sbx_python
    checks = (
        (any(x not in PARTS for x in only), f"--only must be among {', '.join(PARTS)}, got {only}"),
        (
            not 1 <= args.workers <= cores,
            f"--workers must be from 1 to the {cores} cores, got {args.workers}",
        ),
        (budget < eval_freq, f"--budget must reach an evaluation (>= {eval_freq} env steps), got {budget}"),
        (
            args.variant_budget < eval_freq,
            f"--variant-budget must reach an evaluation (>= {eval_freq}), got {args.variant_budget}",
        ),
        (
            args.sb3_budget < 20_000,
            f"--sb3-budget must reach an evaluation (>= 20000), got {args.sb3_budget}",
        ),
        (args.seeds < 1, f"--seeds must be >= 1, got {args.seeds}"),
        (args.variant_seeds < 1, f"--variant-seeds must be >= 1, got {args.variant_seeds}"),
        (args.rounds < 1, f"--rounds must be >= 1, got {args.rounds}"),
        (args.sb3_seeds < 0, f"--sb3-seeds must be >= 0, got {args.sb3_seeds}"),
        (sbx is not None and not Path(sbx).is_file(), f"--sbx-python: no file {sbx}"),
    )
    return next((message for bad, message in checks if bad), None)


def run_env(workers: int, seconds: float, rounds: int = 3) -> dict:
    """The env alone; 1 and ``workers`` worker processes (256 sub-envs) alternately, ``rounds``
    times, per step and in whole rollouts of 32 steps per call: the speed-up is the median of
    the rounds' ratios (a shared machine's load drifts between measurements)."""
    rows = [("one process", 64, None, 1), ("one process", 256, None, 1)]
    for per_call, how in ((1, "a message per step"), (32, "32 steps per call")):
        rows += [
            (f"1 worker, {how}", 256, 1, per_call),
            (f"{workers} workers, {how}", 256, workers, per_call),
        ]
    env, speedups = [], {}
    for r in range(rounds):
        for name, k, w, per_call in rows if r == 0 else rows[2:]:
            load = os.getloadavg()[0]
            sps = env_speed(k, w, seconds, per_call)
            env.append(
                {"name": name, "num_envs": k, "workers": w, "round": r, "load": load, "env_steps_per_s": sps}
            )
        for per_call in (1, 32):
            one, many = (e for e in env[-4:] if (per_call == 1) == ("message" in e["name"]))
            speedups.setdefault(per_call, []).append(many["env_steps_per_s"] / one["env_steps_per_s"])
    return {
        "env": env,
        "workers_speedup": statistics.median(speedups[1]),
        "workers_speedup_rollouts": statistics.median(speedups[32]),
    }


SCRATCH_FAST = dict(  # SCRATCH as agents.fast_ppo.Args fields: 8 envs x 64 steps, 2 minibatches of 256
    num_envs=8, num_steps=64, num_minibatches=2, update_epochs=10, gamma=0.8, gae_lambda=0.8
)


def run_throughput(
    workers: int, scale: float, sbx_python: str | None, out: Path, rounds: int = 3
) -> list[dict]:
    """The learners one after another, the baseline (SB3 PPO on DummyVecEnv) first, for
    ``rounds`` rounds: each measurement's ``ratio`` is to its round's baseline, so that a
    shared machine's load drifting between rounds moves both sides of it."""
    sb3_steps, fast_steps = int(16384 * scale), int(131072 * scale)
    fast = dict(FAST_BATCH)
    n_fast = fast.pop("n_envs")
    big = f"{n_fast} envs x {fast['n_steps']} steps, {fast['n_epochs']} epochs"
    base = ("SB3 PPO, DummyVecEnv (8 envs, scratch hyperparameters)", "dummy", 8, SCRATCH, sb3_steps)
    rows = [
        (base[0], lambda: sb3_throughput(*base[1:])),
        (
            "SB3 PPO, SB3VecEnv (8 envs, scratch hyperparameters)",
            lambda: sb3_throughput("native", 8, SCRATCH, sb3_steps),
        ),
        (
            f"SB3 PPO, SB3VecEnv ({big})",
            lambda: sb3_throughput("native", n_fast, {**SCRATCH, **fast}, 2 * sb3_steps),
        ),
    ]
    if sbx_python:
        rows.append((f"sbx PPO, SB3VecEnv ({big})", lambda: sbx_throughput(sbx_python, 2 * sb3_steps)))
    rows += [
        (
            "fast PPO (8 envs, scratch hyperparameters), one process",
            lambda: fast_throughput(fast_steps // 4, 1, out, **SCRATCH_FAST),
        ),
        (f"fast PPO ({big}), one process", lambda: fast_throughput(fast_steps, 1, out)),
        (f"fast PPO ({big}), {workers} workers", lambda: fast_throughput(fast_steps, workers, out)),
    ]
    for w in sorted({1, workers}):
        name = f"fast PPO ({big}), {w} worker{'s' * (w > 1)} collecting during the update (--overlap)"
        rows.append((name, lambda w=w: fast_throughput(fast_steps, w, out, overlap=True)))
    thr = []
    for r in range(rounds):
        base_sps = None  # the round's first row: the baseline
        for name, measure in rows:
            row = {"name": name, "round": r, "load": os.getloadavg()[0], **measure()}
            if "env_steps_per_s" in row:
                base_sps = base_sps or row["env_steps_per_s"]
                row["ratio"] = row["env_steps_per_s"] / base_sps
            thr.append(row)
    return thr


def run_quality(args, budget: int, work: Path, target: tuple) -> dict:
    """The time-to-quality part: the default command, the fastest learner, SB3 for comparison."""
    runs = fast_quality(ENV_ID, args.seeds, budget, 1, work, target)
    quality = {"fast PPO (agents.train default)": {"target": target, "runs": runs}}
    if args.workers > 1:  # the fastest learner, one update behind
        runs = fast_quality(ENV_ID, args.seeds, budget, args.workers, work, target, overlap=True)
        name = f"fast PPO, {args.workers} workers collecting during the update (--overlap)"
        quality[name] = {"target": target, "runs": runs}
    if args.sb3_seeds:
        runs = sb3_quality(args.sb3_seeds, args.sb3_budget, work, target)
        quality["SB3 PPO, SB3VecEnv (64 envs x 32 steps, the same initial action)"] = {
            "target": target,
            "runs": runs,
        }
    return quality


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="python experiments/bench_learning.py", description=__doc__.split("\n")[0]
    )
    p.add_argument("--out", default="experiments/results/learning", help="results JSON and table")
    p.add_argument("--work", default="runs/bench_learning", help="the trained policies and their checkpoints")
    p.add_argument("--only", action="append", help=f"parts to run (repeatable): {', '.join(PARTS)}")
    p.add_argument("--workers", type=int, default=min(2, max_workers()), help="worker processes (default 2)")
    p.add_argument("--seeds", type=int, default=3, help="training seeds of the fast path")
    p.add_argument("--sb3-seeds", type=int, default=1, help="training seeds of SB3's time to quality")
    p.add_argument(
        "--budget", type=int, default=None, help="env steps per training (default: the fast path's)"
    )
    p.add_argument("--sb3-budget", type=int, default=300_000)
    p.add_argument("--variant-budget", type=int, default=500_000, help="env steps per variant training")
    p.add_argument("--variant-seeds", type=int, default=3, help="training seeds per variant (default 3)")
    p.add_argument("--quick", action="store_true", help="short measurements (a smoke run)")
    p.add_argument("--rounds", type=int, default=3, help="rounds of the throughput part (default 3)")
    p.add_argument("--sbx-python", default=None, help="python of a venv with sbx-rl and graspgym")
    p.add_argument("--sbx-worker", type=int, default=None, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.sbx_worker is not None:
        _sbx_worker(args.sbx_worker)
        return 0
    from agents.fast_ppo import Args

    budget = args.budget if args.budget is not None else Args.total_timesteps
    message = _bad_input(args, budget, Args.eval_freq)
    if message:
        print(f"{p.prog}: error: {message}", file=sys.stderr)
        return 2
    parts, out, work = args.only or PARTS, Path(args.out), Path(args.work)
    out.mkdir(parents=True, exist_ok=True)
    scale = 0.25 if args.quick else 1.0
    results = {
        "machine": f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the start",
        "command": " ".join(
            ["python experiments/bench_learning.py", *(argv if argv is not None else sys.argv[1:])]
        ),
        "workers": args.workers,
    }
    previous = out / "bench_learning.json"
    if args.only and previous.is_file():  # a partial run updates the parts it runs
        results = {**json.loads(previous.read_text()), **results}
    t0, target = time.perf_counter(), (0.99, 1.10)
    run = f"load average {os.getloadavg()[0]:.1f} at the start; `{results['command']}`"
    results["runs"] = {**results.get("runs", {}), **{part: run for part in parts}}
    if "env" in parts:
        results.update(run_env(args.workers, 5.0 * scale))
    if "throughput" in parts:
        results["throughput"] = run_throughput(args.workers, scale, args.sbx_python, work, args.rounds)
    if "quality" in parts:
        results["quality"] = run_quality(args, budget, work, target)
    if "variants" in parts:
        results["variants"] = {}
        for env_id in VARIANTS:
            # the expert's success rate on the stopping rule's 300 episodes and on the check's 100
            stop = {"target_success": expert_success(env_id, 300, 1000), "target_ratio": float("inf")}
            goal = (expert_success(env_id, 100, 0), float("inf"))
            runs = fast_quality(env_id, args.variant_seeds, args.variant_budget, 1, work, goal, stop)
            results["variants"][env_id] = {"target": goal, "stop_target": stop, "runs": runs}
    results["wall_time_s"] = time.perf_counter() - t0
    (out / "bench_learning.json").write_text(json.dumps(results, indent=2, default=float))
    (out / "bench_learning.md").write_text(markdown(results))
    print(markdown(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())

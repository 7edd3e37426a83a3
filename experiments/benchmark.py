"""The learning benchmark: learned policies against the expert's whole frontier.

    python experiments/benchmark.py                        # the full run (hours)
    python experiments/benchmark.py --quick                # the smoke run (benchmark_quick/, no docs page)
    python experiments/benchmark.py --task graspgym/ThreeFingerBlind-v0 --algo ppo --seeds 5
    python experiments/benchmark.py --cell ppo-none        # one cell (--cell, --algo repeatable)
    python experiments/benchmark.py --ray-address auto     # the training cells as Ray tasks
    python experiments/benchmark.py --oracle-only          # the oracle lines, merged into summary.json

On the nominal task and each variant (:data:`TASKS`), norm criterion:

1. **The expert's frontier** (:func:`agents.frontier.sweep`): the expert
   swept over its design friction (0.3 to 2 times the world's nominal
   friction, finer near the knee) and its other knobs, each point on
   ``--episodes`` episodes from ``--seed`` (unseen by training and model
   selection, which evaluate from seed 1000): success with its Wilson 95%
   interval, force norm and objective ratio with bootstrap 95% intervals.
2. **Learned cells** (:data:`CELLS`): each algorithm trained by ``python -m
   agents.train`` for its budget (:data:`BUDGETS`: PPO family 1M env steps,
   SAC/TD3 300k; PPO, recurrent PPO, SAC and TD3 from scratch and PPO after
   DAgger on the fast learners, which stop early at their target) on
   ``--seeds`` training seeds (default 5), each seed's best
   policy evaluated on the frontier's episodes. Per cell, over the seeds:
   the interquartile mean (IQM) with a 95% stratified-bootstrap interval of
   success, force norm, objective ratio and the normalized return
   ``(R - R_random) / (R_expert - R_random)`` (random policy 0, the expert at
   its default 1); ``dominated_by``, the expert setting of the highest
   success (then the least force) whose success interval overlaps the
   cell's (the IQM's interval, or the Wilson interval of all its episodes,
   whichever reaches lower) with mean force at most the cell's IQM; the
   probability of improvement of the cell's seeds over the expert's best
   setting on the cell's force budget
   (:func:`agents.frontier.reference_setting`; success higher, force lower,
   against that setting's episode-bootstrap distribution).
2b. **The oracle's frontier** on the tasks that hide something from the
   expert (:func:`agents.frontier.hidden`: Blind its wrench, Delay the
   current wrench, Uncertain each episode's friction and mass): the same
   sweep of the expert told it (``sweep(..., oracle=True)``) on the same
   episodes, and ``winnable`` (:func:`agents.frontier.winnable`): whether a
   policy that knew what the oracle knows could beat every expert setting
   by the margin (success + 0.05, or within 0.01 with <= 0.9x the force),
   the oracle's least force at the expert's best success over the best's
   force as the bound. ``lagged_oracle``: the same, told the wrench one
   step old (exactly: the most a policy infers from the past without
   predicting the coming step), where the task hides the wrench.
   ``--oracle-only`` runs just these units and
   aggregates again with the finished ones (no training), under the
   settings of the ``summary.json`` it merges into.
3. **Across tasks**: performance profiles of the normalized return (the
   fraction of runs above each threshold, stratified-bootstrap bands) and
   its IQM per cell; learning curves (IQM over seeds, bootstrap bands).
4. **Robustness** (:func:`agents.frontier.beyond_training`): every cell's
   seeds and the expert's Pareto points (and default) under conditions
   outside the task's training ranges, on ``--robust-episodes`` episodes;
   ``behind`` lists where a cell is dominated by an expert setting there.

Resumable cell by cell: every unit (a task's frontier, its random baseline,
one training seed of one cell, the expert under the conditions) writes its
own JSON under ``runs/`` (atomically, when finished) and a rerun skips the
finished ones; a training seed killed midway resumes from its checkpoint
(``agents.train``'s). Then everything is aggregated into ``summary.json``
(every task and cell with finished seeds in ``--out``, so a run of some cells
adds to the results of the others),
``benchmark.md``, the figures (``frontier_<task>.png``, ``curves_<task>.png``,
``profiles.png``) and the docs page ``--docs`` (written from
``summary.json``). ``--ray-address ADDR`` runs the training seeds as Ray
tasks (``ray.init(address=ADDR)``; ``local`` starts a cluster here): each is
the same ``agents.train`` command, so the results equal a local run's (the
nodes need this checkout and ``--out`` at the same paths, e.g. a shared
file system, and the same packages).
Models and logs go under ``models/`` and ``logs/`` (not results).
``summary.json``'s ``cost`` (:func:`run_cost`) adds up the finished units'
own wall times and schedules them longest first on two processes: the
full run's time on this 2-core machine.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # this checkout's packages first
import graspgym  # noqa: E402, F401 - registers the environments
from agents import frontier, stats  # noqa: E402
from agents.stats import iqm  # noqa: E402

__all__ = [
    "TASKS",
    "CELLS",
    "BUDGETS",
    "SEEDS",
    "QUICK",
    "Settings",
    "SettingsMismatch",
    "plan",
    "run_unit",
    "run_benchmark",
    "run_units",
    "run_cost",
    "run_oracles",
    "aggregate",
    "render_page",
    "main",
]

TASKS = (
    "graspgym/ThreeFinger-v0",
    "graspgym/ThreeFingerBlind-v0",
    "graspgym/ThreeFingerDelay-v0",
    "graspgym/ThreeFingerUncertain-v0",
)
CELLS = {
    # cell: (agents.train --algo, more agents.train arguments, --warm-start)
    "ppo-none": ("ppo", (), "none"),
    "ppo-dagger": ("ppo", ("--backend", "fast"), "dagger"),
    "ppo_fs4-none": ("ppo", ("--frame-stack", "4"), "none"),
    "recurrent_ppo-none": ("recurrent_ppo", (), "none"),
    "sac-none": ("sac", (), "none"),
    "td3-none": ("td3", (), "none"),
}
"""the learned cells (``ppo_fs4``: PPO on the last 4 observations; ``recurrent_ppo``: the fast
backend's recurrent PPO, :mod:`agents.fast_recurrent`, sb3-contrib's ``MlpLstmPolicy`` written out)"""
ORACLES = {"oracle": 0, "lagged_oracle": 1}
"""the oracle units, by the age of the wrench they are told [steps] (lagged: where it is hidden)"""
ALGORITHMS = tuple(dict.fromkeys(c.split("-")[0] for c in CELLS))
BUDGETS = {"ppo": 1_000_000, "ppo_fs4": 1_000_000, "recurrent_ppo": 1_000_000, "sac": 300_000, "td3": 300_000}
"""RL env steps per training seed"""
SEEDS = 5
EPISODES, ROBUST_EPISODES = 200, 100
"""evaluation episodes of every expert setting and policy, and under each robustness condition"""
QUICK = {
    "cells": ("ppo-none", "sac-none"),
    "budgets": {"ppo": 20_000, "ppo_fs4": 20_000, "recurrent_ppo": 20_000, "sac": 10_000, "td3": 10_000},
    "seeds": 2,
    "episodes": 50,
    "robust_episodes": 20,
    "factors": (0.3, 0.6, 1.0, 1.4, 2.0),
    "refine": 0,
    "knobs": False,
    "reps": 500,
}
"""the smoke run (``--quick``): two cells, tiny budgets, a coarse frontier"""
OBJECTIVE = "norm"
EVAL_SEED = 10_000
TAUS = np.round(np.linspace(-0.5, 1.5, 41), 3)
"""normalized-return thresholds of the performance profiles"""


def _slug(task: str) -> str:
    return task.replace("graspgym/", "").replace("/", "-")


class SettingsMismatch(ValueError):
    """A finished unit in ``--out`` ran under other settings."""


class Settings(dict):
    """What a finished unit must have run with to be reused: budgets, seeds'
    evaluation episodes, the frontier's grid, bootstrap resamples."""

    @classmethod
    def make(cls, quick=False, episodes=None, robust_episodes=None, seed=EVAL_SEED, budgets=None):
        q = QUICK if quick else {}
        return cls(
            quick=bool(quick),
            episodes=int(episodes or q.get("episodes", EPISODES)),
            robust_episodes=int(robust_episodes or q.get("robust_episodes", ROBUST_EPISODES)),
            eval_seed=int(seed),
            budgets=dict(budgets or q.get("budgets", BUDGETS)),
            factors=list(q.get("factors", frontier.FACTORS)),
            refine=int(q.get("refine", frontier.REFINE)),
            knobs=bool(q.get("knobs", True)),
            reps=int(q.get("reps", stats.REPS)),
        )


def plan(tasks, cells, seeds: int) -> list[dict]:
    """Every unit: per task its frontier (and the oracle's, where the task
    hides something from the expert) and random baseline, every cell's
    training seeds, then the expert under the conditions."""
    units = []
    for task in tasks:
        units.append({"kind": "frontier", "task": task})
        hidden = frontier.hidden(task)
        units += [
            {"kind": k, "task": task}
            for k, lag in ORACLES.items()
            if hidden and (not lag or "wrench" in hidden)
        ]
        units.append({"kind": "random", "task": task})
        units += [{"kind": "seed", "task": task, "cell": c, "seed": k} for c in cells for k in range(seeds)]
        units.append({"kind": "expert_robustness", "task": task})
    return units


def unit_path(out: Path, unit: dict) -> Path:
    base = out / "runs" / _slug(unit["task"])
    if unit["kind"] == "seed":
        return base / unit["cell"] / f"seed{unit['seed']}.json"
    return base / f"{unit['kind']}.json"


def _write_atomic(path: Path, payload: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(payload, indent=1, default=float))
    os.replace(tmp, path)


# -- the units -----------------------------------------------------------------------------


def _train_command(unit: dict, settings: dict, model: Path, log_dir: Path) -> list[str]:
    algo, extra, warm = CELLS[unit["cell"]]
    steps = settings["budgets"][unit["cell"].split("-")[0]]
    return [
        sys.executable, "-m", "agents.train", "--algo", algo, *extra, "--warm-start", warm,
        "--objective", OBJECTIVE, "--env", unit["task"], "--timesteps", str(steps),
        "--seed", str(unit["seed"]), "--out", str(model), "--log-dir", str(log_dir),
    ]  # fmt: skip


def train_seed(unit: dict, settings: dict, out: str) -> dict:
    """Train one seed of one cell with ``python -m agents.train`` (one torch
    thread: the same command gives the same policy); its sidecar's metadata."""
    out = Path(out)
    model = out / "models" / _slug(unit["task"]) / unit["cell"] / f"seed{unit['seed']}"
    log_dir = out / "logs" / _slug(unit["task"]) / unit["cell"] / f"seed{unit['seed']}"
    cmd = _train_command(unit, settings, model, log_dir)
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    done = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise RuntimeError(
            f"agents.train failed for {unit['task']} {unit['cell']} seed {unit['seed']}: {last}"
        )
    meta = json.loads(model.with_suffix(".json").read_text())
    command = " ".join(cmd[1:]).replace(str(out), "$OUT")  # $OUT: the benchmark's --out
    return {"model": str(model), "command": command, **{k: meta.get(k) for k in _META}}


_META = ("timesteps", "bc_env_steps", "train_wall_time_s", "curve", "backend", "stopped_at_target")


def _policy_stats(task, policy, settings, condition=None, episodes=None) -> dict:
    m = frontier.evaluate_policy(
        task, policy, episodes or settings["episodes"], settings["eval_seed"], condition
    )
    point = frontier.episode_stats(m["per_episode"], settings["reps"], settings["eval_seed"])
    return {**point, "per_episode": m["per_episode"]}


def evaluate_seed(unit: dict, trained: dict, settings: dict, trust_pickle: bool = False) -> dict:
    """A trained seed on the frontier's episodes and under every condition."""
    from agents.evaluate import make_env
    from agents.policies import load_policy

    task = unit["task"]
    env = make_env(task, objective=OBJECTIVE)
    policy = load_policy(trained["model"], env, 0, trust_pickle)
    env.close()
    nominal = _policy_stats(task, policy, settings)
    robust = {}
    for name, cond in frontier.beyond_training(task).items():
        r = _policy_stats(task, policy, settings, cond, settings["robust_episodes"])
        robust[name] = {k: v for k, v in r.items() if k != "per_episode"}
    bc = trained.get("bc_env_steps") or 0
    curve = [{**p, "env_steps": p["step"] + bc} for p in trained.get("curve") or []]
    return {
        **trained,
        "curve": curve,
        "env_steps": int(trained["timesteps"] or 0) + int(bc),
        "eval": nominal,
        "robustness": robust,
    }


def run_unit(unit: dict, settings: dict, out: str, trust_pickle: bool = False) -> dict:
    """Run one unit of :func:`plan` (everything but a seed's training is
    evaluation on this process) and return its result."""
    task, t0 = unit["task"], time.perf_counter()
    if unit["kind"] == "frontier" or unit["kind"] in ORACLES:
        result = frontier.sweep(
            task, settings["episodes"], settings["eval_seed"], settings["factors"], settings["refine"],
            settings["knobs"], settings["reps"], log=lambda *_: None, oracle=unit["kind"] in ORACLES,
            oracle_lag=ORACLES.get(unit["kind"], 0),
        )  # fmt: skip
    elif unit["kind"] == "random":
        from agents.expert import RandomPolicy

        venv = frontier.evaluation_venv(task, 1)
        policy = RandomPolicy(venv.unwrapped.sub_env(0), seed=0)
        venv.close()
        result = _policy_stats(task, policy, settings)
    elif unit["kind"] == "expert_robustness":
        front = _load(Path(out), {"kind": "frontier", "task": task})
        points = [p for p in front["points"] if p["pareto"]] + [front["default"]]
        result = {}
        for name, cond in frontier.beyond_training(task).items():
            result[name] = [
                frontier.evaluate_setting(
                    task,
                    _expert_kwargs(p),
                    settings["robust_episodes"],
                    settings["eval_seed"],
                    cond,
                    settings["reps"],
                )  # fmt: skip
                for p in points
            ]
            result[name][-1]["default"] = True
    else:
        result = evaluate_seed(unit, train_seed(unit, settings, out), settings, trust_pickle)
        result["model"] = os.path.relpath(result["model"], out)  # the results name no machine's paths
    settings = _relevant(settings, unit)
    return {**unit, "settings": settings, "wall_time_s": time.perf_counter() - t0, "result": result}


def _relevant(settings: dict, unit: dict) -> dict:
    """The settings a unit's result depends on (the budgets only a training seed's)."""
    if unit["kind"] == "seed":
        return {**settings, "quick": None, "budgets": settings["budgets"][unit["cell"].split("-")[0]]}
    return {k: v for k, v in settings.items() if k not in ("quick", "budgets")}


def _expert_kwargs(point: dict) -> dict:
    kw = frontier.setting_of(point)
    return {
        k: v for k, v in kw.items() if not (k in frontier.DEFAULT_KNOBS and v == frontier.DEFAULT_KNOBS[k])
    }


def _check_settings(units, settings: dict) -> None:
    """Finished units are reused only under the settings they ran with
    (checked for all of them before anything runs)."""
    for unit, path in units:
        have, want = json.loads(path.read_text()).get("settings"), _relevant(settings, unit)
        if have != want:
            raise SettingsMismatch(f"{path} ran with {have}, not {want}: rerun with those or another --out")


def _map_units(units, settings, out, ray_address, trust_pickle, log):
    """``(unit, result)`` as each finishes: here, or the training seeds as Ray tasks."""
    local = [u for u in units if ray_address is None or u["kind"] != "seed"]
    remote = [u for u in units if u not in local]
    futures = {}
    if remote:
        import ray

        ray.init(address=None if ray_address == "local" else ray_address, ignore_reinit_error=True)
        module = sys.modules[run_unit.__module__]
        ray.cloudpickle.register_pickle_by_value(module)  # a script: the workers cannot import it
        task = ray.remote(num_cpus=1)(run_unit)
        futures = {task.remote(u, dict(settings), str(out), trust_pickle): u for u in remote}
    order = {"frontier": 0, **dict.fromkeys(ORACLES, 0), "random": 1, "seed": 2, "expert_robustness": 3}
    for unit in sorted(local, key=lambda u: order[u["kind"]]):
        log(f"benchmark: {unit}")
        yield unit, run_unit(unit, settings, out, trust_pickle)
    while futures:
        import ray

        ready, _ = ray.wait(list(futures), num_returns=1)
        unit = futures.pop(ready[0])
        log(f"benchmark: {unit} (ray)")
        yield unit, ray.get(ready[0])


def run_benchmark(
    out,
    tasks=TASKS,
    cells=tuple(CELLS),
    seeds: int = SEEDS,
    settings: Settings | None = None,
    ray_address: str | None = None,
    docs: str | None = None,
    trust_pickle: bool = False,
    log=print,
    command: str | None = None,
) -> dict:
    """Run every unfinished unit of :func:`plan` (:func:`run_units`), then
    :func:`aggregate`; returns ``{"ran": [...], "skipped": [...], "summary": path}``."""
    out = Path(out).resolve()  # Ray workers need not share this process's working directory
    settings = settings or Settings.make()
    ran, skipped = run_units(
        out, plan(tasks, cells, seeds), settings, ray_address, trust_pickle, log, command
    )
    done_tasks, done_cells = finished(out)
    tasks = [t for t in TASKS if t in tasks or t in done_tasks] + [t for t in tasks if t not in TASKS]
    cells = [c for c in CELLS if c in cells or c in done_cells]
    summary = aggregate(out, tuple(tasks), tuple(cells), settings, docs, command)
    return {"ran": ran, "skipped": skipped, "summary": str(summary)}


def finished(out: Path) -> tuple[set, set]:
    """The tasks (of :data:`TASKS`) and cells with finished training seeds in ``out``: the
    summary covers them too, so a run of some cells adds to the others' results."""
    slugs = {_slug(t): t for t in TASKS}
    done = [p.parent for p in Path(out).glob("runs/*/*/seed*.json")]
    return {slugs[d.parent.name] for d in done if d.parent.name in slugs}, {d.name for d in done} & set(CELLS)


def run_units(out: Path, units, settings, ray_address=None, trust_pickle=False, log=print, command=None):
    """Run the unfinished ``units`` into ``out`` (each file names the
    ``command`` that ran it); ``(ran, skipped)``, their paths."""
    paths = {id(u): unit_path(out, u) for u in units}
    _check_settings([(u, paths[id(u)]) for u in units if paths[id(u)].exists()], settings)
    todo = [u for u in units if not paths[id(u)].exists()]
    skipped = [str(paths[id(u)]) for u in units if u not in todo]
    ran = []
    # the expert under the conditions needs the frontier's points: after it
    first = [u for u in todo if u["kind"] != "expert_robustness"]
    for batch in (first, [u for u in todo if u["kind"] == "expert_robustness"]):
        for unit, result in _map_units(batch, settings, out, ray_address, trust_pickle, log):
            path = unit_path(out, unit)
            _write_atomic(path, {**result, "command": command})
            ran.append(str(path))
    return ran, skipped


def run_oracles(out, tasks=None, docs: str | None = None, log=print, command: str | None = None) -> dict:
    """The oracle units of ``tasks`` (default: the summary's tasks that hide
    something) under the settings of ``out/summary.json``,
    then :func:`aggregate` of its tasks and cells again (no training);
    ``ValueError`` without that summary, or for a task it lacks or that hides
    nothing. Returns :func:`run_benchmark`'s dict."""
    out = Path(out).resolve()
    path = out / "summary.json"
    if not path.exists():
        raise ValueError(f"--oracle-only merges into {path}, which does not exist: run the benchmark first")
    summary = json.loads(path.read_text())
    if tasks is None:
        tasks = [t for t in summary["tasks"] if frontier.hidden(t)]
    for task in tasks:
        if not frontier.hidden(task):
            raise ValueError(f"--oracle-only: {task} hides nothing from the expert (no oracle to run)")
        if task not in summary["tasks"]:
            raise ValueError(
                f"--oracle-only: {path} has no frontier of {task}; it has {', '.join(summary['tasks'])}"
            )
    settings = Settings(summary["settings"])
    units = [u for u in plan(tasks, (), 1) if u["kind"] in ORACLES]
    ran, skipped = run_units(out, units, settings, log=log, command=command)
    done = aggregate(out, tuple(summary["tasks"]), tuple(CELLS), settings, docs, summary.get("command"))
    return {"ran": ran, "skipped": skipped, "summary": str(done)}


# -- aggregation ---------------------------------------------------------------------------


def _load(out: Path, unit: dict):
    path = unit_path(out, unit)
    return json.loads(path.read_text())["result"] if path.exists() else None


def _interval(values, reps, seed) -> list[float]:
    return list(stats.stratified_bootstrap_ci({"task": values}, iqm, reps, seed))


def _replicates(per_episode: dict, reps: int, seed: int) -> dict:
    """Episode-bootstrap replicates of a point's pooled means."""
    from agents.evaluate import pooled_means

    n = len(per_episode["success"])
    idx = np.random.default_rng(seed).integers(0, n, size=(reps, n))
    return pooled_means(per_episode, idx)


def cell_summary(task, cell, runs, front, random, settings) -> dict:
    """The cell's entry of ``summary.json`` from its seeds' results."""
    reps, seed = settings["reps"], settings["eval_seed"]
    algo, _, warm = CELLS[cell]
    ev = [r["eval"] for r in runs]
    success = [e["success"] for e in ev]
    force = [e["force_norm"] for e in ev]
    ratio = [e["objective_ratio"] for e in ev]
    r_rand, r_exp = random["return"], front["default"]["return"]
    norm = [(e["return"] - r_rand) / (r_exp - r_rand) for e in ev]
    success_ci = _interval(success, reps, seed)
    held = sum(int(np.sum(e["per_episode"]["success"])) for e in ev)
    pooled_lo = stats.wilson(held, sum(e["episodes"] for e in ev))[0]
    points = front["points"] + [front["default"]]
    force_iqm = float(iqm(force))
    ref = frontier.reference_setting(force_iqm, points)
    boot = _replicates(ref["per_episode"], reps, seed)
    poi = {
        "reference": frontier.setting_of(ref),
        "success": stats.probability_of_improvement(success, boot["success_rate"]),
        "force_norm": stats.probability_of_improvement(-np.asarray(force), -boot["mean_force_norm"]),
    }
    return {
        "algo": cell.split("-")[0],
        "train_algo": algo,
        "warm_start": warm,
        "seeds": len(runs),
        "env_steps": int(np.median([r["env_steps"] for r in runs])),
        "success_iqm": float(iqm(success)),
        "success_ci": success_ci,
        "force_norm_iqm": force_iqm,
        "force_norm_ci": _interval(force, reps, seed),
        "objective_ratio_iqm": float(iqm(ratio)),
        "objective_ratio_ci": _interval(ratio, reps, seed),
        "normalized_return_iqm": float(iqm(norm)),
        "normalized_return_ci": _interval(norm, reps, seed),
        "normalized_returns": norm,
        "dominated_by": frontier.dominated_by(min(success_ci[0], pooled_lo), force_iqm, points),
        "probability_of_improvement": poi,
        "train_wall_time_s": float(np.sum([r.get("train_wall_time_s") or 0 for r in runs])),
    }


def _frontier_entry(p: dict) -> dict:
    """A point as ``summary.json`` lists it (no per-episode records)."""
    keys = ("design_friction", "success", "success_ci", "force_norm", "force_norm_ci", "objective_ratio")
    more = (
        *frontier.DEFAULT_KNOBS,
        "estimate_wrench",
        "oracle",
        "oracle_lag",
        "objective_ratio_ci",
        "pareto",
    )
    return {**{k: p[k] for k in keys}, **{k: p[k] for k in more if k in p}}


def oracle_entry(out: Path, task: str, front: dict) -> dict:
    """``oracle_told``, ``oracle_default``, ``oracle_frontier`` and ``winnable``
    (:func:`agents.frontier.winnable`, against the expert's points and
    default) of ``task``'s oracle, and ``lagged_oracle`` (``lag``, ``told``,
    ``default``, ``frontier``, ``winnable``), from their units; each only
    where its unit has run."""
    experts, entry = front["points"] + [front["default"]], {}
    for kind, lag in ORACLES.items():
        path = unit_path(out, {"kind": kind, "task": task})
        if not path.exists():
            continue
        unit = json.loads(path.read_text())
        oracle = unit["result"]
        told = [
            f"{t} {lag} step{'s' if lag > 1 else ''} old" if lag and t == "wrench" else t
            for t in oracle["told"]
        ]
        block = {
            "told": told,
            "default": _frontier_entry(oracle["default"]),
            "frontier": [_frontier_entry(p) for p in oracle["points"]],
            "winnable": frontier.winnable(oracle["points"] + [oracle["default"]], experts, told),
            "command": unit.get("command"),
        }
        if lag:
            entry[kind] = {"lag": lag, **block}
        else:
            entry.update({f"oracle_{k}": block[k] for k in ("told", "default", "frontier", "command")})
            entry["winnable"] = block["winnable"]
    return entry


def _oracles(e: dict) -> list[dict]:
    """A task entry's oracles as ``{"told", "default", "frontier", "winnable"}``, the unlagged first."""
    blocks = [{k: e.get(f"oracle_{k}") for k in ("told", "default", "frontier")}] if e.get("winnable") else []
    blocks = [{**b, "winnable": e["winnable"]} for b in blocks]
    return blocks + [e[k] for k in ORACLES if k in e and ORACLES[k]]


def robustness_table(task, out, cells, seeds, settings) -> dict | None:
    """Per condition: the expert's default and best point, each cell's IQMs
    and the expert setting that dominates it there (``behind``)."""
    expert = _load(out, {"kind": "expert_robustness", "task": task})
    if expert is None:
        return None
    rows, behind = {}, []
    for name, points in expert.items():
        default = next(p for p in points if p.get("default"))
        best = best_point(points)
        row = {
            "expert_default": _brief(default),
            "expert_best": {**_brief(best), **frontier.setting_of(best)},
        }
        for cell in cells:
            runs = [_load(out, {"kind": "seed", "task": task, "cell": cell, "seed": k}) for k in range(seeds)]
            runs = [r["robustness"][name] for r in runs if r is not None and name in r["robustness"]]
            if not runs:
                continue
            s, f = float(iqm([r["success"] for r in runs])), float(iqm([r["force_norm"] for r in runs]))
            lo = float(iqm([r["success_ci"][0] for r in runs]))
            dom = frontier.dominated_by(lo, f, points)
            row[cell] = {"success": s, "force_norm": f, "dominated_by": dom}
            if dom is not None:
                behind.append({"condition": name, "cell": cell, "dominated_by": dom})
        rows[name] = row
    return {"episodes": settings["robust_episodes"], "conditions": rows, "behind": behind}


def _brief(p: dict) -> dict:
    return {"success": p["success"], "force_norm": p["force_norm"], "objective_ratio": p["objective_ratio"]}


def aggregate(out, tasks=TASKS, cells=tuple(CELLS), settings=None, docs=None, command=None) -> Path:
    """``summary.json``, ``benchmark.md``, the figures and the docs page from the unit files
    (``command``: the command line that wrote them, named on the pages)."""
    out = Path(out)
    settings = settings or Settings.make()
    summary = {"settings": dict(settings), "objective": OBJECTIVE, "tasks": {}, "across_tasks": {}}
    summary["command"] = command or "python experiments/benchmark.py"
    curves = {}
    seeds_of = {}
    for task in tasks:
        front, random = (
            _load(out, {"kind": "frontier", "task": task}),
            _load(out, {"kind": "random", "task": task}),
        )
        if front is None:
            continue
        entry = {
            "nominal_friction": front["nominal_friction"],
            "expert_default": _frontier_entry(front["default"]),
            "expert_frontier": [_frontier_entry(p) for p in front["points"]],
            "random": None if random is None else _brief(random),
            "cells": {},
        }
        entry.update(oracle_entry(out, task, front))
        for cell in cells:
            runs = sorted(out.glob(f"runs/{_slug(task)}/{cell}/seed*.json"))
            runs = [json.loads(p.read_text())["result"] for p in runs]
            if not runs or random is None:
                continue
            seeds_of[cell] = max(seeds_of.get(cell, 0), len(runs))
            entry["cells"][cell] = cell_summary(task, cell, runs, front, random, settings)
            curves.setdefault(task, {})[cell] = [r["curve"] for r in runs if r["curve"]]
        entry["robustness"] = robustness_table(task, out, cells, max(seeds_of.values(), default=0), settings)
        summary["tasks"][task] = entry
    for cell in cells:
        scores = {
            t: e["cells"][cell]["normalized_returns"]
            for t, e in summary["tasks"].items()
            if cell in e["cells"]
        }
        if scores:
            summary["across_tasks"][cell] = {
                "normalized_return_iqm": float(iqm(np.concatenate(list(scores.values())))),
                "normalized_return_ci": list(stats.stratified_bootstrap_ci(scores, iqm, settings["reps"])),
                "profile": stats.performance_profile(scores, TAUS, settings["reps"]),
                "tasks": len(scores),
            }
    out.mkdir(parents=True, exist_ok=True)
    figures = _figures(out, summary, curves, settings)
    summary["figures"] = figures
    oracle_commands = [
        o["command"] for e in summary["tasks"].values() for o in _oracles(e) if o.get("command")
    ]
    if oracle_commands:
        summary["oracle_command"] = max(set(oracle_commands), key=oracle_commands.count)
    seed_commands = [json.loads(p.read_text()).get("command") for p in out.glob("runs/*/*/seed*.json")]
    seed_commands = [c for c in seed_commands if c and c != summary["command"]]
    summary["other_commands"] = sorted(set(seed_commands), key=lambda c: (-seed_commands.count(c), c))
    summary["cost"] = run_cost(out, tuple(summary["tasks"]))
    path = out / "summary.json"
    path.write_text(json.dumps(summary, indent=1))
    (out / "benchmark.md").write_text(render_page(summary, out, images_from=out))
    (out / "headline.md").write_text(headline(summary))
    if docs:
        Path(docs).parent.mkdir(parents=True, exist_ok=True)
        Path(docs).write_text(render_page(summary, out, images_from=Path(docs).parent, title=True))
    return path


def run_cost(out: Path, tasks=TASKS, workers: int = 2) -> dict:
    """What the finished units of ``tasks`` in ``out`` cost: their wall times (each unit's own
    ``wall_time_s``, training and evaluation) in all and per kind or cell, and the makespan of
    the same units on ``workers`` processes, longest first onto the least loaded (the Graham
    bound: at most 4/3 of the best schedule's)."""
    slugs = {_slug(t) for t in tasks}
    units = [json.loads(p.read_text()) for p in sorted(out.glob("runs/*/**/*.json"))]
    units = [u for u in units if _slug(u["task"]) in slugs]
    groups: dict[str, list[float]] = {}
    for u in units:
        groups.setdefault(u.get("cell") or u["kind"], []).append(u["wall_time_s"])
    loads = [0.0] * workers
    for t in sorted((u["wall_time_s"] for u in units), reverse=True):
        loads[loads.index(min(loads))] += t
    return {
        "units": len(units),
        "wall_time_s": float(sum(u["wall_time_s"] for u in units)),
        "workers": workers,
        "makespan_s": float(max(loads)),
        "by": {
            k: {"units": len(v), "wall_time_s": float(sum(v)), "median_s": float(np.median(v))}
            for k, v in groups.items()
        },
    }


def _cost_section(summary: dict) -> list[str]:
    """The page's account of what the run cost (:func:`run_cost`)."""
    c = summary.get("cost")
    if not c or not c["units"]:
        return []
    lines = [
        "## Cost",
        "",
        f"The {c['units']} finished units took {c['wall_time_s'] / 3600:.2f} h of wall time in all, each "
        "timed by itself (a training seed: its training and evaluation, one torch thread). Scheduled "
        f"longest first onto {c['workers']} processes (within 4/3 of the best schedule), they take "
        f"{c['makespan_s'] / 3600:.2f} h: the full run on {c['workers']} cores at the measured unit "
        "times (`--ray-address local` runs the training seeds as Ray tasks there).",
        "",
        "| unit | count | median [s] | total [h] |",
        "|---|---|---|---|",
    ]
    for k, v in sorted(c["by"].items(), key=lambda kv: -kv[1]["wall_time_s"]):
        lines.append(f"| {k} | {v['units']} | {v['median_s']:.0f} | {v['wall_time_s'] / 3600:.2f} |")
    return [*lines, ""]


# -- figures and the page ------------------------------------------------------------------


def _figures(out: Path, summary: dict, curves: dict, settings: dict) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figures = {}
    for task, entry in summary["tasks"].items():
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        pts = entry["expert_frontier"]
        ax.scatter(
            [p["force_norm"] for p in pts],
            [p["success"] for p in pts],
            s=12,
            c="0.6",
            label="expert settings",
        )
        pareto = sorted((p for p in pts if p.get("pareto")), key=lambda p: p["force_norm"])
        ax.plot(
            [p["force_norm"] for p in pareto],
            [p["success"] for p in pareto],
            "k-",
            lw=1.2,
            label="expert frontier",
        )
        d = entry["expert_default"]
        ax.plot([d["force_norm"]], [d["success"]], "k*", ms=10, label="expert default")
        styles = (("--", "#6a3d9a", "#cab2d6"), (":", "#807dba", "#dadaeb"))
        for (ls, color, light), oracle in zip(styles, _oracles(entry)):  # the oracles' lines
            opts = oracle["frontier"]
            ax.scatter([p["force_norm"] for p in opts], [p["success"] for p in opts], s=10, c=light)
            line = sorted((p for p in opts if p.get("pareto")), key=lambda p: p["force_norm"])
            xs, ys = [p["force_norm"] for p in line], [p["success"] for p in line]
            label = f"oracle frontier (told the {' and '.join(oracle['told'])})"
            ax.plot(xs, ys, ls, c=color, lw=1.4, label=label)
        if entry.get("winnable"):  # the margin's force
            best = entry["winnable"]["expert_best"]["force_norm"]
            margin = f"{frontier.FORCE_FACTOR:g}x the expert's best force"
            ax.axvline(frontier.FORCE_FACTOR * best, ls="-.", c="0.5", lw=0.8, label=margin)
        for cell, c in entry["cells"].items():
            xe = np.abs(np.array(c["force_norm_ci"])[:, None] - c["force_norm_iqm"])
            ye = np.abs(np.array(c["success_ci"])[:, None] - c["success_iqm"])
            ax.errorbar(
                [c["force_norm_iqm"]], [c["success_iqm"]], xerr=xe, yerr=ye, fmt="o", capsize=3, label=cell
            )
        ax.set_xlabel("mean force norm [N]")
        ax.set_ylabel("success rate")
        ax.set_title(f"{_slug(task)}: success against force ({settings['episodes']} episodes)", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        name = f"frontier_{_slug(task)}.png"
        fig.savefig(out / name, dpi=90)
        plt.close(fig)
        figures[f"frontier {task}"] = name
        if curves.get(task):
            figures[f"curves {task}"] = _curves_figure(out, task, curves[task], settings, plt)
    if summary["across_tasks"]:
        fig, ax = plt.subplots(figsize=(6.4, 4))
        for cell, a in summary["across_tasks"].items():
            p = a["profile"]
            ax.plot(p["tau"], p["fraction"], label=cell)
            ax.fill_between(p["tau"], p["lo"], p["hi"], alpha=0.2)
        ax.set_xlabel("normalized return threshold (random 0, expert default 1)")
        ax.set_ylabel("fraction of runs above")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out / "profiles.png", dpi=90)
        plt.close(fig)
        figures["performance profiles"] = "profiles.png"
    return figures


def _curves_figure(out, task, cells: dict, settings, plt) -> str:
    """Success rate and force norm during training: IQM over seeds, 95% bootstrap bands."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for cell, runs in cells.items():
        lo = max(c[0]["env_steps"] for c in runs)
        hi = min(c[-1]["env_steps"] for c in runs)
        grid = np.linspace(lo, hi, 30) if hi > lo else np.array([lo])
        for ax, key in zip(axes, ("success_rate", "mean_force_norm")):
            ys = np.array([np.interp(grid, [p["env_steps"] for p in c], [p[key] for p in c]) for c in runs])
            mid = iqm(ys, axis=0)
            band = np.array([_interval(ys[:, j], 200, settings["eval_seed"]) for j in range(len(grid))])
            ax.plot(grid, mid, label=f"{cell} ({len(runs)})")
            ax.fill_between(grid, band[:, 0], band[:, 1], alpha=0.2)
    axes[0].set_ylabel("success rate")
    axes[1].set_ylabel("force norm [N]")
    for ax in axes:
        ax.set_xlabel("env steps")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"{task}: IQM over seeds, 95% bootstrap bands", fontsize=10)
    fig.tight_layout()
    name = f"curves_{_slug(task)}.png"
    fig.savefig(out / name, dpi=90)
    plt.close(fig)
    return name


def _fmt_ci(x, ci, f="{:.3f}") -> str:
    return f"{f.format(x)} [{f.format(ci[0])}, {f.format(ci[1])}]"


def _fmt_setting(s: dict | None, per_mu: float | None = None) -> str:
    """An expert setting as the pages name it (``per_mu``: the oracle told the
    friction designs at ``design_friction / per_mu`` times the episode's)."""
    if s is None:
        return "-"
    knobs = [
        f"{k} {v:g}" for k, v in s.items() if k in frontier.DEFAULT_KNOBS and v != frontier.DEFAULT_KNOBS[k]
    ]
    knobs += ["estimated wrench"] if s.get("estimate_wrench") else []
    d = s["design_friction"]
    head = f"mu_d {d / per_mu:.3g} mu" if per_mu else f"mu_d {d:.3g}"
    return head + (f" ({', '.join(knobs)})" if knobs else "")


def best_point(points: list[dict]) -> dict:
    """The expert point of the highest success, then the least force."""
    return max(points, key=lambda p: (p["success"], -p["force_norm"]))


def _bound(e: dict) -> str:
    """The oracles' verdicts of a task: each one's least force over the expert's best, and the verdict."""
    oracles = [(e.get("oracle_told") or [], e.get("winnable"))]
    if "lagged_oracle" in e:
        oracles.append((e["lagged_oracle"]["told"], e["lagged_oracle"]["winnable"]))
    out = [f"told {' and '.join(t)}: {w['force_ratio']:.2f}x, {w['verdict']}" for t, w in oracles if w]
    return "; ".join(out) or "-"


def headline(summary: dict) -> str:
    """README's table, a column per task: success / force norm [N] of the expert at its default,
    of its best setting, and of every cell (IQM over its seeds), with whether an expert setting
    dominates the cell; and the oracles' bounds (force of an expert told what the task hides
    over the expert's best)."""
    entries = summary["tasks"]
    cells = list(dict.fromkeys(c for e in entries.values() for c in e["cells"]))
    seeds = {c: max(e["cells"][c]["seeds"] for e in entries.values() if c in e["cells"]) for c in cells}

    def point(e, success="success", force="force_norm"):
        return f"{e[success]:.2f} / {e[force]:.2f}"

    def best(e):
        b = best_point(e["expert_frontier"])
        return f"{point(b)} at {_fmt_setting(frontier.setting_of(b))}"

    def cell(e, c):
        x = e["cells"].get(c)
        if x is None:
            return "-"
        won = ", dominated" if x["dominated_by"] else ", not dominated"
        return point(x, "success_iqm", "force_norm_iqm") + won

    rows = [("expert default", lambda e: point(e["expert_default"])), ("expert best setting", best)]
    rows += [(f"{c} (IQM, {seeds[c]} seeds)", lambda e, c=c: cell(e, c)) for c in cells]
    rows += [("oracle bound", _bound)] * any(e.get("winnable") for e in entries.values())
    lines = ["| | " + " | ".join(t.split("/")[-1] for t in entries) + " |", "|---" * (1 + len(entries)) + "|"]
    lines += ["| " + " | ".join([name, *(f(e) for e in entries.values())]) + " |" for name, f in rows]
    return "\n".join(lines) + "\n"


def render_page(summary: dict, out: Path, images_from: Path, title: bool = False) -> str:
    """The benchmark page (Markdown) from ``summary.json``'s content; images
    are linked relative to ``images_from``."""
    s = summary["settings"]
    rel = os.path.relpath(out, images_from)
    img = lambda name: f"![{name}]({name if rel == '.' else f'{rel}/{name}'})"  # noqa: E731
    lines = [f"# Learning benchmark{' (quick run)' if s['quick'] else ''}", ""] if title else []
    if s["quick"]:
        ran = {c["algo"] for e in summary["tasks"].values() for c in e["cells"].values()}
        budgets = ", ".join(f"{k} {v}" for k, v in s["budgets"].items() if k in ran)
        lines += [
            f"**Quick run** (`python experiments/benchmark.py --quick`): smoke-test budgets ({budgets} env "
            "steps), few seeds and episodes. It shows that the protocol runs end to end; its numbers are "
            "not the benchmark's.",
            "",
        ]
    lines += [
        f"Norm criterion; {s['episodes']} evaluation episodes from seed {s['eval_seed']} for every "
        f"expert setting and policy, {s['robust_episodes']} under each robustness condition. "
        "Cells: IQM over training seeds with 95% stratified-bootstrap intervals; expert points: "
        "Wilson (success) and bootstrap (force, ratio) 95% intervals over episodes. Normalized return: "
        "random policy 0, the expert at its default 1. A cell is *dominated* when an expert setting's "
        "success interval overlaps the cell's with mean force at most the cell's IQM (shown: the "
        "highest-success such setting); "
        "P(improvement) compares the cell's seeds with the expert's best setting on the cell's force "
        "budget (higher success, lower force; 0.5 is a tie). Expert settings: design friction `mu_d` "
        "(the friction the solver assumes) and the knobs that differ from the default (PD natural "
        "frequency and damping, the wrench estimator's smoothing, the estimate in place of the sensor). "
        f"Measured by `{summary.get('command', 'python experiments/benchmark.py')}`"
        + "".join(f" and `{c}`" for c in summary.get("other_commands", []))
        + "; this page is written from its `summary.json`.",
        "",
    ]
    lines += _winnable_section(summary)
    for task, e in summary["tasks"].items():
        lines += _task_section(task, e, summary["figures"], img)
    if summary["across_tasks"]:
        lines += ["## Across tasks", "", "| cell | tasks | normalized return IQM |", "|---|---|---|"]
        for cell, a in summary["across_tasks"].items():
            nr = _fmt_ci(a["normalized_return_iqm"], a["normalized_return_ci"], "{:.2f}")
            lines.append(f"| {cell} | {a['tasks']} | {nr} |")
        lines += ["", img(summary["figures"]["performance profiles"]), ""]
    lines += _cost_section(summary)
    return "\n".join(lines)


def _per_mu(e: dict, oracle: dict) -> float | None:
    """The nominal friction where the oracle is told the episode's (its
    settings are factors on it), else None."""
    return e["nominal_friction"] if "friction" in oracle["told"] else None


def _winnable_section(summary: dict) -> list[str]:
    """Per task and oracle: what it is told, the expert's best, the
    oracle's bound and the verdict."""
    rows = [(t, e, o) for t, e in summary["tasks"].items() for o in _oracles(e)]
    if not rows:
        return []
    lines = [
        "## Which variants can be won",
        "",
        f"A policy beats the frontier when, against every expert setting, its success is at least the "
        f"setting's + {frontier.GAIN:g}, or within {frontier.TIE:g} of it with at most "
        f"{frontier.FORCE_FACTOR:g}x its mean force. The oracle is the expert told what the task hides "
        "(the same controller, swept over the same settings on the same episodes); where no oracle "
        "setting beats the frontier, no policy that only infers what the oracle is told does by statics. "
        "Told the wrench one step old, it knows exactly what a policy can at best infer from the past "
        "without predicting the coming step. Bound: the oracle's least force with success within "
        f"{frontier.TIE:g} of the expert's best, over the best's force. The oracle lines were measured by "
        f"`{summary.get('oracle_command') or 'python experiments/benchmark.py --oracle-only'}`.",
        "",
        "| task | the oracle is told | expert best | oracle bound | force ratio | verdict |",
        "|---|---|---|---|---|---|",
    ]
    brief = lambda p: f"{p['success']:.3f} / {p['force_norm']:.3f} N"  # noqa: E731
    for task, e, o in rows:
        w = o["winnable"]
        best = f"{brief(w['expert_best'])} at {_fmt_setting(w['expert_best'])}"
        bound = f"{brief(w['oracle'])} at {_fmt_setting(w['oracle'], _per_mu(e, o))}"
        told = ", ".join(o["told"])
        lines.append(
            f"| {_slug(task)} | {told} | {best} | {bound} | {w['force_ratio']:.3f} | {w['verdict']} |"
        )
    return lines + [""]


def _task_section(task: str, e: dict, figures: dict, img) -> list[str]:
    d = e["expert_default"]
    lines = [
        f"## {_slug(task)}",
        "",
        f"World friction {e['nominal_friction']:g}; expert default {_fmt_setting(d)}: success "
        f"{_fmt_ci(d['success'], d['success_ci'])}, force {_fmt_ci(d['force_norm'], d['force_norm_ci'])} N.",
        "",
        "| expert setting | success | force norm [N] | objective ratio | frontier |",
        "|---|---|---|---|---|",
    ]
    for p in e["expert_frontier"]:
        lines.append(
            f"| {_fmt_setting(p)} | {_fmt_ci(p['success'], p['success_ci'])} | "
            f"{_fmt_ci(p['force_norm'], p['force_norm_ci'], '{:.2f}')} | {p['objective_ratio']:.3f} | "
            f"{'yes' if p.get('pareto') else ''} |"
        )
    lines.append("")
    if e["cells"]:
        lines += [
            "| cell | seeds | env steps | success IQM | force norm IQM [N] | objective ratio IQM | "
            "normalized return IQM | dominated by | P(improvement) success / force |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for cell, c in e["cells"].items():
            poi = c["probability_of_improvement"]
            cols = [
                cell, str(c["seeds"]), str(c["env_steps"]), _fmt_ci(c["success_iqm"], c["success_ci"]),
                _fmt_ci(c["force_norm_iqm"], c["force_norm_ci"], "{:.2f}"), f"{c['objective_ratio_iqm']:.3f}",
                _fmt_ci(c["normalized_return_iqm"], c["normalized_return_ci"], "{:.2f}"),
                _fmt_setting(c["dominated_by"]),
                f"{poi['success']:.2f} / {poi['force_norm']:.2f} vs {_fmt_setting(poi['reference'])}",
            ]  # fmt: skip
            lines.append("| " + " | ".join(cols) + " |")
        lines.append("")
    for oracle in _oracles(e):
        lines += _oracle_table(e, oracle)
    lines += [img(figures[f"frontier {task}"]), ""]
    if f"curves {task}" in figures:
        lines += [img(figures[f"curves {task}"]), ""]
    if e.get("robustness"):
        lines += _robustness_section(e["robustness"], list(e["cells"]))
    return lines


def _oracle_table(e: dict, oracle: dict) -> list[str]:
    told, per_mu = " and ".join(oracle["told"]), _per_mu(e, oracle)
    scale = " (`mu_d` a factor on the episode's true friction `mu`)" if per_mu else ""
    d, w = oracle["default"], oracle["winnable"]
    lines = [
        f"The oracle, told the {told}{scale}; at the expert's default "
        f"{_fmt_setting(d, per_mu)}: success {_fmt_ci(d['success'], d['success_ci'])}, force "
        f"{_fmt_ci(d['force_norm'], d['force_norm_ci'])} N.",
        "",
        "| oracle setting | success | force norm [N] | objective ratio | frontier |",
        "|---|---|---|---|---|",
    ]
    for p in oracle["frontier"]:
        lines.append(
            f"| {_fmt_setting(p, per_mu)} | {_fmt_ci(p['success'], p['success_ci'])} | "
            f"{_fmt_ci(p['force_norm'], p['force_norm_ci'], '{:.2f}')} | {p['objective_ratio']:.3f} | "
            f"{'yes' if p.get('pareto') else ''} |"
        )
    return lines + ["", f"**{w['verdict'].capitalize()}**: {w['evidence']}.", ""]


def _robustness_section(rob: dict, cells: list[str]) -> list[str]:
    cells = [c for c in cells if any(c in row for row in rob["conditions"].values())]
    lines = [f"Outside the training ranges ({rob['episodes']} episodes; success / force [N]):", ""]
    lines += ["| condition | expert default | expert best | " + " | ".join(cells) + " |"]
    lines += ["|---" * (3 + len(cells)) + "|"]
    brief = lambda r: f"{r['success']:.2f} / {r['force_norm']:.2f}"  # noqa: E731
    for name, row in rob["conditions"].items():
        got = [
            brief(row[c]) + (" (dominated)" if row[c]["dominated_by"] else "") if c in row else "-"
            for c in cells
        ]
        best = f"{brief(row['expert_best'])} ({_fmt_setting(row['expert_best'])})"
        lines.append(f"| {name} | {brief(row['expert_default'])} | {best} | " + " | ".join(got) + " |")
    lines.append("")
    if rob["behind"]:
        worse = sorted({f"{b['cell']} under {b['condition']}" for b in rob["behind"]})
        lines += ["Learned policies fall behind the expert (dominated): " + "; ".join(worse) + ".", ""]
    return lines


# -- the command line ----------------------------------------------------------------------


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python experiments/benchmark.py", description=__doc__.split("\n")[0])
    p.add_argument("--out", default=None, help="results (default experiments/results/benchmark[_quick])")
    p.add_argument("--task", action="append", help=f"Gymnasium id (repeatable; default: {', '.join(TASKS)})")
    p.add_argument("--algo", action="append", help=f"algorithm (repeatable): {', '.join(ALGORITHMS)}")
    p.add_argument("--cell", action="append", help=f"cell (repeatable): {', '.join(CELLS)}")
    p.add_argument("--seeds", type=int, default=None, help=f"training seeds per cell (default {SEEDS})")
    p.add_argument("--episodes", type=int, default=None, help=f"evaluation episodes (default {EPISODES})")
    p.add_argument(
        "--robust-episodes",
        type=int,
        default=None,
        help=f"episodes per condition (default {ROBUST_EPISODES})",
    )
    p.add_argument("--seed", type=int, default=EVAL_SEED, help="first evaluation episode seed")
    p.add_argument("--quick", action="store_true", help="the smoke run: tiny budgets, two cells, 2 seeds")
    p.add_argument("--ray-address", default=None, help="run the training seeds as Ray tasks (local: here)")
    p.add_argument(
        "--docs",
        default=None,
        help="the docs page to write ('' for none; default docs/benchmark.md, none for --quick)",
    )
    p.add_argument(
        "--oracle-only",
        action="store_true",
        help="only the oracles' frontiers (default: every task that hides something), merged into "
        "OUT/summary.json under its settings; trains nothing",
    )
    p.add_argument(
        "--trust-pickle", action="store_true", help="load trained models that exist only as pickles"
    )
    args = p.parse_args(argv)
    if args.docs is None:  # a smoke run leaves the docs' page of the full run alone
        args.docs = "" if args.quick else "docs/benchmark.md"

    seeds = args.seeds if args.seeds is not None else (QUICK["seeds"] if args.quick else SEEDS)
    cells = [c for c in (QUICK["cells"] if args.quick else CELLS)]
    counts = (("seeds", seeds), ("episodes", args.episodes), ("robust-episodes", args.robust_episodes))
    problems = [f"--{n} must be a whole number >= 1, got {v}" for n, v in counts if v is not None and v < 1]
    problems += [f"--seed must be >= 0, got {args.seed}"] if args.seed < 0 else []
    problems += [
        f"unknown task {t!r}; choose from {', '.join(TASKS)}" for t in args.task or [] if t not in TASKS
    ]
    problems += [
        f"unknown algorithm {a!r}; choose from {', '.join(ALGORITHMS)}"
        for a in args.algo or []
        if a not in ALGORITHMS
    ]
    problems += [
        f"unknown cell {c!r}; choose from {', '.join(CELLS)}" for c in args.cell or [] if c not in CELLS
    ]
    if args.algo:
        cells = [c for c in cells if c.split("-")[0] in args.algo]
    if args.cell:
        cells = [c for c in cells if c in args.cell]
    if args.oracle_only:
        given = [("--cell", args.cell), ("--algo", args.algo), ("--seeds", args.seeds)]
        given += [("--ray-address", args.ray_address), ("--episodes", args.episodes)]
        given += [("--robust-episodes", args.robust_episodes)]
        given += [("--seed", args.seed)] if args.seed != EVAL_SEED else []
        given = [(n, v) for n, v in given if v is not None]
        problems += [
            f"--oracle-only takes the settings of the summary it merges into and trains nothing; got {n} {v}"
            for n, v in given
        ]
    if problems:
        print(f"{p.prog}: error: {problems[0]}", file=sys.stderr)
        return 2
    out = args.out or f"experiments/results/benchmark{'_quick' if args.quick else ''}"
    command = " ".join(["python experiments/benchmark.py", *(sys.argv[1:] if argv is None else argv)])
    if args.oracle_only:
        try:
            done = run_oracles(out, args.task, args.docs or None, command=command)
        except (ValueError, RuntimeError) as e:
            print(f"benchmark.py: error: {e}", file=sys.stderr)
            return 2
        print(
            f"{len(done['ran'])} oracle units run, {len(done['skipped'])} already finished; {done['summary']}"
        )
        return 0
    settings = Settings.make(args.quick, args.episodes, args.robust_episodes, args.seed)
    try:
        done = run_benchmark(
            out,
            args.task or TASKS,
            cells,
            seeds,
            settings,
            args.ray_address,
            args.docs or None,
            args.trust_pickle,
            command=command,
        )
    except (SettingsMismatch, RuntimeError) as e:
        print(f"benchmark.py: error: {e}", file=sys.stderr)
        return 2
    print(f"{len(done['ran'])} units run, {len(done['skipped'])} already finished; {done['summary']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

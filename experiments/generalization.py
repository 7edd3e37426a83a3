"""Generalization to new objects: train on some levels of RandomGrasp-v0, test on others.

    python experiments/generalization.py                 # the full run (resumable, cell by cell)
    python experiments/generalization.py --quick         # a smoke run (minutes)

For every number of training levels ``L`` in ``levels`` (0: unlimited) and
every training seed, the fast PPO (:mod:`agents.fast_ppo`, from scratch) is
trained on ``graspgym/RandomGrasp-v0`` with ``num_levels=L`` (levels
``[0, L)``), then evaluated deterministically by :func:`agents.evaluate.evaluate`
on ``test_levels`` held-out levels (``start_level`` = 1,000,000: one episode
per level, level ``1_000_000 + e`` with seed ``e``) and on as many episodes
of its own training levels. The expert (:class:`agents.expert.OptimalForceExpert`)
plays the same held-out levels. Per cell: success rate, objective ratio
(the criterion of the commanded forces over the level's optimum), force
norm, and the train/test gap of success. A cell whose result file exists is
not run again, so a killed run resumes where it stopped; the training runs
resume from their own checkpoints. Each cell file records the settings it
ran under (budget, held-out levels, extra arguments), and one that differs
from the run's is refused, never relabelled.

Writes ``experiments/results/generalization/`` (``--quick``:
``generalization_quick/`` beside it, unless ``--out`` is given): one JSON per cell under
``cells/``, ``summary.json`` (per ``L``: mean and range over seeds),
``summary.md`` (the table the docs page includes) and
``generalization.png`` (test success and objective ratio against ``L``).
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np

import graspgym  # noqa: F401 - registers the ids

ENV_ID = "graspgym/RandomGrasp-v0"
HELD_OUT = 1_000_000
ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "experiments" / "results" / "generalization"
QUICK_OUT = OUT.with_name("generalization_quick")


@dataclass
class Config:
    levels: tuple[int, ...] = (1, 10, 100, 1000, 0)
    """numbers of training levels (0: unlimited)"""
    seeds: tuple[int, ...] = (0, 1, 2)
    """training seeds"""
    total_timesteps: int = 200_000
    """env steps budget of each training run (it stops earlier at the target)"""
    test_levels: int = 200
    """held-out levels, one episode each"""
    out: str | None = None
    """where the results go (default: results/generalization, --quick: results/generalization_quick)"""
    quick: bool = False
    """a smoke run: two level counts, one seed, a small budget, 20 test levels"""
    extra: dict = field(default_factory=dict)
    """more arguments of agents.fast_ppo.Args (JSON)"""


class LevelSequence(gym.Wrapper):
    """Each ``reset`` plays the next level of ``levels`` (``options["level"]``)."""

    def __init__(self, env, levels):
        super().__init__(env)
        self.levels, self._next = list(levels), 0

    def reset(self, *, seed=None, options=None):
        level = self.levels[self._next % len(self.levels)]
        self._next += 1
        return self.env.reset(seed=seed, options={**(options or {}), "level": level})


def held_out(policy_of, count: int, seed: int = 0) -> dict:
    """:func:`agents.evaluate.evaluate` of ``policy_of(env)`` on levels
    ``HELD_OUT + e`` for ``e < count`` (seeds ``seed + e``)."""
    from agents.evaluate import evaluate

    env = LevelSequence(gym.make(ENV_ID), [HELD_OUT + e for e in range(count)])
    return evaluate(policy_of(env), env, episodes=count, seed=seed)


def on_training_levels(policy_of, num_levels: int, count: int, seed: int = 0) -> dict:
    """:func:`agents.evaluate.evaluate` on episodes of the training levels."""
    from agents.evaluate import evaluate

    env = gym.make(ENV_ID, num_levels=num_levels)
    return evaluate(policy_of(env), env, episodes=count, seed=seed)


KEYS = ("success_rate", "mean_objective_ratio", "mean_force_norm")


def settings(cfg: Config) -> dict:
    """What a cell's numbers depend on beyond its levels and seed (recorded in its file)."""
    return {"total_timesteps": cfg.total_timesteps, "test_levels": cfg.test_levels, "extra": cfg.extra}


def run_cell(cfg: Config, num_levels: int, seed: int, cells: Path) -> dict:
    """Train and evaluate one cell, or read its result file (``ValueError`` if
    that ran under other :func:`settings`)."""
    from agents.fast_ppo import Args, train
    from agents.policies import load_policy

    file = cells / f"levels{num_levels}_seed{seed}.json"
    if file.is_file():
        result = json.loads(file.read_text())
        if result.get("settings") != settings(cfg):
            raise ValueError(
                f"{file} ran under {result.get('settings')}, not {settings(cfg)}: pass those settings,"
                " or another --out"
            )
        return result
    stem = cells.parent / "models" / f"levels{num_levels}_seed{seed}"
    args = Args(
        env_id=ENV_ID,
        env_kwargs={"num_levels": num_levels},
        seed=seed,
        total_timesteps=cfg.total_timesteps,
        out=str(stem),
        command=" ".join(sys.argv),
        **cfg.extra,
    )
    t0 = time.perf_counter()
    sidecar = train(args)
    policy = lambda env: load_policy(str(stem), env)  # noqa: E731
    test = held_out(policy, cfg.test_levels)
    train_levels = on_training_levels(policy, num_levels, cfg.test_levels, seed=HELD_OUT)
    result = {
        "num_levels": num_levels,
        "seed": seed,
        "settings": settings(cfg),
        "env_steps": sidecar["timesteps"],
        "best_step": sidecar["best_step"],
        "train_wall_time_s": time.perf_counter() - t0,
        "test": {k: test[k] for k in KEYS},
        "train": {k: train_levels[k] for k in KEYS},
        "gap_success": train_levels["success_rate"] - test["success_rate"],
    }
    file.write_text(json.dumps(result, indent=2))
    return result


def summarize(cfg: Config, results: list[dict], expert: dict) -> dict:
    """Per number of levels: the mean, min and max over seeds of each figure."""
    rows = []
    for L in cfg.levels:
        cell = [r for r in results if r["num_levels"] == L]
        row = {"num_levels": L, "seeds": [r["seed"] for r in cell]}
        for part in ("test", "train"):
            for k in KEYS:
                v = np.array([r[part][k] for r in cell], dtype=float)
                row[f"{part}_{k}"] = {"mean": float(v.mean()), "min": float(v.min()), "max": float(v.max())}
        row["gap_success"] = float(np.mean([r["gap_success"] for r in cell]))
        rows.append(row)
    config = asdict(cfg)
    out = Path(cfg.out).resolve()
    if out.is_relative_to(ROOT):  # the repo's own results name no machine's path
        config["out"] = str(out.relative_to(ROOT))
    return {"config": config, "expert_test": {k: expert[k] for k in KEYS}, "rows": rows}


def markdown(summary: dict) -> str:
    """The table of the docs page."""
    e = summary["expert_test"]
    lines = [
        "| training levels | test success | test objective ratio | train success | gap | force norm [N] |",
        "|---|---|---|---|---|---|",
    ]
    for r in summary["rows"]:
        name = "unlimited" if r["num_levels"] == 0 else str(r["num_levels"])
        ts, tr, trs = r["test_success_rate"], r["test_mean_objective_ratio"], r["train_success_rate"]
        lines.append(
            f"| {name} | {ts['mean']:.3f} ({ts['min']:.2f}-{ts['max']:.2f}) | {tr['mean']:.3f}"
            f" | {trs['mean']:.3f} | {r['gap_success']:+.3f} | {r['test_mean_force_norm']['mean']:.2f} |"
        )
    lines.append(
        f"| expert | {e['success_rate']:.3f} | {e['mean_objective_ratio']:.3f} | - | - |"
        f" {e['mean_force_norm']:.2f} |"
    )
    n = len(summary["rows"][0]["seeds"]) if summary["rows"] else 0
    cfg = summary["config"]
    return (
        f"Held-out levels: {cfg['test_levels']} (from level {HELD_OUT:,}), one episode each; training"
        f" seeds per row: {n} (mean, and the range over seeds in brackets); budget {cfg['total_timesteps']:,}"
        " env steps per run (a run stops earlier once its training levels reach the fast learner's"
        " target).\n\n" + "\n".join(lines) + "\n"
    )


def figure(summary: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = summary["rows"]
    top = max([r["num_levels"] for r in rows] + [1]) * 10
    x = [r["num_levels"] or top for r in rows]
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    for ax, key, label in (
        (axes[0], "success_rate", "success rate"),
        (axes[1], "mean_objective_ratio", "objective ratio"),
    ):
        for part, style in (("test", "o-"), ("train", "s--")):
            m = [r[f"{part}_{key}"]["mean"] for r in rows]
            lo = [r[f"{part}_{key}"]["mean"] - r[f"{part}_{key}"]["min"] for r in rows]
            hi = [r[f"{part}_{key}"]["max"] - r[f"{part}_{key}"]["mean"] for r in rows]
            ax.errorbar(x, m, yerr=[lo, hi], fmt=style, capsize=3, label=f"{part} levels")
        ax.axhline(summary["expert_test"][key], color="k", ls=":", label="expert (test)")
        ax.set_xscale("log")
        ax.set_xticks(x, ["∞" if r["num_levels"] == 0 else str(r["num_levels"]) for r in rows])
        ax.set_xlabel("training levels")
        ax.set_ylabel(label)
    axes[0].legend(fontsize=8)
    fig.suptitle("RandomGrasp-v0: fast PPO from scratch, held-out levels")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(cfg: Config) -> int:
    from agents.expert import OptimalForceExpert

    if cfg.quick:
        cfg.levels, cfg.seeds, cfg.total_timesteps, cfg.test_levels = (1, 0), (0,), 60_000, 20
    cfg.out = str(cfg.out or (QUICK_OUT if cfg.quick else OUT))
    for L in cfg.levels:
        if int(L) != L or L < 0:
            print(f"levels must be whole numbers >= 0, got {L!r}", file=sys.stderr)
            return 2
    if not cfg.seeds or any(int(s) != s or s < 0 for s in cfg.seeds):
        print(f"seeds must be one or more whole numbers >= 0, got {cfg.seeds!r}", file=sys.stderr)
        return 2
    out = Path(cfg.out)
    cells = out / "cells"
    cells.mkdir(parents=True, exist_ok=True)
    try:
        results = [run_cell(cfg, L, s, cells) for L in cfg.levels for s in cfg.seeds]
    except ValueError as exc:
        print(f"generalization.py: error: {exc}", file=sys.stderr)
        return 2
    expert = held_out(OptimalForceExpert, cfg.test_levels)
    summary = summarize(cfg, results, expert)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    (out / "summary.md").write_text(markdown(summary))
    figure(summary, out / "generalization.png")
    print(markdown(summary))
    return 0


if __name__ == "__main__":
    import tyro

    sys.exit(main(tyro.cli(Config)))

"""The impending motion of every arc checked in the world: the paper grasp and
the two- and four-finger presets, the three criteria, both finger models.

    python experiments/motion_check.py [--out experiments/results/motion]

Writes ``motion.md`` (predicted and measured motion side by side per arc,
and the agreement per grasp, criterion and finger model), ``motion.json`` and
``motion_{grasp}_{criterion}_{fingers}.png`` (:func:`graspgym.graphs.plots.figure_motion`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import tyro

import graspgym
from graspgym import presets
from graspgym.envs.motion_check import EPS, check_motion
from graspgym.graphs.plots import figure_motion, save


@dataclass
class Config:
    out: str = "experiments/results/motion"
    """output directory"""
    grasps: tuple[str, ...] = ("paper", "two_finger", "four_finger")
    """preset grasps to check"""
    fingers: tuple[str, ...] = ("force", "held")
    """finger models whose predictions are checked"""
    eps: float = EPS
    """world friction is (1 - eps) x the design friction"""


def main() -> None:
    cfg = tyro.cli(Config, description=__doc__)
    out = Path(cfg.out)
    checks = [
        check_motion(g, o, fingers=f, eps=cfg.eps)
        for f in cfg.fingers
        for g in cfg.grasps
        for o in graspgym.OBJECTIVES
    ]
    summary = ["| fingers | grasp | " + " | ".join(graspgym.OBJECTIVES) + " |", "|---" * 5 + "|"]
    for f in cfg.fingers:
        for g in cfg.grasps:
            row = [c for c in checks if c.fingers == f and c.grasp == g]
            cells = [f"{sum(a.agree for a in c.arcs)}/{len(c.arcs)} ({100 * c.agreement:.0f}%)" for c in row]
            summary.append(f"| {f} | {g} | " + " | ".join(cells) + " |")
    lines = [
        "# Impending motion checked in the world",
        "",
        "Arcs that agree, per criterion:",
        "",
        *summary,
        "",
    ]
    for c in checks:
        lines += [f"## {c.grasp}, {c.criterion}, {c.fingers} fingers", "", "```", c.table(), "```", ""]
        print(
            save(
                figure_motion(c, presets.get(c.grasp)),
                out / f"motion_{c.grasp}_{c.criterion}_{c.fingers}.png",
            )
        )
    out.mkdir(parents=True, exist_ok=True)
    (out / "motion.md").write_text("\n".join(lines))
    (out / "motion.json").write_text(json.dumps([c.as_dict() for c in checks], indent=2))
    print("\n".join(summary))
    print(out / "motion.md")


if __name__ == "__main__":
    main()

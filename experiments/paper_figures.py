"""The paper's figures: the three-fingered square under a unit force swept
over every direction, for the three criteria, plus the torque and
off-centre-force sweeps.

    python experiments/paper_figures.py [--out experiments/results/paper]

Writes per criterion ``{criterion}_{forces,objective,friction}.png`` and
``{criterion}_sweep.csv``, ``criteria.png`` comparing them, ``arcs.md`` (the
motion arcs), and the same for a force applied off the centre of mass
(``offset_*``: the moment varies with the direction), and for directions in
the (fx, mz) plane, which pass through the pure torques at 90 and 270 deg
(``fx_mz_*``). The arcs are labelled by the impending motion of ``fingers``
(``force``: the force-controlled fingers the world simulates; ``held``: the
paper's kinematics); ``arcs.md`` also lists the centre-force arcs of the
other model for comparison.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import tyro

import graspgym
from graspgym import presets
from graspgym.graphs.plots import save_all
from graspgym.graphs.sweep import sweep


@dataclass
class Config:
    out: str = "experiments/results/paper"
    """output directory"""
    step_deg: float = 0.5
    """angular resolution of the sweeps [deg]"""
    offset: tuple[float, float] = (0.0, 0.5)
    """application point of the off-centre force, relative to the centre"""
    fingers: str = "force"
    """finger model of the motion labels: force (force-controlled, the world's) or held (the paper's)"""


def main() -> None:
    cfg = tyro.cli(Config, description=__doc__)
    out = Path(cfg.out)
    grasp = presets.paper()
    other = "held" if cfg.fingers == "force" else "force"
    lines = [
        "# Motion arcs of the paper's grasp",
        "",
        f"Impending motion with {cfg.fingers} fingers (`graspgym.quality.impending_motion`); the last",
        f"sections read the centre-force arcs with {other} fingers.",
        "",
    ]
    cases = (("", {}), ("offset_", {"offset": cfg.offset}), ("fx_mz_", {"plane": ("fx", "mz")}))
    titles = {
        "": "unit force at the centre",
        "offset_": f"unit force applied at {cfg.offset}",
        "fx_mz_": "unit wrench in the (fx, mz) plane (pure torque at 90 and 270 deg)",
    }
    for prefix, kwargs in cases:
        sweeps = [
            sweep(grasp, o, step_deg=cfg.step_deg, fingers=cfg.fingers, **kwargs) for o in graspgym.OBJECTIVES
        ]
        for s in sweeps:
            lines += [f"## {s.criterion}, {titles[prefix]}", "", "```", s.describe_arcs(), "```", ""]
        for path in save_all(sweeps, out, prefix=prefix, csv=True):
            print(path)
    for o in graspgym.OBJECTIVES:
        s = sweep(grasp, o, step_deg=cfg.step_deg, fingers=other)
        lines += [f"## {o}, {titles['']}, {other} fingers", "", "```", s.describe_arcs(), "```", ""]
    (out / "arcs.md").write_text("\n".join(lines))
    print(out / "arcs.md")


if __name__ == "__main__":
    main()

"""How often the planar norm solver still calls Clarabel, on RandomGrasp-v0's levels.

    python experiments/clarabel_share.py [--levels 300] [--wrenches 4] [--seed 0]

For each finger count (2 to 5), a new solver per level (its design grasp,
:func:`graspgym.envs.core.level_solver`) solves ``--wrenches`` random
wrenches (directions uniform, magnitudes ``U[0.2, 1]`` N, moments
``N(0, 0.01)`` N m), as an episode's first wrenches meet it; the table
counts the queries that Clarabel answered: the normal forces' path
(``PlanarNorm.solve_conic``) and the tangential tie-break
(``TangentialTieBreak.answer_conic``), each as a share of all queries.
"""

from __future__ import annotations

import argparse
from collections import Counter

import numpy as np

from graspgym.envs.core import level_solver
from graspgym.envs.levels import LevelSpec
from graspgym.forces.paths.planar_norm import PlanarNorm
from graspgym.forces.tangential import TangentialTieBreak

FIRST = 4 * 10**7  # levels the tests do not draw
_STEPS = ((PlanarNorm, "solve_conic"), (TangentialTieBreak, "answer_conic"))  # Clarabel's two entries


def count(n_fingers: int, levels: int, wrenches: int, seed: int) -> Counter:
    """Queries, and those Clarabel answered per step, over ``levels`` new levels."""
    calls: Counter = Counter()
    originals = {cls: cls.__dict__[name] for cls, name in _STEPS}

    def counted(cls, name):
        def call(self, *args):
            calls[name] += 1
            return originals[cls](self, *args)

        return call

    for cls, name in _STEPS:
        setattr(cls, name, counted(cls, name))
    try:
        rng, spec = np.random.default_rng(seed), LevelSpec(n_fingers=n_fingers)
        for k in range(FIRST, FIRST + levels):
            solver = level_solver(k, spec, "norm", 0.8).copy()
            for _ in range(wrenches):
                theta = rng.uniform(0, 2 * np.pi)
                w = rng.uniform(0.2, 1.0) * np.array([np.cos(theta), np.sin(theta), 0.0])
                w[2] = rng.normal(0.0, 0.01)
                solver.solve(w)
                calls["queries"] += 1
    finally:
        for cls, name in _STEPS:
            setattr(cls, name, originals[cls])
    return calls


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--levels", type=int, default=300)
    parser.add_argument("--wrenches", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print(f"{'fingers':>7}  {'queries':>7}  {'normal forces':>13}  {'tie-break':>9}")
    for n in (2, 3, 4, 5):
        c = count(n, args.levels, args.wrenches, args.seed)
        q = c["queries"]
        print(f"{n:>7}  {q:>7}  {c['solve_conic'] / q:>13.1%}  {c['answer_conic'] / q:>9.1%}")


if __name__ == "__main__":
    main()

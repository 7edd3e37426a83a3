"""Spatial programs, every criterion: exact second-order cones (or, with
``cone_edges``, their inscribed pyramids), soft fingers' torsion.

The compiled interior point and its certified Newton polish
(:mod:`graspgym.forces.spatial`); where they do not finish, Clarabel (minimax:
the LP, then the norm tie-break on a level relaxed by ``1e-9`` of the wrench,
not certified), polished where the cones are exact, else projected onto the
equilibrium. Nothing is learned: no lookups, no revision.
"""

from __future__ import annotations

import numpy as np

from ..check import AnswerCheck
from ..conic import solve_conic
from ..polish import polish_spatial
from ..program import ForceProgram
from ..spatial import CompiledSpatial

__all__ = ["Spatial"]


class Spatial:
    """The path of one spatial program and criterion (module docstring)."""

    revision = None
    LOOKUP_METHOD = "polished"  # never used: its lookups never hit

    def __init__(self, program: ForceProgram, objective: str, f_ref: float, check: AnswerCheck):
        self.program, self.objective, self.f_ref = program, objective, f_ref
        self.compiled = CompiledSpatial(program, objective, f_ref)

    def copy(self) -> Spatial:
        return self  # nothing learned, nothing to copy

    def answers_for(self, other: Spatial) -> bool:
        return True

    def solve(self, p: np.ndarray) -> tuple[np.ndarray | None, str]:
        x, method = self.compiled.solve(p)
        if x is not None:
            return x, method
        pr = self.program
        b = pr.rhs(-p)
        res = solve_conic(pr, b, self.objective, f_ref=self.f_ref)
        if res.infeasible or not res.ok:
            return None, res.failure
        if self.objective == "minimax":  # tie-break on a relaxed level: not certified
            scale = max(float(np.abs(p).max()), 1e-300)
            res2 = solve_conic(pr, b, "norm", level=res.t + 1e-9 * scale)
            if res2.ok:
                res = res2
        elif pr.soc:
            x = polish_spatial(pr, res.x, b, self.objective, self.f_ref)
            if x is not None:
                return x, "polished"
        return pr.project(res.x, -p), "interior-point"

    def lookup_batch(self, P: np.ndarray, learn: bool) -> tuple[np.ndarray, np.ndarray]:
        return np.full((P.shape[0], self.program.nx), np.nan), np.zeros(P.shape[0], dtype=bool)

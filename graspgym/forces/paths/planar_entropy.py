"""Planar ``entropy``: ``min sum_i u_i log u_i - u_i + 1``, ``u = f_n / f_ref``.

Active-set Newton (:mod:`graspgym.forces.entropy`) from the active set of
the nearest parameter solved before; where it does not converge, Clarabel's
solution gives the active set to start from (its tight rows, then the rows
whose multiplier exceeds their slack).
"""

from __future__ import annotations

import copy

import numpy as np

from ..check import AnswerCheck
from ..conic import solve_conic
from ..entropy import EntropyActiveSet
from ..program import ForceProgram
from .planar import parameter_scale

__all__ = ["PlanarEntropy"]


class PlanarEntropy:
    LOOKUP_METHOD = "newton"
    """The entropy path of one planar program (module docstring)."""

    def __init__(self, program: ForceProgram, objective: str, f_ref: float, check: AnswerCheck):
        self.program, self.f_ref = program, f_ref
        self.scale = parameter_scale(program)
        self.active_set = EntropyActiveSet(program, f_ref)

    def copy(self) -> PlanarEntropy:
        new = copy.copy(self)
        new.active_set = self.active_set.copy()
        return new

    @property
    def revision(self) -> tuple[int, int]:
        return self.active_set.revision

    def answers_for(self, other: PlanarEntropy) -> bool:
        return True

    def solve(self, p: np.ndarray) -> tuple[np.ndarray | None, str]:
        pr = self.program
        ps = p * self.scale
        x = self.active_set.solve(ps)
        if x is not None:
            return x, "newton"
        res = solve_conic(pr, pr.rhs(-p), "entropy", f_ref=self.f_ref)
        if res.infeasible or not res.ok:
            return None, res.failure
        scale = max(float(np.abs(ps).max()), 1e-300)
        slack = pr.C @ res.x
        for mask in (slack <= 1e-7 * scale, res.lin_dual > slack):
            x = self.active_set.solve(ps, start=frozenset(np.flatnonzero(mask).tolist()))
            if x is not None:
                return x, "newton"
        return pr.project(res.x, -p), "interior-point"

    def lookup_batch(self, P: np.ndarray, learn: bool) -> tuple[np.ndarray, np.ndarray]:
        """Entropy's whole active-set iteration where ``learn`` (remembering
        faces as :meth:`solve` does); otherwise only guessed faces that are optimal."""
        return self.active_set.solve_batch(np.ascontiguousarray(P * self.scale), learn=learn, iterate=learn)

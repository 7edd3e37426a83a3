"""Planar ``norm``: ``min ||f_n||_2``, a QP whose solution is piecewise linear in ``p = -w``.

Its regions are learned and certified by their KKT conditions
(:mod:`graspgym.forces.regions`); a wrench inside a known region costs one
matrix product. A wrench outside them starts cold: the compiled interior
point (:func:`graspgym.forces.socp.ipm`) reads an active set off its
solution (multipliers above slacks), learned when the wrench lies inside
its region by :data:`~graspgym.forces.regions.STRICT`
(:meth:`~graspgym.forces.regions.RegionCache.learn_strict`: the region an
accurate solution teaches, so Clarabel's would teach the same); Clarabel
solves the rest (boundaries of regions, degenerate multipliers, infeasible
programs) and teaches its region.
"""

from __future__ import annotations

import numpy as np

from ...objectives import NORM
from ..check import CHECK_RTOL, AnswerCheck
from ..conic import solve_conic
from ..polish import cone_columns
from ..program import ForceProgram
from ..regions import RegionCache
from ..socp import STALLED, ipm
from .planar import (
    COLD_ITER,
    COLD_TOL,
    LearnsRegions,
    learn_region,
    normal_hessian,
    parameter_scale,
    scaled_equilibrium,
)

__all__ = ["PlanarNorm"]


class PlanarNorm(LearnsRegions):
    """The norm path of one planar program (module docstring)."""

    LOOKUP_METHOD = "region"

    def __init__(self, program: ForceProgram, objective: str, f_ref: float, check: AnswerCheck):
        E, D_E = scaled_equilibrium(program)
        C, H = program.C, normal_hessian(program)
        self._setup(program, check, parameter_scale(program), H, E, D_E, C, program.n, cone_columns(program))

    @classmethod
    def of_arrays(cls, check: AnswerCheck, scale, H, E, D_E, C, n: int) -> PlanarNorm:
        """The path of a program given by its arrays (``scale``, :func:`normal_hessian`,
        :func:`scaled_equilibrium`, ``C``; point contacts: no second-order
        cones) without the program: :meth:`answer_compiled` needs none, and
        :meth:`solve_conic` needs :attr:`program` set first."""
        path = object.__new__(cls)
        path._setup(None, check, scale, H, E, D_E, C, n, (np.zeros((0, 3), np.int64), np.zeros(0)))
        return path

    def _setup(self, program, check, scale, H, E, D_E, C, n, cones) -> None:
        self.program, self.check, self.scale, self._n = program, check, scale, n
        self.regions = RegionCache(H, E, D_E, C, np.zeros((C.shape[0], D_E.shape[1])))
        nx = E.shape[1]
        self._E, self._C = np.ascontiguousarray(E), np.ascontiguousarray(C)
        self._cold = (np.zeros(nx), np.zeros(C.shape[0]), *cones)
        self._x0 = np.zeros(nx)
        self._x0[:n] = 1.0  # strictly inside every cone

    def answers_for(self, other: PlanarNorm) -> bool:
        return True  # a copy's regions come after this one's: a hit here is a hit there

    def solve(self, p: np.ndarray) -> tuple[np.ndarray | None, str]:
        x = self.answer_compiled(p)
        return (x, "region") if x is not None else self.solve_conic(p)

    def answer_compiled(self, p: np.ndarray) -> np.ndarray | None:
        """The answer at ``p`` from the learned regions or the compiled
        interior point (:meth:`_solve_cold`), or ``None`` where Clarabel answers."""
        ps = p * self.scale
        x = self.regions.lookup(ps)
        return x if x is not None else self._solve_cold(p, ps)

    def solve_conic(self, p: np.ndarray) -> tuple[np.ndarray | None, str]:
        """Clarabel's answer at ``p`` and the region it teaches (:meth:`solve` after
        :meth:`answer_compiled` found none)."""
        res = solve_conic(self.program, self.program.rhs(-p), "norm")
        if res.infeasible or not res.ok:
            return None, res.failure
        return learn_region(self.regions, p * self.scale, res, res.lin_dual, p, self.check)

    def _solve_cold(self, p: np.ndarray, ps: np.ndarray) -> np.ndarray | None:
        """The region-exact answer at ``p`` from the compiled interior point's
        active set (module docstring), or ``None``."""
        b = np.zeros(self._E.shape[0])
        b[: len(ps)] = ps
        s = float(np.abs(b).max())
        if s == 0.0:
            return None
        c, h, soc, mu = self._cold
        status, x, _, z, _ = ipm(
            NORM, self._n, 1.0, c, self._E, b / s, self._C, h, soc, mu, self._x0, COLD_TOL, COLD_ITER
        )
        if status == STALLED:
            return None
        accept = lambda x: self.check.violation(x, p) <= CHECK_RTOL  # noqa: E731
        return self.regions.learn_iterate(ps, s, x, z, self._C @ x, accept)

    def lookup_batch(self, P: np.ndarray, learn: bool) -> tuple[np.ndarray, np.ndarray]:
        return self.regions.lookup_batch(np.ascontiguousarray(P * self.scale))

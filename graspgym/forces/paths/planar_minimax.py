"""Planar ``minimax``: ``min max_i f_n,i``, ties broken by the smallest ``||f_n||_2``.

An LP, then a QP on its optimal face. The LP's value is ``max_j y_j p_s``
over the dual vertices ``y_j`` met so far (exact where one of them is
optimal), so the tie-break is the parametric QP ``min 1/2 ||f_n||^2``
subject to ``f_n <= level`` in the parameter ``(p_s, level)``, learned region
by region like :mod:`.planar_norm`. The level carries a relative margin
``LEVEL_MARGIN`` over the LP's value (a dual bound).
"""

from __future__ import annotations

import numpy as np

from ..check import AnswerCheck
from ..conic import solve_conic
from ..kernels import with_level, with_level_batch
from ..program import ForceProgram
from ..regions import RegionCache
from .planar import LearnsRegions, learn_region, normal_hessian, parameter_scale, scaled_equilibrium

__all__ = ["PlanarMinimax", "LEVEL_MARGIN"]

LEVEL_MARGIN = 1e-10
"""Relative slack added to the minimax level (a dual bound) for the tie-break."""


class PlanarMinimax(LearnsRegions):
    LOOKUP_METHOD = "region"
    """The minimax path of one planar program (module docstring)."""

    def __init__(self, program: ForceProgram, objective: str, f_ref: float, check: AnswerCheck):
        self.program, self.check = program, check
        self.scale = parameter_scale(program)
        n, m, me, nx = program.n, program.m, program.E.shape[0], program.nx
        E, D_E = scaled_equilibrium(program)
        C = program.C
        S = np.zeros((n, nx))
        S[:, :n] = -np.eye(n)
        D_C = np.zeros((C.shape[0] + n, m + 1))
        D_C[C.shape[0] :, m] = -1.0
        self.regions = RegionCache(
            normal_hessian(program), E, np.hstack([D_E, np.zeros((me, 1))]), np.vstack([C, S]), D_C
        )
        self.duals = np.zeros((0, m))
        """the dual vertices ``y_j`` met so far (rows; level = max_j y_j p); replaced, never
        changed in place, so copies share it"""

    @property
    def revision(self) -> tuple[int, int]:
        return self.regions.revision, len(self.duals)

    def answers_for(self, other: PlanarMinimax) -> bool:
        """Lookups read the level off every dual vertex known: a copy that
        met another one answers for itself."""
        return len(other.duals) == len(self.duals)

    def solve(self, p: np.ndarray) -> tuple[np.ndarray | None, str]:
        pr = self.program
        ps = p * self.scale
        if len(self.duals):
            x = self.regions.lookup(with_level(self.duals, ps, LEVEL_MARGIN))
            if x is not None:
                return x, "region"
        res = solve_conic(pr, pr.rhs(-p), "minimax")
        if res.infeasible or not res.ok:
            return None, res.failure
        self._add_dual(res)
        q = with_level(self.duals, ps, LEVEL_MARGIN)
        x = self.regions.lookup(q)
        if x is not None:
            return x, "region"
        res2 = solve_conic(pr, pr.rhs(-p), "norm", level=q[-1])
        if not res2.ok:
            return pr.project(res.x, -p), "interior-point"
        return learn_region(
            self.regions, q, res2, np.concatenate([res2.lin_dual, res2.level_dual]), p, self.check
        )

    def lookup_batch(self, P: np.ndarray, learn: bool) -> tuple[np.ndarray, np.ndarray]:
        if not len(self.duals):
            return np.full((P.shape[0], self.program.nx), np.nan), np.zeros(P.shape[0], dtype=bool)
        Ps = np.ascontiguousarray(P * self.scale)
        return self.regions.lookup_batch(with_level_batch(self.duals, Ps, LEVEL_MARGIN))

    def _add_dual(self, res) -> None:
        """Keep the LP dual of a minimax solution as an exact vertex: the
        least-norm solution of the dual equations on the active constraints
        ``E' y + C_A' v - S_L' s = 0, sum s = 1`` (kept when ``v, s >= 0``)."""
        pr = self.program
        n, nx, me = pr.n, pr.nx, pr.E.shape[0]
        scale = max(float(np.abs(res.x).max(initial=0.0)), 1e-300)
        act = np.flatnonzero(pr.C @ res.x <= 1e-7 * scale)
        lev = np.flatnonzero(res.t - res.x[:n] <= 1e-7 * scale)
        S = np.zeros((len(lev), nx))
        S[np.arange(len(lev)), lev] = 1.0
        A = np.zeros((nx + 1, me + len(act) + len(lev)))
        A[:nx, :me] = pr.E.T
        A[:nx, me : me + len(act)] = pr.C[act].T
        A[:nx, me + len(act) :] = -S.T
        A[nx, me + len(act) :] = 1.0
        rhs = np.zeros(nx + 1)
        rhs[nx] = 1.0
        z = np.linalg.lstsq(A, rhs, rcond=None)[0]
        exact = np.abs(A @ z - rhs).max() < 1e-12 and z[me:].min(initial=0.0) >= -1e-12
        y = (z[: pr.m] if exact else res.eq_dual[: pr.m]) / self.scale  # level = max_j y_j p_s
        if not len(self.duals) or np.abs(self.duals - y).max(axis=1).min() > 1e-9:
            self.duals = np.vstack([self.duals, y])

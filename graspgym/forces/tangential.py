"""Planar tangential forces where the normal forces and equilibrium leave them free.

Where the tangential unknowns outnumber what the equilibrium equations fix,
the answer's ``f_t`` is the smallest in L2 norm that balances the optimal
``f_n`` inside the cones::

    minimize 1/2 ||f_t||^2   subject to   E_t f_t = D_E p_s - E_n f_n,   C_t f_t >= -C_n f_n

a parametric QP in ``q = (p_s, f_n)`` whose regions are learned and certified
like the planar criteria's (:mod:`graspgym.forces.regions`): from the
compiled interior point's iterate where it converges (started at ``f_t =
0``, strictly inside the cones of the contacts with ``f_n,i > 0``; a
contact without normal force has ``f_t,i = 0``) and teaches a region, else
from Clarabel's ``tangent`` program.
"""

from __future__ import annotations

import numpy as np

from ..objectives import NORM
from .conic import solve_conic
from .paths.planar import COLD_ITER, COLD_TOL, LearnsRegions, parameter_scale, scaled_equilibrium
from .program import ForceProgram, rank_deficient
from .regions import RegionCache
from .socp import STALLED, ipm

__all__ = ["TangentialTieBreak"]

LEAST_NORM_MARGIN = 1e-9
"""How much smaller (relative to the answer's largest force) Clarabel's
``f_t`` must be than the answer's own to replace it where it teaches no region."""


class TangentialTieBreak(LearnsRegions):
    """The least-norm tangential forces of one planar program (module docstring)."""

    def __init__(self, program: ForceProgram):
        E, D_E = scaled_equilibrium(program)
        self._setup(program, parameter_scale(program), E, D_E, program.C, program.n)

    @classmethod
    def of_arrays(cls, scale, E, D_E, C, n: int) -> TangentialTieBreak:
        """The tie-break of a program given by its arrays (:func:`scaled_equilibrium`,
        ``C``) without the program: :meth:`answer_compiled` needs none, and
        :meth:`answer_conic` needs :attr:`program` set first."""
        tie = object.__new__(cls)
        tie._setup(None, scale, E, D_E, C, n)
        return tie

    def _setup(self, program, scale, E, D_E, C, n) -> None:
        self.program, self.scale, self._n = program, scale, n
        self.regions = RegionCache(
            np.eye(E.shape[1] - n),
            E[:, n:],
            np.hstack([D_E, -E[:, :n]]),
            C[:, n:],
            np.hstack([np.zeros((C.shape[0], D_E.shape[1])), -C[:, :n]]),
        )

    @classmethod
    def of(cls, program: ForceProgram) -> TangentialTieBreak | None:
        """The tie-break of a planar program whose ``f_t`` ``f_n`` does not fix, else ``None``."""
        return cls(program) if program.tangent_rank_deficient() else None

    def choose(self, p: np.ndarray, x: np.ndarray) -> np.ndarray:
        """``x`` with its tangential part the tie-break's at ``p = -w``: a
        region's, or where Clarabel's answer teaches none, Clarabel's ``f_t``
        at tight tolerances if it is smaller (:data:`LEAST_NORM_MARGIN`),
        else ``x``'s own."""
        ft = self.answer_compiled(p, x)
        return self.with_tangential(x, ft) if ft is not None else self.answer_conic(p, x)

    def with_tangential(self, x: np.ndarray, ft: np.ndarray) -> np.ndarray:
        return np.concatenate([x[: self._n], ft])

    def answer_compiled(self, p: np.ndarray, x: np.ndarray) -> np.ndarray | None:
        """The tie-break's ``f_t`` at ``p`` and ``x``'s ``f_n`` from the learned
        regions or the compiled interior point (or ``x``'s own where the
        equations fix it, :meth:`_solve_cold`), or ``None`` where Clarabel answers."""
        q = np.concatenate([p * self.scale, x[: self._n]])
        ft = self.regions.lookup(q)
        return ft if ft is not None else self._solve_cold(q, x[self._n :])

    def answer_conic(self, p: np.ndarray, x: np.ndarray) -> np.ndarray:
        """:meth:`choose` by Clarabel, after :meth:`answer_compiled` found none."""
        n = self._n
        q = np.concatenate([p * self.scale, x[:n]])
        rhs = self.program.rhs(-p)
        res = solve_conic(self.program, rhs, "tangent", fixed_normal=x[:n])
        if not res.ok:
            return x
        ft = self.regions.learn(q, res.x[n:], res.lin_dual)
        if ft is None:  # no region: Clarabel's f_t at tight tolerances where it is the smaller
            margin = np.linalg.norm(x[n:]) - LEAST_NORM_MARGIN * np.abs(x).max()
            if not np.linalg.norm(res.x[n:]) < margin:
                return x
            tight = solve_conic(self.program, rhs, "tangent", fixed_normal=x[:n], tight=True)
            if not (tight.ok and np.linalg.norm(tight.x[n:]) < margin):
                return x
            ft = tight.x[n:]
        return self.with_tangential(x, ft)

    def _solve_cold(self, q: np.ndarray, ft: np.ndarray) -> np.ndarray | None:
        """The region-exact ``f_t`` at ``q`` from the compiled interior point
        (module docstring), or ``None``. The forces of the cone rows that
        ``f_t = 0`` does not clear (those of a contact whose ``f_n,i`` is
        within ``1e-9`` of the data) stay 0: the interior point runs on the
        others, and those rows count as active, with unit multipliers (which
        rows a region tries first; the region's own multipliers certify it).
        Where that teaches no region but the equations fix the others' forces
        (their columns of ``E_t`` independent), the one feasible ``f_t`` (to
        within the pinned cones' width, ``1e-9`` of the data) is the
        answer's own, ``ft``, which :meth:`answer_conic` keeps there too."""
        reg = self.regions
        b, h = reg.D_E @ q, reg.D_C @ q  # E_t f_t = b, C_t f_t >= h
        s = max(float(np.abs(b).max()), float(np.abs(h).max()))
        if s == 0.0:
            return None
        inside = h < -1e-9 * s  # f_t = 0 must be strictly inside
        # the forces in rows f_t = 0 does not clear stay 0 (rows 2i, 2i + 1 of a contact without f_n)
        rows = reg.C[~inside]
        pinned = (rows > 0.0).any(axis=0) & (rows < 0.0).any(axis=0)  # bounded both ways: +-f_t <= ~0
        free = ~pinned
        if (rows[:, free] != 0.0).any() or not free.any():
            return None  # a row not cleared that no pinned force accounts for
        part, learned = self._ipm(reg.E[:, free], b / s, reg.C[inside][:, free], h[inside] / s), None
        if part is not None:
            x, z = np.zeros(reg.nx), np.ones(len(h))
            x[free], z[inside] = part
            learned = reg.learn_iterate(q, s, x, z, reg.C @ x - h / s)
        if learned is None and pinned.any() and not rank_deficient(np.ascontiguousarray(reg.E[:, free])):
            return ft.copy()
        return learned

    @staticmethod
    def _ipm(E, b, C, h):
        """The interior point's ``(x, z)`` of ``min |x|^2 / 2``, ``E x = b``,
        ``C x >= h`` (``h < 0``: ``x = 0`` strictly inside), or None."""
        E, C, zero = np.ascontiguousarray(E), np.ascontiguousarray(C), np.zeros(E.shape[1])
        cones = (np.zeros((0, 3), np.int64), np.zeros(0))
        status, x, _, z, _ = ipm(NORM, len(zero), 1.0, zero, E, b, C, h, *cones, zero, COLD_TOL, COLD_ITER)
        return None if status == STALLED else (x, z)

    def choose_tight(self, w: np.ndarray, x: np.ndarray) -> np.ndarray:
        """:meth:`choose` by Clarabel at tight tolerances, learning nothing (the refinement retry)."""
        n = self._n
        res = solve_conic(self.program, self.program.rhs(w), "tangent", fixed_normal=x[:n], tight=True)
        return np.concatenate([x[:n], res.x[n:]]) if res.ok else x

    def lookup_batch(self, P: np.ndarray, X: np.ndarray, hit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The rows ``hit`` of ``X`` (answers at ``P = -W``) whose tie-break
        region is known, their tangential part replaced by it."""
        n = self._n
        FT, thit = self.regions.lookup_batch(np.column_stack([P * self.scale, np.nan_to_num(X[:, :n])]))
        both = hit & thit
        X[both, n:] = FT[both]
        return X, both

"""A planar ``norm`` solver's answers without building the solver, until it needs more.

A new grasp's :class:`~graspgym.forces.solver.ForceSolver` costs a few
hundred microseconds to build (its program, check, path and tie-break)
before its first answer, which is the compiled interior point's active set
made exact by its region (:mod:`graspgym.forces.paths.planar_norm`). An
episode of ``RandomGrasp-v0`` meets a new grasp at every reset and often
needs that one answer and its region alone. :class:`DeferredNormSolver`
gives them from the grasp's contacts directly: the program's arrays built
in one compiled call (the same floats as :class:`ForceProgram`'s), then
the same kernels the path runs (:func:`~graspgym.forces.socp.ipm`,
:func:`~graspgym.forces.kernels.region_map`, the strict test of
:meth:`~graspgym.forces.regions.RegionCache.learn_strict`, the region's
lookup, the answer check). Anything else it meets (a wrench outside the
region, a region the strict test refuses, an answer the check refuses) it
hands to the real solver, built then and fed the wrenches it answered, so
that it knows what a solver that had answered them all would know: every
answer, and every change of :attr:`~DeferredNormSolver.revision`, is
bitwise the real solver's.

It applies to planar point contacts with friction where the normal forces
fix the tangential ones (no tie-break: at most 3 contacts, whose
tangential columns of ``G`` have full rank with a margin, their smallest
singular value above ``1e-6`` of the largest); :func:`defers` says which.
"""

from __future__ import annotations

from collections.abc import Callable
from itertools import combinations

import numpy as np
from numba import njit

from ..objectives import NORM
from .check import BALANCE_RTOL, CHECK_ATOL, CHECK_RTOL
from .kernels import finish_checked, numpy_sum, region_map, region_solve
from .paths.planar import COLD_ITER, COLD_TOL
from .regions import STRICT, TOL, WELL_POSED
from .socp import STALLED, ipm
from .solver import ForceSolver

__all__ = ["DeferredNormSolver", "defers", "planar_program"]

RANK_MARGIN = 1e-6  # smallest over largest singular value of the scaled G_t that defers


@njit(cache=True)
def planar_program(points, normals, center, mu):  # noqa: C901 - one compiled pass
    """The arrays of the planar norm program of point contacts at
    ``points`` with unit inward ``normals`` (n, 2), friction ``mu`` about
    ``center``, each the same floats as :class:`ForceProgram`'s,
    :class:`PlanarNorm`'s and :class:`AnswerCheck`'s: ``(E, E_s, C, scale, L,
    rank_ok, H, D_C, A, S)`` with ``E = [G_n, G_t]`` (tangent ``(-n_y,
    n_x)``, moment ``r_x v_y - r_y v_x``), ``E_s`` its rows times ``scale =
    (1, 1, 1/L)``, ``C`` the cones, ``L`` the size ``max |p_i - c|_inf``,
    ``rank_ok`` the margin test of the module docstring, ``H`` and ``D_C``
    the region maps' Hessian and cone parameter rows, ``A = [E; C]`` and
    ``S`` its rows' sums of ``|A|`` (numpy's order), then zeros (no moments)."""
    n = points.shape[0]
    E = np.empty((3, 2 * n))
    L = 0.0
    for i in range(n):
        rx, ry = points[i, 0] - center[0], points[i, 1] - center[1]
        L = max(L, abs(rx), abs(ry))
        nx, ny = normals[i, 0], normals[i, 1]
        E[0, i], E[1, i], E[2, i] = nx, ny, rx * ny - ry * nx
        E[0, n + i], E[1, n + i], E[2, n + i] = -ny, nx, rx * nx - ry * -ny
    L = L if L > 0 else 1.0
    scale = np.array([1.0, 1.0, 1.0 / L])
    E_s = E * scale.reshape(3, 1)
    C = np.zeros((2 * n, 2 * n))
    H = np.zeros((2 * n, 2 * n))
    for i in range(n):
        C[2 * i, i] = C[2 * i + 1, i] = mu
        C[2 * i, n + i], C[2 * i + 1, n + i] = -1.0, 1.0
        H[i, i] = 1.0
    A = np.empty((3 + 2 * n, 2 * n))
    A[:3], A[3:] = E, C
    S = np.zeros((3 + 2 * n, 2))
    for r in range(3 + 2 * n):
        S[r, 0] = numpy_sum(np.abs(A[r]))
    rank_ok = False
    if n <= 3:
        sv = np.linalg.svd(np.ascontiguousarray(E_s[:, n:]))[1]
        rank_ok = sv.min() > RANK_MARGIN * sv.max()
    return E, E_s, C, scale, L, rank_ok, H, np.zeros((2 * n, 3)), A, S


@njit(cache=True)
def _cold_iterate(E_s, C, n, ps):
    """:meth:`PlanarNorm._solve_cold`'s interior point at ``p_s``: ``(ok, x, z)``."""
    nx = E_s.shape[1]
    s = 0.0
    for v in ps:
        s = max(s, abs(v))
    if s == 0.0:
        return False, np.zeros(nx), np.zeros(C.shape[0])
    x0 = np.zeros(nx)
    x0[:n] = 1.0
    status, x, _, z, _ = ipm(
        NORM, n, 1.0, np.zeros(nx), E_s, ps / s, C, np.zeros(C.shape[0]),
        np.zeros((0, 3), np.int64), np.zeros(0), x0, COLD_TOL, COLD_ITER,
    )  # fmt: skip
    return status != STALLED, x, z


def defers(n_contacts: int) -> bool:
    """Whether a grasp of ``n_contacts`` planar point contacts can be deferred (module docstring)."""
    return n_contacts <= 3


class DeferredNormSolver:
    """The answers of ``build()``'s planar norm solver (module docstring)
    for the grasp of point contacts ``points``, ``normals`` (n, 2) at
    friction ``mu`` about ``center``, its arrays bitwise the grasp's."""

    def __init__(self, points, normals, center, mu: float, build: Callable[[], ForceSolver]):
        n = len(points)
        self._build, self._n = build, n
        self._E, self._E_s, self._C, self._scale, L, rank_ok, self._H, self._D_C, A, S = planar_program(
            np.ascontiguousarray(points, float), np.ascontiguousarray(normals, float),
            np.ascontiguousarray(center, float), float(mu),
        )  # fmt: skip
        self._tail = (
            A,
            S,
            3,
            np.zeros((0, 2), np.int64),
            np.zeros(0),
            CHECK_RTOL,
            CHECK_ATOL,
            2,
            L,
            BALANCE_RTOL,
        )
        self._region = None  # (T, Q) of the one region learned, in RegionCache's stacked form
        self._answered: list[np.ndarray] = []  # the wrenches answered, to feed the real solver
        self._real: ForceSolver | None = None if rank_ok and defers(n) else self._materialize()
        self._count = 0  # the revision until the real solver learns more than this one knew

    @property
    def revision(self):
        """Changes whenever the real solver's would (:attr:`ForceSolver.revision`)."""
        if self._real is not None and self._real.revision != self._handed:
            return self._real.revision
        return ("deferred", self._count)

    def answer(self, wrench: np.ndarray) -> tuple[np.ndarray, float, bool]:
        """``(f_n, objective, usable)`` of :meth:`ForceSolver.solve` of ``wrench``."""
        if self._real is None:
            out = self._answer(np.asarray(wrench, float))
            if out is not None:
                self._answered.append(np.array(wrench, float))
                return out
            self._real = self._materialize()
        sol = self._real.solve(wrench)
        return sol.normal, sol.objective, sol.usable

    def _materialize(self) -> ForceSolver:
        """The real solver, fed the wrenches answered so far."""
        real = self._build().copy()
        for w in self._answered:
            real.solve(w)
        self._handed = real.revision
        return real

    def _answer(self, w: np.ndarray):
        """The path's answer where this solver can give it bitwise, else ``None``."""
        p = -w
        ps = p * self._scale
        if self._region is None:
            x = self._learn(ps, p)
            if x is None:
                return None
            self._count += 1  # the real solver learned its first region here
        else:
            T, Q = self._region
            x = np.empty(2 * self._n)
            if region_solve(T, _STARTS, np.array([len(T)]), Q, ps, TOL, x) < 0:
                return None
        fn, value, violation = finish_checked(x, self._n, 2 * self._n, NORM, 1.0, p, *self._tail)
        return (fn, value, True) if violation <= CHECK_RTOL else None

    def _learn(self, ps: np.ndarray, p: np.ndarray) -> np.ndarray | None:
        """The region the path learns from its interior point at ``p_s``
        (:meth:`RegionCache.learn_iterate`: the strict test of the iterate's
        active set, else :meth:`RegionCache.learn`'s candidates), its exact
        ``x``, or ``None`` where the path's answer is not the region's."""
        ok, x, z = _cold_iterate(self._E_s, self._C, self._n, ps)
        if not ok:
            return None
        regions: dict = {}
        active = frozenset(np.flatnonzero(z > self._C @ x).tolist())
        Q, T, posed = regions[active] = self._region_of(active)
        scale = float(np.abs(ps).max())
        widest = np.abs(T).max(axis=1)
        if posed and np.all(widest > 0.0) and np.all(T @ ps >= STRICT * scale * widest):
            x = Q @ ps
            return self._keep(Q, T, x) if self._passes(x, p) else None
        s = float(np.abs(ps).max())  # RegionCache.learn of the iterate scaled back
        x, z = s * x, s * z
        scale = max(float(np.abs(ps).max()), float(np.abs(x).max(initial=0.0)), 1e-300)
        slack = self._C @ x - np.zeros((len(self._C), 3)) @ ps
        near = slack <= 1e-6 * scale
        strong = z >= 1e-7 * scale
        candidates = [
            frozenset(np.flatnonzero(mask).tolist())
            for mask in (z > slack, near, near & strong, near | strong)
        ]
        base = sorted(candidates[1])
        for drop in (1, 2):
            candidates += [frozenset(base) - set(c) for c in combinations(base, drop)]
        for active in dict.fromkeys(candidates):
            if active not in regions:
                regions[active] = self._region_of(active)
            Q, T, _ = regions[active]
            if not _contains(T, ps, 1e-9):
                continue
            x = Q @ ps
            if not self._passes(x, p):
                continue  # the path rejects the region for good and goes on
            return self._keep(Q, T, x) if _contains(T, ps, TOL) else None
        return None

    def _region_of(self, active: frozenset) -> tuple:
        """:meth:`RegionCache._region_of`: ``(Q, T, posed)``."""
        mask = np.zeros(len(self._C), dtype=bool)
        mask[list(active)] = True
        return region_map(self._H, self._E_s, _D_E, self._C, self._D_C, mask, WELL_POSED)

    def _passes(self, x: np.ndarray, p: np.ndarray) -> bool:
        return finish_checked(x, self._n, 2 * self._n, NORM, 1.0, p, *self._tail)[2] <= CHECK_RTOL

    def _keep(self, Q, T, x):
        self._region = (np.ascontiguousarray(T), np.ascontiguousarray(Q[None]))
        return x


def _contains(T: np.ndarray, p: np.ndarray, tol: float) -> bool:
    """:meth:`RegionCache.contains`."""
    scale = max(float(np.abs(p).max()), 1e-300)
    return bool(np.all(T @ p >= -tol * scale))


_D_E = np.eye(3)
_STARTS = np.zeros(1, np.int64)

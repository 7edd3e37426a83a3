"""A planar ``norm`` solver's answers without building the solver, until it needs more.

A new grasp's :class:`~graspgym.forces.solver.ForceSolver` takes about as
long to build (its program, check, path and tie-break: some 130 us on a
level's grasp) as to give its first answer, and an episode of ``RandomGrasp-v0`` meets a new
grasp at every reset. :class:`DeferredNormSolver` builds only the solver's
path (:class:`~graspgym.forces.paths.planar_norm.PlanarNorm`, its region
cache) and check (:class:`~graspgym.forces.check.AnswerCheck`), from the
program's arrays made in one compiled call (:func:`planar_program`: the
same floats as :class:`~graspgym.forces.program.ForceProgram`'s), and
answers what the path answers without Clarabel: from its regions or the
compiled interior point, checked. Where the path needs Clarabel or the
answer fails the check, it builds the solver and hands it the path,
which has learned all the solver's would have: every answer, and every change of
:attr:`~DeferredNormSolver.revision`, is the solver's own.

It defers planar point contacts with friction, and the tie-break of the
tangential forces where the normal forces leave them free
(:class:`~graspgym.forces.tangential.TangentialTieBreak`), the same way:
its compiled answers, Clarabel's in the solver.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

import numpy as np
from numba import njit

from ..grasp import Grasp
from .check import CHECK_RTOL, AnswerCheck
from .kernels import numpy_sum
from .paths.planar_norm import PlanarNorm
from .program import rank_deficient
from .solver import ForceSolver, check_wrench
from .tangential import TangentialTieBreak

__all__ = ["DeferredNormSolver", "planar_program"]

RANK_MARGIN = 1e-6  # smallest over largest singular value of the scaled G_t clear of rank deficiency


@njit(cache=True)
def planar_program(points, normals, center, mu):  # noqa: C901 - one compiled pass
    """The arrays of the planar norm program of point contacts at
    ``points`` with unit inward ``normals`` (n, 2), friction ``mu`` about
    ``center``, each the same floats as :class:`ForceProgram`'s,
    :class:`PlanarNorm`'s and :class:`AnswerCheck`'s: ``(E_s, C, scale, L,
    rank_ok, H, A, S)`` with ``E = [G_n, G_t]`` (tangent ``(-n_y, n_x)``,
    moment ``r_x v_y - r_y v_x``), ``E_s`` its rows times ``scale = (1, 1,
    1/L)``, ``C`` the cones, ``L`` the size ``max |p_i - c|_inf``,
    ``rank_ok`` whether ``G_t``'s columns (scaled) have full rank with
    a margin (smallest singular value above ``RANK_MARGIN`` of the largest), ``H`` and ``D_C``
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
    if n <= 3:  # more tangential columns than equations leave f_t free
        sv = np.linalg.svd(np.ascontiguousarray(E_s[:, n:]))[1]
        rank_ok = sv.min() > RANK_MARGIN * sv.max()
    return E_s, C, scale, L, rank_ok, H, A, S


class DeferredNormSolver:
    """The answers of ``build()``'s planar norm solver (module docstring)
    for the grasp of point contacts ``points``, ``normals`` (n, 2) at
    friction ``mu > 0`` about ``center``, its arrays bitwise the grasp's;
    ``build()`` returns that solver, having learned nothing (it is copied
    and given this one's path)."""

    def __init__(self, points, normals, center, mu: float, build: Callable[[], ForceSolver]):
        if not mu > 0:
            raise ValueError(f"mu must be > 0 (point contacts with friction), got {mu!r}")
        points, normals = np.ascontiguousarray(points, float), np.ascontiguousarray(normals, float)
        center = np.ascontiguousarray(center, float)
        n = len(points)
        if points.shape != (n, 2) or normals.shape != (n, 2) or center.shape != (2,) or n == 0:
            raise ValueError(
                "points and normals must be (n, 2) arrays of n >= 1 contacts and center a (2,) point,"
                f" got shapes {points.shape}, {normals.shape} and {center.shape}"
            )
        E_s, C, scale, L, clear, H, A, S = planar_program(points, normals, center, float(mu))
        arrays = (A, S, 3, 2 * n, np.zeros((0, 2), np.int64), np.zeros(0))
        check = AnswerCheck.of_arrays(arrays, n, 2, L, "norm", 1.0)
        self.path = PlanarNorm.of_arrays(check, scale, H, E_s, _D_E, C, n)
        """the solver's path, until the solver is built"""
        free = not clear and (n > 3 or rank_deficient(np.ascontiguousarray(E_s[:, n:])))
        self.tangential = TangentialTieBreak.of_arrays(scale, E_s, _D_E, C, n) if free else None
        """the solver's tie-break (where ``f_n`` leaves ``f_t`` free), until the solver is built"""
        self._build = build
        self._real: ForceSolver | None = None

    @classmethod
    def of_grasp(cls, grasp: Grasp, build: Callable[[], ForceSolver] | None = None) -> DeferredNormSolver:
        """The deferred solver of ``grasp``'s norm solver (``build``, by default
        ``ForceSolver(grasp)``): planar point contacts at one friction ``mu > 0``."""
        contacts = grasp.contacts
        if grasp.dim != 2 or any(c.model != "point" or c.mu != contacts[0].mu for c in contacts):
            raise ValueError(f"grasp must be of planar point contacts at one friction, got {grasp!r}")
        points, normals = np.array([c.position for c in contacts]), np.array([c.normal for c in contacts])
        return cls(points, normals, grasp.center, contacts[0].mu, build or partial(ForceSolver, grasp))

    def copy(self) -> DeferredNormSolver | ForceSolver:
        """An independent solver that knows what this one has learned (as
        :meth:`ForceSolver.copy`; the copies share the regions built, a
        function of the program alone): a copy of the real solver once it is built."""
        if self._real is not None:
            return self._real.copy()
        new = object.__new__(DeferredNormSolver)
        new.__dict__.update(self.__dict__)
        new.path = self.path.copy()
        new.tangential = None if self.tangential is None else self.tangential.copy()
        return new

    @property
    def revision(self) -> tuple:
        """:attr:`ForceSolver.revision`: the path's and the tie-break's."""
        if self._real is not None:
            return self._real.revision
        return self.path.revision, self.tangential.revision if self.tangential is not None else 0

    def answer(self, wrench) -> tuple[np.ndarray, float, bool]:
        """``(normal, objective, usable)`` of :meth:`ForceSolver.solve` of ``wrench``."""
        if self._real is not None:
            return self._real.answer(wrench)
        w = check_wrench(wrench, 3)
        p = -w
        x = self.path.answer_compiled(p)
        if x is None:
            sol = self._adopt().complete(w, *self.path.solve_conic(p))
            return sol.normal, sol.objective, sol.usable
        tie = self.tangential
        if tie is not None:
            ft = tie.answer_compiled(p, x)
            if ft is None:
                sol = self._adopt().conclude(w, tie.answer_conic(p, x), "region")
                return sol.normal, sol.objective, sol.usable
            x = tie.with_tangential(x, ft)
        fn, value, violation = self.path.check.finish(x, p)
        if violation <= CHECK_RTOL:
            return fn, value, True
        sol = self._adopt().conclude(w, x, "region")
        return sol.normal, sol.objective, sol.usable

    def _adopt(self) -> ForceSolver:
        """The real solver, built now, with this one's path and tie-break (what they learned is its)."""
        real = self._real = self._build().copy()
        self.path.program, self.path.check = real.program, real.check  # what Clarabel's fallback reads
        real.path = self.path
        if self.tangential is not None:
            self.tangential.program = real.program
            real.tangential = self.tangential
        return real


_D_E = np.eye(3)  # the equilibrium's parameter rows: p_s itself

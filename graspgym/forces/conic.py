"""Accurate interior-point solutions of the force programs with Clarabel.

This is the general path: any grasp, exact second-order cones in space, and
the exponential cone for entropy (``u log u <= tau  <=>  (-tau, u, 1) in K_exp``).
The planar paths (:mod:`graspgym.forces.paths`) learn from it and then
certify their own answers, so Clarabel runs only on the first visit to a
region; spatial programs reach it only when the compiled interior point
(:mod:`graspgym.forces.spatial`) does not finish, e.g. to certify infeasibility.

Clarabel's stopping rules have absolute floors (``max(1, ...)`` in its
feasibility and gap tests), so the program is made dimensionless first:
rows scaled by ``r_E`` and ``r_C`` (:meth:`ForceProgram.units`: moment rows
by ``1/L``), then ``x = s diag(d) x'`` with ``s = max |r_E b|`` (1 for ``b = 0``).
Answers and multipliers are returned in the original units: for an objective
``J`` that becomes ``J / c`` (``c = s^2`` quadratic, ``s`` linear, 1 entropy,
whose ``f_ref`` becomes ``f_ref / s``), ``l = (c / s) r_E l'`` and
``v = (c / s) r_C v'``.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .program import ForceProgram

__all__ = ["ConicResult", "solve_conic"]


@dataclass(frozen=True)
class ConicResult:
    ok: bool
    infeasible: bool
    x: np.ndarray  # (nx,)
    eq_dual: np.ndarray  # multipliers l of E x = b with grad = E' l + ...
    lin_dual: np.ndarray  # multipliers v >= 0 of C x >= 0
    t: float = float("nan")  # minimax level
    level_dual: np.ndarray | None = None  # multipliers of level - f_n >= 0

    @property
    def failure(self) -> str:
        """Why this run gives no answer: ``infeasible`` (certified) or ``failed``."""
        return "infeasible" if self.infeasible else "failed"


@lru_cache(maxsize=2)
def _settings(tight: bool):
    """Clarabel's settings (one object per ``tight``, shared: Clarabel only reads them)."""
    import clarabel

    s = clarabel.DefaultSettings()
    s.verbose = False
    s.tol_gap_abs = s.tol_gap_rel = 1e-13 if tight else 1e-11
    s.tol_feas = 1e-13 if tight else 1e-11
    s.tol_ktratio = 1e-11 if tight else 1e-9
    s.max_iter = 400 if tight else 200
    if tight:  # a near-infeasible program is feasible only with huge forces: certify it harder
        s.tol_infeas_abs = s.tol_infeas_rel = 1e-13
    s.presolve_enable = False
    return s


_MATRICES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _csc(M: np.ndarray):
    """``scipy.sparse.csc_matrix(M)`` of a dense ``M``, built from its nonzeros directly."""
    from scipy import sparse

    nonzero = M.T != 0
    where = np.flatnonzero(nonzero)
    indptr = np.zeros(M.shape[1] + 1, np.int32)
    np.cumsum(nonzero.sum(axis=1), out=indptr[1:])
    return sparse.csc_matrix(
        (M.T.ravel()[where], (where % M.shape[0]).astype(np.int32), indptr), shape=M.shape
    )


def _rhs(program: ForceProgram, objective: str, b, level, fixed_normal) -> np.ndarray:
    """Clarabel's right-hand side, block by block as :func:`_matrices` stacks the rows."""
    n, k, mc = program.n, program.k, program.C.shape[0]
    parts = [b, np.zeros(mc + (1 + k) * len(program.soc))]
    if objective == "minimax":
        parts.append(np.zeros(n))
    elif objective == "entropy":
        parts.append(np.tile([0.0, 0.0, 1.0], n))
    elif objective == "tangent":
        parts.append(np.asarray(fixed_normal, float))
    elif level is not None:
        parts.append(np.full(n, level))
    return np.concatenate(parts)


def _matrices(program: ForceProgram, objective: str, f_ref: float, level):  # noqa: C901 - one block per criterion
    """Clarabel's ``(P, q, A, cones)`` of the dimensionless program (module
    docstring) at scaled ``f_ref`` (entropy) and with a ``level`` row or
    not; built once per program, criterion and level row but for entropy
    (``f_ref`` enters ``A``)."""
    import clarabel

    key = (objective, level is None)
    cached = _MATRICES.setdefault(program, {})
    if objective != "entropy" and key in cached:
        return cached[key]
    n, k, nx = program.n, program.k, program.nx
    r_E, r_C, d = program.units()
    extra = {"minimax": 1, "entropy": n}.get(objective, 0)
    nv = nx + extra
    blocks, cones = [], []

    def add(A, cone):
        blocks.append(np.hstack([A, np.zeros((A.shape[0], nv - A.shape[1]))]) if A.shape[1] < nv else A)
        cones.append(cone)

    me, mc = program.E.shape[0], program.C.shape[0]
    add(program.E * r_E[:, None] * d, clarabel.ZeroConeT(me))
    if mc:
        add(-(program.C * r_C[:, None] * d), clarabel.NonnegativeConeT(mc))
    for i in program.soc:
        A = np.zeros((1 + k, nx))
        A[0, i] = -program.grasp.contacts[i].mu
        A[1 + np.arange(k), n + i * k + np.arange(k)] = -1.0
        add(A, clarabel.SecondOrderConeT(1 + k))
    P = np.zeros((nv, nv))
    q = np.zeros(nv)
    if objective == "minimax":
        A = np.zeros((n, nv))
        A[:, :n] = np.eye(n)
        A[:, nx] = -1.0
        add(A, clarabel.NonnegativeConeT(n))  # t - f_n,i >= 0
        q[nx] = 1.0
    elif objective == "entropy":
        for i in range(n):
            A = np.zeros((3, nv))
            A[0, nx + i] = 1.0  # s0 = -tau_i
            A[1, i] = -1.0 / f_ref  # s1 = u_i
            add(A, clarabel.ExponentialConeT())  # (-tau_i, u_i, 1)
        q[nx:] = 1.0
        q[:n] = -1.0 / f_ref
    elif objective == "tangent":
        A = np.zeros((n, nv))
        A[:, :n] = np.eye(n)
        add(A, clarabel.ZeroConeT(n))  # f_n fixed
        P[np.arange(n, nx), np.arange(n, nx)] = 1.0
    else:
        P[np.arange(n), np.arange(n)] = 1.0
        if level is not None:
            A = np.zeros((n, nv))
            A[:, :n] = np.eye(n)
            add(A, clarabel.NonnegativeConeT(n))  # level - f_n,i >= 0
    cached[key] = (_csc(np.triu(P)), q, _csc(np.vstack(blocks)), cones)
    return cached[key]


def solve_conic(
    program: ForceProgram,
    b: np.ndarray,
    objective: str,
    *,
    f_ref: float = 1.0,
    level: float | None = None,
    fixed_normal: np.ndarray | None = None,
    tight: bool = False,
) -> ConicResult:
    """Solve one criterion at right-hand side ``b``.

    ``objective`` is ``norm`` (min 1/2 ||f_n||^2), ``minimax`` (min t with
    ``f_n <= t``), ``entropy``, or ``norm`` with ``level`` set: the minimax
    tie-break, min 1/2 ||f_n||^2 subject to ``f_n <= level``; or ``tangent``
    with ``fixed_normal``: min 1/2 ||f_t||^2 with ``f_n`` fixed. ``tight``
    asks Clarabel for 1e-13 instead of 1e-11, and for infeasibility
    certificates to 1e-13 instead of 1e-8 (the retry of an inaccurate or
    infeasible answer).
    """
    import clarabel

    n, nx = program.n, program.nx
    r_E, r_C, d = program.units()
    b = r_E * np.asarray(b, float)
    s = float(np.abs(b).max())
    s = s if s > 0 else 1.0
    b = b / s
    f_ref = f_ref / s
    level = None if level is None else level / s
    fixed_normal = None if fixed_normal is None else np.asarray(fixed_normal, float) / s
    me, mc = program.E.shape[0], program.C.shape[0]
    P, q, A, cones = _matrices(program, objective, f_ref, level)
    rhs = _rhs(program, objective, b, level, fixed_normal)
    solver = clarabel.DefaultSolver(P, q, A, rhs, cones, _settings(tight))
    sol = solver.solve()
    status = str(sol.status)
    # a failed run may hold inf or NaN iterates: they stay so, without warnings
    x = np.nan_to_num(np.asarray(sol.x, float), nan=np.nan, posinf=np.nan, neginf=np.nan)
    z = np.nan_to_num(np.asarray(sol.z, float), nan=np.nan, posinf=np.nan, neginf=np.nan)
    ok = status in ("Solved", "AlmostSolved")
    infeasible = "PrimalInfeasible" in status
    c = {"minimax": s, "entropy": 1.0}.get(objective, s * s) / s  # (c / s) of the module docstring
    return ConicResult(
        ok=ok,
        infeasible=infeasible,
        x=s * d * x[:nx],
        eq_dual=-c * r_E * z[:me],
        lin_dual=c * r_C * z[me : me + mc],
        t=s * float(x[nx]) if objective == "minimax" else float("nan"),
        level_dual=c * z[-n:] if level is not None else None,
    )

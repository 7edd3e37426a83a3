"""Optimal contact forces under an external wrench.

For a grasp with grasp matrix ``G`` and an external wrench ``w`` at the
centre, every criterion solves::

    minimize    J(f_n)
    subject to  G f = -w                     (equilibrium)
                |f_t,i| <= mu_i f_n,i         (Coulomb cone; exact, linear in the plane)
                f_n,i >= 0

with ``J`` one of (see :mod:`graspgym.objectives`)

* ``norm``:    ``||f_n||_2``                           (a QP)
* ``minimax``: ``max_i f_n,i``, ties broken by the smallest ``||f_n||_2``
               (an LP, then a QP on its optimal face)
* ``entropy``: ``sum_i u_i log u_i - u_i + 1``, ``u = f_n / f_ref``

Where ``f_n`` does not fix ``f_t`` (more tangential unknowns than equilibrium
equations), planar tangential forces are the smallest in L2 norm among those
that balance the optimal ``f_n`` inside the cones
(:mod:`graspgym.forces.tangential`); spatial ones are those the polish
reaches from the interior point's answer (deterministic, not minimal).

Each program and criterion has its path (:mod:`graspgym.forces.paths`):
planar norm and minimax learn their piecewise-linear solution maps region by
region, certified by their KKT conditions; planar entropy runs active-set
Newton; spatial programs run a compiled interior point and a certified
Newton polish, exact to rounding when certified. Clarabel's interior-point
method (:mod:`graspgym.forces.conic`) solves what these have not seen yet or
could not finish (infeasible programs among them), to its tolerance of
about 1e-9. Every path works on the dimensionless program, rows of order one
(moment rows divided by the grasp's size ``L``, :meth:`ForceProgram.units`)
and forces relative to the wrench, so its tolerances mean the same at any
force or length unit.

Every answer is checked before it is called optimal
(:mod:`graspgym.forces.check`): feasible relative to its terms, to
:data:`CHECK_RTOL`, and balancing the applied wrench, to
:data:`BALANCE_RTOL` of it. An answer that fails is refined: solved again by
Clarabel on the dimensionless program at tighter tolerances (method
``refined``); if that fails too, the status is ``inaccurate`` and the
solution carries the better of the two answers (NaN only where no finite
answer exists) with its ``violation``; ``usable`` says whether it is within
:data:`~graspgym.forces.solution.USABLE_RTOL`. ``infeasible`` comes only from
Clarabel's certificate of primal infeasibility at the refinement's
tolerances (1e-13, where its default 1e-8 calls programs infeasible that
balance with forces 1e7 times the wrench), for the criterion's program and,
the feasible set being the same for every criterion, for the norm QP's too
(the exponential cones of ``entropy`` can certify a point-like feasible set
empty); a Clarabel run that neither solves nor certifies is refined the
same way and otherwise ``inaccurate``.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from ..grasp import Grasp
from ..objectives import check_f_ref, check_objective
from .check import BALANCE_RTOL, CHECK_ATOL, CHECK_RTOL, AnswerCheck
from .conic import solve_conic
from .kernels import all_finite
from .paths import kind_of, path_for
from .program import ForceProgram
from .solution import USABLE_RTOL, BatchSolution, ForceSolution
from .tangential import TangentialTieBreak

__all__ = [
    "CHECK_RTOL",
    "CHECK_ATOL",
    "BALANCE_RTOL",
    "USABLE_RTOL",
    "ForceSolution",
    "BatchSolution",
    "ForceSolver",
    "solve_forces",
    "solve_forces_batch",
    "solver_for",
]

_INFEASIBLE = "infeasible"  # the refinement's certificate


def _floats(name: str, value) -> np.ndarray:
    """``value`` as a float array; ``ValueError`` naming ``name`` where it holds no numbers."""
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numbers, got {value!r}") from None


def check_wrench(wrench, m: int) -> np.ndarray:
    """``wrench`` as a finite float array of shape ``(m,)``; ``ValueError`` otherwise."""
    w = _floats("wrench", wrench)
    if w.shape != (m,):
        kind = "planar" if m == 3 else "spatial"
        raise ValueError(f"wrench must have shape ({m},) for this {kind} grasp, got shape {w.shape}")
    if not all_finite(w):
        raise ValueError(f"wrench must be finite, got {w.tolist()}")
    return w


class ForceSolver:
    """The optimal-force solver of one grasp and criterion, with what its
    path has learned (use :func:`solver_for` to share one per grasp)."""

    def __init__(
        self, grasp: Grasp, objective: str = "norm", f_ref: float = 1.0, cone_edges: int | None = None
    ):
        if not isinstance(grasp, Grasp):
            raise ValueError(f"grasp must be a graspgym.Grasp, got {type(grasp).__name__}")
        self.grasp = grasp
        self.objective = check_objective(objective)
        self.f_ref = check_f_ref(f_ref)
        self.program = pr = ForceProgram.of(grasp, cone_edges)
        self._n, self._k, self._soft = pr.n, pr.k, pr.n_soft > 0  # read per answer: once here
        self.check = AnswerCheck(pr, objective, self.f_ref)
        self.path = path_for(pr, objective, self.f_ref, self.check)
        """the criterion's path (:mod:`graspgym.forces.paths`)"""
        self.tangential = TangentialTieBreak.of(pr) if kind_of(pr) == "planar" else None
        """the planar tangential tie-break, where ``f_n`` leaves ``f_t`` free (else ``None``)"""

    def copy(self) -> ForceSolver:
        """An independent solver that knows what this one has learned. Two
        copies fed the same wrenches return bitwise-equal answers, which is
        how the environment makes rollouts reproducible."""
        new = object.__new__(ForceSolver)
        new.__dict__.update(self.__dict__)
        new.path = self.path.copy()
        if self.tangential is not None:
            new.tangential = self.tangential.copy()
        return new

    def warm_up(self, wrenches) -> ForceSolver:
        """Learn the regions (or faces) of ``wrenches`` (N, m) ahead of time."""
        for w in np.asarray(wrenches, float):
            self.solve(w)
        return self

    # -- single ------------------------------------------------------------------
    @property
    def revision(self) -> tuple | None:
        """Changes whenever the solver learns (regions, minimax duals, the
        entropy guesses), so :meth:`solve` of one wrench gives the same answer
        while it holds; ``None`` where it is not tracked (the spatial path)."""
        path = self.path.revision
        if path is None:
            return None
        return path, self.tangential.revision if self.tangential is not None else 0

    def solve_cached(self, wrench: np.ndarray, last: tuple | None) -> tuple[ForceSolution, tuple]:
        """:meth:`solve` of ``wrench``, or the answer in ``last`` (this method's
        previous return value) when that was for the same wrench and the
        solver has learned nothing since: the same answer without solving.
        Returns the answer and the new ``last``."""
        key, now = wrench.tobytes(), self.revision
        if last is not None and last[0] == key and now is not None and last[1] == now:
            return last[2], last
        sol = self.solve(wrench)
        kept = now if self.revision == now else None  # a solve that learned may answer otherwise next time
        return sol, (key, kept, sol)

    def answer(self, wrench) -> tuple[np.ndarray, float, bool]:
        """``(normal, objective, usable)`` of :meth:`solve`: what a controller reads."""
        sol = self.solve(wrench)
        return sol.normal, sol.objective, sol.usable

    def solve(self, wrench) -> ForceSolution:
        """Solve for one external wrench (``(fx, fy, mz)`` or ``(f, m)``)."""
        w = self._check_wrench(wrench)
        return self.complete(w, *self.path.solve(-w))

    def complete(self, w: np.ndarray, x: np.ndarray | None, method: str) -> ForceSolution:
        """:meth:`solve`'s answer to the checked wrench ``w`` from its path's
        answer ``x`` (``None``: none) found by ``method``: the tie-break, the
        check, the refinement retry."""
        if x is None:
            return self._refine(w, None)  # infeasible too: only a tight certificate says so
        if self.tangential is not None:
            x = self.tangential.choose(-w, x)
        return self.conclude(w, x, method)

    def conclude(self, w: np.ndarray, x: np.ndarray, method: str) -> ForceSolution:
        """:meth:`complete` after the tie-break: the check, and the
        refinement retry of an answer that fails it."""
        sol = self._answer(w, x, method)
        return sol if sol.found else self._refine(w, sol)

    def _refine(self, w: np.ndarray, first: ForceSolution | None) -> ForceSolution:
        """The retry of an answer that failed (``first``, or none): Clarabel
        at tight tolerances; the better answer, ``inaccurate`` unless it
        passes the check."""
        x = self._clarabel_tight(-w)
        if x is _INFEASIBLE:
            return self._infeasible(w)
        tries = [] if first is None else [first]
        if x is not None:
            if self.tangential is not None:
                x = self.tangential.choose_tight(w, x)
            tries.append(self._answer(w, x, "refined"))
        good = [t for t in tries if np.isfinite(t.violation)]
        if not good:
            return self._infeasible(w, "inaccurate")
        best = min(good, key=lambda t: t.violation)
        return best if best.found else best.marked("inaccurate")

    def _clarabel_tight(self, p: np.ndarray):
        """The criterion's answer from Clarabel at tight tolerances (minimax:
        the LP, then the tie-break on a relaxed level), or that answer moved
        onto the equilibrium, whichever the check finds less violating (the
        move on a tie); where both fail it (norm, minimax), also the answer
        moved onto it with the contacts whose ``f_n`` is within ``1e-6`` of the
        largest separated (a vertex the interior point only nears);
        ``_INFEASIBLE``, or ``None`` when Clarabel gives no finite point."""
        pr = self.program
        b = pr.rhs(-p)
        res = solve_conic(pr, b, self.objective, f_ref=self.f_ref, tight=True)
        if res.infeasible:  # the constraints' verdict, so the QP on them (the best conditioned) must agree
            if self.objective == "norm" or solve_conic(pr, b, "norm", tight=True).infeasible:
                return _INFEASIBLE
            return None
        x = res.x
        if self.objective == "minimax" and np.isfinite(res.t):
            scale = max(float(np.abs(p).max()), 1e-300)
            res2 = solve_conic(pr, b, "norm", level=res.t + 1e-9 * max(abs(res.t), scale), tight=True)
            if res2.ok:
                x = res2.x
        if not all_finite(x):
            return None
        score = lambda y: self.check.violation(y, p) if all_finite(y) else np.inf  # noqa: E731
        tries = [pr.project(x, -p), x]  # ties: the earlier
        scores = [score(y) for y in tries]
        if min(scores) > CHECK_RTOL and self.objective != "entropy":  # (entropy never separates a contact)
            tol = 1e-6 * max(float(np.abs(x[: pr.n]).max()), 1e-300)
            tries.append(pr.project(x, -p, pr.carrying(x, tol)))
            scores.append(score(tries[-1]))
        return tries[int(np.argmin(np.nan_to_num(scores, nan=np.inf)))]

    def _check_wrench(self, wrench) -> np.ndarray:
        return check_wrench(wrench, self.program.m)

    def _answer(self, w: np.ndarray, x: np.ndarray, method: str) -> ForceSolution:
        """The solution of answer ``x`` to ``w``: optimal when it passes the check."""
        n, k = self._n, self._k
        fn, value, violation = self.check.finish(x, -w)
        ft = x[n:] if k == 1 else x[n : n + n * k].reshape(n, k)
        torsion = x[n + n * k :] if self._soft else None
        status = "optimal" if violation <= CHECK_RTOL else "inaccurate"
        return ForceSolution(status, self.objective, fn, ft, value, w, self.grasp, method, torsion, violation)

    def _infeasible(self, w: np.ndarray, status: str = "infeasible") -> ForceSolution:
        n, k = self.program.n, self.program.k
        nan = np.full(n, np.nan)
        ft = nan.copy() if k == 1 else np.full((n, k), np.nan)
        torsion = np.full(self.program.n_soft, np.nan) if self.program.n_soft else None
        return ForceSolution(
            status, self.objective, nan, ft, float("inf"), w, self.grasp, "interior-point", torsion, np.nan
        )

    # -- batch -------------------------------------------------------------------
    def _check_wrenches(self, wrenches) -> np.ndarray:
        W = _floats("wrenches", wrenches)
        m = self.program.m
        if W.ndim != 2 or W.shape[1] != m:
            raise ValueError(f"wrenches must have shape (N, {m}), got {W.shape}")
        if not all_finite(W):
            raise ValueError("wrenches must be finite; found NaN or inf")
        return W

    def lookup_batch(self, wrenches, learn: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """``(X, hit)`` for N wrenches (N, m) from what this solver already
        knows: where ``hit``, row ``X[i]`` is bitwise the answer :meth:`solve`
        starts from (and what any copy of this solver gives, however much more
        it has learned), still to pass the check (:meth:`checked_batch`); the
        other rows need :meth:`solve`. Without ``learn`` nothing is learned and
        entropy accepts only guessed faces that are optimal; ``learn``
        (:meth:`solve_batch`) runs entropy's whole active-set iteration and
        remembers faces as :meth:`solve` does."""
        return self._lookup(self._check_wrenches(wrenches), learn)

    def _lookup(self, W: np.ndarray, learn: bool) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`lookup_batch` of checked wrenches."""
        P = -W
        X, hit = self.path.lookup_batch(P, learn)
        if self.tangential is not None and hit.any():
            X, hit = self.tangential.lookup_batch(P, X, hit)
        return X, hit

    def checked_batch(self, X: np.ndarray, wrenches) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(f_n (N, n), values (N,), violations (N,))`` of answers ``X`` to
        ``wrenches``: the normal forces clipped at 0, the criterion's value and
        the relative violation of the check (an answer is optimal only with
        ``violation <= CHECK_RTOL``; :mod:`graspgym.forces.check`)."""
        return self.check.batch(X, -np.asarray(wrenches, float))

    def answers_for(self, copy: ForceSolver) -> bool:
        """Whether :meth:`lookup_batch` hits are what ``copy`` (a copy of this
        solver, which may have learned more since) would answer: its regions
        come after this one's, but minimax lookups read the level off every
        dual vertex known, so a copy that learned one answers for itself."""
        return self.path.answers_for(copy.path)

    def solve_batch(self, wrenches) -> BatchSolution:
        """Solve for N wrenches (array (N, m)): the answers of N calls of :meth:`solve`,
        bitwise where the solver already knows the wrenches' regions or faces (a
        warmed-up solver); a solver that learns on the way learns in the batch's
        own order, so its answers may differ from sequential solves by rounding
        (seen with entropy's faces)."""
        W = self._check_wrenches(wrenches)
        N, n, k, soft = W.shape[0], self._n, self._k, self._soft
        X, hit = self._lookup(W, learn=True)
        fn, value, violation = self.checked_batch(X, W)
        status = np.full(N, "optimal", dtype="<U10")  # the longest status: "inaccurate", "infeasible"
        method = np.full(N, self.path.LOOKUP_METHOD, dtype="<U14")  # the longest: "interior-point"
        for i in np.flatnonzero(~(hit & (violation <= CHECK_RTOL))):  # misses, failed checks: the single path
            sol = self.solve(W[i])
            status[i], violation[i], value[i] = sol.status, sol.violation, sol.objective
            method[i] = sol.method
            fn[i] = sol.normal
            X[i, n : n + n * k] = np.ravel(sol.tangential)
            if soft:
                X[i, n + n * k :] = sol.torsion
        ft = X[:, n : n + n * k] if k == 1 else X[:, n : n + n * k].reshape(N, n, k)
        torsion = X[:, n + n * k :] if soft else None
        return BatchSolution(status, self.objective, fn, ft, value, W, self.grasp, torsion, violation, method)


_SOLVERS: OrderedDict = OrderedDict()
_MAX_SOLVERS = 64


def solver_for(
    grasp: Grasp, objective: str = "norm", f_ref: float = 1.0, cone_edges: int | None = None
) -> ForceSolver:
    """The shared :class:`ForceSolver` of ``(grasp, objective, f_ref, cone_edges)``."""
    check_objective(objective)
    if not isinstance(grasp, Grasp):
        raise ValueError(f"grasp must be a graspgym.Grasp, got {type(grasp).__name__}")
    key = (grasp.key(), objective, check_f_ref(f_ref), cone_edges)
    solver = _SOLVERS.get(key)
    if solver is None:
        solver = _SOLVERS[key] = ForceSolver(grasp, objective, f_ref, cone_edges)
        if len(_SOLVERS) > _MAX_SOLVERS:
            _SOLVERS.popitem(last=False)
    return solver


def solve_forces(
    grasp: Grasp, wrench, objective: str = "norm", *, f_ref: float = 1.0, cone_edges: int | None = None
) -> ForceSolution:
    """Optimal contact forces of ``grasp`` under external ``wrench`` (module
    docstring). ``cone_edges=k`` replaces spatial friction cones by their
    inscribed k-sided pyramids (an explicit approximation, see
    :mod:`graspgym.forces.program`)."""
    return solver_for(grasp, objective, f_ref, cone_edges).solve(wrench)


def solve_forces_batch(
    grasp: Grasp, wrenches, objective: str = "norm", *, f_ref: float = 1.0, cone_edges: int | None = None
) -> BatchSolution:
    """:func:`solve_forces` for an array of wrenches (N, m) in one call."""
    return solver_for(grasp, objective, f_ref, cone_edges).solve_batch(wrenches)

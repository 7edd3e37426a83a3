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
that balance the optimal ``f_n`` inside the cones; spatial ones are those the
polish reaches from the interior point's answer (deterministic, not minimal).

Planar programs take fast exact paths: norm and minimax have piecewise-linear
solution maps, learned region by region and certified by their KKT conditions
(:mod:`graspgym.forces.regions`); entropy runs active-set Newton
(:mod:`graspgym.forces.entropy`). Spatial programs (exact second-order cones, or with
``cone_edges`` their inscribed pyramids) run a compiled interior point and a
certified Newton polish (:mod:`graspgym.forces.spatial`), exact to rounding when
certified. Clarabel's interior-point method (:mod:`graspgym.forces.conic`) solves
what these have not seen yet or could not finish (infeasible programs among
them), to its tolerance of about 1e-9. Every path works on the dimensionless
program, rows of order one (moment rows divided by the grasp's size ``L``,
:meth:`ForceProgram.units`) and forces relative to the wrench, so its
tolerances mean the same at any force or length unit.

Every answer is checked before it is called optimal. With ``x_c`` the
answer (``f_n`` clipped at 0), ``X_F`` its largest force component and
``X_M`` its largest torsional moment, and for each row ``i`` of the
equilibrium ``E x = b`` or of the linear cone rows ``C x >= 0``
``s_i = sum_j |A_ij| X_j`` (``X_j`` the magnitude of column ``j``'s unit),
the answer passes when::

    |E_i x_c - b_i|          <= CHECK_RTOL (|b_i| + s_i) + CHECK_ATOL
    max(0, -C_i x_c)         <= CHECK_RTOL s_i + CHECK_ATOL
    ||f_t,j|| - mu_j f_n,j   <= CHECK_RTOL (1 + mu_j) X_F + CHECK_ATOL   (second-order cones)
    -f_n,j (before clipping) <= CHECK_RTOL X_F + CHECK_ATOL

so the test is invariant to the force and length units (moment rows carry
the lengths in ``|A_ij|``). It checks feasibility, in O(rows x columns)
flops fused with the answer's finish (single and batch paths alike);
optimality is what each path certifies (KKT conditions of the region, the
face or the polish; Clarabel's gap). The largest left side over right side, as a
relative figure, is the solution's ``violation`` (optimal: ``<= CHECK_RTOL``).
An answer that fails is solved again by Clarabel on the dimensionless
program at tighter tolerances (method ``refined``); if that fails too, the
status is ``inaccurate`` and the solution carries the better of the two
answers (NaN only where no finite answer exists) with its ``violation``;
``usable`` says whether it is within :data:`~graspgym.forces.solution.USABLE_RTOL`.
``infeasible`` comes only from Clarabel's certificate of primal
infeasibility at the retry's tolerances (1e-13, where its default 1e-8
calls programs infeasible that balance with forces 1e7 times the wrench);
a Clarabel run that neither solves nor certifies is retried the same way
and otherwise ``inaccurate``.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from ..grasp import Grasp
from ..objectives import check_f_ref, check_objective, code
from .conic import solve_conic
from .entropy import EntropyActiveSet
from .kernels import all_finite, finish_checked, finish_checked_batch, with_level, with_level_batch
from .polish import polish_spatial
from .program import ForceProgram
from .regions import RegionCache
from .solution import USABLE_RTOL, BatchSolution, ForceSolution
from .spatial import SpatialPath

__all__ = [
    "CHECK_RTOL",
    "CHECK_ATOL",
    "USABLE_RTOL",
    "ForceSolution",
    "BatchSolution",
    "ForceSolver",
    "solve_forces",
    "solve_forces_batch",
    "solver_for",
]

CHECK_RTOL = 1e-9
"""Relative tolerance of the answer check (module docstring)."""
CHECK_ATOL = 1e-300
"""Absolute floor of the answer check, in the wrench's units: it only lets
through answers whose every term underflows (``w = 0``), so it never masks
a violation at any scale the relative test resolves."""
_INFEASIBLE, _FAILED = "infeasible", "failed"  # why a stage returned no answer
_LEVEL_MARGIN = 1e-10  # relative slack added to the minimax level (dual bound) for stage 2


class ForceSolver:
    """The optimal-force solver of one grasp and criterion, with its learned
    regions (use :func:`solver_for` to share one per grasp)."""

    def __init__(
        self, grasp: Grasp, objective: str = "norm", f_ref: float = 1.0, cone_edges: int | None = None
    ):
        if not isinstance(grasp, Grasp):
            raise ValueError(f"grasp must be a graspgym.Grasp, got {type(grasp).__name__}")
        self.grasp = grasp
        self.objective = check_objective(objective)
        self.f_ref = check_f_ref(f_ref)
        self._kind = code(objective)
        self.program = pr = ForceProgram.of(grasp, cone_edges)
        n, m, me, nx = pr.n, pr.m, pr.E.shape[0], pr.nx
        self._tie = None
        self._n, self._k, self._soft = pr.n, pr.k, pr.n_soft > 0
        self._fast = pr.linear and pr.k == 1  # the region and Newton paths serve planar programs
        paths = {"norm": ForceSolver._norm, "minimax": ForceSolver._minimax}
        # a plain function, so copies call it on themselves
        self._fast_path = paths.get(objective, ForceSolver._entropy_stage1)
        A, S, me_, nf, soc, mu = pr.check_arrays
        self._check_head = (nf, self._kind, self.f_ref)
        self._check_tail = (A, S, me_, soc, mu, CHECK_RTOL, CHECK_ATOL)
        if not self._fast:
            self._spatial = SpatialPath(pr, objective, self.f_ref)
            return
        # the planar caches see rows of order one and the parameter p_s = r p
        # (moments / L), so their tests are free of the length unit
        r_E = pr.units()[0]
        self._rp = r_E[:m]
        E = pr.E * r_E[:, None]
        D_E = np.zeros((me, m))
        D_E[:m] = np.eye(m)
        H = np.zeros((nx, nx))
        H[np.arange(n), np.arange(n)] = 1.0
        if objective == "norm":
            self._qp = RegionCache(H, E, D_E, pr.C, np.zeros((pr.C.shape[0], m)))
        elif objective == "minimax":
            S = np.zeros((n, nx))
            S[:, :n] = -np.eye(n)
            D_C = np.zeros((pr.C.shape[0] + n, m + 1))
            D_C[pr.C.shape[0] :, m] = -1.0
            self._qp = RegionCache(H, E, np.hstack([D_E, np.zeros((me, 1))]), np.vstack([pr.C, S]), D_C)
            self._duals = np.zeros((0, m))
        else:
            self._entropy = EntropyActiveSet(pr, self.f_ref)
        if pr.tangent_rank_deficient():
            E_n, E_t = E[:, :n], E[:, n:]
            C_n, C_t = pr.C[:, :n], pr.C[:, n:]
            self._tie = RegionCache(
                np.eye(nx - n),
                E_t,
                np.hstack([D_E, -E_n]),
                C_t,
                np.hstack([np.zeros((pr.C.shape[0], m)), -C_n]),
            )

    def copy(self) -> ForceSolver:
        """An independent solver that knows what this one has learned. Two
        copies fed the same wrenches return bitwise-equal answers, which is
        how the environment makes rollouts reproducible."""
        new = object.__new__(ForceSolver)
        new.__dict__.update(self.__dict__)
        for name in ("_qp", "_tie", "_entropy"):
            if getattr(self, name, None) is not None:
                setattr(new, name, getattr(self, name).copy())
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
        if not self._fast:
            return None
        tie = self._tie.revision if self._tie is not None else 0
        if self.objective == "entropy":
            return self._entropy.revision, tie
        return self._qp.revision, tie, len(getattr(self, "_duals", ()))

    def solve_held(self, wrench: np.ndarray, last: tuple | None) -> tuple[ForceSolution, tuple]:
        """:meth:`solve` of ``wrench``, or the answer in ``last`` (this method's
        previous return value) when that was for the same wrench and the
        solver has learned nothing since: the same answer without solving.
        Returns the answer and the new ``last``."""
        key, now = wrench.tobytes(), self.revision
        if last is not None and last[0] == key and now is not None and last[1] == now:
            return last[2], last
        sol = self.solve(wrench)
        held = now if self.revision == now else None  # a solve that learned may answer otherwise next time
        return sol, (key, held, sol)

    def solve(self, wrench) -> ForceSolution:
        """Solve for one external wrench (``(fx, fy, mz)`` or ``(f, m)``)."""
        w = self._check_wrench(wrench)
        p = -w
        x, method = self._stage1(p)
        if x is None:
            return self._retry(w, None)  # infeasible too: only a tight certificate says so
        if self._tie is not None:
            x = self._tie_break(p, x)
        sol = self._solution(w, x, method)
        return sol if sol.found else self._retry(w, sol)

    def _retry(self, w: np.ndarray, first: ForceSolution | None) -> ForceSolution:
        """Clarabel on the dimensionless program at tight tolerances; the
        better answer, ``inaccurate`` unless it passes the check."""
        p = -w
        x = self._careful(p)
        if x is _INFEASIBLE:
            return self._infeasible(w)
        tries = [] if first is None else [first]
        if x is not None:
            if self._tie is not None:
                res = solve_conic(
                    self.program, self.program.rhs(w), "tangent", fixed_normal=x[: self._n], tight=True
                )
                if res.ok:
                    x = np.concatenate([x[: self._n], res.x[self._n :]])
            tries.append(self._solution(w, x, "refined"))
        good = [t for t in tries if np.isfinite(t.violation)]
        if not good:
            return self._infeasible(w, "inaccurate")
        best = min(good, key=lambda t: t.violation)
        return best if best.found else best.marked("inaccurate")

    def _careful(self, p: np.ndarray):
        """The criterion's answer from Clarabel at tight tolerances (minimax:
        the LP, then the tie-break on a relaxed level), projected onto the
        equilibrium when that helps; ``_INFEASIBLE``, or ``None`` when
        Clarabel gives no finite point."""
        pr = self.program
        b = pr.rhs(-p)
        res = solve_conic(pr, b, self.objective, f_ref=self.f_ref, tight=True)
        if res.infeasible:
            return _INFEASIBLE
        x = res.x
        if self.objective == "minimax" and np.isfinite(res.t):
            scale = max(float(np.abs(p).max()), 1e-300)
            res2 = solve_conic(pr, b, "norm", level=res.t + 1e-9 * max(abs(res.t), scale), tight=True)
            if res2.ok:
                x = res2.x
        if not all_finite(x):
            return None
        polished = self._polish(x, p)
        if not all_finite(polished):
            return x
        v0 = self._violation(x, p)
        return polished if self._violation(polished, p) <= v0 else x

    def _violation(self, x: np.ndarray, p: np.ndarray) -> float:
        return finish_checked(x, self._n, *self._check_head, p, *self._check_tail)[2]

    def _check_wrench(self, wrench) -> np.ndarray:
        w = np.asarray(wrench, dtype=float)
        if w.shape != (self.program.m,):
            raise ValueError(
                f"wrench must have shape ({self.program.m},) for this "
                f"{'planar' if self.program.m == 3 else 'spatial'} grasp, got shape {w.shape}"
            )
        if not all_finite(w):
            raise ValueError(f"wrench must be finite, got {w.tolist()}")
        return w

    def _stage1(self, p: np.ndarray) -> tuple[np.ndarray | None, str]:
        """Optimal ``x`` at ``p = -w`` (or ``None`` if infeasible) and the path taken."""
        if not self._fast:
            return self._spatial_stage1(p)
        return self._fast_path(self, p)

    def _learn(self, cache: RegionCache, q: np.ndarray, res, multipliers, p) -> tuple[np.ndarray, str]:
        """The region-exact answer learned from an interior-point solution,
        or the polished interior-point answer when no region fits."""
        accept = (lambda x: self._violation(x, p) <= CHECK_RTOL) if cache is self._qp else None
        x = cache.learn(q, res.x, multipliers, accept)
        return (x, "region") if x is not None else (self._polish(res.x, p), "interior-point")

    def _norm(self, p):
        ps = p * self._rp
        x = self._qp.lookup(ps)
        if x is not None:
            return x, "region"
        res = solve_conic(self.program, self.program.rhs(-p), "norm")
        if res.infeasible or not res.ok:
            return None, _INFEASIBLE if res.infeasible else _FAILED
        return self._learn(self._qp, ps, res, res.lin_dual, p)

    def _minimax(self, p):
        pr = self.program
        ps = p * self._rp
        if len(self._duals):
            x = self._qp.lookup(with_level(self._duals, ps, _LEVEL_MARGIN))
            if x is not None:
                return x, "region"
        res = solve_conic(pr, pr.rhs(-p), "minimax")
        if res.infeasible or not res.ok:
            return None, _INFEASIBLE if res.infeasible else _FAILED
        self._add_dual(res)
        q = with_level(self._duals, ps, _LEVEL_MARGIN)
        x = self._qp.lookup(q)
        if x is not None:
            return x, "region"
        res2 = solve_conic(pr, pr.rhs(-p), "norm", level=q[-1])
        if not res2.ok:
            return self._polish(res.x, p), "interior-point"
        return self._learn(self._qp, q, res2, np.concatenate([res2.lin_dual, res2.level_dual]), p)

    def _entropy_stage1(self, p):
        pr = self.program
        ps = p * self._rp
        x = self._entropy.solve(ps)
        if x is not None:
            return x, "newton"
        res = solve_conic(pr, pr.rhs(-p), "entropy", f_ref=self.f_ref)
        if res.infeasible or not res.ok:
            return None, _INFEASIBLE if res.infeasible else _FAILED
        scale = max(float(np.abs(ps).max()), 1e-300)
        slack = pr.C @ res.x
        for mask in (slack <= 1e-7 * scale, res.lin_dual > slack):
            x = self._entropy.solve(ps, start=frozenset(np.flatnonzero(mask).tolist()))
            if x is not None:
                return x, "newton"
        return self._polish(res.x, p), "interior-point"

    def _add_dual(self, res) -> None:
        """Cache the LP dual of a minimax solution as an exact vertex: the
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
        y = (z[: pr.m] if exact else res.eq_dual[: pr.m]) / self._rp  # level = max_j y_j p_s
        if not len(self._duals) or np.abs(self._duals - y).max(axis=1).min() > 1e-9:
            self._duals = np.vstack([self._duals, y])

    def _spatial_stage1(self, p: np.ndarray) -> tuple[np.ndarray | None, str]:
        """The compiled spatial path; Clarabel (then the polish) where it does not finish."""
        x, method = self._spatial.solve(p)
        if x is not None:
            return x, method
        pr = self.program
        b = pr.rhs(-p)
        res = solve_conic(pr, b, self.objective, f_ref=self.f_ref)
        if res.infeasible or not res.ok:
            return None, _INFEASIBLE if res.infeasible else _FAILED
        if self.objective == "minimax":  # tie-break on a relaxed level: not certified
            scale = max(float(np.abs(p).max()), 1e-300)
            res2 = solve_conic(pr, b, "norm", level=res.t + 1e-9 * scale)
            if res2.ok:
                res = res2
        elif pr.soc:
            x = polish_spatial(pr, res.x, b, self.objective, self.f_ref)
            if x is not None:
                return x, "polished"
        return self._polish(res.x, p), "interior-point"

    def _polish(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Project onto the equilibrium equations (least change)."""
        b = self.program.rhs(-p)
        E = self.program.E
        return x + np.linalg.lstsq(E, b - E @ x, rcond=None)[0]

    def _tie_break(self, p: np.ndarray, x: np.ndarray) -> np.ndarray:
        n = self.program.n
        q = np.concatenate([p * self._rp, x[:n]])
        ft = self._tie.lookup(q)
        if ft is None:
            res = solve_conic(self.program, self.program.rhs(-p), "tangent", fixed_normal=x[:n])
            ft = self._tie.learn(q, res.x[n:], res.lin_dual) if res.ok else None
            if ft is None:
                return x
        return np.concatenate([x[:n], ft])

    def _solution(self, w: np.ndarray, x: np.ndarray, method: str) -> ForceSolution:
        n, k = self._n, self._k
        fn, value, violation = finish_checked(x, n, *self._check_head, -w, *self._check_tail)
        if k == 1:
            ft = x[n:]
        else:
            ft = x[n : n + n * k].reshape(n, k)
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
        W = np.asarray(wrenches, dtype=float)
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
        N, n = W.shape[0], self.program.n
        P = -W
        Ps = np.ascontiguousarray(P * self._rp) if self._fast else P  # the maps' dimensionless parameters
        if self._fast and self.objective == "norm":
            X, hit = self._qp.lookup_batch(Ps)
        elif self._fast and self.objective == "minimax" and len(self._duals):
            X, hit = self._qp.lookup_batch(with_level_batch(self._duals, Ps, _LEVEL_MARGIN))
        elif self._fast and self.objective == "entropy":
            X, hit = self._entropy.solve_batch(Ps, learn=learn, iterate=learn)
        else:
            X, hit = np.full((N, self.program.nx), np.nan), np.zeros(N, dtype=bool)
        if self._tie is not None and hit.any():
            FT, thit = self._tie.lookup_batch(np.column_stack([Ps, np.nan_to_num(X[:, :n])]))
            X[hit & thit, n:] = FT[hit & thit]
            hit = hit & thit
        return X, hit

    def checked_batch(self, X: np.ndarray, wrenches) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(f_n (N, n), values (N,), violations (N,))`` of answers ``X`` to
        ``wrenches``: the normal forces clipped at 0, the criterion's value and
        the relative violation of the check (an answer is optimal only with
        ``violation <= CHECK_RTOL``; module docstring)."""
        P = -np.asarray(wrenches, float)
        return finish_checked_batch(
            np.ascontiguousarray(X), self._n, *self._check_head, np.ascontiguousarray(P), *self._check_tail
        )

    def answers_for(self, copy: ForceSolver) -> bool:
        """Whether :meth:`lookup_batch` hits are what ``copy`` (a copy of this
        solver, which may have learned more since) would answer: its regions
        come after this one's, but minimax lookups read the level off every
        dual vertex known, so a copy that learned one answers for itself."""
        return self.objective != "minimax" or len(copy._duals) == len(self._duals)

    def solve_batch(self, wrenches) -> BatchSolution:
        """Solve for N wrenches (array (N, m)); bitwise equal to N calls of :meth:`solve`."""
        W = self._check_wrenches(wrenches)
        N, n, k = W.shape[0], self.program.n, self.program.k
        X, hit = self._lookup(W, learn=True)
        fn, value, violation = self.checked_batch(X, W)
        status = np.full(N, "optimal", dtype="<U10")  # the longest status: "inaccurate", "infeasible"
        for i in np.flatnonzero(~(hit & (violation <= CHECK_RTOL))):  # misses, failed checks: the single path
            sol = self.solve(W[i])
            status[i], violation[i], value[i] = sol.status, sol.violation, sol.objective
            fn[i] = sol.normal
            X[i, n : n + n * k] = np.ravel(sol.tangential)
            if self._soft:
                X[i, n + n * k :] = sol.torsion
        ft = X[:, n : n + n * k] if k == 1 else X[:, n : n + n * k].reshape(N, n, k)
        torsion = X[:, n + n * k :] if self._soft else None
        return BatchSolution(status, self.objective, fn, ft, value, W, self.grasp, torsion, violation)


_SOLVERS: OrderedDict = OrderedDict()
_MAX_SOLVERS = 64


def solver_for(
    grasp: Grasp, objective: str = "norm", f_ref: float = 1.0, cone_edges: int | None = None
) -> ForceSolver:
    """The shared :class:`ForceSolver` of ``(grasp, objective, f_ref, cone_edges)``."""
    check_objective(objective)
    if not isinstance(grasp, Grasp):
        raise ValueError(f"grasp must be a graspgym.Grasp, got {type(grasp).__name__}")
    key = (grasp.key(), objective, float(f_ref), cone_edges)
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

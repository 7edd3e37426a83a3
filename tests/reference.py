"""Independent reference solutions, written from PAPER.md section 2 directly:
cvxpy models of the grasp matrix, the cones and the criteria (nothing shared
with graspgym's solver but the Grasp); norm and entropy answers refined by
SciPy's SLSQP on the smooth program, the spatial minimax tie-break solved on
the LP's optimal face (see ``_minimax_face``)."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
from scipy.optimize import minimize

TIGHT = dict(
    solver=cp.CLARABEL, tol_gap_abs=1e-13, tol_gap_rel=1e-13, tol_feas=1e-13, tol_ktratio=1e-11, max_iter=400
)
FALLBACK = dict(solver=cp.ECOS, abstol=1e-10, reltol=1e-10, feastol=1e-10, max_iters=500)


def _solve(prob):
    try:
        prob.solve(**TIGHT)
    except cp.error.SolverError:
        prob.solve(**FALLBACK)
    return prob.status


def _refine(grasp, wrench, fn0, ft0, objective, f_ref, face=None, level=None):
    """SLSQP from the cvxpy point on x = (f_n, f_t): equality G f = -w, cones
    (those not on ``face = (F, curved, g)``, linear rows ``F x = g``), ``f_n <= level``; kept
    when it is feasible to 1e-12 (on a curved cone, a point infeasible by eps
    can sit sqrt(eps) away from the optimum)."""
    G = grasp.grasp_matrix()
    n, k = grasp.n, grasp.dim - 1
    order = np.array([[i * (k + 1)] + [i * (k + 1) + 1 + j for j in range(k)] for i in range(n)])
    perm = np.concatenate([order[:, 0], order[:, 1:].ravel()])
    Gx = G[:, perm]
    mu = grasp.mu

    def obj(x):
        if objective == "norm":
            return 0.5 * float(x[:n] @ x[:n])
        u = np.maximum(x[:n] / f_ref, 1e-300)
        return float(np.sum(u * np.log(u) - u + 1))

    def grad(x):
        g = np.zeros_like(x)
        g[:n] = x[:n] if objective == "norm" else np.log(np.maximum(x[:n] / f_ref, 1e-300)) / f_ref
        return g

    curved = np.ones(n, bool) if face is None else face[1].copy()
    # a contact the cvxpy answer all but separates is held at f = 0: SLSQP
    # stalls on the cone's apex (the refinement is rejected if that was wrong)
    apart = [i for i in range(n) if k == 2 and curved[i] and fn0[i] < 1e-7 * max(1.0, np.abs(fn0).max())]
    if apart and objective == "norm":
        rows = np.zeros((3 * len(apart), n + n * k))
        for s, i in enumerate(apart):
            rows[3 * s, i] = 1.0
            rows[3 * s + 1 : 3 * s + 3, n + 2 * i : n + 2 * i + 2] = np.eye(2)
        curved[apart] = False
        F0, g0 = (face[0], face[2]) if face is not None else (np.zeros((0, n + n * k)), np.zeros(0))
        face = (np.vstack([F0, rows]), curved, np.concatenate([g0, np.zeros(len(rows))]))

    def cones(x):
        ft = x[n:].reshape(n, k)
        if k == 1:  # exactly linear in the plane
            return np.concatenate([mu * x[:n] - ft[:, 0], mu * x[:n] + ft[:, 0]])
        return (mu * x[:n] - np.sqrt(np.sum(ft**2, axis=1) + 1e-30))[curved]

    def eq(x):
        r = Gx @ x + wrench
        return r if face is None else np.concatenate([r, face[0] @ x - face[2]])

    def ineq(x):
        return cones(x) if level is None else np.concatenate([cones(x), level - x[:n]])

    x0 = np.concatenate([fn0, np.asarray(ft0).ravel()])
    res = minimize(
        obj,
        x0,
        jac=grad,
        method="SLSQP",
        tol=1e-15,
        options=dict(maxiter=3000, ftol=1e-15),
        constraints=[dict(type="eq", fun=eq), dict(type="ineq", fun=ineq)],
        bounds=[(1e-12 if objective == "entropy" else 0.0, None)] * n + [(None, None)] * (n * k),
    )
    x = res.x
    # the interior-point start may be infeasible by ~1e-10, and so a little below the optimum
    near = obj(x) <= obj(x0) + 1e-8 * max(1.0, abs(obj(x0)))
    ok = np.abs(eq(x)).max() < 1e-12 and ineq(x).min(initial=0.0) > -1e-12 and near
    return x[:n] if ok else fn0


def _minimax_face(grasp, wrench, cons, cones, lev, fn, ft, t):
    """The tie-break on the LP's optimal face: a cone with a nonzero
    multiplier z holds only forces orthogonal to it, the ray
    f_t = mu f_n d with d = -z_t / |z_t| (z on its surface) or f = 0 (z
    inside), and a force with a level multiplier sits at t*. These face
    equations are linear, so holding them to 1e-9 moves the answer by
    O(1e-9), where the plain relaxation f_n <= t + eps would move it by
    O(sqrt(eps)) along the curved cones."""
    n = grasp.n
    first_fn = np.asarray(fn.value).copy()
    keep, rows = [], []
    curved = np.ones(n, bool)
    for i, c in enumerate(cones):
        z0, zt = float(np.ravel(c.dual_value[0])[0]), np.ravel(c.dual_value[1])
        if z0 <= 1e-7:
            keep.append(c)
            continue
        curved[i] = False
        r = np.zeros((2, 3 * n))
        r[:, n + 2 * i : n + 2 * i + 2] = np.eye(2)
        if np.linalg.norm(zt) < z0 * (1 - 1e-6):  # f_i = 0
            rows += [np.eye(1, 3 * n, i), r]
        else:  # f_t,i = mu f_n,i d
            r[:, i] = grasp.mu[i] * zt / np.linalg.norm(zt)
            rows.append(r)
    at = np.flatnonzero(np.ravel(lev.dual_value) > 1e-7)
    t_star = float(t.value)
    rows.append(np.eye(n, 3 * n)[at])
    F = np.vstack(rows)
    g = np.zeros(len(F))
    g[len(F) - len(at) :] = t_star
    x = cp.hstack([fn] + [ft[i, j] for i in range(n) for j in range(2)])
    level = t_star * (1 + 1e-10) + 1e-10
    tol = 1e-9 * max(1.0, t_star)
    face = [cp.abs(F @ x - g) <= tol]
    prob = cp.Problem(cp.Minimize(cp.sum_squares(fn)), cons + keep + face + [fn <= level])
    if _solve(prob) not in ("optimal", "optimal_inaccurate"):
        return np.asarray(first_fn)
    return _refine(grasp, wrench, fn.value, ft.value, "norm", 1.0, (F, curved, g), level)


def reference_forces(grasp, wrench, objective, f_ref=1.0):
    """``(status, f_n)`` with status ``optimal`` or ``infeasible``."""
    wrench = np.asarray(wrench, float)
    G = grasp.grasp_matrix()
    n, d = grasp.n, grasp.dim
    fn = cp.Variable(n)
    ft = cp.Variable((n, d - 1))
    cols = []
    for i in range(n):
        cols.append(fn[i])
        for j in range(d - 1):
            cols.append(ft[i, j])
    f = cp.hstack(cols)
    cons = [G @ f == -wrench, fn >= 0]
    cones = [cp.SOC(c.mu * fn[i], ft[i]) for i, c in enumerate(grasp.contacts)]
    if objective == "norm":
        prob = cp.Problem(cp.Minimize(cp.sum_squares(fn)), cons + cones)
    elif objective == "entropy":
        u = fn / f_ref
        prob = cp.Problem(cp.Minimize(cp.sum(-cp.entr(u) - u + 1)), cons + cones)
    else:
        t = cp.Variable()
        lev = fn <= t
        prob = cp.Problem(cp.Minimize(t), cons + cones + [lev])
    status = _solve(prob)
    if status in ("infeasible", "infeasible_inaccurate"):
        return "infeasible", None
    assert status in ("optimal", "optimal_inaccurate"), status
    if objective != "minimax":
        return "optimal", _refine(grasp, wrench, fn.value, ft.value, objective, f_ref)
    if objective == "minimax" and d == 3:
        return "optimal", _minimax_face(grasp, wrench, cons, cones, lev, fn, ft, t)
    if objective == "minimax":  # planar: the face is polyhedral, a relaxed level moves the answer by O(eps)
        level = t.value + 1e-10 * max(1.0, abs(t.value))
        prob = cp.Problem(cp.Minimize(cp.sum_squares(fn)), cons + cones + [fn <= level])
        _solve(prob)
    return "optimal", np.asarray(fn.value)


def feasible_forces(grasp, wrench):
    """``(status, f_n, f_t, torsion)``: the least-||f_n|| balancing forces
    inside the exact cones (and the torsion limits of soft fingers), or
    ``("infeasible", None, None, None)``. Use on dimensionless problems:
    cvxpy's solvers stop on absolute tolerances."""
    wrench = np.asarray(wrench, float)
    G = grasp.grasp_matrix()
    n, d = grasp.n, grasp.dim
    fn = cp.Variable(n)
    ft = cp.Variable((n, d - 1))
    f = cp.hstack([v for i in range(n) for v in [fn[i]] + [ft[i, j] for j in range(d - 1)]])
    soft = [i for i, c in enumerate(grasp.contacts) if c.model == "soft"]
    resultant = G @ f
    cons = [fn >= 0] + [cp.SOC(c.mu * fn[i], ft[i]) for i, c in enumerate(grasp.contacts)]
    m = None
    if soft:
        m = cp.Variable(len(soft))
        Gm = np.array([np.concatenate([np.zeros(3), grasp.contacts[i].normal]) for i in soft]).T
        resultant = resultant + Gm @ m
        cons += [cp.abs(m[s]) <= grasp.contacts[i].torsion * fn[i] for s, i in enumerate(soft)]
    prob = cp.Problem(cp.Minimize(cp.sum_squares(fn)), cons + [resultant == -wrench])
    status = _solve(prob)
    if status not in ("optimal", "optimal_inaccurate") or fn.value is None:
        return "infeasible", None, None, None
    torsion = None if m is None else np.asarray(m.value)
    ft_value = np.asarray(ft.value)
    return "optimal", np.asarray(fn.value), ft_value[:, 0] if d == 2 else ft_value, torsion

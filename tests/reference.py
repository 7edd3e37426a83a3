"""Independent reference solutions, written from PAPER.md section 2 directly:
cvxpy models of the grasp matrix, the cones and the criteria (nothing shared
with graspgym's solver but the Grasp), and for entropy a refinement of the
cvxpy answer by SciPy's SLSQP on the smooth program."""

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


def _refine_entropy(grasp, wrench, fn0, ft0, f_ref):
    """SLSQP from the cvxpy point on x = (f_n, f_t): equality G f = -w, cones."""
    G = grasp.grasp_matrix()
    n, k = grasp.n, grasp.dim - 1
    order = np.array([[i * (k + 1)] + [i * (k + 1) + 1 + j for j in range(k)] for i in range(n)])
    perm = np.concatenate([order[:, 0], order[:, 1:].ravel()])
    Gx = G[:, perm]
    mu = grasp.mu

    def obj(x):
        u = np.maximum(x[:n] / f_ref, 1e-300)
        return float(np.sum(u * np.log(u) - u + 1))

    def grad(x):
        g = np.zeros_like(x)
        g[:n] = np.log(np.maximum(x[:n] / f_ref, 1e-300)) / f_ref
        return g

    def cones(x):
        ft = x[n:].reshape(n, k)
        if k == 1:  # exactly linear in the plane
            return np.concatenate([mu * x[:n] - ft[:, 0], mu * x[:n] + ft[:, 0]])
        return mu * x[:n] - np.sqrt(np.sum(ft**2, axis=1) + 1e-30)

    x0 = np.concatenate([fn0, np.asarray(ft0).ravel()])
    res = minimize(
        obj,
        x0,
        jac=grad,
        method="SLSQP",
        tol=1e-15,
        options=dict(maxiter=500, ftol=1e-15),
        constraints=[dict(type="eq", fun=lambda x: Gx @ x + wrench), dict(type="ineq", fun=cones)],
        bounds=[(1e-12, None)] * n + [(None, None)] * (n * k),
    )
    x = res.x
    ok = np.abs(Gx @ x + wrench).max() < 1e-11 and cones(x).min() > -1e-11 and obj(x) <= obj(x0) + 1e-14
    return x[:n] if ok else fn0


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
    for i, c in enumerate(grasp.contacts):
        cons.append(cp.norm(ft[i], 2) <= c.mu * fn[i])
    if objective == "norm":
        prob = cp.Problem(cp.Minimize(cp.sum_squares(fn)), cons)
    elif objective == "entropy":
        u = fn / f_ref
        prob = cp.Problem(cp.Minimize(cp.sum(-cp.entr(u) - u + 1)), cons)
    else:
        t = cp.Variable()
        lp = cp.Problem(cp.Minimize(t), cons + [fn <= t])
        if _solve(lp) not in ("optimal", "optimal_inaccurate"):
            return "infeasible", None
        level = t.value + 1e-10 * max(1.0, abs(t.value))
        prob = cp.Problem(cp.Minimize(cp.sum_squares(fn)), cons + [fn <= level])
    status = _solve(prob)
    if status in ("infeasible", "infeasible_inaccurate"):
        return "infeasible", None
    assert status in ("optimal", "optimal_inaccurate"), status
    if objective == "entropy":
        return "optimal", _refine_entropy(grasp, wrench, fn.value, ft.value, f_ref)
    return "optimal", np.asarray(fn.value)

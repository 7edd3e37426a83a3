"""Compiled inner loops of the fast solver paths (numba, cached on disk).

They work on arrays prepared by :mod:`graspgym.forces.regions` and
:mod:`graspgym.forces.entropy` and contain no modelling decisions of their own.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..objectives import MINIMAX, NORM

__all__ = [
    "all_finite",
    "region_solve",
    "region_solve_batch",
    "with_level",
    "finish",
    "finish_checked",
    "finish_checked_batch",
    "nearest",
    "entropy_face",
]


@njit(cache=True)
def _scale(p):
    s = 1e-300
    for v in p:
        if abs(v) > s:
            s = abs(v)
    return s


@njit(cache=True)
def _region_ok(T, start, end, p, bound):
    for i in range(start, end):
        v = 0.0
        for j in range(p.shape[0]):
            v += T[i, j] * p[j]
        if v < bound:
            return False
    return True


@njit(cache=True)
def all_finite(a):
    for v in a.ravel():
        if not np.isfinite(v):
            return False
    return True


@njit(cache=True)
def _first_region(T, starts, ends, p, tol):
    bound = -tol * _scale(p)
    for r in range(starts.shape[0]):
        if _region_ok(T, starts[r], ends[r], p, bound):
            return r
    return -1


@njit(cache=True)
def region_solve(T, starts, ends, Q, p, tol, x_out):
    """First region whose rows satisfy ``T p >= -tol |p|``; writes ``x = Q_r p``.
    Returns the region's index, or -1 when none holds."""
    r = _first_region(T, starts, ends, p, tol)
    if r >= 0:
        for i in range(Q.shape[1]):
            s = 0.0
            for j in range(p.shape[0]):
                s += Q[r, i, j] * p[j]
            x_out[i] = s
    return r


@njit(cache=True)
def region_solve_batch(T, starts, ends, Q, P, tol, X_out):
    """:func:`region_solve` for every row of ``P``."""
    out = np.empty(P.shape[0], dtype=np.int64)
    for k in range(P.shape[0]):
        out[k] = region_solve(T, starts, ends, Q, P[k], tol, X_out[k])
    return out


@njit(cache=True)
def with_level(Y, p, margin):
    """``(p, max_j Y_j p + margin |p|)``: the parameter of the minimax tie-break."""
    q = np.empty(p.shape[0] + 1)
    q[: p.shape[0]] = p
    best = -np.inf
    for j in range(Y.shape[0]):
        v = 0.0
        for i in range(p.shape[0]):
            v += Y[j, i] * p[i]
        best = max(best, v)
    size = 0.0
    for v in p:
        size = max(size, abs(v))
    q[p.shape[0]] = best + margin * size
    return q


@njit(cache=True)
def nearest(table, count, p):
    """Index of the row of ``table[:count]`` nearest to ``p`` (-1 if empty)."""
    best, arg = np.inf, -1
    for r in range(count):
        d = 0.0
        for j in range(p.shape[0]):
            e = table[r, j] - p[j]
            d += e * e
        if d < best:
            best, arg = d, r
    return arg


@njit(cache=True)
def nearest_batch(table, count, P):
    """:func:`nearest` for every row of ``P``."""
    out = np.empty(P.shape[0], dtype=np.int64)
    for k in range(P.shape[0]):
        out[k] = nearest(table, count, P[k])
    return out


@njit(cache=True)
def finish(x, n, kind, f_ref):
    """Normal forces clipped at 0 and the criterion's value (``kind`` a
    :mod:`graspgym.objectives` code)."""
    fn = np.empty(n)
    for i in range(n):
        fn[i] = max(x[i], 0.0)
    if kind == NORM:
        return fn, np.sqrt(np.sum(fn * fn))
    if kind == MINIMAX:
        return fn, fn.max()
    total = 0.0
    for v in fn:
        u = v / f_ref
        total += (u * np.log(u) if u > 0 else 0.0) - u + 1.0
    return fn, total


@njit(cache=True)
def finish_checked(x, n, nf, kind, f_ref, p, A, S, me, soc, mu, rtol, atol):
    """:func:`finish` and the relative violation of the answer ``x_c`` (``x``
    with ``f_n`` clipped at 0) on the program ``A = [E; C]`` (``me`` equality
    rows, the first ``nf`` columns forces, the rest moments) at ``b = (p, 0)``:
    the largest of ``|E_i x_c - b_i| / (|b_i| + s_i)``, ``max(0, -C_i x_c) / s_i``,
    ``max(0, |f_t,j| - mu_j f_n,j) / ((1 + mu_j) X_F + a)`` over the
    second-order cones ``soc`` and ``max(0, -f_n,j) / (X_F + a)``, where
    ``s_i = S_i0 X_F + S_i1 X_M + a``, ``X_F`` and ``X_M`` are the largest
    force and moment of ``x_c``, ``S`` the row sums of ``|A|`` over force and
    moment columns and ``a = atol / rtol`` (see :mod:`graspgym.forces.solver`).
    NaN when ``x`` is not finite."""
    fn, value = finish(x, n, kind, f_ref)
    nx = x.shape[0]
    xf = 0.0
    xm = 0.0
    for j in range(nx):
        if not np.isfinite(x[j]):
            return fn, value, np.nan
        v = max(x[j], 0.0) if j < n else abs(x[j])
        if j < nf:
            xf = max(xf, v)
        else:
            xm = max(xm, v)
    floor = atol / rtol
    worst = 0.0
    for j in range(n):
        if x[j] < 0.0:
            worst = max(worst, -x[j] / (xf + floor))
    for i in range(A.shape[0]):
        r = 0.0
        for j in range(nx):
            r += A[i, j] * (max(x[j], 0.0) if j < n else x[j])
        scale = S[i, 0] * xf + S[i, 1] * xm + floor
        if i < me:
            bi = p[i] if i < p.shape[0] else 0.0
            worst = max(worst, abs(r - bi) / (scale + abs(bi)))
        elif r < 0.0:
            worst = max(worst, -r / scale)
    for c in range(soc.shape[0]):
        t = 0.0
        for j in range(1, soc.shape[1]):
            t += x[soc[c, j]] * x[soc[c, j]]
        over = np.sqrt(t) - mu[c] * max(x[soc[c, 0]], 0.0)
        if over > 0.0:
            worst = max(worst, over / ((1.0 + mu[c]) * xf + floor))
    return fn, value, worst


@njit(cache=True)
def finish_checked_batch(X, n, nf, kind, f_ref, P, A, S, me, soc, mu, rtol, atol):
    """:func:`finish_checked` for every row of ``X`` and ``P``: ``(FN, values, violations)``."""
    N = X.shape[0]
    FN = np.empty((N, n))
    values = np.empty(N)
    worst = np.empty(N)
    for k in range(N):
        FN[k], values[k], worst[k] = finish_checked(
            X[k], n, nf, kind, f_ref, P[k], A, S, me, soc, mu, rtol, atol
        )
    return FN, values, worst


@njit(cache=True)
def _chol_solve(H, g):
    r = H.shape[0]
    L = np.zeros((r, r))
    for i in range(r):
        for j in range(i + 1):
            s = H[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                if s <= 0.0:
                    return np.full(r, np.nan)
                L[i, i] = np.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
    z = np.empty(r)
    for i in range(r):
        s = g[i]
        for k in range(i):
            s -= L[i, k] * z[k]
        z[i] = s / L[i, i]
    x = np.empty(r)
    for i in range(r - 1, -1, -1):
        s = z[i]
        for k in range(i + 1, r):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]
    return x


@njit(cache=True)
def _phi(u, eps, leps):
    """Entropy ``u log u - u`` continued quadratically below ``eps``."""
    total = 0.0
    for v in u:
        if v >= eps:
            total += v * np.log(v) - v
        else:
            d = v - eps
            total += eps * leps - eps + leps * d + d * d / (2 * eps)
    return total


@njit(cache=True)
def _newton(a, B, Bpinv, eps_list):
    n, r = B.shape
    y = Bpinv @ (1.0 - a)
    u = a + B @ y
    for eps in eps_list:
        leps = np.log(eps)
        fy = _phi(u, eps, leps)
        for _ in range(60):
            g_u = np.empty(n)
            h_u = np.empty(n)
            for i in range(n):
                if u[i] >= eps:
                    g_u[i] = np.log(u[i])
                    h_u[i] = 1.0 / u[i]
                else:
                    g_u[i] = leps + (u[i] - eps) / eps
                    h_u[i] = 1.0 / eps
            g = np.zeros(r)
            for j in range(r):
                for k in range(n):
                    g[j] += B[k, j] * g_u[k]
            H = np.zeros((r, r))
            for i in range(r):
                for j in range(i + 1):
                    s = 0.0
                    for k in range(n):
                        s += B[k, i] * h_u[k] * B[k, j]
                    H[i, j] = s
                    H[j, i] = s
            dy = _chol_solve(H, g)
            if np.isnan(dy[0]):
                return y, u, False
            dec = g @ dy
            if dec < 1e-3:  # quadratic convergence region: full steps
                y = y - dy
                u = a + B @ y
                fy = _phi(u, eps, leps)
                if dec < 1e-24:
                    break
                continue
            step = 1.0
            for _ in range(50):
                u_new = a + B @ (y - step * dy)
                f_new = _phi(u_new, eps, leps)
                if f_new <= fy - 0.25 * step * dec:
                    break
                step *= 0.5
            y = y - step * dy
            u = a + B @ y
            fy = f_new
        if u.min() > eps:
            return y, u, True
    return y, u, False


@njit(cache=True)
def entropy_face(A, B, Bpinv, Q, X, Ci, W, p, f_ref, eps_list, tol, x_out, violated, negative):
    """Newton on one face of the entropy program (see :mod:`graspgym.forces.entropy`).

    Writes the solution into ``x_out`` and flags violated inactive cone rows
    and negative multipliers; returns 0 when KKT holds, 1 when they do not,
    2 when Newton found no positive solution on the face.
    """
    n = A.shape[0]
    a = A @ p
    if B.shape[1] == 0:
        u = a.copy()
        y = np.zeros(0)
        if u.min() <= 0.0:
            return 2
    else:
        y, u, ok = _newton(a, B, Bpinv, eps_list)
        if not ok:
            return 2
    x = Q @ p
    if X.shape[1] > 0:
        x += X @ y
    for i in range(n):
        x[i] = u[i] * f_ref
    x_out[:] = x
    bound = -tol * _scale(p)
    code = 0
    if Ci.shape[0] > 0:
        s = Ci @ x
        for i in range(s.shape[0]):
            violated[i] = s[i] < bound
            if violated[i]:
                code = 1
    if W.shape[0] > 0:
        lu = np.log(u)
        big = 1.0
        for v in lu:
            if abs(v) > big:
                big = abs(v)
        nu = W @ lu
        for i in range(nu.shape[0]):
            negative[i] = nu[i] < -tol * big
            if negative[i]:
                code = 1
    return code


@njit(cache=True)
def entropy_face_batch(A, B, Bpinv, Q, X, Ci, W, P, f_ref, eps_list, tol, X_out):
    """:func:`entropy_face` for every row of ``P``; returns the codes."""
    codes = np.empty(P.shape[0], dtype=np.int64)
    violated = np.zeros(Ci.shape[0], dtype=np.bool_)
    negative = np.zeros(W.shape[0], dtype=np.bool_)
    for k in range(P.shape[0]):
        codes[k] = entropy_face(
            A, B, Bpinv, Q, X, Ci, W, P[k], f_ref, eps_list, tol, X_out[k], violated, negative
        )
    return codes

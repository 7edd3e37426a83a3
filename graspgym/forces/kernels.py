"""Compiled inner loops of the fast solver paths (numba, cached on disk).

They work on arrays prepared by :mod:`graspgym.forces.regions` and
:mod:`graspgym.forces.entropy` and contain no modelling decisions of their own.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..objectives import MINIMAX, NORM

FACE_KKT, FACE_NOT_KKT, FACE_NO_SOLUTION = 0, 1, 2  # what entropy_face finds on a face

__all__ = [
    "numpy_sum",
    "all_finite",
    "region_map",
    "region_solve",
    "region_solve_batch",
    "with_level",
    "with_level_batch",
    "finish",
    "finish_batch",
    "finish_checked",
    "finish_checked_batch",
    "nearest",
    "entropy_face",
    "entropy_active_set_batch",
]


@njit(cache=True)
def numpy_sum(a):
    """``a.sum()`` in numpy's order for up to 128 terms: left to right below 8,
    else eight running sums added pairwise, then the rest."""
    n = a.shape[0]
    if n < 8:
        total = 0.0
        for i in range(n):
            total += a[i]
        return total
    r = a[:8].copy()
    full = n - n % 8
    for i in range(8, full, 8):
        for j in range(8):
            r[j] += a[i + j]
    total = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    for i in range(full, n):
        total += a[i]
    return total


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
def _round_small(Z, lo, hi):
    """Entries of rows ``lo:hi`` of ``Z`` below ``1e-15`` of their column's largest there, to zero."""
    for j in range(Z.shape[1]):
        big = 0.0
        for i in range(lo, hi):
            big = max(big, abs(Z[i, j]))
        for i in range(lo, hi):
            if abs(Z[i, j]) < 1e-15 * big:
                Z[i, j] = 0.0


@njit(cache=True)
def region_map(H, E, D_E, C, D_C, active, well_posed):
    """The region of the active rows ``active`` (a mask over ``C``) of
    :mod:`graspgym.forces.regions`' parametric QP: ``(Q, T, posed)`` with
    ``x = Q p`` valid where ``T p >= 0``, from the pseudo-inverse of the KKT
    matrix ``K`` (its SVD, singular values below ``1e-12`` of the largest
    dropped), entries below ``1e-15`` of their block's column rounded to
    zero, ``+-`` the residual rows when ``K Z = R`` leaves more than
    ``1e-9`` of its terms; ``posed``: the smallest singular value above
    ``well_posed`` times the largest."""
    nx, me, m = H.shape[0], E.shape[0], D_E.shape[1]
    idx, out = np.flatnonzero(active), np.flatnonzero(~active)
    na = idx.shape[0]
    N = nx + me + na
    K = np.zeros((N, N))
    R = np.zeros((N, m))
    K[:nx, :nx] = H
    for r in range(me):
        for c in range(nx):
            K[c, nx + r] = -E[r, c]
            K[nx + r, c] = E[r, c]
        R[nx + r] = D_E[r]
    for a in range(na):
        for c in range(nx):
            K[c, nx + me + a] = -C[idx[a], c]
            K[nx + me + a, c] = C[idx[a], c]
        R[nx + me + a] = D_C[idx[a]]
    u, sv, vt = np.linalg.svd(K, full_matrices=False)
    top = sv.max()
    inv = np.zeros(N)
    for i in range(N):
        if sv[i] > 1e-12 * top:
            inv[i] = 1.0 / sv[i]
    Z = (vt.T @ (inv.reshape(-1, 1) * u.T)) @ R
    posed = sv.min() > well_posed * top
    _round_small(Z, 0, nx)
    _round_small(Z, nx + me, N)
    Q = np.ascontiguousarray(Z[:nx])
    residual = K @ Z - R
    terms = np.abs(K) @ np.abs(Z) + np.abs(R)
    inconsistent = False
    for i in range(N):
        bound = 1e-9 * terms[i].max()
        for j in range(m):
            inconsistent |= abs(residual[i, j]) > bound
    slack = C[out] @ Q - D_C[out]
    rows = out.shape[0] + na + (2 * N if inconsistent else 0)
    T = np.zeros((max(rows, 1), m))
    T[: out.shape[0]] = slack
    T[out.shape[0] : out.shape[0] + na] = Z[nx + me :]
    if inconsistent:  # valid only where the system is consistent
        T[out.shape[0] + na : out.shape[0] + na + N] = residual
        T[out.shape[0] + na + N :] = -residual
    return Q, T, posed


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
def with_level_batch(Y, P, margin):
    """:func:`with_level` for every row of ``P``."""
    Q = np.empty((P.shape[0], P.shape[1] + 1))
    for k in range(P.shape[0]):
        Q[k] = with_level(Y, P[k], margin)
    return Q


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


@njit(cache=True, inline="always")
def _nearer(table, r, p, best, arg):
    """Squared distance of row ``r`` to ``p`` (as :func:`nearest` sums it) and
    whether it beats ``(best, arg)``: nearer, or as near with a lower index."""
    d = 0.0
    for j in range(p.shape[0]):
        e = table[r, j] - p[j]
        d += e * e
    return d, d < best or (d == best and r < arg)


@njit(cache=True)
def nearest_batch(table, count, P, labels):  # noqa: C901 - one compiled pass: the grid, then the queries
    """``labels`` of the rows :func:`nearest` finds in ``table[:count]`` (``count > 0``) for the rows
    of ``P``: the same rows (the lowest index among the nearest), found on a grid of about one row a
    cell over the first two entries, visiting rings of cells around the query's until the nearest
    distance to the cells not visited (a lower bound, less a rounding margin) exceeds the best."""
    lo0, hi0, lo1, hi1 = table[0, 0], table[0, 0], table[0, 1], table[0, 1]
    for r in range(1, count):
        lo0, hi0 = min(lo0, table[r, 0]), max(hi0, table[r, 0])
        lo1, hi1 = min(lo1, table[r, 1]), max(hi1, table[r, 1])
    g = max(1, int(np.sqrt(count)))
    h0 = (hi0 - lo0) / g if hi0 > lo0 else 1.0
    h1 = (hi1 - lo1) / g if hi1 > lo1 else 1.0
    margin = 1e-9 * (abs(lo0) + abs(hi0) + abs(lo1) + abs(hi1) + h0 + h1)
    cell = np.empty(count, dtype=np.int64)
    starts = np.zeros(g * g + 1, dtype=np.int64)
    for r in range(count):
        c = min(int((table[r, 0] - lo0) / h0), g - 1) * g + min(int((table[r, 1] - lo1) / h1), g - 1)
        cell[r] = c
        starts[c + 1] += 1
    for c in range(g * g):
        starts[c + 1] += starts[c]
    items = np.empty(count, dtype=np.int64)
    fill = starts[:-1].copy()
    for r in range(count):
        items[fill[cell[r]]] = r
        fill[cell[r]] += 1
    out = np.empty(P.shape[0], dtype=np.int64)
    for k in range(P.shape[0]):
        p0, p1 = P[k, 0], P[k, 1]
        c0 = min(max(int(np.floor((p0 - lo0) / h0)), 0), g - 1)
        c1 = min(max(int(np.floor((p1 - lo1) / h1)), 0), g - 1)
        pk = P[k]
        best, arg = np.inf, -1
        ring = 0
        while True:
            for a in range(max(c0 - ring, 0), min(c0 + ring, g - 1) + 1):
                edge = a == c0 - ring or a == c0 + ring  # a whole row of the ring, else its two ends
                b, b_end = max(c1 - ring, 0), min(c1 + ring, g - 1)
                if not edge and b != c1 - ring:
                    b = c1 + ring
                while b <= b_end:
                    c = a * g + b
                    for q in range(starts[c], starts[c + 1]):
                        d, better = _nearer(table, items[q], pk, best, arg)
                        if better:
                            best, arg = d, items[q]
                    b += 1 if edge else 2 * ring
            bound = np.inf  # distance to the cells outside the rings so far
            if c0 - ring > 0:
                bound = min(bound, p0 - (lo0 + (c0 - ring) * h0))
            if c0 + ring < g - 1:
                bound = min(bound, lo0 + (c0 + ring + 1) * h0 - p0)
            if c1 - ring > 0:
                bound = min(bound, p1 - (lo1 + (c1 - ring) * h1))
            if c1 + ring < g - 1:
                bound = min(bound, lo1 + (c1 + ring + 1) * h1 - p1)
            if bound == np.inf:
                break
            bound -= margin
            if bound > 0.0 and bound * bound > best:
                break
            ring += 1
        out[k] = labels[arg]
    return out


@njit(cache=True, inline="always")
def _finish_row(X, k, n, kind, f_ref, FN):
    """:func:`finish` of row ``k`` of ``X``: ``f_n`` into ``FN[k]``, returns the value."""
    for i in range(n):
        FN[k, i] = max(X[k, i], 0.0)
    if kind == NORM:
        total = 0.0
        for i in range(n):
            total += FN[k, i] * FN[k, i]
        return np.sqrt(total)
    if kind == MINIMAX:
        top = FN[k, 0]
        for i in range(1, n):
            v = FN[k, i]
            if v > top or v != v:  # NaN wins, as in ndarray.max
                top = v
        return top
    total = 0.0
    for i in range(n):
        u = FN[k, i] / f_ref
        total += (u * np.log(u) if u > 0 else 0.0) - u + 1.0
    return total


@njit(cache=True, inline="always")
def _split(a):
    """Dekker's split of ``a`` into two halves of 26 bits: ``a = hi + lo`` exactly."""
    c = 134217729.0 * a  # 2^27 + 1
    hi = c - (c - a)
    return hi, a - hi


@njit(cache=True, inline="always")
def _residual_bound(A, i, X, k, n, b, scale, gamma):
    """An upper bound on ``|A_i x_c - b|`` (``x_c``: row ``k`` of ``X``, its
    first ``n`` entries clipped at 0) from the residual summed in twice the
    working precision (Ogita, Rump and Oishi's Dot2: exact products, error-free
    sums): its error is within ``eps |result| + gamma^2 scale``, ``scale >=
    sum_j |A_ij x_j| + |b|``."""
    s, c = -b, 0.0
    for j in range(X.shape[1]):
        x = max(X[k, j], 0.0) if j < n else X[k, j]
        p = A[i, j] * x
        ah, al = _split(A[i, j])
        xh, xl = _split(x)
        q = al * xl - (((p - ah * xh) - al * xh) - ah * xl)  # A_ij x = p + q exactly
        t = s + p
        z = t - s
        c += ((s - (t - z)) + (p - z)) + q  # s + p = t + that exactly
        s = t
    r = abs(s + c)
    return r * (1.0 + 2.0**-52) + gamma * gamma * scale


@njit(cache=True, inline="always")
def _checked_row(X, k, n, nf, kind, f_ref, P, A, S, me, soc, mu, rtol, atol, d, L, brtol, FN):  # noqa: C901 - one compiled pass
    """:func:`finish_checked` of row ``k`` of ``X`` and ``P``: ``f_n`` into
    ``FN[k]``, returns ``(value, violation)``."""
    value = _finish_row(X, k, n, kind, f_ref, FN)
    nx, m = X.shape[1], P.shape[1]
    xf = 0.0
    xm = 0.0
    for j in range(nx):
        if not np.isfinite(X[k, j]):
            return value, np.nan
        v = max(X[k, j], 0.0) if j < n else abs(X[k, j])
        if j < nf:
            xf = max(xf, v)
        else:
            xm = max(xm, v)
    floor = atol / rtol
    worst = 0.0
    for j in range(n):
        if X[k, j] < 0.0:
            worst = max(worst, -X[k, j] / (xf + floor))
    rf = rm = wf = wm = 0.0  # of the force and the moment rows: squared residual bounds and wrench, / unit
    gamma = (nx + 1) * 2.0**-53  # rounding of a residual: within gamma (|b_i| + sum_j |A_ij x_j|)
    gamma = gamma / (1.0 - gamma)
    unit = 0.0  # the wrench's largest component (moments / L), the squares' unit: no overflow, no underflow
    for i in range(m):
        unit = max(unit, abs(P[k, i]) if i < d else abs(P[k, i]) / L)
    unit = unit if unit > 1e-150 else 1.0  # a (sub)normal-tiny wrench: unit * L could underflow to 0
    for i in range(A.shape[0]):
        r = 0.0
        for j in range(nx):
            r += A[i, j] * (max(X[k, j], 0.0) if j < n else X[k, j])
        scale = S[i, 0] * xf + S[i, 1] * xm + floor
        if i < me:
            bi = P[k, i] if i < m else 0.0
            worst = max(worst, abs(r - bi) / (scale + abs(bi)))
            if i < m:
                per = unit if i < d else unit * L
                e, u = (abs(r - bi) + gamma * (scale + abs(bi))) / per, bi / per
                if i < d:
                    rf, wf = rf + e * e, wf + u * u
                else:
                    rm, wm = rm + e * e, wm + u * u
        elif r < 0.0:
            worst = max(worst, -r / scale)
    for c in range(soc.shape[0]):
        t = 0.0
        for j in range(1, soc.shape[1]):
            t += X[k, soc[c, j]] * X[k, soc[c, j]]
        over = np.sqrt(t) - mu[c] * max(X[k, soc[c, 0]], 0.0)
        if over > 0.0:
            worst = max(worst, over / ((1.0 + mu[c]) * xf + floor))
    size = np.sqrt(max(wf, wm)) * unit
    allowed = (brtol * size if size > 0.0 else rtol * xf) + atol
    bound = allowed / unit
    if max(rf, rm) > bound * bound:  # the a-priori bound fails: the residuals again, to twice the precision
        rf = rm = 0.0
        for i in range(m):
            per = unit if i < d else unit * L
            scale = S[i, 0] * xf + S[i, 1] * xm + floor + abs(P[k, i])
            e = _residual_bound(A, i, X, k, n, P[k, i], scale, gamma) / per
            if i < d:
                rf += e * e
            else:
                rm += e * e
        if max(rf, rm) > bound * bound:  # counts only where it fails: a balanced answer keeps the check's
            worst = max(worst, rtol * np.sqrt(max(rf, rm)) / bound)
    return value, worst


@njit(cache=True)
def _row(x):
    """``x`` as a (1, len) array."""
    X = np.empty((1, x.shape[0]))
    for j in range(x.shape[0]):
        X[0, j] = x[j]
    return X


@njit(cache=True)
def finish(x, n, kind, f_ref):
    """Normal forces clipped at 0 and the criterion's value (``kind`` a
    :mod:`graspgym.objectives` code)."""
    FN = np.empty((1, n))
    value = _finish_row(_row(x), 0, n, kind, f_ref, FN)
    return FN[0], value


@njit(cache=True)
def finish_batch(X, n, kind, f_ref):
    """:func:`finish` for every row of ``X``: ``(fn (N, n), values (N,))``."""
    FN = np.empty((X.shape[0], n))
    values = np.empty(X.shape[0])
    for k in range(X.shape[0]):
        values[k] = _finish_row(X, k, n, kind, f_ref, FN)
    return FN, values


@njit(cache=True)
def finish_checked(x, n, nf, kind, f_ref, p, A, S, me, soc, mu, rtol, atol, d, L, brtol):
    """:func:`finish` and the relative violation of the answer ``x_c`` (``x``
    with ``f_n`` clipped at 0) on the program ``A = [E; C]`` (``me`` equality
    rows, the first ``nf`` columns forces, the rest moments) at ``b = (p, 0)``:
    the largest of ``|E_i x_c - b_i| / (|b_i| + s_i)``, ``max(0, -C_i x_c) / s_i``,
    ``max(0, |f_t,j| - mu_j f_n,j) / ((1 + mu_j) X_F + a)`` over the
    second-order cones ``soc`` and ``max(0, -f_n,j) / (X_F + a)``, where
    ``s_i = S_i0 X_F + S_i1 X_M + a``, ``X_F`` and ``X_M`` are the largest
    force and moment of ``x_c``, ``S`` the row sums of ``|A|`` over force and
    moment columns and ``a = atol / rtol``; and, where it exceeds ``rtol``,
    the balance ``rtol max(|r_F|, |r_M| / L) / (brtol W + atol)`` of the
    residuals of the first ``d`` wrench rows (forces) and the others
    (moments), each bounded above by its computed value plus its rounding,
    ``W = max(|F|, |M| / L)`` the wrench's size (where ``W = 0``, ``brtol W``
    is ``rtol X_F``; see :mod:`graspgym.forces.check`). NaN when ``x`` is not
    finite."""
    FN = np.empty((1, n))
    value, worst = _checked_row(
        _row(x), 0, n, nf, kind, f_ref, _row(p), A, S, me, soc, mu, rtol, atol, d, L, brtol, FN
    )
    return FN[0], value, worst


@njit(cache=True)
def finish_checked_batch(X, n, nf, kind, f_ref, P, A, S, me, soc, mu, rtol, atol, d, L, brtol):
    """:func:`finish_checked` for every row of ``X`` and ``P``: ``(FN, values, violations)``."""
    N = X.shape[0]
    FN = np.empty((N, n))
    values = np.empty(N)
    worst = np.empty(N)
    for k in range(N):
        values[k], worst[k] = _checked_row(
            X, k, n, nf, kind, f_ref, P, A, S, me, soc, mu, rtol, atol, d, L, brtol, FN
        )
    return FN, values, worst


# The entropy kernels below read faces out of (F, ...) stacks by index, keep
# their vectors in rows of work arrays and inline their helpers: no array views
# or array-passing calls in the loops, whose reference counts (atomic, per
# view and call) cost more than the Newton arithmetic.
_Y, _Y_NEW, _U, _U_NEW, _G_U, _H_U, _G, _DY, _Z, _A, _LU, _LU_NEW = range(12)  # rows of ``work``


@njit(cache=True, inline="always")
def _chol_solve(r, work2, work):
    """Solve ``H dy = g`` (``H = work2[0]``, ``g``, ``dy`` rows of ``work``) by
    Cholesky ``L = work2[1]``; False when ``H`` is not positive definite."""
    for i in range(r):
        for j in range(i + 1):
            s = work2[0, i, j]
            for k in range(j):
                s -= work2[1, i, k] * work2[1, j, k]
            if i == j:
                if s <= 0.0:
                    return False
                work2[1, i, i] = np.sqrt(s)
            else:
                work2[1, i, j] = s / work2[1, j, j]
    for i in range(r):
        s = work[_G, i]
        for k in range(i):
            s -= work2[1, i, k] * work[_Z, k]
        work[_Z, i] = s / work2[1, i, i]
    for i in range(r - 1, -1, -1):
        s = work[_Z, i]
        for k in range(i + 1, r):
            s -= work2[1, k, i] * work[_DY, k]
        work[_DY, i] = s / work2[1, i, i]
    return True


@njit(cache=True, inline="always")
def _phi(work, row, log_row, n, eps, leps):
    """Entropy ``sum u log u - u`` of ``u = work[row, :n]`` continued quadratically
    below ``eps``; writes ``log u_i`` into ``work[log_row]`` where ``u_i >= eps``
    (the gradient's and the KKT test's logs)."""
    total = 0.0
    for i in range(n):
        v = work[row, i]
        if v >= eps:
            lv = np.log(v)
            work[log_row, i] = lv
            total += v * lv - v
        else:
            d = v - eps
            total += eps * leps - eps + leps * d + d * d / (2 * eps)
    return total


@njit(cache=True, inline="always")
def _affine_into(B, f, n, r, work, y_row, out_row):
    """``u = a + B_f y`` into ``work[out_row]`` (``a``, ``y`` rows of ``work``)."""
    for i in range(n):
        s = 0.0
        for j in range(r):
            s += B[f, i, j] * work[y_row, j]
        work[out_row, i] = work[_A, i] + s


@njit(cache=True, inline="always")
def _newton(B, Bpinv, f, n, r, eps_list, work, work2):  # noqa: C901 - a compiled kernel: one Newton loop
    """Damped Newton on ``y`` for ``sum phi_eps(a + B_f y)`` (module
    :mod:`graspgym.forces.entropy`), ``eps`` continued down ``eps_list``, in
    the rows of ``work`` and ``work2``: True when it ends with every ``u > eps``
    (``y``, ``u`` and ``log u`` in rows ``_Y``, ``_U``, ``_LU``; each new ``u``'s
    logs are taken once, for its value, its gradient and the KKT test)."""
    for j in range(r):
        s = 0.0
        for k in range(n):
            s += Bpinv[f, j, k] * (1.0 - work[_A, k])
        work[_Y, j] = s
    _affine_into(B, f, n, r, work, _Y, _U)
    for e in range(eps_list.shape[0]):
        eps = eps_list[e]
        leps = np.log(eps)
        fy = _phi(work, _U, _LU, n, eps, leps)
        for _ in range(60):
            for i in range(n):
                if work[_U, i] >= eps:
                    work[_G_U, i] = work[_LU, i]
                    work[_H_U, i] = 1.0 / work[_U, i]
                else:
                    work[_G_U, i] = leps + (work[_U, i] - eps) / eps
                    work[_H_U, i] = 1.0 / eps
            for j in range(r):
                s = 0.0
                for k in range(n):
                    s += B[f, k, j] * work[_G_U, k]
                work[_G, j] = s
            for i in range(r):
                for j in range(i + 1):
                    s = 0.0
                    for k in range(n):
                        s += B[f, k, i] * work[_H_U, k] * B[f, k, j]
                    work2[0, i, j] = s
                    work2[0, j, i] = s
            if not _chol_solve(r, work2, work):
                return False
            dec = 0.0
            for j in range(r):
                dec += work[_G, j] * work[_DY, j]
            if dec < 1e-3:  # quadratic convergence region: full steps
                for j in range(r):
                    work[_Y, j] = work[_Y, j] - work[_DY, j]
                _affine_into(B, f, n, r, work, _Y, _U)
                fy = _phi(work, _U, _LU, n, eps, leps)
                if dec < 1e-24:
                    break
                continue
            step = 1.0
            f_new = fy
            accepted = False
            for _ in range(50):
                for j in range(r):
                    work[_Y_NEW, j] = work[_Y, j] - step * work[_DY, j]
                _affine_into(B, f, n, r, work, _Y_NEW, _U_NEW)
                f_new = _phi(work, _U_NEW, _LU_NEW, n, eps, leps)
                if f_new <= fy - 0.25 * step * dec:
                    accepted = True
                    break
                step *= 0.5
            for j in range(r):
                work[_Y, j] = work[_Y, j] - step * work[_DY, j]
            if accepted:  # y is the accepted trial: u and its logs are the trial's
                for i in range(n):
                    work[_U, i] = work[_U_NEW, i]
                    work[_LU, i] = work[_LU_NEW, i]
            else:
                _affine_into(B, f, n, r, work, _Y, _U)
                _phi(work, _U, _LU, n, eps, leps)
            fy = f_new
        lowest = np.inf
        for i in range(n):
            lowest = min(lowest, work[_U, i])
        if lowest > eps:
            return True
    return False


@njit(cache=True)
def entropy_work(program_n, nx):
    """Work arrays for :func:`entropy_face` (any face of a program with ``n``
    normal forces and ``nx`` variables)."""
    size = max(program_n, nx)
    return np.empty((12, size)), np.empty((2, nx, nx))


@njit(cache=True, inline="always")
def entropy_face(  # noqa: C901 - a compiled numeric kernel: Newton on a face, then its KKT check
    A, B, Bpinv, Q, X, Ci, W, f, r, ci, wi, P, k, f_ref, eps_list, tol, x_out, violated, negative, work, work2
):  # fmt: skip
    """Newton on face ``f`` of the entropy program (see :mod:`graspgym.forces.entropy`)
    at ``p = P[k]``, the face's arrays the first ``r``, ``ci``, ``wi`` columns
    or rows of the stacks ``A[f]`` ... ``W[f]``.

    Writes the solution into ``x_out`` and flags violated inactive cone rows
    and negative multipliers (``violated[:ci]``, ``negative[:wi]``); returns
    ``FACE_KKT`` when KKT holds, ``FACE_NOT_KKT`` when they do not,
    ``FACE_NO_SOLUTION`` when Newton found no positive solution on the face.
    ``work``, ``work2``: :func:`entropy_work`'s arrays.
    """
    n, nx, m = A.shape[1], Q.shape[1], P.shape[1]
    for i in range(n):
        s = 0.0
        for j in range(m):
            s += A[f, i, j] * P[k, j]
        work[_A, i] = s
    if r == 0:
        for i in range(n):
            if work[_A, i] <= 0.0:
                return FACE_NO_SOLUTION
        for i in range(n):
            work[_U, i] = work[_A, i]
            work[_LU, i] = np.log(work[_A, i])
    elif not _newton(B, Bpinv, f, n, r, eps_list, work, work2):
        return FACE_NO_SOLUTION
    scale = 1e-300
    for j in range(m):
        scale = max(scale, abs(P[k, j]))
    for i in range(nx):
        s = 0.0
        for j in range(m):
            s += Q[f, i, j] * P[k, j]
        if r > 0:
            t = 0.0
            for j in range(r):
                t += X[f, i, j] * work[_Y, j]
            s = s + t
        x_out[i] = s
    for i in range(n):
        x_out[i] = work[_U, i] * f_ref
    bound = -tol * scale
    code = FACE_KKT
    for i in range(ci):
        s = 0.0
        for j in range(nx):
            s += Ci[f, i, j] * x_out[j]
        violated[i] = s < bound
        if violated[i]:
            code = FACE_NOT_KKT
    if wi > 0:
        big = 1.0
        for i in range(n):
            big = max(big, abs(work[_LU, i]))
        for i in range(wi):
            s = 0.0
            for j in range(n):
                s += W[f, i, j] * work[_LU, j]
            negative[i] = s < -tol * big
            if negative[i]:
                code = FACE_NOT_KKT
    return code


@njit(cache=True)
def entropy_active_set_batch(  # noqa: C901 - a compiled kernel: the active-set loop of a batch
    A, B, Bpinv, Q, X, Ci, W, r, nci, nw, inactive, active, usable, face_of, contact, planar,
    P, start, f_ref, eps_list, tol, max_iter, retry, X_out, final,
):  # fmt: skip
    """The active-set iteration of :meth:`graspgym.forces.entropy.EntropyActiveSet.solve`
    for every row of ``P``, on faces packed in padded arrays (face ``f``'s
    arrays are the first ``r[f]``, ``nci[f]``, ``nw[f]`` columns or rows;
    ``face_of`` maps an active set, a bit mask of cone rows, to its face).
    From the active set ``start[k]``: Newton on the face
    (:func:`entropy_face`), then drop the rows with negative multipliers and
    add the violated ones (in a planar program, dropping the other side of
    their contact), until the KKT conditions hold; where that stops (a face
    not packed or not usable, no positive Newton solution, a cycle or too
    many iterations) once more from the empty active set if ``retry`` (the
    single solve asks the interior point for a start there: the answer is
    the final face's, whichever start reached it). ``max_iter = 1`` and no
    ``retry`` accept only a start face that satisfies the KKT conditions.
    Returns a code per row: 0 solved (``X_out[k]``, final active set
    ``final[k]``), 1 for the caller's own path."""
    N, nx = P.shape[0], Q.shape[1]
    codes = np.ones(N, dtype=np.int64)
    x = np.empty(nx)
    violated = np.zeros(Ci.shape[1], dtype=np.bool_)
    negative = np.zeros(W.shape[1], dtype=np.bool_)
    seen = np.empty(max_iter, dtype=np.int64)
    work, work2 = entropy_work(A.shape[1], nx)
    for k in range(N):
        for attempt in range(2):  # from the guess, then (where that fails) from no active side
            if attempt == 1 and (codes[k] == 0 or start[k] == 0 or not retry):
                break
            mask = start[k] if attempt == 0 else 0
            for it in range(max_iter):
                seen[it] = mask
                f = face_of[mask] if mask < face_of.shape[0] else -1
                if f < 0 or not usable[f]:
                    break
                ci, wi = nci[f], nw[f]
                c = entropy_face(
                    A, B, Bpinv, Q, X, Ci, W, f, r[f], ci, wi, P, k, f_ref, eps_list, tol,
                    x, violated, negative, work, work2,
                )  # fmt: skip
                if c == FACE_NO_SOLUTION:
                    break
                if c == FACE_KKT:
                    for j in range(nx):
                        X_out[k, j] = x[j]
                    final[k] = mask
                    codes[k] = 0
                    break
                new = mask
                for j in range(wi):
                    if negative[j]:
                        new &= ~(1 << active[f, j])
                for j in range(ci):
                    if violated[j]:
                        row = inactive[f, j]
                        if planar:  # a planar contact slips one way at a time
                            for q in range(contact.shape[0]):
                                if contact[q] == contact[row]:
                                    new &= ~(1 << q)
                        new |= 1 << row
                cycle = False
                for j in range(it + 1):
                    cycle = cycle or seen[j] == new
                if cycle:
                    break
                mask = new
    return codes

"""A compiled primal-dual interior-point method for the small force programs.

It solves, for ``x`` of a few dozen entries::

    minimize    phi(x) + c'x
    subject to  A x = b
                s_l = G_l x - h_l >= 0                       (linear rows)
                s_i = (mu_i x[a_i], x[b_i], x[c_i]) in Q^3     (second-order cones)

with ``phi = 1/2 sum_{j < n_q} x_j^2`` (``kind`` any code but ``ENTROPY``:
norm, and minimax's stages, which are linear with ``n_q = 0`` or quadratic) or
the entropy ``sum_{j < n_q} u_j log u_j - u_j``, ``u = x / f_ref`` (``kind =
ENTROPY``); ``kind`` is a :mod:`graspgym.objectives` code.
Nesterov-Todd scaling and Mehrotra's predictor-corrector steps, as in CVXOPT
and ECOS, on the reduced KKT system ``[[H + G' W^-2 G, A'], [A, 0]]``, which
a small dense LU with one refinement step solves. The start is strictly
inside every inequality (``s = G x - h`` exactly), so only ``A x = b`` is
reached from outside and the entropy's ``x[:n_q] > 0`` holds on every
iterate. Programs that end here without converging (infeasible ones among
them) are left to Clarabel, which certifies infeasibility.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..objectives import ENTROPY

__all__ = ["ipm", "slacks", "objective_derivatives", "CONVERGED", "NEAR", "STALLED"]

CONVERGED, STALLED, NEAR = 0, 1, 2
_NEAR = 1e-7  # residuals and gap of a usable iterate where the method breaks down
_REG = 1e-13


@njit(cache=True, error_model="numpy")
def _lu(M, piv):
    """In-place LU with partial pivoting; False when singular."""
    n = M.shape[0]
    for k in range(n):
        p = k
        big = abs(M[k, k])
        for i in range(k + 1, n):
            if abs(M[i, k]) > big:
                big = abs(M[i, k])
                p = i
        if big == 0.0:
            return False
        piv[k] = p
        if p != k:
            for j in range(n):
                M[k, j], M[p, j] = M[p, j], M[k, j]
        inv = 1.0 / M[k, k]
        for i in range(k + 1, n):
            M[i, k] *= inv
            f = M[i, k]
            if f != 0.0:
                for j in range(k + 1, n):
                    M[i, j] -= f * M[k, j]
    return True


@njit(cache=True, error_model="numpy")
def _lu_solve(M, piv, r, x):
    """Solve with the factors of :func:`_lu` into ``x``."""
    n = M.shape[0]
    x[:] = r
    for k in range(n):
        p = piv[k]
        if p != k:
            x[k], x[p] = x[p], x[k]
    for i in range(n):
        for j in range(i):
            x[i] -= M[i, j] * x[j]
    for i in range(n - 1, -1, -1):
        for j in range(i + 1, n):
            x[i] -= M[i, j] * x[j]
        x[i] /= M[i, i]


@njit(cache=True, error_model="numpy")
def _soc_step(u0, u1, u2, d0, d1, d2):
    """Largest ``a`` with ``u + a d`` in the closed cone (``u`` interior)."""
    a = d0 * d0 - d1 * d1 - d2 * d2
    b = u0 * d0 - u1 * d1 - u2 * d2
    c = u0 * u0 - u1 * u1 - u2 * u2
    best = np.inf
    if a == 0.0:
        if b < 0.0:
            best = -c / (2.0 * b)
    else:
        disc = b * b - a * c
        if disc >= 0.0:
            q = -(b + np.sqrt(disc)) if b >= 0.0 else -(b - np.sqrt(disc))
            r1 = q / a
            if r1 > 0.0:
                best = r1
            if q != 0.0:
                r2 = c / q
                if 0.0 < r2 < best:
                    best = r2
    if best == np.inf and d0 < 0.0:  # only the negative sheet ahead: the axis bounds the step
        best = -u0 / d0
    return best


@njit(cache=True, error_model="numpy")
def _det(v0, v1, v2):
    """``v0^2 - |v1|^2``, as ``(v0 - |v1|)(v0 + |v1|)`` for accuracy near the boundary."""
    r = np.sqrt(v1 * v1 + v2 * v2)
    return (v0 - r) * (v0 + r)


@njit(cache=True, error_model="numpy")
def _nt(s0, s1, s2, z0, z1, z2):
    """Nesterov-Todd scaling of one cone: ``(eta, w)`` with ``W = eta * H(w)``,
    ``W z = W^-1 s``."""
    rs, rz = np.sqrt(_det(s0, s1, s2)), np.sqrt(_det(z0, z1, z2))
    s0, s1, s2 = s0 / rs, s1 / rs, s2 / rs
    z0, z1, z2 = z0 / rz, z1 / rz, z2 / rz
    g2 = 2.0 * np.sqrt(0.5 * (1.0 + s0 * z0 + s1 * z1 + s2 * z2))
    return np.sqrt(rs / rz), (s0 + z0) / g2, (s1 - z1) / g2, (s2 - z2) / g2


@njit(cache=True, error_model="numpy")
def _w(eta, w0, w1, w2, v0, v1, v2, inverse):
    """``W v`` (or ``W^-1 v``), ``W = eta [[w0, w1'], [w1, I + w1 w1' / (1 + w0)]]``."""
    sg = -1.0 if inverse else 1.0
    e = 1.0 / eta if inverse else eta
    d = w1 * v1 + w2 * v2
    f = sg * v0 + d / (1.0 + w0)
    return e * (w0 * v0 + sg * d), e * (v1 + f * w1), e * (v2 + f * w2)


@njit(cache=True, error_model="numpy")
def _w2_inv(eta, w0, w1, w2, v0, v1, v2):
    """``W^-2 v``."""
    u0, u1, u2 = _w(eta, w0, w1, w2, v0, v1, v2, True)
    return _w(eta, w0, w1, w2, u0, u1, u2, True)


@njit(cache=True, error_model="numpy")
def _jordan_div(l0, l1, l2, r0, r1, r2):
    """``x`` with ``l o x = r`` in the second-order cone's Jordan algebra."""
    x0 = (l0 * r0 - l1 * r1 - l2 * r2) / _det(l0, l1, l2)
    return x0, (r1 - x0 * l1) / l0, (r2 - x0 * l2) / l0


@njit(cache=True, error_model="numpy")
def objective_derivatives(kind, nq, f_ref, c, x, grad, hd):
    """``grad = grad phi(x) + c`` and ``hd`` the Hessian's diagonal, in place;
    False where the entropy's ``x_j > 0`` fails."""
    for j in range(x.shape[0]):
        grad[j], hd[j] = c[j], 0.0
    for j in range(nq):
        if kind != ENTROPY:
            grad[j] += x[j]
            hd[j] = 1.0
        elif x[j] > 0.0:
            grad[j] += np.log(x[j] / f_ref) / f_ref
            hd[j] = 1.0 / (x[j] * f_ref)
        else:
            return False
    return True


@njit(cache=True, error_model="numpy")
def slacks(x, Gl, hl, soc, mu, s):
    """``s = G x - h``: the linear rows, then ``(mu x_a, x_b, x_c)`` per cone."""
    ml = Gl.shape[0]
    for r in range(ml):
        v = -hl[r]
        for j in range(x.shape[0]):
            v += Gl[r, j] * x[j]
        s[r] = v
    for i in range(soc.shape[0]):
        o = ml + 3 * i
        s[o] = mu[i] * x[soc[i, 0]]
        s[o + 1] = x[soc[i, 1]]
        s[o + 2] = x[soc[i, 2]]


@njit(cache=True, error_model="numpy")
def _add_gt(v, Gl, soc, mu, out):
    """``out += G' v``."""
    ml = Gl.shape[0]
    for r in range(ml):
        if v[r] != 0.0:
            for j in range(out.shape[0]):
                out[j] += Gl[r, j] * v[r]
    for i in range(soc.shape[0]):
        o = ml + 3 * i
        out[soc[i, 0]] += mu[i] * v[o]
        out[soc[i, 1]] += v[o + 1]
        out[soc[i, 2]] += v[o + 2]


@njit(cache=True, error_model="numpy")
def _max_step(s, ds, ml, ns):
    a = np.inf
    for r in range(ml):
        if ds[r] < 0.0:
            a = min(a, -s[r] / ds[r])
    for i in range(ns):
        o = ml + 3 * i
        a = min(a, _soc_step(s[o], s[o + 1], s[o + 2], ds[o], ds[o + 1], ds[o + 2]))
    return a


@njit(cache=True, error_model="numpy")
def ipm(kind, nq, f_ref, c, A, b, Gl, hl, soc, mu, x0, tol, max_iter):  # noqa: C901 - Mehrotra iterations
    """Solve the program from ``x0`` (strictly inside every inequality).

    Returns ``(status, x, y, z, iterations)``: ``y`` the multipliers of
    ``A x = b``, ``z`` those of the linear rows then three per cone, with
    ``grad phi + c = A'y + G'z``. ``status`` is ``CONVERGED`` when the
    equality residual and the gap ``s'z`` are below ``tol`` and the dual
    residual below ``1000 tol`` (relative to the data; the polish takes the
    rest), ``NEAR`` when rounding stops the method within ``1e-7`` of that,
    else ``STALLED``.
    """
    nx, me, ml, ns = x0.shape[0], A.shape[0], Gl.shape[0], soc.shape[0]
    m, deg, nk = ml + 3 * ns, ml + ns, x0.shape[0] + A.shape[0]
    x = x0.copy()
    y = np.zeros(me)
    s = np.empty(m)
    slacks(x, Gl, hl, soc, mu, s)
    z = np.zeros(m)
    z[:ml] = 1.0
    for i in range(ns):
        z[ml + 3 * i] = 1.0
    bscale = max(1.0, np.abs(b).max()) if me else 1.0
    K = np.empty((nk, nk))
    Kf = np.empty((nk, nk))
    piv = np.empty(nk, np.int64)
    nt = np.empty((ns, 4))
    lam, t, wt = np.empty(m), np.empty(m), np.empty(m)
    ds, dz, ds_a, dz_a = np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    rd, hd, rp = np.empty(nx), np.empty(nx), np.empty(me)
    rhs, sol, fix, res = np.empty(nk), np.empty(nk), np.empty(nk), np.empty(nk)
    zero_h = np.zeros(ml)
    status, it, near = STALLED, 0, False
    for it in range(max_iter):
        # residuals: rd = grad phi + c - A'y - G'z, rp = A x - b
        objective_derivatives(kind, nq, f_ref, c, x, rd, hd)  # x[:nq] > 0 inside the cones
        for r in range(me):
            v = -b[r]
            for j in range(nx):
                rd[j] -= A[r, j] * y[r]
                v += A[r, j] * x[j]
            rp[r] = v
        for r in range(m):
            t[r] = -z[r]
        _add_gt(t, Gl, soc, mu, rd)
        gap = 0.0
        for r in range(m):
            gap += s[r] * z[r]
        pres = np.abs(rp).max() if me else 0.0
        dres = np.abs(rd).max() if nx else 0.0
        zscale = max(1.0, np.abs(z).max()) if z.shape[0] else 1.0
        if pres <= tol * bscale and dres <= 1e3 * tol * zscale and gap <= tol * deg:
            status = CONVERGED
            break
        near = pres <= _NEAR * bscale and dres <= _NEAR * zscale and gap <= _NEAR * deg
        mu_gap = gap / deg if deg else 0.0  # no cone at all: an equality-constrained QP
        # the reduced matrix [[H + G' W^-2 G, A'], [A, 0]]
        K[:, :] = 0.0
        for j in range(nx):
            K[j, j] = hd[j]
        for r in range(ml):
            lam[r] = np.sqrt(s[r] * z[r])
            d = z[r] / s[r]
            for j in range(nx):
                if Gl[r, j] != 0.0:
                    for k in range(nx):
                        K[j, k] += d * Gl[r, j] * Gl[r, k]
        for i in range(ns):
            o = ml + 3 * i
            eta, w0, w1, w2 = _nt(s[o], s[o + 1], s[o + 2], z[o], z[o + 1], z[o + 2])
            nt[i, 0], nt[i, 1], nt[i, 2], nt[i, 3] = eta, w0, w1, w2
            lam[o], lam[o + 1], lam[o + 2] = _w(eta, w0, w1, w2, z[o], z[o + 1], z[o + 2], False)
            for a in range(3):
                e0, e1, e2 = (mu[i], 0.0, 0.0) if a == 0 else ((0.0, 1.0, 0.0) if a == 1 else (0.0, 0.0, 1.0))
                u0, u1, u2 = _w2_inv(eta, w0, w1, w2, e0, e1, e2)
                K[soc[i, 0], soc[i, a]] += mu[i] * u0
                K[soc[i, 1], soc[i, a]] += u1
                K[soc[i, 2], soc[i, a]] += u2
        for r in range(me):
            for j in range(nx):
                K[nx + r, j] = A[r, j]
                K[j, nx + r] = A[r, j]
        if not np.isfinite(lam).all():
            return NEAR if near else STALLED, x, y, z, it
        Kf[:, :] = K
        for j in range(nk):  # static regularization: repeated equations stay solvable
            Kf[j, j] += _REG if j < nx else -_REG
        if not _lu(Kf, piv):
            break
        sigma = 0.0
        for phase in range(2):  # Mehrotra: affine predictor, then the combined step
            # t = lam \ r_c with r_c = sigma mu e - lam o lam (- corrector)
            for r in range(ml):
                rc = -lam[r] * lam[r]
                if phase == 1:
                    rc += sigma * mu_gap - ds_a[r] * dz_a[r]
                t[r] = rc / lam[r]
                wt[r] = t[r] * np.sqrt(z[r] / s[r])  # W^-1 t
            for i in range(ns):
                o = ml + 3 * i
                eta, w0, w1, w2 = nt[i, 0], nt[i, 1], nt[i, 2], nt[i, 3]
                l0, l1, l2 = lam[o], lam[o + 1], lam[o + 2]
                r0, r1, r2 = -(l0 * l0 + l1 * l1 + l2 * l2), -2.0 * l0 * l1, -2.0 * l0 * l2
                if phase == 1:
                    u0, u1, u2 = _w(eta, w0, w1, w2, ds_a[o], ds_a[o + 1], ds_a[o + 2], True)
                    v0, v1, v2 = _w(eta, w0, w1, w2, dz_a[o], dz_a[o + 1], dz_a[o + 2], False)
                    r0 += sigma * mu_gap - (u0 * v0 + u1 * v1 + u2 * v2)
                    r1 -= u0 * v1 + v0 * u1
                    r2 -= u0 * v2 + v0 * u2
                t0, t1, t2 = _jordan_div(l0, l1, l2, r0, r1, r2)
                wt[o], wt[o + 1], wt[o + 2] = _w(eta, w0, w1, w2, t0, t1, t2, True)
            for j in range(nx):
                rhs[j] = -rd[j]
            _add_gt(wt, Gl, soc, mu, rhs[:nx])
            for r in range(me):
                rhs[nx + r] = -rp[r]
            _lu_solve(Kf, piv, rhs, sol)
            for r in range(nk):  # one step of iterative refinement
                v = rhs[r]
                for j in range(nk):
                    v -= K[r, j] * sol[j]
                res[r] = v
            _lu_solve(Kf, piv, res, fix)
            for r in range(nk):
                sol[r] += fix[r]
            # ds = G dx, dz = W^-1 t - W^-2 ds
            slacks(sol[:nx], Gl, zero_h, soc, mu, ds)
            for r in range(ml):
                dz[r] = wt[r] - ds[r] * z[r] / s[r]
            for i in range(ns):
                o = ml + 3 * i
                eta, w0, w1, w2 = nt[i, 0], nt[i, 1], nt[i, 2], nt[i, 3]
                u0, u1, u2 = _w2_inv(eta, w0, w1, w2, ds[o], ds[o + 1], ds[o + 2])
                dz[o], dz[o + 1], dz[o + 2] = wt[o] - u0, wt[o + 1] - u1, wt[o + 2] - u2
            alpha = min(_max_step(s, ds, ml, ns), _max_step(z, dz, ml, ns))
            if phase == 0:
                ds_a[:] = ds
                dz_a[:] = dz
                a = min(1.0, alpha)
                gap_a = 0.0
                for r in range(m):
                    gap_a += (s[r] + a * ds[r]) * (z[r] + a * dz[r])
                sigma = (max(gap_a, 0.0) / gap) ** 3 if gap > 0.0 else 0.0
            else:
                a = min(1.0, 0.99 * alpha)
                ok = a > 1e-12
                for j in range(nx):
                    ok = ok and np.isfinite(sol[j])
                for r in range(m):
                    ok = ok and np.isfinite(dz[r])
                if not ok:  # rounding has won: keep the last iterate if it is close
                    return NEAR if near else STALLED, x, y, z, it
                for j in range(nx):
                    x[j] += a * sol[j]
                for r in range(me):
                    y[r] -= a * sol[nx + r]
                for r in range(m):
                    z[r] += a * dz[r]
                slacks(x, Gl, hl, soc, mu, s)
    return status, x, y, z, it

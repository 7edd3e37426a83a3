"""Newton polish of spatial (second-order cone) solutions to rounding.

An interior-point answer fixes which contacts are inside their cone, on its
surface (``c_i = mu_i f_n,i - ||f_t,i|| = 0``) or separated (``f_i = 0``),
and which linear rows are active. With those fixed, the KKT conditions are a
small system of smooth equations::

    grad phi(x) = M' l + sum_B v_i grad c_i(x)      (M: equality and active rows)
    M x = r,   c_i(x) = 0 (i in B)

solved by Newton's method from the interior-point point (compiled; the
matrix ``[[H + d I, -J'], [J, d I]]`` with a tiny ``d`` stays invertible when
``f_t`` is not unique or active rows repeat an equation; entropy's normal
forces take the step multiplicatively, Newton in ``log f_n``, so they stay
positive). The result is kept
only if it is certified: the multipliers of active rows and surfaces are
``>= 0`` (where the least-squares multipliers are not, nonnegative ones of
the same point are sought by Lawson-Hanson; failing that, the most negative
constraint is released and Newton runs again), a separated contact's
multiplier lies in the dual cone
(``mu ||eta_t|| <= eta_n``), every other constraint holds and the residual is
at rounding level; otherwise the caller keeps the interior-point answer.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..objectives import ENTROPY, code
from .program import ForceProgram
from .socp import CONVERGED, STALLED, _lu, _lu_solve, ipm, objective_derivatives, slacks

__all__ = [
    "solve_polished",
    "classify",
    "polish_active",
    "polish_spatial",
    "cone_columns",
    "INTERIOR",
    "SURFACE",
    "SEPARATED",
]

_REG = 1e-14  # relative regularization of the Newton matrix
_TOL = 1e-9  # relative tolerance of the certificate's signs
_ROUND = 1e-14  # relative KKT residual taken as rounding level
_RELEASES = 6  # constraints with negative multipliers released before giving up


@njit(cache=True, error_model="numpy")
def _ls(J, grad, passive, reg, out):
    """Least squares ``J_P' s = grad`` over the rows ``P`` of ``J`` marked
    passive (regularized normal equations); the others set to 0."""
    idx = np.flatnonzero(passive)
    m = idx.shape[0]
    G = np.empty((m, m))
    rhs = np.empty(m)
    for p in range(m):
        for q in range(m):
            v = 0.0
            for j in range(J.shape[1]):
                v += J[idx[p], j] * J[idx[q], j]
            G[p, q] = v
        G[p, p] += reg * reg
        v = 0.0
        for j in range(J.shape[1]):
            v += J[idx[p], j] * grad[j]
        rhs[p] = v
    out[:] = 0.0
    if m:
        piv = np.empty(m, np.int64)
        sol = np.empty(m)
        if not _lu(G, piv):
            return
        _lu_solve(G, piv, rhs, sol)
        for p in range(m):
            out[idx[p]] = sol[p]


@njit(cache=True, error_model="numpy")
def _signed_multipliers(J, grad, signed, reg):  # noqa: C901 - Lawson-Hanson's two nested loops
    """Multipliers with ``J' nu = grad`` in least squares and ``nu_k >= 0``
    where ``signed`` (Lawson-Hanson, the unsigned rows always free): a
    degenerate active set has many multiplier vectors, and the plain least
    squares one may have negative entries where a nonnegative one exists."""
    nc = J.shape[0]
    passive = signed == 0
    nu, s = np.zeros(nc), np.zeros(nc)
    _ls(J, grad, passive, reg, nu)
    for _ in range(3 * nc + 3):
        res = grad - J.T @ nu
        w = J @ res
        j, best = -1, 1e-15 * max(1.0, np.abs(grad).max())
        for k in range(nc):
            if signed[k] and not passive[k] and w[k] > best:
                j, best = k, w[k]
        if j < 0:
            break
        passive[j] = True
        for _ in range(nc + 1):
            _ls(J, grad, passive, reg, s)
            alpha, hit = 1.0, False
            for k in range(nc):
                if signed[k] and passive[k] and s[k] <= 0.0:
                    hit = True
                    d = nu[k] - s[k]
                    alpha = min(alpha, nu[k] / d if d > 0.0 else 0.0)
            if not hit:
                nu[:] = s
                break
            for k in range(nc):
                nu[k] += alpha * (s[k] - nu[k])
                if signed[k] and passive[k] and nu[k] <= 0.0:
                    passive[k] = False
                    nu[k] = 0.0
    return nu


@njit(cache=True, error_model="numpy")
def _kkt_newton(  # noqa: C901 - a compiled kernel: Newton on the KKT equations and its certificate
    kind, nq, f_ref, c, M, r, sign_rows, vert, vert_mu, bnd, bnd_mu, C, h, soc, soc_mu, x0, scale
):
    """Newton on ``M x = r`` and the surfaces ``bnd`` from ``x0``, then the
    certificate. Returns ``(certified, x, drop)``: ``drop`` names the row of
    ``M`` (or ``-2 - i`` for surface ``i``) with the most negative multiplier
    when that is what failed, else -1."""
    nx, na, nb = x0.shape[0], M.shape[0], bnd.shape[0]
    nc = na + nb
    nk = nx + nc
    x = x0.copy()
    nu = np.zeros(nc)
    grad, hd = np.zeros(nx), np.zeros(nx)
    J = np.zeros((nc, nx))
    F = np.empty(nk)
    K = np.empty((nk, nk))
    piv = np.empty(nk, np.int64)
    step = np.empty(nk)
    reg = _REG * max(scale, 1.0)
    done = False
    for it in range(25):
        if not objective_derivatives(kind, nq, f_ref, c, x, grad, hd):
            return False, x, -1
        J[:na] = M
        for i in range(nb):
            a, b1, b2 = bnd[i, 0], bnd[i, 1], bnd[i, 2]
            nt = np.sqrt(x[b1] * x[b1] + x[b2] * x[b2])
            if not nt > 1e-14 * scale:
                return False, x, -1
            J[na + i, :] = 0.0
            J[na + i, a], J[na + i, b1], J[na + i, b2] = bnd_mu[i], -x[b1] / nt, -x[b2] / nt
            F[nx + na + i] = bnd_mu[i] * x[a] - nt
        for k in range(na):
            v = -r[k]
            for j in range(nx):
                v += M[k, j] * x[j]
            F[nx + k] = v
        if it == 0:  # multipliers of the start: least squares J' nu = grad
            _ls(J, grad, np.ones(nc, np.bool_), reg, nu)
        for j in range(nx):
            v = grad[j]
            for k in range(nc):
                v -= J[k, j] * nu[k]
            F[j] = v
        # rounding level: stationarity relative to the multipliers' size, the equations to the data's
        big = max(scale, 1.0)
        for k in range(nc):
            big = max(big, abs(nu[k]))
        worst_g, worst_c = 0.0, 0.0
        for j in range(nx):
            worst_g = max(worst_g, abs(F[j]))
        for k in range(nx, nk):
            worst_c = max(worst_c, abs(F[k]))
        if worst_g <= _ROUND * big and worst_c <= _ROUND * max(scale, 1.0):
            done = True
            break
        K[:, :] = 0.0
        for j in range(nx):
            K[j, j] = hd[j] + reg
        for i in range(nb):  # the curved surfaces: v_i (I - u u') / |t|
            b1, b2 = bnd[i, 1], bnd[i, 2]
            nt = np.sqrt(x[b1] * x[b1] + x[b2] * x[b2])
            u1, u2 = x[b1] / nt, x[b2] / nt
            f = nu[na + i] / nt
            K[b1, b1] += f * (1 - u1 * u1)
            K[b2, b2] += f * (1 - u2 * u2)
            K[b1, b2] -= f * u1 * u2
            K[b2, b1] -= f * u1 * u2
        for k in range(nc):
            for j in range(nx):
                K[j, nx + k] = -J[k, j]
                K[nx + k, j] = J[k, j]
            K[nx + k, nx + k] = reg
        if not _lu(K, piv):
            return False, x, -1
        _lu_solve(K, piv, -F, step)
        for j in range(nx):
            if kind == ENTROPY and j < nq:  # Newton in log f: the same step, taken multiplicatively
                x[j] *= np.exp(min(max(step[j] / x[j], -30.0), 30.0))
            else:
                x[j] += step[j]
        for k in range(nc):
            nu[k] += step[nx + k]
    if not done:
        return False, x, -1
    tol = _TOL * max(scale, 1.0)
    signed = np.zeros(nc, np.int64)
    for k in sign_rows:
        signed[k] = 1
    signed[na:] = 1
    if nc and (nu * signed).min() < -tol:  # look for nonnegative multipliers of the same point
        alt = _signed_multipliers(J, grad, signed, reg)
        if np.abs(grad - J.T @ alt).max() <= 100 * _ROUND * max(big, np.abs(alt).max()):
            nu = alt
    drop, worst = -1, -tol  # the most negative multiplier of a tight row or surface
    for k in sign_rows:
        if nu[k] < worst:
            drop, worst = k, nu[k]
    for i in range(nb):
        if nu[na + i] < worst:
            drop, worst = -2 - i, nu[na + i]
    if drop != -1:
        return False, x, drop
    for i in range(nb):
        if x[bnd[i, 0]] < 0.0:
            return False, x, -1
    for i in range(vert.shape[0]):
        en, e1, e2 = nu[vert[i, 0]], nu[vert[i, 1]], nu[vert[i, 2]]
        if vert_mu[i] * np.sqrt(e1 * e1 + e2 * e2) > en + tol:
            return False, x, -1
    feas = -1e-12 * scale  # every other constraint holds
    ml = C.shape[0]
    sl = np.empty(ml + 3 * soc.shape[0])
    slacks(x, C, h, soc, soc_mu, sl)
    for k in range(ml):
        if sl[k] < feas:
            return False, x, -1
    for i in range(soc.shape[0]):
        o = ml + 3 * i
        if sl[o] - np.sqrt(sl[o + 1] * sl[o + 1] + sl[o + 2] * sl[o + 2]) < feas:
            return False, x, -1
    return True, x, -1


INTERIOR, SURFACE, SEPARATED = 0, 1, 2


@njit(cache=True, error_model="numpy")
def classify(x, z, C, h, soc, mu, separates):
    """The active set of an interior-point solution: a row is tight when its
    multiplier exceeds its slack; a cone is ``SEPARATED`` when its slack's
    larger eigenvalue is below its multiplier's smaller one, on its
    ``SURFACE`` when its smaller one is below the multiplier's larger."""
    ml, ns = C.shape[0], soc.shape[0]
    s = np.empty(ml + 3 * ns)
    slacks(x, C, h, soc, mu, s)
    tight = np.zeros(ml, np.int64)  # 0/1: numba cannot reliably return cached bool arrays
    for k in range(ml):
        tight[k] = 1 if z[k] > s[k] else 0
    state = np.zeros(ns, np.int64)
    for i in range(ns):
        o = ml + 3 * i
        r = np.sqrt(s[o + 1] * s[o + 1] + s[o + 2] * s[o + 2])
        s_lo, s_hi = s[o] - r, s[o] + r
        rz = np.sqrt(z[o + 1] * z[o + 1] + z[o + 2] * z[o + 2])
        z_lo, z_hi = z[o] - rz, z[o] + rz
        if separates and s_hi < z_lo:
            state[i] = SEPARATED
        elif s_lo < z_hi:
            state[i] = SURFACE
    return tight, state


@njit(cache=True, error_model="numpy")
def polish_active(kind, nq, f_ref, c, A, b, C, h, soc, mu, x, tight, state):
    """:func:`_kkt_newton` on the active set ``(tight, state)``: ``A x = b``,
    tight rows ``C_k x = h_k`` (signed), separated cones ``x = 0``, surfaces.
    A tight row or surface whose multiplier comes out negative is released
    and Newton runs again (degenerate sets repeat a constraint: another
    choice of multipliers may be nonnegative), up to ``_RELEASES`` times."""
    tight, state = tight.copy(), state.copy()
    for _ in range(_RELEASES + 1):
        ok, y, drop, rows, surf = _newton_on(kind, nq, f_ref, c, A, b, C, h, soc, mu, x, tight, state)
        if ok or drop == -1:
            return ok, y
        if drop >= 0:
            tight[rows[drop]] = 0
        else:
            state[surf[-2 - drop]] = INTERIOR
    return False, x


@njit(cache=True, error_model="numpy")
def _newton_on(kind, nq, f_ref, c, A, b, C, h, soc, mu, x, tight, state):
    """Build and solve one active set; also returns which ``C`` row each
    matrix row is (``rows``, -1 for others) and which cone each surface is."""
    nx, me = x.shape[0], A.shape[0]
    scale = max(np.abs(x).max(), np.abs(b).max() if me else 0.0, 1e-300)
    nt, nv, nb = tight.sum(), (state == SEPARATED).sum(), (state == SURFACE).sum()
    M = np.zeros((me + nt + 3 * nv, nx))
    r = np.zeros(me + nt + 3 * nv)
    rows = np.full(me + nt + 3 * nv, -1, np.int64)
    M[:me] = A
    r[:me] = b
    sign = np.empty(nt, np.int64)
    o = me
    for k in range(C.shape[0]):
        if tight[k]:
            M[o] = C[k]
            r[o] = h[k]
            rows[o] = k
            sign[o - me] = o
            o += 1
    vert = np.empty((nv, 3), np.int64)
    vert_mu, bnd, bnd_mu = np.empty(nv), np.empty((nb, 3), np.int64), np.empty(nb)
    surf = np.empty(nb, np.int64)
    free, free_mu = np.empty((soc.shape[0] - nv - nb, 3), np.int64), np.empty(soc.shape[0] - nv - nb)
    iv = ib = jf = 0
    for i in range(soc.shape[0]):
        if state[i] == SEPARATED:
            for q in range(3):
                M[o + q, soc[i, q]] = 1.0
                vert[iv, q] = o + q
            vert_mu[iv] = mu[i]
            o += 3
            iv += 1
        elif state[i] == SURFACE:
            bnd[ib] = soc[i]
            bnd_mu[ib] = mu[i]
            surf[ib] = i
            ib += 1
        else:
            free[jf] = soc[i]
            free_mu[jf] = mu[i]
            jf += 1
    ok, y, drop = _kkt_newton(
        kind, nq, f_ref, c, M, r, sign, vert, vert_mu, bnd, bnd_mu, C, h, free, free_mu, x, scale
    )
    return ok, y, drop, rows, surf


@njit(cache=True, error_model="numpy")
def solve_polished(kind, nq, f_ref, c, A, b, C, h, soc, mu, x0, separates, tol, max_iter):
    """:func:`graspgym.forces.socp.ipm`, then :func:`polish_active` on its active set.

    Returns ``(done, certified, x, z, tight, state)``: ``x`` polished when
    ``certified``, else the interior-point answer (``done`` when it converged)."""
    st, x, y, z, it = ipm(kind, nq, f_ref, c, A, b, C, h, soc, mu, x0, tol, max_iter)
    tight, state = classify(x, z, C, h, soc, mu, separates)
    if st == STALLED and kind != ENTROPY:
        return False, False, x, z, tight, state
    # entropy stalls where a force vanishes (Hessian 1/f_n): the polish may still certify
    ok, xp = polish_active(kind, nq, f_ref, c, A, b, C, h, soc, mu, x, tight, state)
    # an early stop counts only when certified
    return ok or st == CONVERGED, ok, xp if ok else x, z, tight, state


@njit(cache=True, error_model="numpy")
def rank(A, tol):
    """Numerical rank by Gaussian elimination with complete pivoting
    (pivots below ``tol`` times the largest entry count as zero)."""
    M = A.copy()
    m, n = M.shape
    big = np.abs(M).max() if m and n else 0.0
    r = 0
    for r in range(min(m, n)):
        p, q, best = r, r, 0.0
        for i in range(r, m):
            for j in range(r, n):
                if abs(M[i, j]) > best:
                    p, q, best = i, j, abs(M[i, j])
        if best <= tol * big:
            return r
        for j in range(n):
            M[r, j], M[p, j] = M[p, j], M[r, j]
        for i in range(m):
            M[i, r], M[i, q] = M[i, q], M[i, r]
        for i in range(r + 1, m):
            f = M[i, r] / M[r, r]
            for j in range(r, n):
                M[i, j] -= f * M[r, j]
    return min(m, n)


def cone_columns(program: ForceProgram) -> tuple[np.ndarray, np.ndarray]:
    """``(soc, mu)``: the columns ``(f_n, f_t1, f_t2)`` and friction of every second-order cone."""
    *_, soc, mu = program.check_arrays
    return (soc.reshape(-1, 3), mu) if program.k == 2 else (np.zeros((0, 3), np.int64), mu)


def polish_spatial(
    program: ForceProgram, x: np.ndarray, b: np.ndarray, objective: str, f_ref: float = 1.0
) -> np.ndarray | None:
    """Polish another solver's answer ``x`` of ``objective`` (``norm`` or
    ``entropy``) on the active set read off its slacks (below ``1e-6`` of
    the data's scale is tight); ``None`` if not certified."""
    pr = program
    n = pr.n
    soc, mu = cone_columns(pr)
    act = 1e-6 * max(float(np.abs(x).max(initial=0.0)), float(np.abs(b).max(initial=0.0)), 1e-300)
    tight = (pr.C @ x <= act).astype(np.int64)
    state = np.zeros(len(soc), np.int64)
    for j, (a, b1, b2) in enumerate(soc):
        if x[a] <= act and objective != "entropy":  # entropy never separates a contact
            state[j] = SEPARATED
        elif mu[j] * x[a] - np.hypot(x[b1], x[b2]) <= act * (1 + mu[j]):
            state[j] = SURFACE
    kind = code(objective)
    zero = np.zeros(len(pr.C))
    ok, y = polish_active(
        kind, n, float(f_ref), np.zeros(pr.nx), pr.E, b, pr.C, zero, soc, mu, x, tight, state
    )
    return y if ok else None

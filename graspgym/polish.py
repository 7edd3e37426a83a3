"""Newton polish of spatial (second-order cone) solutions to rounding.

An interior-point answer fixes which contacts are inside their cone, on its
surface (``c_i = mu_i f_n,i - ||f_t,i|| = 0``) or separated (``f_i = 0``),
and which linear rows are active. With those fixed, the KKT conditions are a
small system of smooth equations::

    grad phi(x) = M' l + sum_B v_i grad c_i(x)      (M: equality and active rows)
    M x = r,   c_i(x) = 0 (i in B)

solved by Newton's method from the interior-point point (compiled; the
matrix ``[[H + d I, -J'], [J, d I]]`` with a tiny ``d`` stays invertible when
``f_t`` is not unique or active rows repeat an equation). The result is kept
only if it is certified: the multipliers of active rows and surfaces are
``>= 0``, a separated contact's multiplier lies in the dual cone
(``mu ||eta_t|| <= eta_n``), every other constraint holds and the residual is
at rounding level; otherwise the caller keeps the interior-point answer.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .program import ForceProgram
from .socp import _lu, _lu_solve

__all__ = ["polish", "polish_spatial", "cone_columns", "ActiveSet"]

_REG = 1e-14  # relative regularization of the Newton matrix
_TOL = 1e-9  # relative tolerance of the certificate's signs


@njit(cache=True, error_model="numpy")
def _kkt_newton(kind, nq, f_ref, c, M, r, sign_rows, vert, vert_mu, bnd, bnd_mu, C, soc, soc_mu, x0, scale):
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
        for j in range(nx):
            grad[j], hd[j] = c[j], 0.0
        for j in range(nq):
            if kind == 0:
                grad[j] += x[j]
                hd[j] = 1.0
            else:
                if not x[j] > 0.0:
                    return False, x
                grad[j] += np.log(x[j] / f_ref) / f_ref
                hd[j] = 1.0 / (x[j] * f_ref)
        J[:na] = M
        for i in range(nb):
            a, b1, b2 = bnd[i, 0], bnd[i, 1], bnd[i, 2]
            nt = np.sqrt(x[b1] * x[b1] + x[b2] * x[b2])
            if not nt > 1e-14 * scale:
                return False, x
            J[na + i, :] = 0.0
            J[na + i, a], J[na + i, b1], J[na + i, b2] = bnd_mu[i], -x[b1] / nt, -x[b2] / nt
            F[nx + na + i] = bnd_mu[i] * x[a] - nt
        for k in range(na):
            v = -r[k]
            for j in range(nx):
                v += M[k, j] * x[j]
            F[nx + k] = v
        if it == 0:  # multipliers: least squares J' nu = grad (regularized normal equations)
            G = np.empty((nc, nc))
            for p in range(nc):
                for q in range(nc):
                    v = 0.0
                    for j in range(nx):
                        v += J[p, j] * J[q, j]
                    G[p, q] = v
                G[p, p] += reg * reg
            rhs = J @ grad
            if nc and _lu(G, piv[:nc]):
                _lu_solve(G, piv[:nc], rhs, nu)
        for j in range(nx):
            v = grad[j]
            for k in range(nc):
                v -= J[k, j] * nu[k]
            F[j] = v
        worst = 0.0
        for k in range(nk):
            worst = max(worst, abs(F[k]))
        if worst <= 4e-16 * max(scale, 1.0) * (nx + 1):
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
            return False, x
        _lu_solve(K, piv, -F, step)
        for j in range(nx):
            x[j] += step[j]
        for k in range(nc):
            nu[k] += step[nx + k]
    if not done:
        return False, x
    tol = _TOL * max(scale, 1.0)
    for k in sign_rows:
        if nu[k] < -tol:
            return False, x
    for i in range(nb):
        if nu[na + i] < -tol or x[bnd[i, 0]] < 0.0:
            return False, x
    for i in range(vert.shape[0]):
        en, e1, e2 = nu[vert[i, 0]], nu[vert[i, 1]], nu[vert[i, 2]]
        if vert_mu[i] * np.sqrt(e1 * e1 + e2 * e2) > en + tol:
            return False, x
    feas = -1e-12 * scale
    for k in range(C.shape[0]):
        v = 0.0
        for j in range(nx):
            v += C[k, j] * x[j]
        if v < feas:
            return False, x
    for i in range(soc.shape[0]):
        a, b1, b2 = soc[i, 0], soc[i, 1], soc[i, 2]
        if soc_mu[i] * x[a] - np.sqrt(x[b1] * x[b1] + x[b2] * x[b2]) < feas:
            return False, x
    return True, x


class ActiveSet:
    """Which constraints a solution holds with equality: linear rows of ``C``
    (``rows``), extra rows ``extra`` (``A x = r``, each with a sign flag: an
    inequality held tight needs a nonnegative multiplier), separated contacts
    ``vertex`` and contacts on their cone's surface ``boundary``."""

    def __init__(self, rows=(), vertex=(), boundary=(), extra=None):
        self.rows = list(rows)
        self.vertex = list(vertex)
        self.boundary = list(boundary)
        self.extra = extra  # (A, r, signed) or None

    @classmethod
    def from_slacks(cls, program: ForceProgram, x: np.ndarray, objective: str, active: float) -> ActiveSet:
        """Read the active set off a point: slack below ``active`` means tight."""
        pr = program
        n, k = pr.n, pr.k
        rows = np.flatnonzero(pr.C @ x <= active).tolist()
        vertex, boundary = [], []
        for i in pr.soc:
            t = x[n + i * k : n + (i + 1) * k]
            mu = pr.grasp.contacts[i].mu
            if x[i] <= active and objective != "entropy":  # entropy never separates a contact
                vertex.append(i)
            elif mu * x[i] - np.linalg.norm(t) <= active * (1 + mu):
                boundary.append(i)
        return cls(rows, vertex, boundary)


def polish(
    E, b, C, soc, soc_mu, x, active: ActiveSet, *, kind=0, nq=0, f_ref=1.0, c=None
) -> np.ndarray | None:
    """Polish ``x`` for ``phi + c'x`` (``kind`` and ``nq`` as in
    :func:`graspgym.socp.ipm`) subject to ``E x = b``, ``C x >= 0`` and the
    cones ``soc`` (rows ``(a, b, c)`` of columns, coefficients ``soc_mu``),
    on ``active`` (contacts named by their normal column ``a``); ``None``
    if not certified."""
    nx = len(x)
    scale = max(float(np.abs(x).max(initial=0.0)), float(np.abs(b).max(initial=0.0)), 1e-300)
    blocks, rhs = [E, C[active.rows]], [b, np.zeros(len(active.rows))]
    sign = list(range(len(E), len(E) + len(active.rows)))
    if active.extra is not None:
        A, r, signed = active.extra
        o = sum(len(bl) for bl in blocks)
        sign += [o + j for j in np.flatnonzero(signed)]
        blocks.append(A)
        rhs.append(r)
    o = sum(len(bl) for bl in blocks)
    by_normal = {int(row[0]): (row, m) for row, m in zip(soc, soc_mu)}
    vert = np.zeros((len(active.vertex), 3), np.int64)
    for s, i in enumerate(active.vertex):
        V = np.zeros((3, nx))
        V[np.arange(3), by_normal[i][0]] = 1.0
        blocks.append(V)
        rhs.append(np.zeros(3))
        vert[s] = o + 3 * s + np.arange(3)
    pick = lambda idx: (  # noqa: E731
        np.array([by_normal[i][0] for i in idx], np.int64).reshape(-1, 3),
        np.array([by_normal[i][1] for i in idx], float),
    )
    inactive = [i for i in by_normal if i not in active.vertex and i not in active.boundary]
    ok, y = _kkt_newton(
        kind,
        nq,
        float(f_ref),
        np.zeros(nx) if c is None else np.asarray(c, float),
        np.vstack(blocks),
        np.concatenate(rhs),
        np.array(sign, np.int64),
        vert,
        pick(active.vertex)[1],
        *pick(active.boundary),
        np.ascontiguousarray(C),
        *pick(inactive),
        np.asarray(x, float),
        scale,
    )
    return y if ok else None


def cone_columns(program: ForceProgram) -> tuple[np.ndarray, np.ndarray]:
    """``(soc, mu)``: the columns ``(f_n, f_t1, f_t2)`` and friction of every second-order cone."""
    pr = program
    n, k = pr.n, pr.k
    soc = np.array([[i, n + i * k, n + i * k + 1] for i in pr.soc], np.int64).reshape(-1, 3)
    return soc, np.array([pr.grasp.contacts[i].mu for i in pr.soc], float)


def polish_spatial(
    program: ForceProgram,
    x: np.ndarray,
    b: np.ndarray,
    objective: str,
    f_ref: float = 1.0,
    active: ActiveSet | None = None,
) -> np.ndarray | None:
    """The polished solution of ``objective`` (``norm`` or ``entropy``) on
    ``active`` (read off ``x`` when not given), or ``None`` if not certified."""
    pr = program
    if active is None:
        scale = max(float(np.abs(x).max(initial=0.0)), float(np.abs(b).max(initial=0.0)), 1e-300)
        active = ActiveSet.from_slacks(pr, x, objective, 1e-6 * scale)
    soc, mu = cone_columns(pr)
    kind = 0 if objective == "norm" else 1
    return polish(pr.E, b, pr.C, soc, mu, x, active, kind=kind, nq=pr.n, f_ref=f_ref)

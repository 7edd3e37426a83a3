"""Newton polish of spatial (second-order cone) solutions to rounding.

Clarabel's interior-point answer fixes which contacts are inside their cone,
on its surface (``c_i = mu_i f_n,i - ||f_t,i|| = 0``) or separated
(``f_i = 0``), and which linear rows are active. With those fixed, the KKT
conditions are a small system of smooth equations::

    grad J(x) = E' l + A' a + sum_B v_i grad c_i(x)
    E x = b,   A x = r,   c_i(x) = 0 (i in B)

solved by Newton's method from the interior-point point (least-squares steps,
since ``f_t`` may be free). The result is kept only if it is certified: the
multipliers ``a, v >= 0``, a separated contact's multiplier lies in the dual
cone (``mu ||eta_t|| <= eta_n``), inactive contacts stay inside their cones
and the residual is at rounding level; otherwise the caller keeps the
interior-point answer.
"""

from __future__ import annotations

import numpy as np

from .program import ForceProgram

__all__ = ["polish_spatial"]

_ACTIVE = 1e-6  # relative slack below which a constraint is taken as active
_TOL = 1e-9  # relative tolerance of the certificate


def polish_spatial(
    program: ForceProgram,
    x: np.ndarray,
    b: np.ndarray,
    objective: str,
    f_ref: float = 1.0,
    level: float | None = None,
) -> np.ndarray | None:
    """The polished solution of ``objective`` (``norm`` or ``entropy``; ``norm``
    with ``level``: the minimax tie-break), or ``None`` if not certified."""
    pr = program
    n, k, nx = pr.n, pr.k, pr.nx
    scale = max(float(np.abs(x).max(initial=0.0)), float(np.abs(b).max(initial=0.0)), 1e-300)
    act = _ACTIVE * scale
    rows, rhs = [], []  # active linear rows A x = r
    for j in np.flatnonzero(pr.C @ x <= act):
        rows.append(pr.C[j])
        rhs.append(0.0)
    n_c = len(rows)
    if level is not None:
        for i in np.flatnonzero(level - x[:n] <= act):
            row = np.zeros(nx)
            row[i] = 1.0
            rows.append(row)
            rhs.append(level)
    n_level = len(rows) - n_c
    vertex, boundary = [], []
    for i in pr.soc:
        t = x[n + i * k : n + (i + 1) * k]
        mu = pr.grasp.contacts[i].mu
        if x[i] <= act and objective != "entropy":  # entropy never separates a contact
            vertex.append(i)
            for col in (i, *(n + i * k + np.arange(k))):
                row = np.zeros(nx)
                row[col] = 1.0
                rows.append(row)
                rhs.append(0.0)
        elif mu * x[i] - np.linalg.norm(t) <= act * (1 + mu):
            boundary.append(i)
    A = np.array(rows).reshape(-1, nx)
    r = np.array(rhs)
    me, na, nb = pr.E.shape[0], len(A), len(boundary)
    y = x.copy()
    mult = np.zeros(me + na + nb)
    for it in range(30):
        fn = y[:n]
        if objective == "entropy":
            if fn.min() <= 0:
                return None
            g_n, h_n = np.log(fn / f_ref) / f_ref, 1.0 / (fn * f_ref)
        else:
            g_n, h_n = fn, np.ones(n)
        grad = np.zeros(nx)
        grad[:n] = g_n
        H = np.zeros((nx, nx))
        H[np.arange(n), np.arange(n)] = h_n
        Jc = np.zeros((nb, nx))
        c = np.zeros(nb)
        for s, i in enumerate(boundary):
            cols = n + i * k + np.arange(k)
            t = y[cols]
            norm_t = np.linalg.norm(t)
            if norm_t <= 1e-14 * scale:
                return None
            mu = pr.grasp.contacts[i].mu
            u = t / norm_t
            Jc[s, i], Jc[s, cols] = mu, -u
            c[s] = mu * y[i] - norm_t
            if it:  # Hessian of the Lagrangian: -v grad^2 c = v (I - u u') / |t|
                H[np.ix_(cols, cols)] += mult[me + na + s] * (np.eye(k) - np.outer(u, u)) / norm_t
        M = np.vstack([pr.E, A, Jc])
        if it == 0:  # multipliers of the interior-point point on the active set
            mult = np.linalg.lstsq(M.T, grad, rcond=None)[0]
            continue
        F = np.concatenate([grad - M.T @ mult, pr.E @ y - b, A @ y - r, c])
        if np.abs(F).max() <= 1e-14 * max(scale, 1.0):
            break
        K = np.block([[H, -M.T], [M, np.zeros((len(M), len(M)))]])
        step = np.linalg.lstsq(K, -F, rcond=None)[0]
        y = y + step[:nx]
        mult = mult + step[nx:]
    else:
        return None
    tol = _TOL * max(scale, 1.0)
    lin, lev, vert = (
        mult[me : me + n_c],
        mult[me + n_c : me + n_c + n_level],
        mult[me + n_c + n_level : me + na],
    )
    if lin.size and lin.min() < -tol or lev.size and lev.min() < -tol:
        return None
    if nb and mult[me + na :].min() < -tol:
        return None
    for s, i in enumerate(vertex):
        eta_n, eta_t = vert[3 * s], vert[3 * s + 1 : 3 * s + 3]
        if pr.grasp.contacts[i].mu * np.linalg.norm(eta_t) > eta_n + tol:
            return None
    inactive = [i for i in pr.soc if i not in vertex and i not in boundary]
    for i in inactive:
        if pr.grasp.contacts[i].mu * y[i] - np.linalg.norm(y[n + i * k : n + (i + 1) * k]) < -1e-12 * scale:
            return None
    if (pr.C @ y).min(initial=0.0) < -1e-12 * scale:
        return None
    return y

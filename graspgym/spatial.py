"""Exact spatial force programs: the compiled interior point, then the polish.

Each criterion is one call of :func:`graspgym.socp.ipm` on the normalized
program (``b / max|b|``; for entropy ``f_ref`` scales with it), read for its
active set by complementary eigenvalues, and polished by Newton's method on
that set (:mod:`graspgym.polish`) to rounding, with a certificate.

Minimax is lexicographic: first ``t* = min max_i f_n,i``, then the least
``||f_n||`` on the optimal face. The face is taken from the LP's multipliers:
a cone whose multiplier ``z_i`` is nonzero can only hold forces orthogonal
to it, which is the ray ``f_t,i = mu_i f_n,i d_i`` with ``d_i = -z_t / |z_t|``
(``z_i`` on its surface) or ``f_i = 0`` (``z_i`` inside). With those curved
constraints replaced by their exact linear face, the tie-break
``min 1/2 ||f_n||^2, f_n <= t* + margin`` moves by ``O(margin)``, where the
plain relaxation ``f_n <= t* + margin`` would move it by ``O(sqrt(margin))``.

A program the interior point does not finish (infeasible ones among them)
goes back to the caller, which asks Clarabel.
"""

from __future__ import annotations

import numpy as np

from .polish import ActiveSet, cone_columns, polish, polish_spatial
from .program import ForceProgram
from .socp import CONVERGED, ipm

__all__ = ["SpatialPath"]

_TOL = 1e-10  # interior-point tolerance (normalized program); the polish takes it to rounding
_MAX_ITER = 60
_MARGIN = 1e-8  # minimax level slack of the tie-break (normalized) over an interior-point t*
_MARGIN_EXACT = 1e-12  # ... over a polished t*


def _eigs(v0, v1, v2):
    r = np.hypot(v1, v2)
    return v0 - r, v0 + r


class SpatialPath:
    """The compiled path of one spatial program and criterion."""

    def __init__(self, program: ForceProgram, objective: str, f_ref: float = 1.0):
        pr = self.program = program
        self.objective, self.f_ref = objective, f_ref
        n = pr.n
        self._soc, self._mu = cone_columns(pr)
        self._C = np.ascontiguousarray(pr.C)
        self._zc = np.zeros(len(pr.C))
        if objective == "minimax":  # variables (x, t); rows t - f_n,i >= 0 after C
            nx = pr.nx
            lev = np.zeros((n, nx + 1))
            lev[:, :n] = -np.eye(n)
            lev[:, nx] = 1.0
            self._C1 = np.vstack([np.hstack([pr.C, np.zeros((len(pr.C), 1))]), lev])
            self._E1 = np.hstack([pr.E, np.zeros((len(pr.E), 1))])
            self._c1 = np.zeros(nx + 1)
            self._c1[nx] = 1.0

    def _start(self, fn: float, extra: int = 0) -> np.ndarray:
        x0 = np.zeros(self.program.nx + extra)
        x0[: self.program.n] = fn
        return x0

    def solve(self, b: np.ndarray) -> tuple[np.ndarray | None, str]:
        """``(x, method)``: ``method`` is ``polished`` or ``interior-point``;
        ``x`` is ``None`` when this path did not finish."""
        pr = self.program
        scale = float(np.abs(b).max())
        if scale == 0.0 and self.objective != "entropy":
            return np.zeros(pr.nx), "polished"  # no load: no force
        scale = scale if scale > 0 else 1.0
        bn = b / scale
        if self.objective == "minimax":
            return self._minimax(bn, scale)
        kind = 0 if self.objective == "norm" else 1
        f_ref = self.f_ref / scale
        st, x, _, z, _ = ipm(
            kind, pr.n, f_ref, np.zeros(pr.nx), pr.E, bn, self._C, self._zc, self._soc, self._mu,
            self._start(1.0), _TOL, _MAX_ITER,
        )  # fmt: skip
        if st != CONVERGED:
            return None, "interior-point"
        active = self._active(x, z, self._C, self._zc, self._soc, self._mu)
        y = polish_spatial(pr, x * scale, b, self.objective, self.f_ref, active)
        if y is not None:
            return y, "polished"
        return x * scale, "interior-point"

    def _active(self, x, z, C, h, soc, mu) -> ActiveSet:
        """The active set of an interior-point solution: a row is tight when
        its multiplier exceeds its slack; a cone is separated when its
        slack's larger eigenvalue is below the multiplier's smaller one, on
        its surface when its smaller one is below the multiplier's larger."""
        ml = len(C)
        rows = np.flatnonzero(z[:ml] > C @ x - h).tolist()
        vertex, boundary = [], []
        for j, (a, b1, b2) in enumerate(soc):
            s_lo, s_hi = _eigs(mu[j] * x[a], x[b1], x[b2])
            z_lo, z_hi = _eigs(*z[ml + 3 * j : ml + 3 * j + 3])
            if s_hi < z_lo and self.objective != "entropy":
                vertex.append(int(a))
            elif s_lo < z_hi:
                boundary.append(int(a))
        return ActiveSet(rows, vertex, boundary)

    def _minimax(self, bn: np.ndarray, scale: float):
        pr = self.program
        n, nx, nC = pr.n, pr.nx, len(pr.C)
        m1 = len(self._C1)
        st, x1, _, z1, _ = ipm(
            0, 0, 1.0, self._c1, self._E1, bn, self._C1, np.zeros(m1), self._soc, self._mu,
            self._start(1.0, 1) + np.eye(nx + 1)[nx] * 2.0, _TOL, _MAX_ITER,
        )  # fmt: skip
        if st != CONVERGED:
            return None, "interior-point"
        stage1 = self._active(x1, z1, self._C1, np.zeros(m1), self._soc, self._mu)
        exact = polish(self._E1, bn, self._C1, self._soc, self._mu, x1, stage1, c=self._c1)
        method = "polished" if exact is not None else "interior-point"
        if exact is not None:
            x1 = exact
        # the optimal face of the cones with a nonzero multiplier, as equations
        face, F, nonneg = [], [], []
        for j, (a, b1, b2) in enumerate(self._soc):
            i = int(a)
            if i in stage1.vertex:
                rows = np.zeros((3, nx))
                rows[np.arange(3), [a, b1, b2]] = 1.0
            elif i in stage1.boundary:
                if exact is not None:  # the ray through the exact point
                    d = x1[[b1, b2]] / np.hypot(x1[b1], x1[b2])
                else:  # the ray orthogonal to the multiplier
                    zj = z1[m1 + 3 * j + 1 : m1 + 3 * j + 3]
                    d = -zj / np.hypot(*zj)
                rows = np.zeros((2, nx))
                rows[0, b1], rows[1, b2] = 1.0, 1.0
                rows[:, a] = -self._mu[j] * d
                nonneg.append(np.eye(nx)[a])
            else:
                continue
            face.append(i)
            F.append(rows)
        # forces whose level row has a nonzero multiplier sit at t* on the face
        at_level = [r - nC for r in stage1.rows if r >= nC]
        F.append(np.eye(n, nx)[at_level])
        F = np.vstack(F)
        A2 = np.vstack([pr.E, F])
        if np.linalg.matrix_rank(A2) == nx:  # the face is one point: stage 1 found it
            return x1[:nx] * scale, method
        t_star = x1[nx]
        level = t_star + (_MARGIN_EXACT if exact is not None else _MARGIN)
        C2 = np.vstack([pr.C, *nonneg, -np.eye(n, nx)])
        h2 = np.concatenate([np.zeros(len(C2) - n), np.full(n, -level)])
        keep = np.array([i not in face for i in pr.soc], bool)
        soc2, mu2 = self._soc[keep], self._mu[keep]
        r_face = np.zeros(len(F))
        r_face[len(F) - len(at_level) :] = t_star
        b2 = np.concatenate([bn, r_face])
        st, x2, _, z2, _ = ipm(
            0, n, 1.0, np.zeros(nx), A2, b2, C2, h2, soc2, mu2, self._start(0.5 * level), _TOL, _MAX_ITER
        )
        if st != CONVERGED:
            return x1[:nx] * scale, "interior-point"
        # polish the tie-break: its face and tight level rows become extra equations
        stage2 = self._active(x2, z2, C2, h2, soc2, mu2)
        tight = np.zeros(len(C2), bool)
        tight[stage2.rows] = True
        tight[:nC] = False
        stage2.rows = [r for r in stage2.rows if r < nC]
        stage2.extra = (
            np.vstack([F, C2[tight]]),
            np.concatenate([r_face, h2[tight]]),
            np.arange(len(F) + tight.sum()) >= len(F),
        )
        y = polish(pr.E, bn, pr.C, self._soc, self._mu, x2, stage2, kind=0, nq=n)
        if y is not None:
            return y * scale, method
        return x2 * scale, "interior-point"

"""The force-optimization program of a grasp, in one variable layout.

Variables ``x = (f_n, f_t, m)``: the ``n`` normal components, the tangential
ones contact by contact (one each in the plane, two in space), then the
torsional moments of the soft fingers. Constraints::

    E x = b,   b = (-w, 0)          equilibrium G f + G_m m = -w, and f_t,i = 0 where mu_i = 0
    torsion_i f_n,i -+ m_i >= 0     soft fingers (linear, exact)
    C x >= 0                        planar cones  mu_i f_n,i -+ f_t,i >= 0 (mu_i > 0),
                                    and f_n,i >= 0 where mu_i = 0
    ||f_t,i|| <= mu_i f_n,i         spatial cones (second-order, exact), or with
                                    ``cone_edges = k`` the inscribed pyramid
                                    d_j . f_t,i <= mu_i cos(pi / k) f_n,i, d_j at
                                    angles 2 pi j / k (an approximation: it
                                    admits at least cos(pi / k) of the cone)
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .. import checks
from ..grasp import Grasp, wrench_dim

__all__ = ["ForceProgram", "rank_deficient"]


def _planar_cones(mu: np.ndarray) -> np.ndarray:
    """``C`` of planar point contacts at friction ``mu_i > 0``: rows
    ``mu_i f_n,i - f_t,i`` and ``mu_i f_n,i + f_t,i``, contact by contact."""
    n, i = len(mu), np.arange(len(mu))
    C = np.zeros((2 * n, 2 * n))
    C[2 * i, i] = C[2 * i + 1, i] = mu
    C[2 * i, n + i], C[2 * i + 1, n + i] = -1.0, 1.0
    return C


def _rows(grasp: Grasp, G_n, G_t, cone_edges: int | None) -> tuple[list, list, list]:
    """The equations (blocks), the linear rows and the second-order-cone
    contacts of any grasp (module docstring)."""
    n, k = grasp.n, grasp.n_tangent
    soft = grasp.soft
    nx = n + n * k + len(soft)
    eq = [np.hstack([G_n, G_t, grasp.torsion_matrix()])]
    rows, soc = [], []
    for s, i in enumerate(soft):
        for sign in (-1.0, 1.0):
            row = np.zeros(nx)
            row[i] = grasp.contacts[i].torsion
            row[n + n * k + s] = sign
            rows.append(row)
    for i, c in enumerate(grasp.contacts):
        tcols = n + i * k + np.arange(k)
        if c.mu == 0.0:
            fixed = np.zeros((k, nx))
            fixed[np.arange(k), tcols] = 1.0
            eq.append(fixed)
            row = np.zeros(nx)
            row[i] = 1.0
            rows.append(row)
        elif k == 1:
            for sign in (-1.0, 1.0):
                row = np.zeros(nx)
                row[i] = c.mu
                row[tcols[0]] = sign
                rows.append(row)
        elif cone_edges is not None:
            shrink = c.mu * np.cos(np.pi / cone_edges)
            for a in 2 * np.pi * np.arange(int(cone_edges)) / cone_edges:
                row = np.zeros(nx)
                row[i] = shrink
                row[tcols] = -np.array([np.cos(a), np.sin(a)])
                rows.append(row)
        else:
            soc.append(i)
    return eq, rows, soc


@dataclass(frozen=True, eq=False)
class ForceProgram:
    grasp: Grasp
    E: np.ndarray
    C: np.ndarray
    soc: tuple[int, ...]  # spatial contacts with a second-order cone
    G_n: np.ndarray
    G_t: np.ndarray

    @classmethod
    def of(cls, grasp: Grasp, cone_edges: int | None = None) -> ForceProgram:
        if cone_edges is not None:
            if grasp.dim == 2:
                raise ValueError(
                    f"cone_edges applies to spatial grasps (planar cones are exact), got {cone_edges!r}"
                )
            cone_edges = checks.whole("cone_edges", cone_edges, 3)
        G_n, G_t = grasp.normal_tangent_matrices()
        mu = grasp.mu
        if grasp.n_tangent == 1 and np.all(mu > 0):  # planar point contacts with friction: the rows at once
            return cls(grasp, np.ascontiguousarray(np.hstack([G_n, G_t])), _planar_cones(mu), (), G_n, G_t)
        eq, rows, soc = _rows(grasp, G_n, G_t, cone_edges)
        nx = eq[0].shape[1]
        C = np.array(rows) if rows else np.zeros((0, nx))
        return cls(grasp, np.vstack(eq), C, tuple(soc), G_n, G_t)

    @cached_property
    def n(self) -> int:
        return self.grasp.n

    @cached_property
    def k(self) -> int:
        return self.grasp.n_tangent

    @cached_property
    def n_soft(self) -> int:
        return self.nx - self.n - self.n * self.k

    @cached_property
    def nx(self) -> int:
        return self.E.shape[1]

    @cached_property
    def m(self) -> int:
        """Wrench dimension (3 planar, 6 spatial)."""
        return wrench_dim(self.grasp.dim)

    @property
    def linear(self) -> bool:
        """True when every cone is polyhedral (planar grasps)."""
        return not self.soc

    @cached_property
    def length(self) -> float:
        """The grasp's size ``L = max_i |p_i - c|_inf`` (1 when every contact is at the centre)."""
        arms = np.array([c.position for c in self.grasp.contacts]) - self.grasp.center
        size = float(np.abs(arms).max())
        return size if size > 0 else 1.0

    def units(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:attr:`scalings` (read-only arrays, computed once)."""
        return self.scalings

    @cached_property
    def scalings(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Diagonal scalings that make the program dimensionless at length ``L``:
        rows of ``E`` (1 for force rows, ``1/L`` for moment rows), rows of ``C``
        (``1/L`` for the torsion rows of soft fingers) and columns (``L`` for
        the torsional moments). ``diag(r_E) E diag(d)`` and ``diag(r_C) C diag(d)``
        then have entries of order one for any length unit."""
        L = self.length
        m = self.m
        r_E = np.ones(self.E.shape[0])
        r_E[self.grasp.dim : m] = 1.0 / L
        d = np.ones(self.nx)
        d[self.n + self.n * self.k :] = L
        r_C = np.ones(self.C.shape[0])
        r_C[: 2 * self.n_soft] = 1.0 / L  # the torsion rows come first (see ForceProgram.of)
        for a in (r_E, r_C, d):
            a.setflags(write=False)
        return r_E, r_C, d

    @cached_property
    def check_arrays(self) -> tuple:
        """``(A, S, me, nf, soc, mu)`` of the answer check
        (:func:`graspgym.forces.kernels.finish_checked`): ``A = [E; C]``, the
        row sums ``S`` of ``|A|`` over the ``nf`` force columns and over the
        moment columns, and the second-order cones as columns ``(f_n, f_t...)``
        with their friction ``mu``."""
        nf = self.n + self.n * self.k
        A = np.ascontiguousarray(np.vstack([self.E, self.C]))
        S = np.ascontiguousarray(np.column_stack([np.abs(A[:, :nf]).sum(1), np.abs(A[:, nf:]).sum(1)]))
        n, k = self.n, self.k
        soc = np.array([[i, *(n + i * k + np.arange(k))] for i in self.soc], np.int64).reshape(-1, 1 + k)
        mu = np.array([self.grasp.contacts[i].mu for i in self.soc], float)
        return A, S, self.E.shape[0], nf, soc, mu

    def rhs(self, wrench: np.ndarray) -> np.ndarray:
        """``b`` for the external wrench(es) ``w`` (shape ``(m,)`` or ``(N, m)``)."""
        w = np.asarray(wrench, float)
        pad = np.zeros(w.shape[:-1] + (self.E.shape[0] - self.m,))
        return np.concatenate([-w, pad], axis=-1)

    def project(self, x: np.ndarray, wrench: np.ndarray, keep: np.ndarray | None = None) -> np.ndarray:
        """``x`` moved the least (in L2) onto the equilibrium ``E x = b`` of
        ``wrench``; with the mask ``keep``, moving only those variables and
        setting the others to 0."""
        if keep is None:
            return x + np.linalg.lstsq(self.E, self.rhs(wrench) - self.E @ x, rcond=None)[0]
        y = np.where(keep, x, 0.0)
        y[keep] += np.linalg.lstsq(self.E[:, keep], self.rhs(wrench) - self.E @ y, rcond=None)[0]
        return y

    def carrying(self, x: np.ndarray, tol: float) -> np.ndarray:
        """The variables of the contacts whose ``f_n`` in ``x`` exceeds ``tol``
        (a mask): a contact at or below it is taken as separated (``f_n``,
        ``f_t`` and a soft finger's moment all 0)."""
        on = x[: self.n] > tol
        return np.concatenate([on, np.repeat(on, self.k), on[self.grasp.soft]])

    def tangent_rank_deficient(self) -> bool:
        """True when ``f_t`` is not fixed by ``f_n`` and equilibrium."""
        k, free = self.k, np.flatnonzero(self.grasp.mu > 0)
        cols = (free[:, None] * k + np.arange(k)).ravel()
        if len(cols) > self.m or not len(cols):  # more unknowns than equations, or none
            return len(cols) > 0
        return rank_deficient(self.units()[0][: self.m, None] * self.G_t[:, cols])  # moment rows / L


def rank_deficient(M: np.ndarray) -> bool:
    """Whether ``M``'s rank (numpy's ``matrix_rank``, step by step) is below its column count."""
    S = np.linalg.svd(M, compute_uv=False)
    return int(np.count_nonzero(S > S.max() * max(M.shape) * np.finfo(float).eps)) < M.shape[1]

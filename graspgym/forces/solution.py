"""Result types of the force solver: one solution, or a batch of them.

A solution holds the optimal normal and tangential forces in the contact
frames and derives everything else from them: the forces in the object frame,
the equilibrium residual ``||G f + w||``, the friction ratios
``|f_t| / (mu f_n)`` and the limit states (:mod:`graspgym.quality`).

``status`` is ``optimal`` (the answer passed the solver's check, see
:mod:`graspgym.forces.solver`; ``found``), ``infeasible`` (certified; NaN
forces, ``objective = inf``) or ``inaccurate``: the solver could not make an
answer pass its check, even on retrying. An inaccurate solution carries the
best forces it has (NaN if it has none) and their relative ``violation``;
``usable`` is true for optimal answers and for inaccurate ones within
:data:`USABLE_RTOL`, which a controller may apply (the environment does):
feasible to 1e-6 of their terms and balancing all but 1e-3 of the wrench
(the balance counts in ``violation`` as ``CHECK_RTOL`` times the residual
over the 1e-6 of the wrench an optimal answer may leave, see
:mod:`graspgym.forces.check`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from ..grasp import Grasp
from ..quality import friction_ratio, limit_states, pattern

__all__ = ["ForceSolution", "BatchSolution", "USABLE_RTOL"]

USABLE_RTOL = 1e-6
"""Largest relative ``violation`` of an ``inaccurate`` answer that is still ``usable``."""


def _torsion_ratio(grasp: Grasp, normal: np.ndarray, torsion: np.ndarray | None) -> np.ndarray:
    """``|m| / (torsion f_n)`` of the soft fingers over the last axis (NaN where ``f_n = 0``)."""
    if torsion is None:
        return np.zeros(normal.shape[:-1] + (0,))
    soft = grasp.soft
    gamma = np.array([grasp.contacts[i].torsion for i in soft])
    fn = normal[..., soft]
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.abs(torsion) / (gamma * fn)
    return np.where(fn > 0, r, np.nan)


def _states(grasp: Grasp, normal, mu_ratio, torsion, scale) -> np.ndarray:
    """Limit states; a soft finger slips when friction or torsion is at its limit."""
    ratio = mu_ratio
    if torsion is not None and torsion.shape[-1]:
        ratio = mu_ratio.copy()
        with np.errstate(all="ignore"):
            ratio[..., grasp.soft] = np.fmax(ratio[..., grasp.soft], _torsion_ratio(grasp, normal, torsion))
    return limit_states(normal, ratio, scale)


@dataclass(frozen=True, eq=False)
class ForceSolution:
    """One optimal-force solution.

    ``normal`` (n,), ``tangential`` (n,) planar or (n, 2) spatial, ``forces``
    (n, d) in the object frame, ``objective`` the criterion's value,
    ``residual`` ``||G f + w||``, ``mu_ratio`` ``|f_t| / (mu f_n)`` per
    contact (NaN where ``f_n = 0``). Infeasible solutions hold NaN arrays and
    ``objective = inf``.
    """

    status: str
    criterion: str
    normal: np.ndarray
    tangential: np.ndarray
    objective: float
    wrench: np.ndarray
    grasp: Grasp = field(repr=False)
    method: str = "region"
    torsion: np.ndarray | None = None  # moments about the normals of the soft fingers (grasp.soft)
    violation: float = 0.0  # relative violation of the solver's check (NaN when infeasible)

    @property
    def found(self) -> bool:
        return self.status == "optimal"

    @property
    def usable(self) -> bool:
        """Optimal, or inaccurate by at most :data:`USABLE_RTOL` (module docstring)."""
        return self.found or (self.status == "inaccurate" and bool(self.violation <= USABLE_RTOL))

    def marked(self, status: str) -> ForceSolution:
        """This answer under another status."""
        return replace(self, status=status)

    @cached_property
    def forces(self) -> np.ndarray:
        g = self.grasp
        normals = np.array([c.normal for c in g.contacts])
        tangents = np.array([c.tangents for c in g.contacts])  # (n, d, k)
        ft = self.tangential.reshape(g.n, g.n_tangent)
        return self.normal[:, None] * normals + np.einsum("idk,ik->id", tangents, ft)

    @cached_property
    def residual(self) -> float:
        f = np.column_stack([self.normal, self.tangential.reshape(self.grasp.n, -1)]).ravel()
        w = self.grasp.grasp_matrix() @ f + self.wrench
        if self.torsion is not None and len(self.torsion):
            w = w + self.grasp.torsion_matrix() @ self.torsion
        return float(np.linalg.norm(w))

    @cached_property
    def mu_ratio(self) -> np.ndarray:
        scale = np.array(max(float(np.abs(self.wrench).max()), 1e-300))
        return friction_ratio(self.normal, self.tangential, self.grasp.mu, scale)

    @property
    def torsion_ratio(self) -> np.ndarray:
        """``|m| / (torsion f_n)`` of every soft finger (NaN where ``f_n = 0``)."""
        return _torsion_ratio(self.grasp, self.normal, self.torsion)

    @property
    def states(self) -> np.ndarray:
        """Limit state per contact: ``stick``, ``slip`` (friction or, for a soft
        finger, torsion at its limit) or ``separate``."""
        scale = max(float(np.abs(self.wrench).max()), 1e-300)
        return _states(self.grasp, self.normal, self.mu_ratio, self.torsion, scale)

    @property
    def pattern(self) -> str:
        """The limit pattern of a usable answer, else its status."""
        return pattern(self.states) if self.usable else self.status

    @property
    def norm(self) -> float:
        """``||f_n||_2``, comparable across criteria."""
        return float(np.linalg.norm(self.normal))

    def as_dict(self) -> dict:
        def clean(a):
            return [None if not np.isfinite(v) else float(v) for v in np.ravel(a)]

        return {
            "status": self.status,
            "criterion": self.criterion,
            "wrench": clean(self.wrench),
            "normal": clean(self.normal),
            "tangential": clean(self.tangential),
            "forces": np.round(self.forces, 15).tolist() if self.usable else None,
            "objective": float(self.objective) if np.isfinite(self.objective) else None,
            "norm": self.norm if self.usable else None,
            "mu_ratio": clean(self.mu_ratio),
            "torsion": clean(self.torsion) if self.torsion is not None else None,
            "pattern": self.pattern,
            "residual": self.residual if self.usable else None,
            "violation": float(self.violation) if np.isfinite(self.violation) else None,
            "method": self.method,
        }


@dataclass(frozen=True, eq=False)
class BatchSolution:
    """Solutions for N wrenches: ``status`` (N,), ``normal`` (N, n),
    ``tangential`` (N, n[, 2]), ``objective`` (N,), ``wrench`` (N, m),
    ``torsion`` (N, n_soft) for grasps with soft fingers, ``violation`` (N,)
    (module docstring), ``method`` (N,) as :meth:`~graspgym.forces.solver.ForceSolver.solve` names it
    (item ``i`` is the :class:`ForceSolution` it gives)."""

    status: np.ndarray
    criterion: str
    normal: np.ndarray
    tangential: np.ndarray
    objective: np.ndarray
    wrench: np.ndarray
    grasp: Grasp = field(repr=False)
    torsion: np.ndarray | None = None
    violation: np.ndarray | None = None
    method: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.status)

    def __getitem__(self, i: int) -> ForceSolution:
        return ForceSolution(
            str(self.status[i]),
            self.criterion,
            self.normal[i],
            self.tangential[i],
            float(self.objective[i]),
            self.wrench[i],
            self.grasp,
            method="region" if self.method is None else str(self.method[i]),
            torsion=None if self.torsion is None else self.torsion[i],
            violation=0.0 if self.violation is None else float(self.violation[i]),
        )

    @property
    def found(self) -> np.ndarray:
        return self.status == "optimal"

    @property
    def usable(self) -> np.ndarray:
        """(N,) optimal, or inaccurate within :data:`USABLE_RTOL`."""
        v = np.zeros(len(self)) if self.violation is None else np.nan_to_num(self.violation, nan=np.inf)
        return self.found | ((self.status == "inaccurate") & (v <= USABLE_RTOL))

    @cached_property
    def mu_ratio(self) -> np.ndarray:
        scale = np.maximum(np.abs(self.wrench).max(axis=1), 1e-300)
        return friction_ratio(self.normal, self.tangential, self.grasp.mu, scale)

    @cached_property
    def residual(self) -> np.ndarray:
        G_n, G_t = self.grasp.normal_tangent_matrices()
        t = self.tangential.reshape(len(self), -1)
        w = self.normal @ G_n.T + t @ G_t.T + self.wrench
        if self.torsion is not None:
            w = w + self.torsion @ self.grasp.torsion_matrix().T
        return np.linalg.norm(w, axis=1)

    @property
    def norm(self) -> np.ndarray:
        return np.linalg.norm(self.normal, axis=1)

    @property
    def states(self) -> np.ndarray:
        """(N, n) limit states."""
        scale = np.maximum(np.abs(self.wrench).max(axis=1), 1e-300)
        return _states(self.grasp, self.normal, self.mu_ratio, self.torsion, scale)

    @property
    def patterns(self) -> list[str]:
        return [pattern(s) if ok else str(st) for s, ok, st in zip(self.states, self.usable, self.status)]

"""What the planar paths share: the dimensionless parameter and equilibrium,
and learning a region from an interior-point solution.

The planar caches see rows of order one and the parameter ``p_s = r p``
(``p = -w``, moment rows divided by the grasp's size ``L``,
:meth:`ForceProgram.units`), so their tests are free of the length unit.
"""

from __future__ import annotations

import copy

import numpy as np

from ..check import CHECK_RTOL, AnswerCheck
from ..program import ForceProgram
from ..regions import RegionCache

__all__ = [
    "COLD_TOL",
    "COLD_ITER",
    "parameter_scale",
    "scaled_equilibrium",
    "normal_hessian",
    "learn_region",
    "LearnsRegions",
]

COLD_TOL = 1e-10  # the cold starts' interior-point tolerance (normalized program)
COLD_ITER = 60  # ... and iteration limit


def parameter_scale(program: ForceProgram) -> np.ndarray:
    """``r`` (m,) of the parameter ``p_s = r p``: 1 for force rows, ``1/L`` for the moment row."""
    return program.units()[0][: program.m]


def scaled_equilibrium(program: ForceProgram) -> tuple[np.ndarray, np.ndarray]:
    """``(E_s, D_E)``: the equilibrium as ``E_s x = D_E p_s``, rows of order one."""
    r_E = program.units()[0]
    me, m = program.E.shape[0], program.m
    D_E = np.zeros((me, m))
    D_E[:m] = np.eye(m)
    return program.E * r_E[:, None], D_E


def normal_hessian(program: ForceProgram) -> np.ndarray:
    """``H`` of ``1/2 ||f_n||^2`` over all ``nx`` variables."""
    n, nx = program.n, program.nx
    H = np.zeros((nx, nx))
    H[np.arange(n), np.arange(n)] = 1.0
    return H


def learn_region(
    regions: RegionCache, q: np.ndarray, res, multipliers: np.ndarray, p: np.ndarray, check: AnswerCheck
) -> tuple[np.ndarray, str]:
    """The region-exact answer learned from the interior-point solution
    ``res`` at the cache's parameter ``q`` (a region whose answer fails the
    check is refused), or the interior-point answer projected onto the
    equilibrium when no region fits."""
    x = regions.learn(q, res.x, multipliers, lambda x: check.violation(x, p) <= CHECK_RTOL)
    return (x, "region") if x is not None else (check.program.project(res.x, -p), "interior-point")


class LearnsRegions:
    """Base of what learns one :class:`RegionCache`, ``regions``: a copy has
    its own copy of the cache, and the cache's revision is what it has learned."""

    regions: RegionCache

    def copy(self):
        new = copy.copy(self)
        new.regions = self.regions.copy()
        return new

    @property
    def revision(self):
        return self.regions.revision

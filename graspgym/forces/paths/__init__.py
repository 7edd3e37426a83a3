"""One path per criterion, registered by name in :data:`PATHS`.

A path answers the program of one grasp and criterion at ``p = -w``; the
solver (:class:`graspgym.forces.solver.ForceSolver`) dispatches to it and
keeps what is common to all: the check, the refinement retry, the
tangential tie-break, the answer cache and the batches. A path has

* ``solve(p) -> (x, method)``: the optimal ``x`` and how it was found
  (``region``, ``newton``, ``polished``, ``interior-point``), or ``None`` and
  why not (``infeasible``, ``failed``: the solver then retries);
* ``lookup_batch(P, learn) -> (X, hit)``: the rows it answers from what it
  knows, bitwise what ``solve`` gives there (``learn``: it may learn while
  answering, as ``solve`` does), and ``LOOKUP_METHOD``, the method ``solve``
  names for them;
* ``revision``: changes whenever it learns (``None``: it learns nothing);
* ``copy()``: an independent path that knows what this one knows;
  ``answers_for(copy)``: whether its lookups are also the copy's.

The paths:

* planar ``norm``: :class:`.planar_norm.PlanarNorm`, certified regions of a QP;
* planar ``minimax``: :class:`.planar_minimax.PlanarMinimax`, LP dual vertices, then regions;
* planar ``entropy``: :class:`.planar_entropy.PlanarEntropy`, active-set Newton;
* spatial, every criterion: :class:`.spatial.Spatial`, compiled interior point and polish.

A program is planar when its cones are polyhedral and each contact has one
tangential force (a planar grasp); pyramids in space (``cone_edges``) and
exact cones are spatial.
"""

from __future__ import annotations

from ...objectives import OBJECTIVES
from ..check import AnswerCheck
from ..program import ForceProgram
from .planar_entropy import PlanarEntropy
from .planar_minimax import PlanarMinimax
from .planar_norm import PlanarNorm
from .spatial import Spatial

__all__ = ["PATHS", "kind_of", "path_for"]

PATHS = {
    ("planar", "norm"): PlanarNorm,
    ("planar", "minimax"): PlanarMinimax,
    ("planar", "entropy"): PlanarEntropy,
    **{("spatial", objective): Spatial for objective in OBJECTIVES},
}
"""``(program kind, objective) -> path class``."""


def kind_of(program: ForceProgram) -> str:
    """``planar`` or ``spatial`` (module docstring)."""
    return "planar" if program.linear and program.k == 1 else "spatial"


def path_for(program: ForceProgram, objective: str, f_ref: float, check: AnswerCheck):
    """The path of ``program`` and ``objective`` (a checked criterion name)."""
    return PATHS[kind_of(program), objective](program, objective, f_ref, check)

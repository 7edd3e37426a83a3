"""The three quality criteria on the normal forces ``f_n`` (PAPER.md section 2).

* ``norm``:    ``||f_n||_2``
* ``minimax``: ``max_i f_n,i``
* ``entropy``: ``sum_i (u_i log u_i - u_i + 1)`` with ``u_i = f_n,i / f_ref``
  (``0 log 0 = 0``; ``+inf`` for a negative force)
"""

from __future__ import annotations

import numpy as np

__all__ = ["OBJECTIVES", "check_objective", "criterion_value", "check_f_ref"]

OBJECTIVES: tuple[str, ...] = ("norm", "minimax", "entropy")


def check_objective(objective: str) -> str:
    """Return ``objective`` if it names a criterion, else raise ``ValueError``."""
    if objective not in OBJECTIVES:
        raise ValueError(f"unknown objective {objective!r}; choose from {', '.join(OBJECTIVES)}")
    return objective


def check_f_ref(f_ref: float) -> float:
    f_ref = float(f_ref)
    if not np.isfinite(f_ref) or f_ref <= 0:
        raise ValueError(f"f_ref must be a positive finite number, got {f_ref!r}")
    return f_ref


def criterion_value(objective: str, normal: np.ndarray, f_ref: float = 1.0) -> np.ndarray:
    """The criterion's value for normal forces ``normal`` (shape ``(..., n)``)."""
    check_objective(objective)
    f = np.asarray(normal, dtype=float)
    if objective == "norm":
        return np.sqrt(np.einsum("...i,...i->...", f, f))
    if objective == "minimax":
        return f.max(axis=-1)
    u = f / f_ref
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(u > 0, u * np.log(np.where(u > 0, u, 1.0)) - u + 1.0, 1.0)
    terms = np.where(u < 0, np.inf, terms)
    return terms.sum(axis=-1)

"""Named grasps.

``paper()`` is the three-fingered square of the paper's worked example: side 2,
centre of mass at the origin, ``mu = 0.4``, fingers at the middles of the left
(A), right (B) and top (C) sides. ``rectangle`` places the same three fingers
on any rectangle.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .grasp import Contact, Grasp

__all__ = ["PRESETS", "get", "paper", "rectangle", "names"]

PAPER_MU = 0.4
"""Static friction coefficient of the paper's example."""


def rectangle(width: float = 2.0, height: float = 2.0, mu: float = PAPER_MU) -> Grasp:
    """Three fingers on a ``width`` x ``height`` rectangle centred at the origin:
    middles of the left, right and top sides, normals pointing inwards."""
    for name, value in (("width", width), ("height", height)):
        if not np.isfinite(value) or value <= 0:
            raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    hw, hh = width / 2.0, height / 2.0
    contacts = (
        Contact((-hw, 0.0), (1.0, 0.0), mu),
        Contact((hw, 0.0), (-1.0, 0.0), mu),
        Contact((0.0, hh), (0.0, -1.0), mu),
    )
    return Grasp(contacts, name=f"rectangle_{width:g}x{height:g}")


def paper() -> Grasp:
    """The paper's three-fingered square grasp (PAPER.md section 3)."""
    g = rectangle(2.0, 2.0, PAPER_MU)
    return Grasp(g.contacts, g.center, "paper")


PRESETS: dict[str, Callable[[], Grasp]] = {"paper": paper}


def names() -> list[str]:
    """Names accepted by :func:`get` (and the CLI's ``--grasp``)."""
    return sorted(PRESETS)


def get(name: str) -> Grasp:
    """The preset grasp called ``name``."""
    try:
        return PRESETS[name]()
    except KeyError:
        raise ValueError(f"unknown grasp {name!r}; choose from {', '.join(names())}") from None

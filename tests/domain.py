"""The input domain of the property tests and the soak benchmark.

One generator, two sources of randomness: :class:`RngSource` (a numpy
``Generator``, for ``experiments/soak.py``) and ``HypothesisSource`` in
``tests/test_properties.py`` (``data.draw``, so failures shrink). A case is
``(grasp, wrench, objective, f_ref, cone_edges)`` drawn from:

* planar or spatial, 1-8 contacts;
* a length unit ``L = 10^U(-9, 9)``; each contact at ``L * 10^U(-6, 0)`` times a
  direction (positions over up to 15 orders of magnitude), centre at the origin
  or offset by ``L``;
* with probability 1/5 a contact coincides with an earlier one, with 1/5 its
  normal is parallel (or opposite) to an earlier one's;
* normals pointing inward (towards the centre, perturbed) or uniform;
* models: ``point`` with ``mu = 10^U(-9, log10 50)`` (1/10 of them exactly at
  ``1e-9`` or ``50``), ``frictionless``, and in space ``soft`` with torsion
  ``L * 10^U(-6, 0)``;
* the wrench: a direction (some components exactly 0), force part of size
  ``10^U(-12, 12)``, moment part that size times ``L * 10^U(-3, 1)``, or zero;
* objective ``norm`` / ``minimax`` / ``entropy`` (``f_ref = 10^U(-3, 3)``),
  spatial cones exact or ``cone_edges`` in 3..8.
"""

from __future__ import annotations

import numpy as np

import graspgym as gg

OBJECTIVES = ("norm", "minimax", "entropy")


class RngSource:
    """Draws from a numpy ``Generator``."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng

    def integer(self, lo: int, hi: int) -> int:  # inclusive
        return int(self.rng.integers(lo, hi + 1))

    def uniform(self, lo: float, hi: float) -> float:
        return float(self.rng.uniform(lo, hi))

    def choice(self, options):
        return options[int(self.rng.integers(len(options)))]


def _unit(src, dim: int) -> np.ndarray:
    for _ in range(20):
        v = np.array([src.uniform(-1.0, 1.0) for _ in range(dim)])
        if np.linalg.norm(v) > 1e-3:
            return v / np.linalg.norm(v)
    return np.eye(dim)[0]


def _mu(src) -> float:
    pick = src.integer(0, 9)
    if pick == 0:
        return src.choice((1e-9, 50.0))
    return 10 ** src.uniform(-9.0, np.log10(50.0))


def random_grasp(src) -> gg.Grasp:
    """A grasp of the domain (module docstring)."""
    dim = src.choice((2, 3))
    n = src.integer(1, 8)
    unit = 10 ** src.uniform(-9.0, 9.0)
    center = np.zeros(dim) if src.integer(0, 1) else unit * _unit(src, dim)
    contacts: list[gg.Contact] = []
    for i in range(n):
        if i and src.integer(0, 4) == 0:
            pos = contacts[src.integer(0, i - 1)].position.copy()
        else:
            pos = center + unit * 10 ** src.uniform(-6.0, 0.0) * _unit(src, dim)
        if i and src.integer(0, 4) == 0:
            normal = src.choice((1.0, -1.0)) * contacts[src.integer(0, i - 1)].normal
        elif src.integer(0, 2) and np.linalg.norm(pos - center) > 0:
            inward = (center - pos) / np.linalg.norm(pos - center)
            normal = inward + src.uniform(0.0, 1.0) * _unit(src, dim)
            if np.linalg.norm(normal) < 1e-6:
                normal = inward
        else:
            normal = _unit(src, dim)
        models = ("point", "point", "frictionless") + (("soft",) if dim == 3 else ())
        model = src.choice(models)
        if model == "frictionless":
            contacts.append(gg.Contact(pos, normal, 0.0, "frictionless"))
        elif model == "soft":
            contacts.append(gg.Contact(pos, normal, _mu(src), "soft", unit * 10 ** src.uniform(-6.0, 0.0)))
        else:
            contacts.append(gg.Contact(pos, normal, _mu(src)))
    return gg.Grasp(tuple(contacts), center)


def random_wrench(src, grasp: gg.Grasp) -> np.ndarray:
    """A wrench for ``grasp`` (module docstring)."""
    m = 3 if grasp.dim == 2 else 6
    if src.integer(0, 19) == 0:
        return np.zeros(m)
    w = _unit(src, m)
    for j in range(m):
        if src.integer(0, 3) == 0:
            w[j] = 0.0
    size = 10 ** src.uniform(-12.0, 12.0)
    arm = float(np.abs(np.array([c.position for c in grasp.contacts]) - grasp.center).max()) or 1.0
    force_rows = slice(0, 2) if m == 3 else slice(0, 3)
    moment_rows = slice(2, 3) if m == 3 else slice(3, 6)
    w[force_rows] *= size
    w[moment_rows] *= size * arm * 10 ** src.uniform(-3.0, 1.0)
    return w


def random_case(src):
    """``(grasp, wrench, objective, f_ref, cone_edges)`` of the domain."""
    grasp = random_grasp(src)
    wrench = random_wrench(src, grasp)
    objective = src.choice(OBJECTIVES)
    f_ref = 10 ** src.uniform(-3.0, 3.0) if objective == "entropy" else 1.0
    cone_edges = None
    if grasp.dim == 3 and src.integer(0, 3) == 0:
        cone_edges = src.integer(3, 8)
    return grasp, wrench, objective, f_ref, cone_edges

"""Scale invariance where the mathematics has it, from 1e-9 to 1e9:

* norm and minimax are positively homogeneous, ``f(s w) = s f(w)`` (entropy
  too when ``f_ref`` scales with the wrench);
* every criterion is invariant to the length unit: positions, centre and the
  moment rows of the wrench scaled by ``lam`` leave the forces unchanged.
"""

from __future__ import annotations

import numpy as np
import pytest

import graspgym as gg
from graspgym import presets

SCALES = [1e-9, 1e-6, 1e-3, 1.0, 1e3, 1e6, 1e9]
GRASPS = {"paper": presets.paper, "four_finger": presets.four_finger, "cube_four": presets.cube_four}


def wrenches(grasp, k=4):
    rng = np.random.default_rng(17)
    m = 3 if grasp.dim == 2 else 6
    W = rng.normal(size=(k, m))
    W[:, grasp.dim :] *= 0.2
    return W


def scaled_lengths(grasp, lam):
    contacts = tuple(
        gg.Contact(lam * c.position, c.normal, c.mu, c.model, lam * c.torsion) for c in grasp.contacts
    )
    outline = None if grasp.outline is None else lam * grasp.outline
    return gg.Grasp(contacts, lam * grasp.center, grasp.name, outline)


def assert_same(a, b, scale=1.0):
    """``b`` is ``a`` times ``scale``: equal statuses and forces (to 1e-9 of their size)."""
    assert a.status == b.status
    if a.found:
        size = max(np.abs(a.normal).max(), np.abs(a.tangential).max(), 1e-300)
        np.testing.assert_allclose(b.normal, scale * a.normal, rtol=0, atol=1e-9 * size * scale)
        np.testing.assert_allclose(b.tangential, scale * a.tangential, rtol=0, atol=1e-9 * size * scale)


@pytest.mark.parametrize("name", sorted(GRASPS))
@pytest.mark.parametrize("objective", gg.OBJECTIVES)
def test_forces_scale_with_the_wrench(name, objective):
    grasp = GRASPS[name]()
    found = 0
    for w in wrenches(grasp):
        base = gg.ForceSolver(grasp, objective).solve(w)
        found += base.found
        for s in SCALES:
            f_ref = s if objective == "entropy" else 1.0  # entropy: u = f_n / f_ref is scale-free
            assert_same(base, gg.ForceSolver(grasp, objective, f_ref).solve(s * w), s)
    assert found >= 2


@pytest.mark.parametrize("name", sorted(GRASPS))
@pytest.mark.parametrize("objective", gg.OBJECTIVES)
def test_forces_do_not_depend_on_the_length_unit(name, objective):
    grasp = GRASPS[name]()
    for w in wrenches(grasp):
        base = gg.ForceSolver(grasp, objective).solve(w)
        for lam in SCALES:
            w_lam = w.copy()
            w_lam[grasp.dim :] *= lam  # moments carry the length
            assert_same(base, gg.ForceSolver(scaled_lengths(grasp, lam), objective).solve(w_lam))

"""The planar norm path's cold start (compiled interior point, then a region
learned strictly inside, else from learn's candidates at the same iterate)
answers and learns bitwise what Clarabel's first solve teaches."""

import numpy as np

from graspgym import presets
from graspgym.envs.levels import LevelSpec, draw_level
from graspgym.forces.paths import planar_norm
from graspgym.forces.solver import ForceSolver
from graspgym.forces.tangential import TangentialTieBreak


def _grasps():
    out = [presets.get("paper"), presets.get("four_finger")]
    for n_fingers in (2, 3, 4, 5):
        for k in range(8):
            level = draw_level(100 + k, LevelSpec(n_fingers=n_fingers))
            out.append(level.grasp.with_mu(0.8 * level.mu))
    return out


def test_cold_start_answers_and_learns_what_clarabel_teaches(monkeypatch):
    rng = np.random.default_rng(4)
    cold, cold_t = planar_norm.PlanarNorm._solve_cold, TangentialTieBreak._solve_cold
    started, started_t = [], []

    def tangential_cold(self, q, ft):
        ft = cold_t(self, q, ft)
        started_t.append(ft is not None)
        return ft

    def counted(self, p, ps):
        x = cold(self, p, ps)
        started.append(x is not None)
        return x

    for grasp in _grasps():
        W = rng.uniform(-1.0, 1.0, (12, 3))
        W[:, 2] *= 0.03
        W[:3, 2] = 0.0  # structured wrenches: region boundaries, degenerate multipliers
        W[3] = 0.0
        a, b = ForceSolver(grasp), ForceSolver(grasp)
        for w in W:
            before = a.revision, b.revision
            monkeypatch.setattr(planar_norm.PlanarNorm, "_solve_cold", counted)
            monkeypatch.setattr(TangentialTieBreak, "_solve_cold", tangential_cold)
            sa = a.solve(w)
            monkeypatch.setattr(planar_norm.PlanarNorm, "_solve_cold", lambda self, p, ps: None)
            monkeypatch.setattr(TangentialTieBreak, "_solve_cold", lambda self, q, ft: None)
            sb = b.solve(w)
            assert (a.revision != before[0]) == (b.revision != before[1])  # both learn on the same calls
            assert sa.status == sb.status
            np.testing.assert_array_equal(sa.normal, sb.normal)
            np.testing.assert_array_equal(sa.tangential, sb.tangential)
            assert sa.objective == sb.objective
        assert [r.active for r in a.path.regions._regions] == [r.active for r in b.path.regions._regions]
        if a.tangential is not None:
            assert [r.active for r in a.tangential.regions._regions] == [
                r.active for r in b.tangential.regions._regions
            ]
    assert np.mean(started) > 0.9
    assert sum(started_t) >= 10  # tie-breaks the cold start answered

"""The compiled region map (:func:`graspgym.forces.kernels.region_map`)
against numpy's pseudo-inverse of the KKT system, on the regions that the
solver learns for drawn levels of 2 to 5 fingers."""

import numpy as np

from graspgym.envs.levels import LevelSpec, draw_level
from graspgym.forces.kernels import region_map
from graspgym.forces.regions import WELL_POSED
from graspgym.forces.solver import ForceSolver


def _caches():
    rng = np.random.default_rng(11)
    for n_fingers in (2, 3, 4, 5):
        for k in range(6):
            level = draw_level(300 + k, LevelSpec(n_fingers=n_fingers))
            solver = ForceSolver(level.grasp.with_mu(0.8 * level.mu))
            for w in rng.uniform(-1.0, 1.0, (8, 3)) * [1.0, 1.0, 0.03]:
                solver.solve(w)
            yield solver.path.regions
            if solver.tangential is not None:
                yield solver.tangential.regions


def test_region_map_is_the_kkt_pseudo_inverse():
    checked = 0
    for cache in _caches():
        H, E, D_E, C, D_C = cache.H, cache.E, cache.D_E, cache.C, cache.D_C
        nx, me = H.shape[0], E.shape[0]
        for active in list(cache._built):
            mask = np.zeros(len(C), bool)
            mask[list(active)] = True
            Q, T, posed = region_map(H, E, D_E, C, D_C, mask, WELL_POSED)
            CA = C[mask]
            K = np.block(
                [
                    [H, -E.T, -CA.T],
                    [E, np.zeros((me, me + len(CA)))],
                    [CA, np.zeros((len(CA), me + len(CA)))],
                ]
            )
            R = np.vstack([np.zeros((nx, D_E.shape[1])), D_E, D_C[mask]])
            Z = np.linalg.pinv(K, rcond=1e-12) @ R
            scale = np.abs(Z).max()
            np.testing.assert_allclose(Q, Z[:nx], rtol=0, atol=1e-10 * scale)
            sv = np.linalg.svd(K, compute_uv=False)
            assert posed == (sv.min() > WELL_POSED * sv.max())
            slack = C[~mask] @ Q - D_C[~mask]
            np.testing.assert_allclose(T[: len(slack)], slack, rtol=0, atol=1e-10 * max(scale, 1.0))
            np.testing.assert_allclose(
                T[len(slack) : len(slack) + len(CA)], Z[nx + me :], rtol=0, atol=1e-10 * scale
            )
            if posed:  # a well-posed map meets the KKT equations exactly up to rounding
                p = np.random.default_rng(checked).normal(size=D_E.shape[1])
                x = Q @ p
                np.testing.assert_allclose(E @ x, D_E @ p, atol=1e-9)
                np.testing.assert_allclose(CA @ x, D_C[mask] @ p, atol=1e-9)
            checked += 1
    assert checked > 100

"""Batched solves agree bitwise with single solves: ``solve_batch`` and the
learning-free ``lookup_batch`` against ``solve`` on the same wrenches."""

import numpy as np
import pytest

from graspgym import presets
from graspgym.forces.solver import ForceSolver
from graspgym.objectives import OBJECTIVES

from .test_solver import random_grasp


def _assert_same(batch, singles, rows=None):
    rows = range(len(singles)) if rows is None else rows
    for i in rows:
        s = singles[i]
        assert batch.status[i] == s.status, i
        assert batch.method[i] == batch[i].method == s.method, (i, batch.method[i], s.method)
        if s.found:
            np.testing.assert_array_equal(batch.normal[i], s.normal)
            np.testing.assert_array_equal(batch.tangential[i], s.tangential)
            assert batch.objective[i] == s.objective


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_solve_batch_is_bitwise_n_solves_on_the_paper_grasp(objective):
    rng = np.random.default_rng(0)
    warm = ForceSolver(presets.paper().with_mu(0.32), objective).warm_up(
        rng.normal(size=(200, 3)) * [1, 1, 0.02]
    )
    t = rng.uniform(0, 2 * np.pi, 300)
    m = rng.uniform(0.5, 2.0, 300)
    W = np.column_stack([m * np.cos(t), m * np.sin(t), rng.uniform(-0.02, 0.02, 300)])
    single = warm.copy()
    singles = [single.solve(w) for w in W]
    _assert_same(warm.copy().solve_batch(W), singles)
    # lookups learn nothing, and what they hit is what the solves gave
    copy = warm.copy()
    X, hit = copy.lookup_batch(W)
    assert hit.mean() > 0.5
    again, hit2 = copy.lookup_batch(W)
    np.testing.assert_array_equal(hit, hit2)
    for i in np.flatnonzero(hit):
        np.testing.assert_array_equal(np.maximum(X[i, :3], 0.0), singles[i].normal)


@pytest.mark.parametrize("seed", range(4))
def test_entropy_batch_is_bitwise_n_solves_on_random_grasps(seed):
    rng = np.random.default_rng(seed)
    grasp = random_grasp(rng, int(rng.integers(2, 6)))
    W = rng.normal(size=(120, 3)) * [1, 1, 0.5]
    P = -W
    fresh = [ForceSolver(grasp, "entropy").path.active_set.solve(p) for p in P]  # each from scratch
    X, ok = ForceSolver(grasp, "entropy").path.active_set.solve_batch(P)  # the same start, the same iteration
    assert ok.sum() >= 0.9 * sum(x is not None for x in fresh)
    for i in np.flatnonzero(ok):
        np.testing.assert_array_equal(X[i], fresh[i])
    # once learned, a batch and the single solves of copies agree bitwise
    cold = ForceSolver(grasp, "entropy")
    cold.solve_batch(W)
    _assert_same(cold.copy().solve_batch(W), [cold.copy().solve(w) for w in W])


def test_nearest_batch_finds_the_linear_scans_rows():
    """The batch's grid search returns nearest()'s rows: ties (lowest index), repeated rows, one row,
    queries outside the grid, a degenerate second coordinate."""
    from graspgym.forces.kernels import nearest, nearest_batch

    rng = np.random.default_rng(0)
    labels = np.arange(1100) * 7
    for trial in range(600):
        count = int(rng.integers(1, 60)) if trial % 3 else int(rng.integers(1, 1100))
        kind = trial % 4
        table = np.zeros((1100, 3))
        if kind == 0:  # coarse grid values: many equal distances, rows on cell edges
            table[:count] = rng.integers(-2, 3, (count, 3)) * 0.5
        elif kind == 1:
            table[:count] = rng.normal(0, 1, (count, 3))
        elif kind == 2:
            table[:count] = 0.3
        else:
            table[:count] = rng.normal(0, 1, (count, 3)) * [1, 1e-3, 0]
        P = rng.integers(-3, 4, (20, 3)) * 0.5 if kind == 0 else rng.normal(0, 1.5, (20, 3))
        want = [labels[nearest(table, count, p)] for p in P]
        assert nearest_batch(table, count, P, labels).tolist() == want


def test_batch_items_name_the_method_a_single_solve_names_on_a_spatial_grasp():
    """Every path's batch items carry :meth:`ForceSolver.solve`'s ``method`` (a spatial
    grasp answers ``polished``, not the planar ``region``)."""
    W = np.random.default_rng(1).normal(size=(5, 6)) * 0.3
    grasp = presets.cube_four()
    batch = ForceSolver(grasp, "norm").solve_batch(W)
    singles = [ForceSolver(grasp, "norm").solve(w) for w in W]
    assert [batch[i].method for i in range(5)] == [s.method for s in singles]
    assert "region" not in [s.method for s in singles]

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
    fresh = [ForceSolver(grasp, "entropy")._entropy.solve(p) for p in P]  # each from scratch
    X, ok = ForceSolver(grasp, "entropy")._entropy.solve_batch(P)  # the same start, the same iteration
    assert ok.sum() >= 0.9 * sum(x is not None for x in fresh)
    for i in np.flatnonzero(ok):
        np.testing.assert_array_equal(X[i], fresh[i])
    # once learned, a batch and the single solves of copies agree bitwise
    cold = ForceSolver(grasp, "entropy")
    cold.solve_batch(W)
    _assert_same(cold.copy().solve_batch(W), [cold.copy().solve(w) for w in W])


def test_nearest_sorted_finds_the_linear_scans_row():
    """The batch's pruned search returns nearest()'s row, ties (lowest index) included."""
    from graspgym.forces.kernels import nearest, nearest_sorted

    rng = np.random.default_rng(0)
    for trial in range(2000):
        count = int(rng.integers(0, 40))
        table = np.zeros((48, 3))
        grid = trial % 2 == 0  # coarse grid values: many equal distances
        table[:count] = rng.integers(-2, 3, (count, 3)) * 0.5 if grid else rng.normal(0, 1, (count, 3))
        p = rng.integers(-2, 3, 3) * 0.5 if grid else rng.normal(0, 1, 3)
        first = table[:count, 0]
        order = np.argsort(first, kind="stable")
        assert nearest_sorted(table, order, np.ascontiguousarray(first[order]), p) == nearest(table, count, p)


def test_sorted_replace_keeps_the_order_of_a_ring_buffer():
    """Rows overwritten in turn (ties included): ``order`` sorts the table by first entry."""
    from graspgym.forces.kernels import sorted_replace

    rng = np.random.default_rng(0)
    size = 16
    first, order, keys, count = np.zeros(size), np.zeros(size, np.int64), np.zeros(size), 0
    for t in range(200):
        slot, key = t % size, float(rng.integers(-3, 4))
        count = sorted_replace(order, keys, count, slot, key)
        first[slot] = key
        assert count == min(t + 1, size)
        assert sorted(order[:count].tolist()) == list(range(count))
        np.testing.assert_array_equal(keys[:count], first[order[:count]])
        assert np.all(np.diff(keys[:count]) >= 0)

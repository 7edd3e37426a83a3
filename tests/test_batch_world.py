"""BatchWorld: N worlds stepped together, bitwise like N lone worlds; resets
that give a new world's state."""

import numpy as np

from graspgym.envs.world import BatchWorld, GraspWorld

FIELDS = ("pose_error", "velocity", "contact_normal", "contact_tangent")


def _inputs(rng, N, n=3):
    F = rng.uniform(0.0, 6.0, (N, n))
    W = np.column_stack([rng.uniform(-2.0, 2.0, (N, 2)), rng.uniform(-0.03, 0.03, N)])
    return F, W


def test_batch_steps_bitwise_like_lone_worlds_through_resets():
    rng = np.random.default_rng(3)
    N = 5
    batch = BatchWorld(N)
    singles = [GraspWorld() for _ in range(N)]
    room = batch._bodies_buf._float_arr.max, batch._arbiters_buf._float_arr.max
    resets = 0
    for t in range(300):
        F, W = _inputs(rng, N)
        batch.step(F, W)
        for k, s in enumerate(singles):
            s.step(F[k], W[k])
            for name in FIELDS:
                assert np.array_equal(getattr(batch, name)[k], getattr(s, name)), (t, k, name)
            assert batch.blew_up[k] == s.blew_up and batch.time[k] == s.time
        dropped = np.hypot(batch.pose_error[:, 0], batch.pose_error[:, 1]) > 0.01
        if dropped.any():
            batch.reset(dropped)
            resets += int(dropped.sum())
            for k in np.flatnonzero(dropped):
                singles[k].reset()
    assert resets > 20  # the resets happened, one world at a time
    # the read buffers were never reallocated (they are numpy memory)
    assert (batch._bodies_buf._float_arr.max, batch._arbiters_buf._float_arr.max) == room


def test_a_reset_world_steps_bitwise_like_a_new_one():
    rng = np.random.default_rng(4)
    old = GraspWorld()
    for episode in range(12):
        new = GraspWorld()
        old.reset()
        for _ in range(40):
            F, W = _inputs(rng, 1)
            old.step(F[0], W[0])
            new.step(F[0], W[0])
            for name in FIELDS:
                assert np.array_equal(getattr(old, name), getattr(new, name)), (episode, name)
            if np.hypot(*old.pose_error[:2]) > 0.01:
                break


def test_arrays_of_past_steps_stay_valid_and_pickling_gives_a_new_world():
    import pickle

    world = GraspWorld()
    world.step(np.full(3, 3.0), np.array([0.5, 0.2, 0.0]))
    first = world.pose_error
    kept = first.copy()
    world.step(np.full(3, 3.0), np.array([0.5, 0.2, 0.0]))
    assert np.array_equal(first, kept) and not np.array_equal(world.pose_error, kept)
    clone = pickle.loads(pickle.dumps(world))
    assert clone.time == 0.0 and np.array_equal(clone.pose_error, np.zeros(3))

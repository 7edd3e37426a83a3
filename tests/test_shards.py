"""The multi-process vector env: the one-process env's outputs for the same
seeds and actions, in every autoreset mode; clear errors for a dead worker and
bad input; close() reaps every worker."""

import os
import signal
import time

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import graspgym  # noqa: F401
from graspgym.envs.shards import ShardedVectorEnv, max_workers, shard_bounds
from graspgym.envs.vector_env import GraspVectorEnv

ENV_ID = "graspgym/ThreeFinger-v0"


def _same(a, b, path="info"):
    assert list(a) == list(b) or set(a) == set(b), (path, set(a) ^ set(b))
    for key in a:
        if isinstance(a[key], dict):
            _same(a[key], b[key], f"{path}/{key}")
            continue
        x, y = np.asarray(a[key]), np.asarray(b[key])
        assert x.dtype == y.dtype and x.shape == y.shape, (path, key, x.dtype, y.dtype)
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), (path, key)


def test_shard_bounds_cover_the_sub_envs_in_order():
    assert shard_bounds(7, 2) == [(0, 4), (4, 7)]
    assert shard_bounds(6, 3) == [(0, 2), (2, 4), (4, 6)]
    assert shard_bounds(1, 1) == [(0, 1)]


@pytest.mark.parametrize("mode", list(AutoresetMode))
@pytest.mark.parametrize("env_id", [ENV_ID, "graspgym/ThreeFingerUncertain-v0"])
def test_sharded_env_gives_the_one_process_envs_outputs(mode, env_id):
    """Random actions drop the object often: many episodes end, in one shard and not the other."""
    workers = min(2, max_workers())
    one = gym.make_vec(env_id, 5, autoreset_mode=mode)
    many = gym.make_vec(env_id, 5, workers=workers, autoreset_mode=mode)
    assert isinstance(many, ShardedVectorEnv) and isinstance(one, GraspVectorEnv)
    assert many.observation_space == one.observation_space and many.action_space == one.action_space
    assert many.metadata["autoreset_mode"] == mode
    try:
        (o1, i1), (o2, i2) = one.reset(seed=11), many.reset(seed=11)
        np.testing.assert_array_equal(o1, o2)
        _same(i1, i2)
        rng, ended = np.random.default_rng(0), 0
        for t in range(260):
            a = rng.uniform(-1, 1, (5, 3))
            r1, r2 = one.step(a), many.step(a)
            for x, y in zip(r1[:4], r2[:4]):
                assert x.dtype == y.dtype
                np.testing.assert_array_equal(x, y)
            _same(r1[4], r2[4], f"step {t}")
            done = r1[2] | r1[3]
            ended += int(done.sum())
            if mode == AutoresetMode.DISABLED and done.any():
                (o1, i1), (o2, i2) = (e.reset(options={"reset_mask": done}) for e in (one, many))
                np.testing.assert_array_equal(o1, o2)
                _same(i1, i2)
        assert ended >= 10
        seeds = [3, 1, 4, 1, 5]
        (o1, _), (o2, _) = one.reset(seed=seeds), many.reset(seed=seeds)
        np.testing.assert_array_equal(o1, o2)
    finally:
        many.close()
        one.close()
    assert all(not p.is_alive() and p.exitcode == 0 for p in many._processes)


def test_a_killed_worker_ends_the_env_with_a_clear_error_and_no_zombie():
    env = ShardedVectorEnv(4, workers=min(2, max_workers()))
    env.reset(seed=0)
    victim = env._processes[-1]
    os.kill(victim.pid, signal.SIGKILL)
    with pytest.raises(RuntimeError, match=r"worker \d of \d \(pid \d+, sub-envs .*\) died \(exit code -9\)"):
        env.step(np.zeros((4, 3)))
    assert all(not p.is_alive() for p in env._processes)  # joined: no zombie left
    with pytest.raises(RuntimeError, match="closed"):
        env.step(np.zeros((4, 3)))
    env.close()  # closing again is harmless


def test_close_reaps_every_worker():
    env = gym.make_vec(ENV_ID, 4, workers=min(2, max_workers()))
    env.reset(seed=0)
    pids = [p.pid for p in env._processes]
    env.close()
    assert all(not p.is_alive() and p.exitcode == 0 for p in env._processes)
    for pid in pids:  # reaped: no such child any more
        with pytest.raises(ChildProcessError):
            os.waitpid(pid, os.WNOHANG)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"workers": 0}, "workers must be a whole number from 1"),
        ({"workers": max_workers() + 1}, "workers must be a whole number from 1"),
        ({"workers": 1.5}, "workers must be a whole number from 1"),
        ({"workers": 1, "objective": "nope"}, "unknown objective 'nope'"),
        ({"workers": 1, "context": "teleport"}, "context must be one of"),
    ],
)
def test_bad_arguments_are_value_errors_before_any_worker_starts(kwargs, message):
    with pytest.raises(ValueError, match=message):
        gym.make_vec(ENV_ID, 4, **kwargs)


def test_bad_actions_and_worker_errors_come_back_as_value_errors():
    env = gym.make_vec(ENV_ID, 3, workers=1)
    try:
        env.reset(seed=0)
        with pytest.raises(ValueError, match=r"action must have shape \(3, 3\)"):
            env.step(np.zeros((2, 3)))
        bad = np.zeros((3, 3))
        bad[1, 0] = np.nan
        with pytest.raises(ValueError, match=r"finite, got NaN or inf for sub-envs \[1\]"):
            env.step(bad)
        with pytest.raises(ValueError, match="unknown reset options"):
            env.reset(options={"bogus": 1})
        with pytest.raises(ValueError, match="list of 3 seeds"):
            env.reset(seed=[1, 2])
        obs, *_ = env.step(np.zeros((3, 3)))  # still usable
        assert obs.shape == (3, 18)
    finally:
        env.close()


def _sleep(env, start, stop, seconds):
    time.sleep(seconds)


def _shard_rows(env, start, stop, offset):
    if offset < 0:
        raise ValueError(f"offset must be >= 0, got {offset}")
    obs, *_ = env.step(np.zeros((env.num_envs, 3)))
    return start + offset, stop + offset, obs


def test_call_runs_a_function_on_every_shard_and_returns_in_order():
    workers = min(2, max_workers())
    env, one = ShardedVectorEnv(5, workers=workers), gym.make_vec(ENV_ID, 5)
    try:
        env.reset(seed=7), one.reset(seed=7)
        env.call_async(_shard_rows, 10)
        answers = env.call_wait()
        assert [(a, b) for a, b, _ in answers] == [(s + 10, t + 10) for s, t in env.bounds]
        obs, *_ = one.step(np.zeros((5, 3)))
        np.testing.assert_array_equal(np.concatenate([o for *_, o in answers]), obs)
        env.call_async(_shard_rows, -1)
        with pytest.raises(ValueError, match="offset must be >= 0, got -1"):
            env.call_wait()
    finally:
        env.close(), one.close()


def test_a_worker_killed_during_a_call_ends_the_wait_with_a_clear_error():
    env = ShardedVectorEnv(4, workers=min(2, max_workers()))
    env.call_async(_sleep, 2.0)
    victim = env._processes[0]
    os.kill(victim.pid, signal.SIGKILL)
    t0 = time.perf_counter()
    with pytest.raises(
        RuntimeError, match=r"worker 0 of \d \(pid \d+, sub-envs 0\.\..*\) died \(exit code -9\)"
    ):
        env.call_wait()
    assert time.perf_counter() - t0 < 10  # the others are stopped: no hang
    assert all(not p.is_alive() for p in env._processes)


def _shard_item(env, start, stop, item, shared):
    return start, item, shared


def test_a_per_shard_argument_gives_each_shard_its_item():
    from graspgym.envs.shards import PerShard

    workers = min(2, max_workers())
    env = ShardedVectorEnv(5, workers=workers)
    try:
        items = PerShard(f"item {k}" for k in range(workers))
        env.call_async(_shard_item, items, "all")
        assert env.call_wait() == [(s, f"item {k}", "all") for k, (s, _) in enumerate(env.bounds)]
        with pytest.raises(ValueError, match=f"a PerShard argument needs {workers} items, got {workers + 1}"):
            env.call_async(_shard_item, PerShard(range(workers + 1)), "all")
        env.call_async(_shard_item, items, "again")  # nothing was sent: the env still answers
        assert [shared for *_, shared in env.call_wait()] == ["again"] * workers
    finally:
        env.close()


def test_a_level_list_is_split_over_the_shards_as_the_one_process_env_reads_it():
    """``options["level"]`` holds one level per reset sub-env: each shard gets its own entries,
    with a reset mask too, and the sharded env gives the one-process env's observations."""
    if max_workers() < 2:
        pytest.skip("needs two cores")
    one = gym.make_vec("graspgym/RandomGrasp-v0", num_envs=4)
    sharded = gym.make_vec("graspgym/RandomGrasp-v0", num_envs=4, workers=2)
    try:
        for options in (
            {"level": [10, 11, 12, 13]},
            {"level": [20, 21], "reset_mask": np.array([1, 0, 0, 1], bool)},
        ):
            a, b = one.reset(seed=0, options=options), sharded.reset(seed=0, options=options)
            np.testing.assert_array_equal(a[0], b[0])
            np.testing.assert_array_equal(a[1]["level"], b[1]["level"])
        with pytest.raises(ValueError, match=r"options\['level'\] must be one level or 4"):
            sharded.reset(options={"level": [1, 2, 3]})
        with pytest.raises(ValueError, match="seed must be an int, None or a list"):
            sharded.reset(seed=True)
    finally:
        sharded.close()

"""Property-based tests of the environments: random valid constructor
arguments (both ids, every planar preset), random and extreme actions, and
resets give finite observations inside the observation space and finite
rewards; invalid arguments and actions raise ``ValueError`` and nothing else.

Domain: ``objective`` any criterion; ``mu`` and ``design_mu`` 0..3;
``safety`` (0, 1]; ``disturbance`` any process, magnitudes 1e-3..1e3 N and
torques up to 1 N m; ``max_force`` 1e-2..1e4 N; ``obs_noise`` 0..2;
``sensor_delay`` 0..4; ``action_mode`` both; ``residual_scale``,
``pos_tol``, ``ang_tol`` 1e-3..2; ``scale`` 1e-3..1 m; ``mass`` 1e-3..1e2 kg;
``gravity`` -50..50 m/s^2; actions in the box, at its corners, and far
outside it (up to 1e30).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import graspgym  # noqa: F401  (registers the ids)
from graspgym.envs.disturbances import PROCESSES
from graspgym.objectives import OBJECTIVES

SETTINGS = dict(deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
PRESETS = {
    "graspgym/ThreeFinger-v0": ["paper"],
    "graspgym/PolygonGrasp-v0": ["four_finger", "two_finger", "paper"],
}


def log_uniform(lo, hi):
    return st.floats(np.log10(lo), np.log10(hi)).map(lambda e: float(10**e))


@st.composite
def env_kwargs(draw):
    env_id = draw(st.sampled_from(sorted(PRESETS)))
    lo = draw(log_uniform(1e-3, 1e3))
    disturbance = {
        "process": draw(st.sampled_from(PROCESSES)),
        "magnitude": (lo, lo * draw(st.floats(1.0, 10.0))),
        "torque": draw(st.floats(0.0, 1.0)),
    }
    kwargs = dict(
        objective=draw(st.sampled_from(OBJECTIVES)),
        mu=draw(st.floats(0.0, 3.0)),
        design_mu=draw(st.none() | st.floats(0.0, 3.0)),
        safety=draw(st.floats(0.01, 1.0)),
        disturbance=disturbance,
        max_force=draw(log_uniform(1e-2, 1e4)),
        obs_noise=draw(st.floats(0.0, 2.0)),
        sensor_delay=draw(st.integers(0, 4)),
        action_mode=draw(st.sampled_from(["absolute", "residual"])),
        residual_scale=draw(log_uniform(1e-3, 2.0)),
        pos_tol=draw(log_uniform(1e-3, 2.0)),
        ang_tol=draw(log_uniform(1e-3, 2.0)),
        grasp=draw(st.sampled_from(PRESETS[env_id])),
        scale=draw(log_uniform(1e-3, 1.0)),
        mass=draw(log_uniform(1e-3, 1e2)),
        gravity=draw(st.floats(-50.0, 50.0)),
    )
    return env_id, kwargs


def actions(n):
    extreme = st.sampled_from([-1e30, -1e3, -1.0, 0.0, 1.0, 1e3, 1e30])
    return st.lists(st.floats(-1.0, 1.0) | extreme, min_size=n, max_size=n).map(
        lambda a: np.array(a, np.float32 if max(map(abs, a)) < 3e38 else np.float64)
    )


def _valid(env, obs) -> None:
    assert obs.dtype == np.float32 and np.all(np.isfinite(obs))
    assert env.observation_space.contains(obs)


@settings(max_examples=100, **SETTINGS)
@given(env_kwargs(), st.data())
def test_random_arguments_and_extreme_actions_give_valid_observations(case, data):
    env_id, kwargs = case
    env = gym.make(env_id, **kwargs)
    obs, info = env.reset(seed=data.draw(st.integers(0, 2**31 - 1)))
    _valid(env, obs)
    n = env.action_space.shape[0]
    for _ in range(25):
        obs, reward, terminated, truncated, info = env.step(data.draw(actions(n)))
        _valid(env, obs)
        assert np.isfinite(reward)
        if terminated or truncated:
            obs, info = env.reset()
            _valid(env, obs)
    env.close()


BAD = [
    ("objective", "l1"),
    ("mu", -0.1),
    ("mu", float("nan")),
    ("design_mu", -1.0),
    ("safety", 0.0),
    ("safety", 1.5),
    ("max_force", 0.0),
    ("max_force", float("inf")),
    ("obs_noise", -1.0),
    ("sensor_delay", 1.5),
    ("sensor_delay", -1),
    ("action_mode", "delta"),
    ("residual_scale", -1.0),
    ("pos_tol", 0.0),
    ("ang_tol", float("nan")),
    ("grasp", "cube_four"),
    ("grasp", "nonsense"),
    ("scale", 0.0),
    ("mass", -1.0),
    ("disturbance", "earthquake"),
    ("disturbance", {"process": "constant", "magnitude": (2.0, 1.0)}),
    ("reward_weights", {"fun": 1.0}),
    ("render_mode", "ascii"),
]


@pytest.mark.parametrize("env_id", sorted(PRESETS))
@pytest.mark.parametrize("name, value", BAD)
def test_invalid_arguments_raise_value_error(env_id, name, value):
    with pytest.raises(ValueError):
        gym.make(env_id, **{name: value})


@pytest.mark.parametrize("action", [[np.nan, 0, 0], [0, np.inf, 0], [0, 0], [[0, 0, 0]]])
def test_invalid_actions_raise_value_error(action):
    env = gym.make("graspgym/ThreeFinger-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError):
        env.step(np.array(action, float))

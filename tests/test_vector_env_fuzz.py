"""Fuzz tests of :class:`graspgym.envs.vector_env.GraspVectorEnv` through its
public API only: the constructor, ``reset`` (int seeds, seed lists with
``None`` entries, ``reset_mask``, the ``disturbance`` option) and ``step``
(actions in the box, far outside it, with NaN or infinite entries, wrongly
shaped or ragged), in each autoreset mode and for every registered id.

Properties: bad input raises ``ValueError`` (one line) and nothing else; good
input never raises (with ``DISABLED``, stepping with an ended sub-env is bad
input); observations, final observations and rewards are finite and inside
their spaces; a rejected call changes nothing: the fuzzed env stays bitwise in
step with a twin that sees only the calls the fuzzed one accepted.

Domain: 1-3 sub-envs, episodes of 1-4 steps (every autoreset path), seeds
0..2**32, action entries any finite float32 or float64, disturbance directions of any finite
angle, magnitudes in (0, 5] N, initial moments up to 0.5 N m, every process.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from graspgym.envs import ENV_IDS, ENV_KWARGS
from graspgym.envs.disturbances import PROCESSES
from graspgym.envs.vector_env import GraspVectorEnv

SETTINGS = dict(deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
MODES = tuple(AutoresetMode)
MAX_ENVS = 3
EPISODE = 4  # max_episode_steps: short episodes reach every autoreset path


@functools.cache
def _twins(env_id: str, mode: AutoresetMode, num_envs: int, max_steps: int) -> tuple:
    """The fuzzed env and its twin (kept across examples: both see the same
    accepted calls, so they stay equal; the first call of an example is a seeded reset)."""
    return tuple(
        GraspVectorEnv(num_envs, max_steps, autoreset_mode=mode, **ENV_KWARGS[env_id]) for _ in range(2)
    )


# -- strategies ------------------------------------------------------------------------
seeds = st.integers(0, 2**32)


def _seed(num_envs: int, allow_none: bool = True):
    lists = st.lists(
        st.one_of(st.none(), seeds) if allow_none else seeds, min_size=num_envs, max_size=num_envs
    )
    return st.one_of(seeds, lists, *([st.none()] if allow_none else []))


@st.composite
def _disturbance(draw) -> dict:
    spec = {}
    if draw(st.booleans()):
        spec["theta"] = draw(st.floats(-1e6, 1e6))
    if draw(st.booleans()):
        spec["magnitude"] = draw(st.floats(0.0, 5.0, exclude_min=True))  # a zero force has no optimum
    if draw(st.booleans()):
        spec["torque"] = draw(st.floats(-0.5, 0.5))
    if draw(st.booleans()):
        spec["process"] = draw(st.sampled_from(PROCESSES))
    return spec


@st.composite
def good_reset(draw, num_envs: int) -> dict:
    options = {}
    if draw(st.booleans()):
        mask = draw(hnp.arrays(np.bool_, num_envs))
        options["reset_mask"] = mask if draw(st.booleans()) else mask.tolist()
    if draw(st.booleans()):
        options["disturbance"] = draw(_disturbance())
    kwargs = {"seed": draw(_seed(num_envs))}
    if options or draw(st.booleans()):
        kwargs["options"] = options
    return kwargs


@st.composite
def bad_reset(draw, num_envs: int) -> dict:
    """Bad arguments ``reset`` checks before it resets anything."""
    kind = draw(st.sampled_from(["mask_shape", "mask_dtype", "seed_count", "option"]))
    kwargs = {"seed": draw(_seed(num_envs))}
    if kind == "mask_shape":  # 1-D: test_a_2d_reset_mask_is_a_one_line_error
        shape = draw(
            hnp.array_shapes(min_dims=0, max_dims=1, min_side=0, max_side=4).filter(
                lambda s: s != (num_envs,)
            )
        )
        kwargs["options"] = {"reset_mask": draw(hnp.arrays(np.bool_, shape))}
    elif kind == "mask_dtype":
        dtype = draw(st.sampled_from([np.int64, np.float64, np.uint8]))
        kwargs["options"] = {"reset_mask": draw(hnp.arrays(dtype, num_envs, elements=st.integers(0, 1)))}
    elif kind == "seed_count":
        count = draw(st.integers(0, MAX_ENVS + 1).filter(lambda k: k != num_envs))
        kwargs["seed"] = draw(st.lists(seeds, min_size=count, max_size=count))
    else:
        name = draw(st.sampled_from(["seed", "mask", "disturbances", "theta", "options"]))
        kwargs["options"] = {name: draw(st.integers())}
    return kwargs


@st.composite
def good_action(draw, num_envs: int, n: int):
    """In the box, or far outside it (clipped to it): float32 or float64 arrays, nested lists, ints."""
    width = draw(st.sampled_from([32, 64]))
    far = st.floats(width=width, allow_nan=False, allow_infinity=False)  # any finite value
    elements = st.one_of(st.floats(-1.0, 1.0, width=width), far)
    a = draw(hnp.arrays(np.float32 if width == 32 else np.float64, (num_envs, n), elements=elements))
    return draw(st.sampled_from([a, a.tolist(), np.clip(a, -1, 1).astype(np.int64)]))


@st.composite
def bad_action(draw, num_envs: int, n: int):
    kind = draw(st.sampled_from(["nonfinite", "shape", "ragged"]))
    if kind == "nonfinite":
        a = draw(hnp.arrays(np.float64, (num_envs, n), elements=st.floats(-1.0, 1.0)))
        k = draw(st.integers(1, a.size))
        where = draw(st.lists(st.integers(0, a.size - 1), min_size=k, max_size=k))
        a.flat[where] = draw(st.sampled_from([np.nan, np.inf, -np.inf]))
        return a if draw(st.booleans()) else a.astype(np.float32)
    if kind == "shape":
        shape = draw(
            hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=5).filter(
                lambda s: s != (num_envs, n)
            )
        )
        return draw(hnp.arrays(np.float32, shape, elements=st.floats(-1.0, 1.0, width=32)))
    rows = [[0.0] * n for _ in range(num_envs)]
    rows[draw(st.integers(0, num_envs - 1))].append(0.0)  # one row too long
    return rows


def calls(num_envs: int, n: int):
    """``(method, kwargs, good)``: a call and whether it is good input."""
    return st.one_of(
        good_action(num_envs, n).map(lambda a: ("step", {"actions": a}, True)),
        good_action(num_envs, n).map(lambda a: ("step", {"actions": a}, True)),
        bad_action(num_envs, n).map(lambda a: ("step", {"actions": a}, False)),
        good_reset(num_envs).map(lambda kw: ("reset", kw, True)),
        bad_reset(num_envs).map(lambda kw: ("reset", kw, False)),
    )


# -- checks ----------------------------------------------------------------------------
def _same(a, b) -> bool:
    """Bitwise-equal outputs: arrays (NaN equal to NaN in floats), nested info dicts, tuples of them."""
    if isinstance(a, tuple):
        return isinstance(b, tuple) and len(a) == len(b) and all(map(_same, a, b))
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and np.array_equal(a, b, equal_nan=a.dtype.kind in "fc")


def _check_valid(venv: GraspVectorEnv, method: str, out: tuple) -> None:
    obs, info = out[0], out[-1]
    assert np.isfinite(obs).all() and venv.observation_space.contains(obs), obs
    if method == "step":
        _, reward, terminated, truncated, _ = out
        assert reward.shape == (venv.num_envs,) and np.isfinite(reward).all(), reward
        assert terminated.dtype == truncated.dtype == np.bool_
    if "final_obs" in info:
        for row in np.flatnonzero(info["_final_obs"]):
            final = info["final_obs"][row]
            assert np.isfinite(final).all() and venv.single_observation_space.contains(final), final


def _rejects(call, *args, **kwargs) -> bool:
    try:
        call(*args, **kwargs)
    except ValueError as exc:
        assert "\n" not in str(exc).strip(), str(exc)
        return True
    return False


# -- the fuzz --------------------------------------------------------------------------
@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("mode", MODES, ids=[m.name for m in MODES])
@settings(max_examples=20, **SETTINGS)
@given(data=st.data())
def test_fuzzed_calls_raise_only_value_error_and_leave_the_state_alone(env_id, mode, data):
    num_envs = data.draw(st.integers(1, MAX_ENVS), label="num_envs")
    fuzzed, twin = _twins(env_id, mode, num_envs, data.draw(st.integers(1, EPISODE), label="episode"))
    n = fuzzed.single_action_space.shape[0]
    start = {"seed": data.draw(_seed(num_envs, allow_none=False), label="first seed")}
    out = fuzzed.reset(**start)
    assert _same(out, twin.reset(**start))
    _check_valid(fuzzed, "reset", out)
    ended = np.zeros(num_envs, dtype=bool)  # DISABLED: the sub-envs that must be reset before a step
    for _ in range(data.draw(st.integers(1, 12), label="calls")):
        method, kwargs, good = data.draw(calls(num_envs, n), label="call")
        if method == "step" and mode == AutoresetMode.DISABLED and ended.any():
            good = False
        try:
            out = getattr(fuzzed, method)(**kwargs)
        except ValueError as exc:
            assert not good, f"{method}({kwargs}) is good input, rejected: {exc}"
            assert "\n" not in str(exc).strip(), str(exc)
            continue
        assert good, f"{method}({kwargs}) is bad input, accepted"
        _check_valid(fuzzed, method, out)
        assert _same(out, getattr(twin, method)(**kwargs)), f"{method}({kwargs}) after a rejected call"
        if method == "step":
            ended |= out[2] | out[3]
        else:
            mask = (kwargs.get("options") or {}).get("reset_mask")
            ended &= False if mask is None else ~np.asarray(mask)


@settings(max_examples=200, **SETTINGS)
@given(
    num_envs=st.one_of(st.integers(-3, 0), st.floats(-1e9, 1e9).filter(lambda x: x != int(x))),
    steps=st.one_of(st.none(), st.integers(1, 5)),
)
def test_bad_num_envs_is_a_value_error_naming_it(num_envs, steps):
    with pytest.raises(ValueError, match="num_envs"):
        GraspVectorEnv(num_envs, steps)


@settings(max_examples=200, **SETTINGS)
@given(steps=st.one_of(st.integers(-3, 0), st.floats(-1e9, 1e9).filter(lambda x: x != int(x))))
def test_bad_max_episode_steps_is_a_value_error_naming_it(steps):
    with pytest.raises(ValueError, match="max_episode_steps"):
        GraspVectorEnv(2, steps)


@settings(max_examples=100, **SETTINGS)
@given(
    mode=st.one_of(st.text(), st.integers(), st.none()).filter(lambda m: m not in [m.value for m in MODES]),
    render=st.one_of(st.text(), st.integers()).filter(lambda r: r != "rgb_array"),
)
def test_bad_autoreset_and_render_modes_are_value_errors_naming_them(mode, render):
    with pytest.raises(ValueError, match="autoreset_mode"):
        GraspVectorEnv(2, autoreset_mode=mode)
    with pytest.raises(ValueError, match="render_mode"):
        GraspVectorEnv(2, render_mode=render)


# -- reset arguments are checked before any sub-env changes ---------------------------------
# Bad seeds and disturbance options raise ValueError before any sub-env is
# reseeded or reset; numpy integer seeds are whole numbers like Python ints.
BAD_INSIDE_RESET = {
    "negative seed": {"seed": -1},
    "negative seed in the list": {"seed": [3, -1]},
    "float seed in the list": {"seed": [3, 0.5]},
    "numpy seeds": {"seed": list(np.arange(2)), "good": True},
    "non-finite theta": {"seed": [3, 4], "options": {"disturbance": {"theta": float("nan")}}},
    "infinite magnitude": {"seed": [3, 4], "options": {"disturbance": {"magnitude": float("inf")}}},
    "zero magnitude": {"seed": [3, 4], "options": {"disturbance": {"magnitude": 0.0}}},
    "unknown disturbance argument": {"seed": [3, 4], "options": {"disturbance": {"bogus": 1.0}}},
    "unknown process": {"seed": [3, 4], "options": {"disturbance": {"process": "gusts"}}},
    "disturbance not a dict": {"seed": [3, 4], "options": {"disturbance": 3}},
}


@pytest.mark.parametrize("case", list(BAD_INSIDE_RESET))
def test_reset_arguments_rejected_inside_reset_leave_the_state_alone(case):
    kwargs = dict(BAD_INSIDE_RESET[case])
    good = kwargs.pop("good", False)
    fuzzed, twin = (GraspVectorEnv(2, EPISODE) for _ in range(2))  # fresh: a failed case corrupts them
    assert _same(fuzzed.reset(seed=0), twin.reset(seed=0))
    if good:
        fuzzed.reset(**kwargs)
        twin.reset(**kwargs)
    else:
        assert _rejects(fuzzed.reset, **kwargs)
    assert _same(fuzzed.reset(), twin.reset())  # unseeded: each sub-env draws from its own generator
    action = np.full((2, fuzzed.single_action_space.shape[0]), 0.3, np.float32)
    assert _same(fuzzed.step(action), twin.step(action))


def test_a_2d_reset_mask_is_a_one_line_error():
    venv = GraspVectorEnv(2)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="reset_mask") as error:
        venv.reset(options={"reset_mask": np.zeros((2, 1), dtype=bool)})
    assert "\n" not in str(error.value)


@pytest.mark.parametrize(
    "name, value",
    [(k, v) for k in ("num_envs", "max_episode_steps") for v in (np.nan, np.inf, "x")],
)
def test_counts_that_int_rejects_are_value_errors_naming_them(name, value):
    with pytest.raises(ValueError, match=name):
        GraspVectorEnv(**{"num_envs": 2, name: value})

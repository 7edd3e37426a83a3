"""Pinned rollouts: fixed seeded rollouts of every registered id, single env
and vector env, hashed (observations, rewards, terminations, truncations and
every info entry), so a refactor of the environments is checked to leave
the MDP bitwise unchanged.

The actions are near the expert's: the reset's or last step's optimal normal
forces as an action, plus Gaussian noise of 0.1 (from a generator of its
own), clipped to the box; residual mode acts with the noise alone. The
hashes depend on the float results of numpy, numba and Chipmunk, so they
are pinned (``tests/data/rollout_hashes.json``) together with those versions and skipped, with the reason, on
others; BLAS rounds differently on different processors (its kernels are
chosen per CPU), so the file holds a set of hashes per machine kind, keyed
by :func:`tests.pinning.machine` (a digest of small BLAS and LAPACK results), and the
first set for any kind it does not name. ``GRASPGYM_PRINT_HASHES=FILE pytest tests/test_rollout_hashes.py``
appends the current hashes to ``FILE`` (to re-pin after an intended MDP change, which
also bumps the id's version).
"""

from __future__ import annotations

import hashlib
import json
import os
from importlib.metadata import version
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import graspgym  # noqa: F401
from graspgym.envs import ENV_IDS

from .pinning import machine

STEPS = 300
PINNED = json.loads((Path(__file__).parent / "data" / "rollout_hashes.json").read_text())
PINNED_VERSIONS = PINNED["versions"]
CASES = [(env_id, {}) for env_id in ENV_IDS] + [
    ("graspgym/ThreeFinger-v0", {"objective": "entropy", "shaping": True}),
    ("graspgym/ThreeFinger-v0", {"objective": "minimax", "action_mode": "residual", "sensor_delay": 2}),
]


def _feed(h, value) -> None:
    """Canonical bytes of an observation, reward or info entry into ``h``."""
    if isinstance(value, dict):
        for k in sorted(value):
            h.update(k.encode())
            _feed(h, value[k])
        return
    a = np.asarray(value)
    if a.dtype.kind in "OUS":
        h.update(repr(a.tolist()).encode())
        return
    h.update(f"{a.dtype.kind}{a.shape}".encode())
    h.update(np.ascontiguousarray(a, dtype=np.float64 if a.dtype.kind == "f" else None).tobytes())


def _action(space, forces, max_force, residual, rng):
    noise = rng.normal(0.0, 0.1, space.shape)
    base = 0.0 if residual else 2.0 * np.nan_to_num(np.asarray(forces, float)) / max_force - 1.0
    return np.clip(base + noise, -1.0, 1.0).astype(np.float32)


def single_hash(env_id: str, kwargs: dict, seed: int = 3) -> str:
    env = gym.make(env_id, **kwargs)
    base = env.unwrapped
    residual = base.action_mode == "residual"
    rng = np.random.default_rng(seed)
    h = hashlib.sha256()
    obs, info = env.reset(seed=seed)
    _feed(h, obs)
    _feed(h, info)
    for _ in range(STEPS):
        a = _action(env.action_space, info["optimal_normal_forces"], base.max_force, residual, rng)
        obs, reward, term, trunc, info = env.step(a)
        for x in (obs, reward, term, trunc, info):
            _feed(h, x)
        if term or trunc:
            obs, info = env.reset()
            _feed(h, obs)
            _feed(h, info)
    env.close()
    return h.hexdigest()


def vector_hash(env_id: str, kwargs: dict, mode: str, seed: int = 5, num_envs: int = 4) -> str:
    venv = gym.make_vec(env_id, num_envs=num_envs, autoreset_mode=mode, **kwargs)
    probe = gym.make(env_id, **kwargs).unwrapped
    residual, max_force = probe.action_mode == "residual", probe.max_force
    rng = np.random.default_rng(seed)
    h = hashlib.sha256()
    obs, info = venv.reset(seed=seed)
    _feed(h, obs)
    _feed(h, info)
    for _ in range(STEPS):
        a = _action(venv.action_space, info["optimal_normal_forces"], max_force, residual, rng)
        out = venv.step(a)
        for x in out:
            _feed(h, x)
        info = out[4]
        if mode == "Disabled" and (out[2] | out[3]).any():
            obs, info = venv.reset(options={"reset_mask": out[2] | out[3]})
            _feed(h, obs)
            _feed(h, info)
    venv.close()
    return h.hexdigest()


HASHES = PINNED.get("machines", {}).get(machine(), PINNED["hashes"])


def _skip_reason() -> str | None:
    have = {name: version(name) for name in PINNED_VERSIONS}
    if have != PINNED_VERSIONS:
        return f"hashes pinned with {PINNED_VERSIONS}, installed {have}"
    return None


def _record(key: str, digest: str) -> None:
    with open(os.environ["GRASPGYM_PRINT_HASHES"], "a") as f:
        f.write(f"        {key!r}: {digest!r},\n")


def _key(kind: str, env_id: str, kwargs: dict) -> str:
    return f"{kind} {env_id} {sorted(kwargs.items())}"


@pytest.mark.parametrize("env_id,kwargs", CASES, ids=[_key("", e, k).strip() for e, k in CASES])
def test_single_env_rollouts_are_pinned(env_id, kwargs):
    if (reason := _skip_reason()) is not None:
        pytest.skip(reason)
    got = single_hash(env_id, kwargs)
    if os.environ.get("GRASPGYM_PRINT_HASHES"):
        _record(_key("single", env_id, kwargs), got)
    assert got == HASHES[_key("single", env_id, kwargs)]


@pytest.mark.parametrize("mode", ["NextStep", "SameStep", "Disabled"])
@pytest.mark.parametrize("env_id,kwargs", CASES, ids=[_key("", e, k).strip() for e, k in CASES])
def test_vector_env_rollouts_are_pinned(env_id, kwargs, mode):
    if (reason := _skip_reason()) is not None:
        pytest.skip(reason)
    got = vector_hash(env_id, kwargs, mode)
    if os.environ.get("GRASPGYM_PRINT_HASHES"):
        _record(_key("vector " + mode, env_id, kwargs), got)
    assert got == HASHES[_key("vector " + mode, env_id, kwargs)]

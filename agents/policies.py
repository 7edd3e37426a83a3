"""Loading any policy by name or path: ``expert``, ``random``, ``squeeze``, a
saved stable-baselines3 model (``.zip``) with its ``.json`` sidecar (the
algorithm, the env arguments it was trained with, training wall time), or an
RLlib checkpoint directory (:mod:`agents.rllib`, needs ray) with its
``checkpoint.json`` sidecar."""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import numpy as np

from .expert import make_baseline

__all__ = ["ALGOS", "BASELINES", "NormalizedPolicy", "load_policy", "sidecar", "policy_env_kwargs"]

BASELINES = ("expert", "random", "squeeze")


def _algos():
    from stable_baselines3 import PPO, SAC, TD3

    return {"ppo": PPO, "sac": SAC, "td3": TD3}


ALGOS = ("ppo", "sac", "td3")


class NormalizedPolicy:
    """A model trained on ``VecNormalize``-d observations, acting on raw ones."""

    def __init__(self, model, normalizer):
        self.model, self.normalizer = model, normalizer

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = self.normalizer.normalize_obs(np.asarray(observation, dtype=np.float32))
        return self.model.predict(obs, state, episode_start, deterministic)


def sidecar(path) -> dict:
    """The metadata written beside a saved model (empty if none)."""
    meta = Path(path).with_suffix(".json")
    return json.loads(meta.read_text()) if meta.exists() else {}


def policy_env_kwargs(spec: str) -> dict:
    """Env arguments a policy needs (its action mode) — empty for baselines."""
    if spec in BASELINES:
        return {}
    return {
        k: v for k, v in sidecar(spec).get("env_kwargs", {}).items() if k in ("action_mode", "residual_scale")
    }


def load_policy(spec: str, env, seed: int = 0):
    """A policy with SB3's ``predict`` for ``spec`` (a baseline name or a model path)."""
    if spec in BASELINES:
        return make_baseline(spec, env, seed)
    path = Path(spec)
    if not path.exists():
        raise ValueError(
            f"policy {spec!r} is neither one of {', '.join(BASELINES)} nor an existing model file"
        )
    if path.is_dir():
        from .rllib import RLlibPolicy

        return RLlibPolicy(path)
    meta = sidecar(path)
    algo = meta.get("algo")
    algos = _algos()
    if algo is not None:
        model = algos[algo].load(path, device="cpu")
        stats = path.with_suffix(".vecnormalize.pkl")
        if meta.get("normalize") and stats.exists():
            with stats.open("rb") as fh:
                return NormalizedPolicy(model, pickle.load(fh))
        return model
    for cls in algos.values():  # no sidecar: try each algorithm
        try:
            return cls.load(path, device="cpu")
        except Exception:  # noqa: BLE001 - the wrong class fails in many ways
            continue
    raise ValueError(f"could not load {spec!r} as a PPO, SAC or TD3 model")

"""Loading any policy by name or path: ``expert``, ``random``, ``squeeze``, a
safe policy (:mod:`agents.safe_policy`: ``P.safetensors`` and its ``P.json``
sidecar, named by its stem ``P`` or either file), or, only when the caller
trusts its source (``trust_pickle=True``, ``--trust-pickle`` on the command
lines), a pickle-based file: a stable-baselines3 model (``.zip``, its
``VecNormalize`` statistics in ``.vecnormalize.pkl``) or an RLlib checkpoint
directory (:mod:`agents.rllib`, needs ray). Unpickling can run any code the
file holds, so without that flag those files are refused before they are
opened (:class:`UntrustedPickle`, a ``ValueError``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .expert import make_baseline
from .memory import FrameStacked
from .safe_policy import _sidecar_file, policy_stem, read_policy, safe_file

__all__ = [
    "ALGOS",
    "BASELINES",
    "NormalizedPolicy",
    "raw_policy",
    "UntrustedPickle",
    "load_policy",
    "sidecar",
    "policy_env_kwargs",
    "TRUST_FLAG",
    "has_policy",
]

BASELINES = ("expert", "random", "squeeze")
TRUST_FLAG = "--trust-pickle"


def _algos():
    from stable_baselines3 import PPO, SAC, TD3

    algos = {"ppo": PPO, "sac": SAC, "td3": TD3}
    try:
        from sb3_contrib import RecurrentPPO
    except ImportError:  # sb3-contrib comes with the rl extra
        return algos
    return {**algos, "recurrent_ppo": RecurrentPPO}


ALGOS = ("ppo", "sac", "td3", "recurrent_ppo")


class UntrustedPickle(ValueError):
    """A pickle-based policy file asked for without ``trust_pickle``."""


class NormalizedPolicy:
    """A model trained on ``VecNormalize``-d observations, acting on raw ones."""

    def __init__(self, model, normalizer):
        self.model, self.normalizer = model, normalizer
        self.observation_space = getattr(model, "observation_space", None)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = self.normalizer.normalize_obs(np.asarray(observation, dtype=np.float32))
        return self.model.predict(obs, state, episode_start, deterministic)


def raw_policy(model, normalizer=None, frame_stack: int = 1):
    """``model`` (trained on ``VecFrameStack(frame_stack)``-ed observations,
    ``VecNormalize``-d by ``normalizer`` or None) acting on raw observations."""
    acting = NormalizedPolicy(model, normalizer) if normalizer is not None else model
    return FrameStacked(acting, frame_stack) if frame_stack > 1 else acting


def resolve(spec: str) -> str:
    """``spec`` itself, or the installed shipped policy of that bare name
    (``norm``, ``random_grasp``, ``scratch/ppo_norm``) when no file of it is here."""
    local = Path(spec).exists() or safe_file(spec).is_file() or Path(spec + ".zip").is_file()
    if spec in BASELINES or Path(spec).suffix or local:
        return spec
    from .assets import shipped_policy

    try:
        return str(shipped_policy(spec))
    except FileNotFoundError:
        return spec


def sidecar(path) -> dict:
    """The JSON metadata beside a saved policy (empty if none; ``ValueError`` naming
    the file if it is not a JSON object)."""
    meta = _sidecar_file(resolve(str(path)))
    if not meta.is_file():
        return {}
    try:
        data = json.loads(meta.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{meta} is not JSON ({exc})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{meta} must hold a JSON object, got {type(data).__name__}")
    return data


def policy_env_kwargs(spec: str) -> dict:
    """Env arguments a policy needs (its action mode) — empty for baselines."""
    if spec in BASELINES:
        return {}
    return {
        k: v for k, v in sidecar(spec).get("env_kwargs", {}).items() if k in ("action_mode", "residual_scale")
    }


def has_policy(path) -> bool:
    """Whether a safe policy or an SB3 zip is at the stem of ``path``."""
    stem = policy_stem(path)
    return safe_file(stem).is_file() or (stem.parent / (stem.name + ".zip")).is_file()


def _refuse(spec: str, what: str, trust_pickle: bool) -> None:
    if trust_pickle:
        return
    safe = safe_file(spec)
    hint = f"; the safe policy {policy_stem(spec)} loads without it" if safe.is_file() else ""
    raise UntrustedPickle(
        f"policy {spec!r} is {what}, and unpickling it can run code: pass {TRUST_FLAG} "
        f"(trust_pickle=True) only if you trust its source{hint}"
    )


def load_policy(spec: str, env, seed: int = 0, trust_pickle: bool = False):
    """A policy with SB3's ``predict`` for ``spec`` (a baseline name or a policy path)."""
    if spec in BASELINES:
        return make_baseline(spec, env, seed)
    path = Path(resolve(spec))
    if path.suffix != ".zip" and safe_file(path).is_file():
        return read_policy(path, seed)
    if path.is_dir():
        from .rllib import RLlibPolicy, is_checkpoint

        if not is_checkpoint(path):
            raise ValueError(f"{spec!r} is not an RLlib checkpoint directory (no rllib_checkpoint.json)")
        _refuse(spec, "an RLlib checkpoint (pickled)", trust_pickle)
        return RLlibPolicy(path)
    if path.suffix == ".pkl":
        _refuse(spec, "a pickle", trust_pickle)
        raise ValueError(f"policy {spec!r} is normalization statistics, not a policy: name the model")
    pickled = path if path.suffix == ".zip" else policy_stem(path).parent / (policy_stem(path).name + ".zip")
    if not pickled.is_file():
        raise ValueError(
            f"policy {spec!r} is neither one of {', '.join(BASELINES)}, a shipped policy's name "
            f"nor an existing policy (a safe {safe_file(path).name} or an SB3 .zip)"
        )
    _refuse(spec, "a stable-baselines3 zip (its data is cloudpickled)", trust_pickle)
    return _load_sb3(str(pickled), spec)


def _load_sb3(path: str, spec: str):
    import pickle

    meta = sidecar(path)
    algo = meta.get("algo")
    algos = _algos()
    if algo is not None:
        if algo not in algos:
            raise ValueError(f"policy {spec!r} is a {algo!r} model (sidecar); loadable: {', '.join(ALGOS)}")
        try:
            model = algos[algo].load(path, device="cpu")
        except Exception as exc:  # noqa: BLE001 - a corrupt or foreign file fails in many ways
            raise ValueError(f"could not load {spec!r} as a {algo.upper()} model ({exc})") from None
        k = int(meta.get("frame_stack") or (meta.get("policy") or {}).get("frame_stack") or 1)
        stats, normalizer = Path(path).with_suffix(".vecnormalize.pkl"), None
        if meta.get("normalize") and stats.exists():
            with stats.open("rb") as fh:
                normalizer = pickle.load(fh)
        return raw_policy(model, normalizer, k)
    for cls in algos.values():  # no sidecar: try each algorithm
        try:
            return cls.load(path, device="cpu")
        except Exception:  # noqa: BLE001 - the wrong class fails in many ways
            continue
    raise ValueError(f"could not load {spec!r} as a PPO, SAC, TD3 or RecurrentPPO model")

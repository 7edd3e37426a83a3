"""The safe policy format: a policy file that cannot run code when it is loaded.

A policy at stem ``P`` is two files: ``P.safetensors`` (the actor's weights,
read by :mod:`safetensors`, which holds tensors and nothing else) and the
JSON sidecar ``P.json`` (training's metadata; its ``"policy"`` entry holds
everything else: format, algorithm, architecture, action box, observation
normalization statistics, frame stack, recurrent cell, env id and arguments,
action mode).
Nothing in either file names code to import: the activation is looked up in
a fixed table, the layers are ``Linear`` layers read in order.

The deterministic action of an observation ``o``::

    o = [o_{t-k+1}, ..., o_t]                                     (frame_stack k > 1: agents.memory)
    x = clip((o - mean) / sqrt(var + eps), -clip_obs, clip_obs)   (float64, then float32; if normalized)
    x, (h, c) = LSTM(x, (1 - episode_start) (h, c))                (recurrent: RecurrentPPO's actor LSTM)
    h = act(W_1 x + b_1), ..., y = W_k h + b_k
    a = clip(y, low, high)                                        (squash false: PPO's Gaussian mean)
    a = low + (tanh(y) + 1) / 2 (high - low)                      (squash true: SAC, TD3)

which is stable-baselines3's ``predict(o, deterministic=True)`` for an
``MlpPolicy`` (sb3-contrib's ``MlpLstmPolicy``: the state ``(h, c)`` goes in
and out of ``predict`` as SB3's ``state``, zeros when None), with
``VecFrameStack`` and ``VecNormalize``'s ``normalize_obs`` before it,
bitwise: the same torch operations in the same order. The sidecar's
``frame_stack`` is ``k``, its ``recurrent`` ``{"cell": "lstm",
"hidden_size", "num_layers"}`` or null; the LSTM's weights are the
``lstm.*`` tensors, named as torch's ``nn.LSTM`` names them. Stochastic
actions add ``exp(log_std) * N(0, 1)`` to ``y`` (before ``tanh`` when squashed).

:func:`from_sb3` exports a stable-baselines3 model, :func:`write_policy`
writes any MLP actor (the fast PPO's too), :func:`read_policy` loads one.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from .memory import FrameStack

__all__ = [
    "FORMAT",
    "SafePolicy",
    "normalize",
    "policy_stem",
    "safe_file",
    "write_policy",
    "policy_parts",
    "write_sidecar",
    "from_sb3",
    "read_policy",
    "main",
]

FORMAT = "graspgym-policy/1"
ACTIVATIONS = ("tanh", "relu")
SUFFIXES = (".safetensors", ".json", ".zip")


def normalize(obs: np.ndarray, mean, var, epsilon: float, clip: float) -> np.ndarray:
    """``clip((obs - mean) / sqrt(var + epsilon), -clip, clip)`` (in the statistics' float64), as float32:
    the format's observation normalization, which training and loading share."""
    return np.clip((obs - mean) / np.sqrt(var + epsilon), -clip, clip).astype(np.float32)


def policy_stem(path) -> Path:
    """``P`` for ``P``, ``P.safetensors``, ``P.json`` and ``P.zip``."""
    path = Path(path)
    return path.with_suffix("") if path.suffix in SUFFIXES else path


def safe_file(path) -> Path:
    """``P.safetensors`` of the stem of ``path``."""
    stem = policy_stem(path)
    return stem.parent / (stem.name + ".safetensors")


def _sidecar_file(path) -> Path:
    stem = policy_stem(path)
    return stem.parent / (stem.name + ".json")


def _write_atomic(path: Path, write) -> None:
    tmp = path.parent / (path.name + ".tmp")
    write(tmp)
    os.replace(tmp, path)


def write_sidecar(path, meta: dict) -> Path:
    """Write ``meta`` as the JSON sidecar of the stem of ``path`` (atomically), keeping
    the ``"policy"`` entry already there unless ``meta`` has one."""
    file = _sidecar_file(path)
    file.parent.mkdir(parents=True, exist_ok=True)
    if "policy" not in meta and file.is_file():
        old = json.loads(file.read_text()).get("policy")
        meta = {**meta, **({"policy": old} if old is not None else {})}
    text = json.dumps(meta, indent=2, default=str)
    _write_atomic(file, lambda p: p.write_text(text))
    return file


def write_policy(path, layers, **spec) -> Path:
    """Write the safe policy at the stem of ``path`` (:func:`policy_parts`'s
    arguments, ``meta`` the rest of the sidecar). Returns the ``.safetensors`` path."""
    from safetensors.torch import save_file

    meta = spec.pop("meta", None)
    spec, tensors = policy_parts(layers, **spec)
    weights = safe_file(path)
    weights.parent.mkdir(parents=True, exist_ok=True)

    def write(tmp: Path) -> None:
        save_file(tensors, str(tmp), metadata={"format": FORMAT})
        tmp.chmod(0o644)

    _write_atomic(weights, write)
    write_sidecar(path, {**(meta or {}), "policy": {**spec, "weights": weights.name}})
    return weights


def policy_parts(
    layers,
    *,
    algo: str,
    activation: str,
    squash: bool,
    action_low,
    action_high,
    obs_shape,
    env_id: str,
    env_kwargs: dict,
    obs_norm: dict | None = None,
    log_std=None,
    frame_stack: int = 1,
    lstm: dict | None = None,
) -> tuple[dict, dict]:
    """The sidecar's ``"policy"`` entry (but its ``weights`` file name) and the
    tensors of a policy: ``layers`` a list of ``(W, b)`` (``W`` of shape (out,
    in)) applied in order with ``activation`` between them; ``obs_norm``
    ``{"mean", "var", "epsilon", "clip"}`` or None; ``lstm`` ``{"hidden_size",
    "num_layers", "weights": {name: tensor}}`` (torch's ``nn.LSTM`` state dict)
    before them, or None. ``SafePolicy(*policy_parts(...))`` is the policy
    :func:`write_policy` writes, without the files."""
    import torch

    if activation not in ACTIVATIONS:
        raise ValueError(f"activation must be one of {', '.join(ACTIVATIONS)}, got {activation!r}")
    tensors = {}
    for i, (W, b) in enumerate(layers):
        tensors[f"layers.{i}.weight"] = torch.as_tensor(W, dtype=torch.float32).detach().clone().contiguous()
        tensors[f"layers.{i}.bias"] = torch.as_tensor(b, dtype=torch.float32).detach().clone().contiguous()
    recurrent = None
    if lstm is not None:
        recurrent = {
            "cell": "lstm",
            "hidden_size": int(lstm["hidden_size"]),
            "num_layers": int(lstm["num_layers"]),
        }
        for name, t in lstm["weights"].items():
            tensors[f"lstm.{name}"] = torch.as_tensor(t, dtype=torch.float32).detach().clone().contiguous()
    if log_std is not None:
        tensors["log_std"] = torch.as_tensor(log_std, dtype=torch.float32).detach().clone().contiguous()
    norm = None
    if obs_norm is not None:
        norm = {
            "mean": [float(v) for v in np.ravel(obs_norm["mean"])],
            "var": [float(v) for v in np.ravel(obs_norm["var"])],
            "epsilon": float(obs_norm["epsilon"]),
            "clip": float(obs_norm["clip"]),
        }
    env_kwargs = dict(env_kwargs)
    spec = {
        "format": FORMAT,
        "algo": algo,
        "layers": len(layers),
        "activation": activation,
        "squash": bool(squash),
        "obs_shape": [int(s) for s in obs_shape],
        "action_low": [float(v) for v in np.ravel(action_low)],
        "action_high": [float(v) for v in np.ravel(action_high)],
        "obs_norm": norm,
        "frame_stack": int(frame_stack),
        "recurrent": recurrent,
        "env_id": env_id,
        "env_kwargs": env_kwargs,
        "action_mode": env_kwargs.get("action_mode", "absolute"),
    }
    return spec, tensors


def _sb3_lstm(model) -> dict | None:
    """The actor LSTM of an sb3-contrib ``MlpLstmPolicy`` (``write_policy``'s ``lstm``), or None."""
    lstm = getattr(model.policy, "lstm_actor", None)
    if lstm is None:
        return None
    if lstm.batch_first or lstm.bidirectional or lstm.proj_size or not lstm.bias:
        raise ValueError("cannot export the LSTM: only unidirectional, biased, unprojected cells")
    return {"hidden_size": lstm.hidden_size, "num_layers": lstm.num_layers, "weights": lstm.state_dict()}


def _sb3_layers(model) -> tuple[list, str, bool, object]:
    """The actor of an SB3 ``MlpPolicy`` as (layers, activation, squash, log_std)."""
    import torch.nn as nn

    policy = model.policy
    name = type(policy).__name__
    if hasattr(policy, "mlp_extractor"):  # PPO (and A2C): policy_net, then action_net
        modules = [*policy.mlp_extractor.policy_net, policy.action_net]
        log_std, squash = policy.log_std, False
    elif hasattr(policy, "actor") and hasattr(policy.actor, "latent_pi"):  # SAC
        modules = [*policy.actor.latent_pi, policy.actor.mu]
        log_std, squash = None, True
    elif hasattr(policy, "actor") and hasattr(policy.actor, "mu"):  # TD3: mu ends in Tanh
        modules = list(policy.actor.mu)
        if not isinstance(modules[-1], nn.Tanh):
            raise ValueError(f"{name}: expected the TD3 actor to end in Tanh")
        modules, log_std, squash = modules[:-1], None, True
    else:
        raise ValueError(f"cannot export a {name}: only PPO, RecurrentPPO, SAC and TD3 MlpPolicy actors")
    if type(getattr(policy, "actor", policy).features_extractor).__name__ != "FlattenExtractor":
        raise ValueError(f"cannot export {name}: its features extractor is not a FlattenExtractor")
    linear = [m for m in modules if isinstance(m, nn.Linear)]
    acts = {type(m).__name__ for m in modules if not isinstance(m, nn.Linear)}
    table = {"Tanh": "tanh", "ReLU": "relu"}
    if len(acts) > 1 or not acts <= set(table):
        raise ValueError(f"cannot export {name}: activations {sorted(acts)} (loadable: Tanh, ReLU)")
    for k, m in enumerate(modules):  # Linear, act, Linear, act, ..., Linear
        if isinstance(m, nn.Linear) != (k % 2 == 0):
            raise ValueError(f"cannot export {name}: its actor is not alternating Linear and activation")
    activation = table[acts.pop()] if acts else "tanh"
    layers = [(m.weight, m.bias) for m in linear]
    return layers, activation, squash, log_std


def from_sb3(
    path, model, normalizer=None, *, env_id: str, env_kwargs: dict, frame_stack: int = 1, meta=None
) -> Path:
    """Export the SB3 ``model`` (PPO, SAC or TD3 ``MlpPolicy``, RecurrentPPO
    ``MlpLstmPolicy``) trained on ``VecFrameStack(frame_stack)`` under
    ``VecNormalize`` (``normalizer``, or None) as the safe policy at ``path``'s stem."""
    layers, activation, squash, log_std = _sb3_layers(model)
    lstm = _sb3_lstm(model)
    norm = None
    if normalizer is not None and normalizer.norm_obs:
        rms = normalizer.obs_rms
        norm = {"mean": rms.mean, "var": rms.var, "epsilon": normalizer.epsilon, "clip": normalizer.clip_obs}
    space = model.action_space
    obs_shape = model.observation_space.shape
    if frame_stack > 1:  # VecFrameStack concatenates along the last axis
        obs_shape = (*obs_shape[:-1], obs_shape[-1] // frame_stack)
    return write_policy(
        path,
        layers,
        algo="recurrent_ppo" if lstm is not None else type(model).__name__.lower(),
        activation=activation,
        squash=squash,
        action_low=space.low,
        action_high=space.high,
        obs_shape=obs_shape,
        env_id=env_id,
        env_kwargs=env_kwargs,
        obs_norm=norm,
        log_std=None if log_std is None else log_std.detach(),
        frame_stack=frame_stack,
        lstm=lstm,
        meta=meta,
    )


class SafePolicy:
    """A policy read from the safe format, with SB3's ``predict`` (module docstring)."""

    def __init__(self, spec: dict, tensors: dict, seed: int = 0):
        import gymnasium as gym
        import torch

        self.spec = spec
        if not isinstance(spec["squash"], bool):
            raise ValueError(f"squash must be true or false, got {spec['squash']!r}")
        self.net = _mlp(spec, tensors)
        self.log_std = tensors.get("log_std")
        self.low = np.asarray(spec["action_low"], dtype=np.float32)
        self.high = np.asarray(spec["action_high"], dtype=np.float32)
        n_out = self.net[-1].out_features
        if self.low.shape != (n_out,) or self.high.shape != (n_out,) or not np.all(self.low <= self.high):
            raise ValueError(
                f"action_low and action_high must be {n_out} numbers, low <= high, as the last layer gives;"
                f" got {spec['action_low']!r} and {spec['action_high']!r}"
            )
        shape = tuple(spec["obs_shape"])
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape, np.float32)
        self.action_space = gym.spaces.Box(self.low, self.high, dtype=np.float32)
        self.frame_stack = int(spec.get("frame_stack", 1))
        size = int(np.prod(shape)) * self.frame_stack  # the inputs of one decision
        self._norm = _norm_of(spec.get("obs_norm"), size)
        self._stack = FrameStack(self.frame_stack)
        self._generator = torch.Generator().manual_seed(int(seed))
        self.lstm = _lstm(spec.get("recurrent"), tensors, self.net[0].in_features)
        n_in = self.net[0].in_features if self.lstm is None else self.lstm.input_size
        if n_in != size:
            raise ValueError(
                f"policy weights take {n_in} inputs, its spec says {shape} x frame stack {self.frame_stack}"
            )

    def _recur(self, x, state, episode_start):
        """RecurrentPPO's actor LSTM over one step of the rows ``x``: (features, new state)."""
        import torch

        n, shape = x.shape[0], (self.lstm.num_layers, x.shape[0], self.lstm.hidden_size)
        h, c = (np.zeros(shape, np.float32),) * 2 if state is None else state
        h, c = (
            torch.as_tensor(np.asarray(h), dtype=torch.float32),
            torch.as_tensor(np.asarray(c), dtype=torch.float32),
        )
        start = np.zeros(n) if episode_start is None else np.broadcast_to(np.asarray(episode_start), (n,))
        keep = (1.0 - torch.tensor(start, dtype=torch.float32)).view(1, n, 1)
        y, (h, c) = self.lstm(x.unsqueeze(0), (keep * h, keep * c))
        return y[0], (h.numpy(), c.numpy())

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        import torch

        obs = np.asarray(observation, dtype=np.float32)
        shape = self.observation_space.shape
        single = obs.shape == shape
        if not single and obs.shape[1:] != shape:
            raise ValueError(f"observation must have shape {shape} or (N, *{shape}), got {obs.shape}")
        obs = self._stack.push(obs.reshape(-1, *shape), episode_start)
        if self._norm is not None:
            obs = normalize(obs, *self._norm)
        with torch.no_grad():
            x = torch.as_tensor(obs)
            if self.lstm is not None:
                x, state = self._recur(x, state, episode_start)
            y = self.net(x)
            if not deterministic and self.log_std is not None:
                noise = torch.randn(y.shape, generator=self._generator)
                y = y + torch.exp(self.log_std) * noise
            if self.spec["squash"]:
                y = torch.tanh(y)
        a = y.numpy().reshape(-1, *self.low.shape)
        if self.spec["squash"]:
            a = self.low + (0.5 * (a + 1.0) * (self.high - self.low))
        else:
            a = np.clip(a, self.low, self.high)
        return (a[0] if single else a), state


def _mlp(spec: dict, tensors: dict):
    """The actor's ``Linear`` layers ``layers.i.*``, ``activation`` between them, checked to chain."""
    import torch
    import torch.nn as nn

    act = {"tanh": nn.Tanh, "relu": nn.ReLU}[spec["activation"]]
    layers = spec["layers"]
    if type(layers) is not int or layers < 1:
        raise ValueError(f"layers must be a whole number >= 1, got {layers!r}")
    modules = []
    for i in range(layers):
        W, b = tensors[f"layers.{i}.weight"], tensors[f"layers.{i}.bias"]
        if W.ndim != 2 or b.shape != (W.shape[0],) or (i and W.shape[1] != modules[-2].out_features):
            raise ValueError(f"layer {i}: weight {tuple(W.shape)} and bias {tuple(b.shape)} do not chain")
        linear = nn.Linear(W.shape[1], W.shape[0])
        with torch.no_grad():
            linear.weight.copy_(W)
            linear.bias.copy_(b)
        modules += [linear] + ([act()] if i < layers - 1 else [])
    return nn.Sequential(*modules).eval()


def _norm_of(norm: dict | None, size: int) -> tuple | None:
    """``obs_norm``'s ``(mean, var, epsilon, clip)``, checked to hold ``size`` statistics, or None."""
    if norm is None:
        return None
    mean, var = np.asarray(norm["mean"], dtype=float), np.asarray(norm["var"], dtype=float)
    if mean.shape != (size,) or var.shape != (size,) or not np.all(var >= 0):
        raise ValueError(f"obs_norm's mean and var must be {size} numbers (var >= 0), one per input")
    return mean, var, float(norm["epsilon"]), float(norm["clip"])


def _lstm(recurrent, tensors: dict, n_out: int):
    """RecurrentPPO's actor LSTM from the ``lstm.*`` tensors (None without one), giving ``n_out``."""
    if recurrent is None:
        return None
    import torch.nn as nn

    if not isinstance(recurrent, dict) or recurrent.get("cell") != "lstm":
        raise ValueError(f"recurrent must be null or {{'cell': 'lstm', ...}}, got {recurrent!r}")
    weights = {k[len("lstm.") :]: v for k, v in tensors.items() if k.startswith("lstm.")}
    hidden, n_layers = int(recurrent["hidden_size"]), int(recurrent["num_layers"])
    lstm = nn.LSTM(weights["weight_ih_l0"].shape[1], hidden, n_layers).eval()
    lstm.load_state_dict(weights)
    if n_out != hidden:
        raise ValueError(f"policy layers take {n_out} inputs, its LSTM gives {hidden}")
    return lstm


def read_policy(path, seed: int = 0) -> SafePolicy:
    """The safe policy at ``path``'s stem (``ValueError`` if it is missing or malformed)."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    weights, meta = safe_file(path), _sidecar_file(path)
    if not weights.is_file():
        raise ValueError(f"no safe policy {weights}")
    if not meta.is_file():
        raise ValueError(f"safe policy {weights} has no sidecar {meta}")
    try:
        spec = json.loads(meta.read_text())["policy"]
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError) as exc:
        raise ValueError(f"{meta} has no readable 'policy' entry ({exc!r})") from None
    if not isinstance(spec, dict) or spec.get("format") != FORMAT:
        got = spec.get("format") if isinstance(spec, dict) else spec
        raise ValueError(f"{meta}: policy format must be {FORMAT!r}, got {got!r}")
    if spec.get("activation") not in ACTIVATIONS:
        raise ValueError(f"{meta}: activation must be one of {ACTIVATIONS}, got {spec.get('activation')!r}")
    try:
        tensors = load_file(str(weights))
        return SafePolicy(spec, tensors, seed)
    except (SafetensorError, KeyError, RuntimeError, TypeError, ValueError, AttributeError, IndexError) as e:
        raise ValueError(f"could not read safe policy {weights} with {meta.name} ({e!r})") from None


def main(argv=None) -> int:
    """``python -m agents.safe_policy --trust-pickle MODEL.zip ...``: convert SB3 zips."""
    import sys

    from .cli import Parser, fail
    from .policies import load_policy, sidecar

    p = Parser(prog="python -m agents.safe_policy", description="convert SB3 zips to the safe format")
    p.add_argument("models", nargs="+", help="SB3 .zip files (with their .json sidecars)")
    p.add_argument("--trust-pickle", action="store_true", help="required: SB3 zips are unpickled")
    args = p.parse_args(argv)
    if not args.trust_pickle:
        fail(p.prog, "converting unpickles the SB3 zips: pass --trust-pickle if you trust their source")
    from .memory import FrameStacked
    from .policies import NormalizedPolicy

    for model_path in args.models:
        try:
            if not _sidecar_file(model_path).is_file():  # without it: no normalizer, env or stack
                raise ValueError(
                    f"{model_path} has no sidecar {_sidecar_file(model_path)}, which training writes"
                )
            meta = sidecar(model_path)
            loaded = load_policy(str(model_path), None, trust_pickle=True)
        except ValueError as exc:
            fail(p.prog, exc)
        loaded = loaded.policy if isinstance(loaded, FrameStacked) else loaded  # the stack goes in the spec
        model, normalizer = (
            (loaded.model, loaded.normalizer) if isinstance(loaded, NormalizedPolicy) else (loaded, None)
        )
        stack = int(meta.get("frame_stack") or (meta.get("hyperparams") or {}).get("frame_stack") or 1)
        env_id = meta.get("env_id", "graspgym/ThreeFinger-v0")
        kwargs = meta.get("env_kwargs", {})
        out = from_sb3(
            model_path, model, normalizer, env_id=env_id, env_kwargs=kwargs, frame_stack=stack, meta=meta
        )
        print(f"wrote {out} and the 'policy' entry of {_sidecar_file(model_path)}", file=sys.stdout)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Checkpoints of a stable-baselines3 run (:mod:`agents.checkpoint`'s format):
every state dict SB3 itself saves (``model._get_torch_save_params()``: the
policy, its optimizers, SAC's entropy coefficient), the ``VecNormalize``
statistics, the replay buffer's filled rows (SAC, TD3), the step and update
counters and torch's and NumPy's global generator states; RecurrentPPO's (its LSTMs
are in the policy's state dict) and frame-stacked runs (the stack is in the
env) need nothing more. Not kept: the envs' episodes (a resumed run starts
new ones, with zero LSTM states and empty frame stacks) and the replay
buffer's unfilled rows."""

from __future__ import annotations

import numpy as np

from . import checkpoint

__all__ = ["save_sb3", "load_sb3", "checkpoint_callback"]

REPLAY = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


def _parts(model) -> tuple[list[str], list[str]]:
    """The state dicts' and the other tensors' attribute paths, as SB3's ``save`` finds them."""
    return model._get_torch_save_params()


def _get(model, name: str):
    obj = model
    for part in name.split("."):
        obj = getattr(obj, part)
    return obj


def save_sb3(folder, model, normalizer, state: dict) -> None:
    """Checkpoint ``model`` (and its ``normalizer``) with the JSON ``state`` into ``folder``."""
    import torch

    names, extra = _parts(model)
    tensors, rest = {}, {"optimizers": {}}
    for name in names:
        obj = _get(model, name)
        if isinstance(obj, torch.optim.Optimizer):
            t, r = checkpoint.optimizer_tensors(f"optim:{name}", obj)
            tensors.update(t)
            rest["optimizers"][name] = r
        else:
            tensors.update({f"module:{name}.{k}": v for k, v in obj.state_dict().items()})
    tensors.update({f"tensor:{name}": _get(model, name) for name in extra})
    tensors["torch_rng"] = torch.get_rng_state()
    kind, keys, pos, has_gauss, cached = np.random.get_state()  # noqa: NPY002 - SB3 samples from it
    tensors["numpy_rng"] = keys
    rest["numpy_rng"] = [kind, int(pos), int(has_gauss), float(cached)]
    if normalizer is not None:
        rest["obs_rms"] = {"mean": normalizer.obs_rms.mean, "var": normalizer.obs_rms.var}
        rest["obs_rms"]["count"] = float(normalizer.obs_rms.count)
    buffer = getattr(model, "replay_buffer", None)
    if buffer is not None:
        n = buffer.buffer_size if buffer.full else buffer.pos
        for key in REPLAY:
            if getattr(buffer, key, None) is not None:
                tensors[f"replay:{key}"] = np.ascontiguousarray(getattr(buffer, key)[:n])
        rest["replay"] = {"pos": int(buffer.pos), "full": bool(buffer.full)}
    rest["counters"] = {"num_timesteps": int(model.num_timesteps), "n_updates": int(model._n_updates)}
    checkpoint.save(folder, tensors, {**state, "sb3": rest})


def load_sb3(tensors: dict, rest: dict, model, normalizer) -> None:
    """Put a checkpoint's ``tensors`` and ``sb3`` entry ``rest`` into a freshly made ``model``."""
    import torch

    names, extra = _parts(model)
    for name in names:
        obj = _get(model, name)
        if isinstance(obj, torch.optim.Optimizer):
            checkpoint.load_optimizer(f"optim:{name}", obj, tensors, rest["optimizers"][name])
        else:
            head = f"module:{name}."
            obj.load_state_dict({k[len(head) :]: v for k, v in tensors.items() if k.startswith(head)})
    with torch.no_grad():
        for name in extra:
            _get(model, name).copy_(tensors[f"tensor:{name}"])
    torch.set_rng_state(tensors["torch_rng"])
    kind, pos, has_gauss, cached = rest["numpy_rng"]
    np.random.set_state((kind, tensors["numpy_rng"].numpy(), pos, has_gauss, cached))  # noqa: NPY002
    if normalizer is not None and "obs_rms" in rest:
        normalizer.obs_rms.mean = np.asarray(rest["obs_rms"]["mean"], dtype=np.float64)
        normalizer.obs_rms.var = np.asarray(rest["obs_rms"]["var"], dtype=np.float64)
        normalizer.obs_rms.count = rest["obs_rms"]["count"]
    buffer = getattr(model, "replay_buffer", None)
    if buffer is not None and "replay" in rest:
        for key in REPLAY:
            if f"replay:{key}" in tensors:
                rows = tensors[f"replay:{key}"].numpy()
                getattr(buffer, key)[: len(rows)] = rows
        buffer.pos, buffer.full = rest["replay"]["pos"], rest["replay"]["full"]
    model.num_timesteps = rest["counters"]["num_timesteps"]
    model._n_updates = rest["counters"]["n_updates"]


def checkpoint_callback(every: int, start: int, save):
    """An SB3 callback calling ``save()`` each time ``num_timesteps`` passes a
    multiple of ``every`` after ``start``."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Checkpoint(BaseCallback):
        def __init__(self):
            super().__init__()
            self.next = (start // every + 1) * every

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next:
                self.next = (self.num_timesteps // every + 1) * every
                save()
            return True

    return Checkpoint()

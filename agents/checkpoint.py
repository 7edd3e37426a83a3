"""Training checkpoints that load without running code: a folder ``P.checkpoint/``
(beside the policy ``P``) holding ``state.safetensors`` (tensors and arrays:
network weights, optimizer moments, random generator states, replay buffers)
and ``state.json`` (everything else). A checkpoint is written to a temporary
folder ``P.checkpoint.tmp`` (``state.json`` last) and swapped in whole through
``P.checkpoint.old``, so a run killed at any moment leaves a complete one:
:func:`load` reads ``P.checkpoint``, or, where a kill fell between the two
renames of the swap, the newer of the complete ``.tmp`` and ``.old``. A
checkpoint that does not read is a ``ValueError`` naming its folder."""

from __future__ import annotations

import functools
import json
import os
import shutil
from pathlib import Path

import numpy as np

__all__ = [
    "checkpoint_dir", "save", "exists", "load", "reading",
    "optimizer_tensors", "load_optimizer", "check_same_run",
]  # fmt: skip


def checkpoint_dir(out) -> Path:
    """``P.checkpoint/`` of the stem ``P`` of ``out``."""
    from .safe_policy import policy_stem

    stem = policy_stem(out)
    return stem.parent / (stem.name + ".checkpoint")


def save(folder: Path, tensors: dict, state: dict) -> None:
    """Write ``tensors`` (torch tensors or NumPy arrays) and the JSON ``state``."""
    import torch
    from safetensors.torch import save_file

    tmp, old = folder.parent / (folder.name + ".tmp"), folder.parent / (folder.name + ".old")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    flat = {k: torch.as_tensor(v).detach().clone().contiguous() for k, v in tensors.items()}
    save_file(flat, str(tmp / "state.safetensors"))
    (tmp / "state.json").write_text(json.dumps(state, default=_json_default))
    shutil.rmtree(old, ignore_errors=True)
    if folder.exists():
        os.replace(folder, old)
    os.replace(tmp, folder)
    shutil.rmtree(old, ignore_errors=True)


def _json_default(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return float(value)


def exists(folder: Path) -> bool:
    """Whether :func:`load` has a checkpoint of ``folder`` to read (its own or the swap's)."""
    return any((f / "state.json").is_file() for f in _candidates(folder))


def _candidates(folder: Path) -> tuple[Path, Path, Path]:
    """``folder``, then the swap's ``.tmp`` (newer) and ``.old`` (module docstring)."""
    return folder, folder.parent / (folder.name + ".tmp"), folder.parent / (folder.name + ".old")


def load(folder: Path) -> tuple[dict, dict] | None:
    """``(tensors, state)`` of the checkpoint in ``folder`` (or of the swap's ``.tmp``
    or ``.old``, module docstring), or None if there is none."""
    if (folder / "state.json").is_file():
        return _read(folder)
    for spare in _candidates(folder)[1:]:
        if (spare / "state.json").is_file():  # a swap cut short; .tmp is complete once state.json reads
            try:
                return _read(spare)
            except ValueError:
                continue  # a .tmp cut short while writing: the .old before it
    return None


def _read(folder: Path) -> tuple[dict, dict]:
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    try:
        state = json.loads((folder / "state.json").read_text())
        tensors = load_file(str(folder / "state.safetensors"))
    except (OSError, ValueError, SafetensorError) as exc:  # JSONDecodeError is a ValueError
        raise ValueError(f"the checkpoint {folder} does not read ({exc}); delete it to start over") from None
    if not isinstance(state, dict):
        raise ValueError(f"the checkpoint {folder} holds no state object; delete it to start over")
    return tensors, state


def reading(resume):
    """Decorate a learner's ``resume(folder, ...)``: a checkpoint missing what it reads
    (another version's, or edited) is a ``ValueError`` naming the folder."""

    @functools.wraps(resume)
    def wrapper(folder, *args, **kwargs):
        try:
            return resume(folder, *args, **kwargs)
        except (KeyError, TypeError, IndexError, AttributeError) as exc:
            raise ValueError(
                f"the checkpoint {folder} lacks what a resume reads ({exc!r}); delete it to start over"
            ) from None

    return wrapper


def optimizer_tensors(prefix: str, optimizer) -> tuple[dict, dict]:
    """A torch optimizer's state as tensors named ``prefix.<param>.<key>`` and its JSON rest."""
    sd = optimizer.state_dict()
    tensors = {f"{prefix}.{i}.{k}": v for i, s in sd["state"].items() for k, v in s.items()}
    return tensors, {"param_groups": sd["param_groups"], "params": sorted(sd["state"])}


def load_optimizer(prefix: str, optimizer, tensors: dict, rest: dict) -> None:
    state = {}
    for i in rest["params"]:
        head = f"{prefix}.{i}."
        state[int(i)] = {k[len(head) :]: v for k, v in tensors.items() if k.startswith(head)}
    optimizer.load_state_dict({"param_groups": rest["param_groups"], "state": state})


def check_same_run(saved: dict, now: dict, folder: Path) -> None:
    """``ValueError`` unless the run that wrote the checkpoint had the arguments ``now``."""
    now = json.loads(json.dumps(now, default=_json_default))
    diff = sorted(k for k in set(now) | set(saved) if now.get(k) != saved.get(k))
    if diff:
        raise ValueError(
            f"the checkpoint {folder} is of another run (arguments {diff} differ): "
            "rerun with its arguments or another --out"
        )

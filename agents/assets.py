"""The files that travel with the package: the shipped policies
(``experiments/policies`` in the repository, package ``agents.shipped`` when
installed) and the training configs (``experiments/configs``,
``agents.configs``). A checkout's own ``experiments/`` beside ``agents/`` comes
first (so a second worktree reads its own files, not those an editable install
maps); otherwise :mod:`importlib.resources` finds them, in a wheel too."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

__all__ = ["shipped_policy", "config_file"]


_CHECKOUT = {"agents.shipped": "experiments/policies", "agents.configs": "experiments/configs"}


def _packaged(package: str, name: str, what: str) -> Path:
    checkout = Path(__file__).resolve().parent.parent / _CHECKOUT[package] / name
    if checkout.is_file():
        return checkout
    path = Path(str(files(package) / name))
    if not path.is_file():
        raise FileNotFoundError(f"no {what} {name!r} in {files(package)}")
    return path


def shipped_policy(name: str) -> Path:
    """Path of a shipped policy, e.g. ``shipped_policy("norm.zip")``."""
    return _packaged("agents.shipped", name, "shipped policy")


def config_file(name: str) -> Path:
    """Path of a shipped training config, e.g. ``config_file("rlzoo.yml")``."""
    return _packaged("agents.configs", name, "training config")

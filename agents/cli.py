"""Argument parsing shared by the agents' command lines: bad input is one line
on stderr and exit status 2 (argparse's usage block is left out)."""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
from pathlib import Path

from graspgym import checks

__all__ = [
    "Parser", "fail", "guarded", "check_env_id", "has", "require", "command_line",
    "parse_env_kwargs", "writable",
]  # fmt: skip


class Parser(argparse.ArgumentParser):
    def error(self, message: str):  # argparse's own errors: unknown choices, missing values
        fail(self.prog, message)


def fail(prog: str, message) -> None:
    """Print ``prog: error: message`` and exit with status 2."""
    print(f"{prog}: error: {message}", file=sys.stderr)
    sys.exit(2)


def guarded(main, prog: str):
    """Run ``main()``; a ``ValueError`` (bad input) becomes one line and exit status 2."""
    try:
        return main()
    except ValueError as exc:
        fail(prog, exc)


def check_env_id(env_id: str) -> str:
    """``env_id`` if Gymnasium knows it (graspgym's ids are registered), else ValueError."""
    import gymnasium as gym

    import graspgym  # noqa: F401 - registers the environments

    if env_id not in gym.registry:
        ours = ", ".join(k for k in gym.registry if k.startswith("graspgym/"))
        raise ValueError(f"unknown env id {env_id!r}; graspgym registers {ours}")
    return env_id


def check_counts(**bounds) -> None:
    """``ValueError`` naming the first argument that is not a whole number at
    least its bound: ``check_counts(seed=(seed, 0), epochs=(epochs, 1))``."""
    for name, (value, low) in bounds.items():
        checks.whole(name, value, low)


def check_choices(**choices) -> None:
    """``ValueError`` naming the first ``name=(value, known)`` whose value is not one of ``known``."""
    for name, (value, known) in choices.items():
        if value not in known:
            raise ValueError(f"unknown {name} {value!r}; choose from {', '.join(known)}")


def has(module: str) -> bool:
    """Whether ``module`` (dotted names too) can be imported."""
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:  # a dotted name whose parent is missing
        return False


def require(what: str, extra: str, *modules: str, note: str = "") -> None:
    """``ValueError`` naming the install command if one of ``modules`` is missing."""
    for module in modules:
        if not has(module):
            raise ValueError(f"{what} needs {module}: pip install 'graspgym[{extra}]'{note}")


def command_line(module: str) -> str:
    """``python -m module ARGS`` when ``module`` is the running program, else ``""``
    (recorded in the files a run writes)."""
    if sys.argv and sys.argv[0].endswith(module.rsplit(".", 1)[-1] + ".py"):
        return " ".join([f"python -m {module}", *sys.argv[1:]])
    return ""


def parse_env_kwargs(text: str | None) -> dict:
    """The env arguments in a JSON object (``ValueError`` if malformed)."""
    if text is None:
        return {}
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"--env-kwargs must be a JSON object, got {text!r} ({exc})") from None
    if not isinstance(value, dict):
        raise ValueError(f"--env-kwargs must be a JSON object, got {text!r}")
    return value


def writable(path) -> Path:
    """``path`` as a ``Path`` whose folder exists (made here) and that names no folder:
    checked before a long run that ends by writing it; ``ValueError`` otherwise."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"cannot write {path}: {exc.strerror} ({exc.filename})") from None
    if path.is_dir():
        raise ValueError(f"cannot write {path}: it is a folder")
    return path

"""Argument parsing shared by the agents' command lines: bad input is one line
on stderr and exit status 2 (argparse's usage block is left out)."""

from __future__ import annotations

import argparse
import sys

__all__ = ["Parser", "fail", "check_env_id"]


class Parser(argparse.ArgumentParser):
    def error(self, message: str):  # argparse's own errors: unknown choices, missing values
        fail(self.prog, message)


def fail(prog: str, message) -> None:
    """Print ``prog: error: message`` and exit with status 2."""
    print(f"{prog}: error: {message}", file=sys.stderr)
    sys.exit(2)


def check_env_id(env_id: str) -> str:
    """``env_id`` if Gymnasium knows it (graspgym's ids are registered), else ValueError."""
    import gymnasium as gym

    import graspgym  # noqa: F401 - registers the environments

    if env_id not in gym.registry:
        ours = ", ".join(k for k in gym.registry if k.startswith("graspgym/"))
        raise ValueError(f"unknown env id {env_id!r}; graspgym registers {ours}")
    return env_id

"""Gymnasium environments (the only package that imports gymnasium)."""

from __future__ import annotations

ENV_IDS: tuple[str, ...] = ("graspgym/ThreeFinger-v0",)


def register_envs() -> None:
    """Register every id in :data:`ENV_IDS` (idempotent)."""
    import gymnasium as gym

    if "graspgym/ThreeFinger-v0" not in gym.registry:
        gym.register(
            id="graspgym/ThreeFinger-v0",
            entry_point="graspgym.envs.three_finger:ThreeFingerEnv",
            max_episode_steps=200,
        )

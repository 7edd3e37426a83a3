"""Gymnasium environments (the only package that imports gymnasium)."""

from __future__ import annotations

ENV_IDS: tuple[str, ...] = ("graspgym/ThreeFinger-v0", "graspgym/PolygonGrasp-v0")
_DEFAULT_GRASP = {"graspgym/ThreeFinger-v0": "paper", "graspgym/PolygonGrasp-v0": "four_finger"}


def register_envs() -> None:
    """Register every id in :data:`ENV_IDS` (idempotent)."""
    import gymnasium as gym

    from .grasp_env import EPISODE_STEPS

    for env_id in ENV_IDS:
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point="graspgym.envs.grasp_env:GraspEnv",
                max_episode_steps=EPISODE_STEPS,
                kwargs={"grasp": _DEFAULT_GRASP[env_id]},
            )

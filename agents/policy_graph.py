"""The paper's graphs for a policy: hold a constant disturbance at every
direction on a grid, let the policy settle, and draw its normal forces,
objective and normalized friction over the solver's optimal curves.

Friction ratios are normalized by the design friction ``design_mu * safety``
(the solver's), so the optimal curve reaches 1 where the design cone is
exhausted; the world's cone ends at ``1 / safety``.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

from graspgym.graphs.plots import Overlay, figure_forces, figure_friction, figure_objective, save
from graspgym.graphs.sweep import sweep
from graspgym.objectives import criterion_value

from .evaluate import ENV_ID

__all__ = ["policy_overlay", "save_policy_graphs"]


def policy_overlay(
    policy,
    env,
    step_deg: float = 10.0,
    magnitude: float = 1.0,
    settle_steps: int = 40,
    average_steps: int = 10,
    seed: int = 0,
    label: str = "policy",
    progress: bool = False,
) -> Overlay:
    """Settled forces of ``policy`` under constant disturbances ``magnitude``
    [N] in directions ``0, step_deg, ...`` (averaged over the last
    ``average_steps`` of ``settle_steps``)."""
    if average_steps > settle_steps:
        raise ValueError(f"average_steps ({average_steps}) must not exceed settle_steps ({settle_steps})")
    u = env.unwrapped
    theta = np.arange(0.0, 360.0, step_deg)
    normal = np.full((len(theta), u.n), np.nan)
    ratio = np.full((len(theta), u.n), np.nan)
    iterator = theta
    if progress:
        from tqdm import tqdm

        iterator = tqdm(theta, desc="policy graph", leave=False)
    for k, deg in enumerate(iterator):
        opts = {"disturbance": {"process": "constant", "theta": np.radians(deg), "magnitude": magnitude}}
        obs, _ = env.reset(seed=seed, options=opts)
        forces, mus, state = [], [], None
        for step in range(settle_steps):  # a recurrent policy's state carried (agents.memory)
            start = np.array([step == 0])
            action, state = policy.predict(obs, state=state, episode_start=start, deterministic=True)
            obs, _, term, _, info = env.step(action)
            if term:
                break
            if step >= settle_steps - average_steps:
                forces.append(info["normal_forces"])
                mus.append(info["mu_ratio"])
        if forces:
            normal[k] = np.mean(forces, axis=0)
            m = np.array(mus)
            seen = np.isfinite(m).sum(axis=0)  # steps each contact was loaded
            mean = np.where(seen > 0, np.nansum(m, axis=0) / np.maximum(seen, 1), np.nan)
            ratio[k] = mean * u.mu / u.design_grasp.mu
    objective = np.array(
        [criterion_value(u.objective, f) if np.all(np.isfinite(f)) else np.nan for f in normal]
    )
    return Overlay(theta, normal, objective, ratio, label)


def save_policy_graphs(
    policy,
    objective: str,
    out_dir,
    env_kwargs=None,
    label: str = "policy",
    magnitude: float = 1.0,
    step_deg: float = 10.0,
    seed: int = 0,
    progress: bool = False,
    env_id: str = ENV_ID,
):
    """Write ``policy_{objective}_{forces,objective,friction}.png`` of ``policy`` on
    ``env_id`` (a graspgym id of one fixed grasp); return the paths."""
    env = gym.make(env_id, objective=objective, **(env_kwargs or {}))
    overlay = policy_overlay(
        policy, env, step_deg=step_deg, magnitude=magnitude, seed=seed, label=label, progress=progress
    )
    grasp = env.unwrapped.design_grasp
    reference = sweep(
        grasp.renamed(f"{grasp.name} (design friction)"),
        objective,
        step_deg=1.0,
        magnitude=magnitude,
    )
    out = Path(out_dir)
    paths = []
    for name, make in (
        ("forces", figure_forces),
        ("objective", figure_objective),
        ("friction", figure_friction),
    ):
        paths.append(save(make(reference, overlay), out / f"policy_{objective}_{name}.png"))
    env.close()
    return paths

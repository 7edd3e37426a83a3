"""The paper's graphs for the shipped policies (and the expert): settled
forces under constant disturbances over the solver's optimal curves.

    python experiments/policy_graphs.py [--seed 0]

Writes ``experiments/results/policy_graphs_seed{seed}/{policy}/policy_{criterion}_*.png``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import tyro

import graspgym
from agents.cli import guarded
from agents.policies import has_policy, load_policy, policy_env_kwargs
from agents.policy_graph import save_policy_graphs

HERE = Path(__file__).resolve().parent  # experiments/: the defaults hold from any folder


@dataclass
class Config:
    seed: int = 0
    """episode seed of every settled direction"""
    step_deg: float = 10.0
    """direction grid [deg]"""
    magnitude: float = 1.0
    """constant disturbance [N]"""
    policies: str = str(HERE / "policies")
    """directory of the shipped policies ({criterion}: safe policies' stems)"""
    trust_pickle: bool = False
    """load pickle-based policies ({criterion}.zip where no safe one is): they can run code"""


def main() -> None:
    cfg = tyro.cli(Config, description=__doc__)
    root = HERE / "results" / f"policy_graphs_seed{cfg.seed}"
    for objective in graspgym.OBJECTIVES:
        for spec in (str(Path(cfg.policies) / objective), "expert"):  # a refused policy before any work
            if spec != "expert" and not has_policy(spec):
                raise ValueError(f"no policy {spec} (--policies {cfg.policies})")
            kwargs = policy_env_kwargs(spec)
            env = gym.make("graspgym/ThreeFinger-v0", objective=objective, **kwargs)
            name = "expert" if spec == "expert" else "shipped"
            paths = save_policy_graphs(
                load_policy(spec, env, cfg.seed, cfg.trust_pickle),
                objective,
                root / name,
                kwargs,
                label=name,
                magnitude=cfg.magnitude,
                step_deg=cfg.step_deg,
                seed=cfg.seed,
                progress=True,
            )
            print(*paths, sep="\n")


if __name__ == "__main__":
    guarded(main, "python experiments/policy_graphs.py")

"""Expert vs shipped policies vs baselines, for each criterion (the results page of the docs).

    python experiments/compare_policies.py [--episodes 100] [--seed 0]

Writes ``experiments/results/compare_seed{seed}.json`` and ``.md``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import tyro

import graspgym
from agents.cli import guarded
from agents.evaluate import evaluate_specs, markdown_table
from agents.policies import has_policy

HERE = Path(__file__).resolve().parent  # experiments/: the defaults hold from any folder


@dataclass
class Config:
    episodes: int = 100
    """seeded episodes per policy (seeds seed .. seed + episodes - 1)"""
    seed: int = 0
    """first episode seed"""
    policies: str = str(HERE / "policies")
    """directory of the shipped policies ({criterion}: safe policies' stems)"""
    trust_pickle: bool = False
    """load pickle-based policies ({criterion}.zip where no safe one is): they can run code"""
    out: str = str(HERE / "results")
    """output directory"""


def main() -> None:
    cfg = tyro.cli(Config, description=__doc__)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    everything, md = {}, []
    for objective in graspgym.OBJECTIVES:
        shipped = Path(cfg.policies) / objective
        if not has_policy(shipped):
            raise ValueError(f"no policy {shipped} (--policies {cfg.policies})")
        specs = ["expert", str(shipped), "squeeze", "random"]
        results = evaluate_specs(
            specs, objective, cfg.episodes, cfg.seed, progress=True, trust_pickle=cfg.trust_pickle
        )
        results = {("shipped policy" if k == str(shipped) else k): v for k, v in results.items()}
        everything[objective] = results
        md += [
            f"### {objective} criterion ({cfg.episodes} episodes, seed {cfg.seed})",
            "",
            markdown_table(results),
            "",
        ]
        print(md[-3])
    stem = out / f"compare_seed{cfg.seed}"
    stem.with_suffix(".json").write_text(json.dumps(everything, indent=2))
    stem.with_suffix(".md").write_text("\n".join(md))
    print(stem.with_suffix(".md"))


if __name__ == "__main__":
    guarded(main, "python experiments/compare_policies.py")

"""Robustness of the expert and the shipped policies: sensor noise, sensing
delay, and world friction lower than the friction they were designed for.

    python experiments/robustness.py [--episodes 50] [--seed 0]

Every condition is one set of env arguments; each policy is evaluated on the
same seeded episodes. Writes ``experiments/results/robustness_{objective}_seed{seed}.json``,
``.md`` and a bar chart of the success rates.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import tyro

from agents.cli import guarded
from agents.evaluate import evaluate_specs
from agents.policies import has_policy

HERE = Path(__file__).resolve().parent  # experiments/: the defaults hold from any folder


@dataclass
class Config:
    episodes: int = 50
    """seeded episodes per policy and condition"""
    seed: int = 0
    """first episode seed"""
    objective: Literal["norm", "minimax", "entropy"] = "norm"
    """criterion of the env and of the shipped policy"""
    conditions: tyro.conf.Suppress[dict] = field(
        default_factory=lambda: {
            "nominal": {},
            "noise 2%": {"obs_noise": 0.02},
            "noise 5%": {"obs_noise": 0.05},
            "delay 1 step": {"sensor_delay": 1},
            "delay 3 steps": {"sensor_delay": 3},
            "friction 0.34 (designed 0.4)": {"mu": 0.34, "design_mu": 0.4},
            "friction 0.30 (designed 0.4)": {"mu": 0.30, "design_mu": 0.4},
        }
    )
    """condition name -> env arguments"""
    policies: str = str(HERE / "policies")
    """directory of the shipped policies ({criterion}: safe policies' stems)"""
    trust_pickle: bool = False
    """load pickle-based policies ({criterion}.zip where no safe one is): they can run code"""
    out: str = str(HERE / "results")
    """output directory"""


def main() -> None:
    cfg = tyro.cli(Config, description=__doc__)
    shipped = Path(cfg.policies) / cfg.objective
    if not has_policy(shipped):
        raise ValueError(f"no policy {shipped} (--policies {cfg.policies})")
    specs = ["expert", str(shipped)]
    results = {}
    for name, kwargs in cfg.conditions.items():
        res = evaluate_specs(
            specs, cfg.objective, cfg.episodes, cfg.seed, env_kwargs=kwargs, trust_pickle=cfg.trust_pickle
        )
        results[name] = {("shipped policy" if k == str(shipped) else k): v for k, v in res.items()}
        print(name, {k: round(v["success_rate"], 3) for k, v in results[name].items()})
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = out / f"robustness_{cfg.objective}_seed{cfg.seed}"
    stem.with_suffix(".json").write_text(json.dumps(results, indent=2))
    policies = list(next(iter(results.values())))
    lines = [
        "| condition | " + " | ".join(f"{p} success / objective ratio" for p in policies) + " |",
        "|---|" + "---|" * len(policies),
    ]
    for name, res in results.items():
        cells = [f"{res[p]['success_rate']:.2f} / {res[p]['mean_objective_ratio']:.3f}" for p in policies]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    stem.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(9, 4))
    x = np.arange(len(results))
    for k, pol in enumerate(policies):
        ax.bar(x + 0.4 * k - 0.2, [results[c][pol]["success_rate"] for c in results], 0.4, label=pol)
    ax.set_xticks(x, list(results), rotation=20, ha="right", fontsize=8)
    ax.set_ylabel("success rate")
    ax.set_ylim(0, 1.05)
    ax.set_title(f"robustness, {cfg.objective} criterion ({cfg.episodes} episodes, seed {cfg.seed})")
    ax.legend()
    fig.tight_layout()
    fig.savefig(stem.with_suffix(".png"), dpi=120)
    print(stem.with_suffix(".png"))


if __name__ == "__main__":
    guarded(main, "python experiments/robustness.py")

#!/usr/bin/env bash
# Train the shipped policies (experiments/policies/{norm,minimax,entropy}.zip).
# Each run (under the reward of graspgym/envs/task.py): BC + DAgger from the
# optimal-force expert (--warm-start dagger, experiments/configs/warmstart.yml),
# then a short PPO fine-tune through RL Zoo (rlzoo.yml); the best model by
# the paper's evaluation is kept. Wall times land in the .json sidecars.
# About 2-3 minutes per criterion on a 2-core machine. Needs the zoo extra
# (pip install -e ".[zoo]").
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python}
for objective in norm minimax entropy; do
  "$PY" -m agents.train --algo ppo --objective "$objective" --seed 0 --warm-start dagger \
    --out "experiments/policies/$objective.zip"
done

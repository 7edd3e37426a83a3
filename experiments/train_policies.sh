#!/usr/bin/env bash
# Train the shipped policies (experiments/policies/{norm,minimax,entropy}.zip).
# Each run (reward of graspgym/envs/task.py): BC + DAgger from the optimal-force expert, then a short PPO
# fine-tune; the best evaluated model is kept. Wall times land in the .json
# sidecars. About 3-4 minutes per criterion on a 2-core machine.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python}
for objective in norm minimax entropy; do
  "$PY" -m agents.train --algo ppo --objective "$objective" --seed 0 --warm-start dagger \
    --out "experiments/policies/$objective.zip"
done

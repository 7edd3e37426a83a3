"""Agents for graspgym: the optimal-force expert, baselines, training (on RL
Zoo, with a warm start from the expert), Optuna tuning, Ray RLlib scale-out and
evaluation (this package is the only one that imports stable-baselines3,
torch, rl_zoo3 and ray)."""

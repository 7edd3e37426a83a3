"""Agents for graspgym: the optimal-force expert, baselines, training and
evaluation (this package is the only one that imports stable-baselines3 and
torch)."""

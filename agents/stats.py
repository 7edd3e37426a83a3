"""Interval estimates for RL benchmarks, after Agarwal et al. (2021), *Deep
Reinforcement Learning at the Edge of the Statistical Precipice* (rliable).

rliable itself is not used: its 1.2 release installs here but does not
import (its pinned ``arch`` fails with current pandas), so the few estimators
the benchmark needs are written out, each seeded (the same ``seed`` gives
the same interval):

* :func:`wilson`: the Wilson score interval of a success rate ``k / n``,
  ``(p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)``;
* :func:`bootstrap_ci`: the percentile bootstrap of any statistic of
  resampled units (episodes, or seeds);
* :func:`iqm`: the interquartile mean, the mean of the middle 50% of the
  scores (``scipy.stats.trim_mean(x, 0.25)``): robust to a seed that fails;
* :func:`stratified_bootstrap_ci`: scores ``{task: (runs,)}`` resampled with
  replacement within each task (stratum), the statistic of the pooled sample;
* :func:`probability_of_improvement`: ``P(X > Y) + P(X = Y) / 2`` over all
  pairs of ``X``'s and ``Y``'s scores (the Mann-Whitney U statistic over ``mn``);
* :func:`performance_profile`: the fraction of runs whose score exceeds each
  threshold ``tau``, with stratified-bootstrap bands.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import trim_mean

__all__ = [
    "wilson",
    "bootstrap_ci",
    "iqm",
    "stratified_bootstrap_ci",
    "probability_of_improvement",
    "performance_profile",
    "REPS",
    "Z95",
]

REPS = 2000
"""bootstrap resamples"""
Z95 = 1.959963984540054
"""the standard normal's 97.5% quantile"""


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of the success rate ``successes / n`` (module docstring)."""
    if n < 1 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n and n >= 1, got successes {successes}, n {n}")
    p, z2 = successes / n, z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * np.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return float(max(0.0, centre - half)), float(min(1.0, centre + half))


def bootstrap_ci(statistic, n: int, reps: int = REPS, seed: int = 0, level: float = 0.95):
    """The percentile bootstrap interval of ``statistic(index)`` where ``index``
    (reps, n) holds ``reps`` resamples of ``range(n)`` with replacement and
    ``statistic`` returns one value per resample (shape ``(reps,)``)."""
    if n < 1:
        raise ValueError(f"need n >= 1 units to resample, got {n}")
    index = np.random.default_rng(seed).integers(0, n, size=(reps, n))
    values = np.asarray(statistic(index), dtype=float)
    lo, hi = np.nanpercentile(values, [50 * (1 - level), 50 * (1 + level)])
    return float(lo), float(hi)


def iqm(scores, axis=None) -> float | np.ndarray:
    """The interquartile mean of ``scores`` (along ``axis``; all of them by default)."""
    return trim_mean(np.asarray(scores, dtype=float), 0.25, axis=axis)


def _stratified_resamples(scores: dict, reps: int, seed: int) -> np.ndarray:
    """(reps, total runs): each task's runs resampled within the task, tasks side by side."""
    rng = np.random.default_rng(seed)
    parts = []
    for task in sorted(scores):
        x = np.asarray(scores[task], dtype=float).ravel()
        if x.size == 0:
            raise ValueError(f"task {task!r} has no scores")
        parts.append(x[rng.integers(0, x.size, size=(reps, x.size))])
    return np.concatenate(parts, axis=1)


def stratified_bootstrap_ci(
    scores: dict, statistic=iqm, reps: int = REPS, seed: int = 0, level: float = 0.95
) -> tuple[float, float]:
    """The percentile interval of ``statistic`` over stratified resamples of
    ``scores`` (``{task: runs}``; module docstring)."""
    sample = _stratified_resamples(scores, reps, seed)
    values = np.array([statistic(row) for row in sample]) if statistic is not iqm else iqm(sample, axis=1)
    lo, hi = np.nanpercentile(values, [50 * (1 - level), 50 * (1 + level)])
    return float(lo), float(hi)


def probability_of_improvement(x, y) -> float:
    """``P(X > Y) + P(X = Y) / 2`` for scores ``x`` of X and ``y`` of Y (each a
    sample; every pair counts once)."""
    x, y = np.asarray(x, dtype=float).ravel(), np.asarray(y, dtype=float).ravel()
    if not x.size or not y.size:
        raise ValueError("probability_of_improvement needs at least one score on each side")
    diff = x[:, None] - y[None, :]
    return float(np.mean(diff > 0) + 0.5 * np.mean(diff == 0))


def performance_profile(scores: dict, taus, reps: int = REPS, seed: int = 0, level: float = 0.95) -> dict:
    """``{"tau", "fraction", "lo", "hi"}``: the fraction of all runs of
    ``scores`` (``{task: runs}``, every task weighted by its runs' share)
    with score > ``tau`` for each threshold, and its stratified-bootstrap interval."""
    taus = np.asarray(taus, dtype=float)
    pooled = np.concatenate([np.asarray(scores[t], dtype=float).ravel() for t in sorted(scores)])
    fraction = (pooled[:, None] > taus[None, :]).mean(0)
    sample = _stratified_resamples(scores, reps, seed)
    boot = (sample[:, :, None] > taus[None, None, :]).mean(1)
    lo, hi = np.percentile(boot, [50 * (1 - level), 50 * (1 + level)], axis=0)
    return {"tau": taus.tolist(), "fraction": fraction.tolist(), "lo": lo.tolist(), "hi": hi.tolist()}

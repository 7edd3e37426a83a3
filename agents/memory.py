"""Memory for the partially observed variants: frame stacks and recurrent policies.

A frame-stacked policy (``--frame-stack k``) acts on the newest ``k``
observations concatenated along the last axis, oldest first::

    s_t = [o_{t-k+1}, ..., o_{t-1}, o_t],   o_j = 0 for j before the episode's first step

so at an episode's first step ``s_0 = [0, ..., 0, o_0]``. Training stacks with
stable-baselines3's ``VecFrameStack`` over the native vector env, under
``VecNormalize`` (which normalizes ``s_t`` with statistics of ``k d``
entries; the other order, RL Zoo's, breaks SB3's off-policy algorithms,
which store ``VecNormalize``'s original observations in the replay buffer);
evaluation, the demo, the policy graph and the safe format stack with
:class:`FrameStack`, the same arithmetic on one observation or a batch,
reset by ``episode_start``, before normalizing.

A recurrent policy (``--algo recurrent_ppo``: sb3-contrib's ``RecurrentPPO``,
an LSTM between the features and the MLP heads) carries its hidden state
``(h, c)`` through ``predict``'s ``state`` argument; ``episode_start`` zeroes
it. Callers pass the returned state back on the next step
(:func:`agents.evaluate.evaluate` does); :func:`agents.evaluate.vector_actor` does it for a vector
evaluation's ``act(observations)``.

The fast backend (:mod:`agents.fast_ppo`, ``--algo ppo --warm-start none``)
trains frame-stacked policies too: its rollouts push each step's
observations on a :class:`FrameStack` (``episode_start`` where an episode
ended, so the reset observation starts a new stack of zeros) and normalize
``s_t`` with running statistics of its ``k d`` entries, as above.

Neither memory combines with the expert warm starts (BC and DAgger fit the
policy on single observations); frame stacks train on both backends for PPO
(the sb3 backend for the others), recurrent PPO on both without a stack
(:mod:`agents.fast_recurrent` or sb3-contrib's): :func:`check` says so in one line.
"""

from __future__ import annotations

import numpy as np

__all__ = ["RECURRENT_ALGOS", "FrameStack", "FrameStacked", "check", "stack_env"]

RECURRENT_ALGOS = ("recurrent_ppo",)


def check(algo: str, warm_start: str, frame_stack, backend: str) -> str:
    """The backend for ``algo`` with ``frame_stack``: ``backend`` without memory, for a
    frame-stacked ``ppo`` (the fast backend stacks too) or an unstacked recurrent PPO (the
    fast backend has an LSTM), else ``"sb3"``; ``ValueError`` for a stack below 1, memory
    with a warm start, or another memory on the fast backend."""
    if isinstance(frame_stack, bool) or not isinstance(frame_stack, (int, np.integer)) or frame_stack < 1:
        raise ValueError(f"--frame-stack must be a whole number >= 1 (1: no stack), got {frame_stack!r}")
    memory = [f"--frame-stack {frame_stack}"] * (frame_stack > 1) + [f"--algo {algo}"] * (
        algo in RECURRENT_ALGOS
    )
    if not memory:
        return backend
    if warm_start != "none":
        raise ValueError(
            f"{' '.join(memory)} trains from scratch (--warm-start none), got --warm-start {warm_start} "
            "(BC and DAgger clone the expert on single observations)"
        )
    if algo == "ppo" or frame_stack == 1:  # a stack alone, or an LSTM alone: both backends
        return backend
    if backend == "fast":
        raise ValueError(f"{' '.join(memory)} trains on the sb3 backend, not fast (plain PPO)")
    return "sb3"


class FrameStack:
    """The newest ``k`` observations of each row, oldest first, zeros before an
    episode's first (module docstring): ``push(obs, episode_start)``; ``stack``
    (shape (n, k d)) continues stacks already pushed."""

    def __init__(self, k: int, stack: np.ndarray | None = None):
        if k < 1:
            raise ValueError(f"frame stack must be >= 1, got {k}")
        self.k, self._stack = int(k), None if stack is None or k == 1 else np.array(stack)

    def peek(self, obs: np.ndarray, rows=slice(None)) -> np.ndarray:
        """The stacks of ``rows`` with ``obs`` (shape (len(rows), d)) appended, as
        ``push`` would give them where no episode starts; the stack unchanged."""
        if self.k == 1:
            return obs
        return np.concatenate([self._stack[rows, obs.shape[-1] :], obs], axis=-1)

    def push(self, obs: np.ndarray, episode_start=None) -> np.ndarray:
        """Append ``obs`` (shape (d,) or (n, d)) after zeroing the rows whose
        ``episode_start`` is true; the stacked observation, shape (k d,) or (n, k d)."""
        if self.k == 1:
            return obs
        rows = np.atleast_2d(obs)
        n, d = rows.shape
        if self._stack is None or self._stack.shape[0] != n:
            self._stack = np.zeros((n, d * self.k), dtype=rows.dtype)
        if episode_start is not None:
            self._stack[np.broadcast_to(np.asarray(episode_start, dtype=bool).reshape(-1), (n,))] = 0.0
        self._stack = np.concatenate([self._stack[:, d:], rows], axis=-1)
        return self._stack[0].copy() if obs.ndim == 1 else self._stack.copy()


class FrameStacked:
    """``policy`` (SB3's ``predict``, trained on ``k``-stacked observations)
    acting on raw ones: each ``predict`` pushes the observation on a
    :class:`FrameStack` and passes ``state`` and ``episode_start`` through."""

    def __init__(self, policy, k: int):
        import gymnasium as gym

        self.policy, self.stack = policy, FrameStack(k)
        shape = policy.observation_space.shape
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (*shape[:-1], shape[-1] // k), np.float32)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        stacked = self.stack.push(np.asarray(observation, dtype=np.float32), episode_start)
        return self.policy.predict(stacked, state, episode_start, deterministic)


def stack_env(venv, k: int):
    """``venv`` under ``VecFrameStack(k)`` (zero padding, newest last), or itself for ``k`` 1."""
    if k == 1:
        return venv
    from stable_baselines3.common.vec_env import VecFrameStack

    return VecFrameStack(venv, k, channels_order="last")

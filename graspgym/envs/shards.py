"""The native vector env on several cores: :class:`ShardedVectorEnv`.

``ShardedVectorEnv(N, workers=W, **kwargs)`` (or ``gym.make_vec(id, N,
workers=W, ...)``) splits the ``N`` sub-envs into ``W`` contiguous shards of
sizes as equal as can be (the first ``N mod W`` one larger) and steps each in
its own worker process, a :class:`~graspgym.envs.vector_env.GraspVectorEnv`
of its shard's size made with the same arguments. Actions, observations,
rewards, terminations and truncations go through shared memory; infos
(arrays over the shard's sub-envs, as the vector env's convention has them)
through a pipe, concatenated in sub-env order. Sub-env ``i`` of shard ``k``
is seeded as sub-env ``i`` of the one-process env (``seed + i``, or the
``i``-th seed of a list), and every sub-env of the vector env is an
independent MDP, so observations, rewards, terminations, truncations and
infos equal the one-process env's for the same seeds and actions.
:meth:`ShardedVectorEnv.call_async` runs a function on every shard's env
(a learner's whole rollout in one message each way; :mod:`agents.fast_ppo`),
an argument wrapped in :class:`PerShard` giving each shard its own item (its
rows of an array, so that a message carries what its shard needs and no more).

The parent checks actions (shape, finiteness) as the vector env does and
waits for every shard; a worker that dies (killed, crashed) ends the env with
a ``RuntimeError`` naming it and its exit code, and every other worker is
stopped and reaped; an exception inside a worker (bad options, a seed list of
the wrong length) comes back as the same exception type. ``close()`` stops
and reaps every worker (``join``; ``terminate`` after ``timeout`` s).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import traceback

import numpy as np
from gymnasium.vector import VectorEnv
from gymnasium.vector.utils import batch_space

from .vector_env import GraspVectorEnv

__all__ = ["ShardedVectorEnv", "PerShard", "make_vector_env", "shard_bounds", "max_workers", "random_steps"]


def make_vector_env(num_envs: int = 1, workers: int | None = None, **kwargs) -> VectorEnv:
    """The registered ids' vector entry point: ``gym.make_vec(id, N, **kwargs)``
    is the one-process :class:`GraspVectorEnv`, ``gym.make_vec(id, N,
    workers=W, **kwargs)`` a :class:`ShardedVectorEnv` of ``W`` processes."""
    if workers is None:
        return GraspVectorEnv(num_envs, **kwargs)
    return ShardedVectorEnv(num_envs, workers=workers, **kwargs)


def max_workers() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def shard_bounds(num_envs: int, workers: int) -> list[tuple[int, int]]:
    """``[(start, stop), ...]``: ``workers`` contiguous shards of ``range(num_envs)``."""
    size, extra = divmod(num_envs, workers)
    bounds, start = [], 0
    for k in range(workers):
        stop = start + size + (k < extra)
        bounds.append((start, stop))
        start = stop
    return bounds


class PerShard(tuple):
    """An argument of :meth:`ShardedVectorEnv.call_async` with one item per shard, in shard order:
    shard ``k`` gets item ``k``."""


def random_steps(env, start: int, stop: int, steps: int, seed: int) -> int:
    """Step ``env`` (sub-envs ``start..stop-1``) ``steps`` times under uniform random actions
    (from ``seed + start``); its env steps. A function for :meth:`ShardedVectorEnv.call_async`
    (the env alone, in whole rollouts) or to call on a one-process env (``start = 0``)."""
    rng = np.random.default_rng(seed + start)
    low, high = env.single_action_space.low, env.single_action_space.high
    for _ in range(steps):
        env.step(rng.uniform(low, high, (env.num_envs, *low.shape)))
    return steps * env.num_envs


def _views(buffers, shapes, dtypes, start: int, stop: int) -> list[np.ndarray]:
    return [np.frombuffer(b, dtype=d).reshape(s)[start:stop] for b, s, d in zip(buffers, shapes, dtypes)]


def _commands(env, views, start: int, stop: int) -> dict:
    """A worker's commands: ``name -> f(data) -> answer`` on its shard ``env`` and the shared ``views``."""
    actions, obs, reward, terminated, truncated = views

    def step(_):
        o, r, te, tr, info = env.step(actions)
        obs[:], reward[:], terminated[:], truncated[:] = o, r, te, tr
        return info

    def reset(data):
        o, info = env.reset(**data)
        obs[:] = o
        return info

    def call(data):
        fn, args = data
        return fn(env, start, stop, *args)

    return {
        "step": step,
        "reset": reset,
        "call": call,
        "render": lambda _: env.render(),
        "close": lambda _: env.close(),
    }


def _worker(conn, parent_conn, start, stop, env_kwargs, buffers, shapes, dtypes) -> None:
    """One shard: a GraspVectorEnv of ``stop - start`` sub-envs, driven by ``conn``."""
    if parent_conn is not None:
        parent_conn.close()
    try:
        env = GraspVectorEnv(stop - start, **env_kwargs)
        views = _views(buffers, shapes, dtypes, start, stop)
        conn.send(("ok", None))
    except Exception as exc:  # noqa: BLE001 - sent to the parent, which raises it
        conn.send(("error", (type(exc), str(exc), traceback.format_exc())))
        conn.close()
        return

    commands = _commands(env, views, start, stop)
    while True:
        try:
            command, data = conn.recv()
        except (EOFError, KeyboardInterrupt):  # the parent is gone
            break
        try:
            if command not in commands:
                raise ValueError(f"unknown command {command!r}")
            conn.send(("ok", commands[command](data)))
        except Exception as exc:  # noqa: BLE001 - sent to the parent, which raises it
            conn.send(("error", (type(exc), str(exc), traceback.format_exc())))
        if command == "close":
            break
    conn.close()


def _masked_out(info: dict) -> dict:
    """``info`` with every mask False (the final info of a shard where nothing ended)."""
    return {
        k: _masked_out(v) if isinstance(v, dict) else (np.zeros_like(v) if k.startswith("_") else v)
        for k, v in info.items()
    }


def _concatenate(parts: list) -> dict | np.ndarray:
    if isinstance(parts[0], dict):
        return {k: _concatenate([p[k] for p in parts]) for k in parts[0]}
    return np.concatenate([np.asarray(p) for p in parts])


class ShardedVectorEnv(VectorEnv):
    """``num_envs`` grasp envs in ``workers`` processes (module docstring); the
    other arguments are :class:`~graspgym.envs.vector_env.GraspVectorEnv`'s."""

    def __init__(
        self, num_envs: int = 1, workers: int = 1, context: str | None = None, timeout=30.0, **kwargs
    ):
        if int(num_envs) != num_envs or num_envs < 1:
            raise ValueError(f"num_envs must be a whole number >= 1, got {num_envs!r}")
        cores = max_workers()
        if int(workers) != workers or not 1 <= workers <= min(cores, num_envs):
            raise ValueError(
                f"workers must be a whole number from 1 to min(cores, num_envs) = {min(cores, num_envs)}, "
                f"got {workers!r}"
            )
        methods = mp.get_all_start_methods()
        if context is not None and context not in methods:
            raise ValueError(f"context must be one of {', '.join(methods)} or None, got {context!r}")
        self.num_envs, self.workers, self.timeout = int(num_envs), int(workers), float(timeout)
        self.bounds = shard_bounds(self.num_envs, self.workers)
        self._processes, self._conns, self._closed_all = [], [], False
        ctx = mp.get_context(context)
        probe = GraspVectorEnv(1, **kwargs)  # checks every argument; the spaces size the buffers
        self.single_observation_space = probe.single_observation_space
        self.single_action_space = probe.single_action_space
        self.metadata, self.autoreset_mode = dict(probe.metadata), probe.autoreset_mode
        self.render_mode = probe.render_mode
        params = probe.reset(options={"reset_mask": np.zeros(1, dtype=bool)})[1].get("episode_params", {})
        self._params = {k: np.repeat(v, num_envs) for k, v in params.items()}  # as a fresh env has them
        probe.close()
        (n_act,), (n_obs,) = self.single_action_space.shape, self.single_observation_space.shape
        N = self.num_envs
        shapes = [(N, n_act), (N, n_obs), (N,), (N,), (N,)]
        dtypes = [np.float64, np.float32, np.float64, np.bool_, np.bool_]
        buffers = [ctx.RawArray("b", int(np.prod(s)) * np.dtype(d).itemsize) for s, d in zip(shapes, dtypes)]
        self._actions, self._obs, self._reward, self._terminated, self._truncated = _views(
            buffers, shapes, dtypes, 0, N
        )
        try:
            for start, stop in self.bounds:
                parent, child = ctx.Pipe()
                p = ctx.Process(
                    target=_worker,
                    args=(child, parent, start, stop, kwargs, buffers, shapes, dtypes),
                    name=f"graspgym-shard-{start}-{stop}",
                    daemon=True,
                )
                p.start()
                child.close()
                self._processes.append(p)
                self._conns.append(parent)
            self._gather()
        except BaseException:
            self._reap()
            raise
        self.observation_space = batch_space(self.single_observation_space, N)
        self.action_space = batch_space(self.single_action_space, N)
        self.n = n_act

    # -- the pipe protocol -----------------------------------------------------------------
    def _send(self, command: str, data=None, which=None) -> None:
        for k in range(self.workers) if which is None else which:
            try:
                self._conns[k].send((command, data))
            except (BrokenPipeError, OSError):
                self._dead(k)

    def _gather(self, which=None) -> list:
        """Every worker's answer (``which``: a list of them); a dead worker or a
        worker's exception ends the wait with an error here."""
        out, error = [], None
        for k in range(self.workers) if which is None else which:
            try:
                status, payload = self._conns[k].recv()
            except (EOFError, ConnectionResetError, OSError):
                self._dead(k)
            if status == "error" and error is None:
                error = payload
            out.append(payload)
        if error is not None:
            exc_type, message, _ = error
            try:
                exc = exc_type(message)
            except Exception:  # noqa: BLE001 - an exception type that takes other arguments
                exc = RuntimeError(f"{exc_type.__name__}: {message}")
            raise exc
        return out

    def _dead(self, k: int):
        p = self._processes[k]
        p.join(1.0)
        code = p.exitcode
        start, stop = self.bounds[k]
        self._reap()
        raise RuntimeError(
            f"worker {k} of {self.workers} (pid {p.pid}, sub-envs {start}..{stop - 1}) died "
            f"(exit code {code}); the vector env is closed"
        )

    # -- the vector env ------------------------------------------------------------------
    def reset(self, *, seed=None, options: dict | None = None):
        """As :meth:`GraspVectorEnv.reset`, split over the shards."""
        self._check_open()
        N = self.num_envs
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if isinstance(seed, (bool, np.bool_)):
            raise ValueError(f"seed must be an int, None or a list of {N} seeds, got {seed!r}")
        if seed is None or isinstance(seed, (int, np.integer)):
            seeds = [None] * N if seed is None else [int(seed) + i for i in range(N)]
        else:
            seeds = list(seed)
            if len(seeds) != N:
                raise ValueError(f"seed must be an int, None or a list of {N} seeds, got {seed!r}")
        if mask is not None:
            mask = np.asarray(mask)
            if mask.shape != (N,) or mask.dtype != np.bool_:
                raise ValueError(
                    f"options['reset_mask'] must be a boolean array of shape ({N},), got {mask!r}"
                )
        level = options.get("level")
        levels = None if level is None or np.ndim(level) == 0 else list(level)  # one per reset sub-env
        count = N if mask is None else int(mask.sum())
        if levels is not None and len(levels) != count:
            raise ValueError(f"options['level'] must be one level or {count}, got {level!r}")
        for k, (start, stop) in enumerate(self.bounds):
            shard = dict(options)
            if mask is not None:
                shard["reset_mask"] = mask[start:stop]
            if levels is not None:  # the entries of this shard's reset sub-envs
                resets = np.ones(N, bool) if mask is None else mask  # which sub-envs the list covers
                first = int(resets[:start].sum())
                shard["level"] = levels[first : first + int(resets[start:stop].sum())]
            self._send("reset", {"seed": seeds[start:stop], "options": shard}, [k])
        infos = self._gather()
        return self._obs.copy(), self._merge(infos)

    def step(self, actions):
        self._check_open()
        a = np.asarray(actions, dtype=float)
        if a.shape != (self.num_envs, self.n):
            raise ValueError(f"action must have shape ({self.num_envs}, {self.n}), got shape {a.shape}")
        if not np.isfinite(a).all():
            bad = np.flatnonzero(~np.isfinite(a).all(axis=1)).tolist()
            raise ValueError(f"action must be finite, got NaN or inf for sub-envs {bad}")
        self._actions[:] = a
        self._send("step")
        infos = self._gather()
        info = self._merge(infos)
        return (
            self._obs.copy(),
            self._reward.copy(),
            self._terminated.copy(),
            self._truncated.copy(),
            info,
        )

    def _merge(self, infos: list[dict]) -> dict:
        """The shards' vector infos as the one-process env's: arrays concatenated
        in sub-env order; a key some shards lack filled as :meth:`_fill` says."""
        keys = []
        for info in infos:
            keys += [k for k in info if k not in keys]
        out = {}
        for key in keys:
            parts = [
                info[key] if key in info else self._fill(key, info, start, stop)
                for info, (start, stop) in zip(infos, self.bounds)
            ]
            out[key] = _concatenate(parts)
        if "episode_params" in out:
            seen = out["_episode_params"]
            for name, v in out["episode_params"].items():
                self._params[name][seen] = v[seen]
        return out

    def _fill(self, key: str, info: dict, start: int, stop: int):
        """What the one-process env has, on the rows of a shard without ``key``:
        a False mask; the shard's observation (``final_obs``: nothing ended
        there); its step's info with every mask False (``final_info``); its
        episodes' parameters (``episode_params``, kept from their last reset)."""
        if key.startswith("_"):
            return np.zeros(stop - start, dtype=bool)
        if key == "final_obs":
            return self._obs[start:stop].copy()
        if key == "final_info":
            last = {"final_obs": self._obs[start:stop].copy(), "_final_obs": np.zeros(stop - start, bool)}
            return {**_masked_out(info), **last}
        if key == "episode_params":
            return {name: v[start:stop].copy() for name, v in self._params.items()}
        raise RuntimeError(f"shard {start}..{stop - 1} gives no info {key!r} where others do")

    def call_async(self, fn, *args) -> None:
        """Start ``fn(shard_env, start, stop, *args)`` in every worker (``fn`` and
        ``args`` picklable; ``shard_env`` the worker's GraspVectorEnv of sub-envs
        ``start..stop-1``; a :class:`PerShard` argument its shard's item): many steps
        for one message each way, where :meth:`step` takes one for each step.
        :meth:`call_wait` collects the results."""
        self._check_open()
        for arg in args:
            if isinstance(arg, PerShard) and len(arg) != self.workers:
                raise ValueError(f"a PerShard argument needs {self.workers} items, got {len(arg)}")
        for k in range(self.workers):
            shard_args = tuple(arg[k] if isinstance(arg, PerShard) else arg for arg in args)
            self._send("call", (fn, shard_args), [k])

    def call_wait(self) -> list:
        """The results of :meth:`call_async`'s calls, in shard order (a worker's
        exception raised here, as :meth:`step` raises it)."""
        self._check_open()
        return self._gather()

    def render(self):
        """The first sub-env's frame (``render_mode="rgb_array"``)."""
        self._check_open()
        self._send("render", which=[0])
        return self._gather([0])[0]

    def _check_open(self) -> None:
        if self._closed_all:
            raise RuntimeError("the sharded vector env is closed")

    # -- shutting down --------------------------------------------------------------------
    def _reap(self) -> None:
        """Stop every worker that is still running and join them all."""
        for conn in self._conns:
            try:
                conn.send(("close", None))
            except (BrokenPipeError, OSError):
                pass
        for p in self._processes:
            p.join(self.timeout if p.is_alive() else 0.0)
            if p.is_alive():
                p.terminate()
                p.join(self.timeout)
            if p.is_alive():
                p.kill()
                p.join()
        for conn in self._conns:
            conn.close()
        self._closed_all = True

    def close_extras(self, **kwargs):
        if not self._closed_all:
            self._reap()

    def __del__(self):
        if not getattr(self, "_closed_all", True):
            self._reap()

"""A native vector env: N grasp envs in one process, stepped together.

``gym.make_vec(id, num_envs=N, **env_kwargs)`` returns a
:class:`GraspVectorEnv` for every registered id (``vectorization_mode="sync"``
or ``"async"`` still give gymnasium's wrappers around N :class:`GraspEnv`).
Sub-env ``i`` is the MDP of :mod:`graspgym.envs.grasp_env` with the
arguments ``env_kwargs``, and it reproduces ``gym.make(id, **env_kwargs)``
bitwise: after ``reset(seed=s)`` sub-env ``i`` (seeded ``s + i``) gives the
observations, rewards, terminations and infos that the single env reset
with ``seed=s + i`` gives for the same actions, episode after episode.

What is batched: the physics (:class:`graspgym.envs.world.BatchWorld`), one
solver call for all N disturbances (the warmed-up template solver's lookups;
a wrench it has not seen goes to that sub-env's own solver, which is what
the single env would call; only for the sub-envs whose wrench changed or
whose solver learned since), the action mapping, observation, reward,
termination and info (:meth:`graspgym.envs.task.GraspTask.evaluate`, one
compiled call). What stays per sub-env: its random generator and disturbance
process (each env draws from its own generator, in the single env's order).

Autoreset (``autoreset_mode``, declared in ``metadata["autoreset_mode"]``):
``NEXT_STEP`` (default, as gymnasium's ``SyncVectorEnv``): the step after an
episode ends resets that sub-env and returns its first observation, reward 0
and no termination; ``SAME_STEP``: the ending step resets at once and puts
the last observation and info in ``info["final_obs"]`` and
``info["final_info"]``; ``DISABLED``: reset ended sub-envs with
``reset(options={"reset_mask": mask})``. Infos follow gymnasium's vector
convention: every key holds an array over the sub-envs and ``"_key"`` marks
the sub-envs that set it; ``full_info=False`` keeps only ``is_success``
(and the final observation and info of ``SAME_STEP``), which is all a
learner reads. ``max_episode_steps`` (the registered time limit) truncates.
"""

from __future__ import annotations

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..forces.kernels import all_finite
from ..forces.solver import CHECK_RTOL
from .disturbances import uniform
from .grasp_env import EPISODE_STEPS, GraspEnv, _clip, observe
from .task import REWARD_TERMS, Evaluation
from .world import BatchWorld

__all__ = ["GraspVectorEnv"]


class _WorldView:
    """Sub-env ``k`` of a :class:`BatchWorld`, as the renderer reads a world."""

    def __init__(self, batch: BatchWorld, k: int):
        self._batch, self._k = batch, k
        for name in ("outline", "contact_points", "normals", "mu", "n", "grasp"):
            setattr(self, name, getattr(batch, name))
        self.body, self.fingers = batch.bodies[k], batch.fingers[k]

    @property
    def time(self) -> float:
        return float(self._batch.time[self._k])


class GraspVectorEnv(VectorEnv):
    """``num_envs`` grasp envs stepped together (module docstring)."""

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = EPISODE_STEPS,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        full_info: bool = True,
        **env_kwargs,
    ):
        if int(num_envs) != num_envs or num_envs < 1:
            raise ValueError(f"num_envs must be a whole number >= 1, got {num_envs!r}")
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            choices = ", ".join(m.value for m in AutoresetMode)
            raise ValueError(f"autoreset_mode must be one of {choices}, got {autoreset_mode!r}") from None
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be 'rgb_array' or None, got {render_mode!r}")
        if max_episode_steps is not None and (
            int(max_episode_steps) != max_episode_steps or max_episode_steps < 1
        ):
            raise ValueError(
                f"max_episode_steps must be a whole number >= 1 or None, got {max_episode_steps!r}"
            )
        self.env = env = GraspEnv(**env_kwargs)  # checks every argument; its configuration is every sub-env's
        N = self.num_envs = int(num_envs)
        self.metadata = {"render_modes": ["rgb_array"], "render_fps": 50, "autoreset_mode": mode}
        self.autoreset_mode = mode
        self.render_mode = render_mode
        self.full_info = bool(full_info)
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        grasp, world_kwargs = env.world._args
        self.world = BatchWorld(N, grasp, **world_kwargs)
        self.task, self.n = env.task, env.n
        self.single_observation_space = env.observation_space
        self.single_action_space = env.action_space
        self.observation_space = batch_space(env.observation_space, N)
        self.action_space = batch_space(env.action_space, N)
        self._template = env._template
        n = self.n
        self._rngs: list = [None] * N
        self._solvers: list = [None] * N
        self._processes: list = [None] * N
        self._history: list = [None] * N
        self._sources: list = [None] * N  # each sub-env's current wrench as its process made it
        self._held = np.zeros(N, dtype=bool)  # the optimum is the solver's answer for the current wrench
        self._wrench = np.zeros((N, 3))
        self._measured = np.zeros((N, 3))
        self._optimal = np.zeros((N, n))
        self._objective = np.zeros(N)
        self._found = np.ones(N, dtype=bool)
        self._base = np.zeros((N, n))
        self._command = np.zeros((N, n))
        self._prev_action = np.zeros((N, n), dtype=np.float32)
        self._potential = np.zeros(N)
        self._steps = np.zeros(N, dtype=np.int64)
        self._ended = np.zeros(N, dtype=bool)
        self._params = np.tile([env.mu, env.object_inertia()[0], env.disturbance.hi], (N, 1))  # mu, mass, F
        self._renderer = None

    # -- seeding and the solver ------------------------------------------------------
    def _rng(self, i: int) -> np.random.Generator:
        if self._rngs[i] is None:  # as gym.Env.np_random: seeded from entropy on first use
            self._rngs[i], _ = seeding.np_random()
        return self._rngs[i]

    def _solve(self, W: np.ndarray, envs: np.ndarray) -> tuple[np.ndarray, ...]:
        """Optimal normal forces, objective and found flags for the wrenches
        ``W`` of sub-envs ``envs``: one lookup in the template for all, the
        misses from each sub-env's own solver (bitwise what the single env
        gets); and which of those solvers learned (their answers may change)."""
        template = self._template
        X, hit = template.lookup_batch(W)
        if template.objective == "minimax":
            own = [self._solvers[i] for i in envs.tolist()]
            hit &= np.array([s is None or template.answers_for(s) for s in own], dtype=bool)
        fn, value, violation = template.checked_batch(X, W)
        hit &= violation <= CHECK_RTOL  # a hit that fails the check goes the single env's way too
        found, learned = np.ones(len(W), dtype=bool), np.zeros(len(W), dtype=bool)
        if hit.all():
            return fn, value, found, learned
        for j in np.flatnonzero(~hit).tolist():
            i = envs[j]
            if self._solvers[i] is None:  # the episode's first miss: a copy of the template, as it is
                self._solvers[i] = template.copy()
            before = self._solvers[i].revision
            sol = self._solvers[i].solve(W[j])
            fn[j], value[j], found[j] = sol.normal, sol.objective, sol.usable
            learned[j] = before is None or self._solvers[i].revision != before
        fn[~found], value[~found] = np.nan, np.inf
        return fn, value, found, learned

    def _sense(self, envs: np.ndarray, first: bool, changed: np.ndarray | None = None) -> None:
        """The wrist sensor's reading of sub-envs ``envs`` (delay, noise; the
        single env's ``_sense``), the optimum for the true wrench and the
        residual base for the sensed one. Where ``changed`` (a mask over
        ``envs``; default all) is False the wrench is the last one, and so is
        the optimum while the sub-env's solver has learned nothing since."""
        env = self.env
        delay, noise, scale = env.sensor_delay, env.obs_noise, env._wrench_scale
        if not (delay or noise):
            self._measured[envs] = self._wrench[envs]
        for i in envs.tolist() if delay or noise else ():
            wrench = self._wrench[i]
            if delay:
                if first:
                    self._history[i] = [wrench.copy()] * delay
                self._history[i].append(wrench.copy())
                wrench = self._history[i].pop(0)
            if noise:
                wrench = wrench + self._rngs[i].normal(0.0, noise, 3) * scale
            self._measured[i] = wrench
        rows = envs if changed is None else envs[changed | ~self._held[envs]]
        if len(rows):
            fn, value, found, learned = self._solve(self._wrench[rows], rows)
            self._optimal[rows], self._objective[rows], self._found[rows] = fn, value, found
            self._held[rows] = ~learned
            if not (delay or noise):  # the sensed wrench is the true one
                self._base[rows] = np.where(found[:, None], _clip(fn, 0.0, env.max_force), 0.0)
        if delay or noise:
            fn, _, found, learned = self._solve(self._measured[envs], envs)
            self._held[envs[learned]] = False
            self._base[envs] = np.where(found[:, None], _clip(fn, 0.0, env.max_force), 0.0)

    # -- action mapping ------------------------------------------------------------------
    def _check_actions(self, actions) -> np.ndarray:
        a = np.asarray(actions, dtype=float)
        if a.shape != (self.num_envs, self.n):
            raise ValueError(f"action must have shape ({self.num_envs}, {self.n}), got shape {a.shape}")
        if not all_finite(a):
            bad = np.flatnonzero(~np.isfinite(a).all(axis=1)).tolist()
            raise ValueError(f"action must be finite, got NaN or inf for sub-envs {bad}")
        return a

    def _to_force(self, a: np.ndarray) -> np.ndarray:
        return self.env._to_force(_clip(a, -1.0, 1.0), self._base)

    # -- the MDP -----------------------------------------------------------------------
    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        """Reset every sub-env, or those in ``options["reset_mask"]``; ``seed``
        an int seeds sub-env ``i`` with ``seed + i``, a list one seed each.
        ``options["disturbance"]`` as the single env takes it."""
        N = self.num_envs
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            mask = np.ones(N, dtype=bool)
        else:
            mask = np.asarray(mask)
            if mask.shape != (N,) or mask.dtype != np.bool_:
                raise ValueError(
                    f"options['reset_mask'] must be a boolean array of shape ({N},), got {mask!r}"
                )
        if seed is None:
            seeds = [None] * N
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(N)]
        else:
            seeds = list(seed)
            if len(seeds) != N:
                raise ValueError(f"seed must be an int, None or a list of {N} seeds, got {seed!r}")
        spec = dict(options.pop("disturbance", None) or {})
        if options:
            raise ValueError(
                f"unknown reset options {sorted(options)}; the options are 'disturbance' and 'reset_mask'"
            )
        envs = np.flatnonzero(mask)
        self._reset(envs, seeds, spec)
        return self._observation(), self._reset_info(envs)

    def _reset_info(self, envs: np.ndarray, stepped: tuple | None = None) -> dict:
        """The single env's reset info for ``envs``, with ``episode_params``;
        after a step that reset ``envs`` (``stepped``: the step's rules and
        the mask of the sub-envs that stepped), the step's info too: every
        other row is the state its sub-env stepped to, as the step's info has it."""
        if not self.full_info:
            return {}
        N = self.num_envs
        zero = np.zeros(N)
        rules = self.task.evaluate(self._command, self._objective, self.world, zero, zero)
        info = self._info(envs if stepped is None else np.arange(N), self._command, rules)
        if stepped is not None:
            step_rules, going = stepped
            info["reward_terms"] = {k: step_rules.terms[:, j].copy() for j, k in enumerate(REWARD_TERMS)}
            info["_reward_terms"] = going.copy()
        p = self._params
        info["episode_params"] = {"mu": p[:, 0].copy(), "mass": p[:, 1].copy(), "magnitude": p[:, 2].copy()}
        info["_episode_params"] = np.zeros(N, dtype=bool)
        info["_episode_params"][envs] = True
        return info

    def _reset(self, envs: np.ndarray, seeds, spec: dict) -> None:
        first = {k: spec[k] for k in ("theta", "magnitude", "torque") if k in spec}
        rest = {k: v for k, v in spec.items() if k not in first}
        env = self.env
        mu_range, mass_range, magnitude_range = env.mu_range, env.mass_range, env.magnitude_range
        params = self._params
        episode, processes, sources = env.disturbance.episode, self._processes, self._sources
        for i in envs.tolist():  # each env's draws in the single env's order (reset, _reset_world)
            if seeds[i] is not None:
                self._rngs[i], _ = seeding.np_random(seeds[i])
            rng = self._rng(i)
            if mu_range is not None:
                params[i, 0] = uniform(rng, *mu_range)
            if mass_range is not None:
                params[i, 1] = uniform(rng, *mass_range)
            if magnitude_range is not None:
                params[i, 2] = uniform(rng, *magnitude_range)
            self._solvers[i] = None  # the template answers until this episode meets a new wrench
            largest = None if magnitude_range is None else params[i, 2]
            process = processes[i] = episode(processes[i], largest, **rest)
            self._wrench[i] = sources[i] = process.reset(rng, **first)
        if mu_range is None and mass_range is None:
            self.world.reset(envs)
        else:
            self.world.reset(envs, mu=params[envs, 0], mass=params[envs, 1])
        self._sense(envs, first=True)
        command = np.where(self._found[envs, None], self._optimal[envs], 0.0)
        self._command[envs] = command
        self._prev_action[envs] = self.env.force_to_action(command, self._base[envs])
        self._potential[envs] = self._phi(envs)
        self._steps[envs] = 0
        self._ended[envs] = False

    def _phi(self, envs) -> np.ndarray:
        if not self.task.shaping:
            return np.zeros(len(envs))
        return self.task.potential(self._command[envs], self._optimal[envs])

    def step(self, actions):
        a = self._check_actions(actions)
        N = self.num_envs
        restart = self._ended if self.autoreset_mode == AutoresetMode.NEXT_STEP else np.zeros(N, bool)
        if self.autoreset_mode == AutoresetMode.DISABLED and self._ended.any():
            raise ValueError(
                f"sub-envs {np.flatnonzero(self._ended).tolist()} have ended: with autoreset_mode "
                "DISABLED, reset them with reset(options={'reset_mask': mask}) before stepping"
            )
        going = ~restart
        envs = np.flatnonzero(going)
        forces = self._to_force(a)
        self.world.step(forces, self._wrench, active=going if restart.any() else None)
        self._command[envs] = forces[envs]
        self._prev_action[envs] = _clip(a[envs], -1.0, 1.0).astype(np.float32)
        changed = np.zeros(len(envs), dtype=bool)
        for j, i in enumerate(envs.tolist()):
            wrench = self._processes[i].step(self._rngs[i])
            if wrench is not self._sources[i]:  # a process makes a new array for a new wrench
                self._wrench[i] = self._sources[i] = wrench
                changed[j] = True
        self._sense(envs, first=False, changed=changed)
        w = self.world
        phi = self._phi(np.arange(N))
        rules = self.task.evaluate(forces, self._objective, w, phi, self._potential)
        dropped, reward = rules.dropped, rules.reward
        self._potential = np.where(going, phi, self._potential)
        self._steps += going
        terminated = dropped & going
        truncated = np.zeros(N, dtype=bool)
        if self.max_episode_steps is not None:
            truncated = (self._steps >= self.max_episode_steps) & going
        success = {"is_success": ~dropped & going, "_is_success": going.copy()}
        ended = terminated | truncated
        reward = np.where(going, reward, 0.0)
        if restart.any():  # NEXT_STEP: the sub-envs that ended last step start again
            again = np.flatnonzero(restart)
            self._reset(again, [None] * N, {})
            info = {**self._reset_info(again, stepped=(rules, going)), **success}
        else:
            info = {**self._info(envs, forces, rules, terms=rules.terms), **success}
        obs = self._observation()
        self._ended = ended
        if self.autoreset_mode == AutoresetMode.SAME_STEP and ended.any():
            done = np.flatnonzero(ended)
            info["final_obs"], info["_final_obs"] = obs.copy(), ended.copy()
            final = {"final_info": self._subset(info, ended), "_final_info": ended.copy()}
            self._reset(done, [None] * N, {})
            obs = self._observation()
            last = {k: info[k] for k in ("final_obs", "_final_obs")}
            info = {**self._reset_info(done, stepped=(rules, going)), **success, **last, **final}
            self._ended = np.zeros(N, dtype=bool)
        return obs, reward, terminated, truncated, info

    # -- observation and info ------------------------------------------------------------
    def _observation(self) -> np.ndarray:
        w, env = self.world, self.env
        obs = np.empty((self.num_envs, env._k0 + 6 + 3 * self.n), dtype=np.float32)
        observe(
            self._measured, w.pose_error, w.velocity, w.contact_normal, w.contact_tangent,
            self._prev_action, env._obs_scale, obs,
        )  # fmt: skip
        return obs

    def _info(self, envs: np.ndarray, forces, rules: Evaluation, terms: np.ndarray | None = None) -> dict:
        """The single env's info for every sub-env, as arrays, with the reward
        ``terms`` (N, 5) when given; ``_key`` marks ``envs`` (nothing without
        ``full_info``)."""
        if not self.full_info:
            return {}
        N, w = self.num_envs, self.world
        info = {
            "optimal_normal_forces": self._optimal.copy(),
            "normal_forces": np.asarray(forces, float).copy(),
            "objective": rules.value,
            "optimal_objective": self._objective.copy(),
            "objective_ratio": rules.ratio,
            "mu_ratio": rules.mu_ratio,
            "pose_error": w.pose_error,
            "pattern": rules.pattern,
            "disturbance": self._wrench.copy(),
            "blew_up": w.blew_up,
        }
        if terms is not None:
            info["reward_terms"] = {k: terms[:, j].copy() for j, k in enumerate(REWARD_TERMS)}
        mask = np.zeros(N, dtype=bool)
        mask[envs] = True
        for key in list(info):  # one mask for all keys: infos replace masks, never write into them
            info["_" + key] = mask
        return info

    @staticmethod
    def _subset(info: dict, rows: np.ndarray) -> dict:
        """``info`` with its masks cut to ``rows`` (the final infos of ended sub-envs)."""
        out = {}
        for key, value in info.items():
            if key.startswith("_"):
                out[key] = value & rows
            elif isinstance(value, dict):
                out[key] = {k: v.copy() for k, v in value.items()}
            else:
                out[key] = value.copy()
        return out

    # -- rendering -----------------------------------------------------------------------
    def render(self):
        """The first sub-env's frame (``render_mode="rgb_array"``)."""
        if self.render_mode is None:
            return None
        from .rendering import Renderer

        if self._renderer is None:
            self._renderer = Renderer(
                _WorldView(self.world, 0), self.env.max_force, self.metadata["render_fps"]
            )
        w = self.world
        mu_ratio, _ = self.task.contact_states(w.contact_normal[0], w.contact_tangent[0], w.mus[0])
        return self._renderer.draw(self._command[0], self._wrench[0], mu_ratio)

    def close_extras(self, **kwargs):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

"""The grasp-holding MDP over ``N`` sub-envs, array-shaped: the one
implementation under :class:`graspgym.envs.grasp_env.GraspEnv` (a core of
one) and :class:`graspgym.envs.vector_env.GraspVectorEnv` (a core of ``N``).

The core holds every part of the MDP that the module docstring of
:mod:`graspgym.envs.grasp_env` documents: the arguments and their checks,
the batched world (:class:`graspgym.envs.world.BatchWorld`), the task's
rules (:class:`graspgym.envs.task.GraspTask`), the action mapping, the
sensor model (delay ring, noise), the per-episode draws, the observation
and the info arrays. The envs add only their Gymnasium API: seeding,
option parsing, time limits and autoreset, and the shape of their infos.

Per sub-env: a random generator (:attr:`GraspCore.rngs`, which the env
seeds), a disturbance process, a solver (a copy of the design solver made
on the episode's first wrench the warmed-up template has not seen; with
levels under ``norm``, a :class:`~graspgym.forces.deferred.DeferredNormSolver`
made at the episode's first wrench, the same answers without building
the level's solver) and
the episode's parameters :attr:`GraspCore.params` (friction, mass, largest
disturbance force, one row each). Each sub-env draws from its own
generator in the same order, so sub-env ``i`` of a core of ``N`` and a core
of one given the same generator run bitwise alike.

What is batched: the physics, one template lookup and check for every
sub-env's new wrench (the misses go to that sub-env's own solver, the
same answers :meth:`graspgym.forces.solver.ForceSolver.solve` gives; a
level's template under ``norm`` knows nothing, so there its sub-envs go
to their own solvers at once), the
action mapping, the observation and the rules (one compiled call).
"""

from __future__ import annotations

import inspect
from functools import lru_cache, partial

import numpy as np
from gymnasium.error import ResetNeeded
from gymnasium.utils import seeding
from numba import njit

from .. import checks
from ..forces.deferred import DeferredNormSolver
from ..forces.kernels import all_finite
from ..forces.solver import CHECK_RTOL, ForceSolution, ForceSolver
from ..objectives import check_objective
from .disturbances import Disturbance, make_disturbance, uniform
from .levels import LevelSpec, draw_level
from .task import Evaluation, GraspTask
from .world import BatchWorld

__all__ = [
    "GraspCore",
    "EPISODE_STEPS",
    "OBS_BOUND",
    "VEL_SCALE",
    "SPIN_SCALE",
    "ACTION_MODES",
    "clip",
    "check_reset_options",
    "with_core_arguments",
    "CoreReadout",
    "SubEnvView",
]

EPISODE_STEPS = 200  # the registered time limit [control steps]
OBS_BOUND = 10.0
VEL_SCALE = 0.1  # [m/s]
SPIN_SCALE = 2.0  # [rad/s]
ACTION_MODES = ("absolute", "residual")
PARAMS = ("mu", "mass", "magnitude")  # the columns of GraspCore.params, in the order they are drawn
RANDOM = "random"  # the grasp argument that draws a level per episode (RandomGrasp-v0)
MAX_LEVEL = 2**31 - 1  # levels of num_levels = 0 are drawn from [start_level, MAX_LEVEL)
_TEMPLATES: dict = {}


def clip(x, lo: float, hi: float) -> np.ndarray:
    """``np.clip`` without its dispatch overhead (small arrays, every step)."""
    return np.minimum(np.maximum(x, lo), hi)


@njit(cache=True)
def observe(measured, pose, velocity, normal, tangent, prev_action, scale, out) -> None:
    """Observation rows into ``out`` (N, k + 3n) float32: ``(measured wrench
    (unless ``scale`` has only 6 + 2n entries: no wrist sensor), pose error,
    velocity, contact normal, contact tangent) * scale`` clipped to
    ``+-OBS_BOUND`` (NaN stays NaN), then the previous action."""
    n = normal.shape[1]
    k0 = scale.shape[0] - 6 - 2 * n
    for r in range(out.shape[0]):
        for j in range(scale.shape[0]):
            if j < k0:
                x = measured[r, j]
            elif j < k0 + 3:
                x = pose[r, j - k0]
            elif j < k0 + 6:
                x = velocity[r, j - k0 - 3]
            elif j < k0 + 6 + n:
                x = normal[r, j - k0 - 6]
            else:
                x = tangent[r, j - k0 - 6 - n]
            v = x * scale[j]
            out[r, j] = -OBS_BOUND if v < -OBS_BOUND else (OBS_BOUND if v > OBS_BOUND else v)
        for i in range(n):
            out[r, scale.shape[0] + i] = prev_action[r, i]


def template_solver(grasp, objective: str, disturbance: Disturbance) -> ForceSolver:
    """A solver warmed up on the disturbance's grid at its two magnitude
    bounds, shared per process; every episode starts from it, so rollouts
    do not depend on earlier episodes."""
    magnitudes = (disturbance.lo, disturbance.hi)
    key = (grasp.key(), objective, magnitudes, disturbance.torque)
    if key not in _TEMPLATES:
        _TEMPLATES[key] = ForceSolver(grasp, objective).warm_up(disturbance.grid(magnitudes=magnitudes))
    return _TEMPLATES[key]


def check_reset_options(options: dict | None, allowed: tuple[str, ...]) -> dict:
    """The reset options as a dict; ``ValueError`` naming any other key."""
    options = dict(options or {})
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        names = " and ".join(f"'{k}'" for k in allowed)
        what = f"the only option is {names}" if len(allowed) == 1 else f"the options are {names}"
        raise ValueError(f"unknown reset options {unknown}; {what}")
    return options


@lru_cache(maxsize=2048)
def level_design_grasp(index: int, spec: LevelSpec, safety: float):
    """Level ``index``'s grasp at its friction times ``safety``, cached per level."""
    level = draw_level(index, spec)
    return level.grasp.with_mu(level.mu * safety)


@lru_cache(maxsize=2048)
def level_solver(index: int, spec: LevelSpec, objective: str, safety: float) -> ForceSolver:
    """The design solver of level ``index`` (:func:`level_design_grasp`),
    cached per level; not warmed up, so it answers the same whatever
    episode asks first (each episode learns in its own copy)."""
    return ForceSolver(level_design_grasp(index, spec, safety), objective)


@lru_cache(maxsize=2048)
def level_deferred(index: int, spec: LevelSpec, safety: float) -> DeferredNormSolver:
    """The :class:`~graspgym.forces.deferred.DeferredNormSolver` of level
    ``index``'s norm solver, having learned nothing, cached per level: each
    episode answers through a copy (as through a copy of :func:`level_solver`)."""
    level, build = draw_level(index, spec), partial(level_solver, index, spec, "norm", safety)
    normals = np.array([n / float(np.linalg.norm(n)) for n in level.normals])  # as Contact.planar: with_mu's
    return DeferredNormSolver(level.points, normals, level.grasp.center, level.mu * safety, build)


def clear_level_caches() -> None:
    """Forget every level drawn and every level's solver (as a process that meets only new levels)."""
    for cached in (draw_level, level_design_grasp, level_solver, level_deferred):
        cached.cache_clear()


class GraspCore:
    """``num_envs`` sub-envs of the grasp-holding MDP (module docstring);
    the arguments are :class:`graspgym.envs.grasp_env.GraspEnv`'s."""

    def __init__(
        self,
        num_envs: int = 1,
        objective: str = "norm",
        mu: float = 0.4,
        design_mu: float | None = None,
        safety: float = 0.8,
        disturbance="piecewise",
        max_force: float = 6.0,
        obs_noise: float = 0.0,
        sensor_delay: int = 0,
        observe_wrench: bool = True,
        mu_range=None,
        mass_range=None,
        magnitude_range=None,
        reward_weights: dict | None = None,
        quality_cost: str = "deviation",
        shaping: bool = False,
        gamma: float = 0.99,
        horizon: int = EPISODE_STEPS,
        action_mode: str = "absolute",
        residual_scale: float = 0.25,
        pos_tol: float = 0.01,
        ang_tol: float = 0.15,
        grasp="paper",
        scale: float = 0.04,
        mass: float = 0.5,
        gravity: float = 0.0,
        n_fingers: int = 3,
        num_levels: int = 0,
        start_level: int = 0,
    ):
        N = self.num_envs = checks.whole("num_envs", num_envs, 1)
        self.objective = check_objective(objective)
        self.action_mode = checks.choice("action_mode", action_mode, ACTION_MODES)
        self.max_force = checks.finite("max_force", max_force, positive=True)
        pos_tol = checks.finite("pos_tol", pos_tol, positive=True)
        ang_tol = checks.finite("ang_tol", ang_tol, positive=True)
        self.residual_scale = checks.finite("residual_scale", residual_scale, positive=True)
        self.safety = checks.interval("safety", safety, 0.0, 1.0, open_lo=True)
        self.obs_noise = checks.finite("obs_noise", obs_noise, minimum=0)
        self.sensor_delay = checks.whole("sensor_delay", sensor_delay, 0, unit="steps")
        self.observe_wrench = checks.flag("observe_wrench", observe_wrench)
        if not self.observe_wrench and action_mode == "residual":
            raise ValueError(
                "action_mode='residual' needs observe_wrench=True"
                " (its base is the optimum for the sensed wrench)"
            )
        self.mu_range = checks.value_range("mu_range", mu_range)
        self.mass_range = checks.value_range("mass_range", mass_range, positive=True)
        self.magnitude_range = checks.value_range("magnitude_range", magnitude_range, positive=True)
        self.num_levels = checks.whole("num_levels", num_levels, 0)
        most = MAX_LEVEL - 1 if self.num_levels == 0 else None  # unlimited levels: [start_level, MAX_LEVEL)
        self.start_level = checks.whole("start_level", start_level, 0, maximum=most)
        self.level_spec = LevelSpec(n_fingers) if isinstance(grasp, str) and grasp == RANDOM else None
        """what levels are drawn from (``grasp="random"``), or None: one object for every episode"""
        if self.level_spec is None:
            if (n_fingers, self.num_levels, self.start_level) != (3, 0, 0):
                raise ValueError("n_fingers, num_levels and start_level need grasp='random' (drawn levels)")
            self.world = BatchWorld(N, grasp, scale=scale, mass=mass, mu=mu, gravity=gravity)
        else:
            for name, value in (("mu_range", mu_range), ("mass_range", mass_range), ("design_mu", design_mu)):
                if value is not None:
                    raise ValueError(f"{name} must be None with grasp='random': each level has its own")
            first = draw_level(self.start_level, self.level_spec)
            self.world = BatchWorld(N, first.grasp, scale=1.0, mass=first.mass, mu=first.mu, gravity=gravity)
        self.mu = self.world.mu
        self.n = n = self.world.n
        self.task = GraspTask(
            self.objective,
            pos_tol=pos_tol,
            ang_tol=ang_tol,
            max_force=self.max_force,
            mu=self.mu,
            horizon=horizon,
            shaping=checks.flag("shaping", shaping),
            gamma=checks.interval("gamma", gamma, 0.0, 1.0),
            weights=reward_weights,
            quality_cost=quality_cost,
        )
        self.design_mu = self.mu if design_mu is None else checks.finite("design_mu", design_mu, minimum=0)
        design_grasp = self.world.grasp.with_mu(self.design_mu * self.safety)
        self.disturbance: Disturbance = make_disturbance(disturbance)
        f_max = self.disturbance.max_magnitude
        if self.magnitude_range is not None:  # the largest episode's scale
            f_max *= self.magnitude_range[1] / self.disturbance.hi
        reach = self.world.reach if self.level_spec is None else 0.5 * self.level_spec.across[1]
        self.wrench_scale = np.array([f_max, f_max, f_max * reach])
        """the wrist sensor's scale ``(F_max, F_max, F_max L)`` [N, N, N m]"""
        self.template = template_solver(design_grasp, self.objective, self.disturbance)
        """the warmed-up design solver every episode starts from (with levels:
        the first level's; each episode then starts from its level's, :meth:`_template`)"""
        self._templates = [self.template] * N  # each sub-env's, per level with levels
        moment = self.world.bodies[0].moment
        self.nominal_inertia = (self.world.mass, float(moment))
        """nominal mass [kg] and moment of inertia [kg m^2] of the object"""
        self.observation_size = (3 if self.observe_wrench else 0) + 6 + 3 * n
        self.geometry = np.zeros((N, 0 if self.level_spec is None else 4 * n + 1))
        """the observed grasp geometry of each sub-env's level (:meth:`_geometry_row`)"""
        self.observation_size += self.geometry.shape[1]
        self.levels = np.full(N, self.start_level, dtype=np.int64)
        """each sub-env's level (with ``grasp="random"``)"""
        self._k0 = 3 if self.observe_wrench else 0  # where the pose error starts in an observation
        self._unscale = np.concatenate(
            [self.wrench_scale, [pos_tol, pos_tol, ang_tol], [VEL_SCALE, VEL_SCALE, SPIN_SCALE]]
        )
        obs_scale = np.concatenate([1 / self._unscale, np.full(2 * n, 1 / self.max_force)])
        self._obs_scale = obs_scale[3 - self._k0 :]
        self.rngs: list = [None] * N
        """each sub-env's generator (the env seeds them; drawn from entropy on first use otherwise)"""
        self._solvers: list = [None] * N
        self._processes: list = [None] * N
        self._history: list = [None] * N
        self._sources: list = [None] * N  # each sub-env's current wrench as its process made it
        self._current = np.zeros(N, dtype=bool)  # the optimum is the solver's answer for the current wrench
        self.wrench = np.zeros((N, 3))
        """the disturbance the coming step applies [N, N, N m]"""
        self._sensor_model = bool(self.sensor_delay or self.obs_noise)
        self.measured = np.zeros((N, 3)) if self._sensor_model else self.wrench
        """the wrench as the wrist sensor reads it (delayed, noisy; without
        delay and noise the very array :attr:`wrench`)"""
        self.optimal = np.zeros((N, n))
        """the optimal normal forces for the true wrench at the design friction (NaN where none)"""
        self.optimum = np.zeros(N)
        """their criterion value ``J*`` (inf where none)"""
        self.found = np.ones(N, dtype=bool)
        """whether the optimum is usable"""
        self.base = np.zeros((N, n))
        """the residual base: the optimum for the sensed wrench, clipped (0 where none)"""
        self.command = np.zeros((N, n))
        """the commanded normal forces [N]"""
        self.prev_action = np.zeros((N, n), dtype=np.float32)
        self.potential = np.zeros(N)
        self.params = np.tile([self.mu, self.world.mass, self.disturbance.hi], (N, 1))
        """each sub-env's episode parameters, columns :data:`PARAMS`"""
        self._all = np.arange(N)
        self._restarted = None  # a copy's sub-envs not reset since its world restarted (__setstate__)

    def __setstate__(self, state: dict) -> None:
        """A copy (pickled or ``copy.deepcopy``) restarts its world (its
        contact state cannot be copied, :class:`BatchWorld`), so it steps
        only after each of its sub-envs is reset."""
        self.__dict__.update(state)
        self._restarted = np.ones(self.num_envs, dtype=bool)

    # -- what controllers read -------------------------------------------------------
    def design_grasp_of(self, i: int = 0):
        """The simulated grasp at the design friction ``design_mu * safety``
        (with levels: sub-env ``i``'s level at its friction times ``safety``)."""
        if self.level_spec is not None:
            return level_design_grasp(int(self.levels[i]), self.level_spec, self.safety)
        return self._template(i).grasp

    design_grasp = property(design_grasp_of, doc="Sub-env 0's :meth:`design_grasp_of`.")

    def design_solver(self, i: int = 0) -> ForceSolver:
        """A solver of the criterion at the design friction: a copy of the
        one sub-env ``i``'s episodes start from."""
        return self._template(i).copy()

    def _template(self, i: int) -> ForceSolver:
        """Sub-env ``i``'s design solver (with levels: its level's, built when first asked for)."""
        template = self._templates[i]
        if template is None:
            index = int(self.levels[i])
            template = self._templates[i] = level_solver(index, self.level_spec, self.objective, self.safety)
        return template

    def residual_base(self, solution: ForceSolution) -> np.ndarray:
        """Base of residual actions, from the optimal solution for the sensed
        wrench: its normal forces clipped to ``[0, max_force]`` (zero where it
        has none)."""
        return clip(solution.normal, 0.0, self.max_force) if solution.usable else np.zeros(self.n)

    def to_force(self, a: np.ndarray, base: np.ndarray) -> np.ndarray:
        """Normal forces [N] for actions inside the box (rows of them with their residual ``base``)."""
        if self.action_mode == "absolute":
            return (a + 1.0) * (0.5 * self.max_force)
        return clip(base + a * (self.residual_scale * self.max_force), 0.0, self.max_force)

    def force_to_action(self, forces, base) -> np.ndarray:
        """The action that commands ``forces`` [N] (clipped to the action box)
        around the residual ``base``."""
        f = np.asarray(forces, dtype=float)
        if self.action_mode == "absolute":
            a = 2.0 * f / self.max_force - 1.0
        else:
            a = (f - base) / (self.residual_scale * self.max_force)
        return clip(a, -1.0, 1.0).astype(np.float32)

    def decode_observation(self, observation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(wrench, pose_error, velocity)`` in SI units from observations
        (the inverse of their scaling; clipped entries stay clipped). Without
        the wrist sensor (``observe_wrench=False``) the wrench is NaN."""
        obs = np.asarray(observation, dtype=np.float64)
        k = self._k0
        physical = obs[..., : k + 6] * self._unscale[3 - k :]
        wrench = physical[..., :3] if k else np.full(obs.shape[:-1] + (3,), np.nan)
        return wrench, physical[..., k : k + 3], physical[..., k + 3 : k + 6]

    def decode_contacts(self, observation) -> tuple[np.ndarray, np.ndarray]:
        """Measured ``(normal, tangential)`` contact forces [N] per finger
        from observations (contact frames: ``f_n`` along the inward normal)."""
        obs = np.asarray(observation, dtype=np.float64)
        k, n = self._k0 + 6, self.n
        return obs[..., k : k + n] * self.max_force, obs[..., k + n : k + 2 * n] * self.max_force

    def check_actions(self, actions, shape: tuple) -> np.ndarray:
        """``actions`` as floats of ``shape``; ``ValueError`` for another shape or NaN/inf."""
        a = np.asarray(actions, dtype=float)
        if a.shape != shape:
            raise ValueError(f"action must have shape {shape}, got shape {a.shape}")
        if not all_finite(a):
            if len(shape) == 1:
                raise ValueError(f"action must be finite, got {a.tolist()}")
            bad = np.flatnonzero(~np.isfinite(a).all(axis=1)).tolist()
            raise ValueError(f"action must be finite, got NaN or inf for sub-envs {bad}")
        return a

    # -- the MDP ---------------------------------------------------------------------
    def rng(self, i: int) -> np.random.Generator:
        """Sub-env ``i``'s generator (from entropy on first use, as ``gym.Env.np_random``)."""
        if self.rngs[i] is None:
            self.rngs[i], _ = seeding.np_random()
        return self.rngs[i]

    def check_disturbance_option(self, spec) -> dict:
        """The ``disturbance`` reset option checked before anything changes:
        a dict of the process's arguments (:meth:`Disturbance.replaced`) and
        of the first draw's finite ``theta``, ``magnitude`` (> 0: a force's
        size, its direction ``theta``; with none the objective ratio has no
        optimum to compare with) and ``torque``."""
        if spec is None:
            return {}
        if not isinstance(spec, dict):
            raise ValueError(f"options['disturbance'] must be a dict, got {spec!r}")
        spec = dict(spec)
        for name in ("theta", "magnitude", "torque"):
            if name in spec:
                spec[name] = checks.finite(  # a force of size 0 has no optimum to compare with
                    f"options['disturbance'][{name!r}]", spec[name], positive=name == "magnitude"
                )
        self.disturbance.replaced(
            **{k: v for k, v in spec.items() if k not in ("theta", "magnitude", "torque")}
        )
        return spec

    def check_level_option(self, level, count: int) -> list | None:
        """The ``level`` reset option: one level index (whole, >= 0) for each
        of ``count`` sub-envs reset (an int for all), or None; only with levels."""
        if level is None:
            return None
        if self.level_spec is None:
            raise ValueError("options['level'] needs grasp='random' (drawn levels)")
        levels = [level] * count if np.ndim(level) == 0 else list(level)
        if len(levels) != count:
            raise ValueError(f"options['level'] must be one level or {count}, got {level!r}")
        return [checks.whole("options['level']", k, 0) for k in levels]

    def reset(self, envs, spec: dict | None = None, levels: list | None = None) -> None:
        """Start a new episode in sub-envs ``envs`` (indices): draw the
        ranged parameters (friction, mass, largest disturbance force, each
        only where it has a range), reset the world and the disturbance
        process (``spec``: the ``disturbance`` reset option), sense, and
        command the optimum."""
        spec = dict(spec or {})
        first = {k: spec.pop(k) for k in ("theta", "magnitude", "torque") if k in spec}
        envs = np.asarray(envs, dtype=np.int64)
        if self._restarted is not None:
            self._restarted[envs] = False
            self._restarted = self._restarted if self._restarted.any() else None
        ranges = (self.mu_range, self.mass_range, self.magnitude_range)
        params, processes, sources = self.params, self._processes, self._sources
        episode = self.disturbance.episode
        grasps = [] if self.level_spec is not None else None
        for i in envs.tolist():
            rng = self.rng(i)
            if grasps is not None:
                grasps.append(self._draw_level(i, rng, None if levels is None else levels[len(grasps)]))
            for j, bounds in enumerate(ranges):
                if bounds is not None:
                    params[i, j] = uniform(rng, *bounds)
            self._solvers[i] = None  # the template answers until this episode meets a new wrench
            largest = None if self.magnitude_range is None else params[i, 2]
            process = processes[i] = episode(processes[i], largest, **spec)
            self.wrench[i] = sources[i] = process.reset(rng, **first)
        if grasps is not None:
            self.world.reset(envs, mu=params[envs, 0], mass=params[envs, 1], grasps=grasps)
        elif self.mu_range is None and self.mass_range is None:
            self.world.reset(envs)
        else:
            self.world.reset(envs, mu=params[envs, 0], mass=params[envs, 1])
        self._sense(envs, first=True)
        command = np.where(self.found[envs, None], self.optimal[envs], 0.0)
        self.command[envs] = command
        self.prev_action[envs] = self.force_to_action(command, self.base[envs])
        self.potential[envs] = self._phi(envs)

    def _draw_level(self, i: int, rng: np.random.Generator, index: int | None = None):
        """Sub-env ``i``'s level for a new episode: ``index``, or drawn from
        ``[start_level, start_level + num_levels)`` (``num_levels = 0``: up to
        ``MAX_LEVEL``); its friction and mass become the episode's, its
        design solver the sub-env's. Returns the level's grasp."""
        if index is None:
            top = self.start_level + self.num_levels if self.num_levels else MAX_LEVEL
            index = int(rng.integers(self.start_level, top))
        level = draw_level(index, self.level_spec)
        self.levels[i] = level.index
        self.params[i, 0], self.params[i, 1] = level.mu, level.mass
        self._templates[i] = None  # built when the episode needs it (_template)
        self.geometry[i] = self._geometry_row(level)
        return level.grasp

    def _geometry_row(self, level) -> np.ndarray:
        """What the observation shows of a level's grasp: each contact's
        position about the centre of mass over ``across[1] / 2`` and its inward
        normal, as ``(x_1, y_1, nx_1, ny_1, ..., x_n, ...)``, then the design friction."""
        row = np.empty(4 * self.n + 1)
        grid = row[:-1].reshape(self.n, 4)
        grid[:, :2] = (level.points - level.grasp.center) / (0.5 * self.level_spec.across[1])
        grid[:, 2:] = level.normals
        row[-1] = level.mu * self.safety
        return row

    def step(self, actions: np.ndarray, going: np.ndarray | None = None) -> tuple[np.ndarray, Evaluation]:
        """Advance the sub-envs ``going`` (a mask; default all) by one step
        with ``actions`` (N, n), checked finite: the commanded forces and the
        task's rules on every row (rows not going keep their state)."""
        if self._restarted is not None:
            raise ResetNeeded(
                "this env is a copy (pickled or deep-copied), whose world restarted: reset it before stepping"
                f" (sub-envs not reset yet: {np.flatnonzero(self._restarted).tolist()})"
            )
        a = clip(actions, -1.0, 1.0)
        forces = self.to_force(a, self.base)
        self.world.step(forces, self.wrench, active=going)
        envs = self._all if going is None else np.flatnonzero(going)
        if going is None:
            self.command, self.prev_action = forces, a.astype(np.float32)
        else:
            self.command[envs] = forces[envs]
            self.prev_action[envs] = a[envs].astype(np.float32)
        processes, sources, rngs, current = self._processes, self._sources, self.rngs, self._current.tolist()
        stale = []  # the sub-envs whose optimum is not the one for their wrench
        for i in envs.tolist():
            wrench = processes[i].step(rngs[i])
            if wrench is not sources[i]:  # a process makes a new array for a new wrench
                self.wrench[i] = sources[i] = wrench
                stale.append(i)
            elif not current[i]:
                stale.append(i)
        self._sense(envs, first=False, stale=stale)
        phi = self._phi(self._all)
        rules = self.task.evaluate(forces, self.optimum, self.world, phi, self.potential)
        self.potential = phi if going is None else np.where(going, phi, self.potential)
        return forces, rules

    def rules_at_rest(self) -> Evaluation:
        """The rules of the current state with the shaping potentials at 0
        (a reset's info: nothing has been paid yet)."""
        zero = np.zeros(self.num_envs)
        return self.task.evaluate(self.command, self.optimum, self.world, zero, zero)

    def observation(self) -> np.ndarray:
        """Every sub-env's observation (N, :attr:`observation_size`) float32."""
        w = self.world
        obs = np.empty((self.num_envs, self.observation_size), dtype=np.float32)
        observe(
            self.measured, w.pose_error, w.velocity, w.contact_normal, w.contact_tangent,
            self.prev_action, self._obs_scale, obs,
        )  # fmt: skip
        if self.geometry.shape[1]:
            obs[:, self.observation_size - self.geometry.shape[1] :] = self.geometry
        return obs

    def info(self, forces, rules: Evaluation, row: int | None = None) -> dict:
        """The info entries (module docstring of :mod:`graspgym.envs.grasp_env`)
        of every sub-env as arrays (N, ...), or of sub-env ``row`` alone;
        the reward terms (``reward_terms``) are the caller's to add."""
        r = slice(None) if row is None else row
        w = self.world
        return {
            "optimal_normal_forces": self.optimal[r].copy(),
            "normal_forces": np.array(forces[r], dtype=float),
            "objective": rules.value[r],
            "optimal_objective": self.optimum[r].copy(),
            "objective_ratio": rules.ratio[r],
            "mu_ratio": rules.mu_ratio[r],
            "pose_error": w.pose_error[r],
            "pattern": rules.pattern[r],
            "disturbance": self.wrench[r].copy(),
            "blew_up": w.blew_up[r],
            **({} if self.level_spec is None else {"level": self.levels[r].copy()}),
        }

    def process(self, i: int) -> Disturbance:
        """Sub-env ``i``'s disturbance process of this episode."""
        return self._processes[i]

    def episode_params(self) -> dict:
        """Each sub-env's episode parameters as arrays, keyed by :data:`PARAMS`."""
        return {k: self.params[:, j].copy() for j, k in enumerate(PARAMS)}

    # -- sensing and the solver ------------------------------------------------------
    def _phi(self, envs) -> np.ndarray:
        if not self.task.shaping:
            return np.zeros(len(envs))
        return self.task.potential(self.command[envs], self.optimal[envs])

    def _solve(self, W: np.ndarray, envs: np.ndarray) -> tuple[np.ndarray, ...]:
        """:meth:`_solve_with` each sub-env's template (one call where all
        share one); with levels under ``norm``, every row from its episode's
        solver (a level's template learns nothing, so it has no hit)."""
        if self.level_spec is None:
            return self._solve_with(self.template, W, envs)
        if self.objective == "norm":
            return self._solve_own(
                W, envs, np.zeros(len(W), dtype=bool), np.empty((len(W), self.n)), np.empty(len(W))
            )
        groups: dict = {}
        for j, i in enumerate(envs.tolist()):
            groups.setdefault(id(self._template(i)), []).append(j)
        out = (np.empty((len(W), self.n)), np.empty(len(W)), np.empty(len(W), bool), np.empty(len(W), bool))
        for rows in groups.values():
            rows = np.asarray(rows)
            part = self._solve_with(self._templates[envs[rows[0]]], W[rows], envs[rows])
            for o, p in zip(out, part):
                o[rows] = p
        return out

    def _solve_with(self, template: ForceSolver, W: np.ndarray, envs: np.ndarray) -> tuple[np.ndarray, ...]:
        """Optimal normal forces, objective and found flags for the wrenches
        ``W`` of sub-envs ``envs``: one lookup in the template for all, the
        misses from each sub-env's own solver (what a solver of the episode
        answers); and which of those solvers learned (their answers may change)."""
        if template.objective == "norm" and template.revision == (0, 0):  # knows nothing: no hit
            fn, value, hit = np.empty((len(W), self.n)), np.empty(len(W)), np.zeros(len(W), dtype=bool)
        else:
            X, hit = template.lookup_batch(W)
            if template.objective == "minimax":
                own = [self._solvers[i] for i in envs.tolist()]
                hit &= np.array([s is None or template.answers_for(s) for s in own], dtype=bool)
            fn, value, violation = template.checked_batch(X, W)
            hit &= violation <= CHECK_RTOL  # a hit that fails the check goes to the episode's solver
        return self._solve_own(W, envs, hit, fn, value)

    def _solve_own(self, W, envs, hit, fn, value) -> tuple[np.ndarray, ...]:
        """:meth:`_solve_with`'s misses (``~hit``) from each sub-env's own
        solver, made on the episode's first miss (:meth:`_episode_solver`)."""
        found, learned = np.ones(len(W), dtype=bool), np.zeros(len(W), dtype=bool)
        if hit.all():
            return fn, value, found, learned
        for j in np.flatnonzero(~hit).tolist():
            i = envs[j]
            solver = self._solvers[i]
            if solver is None:
                solver = self._solvers[i] = self._episode_solver(i)
            before = solver.revision
            fn[j], value[j], found[j] = solver.answer(W[j])
            learned[j] = before is None or solver.revision != before
        fn[~found], value[~found] = np.nan, np.inf
        return fn, value, found, learned

    def _episode_solver(self, i: int):
        """Sub-env ``i``'s solver of this episode: a copy of its template as
        it is, or under ``norm`` with levels the template's answers without
        building it (:class:`~graspgym.forces.deferred.DeferredNormSolver`,
        bitwise the copy's)."""
        if self.level_spec is None or self.objective != "norm":
            return self._template(i).copy()
        return level_deferred(int(self.levels[i]), self.level_spec, self.safety).copy()

    def _sense(self, envs: np.ndarray, first: bool, stale=None) -> None:
        """The wrist sensor's reading of sub-envs ``envs``, the optimum for
        the true wrench and the residual base for the sensed one; the optimum
        is solved anew only for the sub-envs in ``stale`` (default all of
        ``envs``): those whose wrench changed or whose solver learned since."""
        sensed = self._sensor_model  # the sensed wrench differs from the true one
        if sensed:
            self._read_sensor(envs, first)
        rows = envs if stale is None else stale
        if len(rows):
            rows = np.asarray(rows, dtype=np.int64)
            fn, value, found, learned = self._solve(self.wrench[rows], rows)
            self.optimal[rows], self.optimum[rows], self.found[rows] = fn, value, found
            self._current[rows] = ~learned
            if not sensed:  # the sensed wrench is the true one
                self.base[rows] = np.where(found[:, None], clip(fn, 0.0, self.max_force), 0.0)
        if sensed:
            fn, _, found, learned = self._solve(self.measured[envs], envs)
            self._current[envs[learned]] = False
            self.base[envs] = np.where(found[:, None], clip(fn, 0.0, self.max_force), 0.0)

    def _read_sensor(self, envs: np.ndarray, first: bool) -> None:
        """:attr:`measured` of sub-envs ``envs``: the wrench ``sensor_delay``
        steps old (a ring of the last wrenches, filled with the first on
        ``first``) plus Gaussian noise ``obs_noise`` times the wrench scale,
        from each sub-env's generator (called only with delay or noise)."""
        delay, noise = self.sensor_delay, self.obs_noise
        for i in envs.tolist():
            wrench = self.wrench[i]
            if delay:
                if first:
                    self._history[i] = [wrench.copy()] * delay
                self._history[i].append(wrench.copy())
                wrench = self._history[i].pop(0)
            if noise:
                wrench = wrench + self.rngs[i].normal(0.0, noise, 3) * self.wrench_scale
            self.measured[i] = wrench


def with_core_arguments(init):
    """Decorate an env's ``__init__(self, ..., **kwargs)``, whose ``kwargs``
    go to :class:`GraspCore`, so that its signature lists the core's
    arguments (keyword-only) in place of ``**kwargs``: ``inspect`` and
    ``gym.make``'s callers see every argument, declared once, here."""
    own = [p for p in inspect.signature(init).parameters.values() if p.kind is not p.VAR_KEYWORD]
    names = {p.name for p in own}
    core = list(inspect.signature(GraspCore.__init__).parameters.values())[2:]  # self, num_envs
    extra = [p.replace(kind=p.KEYWORD_ONLY) for p in core if p.name not in names]
    init.__signature__ = inspect.Signature(own + extra)
    return init


def _delegate(name: str) -> property:
    return property(lambda self: getattr(self.core, name), doc=f"The core's ``{name}``.")


class CoreReadout:
    """What controllers read off an env over a :class:`GraspCore` (its
    ``core``): the configuration, the design and the observation's layout,
    of sub-env ``row`` (0; a :class:`SubEnvView` reads another)."""

    core: GraspCore
    row: int = 0
    objective = _delegate("objective")
    n = _delegate("n")
    max_force = _delegate("max_force")
    action_mode = _delegate("action_mode")
    residual_scale = _delegate("residual_scale")
    safety = _delegate("safety")
    mu = _delegate("mu")
    design_mu = _delegate("design_mu")
    disturbance = _delegate("disturbance")
    task = _delegate("task")
    observe_wrench = _delegate("observe_wrench")
    obs_noise = _delegate("obs_noise")
    sensor_delay = _delegate("sensor_delay")
    mu_range = _delegate("mu_range")
    mass_range = _delegate("mass_range")
    magnitude_range = _delegate("magnitude_range")

    @property
    def control_dt(self) -> float:
        """Duration of one control step [s]."""
        return self.core.world.control_dt

    @property
    def design_grasp(self):
        """The simulated grasp at the design friction (the row's level with levels)."""
        return self.core.design_grasp_of(self.row)

    def object_inertia(self) -> tuple[float, float]:
        """Nominal mass [kg] and moment of inertia about the centre of mass
        [kg m^2] of the held object (the ``mass`` argument: with
        ``mass_range`` the episode's mass differs and is not told; with
        levels, the row's level's object)."""
        core, k = self.core, self.row
        if core.level_spec is None:
            return core.nominal_inertia
        return float(core.world.masses[k]), float(core.world.bodies[k].moment)

    def design_solver(self) -> ForceSolver:
        """A solver of the env's criterion at the design friction: a copy of
        the warmed-up one every episode starts from."""
        return self.core.design_solver(self.row)

    # -- the truth an observation may hide (what an oracle controller is told) ------
    @property
    def wrench(self) -> np.ndarray:
        """The disturbance wrench the coming step applies [N, N, N m] (a copy)."""
        return self.core.wrench[self.row].copy()

    @property
    def measured_wrench(self) -> np.ndarray:
        """The wrench as the wrist sensor reads it now (delayed, noisy; a copy)."""
        return self.core.measured[self.row].copy()

    @property
    def episode_params(self) -> dict:
        """This episode's world friction, object mass and largest disturbance
        force (the process's ``hi``; drawn at reset where ranged)."""
        return {k: float(self.core.params[self.row, j]) for j, k in enumerate(PARAMS)}

    def action_to_force(self, action) -> np.ndarray:
        """Normal forces [N] for an action (clipped to the action box)."""
        return self.core.to_force(clip(np.asarray(action, dtype=float), -1.0, 1.0), self.core.base[self.row])

    def force_to_action(self, forces, base=None) -> np.ndarray:
        """The action that commands ``forces`` [N] (clipped to the action box);
        in residual mode around ``base`` (default: the row's residual base)."""
        return self.core.force_to_action(forces, self.core.base[self.row] if base is None else base)

    def residual_base(self, solution: ForceSolution | None = None) -> np.ndarray:
        """Base of residual actions: from ``solution`` (the optimal solution
        for a sensed wrench), its normal forces clipped to ``[0, max_force]``
        (zero where it has none); without it, the row's current base."""
        return self.core.base[self.row].copy() if solution is None else self.core.residual_base(solution)

    def decode_observation(self, observation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(wrench, pose_error, velocity)`` in SI units from observations
        (the inverse of their scaling; clipped entries stay clipped). Without
        the wrist sensor (``observe_wrench=False``) the wrench is NaN."""
        return self.core.decode_observation(observation)

    def decode_contacts(self, observation) -> tuple[np.ndarray, np.ndarray]:
        """Measured ``(normal, tangential)`` contact forces [N] per finger
        from observations (contact frames: ``f_n`` along the inward normal)."""
        return self.core.decode_contacts(observation)


class SubEnvView(CoreReadout):
    """Sub-env ``row`` of a vector env, read as a single env by a controller
    (:class:`agents.expert.OptimalForceExpert` takes it): its spaces, design,
    action mapping and observation decoding."""

    def __init__(self, core: GraspCore, row: int, action_space, observation_space):
        self.core, self.row = core, checks.whole("row", row, 0, maximum=core.num_envs - 1)
        self.action_space, self.observation_space = action_space, observation_space

    @property
    def unwrapped(self) -> SubEnvView:
        return self

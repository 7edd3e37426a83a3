"""``graspgym/ThreeFinger-v0``, ``graspgym/PolygonGrasp-v0`` and the three
variants of ThreeFinger-v0 (section Variants): hold an object between
force-controlled fingers under random disturbances.

The world (:mod:`graspgym.envs.world`) is a planar grasp in SI units: by default
(ThreeFinger-v0) the paper's square held at the middles of its left (A),
right (B) and top (C) sides; ``grasp`` takes any planar preset or
:class:`graspgym.Grasp` with an outline (PolygonGrasp-v0 defaults to the
four-fingered square), and the spaces follow its finger count ``n``. No
gravity by default; a disturbance wrench (:mod:`graspgym.envs.disturbances`) acts
at the centre of mass. The agent commands the ``n`` normal forces; friction
does the rest. The optimal-force solver gives the reference forces ``f*`` for the
current disturbance at the design friction ``design_mu * safety``.

Action: ``Box(-1, 1, (n,), float32)``. ``absolute`` mode: ``f = (a + 1) / 2 *
max_force``. ``residual`` mode: ``f = f*(w_measured) + a * residual_scale *
max_force``, clipped to ``[0, max_force]``. Out-of-range actions are clipped;
NaN, infinite or wrongly shaped ones raise ``ValueError``.
``force_to_action`` / ``action_to_force`` convert.

Observation: ``Box(-10, 10, (9 + 3n,), float32)`` (18 for three fingers),
clipped to the bounds (``observe_wrench=False`` drops indices 0-2: ``6 + 3n``
entries, every later index shifted down by 3):

====== ==================================================== =======================
index  quantity                                             scale
====== ==================================================== =======================
0-2    disturbance (fx, fy, mz) as a wrist F/T sensor reads  F_max, F_max, F_max * L
       it (Gaussian noise ``obs_noise`` times the scale)
3-5    pose error (dx, dy, dphi) from the initial pose       pos_tol, pos_tol, ang_tol
6-8    velocity (vx, vy, omega)                              0.1 m/s, 0.1 m/s, 2 rad/s
9..    measured normal contact forces (n)                    max_force
       measured tangential contact forces (n)                max_force
       previous command, in action units (n)                 1
====== ==================================================== =======================

``F_max`` is the disturbance's largest force, ``L`` the largest distance of a
contact from the centre of mass.

Reward (:mod:`graspgym.envs.task`, weights in ``reward_weights``): while
the object is held ``hold - pose - quality`` with ``hold = 1`` and the
bounded, normalized costs ``pose = 0.3 min(|(dx, dy)| / pos_tol + |dphi| /
ang_tol, 1)`` and ``quality = 0.5 d / (1 + d)``, ``d = |r - 1|`` (``d = r``
with ``quality_cost="effort"``, which pays for holding with less than the
design optimum), ``r`` the objective ratio: the criterion's value for the
commanded forces over its optimum ``J*`` for the true disturbance at the
design friction (``(1 + J) / (1 + J*)`` for entropy, whose optimum can be
0). A held step earns at least 0.2. On the step the object
slips out: ``drop = -T (0.3 + 0.5)`` (``T`` = ``horizon`` = 200 steps), the
smallest penalty with which every episode held to the time limit earns more
than every episode that drops, whatever the forces. ``shaping=True`` adds
``gamma phi(s') - phi(s)`` with ``phi = -|f_cmd - f*| / max_force``
(potential-based, so the optimal policy is unchanged).

Termination: the object slips out (``|(dx, dy)| > pos_tol`` or ``|dphi| >
ang_tol``) or the physics blows up (``info["blew_up"]``). Truncation: the time
limit (``max_episode_steps`` = ``horizon`` = 200 steps = 4 s at 50 Hz).

info: ``optimal_normal_forces``, ``normal_forces`` (commanded), ``objective``,
``optimal_objective``, ``objective_ratio``, ``mu_ratio`` (measured
``|f_t| / (mu f_n)``, NaN where separated), ``pose_error``, ``pattern``
(measured limit states), ``disturbance``, ``blew_up``,
``reward_terms``; ``is_success`` (held so far, so on the last step of an
episode: held to the time limit, or dropped), as SB3's evaluation reads it.

Arguments: ``objective``, ``mu`` (world friction), ``design_mu`` (the friction
the solver assumes, default ``mu``), ``safety`` (design friction factor: the
solver uses ``design_mu * safety``), ``disturbance`` (process name, dict or
Disturbance), ``max_force``, ``obs_noise``, ``sensor_delay`` (steps by which
the wrench reading lags), ``observe_wrench`` (the wrist sensor is in the
observation), ``mu_range``, ``mass_range``, ``magnitude_range`` (per-episode
draws, below), ``reward_weights``, ``quality_cost`` (``"deviation"`` or
``"effort"``, :mod:`graspgym.envs.task`), ``shaping`` (default off), ``gamma``,
``horizon`` (the time limit the drop penalty is sized for), ``action_mode``,
``residual_scale``, ``pos_tol``, ``ang_tol``, ``grasp`` (preset name or
Grasp), ``scale`` (metres per grasp unit), ``mass``, ``gravity``,
``render_mode`` (``rgb_array`` or ``human``).

Variants
--------
Each variant is ThreeFinger-v0 registered with other arguments
(:data:`graspgym.envs.ENV_KWARGS`; ``gym.make`` overrides any of them). The
reference optimum ``f*`` of the reward and of the objective ratio stays the
solver's for the true wrench at the design friction; controllers see only
the observation. Blind and Uncertain pay for effort
(``quality_cost="effort"``, with ``reward_weights`` pose 0.1 and quality
0.7, so the effort term outweighs small pose errors; a ``reward_weights``
given to ``gym.make`` replaces this dict whole, the other weights back at
their defaults; entropy needs ``quality_cost="deviation"``): the design
optimum carries the safety factor (and on Uncertain a nominal friction), a
margin the expert needs for the wrench it estimates or the friction it is
not told, and a learner is paid for holding with less.

* ``graspgym/ThreeFingerBlind-v0`` (``observe_wrench=False``): no wrist
  force/torque sensor. The observation (15 entries) drops the disturbance;
  what is left (pose error, velocity, measured contact forces, previous
  command) determines it through Newton-Euler, ``M dv/dt = w + R(phi) G
  f_meas``, which the expert's :class:`agents.expert.WrenchEstimator`
  inverts, one step late. ``residual`` actions need the sensor.
* ``graspgym/ThreeFingerDelay-v0`` (``sensor_delay=3``, ``obs_noise=0.05``,
  ``disturbance`` ``walk_impulse``): the wrench reading is 3 steps (60 ms) old
  and noisy (Gaussian, 0.05 of the wrench scale ``F_max`` = 4 N) while the
  wrench changes fast: a random walk (``walk_angle=0.3`` rad and
  ``walk_magnitude=0.2`` of the magnitude range per step, over 0.5-2 N) plus
  kicks (probability 0.05 per step, up to the largest magnitude, lasting 3
  steps).
* ``graspgym/ThreeFingerUncertain-v0``: per episode, at reset and from the
  env's ``np_random`` (in this order; each only where it has a range), the
  world friction ``mu ~ U[mu_range]`` (default [0.25, 0.5]), the object mass
  ``m ~ U[mass_range]`` (default [0.3, 0.8] kg; the moment of inertia
  follows) and the disturbance scale: the episode's largest force ``F ~
  U[magnitude_range]`` (default [1, 3] N) and the process scaled by ``F /
  hi`` (magnitudes in ``[lo F / hi, F]``). Controllers are told the nominal
  values only: the solver designs at ``design_mu * safety`` (``design_mu =
  0.4``), :meth:`GraspEnv.object_inertia` is the nominal mass's. The draws
  are in :attr:`GraspEnv.episode_params` and in ``reset``'s
  ``info["episode_params"]``; the measured friction ratios use the
  episode's friction.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numba import njit

from ..forces.kernels import all_finite
from ..forces.solver import ForceSolution, ForceSolver
from ..objectives import check_objective
from .disturbances import Disturbance, make_disturbance, uniform
from .task import DEFAULT_REWARD_WEIGHTS, REWARD_TERMS, Evaluation, GraspTask
from .world import GraspWorld

__all__ = ["GraspEnv", "DEFAULT_REWARD_WEIGHTS", "EPISODE_STEPS"]

EPISODE_STEPS = 200  # the registered time limit [control steps]
OBS_BOUND = 10.0
VEL_SCALE = 0.1  # [m/s]
SPIN_SCALE = 2.0  # [rad/s]
_TEMPLATES: dict = {}


def _clip(x, lo: float, hi: float) -> np.ndarray:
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


def _check_range(name: str, value, positive: bool = False):
    """``(lo, hi)`` floats with ``0 <= lo <= hi`` finite (``lo > 0`` if
    ``positive``), or None for a fixed value."""
    if value is None:
        return None
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        lo = hi = math.nan
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo <= hi and (lo > 0 or not positive)):
        bound = "0 < lo" if positive else "0 <= lo"
        raise ValueError(
            f"{name} must be a range [lo, hi] of finite numbers with {bound} <= hi, got {value!r}"
        )
    return lo, hi


def _template_solver(grasp, objective: str, disturbance: Disturbance) -> ForceSolver:
    """A solver warmed up on the disturbance's grid at its two magnitude
    bounds, shared per process; every episode starts from a copy of it, so
    rollouts do not depend on earlier episodes."""
    magnitudes = (disturbance.lo, disturbance.hi)
    key = (grasp.key(), objective, magnitudes, disturbance.torque)
    if key not in _TEMPLATES:
        _TEMPLATES[key] = ForceSolver(grasp, objective).warm_up(disturbance.grid(magnitudes=magnitudes))
    return _TEMPLATES[key]


def _number(name: str, value) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None


def _check_arguments(action_mode, **numbers) -> None:
    """``ValueError`` naming the first scalar constructor argument out of its
    domain (``numbers``: ``max_force``, ``pos_tol``, ``ang_tol``,
    ``residual_scale``, ``safety``, ``obs_noise``, ``sensor_delay``; the
    world checks ``mu``, ``mass``, ``scale``)."""
    if action_mode not in ("absolute", "residual"):
        raise ValueError(f"action_mode must be 'absolute' or 'residual', got {action_mode!r}")
    v = {k: _number(k, x) for k, x in numbers.items()}
    for name in ("max_force", "pos_tol", "ang_tol", "residual_scale"):
        if not math.isfinite(v[name]) or v[name] <= 0:
            raise ValueError(f"{name} must be a positive finite number, got {numbers[name]!r}")
    if not 0 < v["safety"] <= 1:
        raise ValueError(f"safety must be in (0, 1], got {numbers['safety']!r}")
    if not math.isfinite(v["obs_noise"]) or v["obs_noise"] < 0:
        raise ValueError(f"obs_noise must be a finite number >= 0, got {numbers['obs_noise']!r}")
    delay = v["sensor_delay"]
    if not math.isfinite(delay) or int(delay) != delay or delay < 0:
        raise ValueError(
            f"sensor_delay must be a whole number of steps >= 0, got {numbers['sensor_delay']!r}"
        )


class GraspEnv(gym.Env):
    """See the module docstring for the MDP.

    Controllers (the expert, baselines) read the env through
    :attr:`design_grasp`, :attr:`objective`, :attr:`max_force`, :attr:`n`,
    :attr:`disturbance`, :attr:`observe_wrench`, :attr:`control_dt`,
    :meth:`object_inertia`, :meth:`design_solver`, :meth:`residual_base`,
    :meth:`decode_observation`, :meth:`decode_contacts`,
    :meth:`action_to_force` and :meth:`force_to_action`.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 50}

    def __init__(
        self,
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
        render_mode: str | None = None,
    ):
        self.objective = check_objective(objective)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}"
            )
        _check_arguments(
            action_mode=action_mode,
            max_force=max_force,
            pos_tol=pos_tol,
            ang_tol=ang_tol,
            residual_scale=residual_scale,
            safety=safety,
            obs_noise=obs_noise,
            sensor_delay=sensor_delay,
        )
        self.sensor_delay = int(sensor_delay)
        self.observe_wrench = bool(observe_wrench)
        if not self.observe_wrench and action_mode == "residual":
            raise ValueError(
                "action_mode='residual' needs observe_wrench=True"
                " (its base is the optimum for the sensed wrench)"
            )
        self.mu_range = _check_range("mu_range", mu_range)
        self.mass_range = _check_range("mass_range", mass_range, positive=True)
        self.magnitude_range = _check_range("magnitude_range", magnitude_range, positive=True)
        self.safety, self.max_force = float(safety), float(max_force)
        self.obs_noise = float(obs_noise)
        self.action_mode, self.residual_scale = action_mode, float(residual_scale)
        self.render_mode = render_mode
        self.world = GraspWorld(grasp, scale=scale, mass=mass, mu=mu, gravity=gravity)
        self.mu = self.world.mu
        self._nominal_inertia = (self.world.mass, self.world.moment)
        self.task = GraspTask(
            objective,
            pos_tol=float(pos_tol),
            ang_tol=float(ang_tol),
            max_force=self.max_force,
            mu=self.mu,
            horizon=horizon,
            shaping=bool(shaping),
            gamma=float(gamma),
            weights=reward_weights,
            quality_cost=quality_cost,
        )
        n = self.n = self.world.n
        self.design_mu = self.mu if design_mu is None else _number("design_mu", design_mu)
        if not math.isfinite(self.design_mu) or self.design_mu < 0:
            raise ValueError(f"design_mu must be a finite number >= 0, got {design_mu!r}")
        self.design_grasp = self.world.grasp.with_mu(self.design_mu * self.safety)
        """the simulated grasp at the design friction ``design_mu * safety``"""
        self.disturbance: Disturbance = make_disturbance(disturbance)
        f_max = self.disturbance.max_magnitude
        if self.magnitude_range is not None:  # the largest episode's scale
            f_max *= self.magnitude_range[1] / self.disturbance.hi
        self._wrench_scale = np.array([f_max, f_max, f_max * self.world.reach])
        self._template = _template_solver(self.design_grasp, objective, self.disturbance)
        self._solver, self._held = self._template.copy(), None
        self.action_space = spaces.Box(-1.0, 1.0, (n,), np.float32)
        self._k0 = 3 if self.observe_wrench else 0  # where the pose error starts in the observation
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (self._k0 + 6 + 3 * n,), np.float32)
        self._unscale = np.concatenate(
            [self._wrench_scale, [pos_tol, pos_tol, ang_tol], [VEL_SCALE, VEL_SCALE, SPIN_SCALE]]
        )
        obs_scale = np.concatenate([1 / self._unscale, np.full(2 * n, 1 / self.max_force)])
        self._obs_scale = obs_scale[3 - self._k0 :]
        self.episode_params = {"mu": self.mu, "mass": self.world.mass, "magnitude": self.disturbance.hi}
        """this episode's world friction, object mass and largest disturbance force
        (the process's ``hi``; drawn at reset where ranged)"""
        self._renderer = None
        self._episode_disturbance = None
        self._wrench = np.zeros(3)
        self._measured = np.zeros(3)
        self._command = np.zeros(n)
        self._optimal = None
        self._base = None

    # -- what controllers read -----------------------------------------------------------
    @property
    def control_dt(self) -> float:
        """Duration of one control step [s]."""
        return self.world.control_dt

    def object_inertia(self) -> tuple[float, float]:
        """Nominal mass [kg] and moment of inertia about the centre of mass
        [kg m^2] of the held object (the ``mass`` argument: with
        ``mass_range`` the episode's mass differs and is not told)."""
        return self._nominal_inertia

    def design_solver(self) -> ForceSolver:
        """A solver of the env's criterion at the design friction: a copy of
        the warmed-up one every episode starts from."""
        return self._template.copy()

    def residual_base(self, solution: ForceSolution) -> np.ndarray:
        """Base of residual actions, from the optimal solution for the sensed
        wrench: its normal forces clipped to ``[0, max_force]`` (zero where it
        has none)."""
        return _clip(solution.normal, 0.0, self.max_force) if solution.usable else np.zeros(self.n)

    # -- action mapping --------------------------------------------------------------
    def action_to_force(self, action) -> np.ndarray:
        """Normal forces [N] for an action (clipped to the action box)."""
        return self._to_force(_clip(np.asarray(action, dtype=float), -1.0, 1.0))

    def _to_force(self, a: np.ndarray, base: np.ndarray | None = None) -> np.ndarray:
        """Normal forces [N] for actions inside the box (rows of them with
        their residual ``base``, default this env's)."""
        if self.action_mode == "absolute":
            return (a + 1.0) * (0.5 * self.max_force)
        base = self._base if base is None else base
        return _clip(base + a * (self.residual_scale * self.max_force), 0.0, self.max_force)

    def force_to_action(self, forces, base=None) -> np.ndarray:
        """The action that commands ``forces`` [N] (clipped to the action box);
        in residual mode around ``base`` (default: the current residual base)."""
        f = np.asarray(forces, dtype=float)
        if self.action_mode == "absolute":
            a = 2.0 * f / self.max_force - 1.0
        else:
            a = (f - (self._base if base is None else base)) / (self.residual_scale * self.max_force)
        return _clip(a, -1.0, 1.0).astype(np.float32)

    def decode_observation(self, observation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(wrench, pose_error, velocity)`` in SI units from an observation
        (the inverse of its scaling; clipped entries stay clipped). Without
        the wrist sensor (``observe_wrench=False``) the wrench is NaN."""
        obs = np.asarray(observation, dtype=np.float64)
        k = self._k0
        physical = obs[..., : k + 6] * self._unscale[3 - k :]
        wrench = physical[..., :3] if k else np.full(obs.shape[:-1] + (3,), np.nan)
        return wrench, physical[..., k : k + 3], physical[..., k + 3 : k + 6]

    def decode_contacts(self, observation) -> tuple[np.ndarray, np.ndarray]:
        """Measured ``(normal, tangential)`` contact forces [N] per finger
        from an observation (contact frames: ``f_n`` along the inward normal)."""
        obs = np.asarray(observation, dtype=np.float64)
        k, n = self._k0 + 6, self.n
        return obs[..., k : k + n] * self.max_force, obs[..., k + n : k + 2 * n] * self.max_force

    # -- the MDP -----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        spec = dict(options.pop("disturbance", None) or {})
        if options:
            raise ValueError(f"unknown reset options {sorted(options)}; the only option is 'disturbance'")
        self._reset_world()
        self._solver, self._held = self._template.copy(), None
        first = {k: spec.pop(k) for k in ("theta", "magnitude", "torque") if k in spec}
        largest = None if self.magnitude_range is None else self.episode_params["magnitude"]
        self._episode_disturbance = self.disturbance.episode(self._episode_disturbance, largest, **spec)
        self._wrench = self._episode_disturbance.reset(self.np_random, **first)
        self._sense(first=True)
        self._command = self._optimal.normal.copy() if self._optimal.usable else np.zeros(self.n)
        self._prev_action = self.force_to_action(self._command)
        self._potential = self._phi()
        obs = self._observation()
        info = self._info(self._command, self._evaluate(self._command, 0.0, 0.0), terms=False)
        info["episode_params"] = dict(self.episode_params)
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action):
        action = _clip(self._check_action(action), -1.0, 1.0)
        forces = self._to_force(action)
        self.world.step(forces, self._wrench)
        self._command, self._prev_action = forces, action.astype(np.float32)
        self._wrench = self._episode_disturbance.step(self.np_random)
        self._sense()
        phi = self._phi()
        rules = self._evaluate(forces, phi, self._potential)
        self._potential = phi
        dropped = bool(rules.dropped[0])
        info = self._info(forces, rules, terms=True)
        info["is_success"] = not dropped  # held so far: on the episode's last step, its outcome
        if self.render_mode == "human":
            self.render()
        return self._observation(), float(rules.reward[0]), dropped, False, info

    # -- parts of reset and step --------------------------------------------------------
    def _reset_world(self) -> None:
        """Draw this episode's ranged parameters from ``np_random``, in the
        order friction, mass, largest disturbance force (each only where it
        has a range), and reset the world with them."""
        p = {"mu": self.mu, "mass": self._nominal_inertia[0], "magnitude": self.disturbance.hi}
        for key, bounds in (
            ("mu", self.mu_range),
            ("mass", self.mass_range),
            ("magnitude", self.magnitude_range),
        ):
            if bounds is not None:
                p[key] = uniform(self.np_random, *bounds)
        self.episode_params = p
        if self.mu_range is None and self.mass_range is None:
            self.world.reset()
        else:
            self.world.reset(mu=p["mu"], mass=p["mass"])

    def _check_action(self, action) -> np.ndarray:
        a = np.asarray(action, dtype=float)
        if a.shape != (self.n,):
            raise ValueError(f"action must have shape ({self.n},), got shape {a.shape}")
        if not all_finite(a):
            raise ValueError(f"action must be finite, got {a.tolist()}")
        return a

    def _sense(self, first: bool = False) -> None:
        """The wrench as the wrist sensor reports it (``sensor_delay`` steps
        old, with Gaussian noise), the optimum for the true wrench, and the
        residual base for the sensed one."""
        wrench = self._wrench
        if self.sensor_delay:
            if first:
                self._history = [wrench] * self.sensor_delay
            self._history.append(wrench)
            wrench = self._history.pop(0)
        if self.obs_noise:
            wrench = wrench + self.np_random.normal(0.0, self.obs_noise, 3) * self._wrench_scale
        self._measured = wrench
        previous = self._optimal
        self._optimal, self._held = self._solver.solve_held(self._wrench, self._held)
        if self.sensor_delay or self.obs_noise:  # the sensed wrench is another
            self._base = self.residual_base(self._solver.solve(wrench))
        elif self._optimal is not previous:
            self._base = self.residual_base(self._optimal)

    def _phi(self) -> float:
        if not (self.task.shaping and self._optimal.usable):
            return 0.0
        return float(self.task.potential(self._command, self._optimal.normal))

    def _optimum(self) -> float:
        """``J*`` of the usable optimum (NaN where there is none: no objective ratio)."""
        return self._optimal.objective if self._optimal.usable else math.nan

    def _observation(self) -> np.ndarray:
        w = self.world.batch
        obs = np.empty((1, self._k0 + 6 + 3 * self.n), dtype=np.float32)
        observe(
            self._measured[None], w.pose_error, w.velocity, w.contact_normal, w.contact_tangent,
            self._prev_action[None], self._obs_scale, obs,
        )  # fmt: skip
        return obs[0]

    def _evaluate(self, forces, phi: float, phi_prev: float) -> Evaluation:
        """The task's rules on this step (a batch of one)."""
        one = np.array([self._optimum(), phi, phi_prev])
        return self.task.evaluate(forces[None], one[:1], self.world.batch, one[1:2], one[2:])

    def _info(self, forces, rules: Evaluation, terms: bool) -> dict:
        return {
            "optimal_normal_forces": self._optimal.normal.copy(),
            "normal_forces": np.asarray(forces, float),
            "objective": float(rules.value[0]),
            "optimal_objective": self._optimal.objective,
            "objective_ratio": float(rules.ratio[0]),
            "mu_ratio": rules.mu_ratio[0],
            "pose_error": self.world.pose_error,
            "pattern": rules.pattern[0],
            "disturbance": self._wrench.copy(),
            "blew_up": self.world.blew_up,
            "reward_terms": dict(zip(REWARD_TERMS, rules.terms[0].tolist())) if terms else {},
        }

    # -- rendering -----------------------------------------------------------------------
    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' to gym.make")
            return None
        from .rendering import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.world, self.max_force, self.metadata["render_fps"])
        mu_ratio, _ = self.task.contact_states(
            self.world.contact_normal, self.world.contact_tangent, self.world.mu
        )
        frame = self._renderer.draw(self._command, self._wrench, mu_ratio)
        if self.render_mode == "human":
            self._renderer.show(frame)
            return None
        return frame

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

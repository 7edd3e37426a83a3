"""``graspgym/ThreeFinger-v0`` and ``graspgym/PolygonGrasp-v0``: hold an
object between force-controlled fingers under random disturbances.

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
clipped to the bounds:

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

Reward, term by term (weights in ``reward_weights``):

* ``hold``: ``+1`` while the object is held;
* ``pose``: ``-(|(dx, dy)| / pos_tol + |dphi| / ang_tol)``;
* ``quality``: ``-min(|r - 1|, 5)`` with ``r`` the objective ratio: the
  criterion's value for the commanded forces over its optimum ``J*`` for the
  true disturbance (``(1 + J) / (1 + J*)`` for entropy, whose optimum can be 0);
* ``drop``: ``-1`` on the step the object slips out;
* ``shaping`` (``shaping=True``): ``gamma * phi(s') - phi(s)`` with
  ``phi = -|f_cmd - f*| / max_force``, potential-based so the optimal policy
  is unchanged.

Termination: the object slips out (``|(dx, dy)| > pos_tol`` or ``|dphi| >
ang_tol``) or the physics blows up (``info["blew_up"]``). Truncation: the time
limit (``max_episode_steps`` = 200 steps = 4 s at 50 Hz).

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
the wrench reading lags), ``reward_weights``, ``shaping``, ``gamma``, ``action_mode``,
``residual_scale``, ``pos_tol``, ``ang_tol``, ``grasp`` (preset name or
Grasp), ``scale`` (metres per grasp unit), ``mass``, ``gravity``,
``render_mode`` (``rgb_array`` or ``human``).
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..forces.kernels import all_finite, finish
from ..forces.solver import ForceSolver
from ..objectives import OBJECTIVES, check_objective
from .disturbances import Disturbance, make_disturbance
from .world import GraspWorld

__all__ = ["GraspEnv", "DEFAULT_REWARD_WEIGHTS"]


def _clip(x, lo: float, hi: float) -> np.ndarray:
    """``np.clip`` without its dispatch overhead (small arrays, every step)."""
    return np.minimum(np.maximum(x, lo), hi)


DEFAULT_REWARD_WEIGHTS = {"hold": 1.0, "pose": 0.5, "quality": 1.0, "drop": 20.0, "shaping": 1.0}
OBS_BOUND = 10.0
VEL_SCALE = 0.1  # [m/s]
SPIN_SCALE = 2.0  # [rad/s]
SLIP_RATIO = 0.98  # measured friction ratio counted as slipping
SEPARATION_FORCE = 1e-3  # [N] measured normal force counted as separated
_TEMPLATES: dict = {}


def _template_solver(grasp, objective: str, magnitudes) -> ForceSolver:
    """A solver warmed up on a fixed grid, shared per process; every episode
    starts from a copy of it, so rollouts do not depend on earlier episodes."""
    key = (grasp.key(), objective, tuple(magnitudes))
    if key not in _TEMPLATES:
        t = np.radians(np.arange(0.0, 360.0, 2.0))
        W = np.concatenate([m * np.column_stack([np.cos(t), np.sin(t), 0 * t]) for m in magnitudes])
        _TEMPLATES[key] = ForceSolver(grasp, objective).warm_up(W)
    return _TEMPLATES[key]


class GraspEnv(gym.Env):
    """See the module docstring for the MDP."""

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
        reward_weights: dict | None = None,
        shaping: bool = True,
        gamma: float = 0.99,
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
        if action_mode not in ("absolute", "residual"):
            raise ValueError(f"action_mode must be 'absolute' or 'residual', got {action_mode!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}"
            )
        for name, v in (
            ("max_force", max_force),
            ("pos_tol", pos_tol),
            ("ang_tol", ang_tol),
            ("residual_scale", residual_scale),
        ):
            if not math.isfinite(v) or v <= 0:
                raise ValueError(f"{name} must be a positive finite number, got {v!r}")
        if not 0 < safety <= 1:
            raise ValueError(f"safety must be in (0, 1], got {safety!r}")
        if not math.isfinite(obs_noise) or obs_noise < 0:
            raise ValueError(f"obs_noise must be a finite number >= 0, got {obs_noise!r}")
        if int(sensor_delay) != sensor_delay or sensor_delay < 0:
            raise ValueError(f"sensor_delay must be a whole number of steps >= 0, got {sensor_delay!r}")
        self.sensor_delay = int(sensor_delay)
        weights = dict(DEFAULT_REWARD_WEIGHTS)
        for k, v in (reward_weights or {}).items():
            if k not in weights:
                raise ValueError(f"unknown reward weight {k!r}; choose from {', '.join(weights)}")
            weights[k] = float(v)
        self.reward_weights = weights
        self.mu, self.safety, self.max_force = float(mu), float(safety), float(max_force)
        self.obs_noise, self.shaping, self.gamma = float(obs_noise), bool(shaping), float(gamma)
        self.action_mode, self.residual_scale = action_mode, float(residual_scale)
        self.pos_tol, self.ang_tol = float(pos_tol), float(ang_tol)
        self.render_mode = render_mode
        self.world = GraspWorld(grasp, scale=scale, mass=mass, mu=mu, gravity=gravity)
        n = self.n = self.world.n
        self.design_mu = self.mu if design_mu is None else float(design_mu)
        if not math.isfinite(self.design_mu) or self.design_mu < 0:
            raise ValueError(f"design_mu must be a finite number >= 0, got {design_mu!r}")
        self.design_grasp = self.world.grasp.with_mu(self.design_mu * self.safety)
        self.disturbance: Disturbance = make_disturbance(disturbance)
        f_max = self.disturbance.max_magnitude
        self._wrench_scale = np.array([f_max, f_max, f_max * self.world.reach])
        self._template = _template_solver(
            self.design_grasp, objective, (self.disturbance.lo, self.disturbance.hi)
        )
        self._solver = self._template.copy()
        self._kind = OBJECTIVES.index(objective)
        self.action_space = spaces.Box(-1.0, 1.0, (n,), np.float32)
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (9 + 3 * n,), np.float32)
        self._obs_scale = np.concatenate(
            [
                1 / self._wrench_scale,
                [1 / pos_tol, 1 / pos_tol, 1 / ang_tol],
                [1 / VEL_SCALE, 1 / VEL_SCALE, 1 / SPIN_SCALE],
                np.full(2 * n, 1 / self.max_force),
                np.ones(n),
            ]
        )
        self._unscale = np.concatenate(
            [self._wrench_scale, [pos_tol, pos_tol, ang_tol], [VEL_SCALE, VEL_SCALE, SPIN_SCALE]]
        )
        self._renderer = None
        self._wrench = np.zeros(3)
        self._measured = np.zeros(3)
        self._command = np.zeros(n)
        self._optimal = None
        self._base = None

    # -- action mapping --------------------------------------------------------------
    def action_to_force(self, action) -> np.ndarray:
        """Normal forces [N] for an action (clipped to the action box)."""
        a = _clip(np.asarray(action, dtype=float), -1.0, 1.0)
        if self.action_mode == "absolute":
            return (a + 1.0) * (0.5 * self.max_force)
        return _clip(self._base + a * (self.residual_scale * self.max_force), 0.0, self.max_force)

    def force_to_action(self, forces) -> np.ndarray:
        """The action that commands ``forces`` [N] (clipped to the action box)."""
        f = np.asarray(forces, dtype=float)
        if self.action_mode == "absolute":
            a = 2.0 * f / self.max_force - 1.0
        else:
            a = (f - self._base) / (self.residual_scale * self.max_force)
        return _clip(a, -1.0, 1.0).astype(np.float32)

    def decode_observation(self, observation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(wrench, pose_error, velocity)`` in SI units from an observation
        (the inverse of its scaling; clipped entries stay clipped)."""
        physical = np.asarray(observation, dtype=np.float64)[..., :9] * self._unscale
        return physical[..., :3], physical[..., 3:6], physical[..., 6:9]

    # -- the MDP -----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        spec = options.pop("disturbance", None)
        if options:
            raise ValueError(f"unknown reset options {sorted(options)}; the only option is 'disturbance'")
        self.world.reset()
        self._solver = self._template.copy()
        process = self.disturbance
        overrides = {}
        if spec is not None:
            spec = dict(spec)
            name = spec.pop("process", process.process)
            overrides = {k: spec.pop(k) for k in ("theta", "magnitude", "torque") if k in spec}
            if name != process.process or spec:
                kwargs = dict(vars(process))
                kwargs = {
                    k: kwargs[k]
                    for k in (
                        "switch_prob",
                        "walk_angle",
                        "walk_magnitude",
                        "impulse_prob",
                        "impulse_scale",
                        "impulse_steps",
                    )
                }
                kwargs.update(spec)
                process = Disturbance(
                    name, (self.disturbance.lo, self.disturbance.hi), self.disturbance.torque, **kwargs
                )
        self._episode_disturbance = process
        self._wrench = process.reset(self.np_random, **overrides)
        self._sense(first=True)
        self._optimal = self._solve(self._wrench)
        self._base = self._reference(self._measured)
        self._command = self._optimal.normal.copy() if self._optimal.usable else np.zeros(self.n)
        self._prev_action = self.force_to_action(self._command)
        self._potential = self._phi()
        self._steps = 0
        obs = self._observation()
        info = self._info(self._command, self._objective_ratio(self._command))
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action):
        action = self._check_action(action)
        forces = self.action_to_force(action)
        self.world.step(forces, self._wrench)
        self._command, self._prev_action = forces, _clip(action, -1.0, 1.0).astype(np.float32)
        self._wrench = self._episode_disturbance.step(self.np_random)
        self._sense()
        self._optimal = self._solve(self._wrench)
        self._base = self._reference(self._measured)
        dropped = self._dropped()
        quality = self._objective_ratio(forces)  # (value, ratio), for the reward and the info
        reward, terms = self._reward(quality[1], dropped)
        self._steps += 1
        info = self._info(forces, quality, terms)
        info["is_success"] = not dropped  # held so far: on the episode's last step, its outcome
        if self.render_mode == "human":
            self.render()
        return self._observation(), reward, dropped, False, info

    # -- parts of step -----------------------------------------------------------------
    def _check_action(self, action) -> np.ndarray:
        a = np.asarray(action, dtype=float)
        if a.shape != (self.n,):
            raise ValueError(f"action must have shape ({self.n},), got shape {a.shape}")
        if not all_finite(a):
            raise ValueError(f"action must be finite, got {a.tolist()}")
        return a

    def _sense(self, first: bool = False) -> None:
        """The wrench as the wrist sensor reports it: ``sensor_delay`` steps
        old, with Gaussian noise."""
        wrench = self._wrench
        if self.sensor_delay:
            if first:
                self._history = [wrench] * self.sensor_delay
            self._history.append(wrench)
            wrench = self._history.pop(0)
        if self.obs_noise:
            noise = self.np_random.normal(0.0, self.obs_noise, 3) * self._wrench_scale
            self._measured = wrench + noise
        else:
            self._measured = wrench

    def _solve(self, wrench):
        return self._solver.solve(wrench)

    def _reference(self, measured) -> np.ndarray:
        """Base of residual actions: optimal forces for the measured wrench."""
        if measured is self._wrench:
            sol = self._optimal
        else:
            sol = self._solve(measured)
        return _clip(sol.normal, 0.0, self.max_force) if sol.usable else np.zeros(self.n)

    def _dropped(self) -> bool:
        dx, dy, dphi = self.world.pose_error.tolist()
        return self.world.blew_up or math.hypot(dx, dy) > self.pos_tol or abs(dphi) > self.ang_tol

    def _objective_ratio(self, forces) -> tuple[float, float]:
        value = float(finish(np.asarray(forces, float), self.n, self._kind, 1.0)[1])
        best = self._optimal.objective
        if not self._optimal.usable:
            return value, float("nan")
        if self.objective == "entropy":
            return value, (1.0 + value) / (1.0 + best)
        return value, value / best if best > 0 else float("nan")

    def _phi(self) -> float:
        if not self._optimal.usable:
            return 0.0
        d = self._command - self._optimal.normal
        return -math.sqrt(float(d @ d)) / self.max_force

    def _reward(self, ratio: float, dropped: bool) -> tuple[float, dict]:
        w = self.reward_weights
        dx, dy, dphi = self.world.pose_error.tolist()
        terms = {
            "hold": 0.0 if dropped else w["hold"],
            "pose": -w["pose"] * (math.hypot(dx, dy) / self.pos_tol + abs(dphi) / self.ang_tol),
            "quality": -w["quality"] * (min(abs(ratio - 1.0), 5.0) if math.isfinite(ratio) else 5.0),
            "drop": -w["drop"] if dropped else 0.0,
            "shaping": 0.0,
        }
        if self.shaping:
            phi = self._phi()
            terms["shaping"] = w["shaping"] * ((0.0 if dropped else self.gamma * phi) - self._potential)
            self._potential = phi
        return float(sum(terms.values())), terms

    def _measured_ratio(self) -> np.ndarray:
        fn, ft, mu = self.world.contact_normal, self.world.contact_tangent, self.mu
        return np.array(
            [abs(t) / (mu * n) if n > SEPARATION_FORCE and mu > 0 else math.nan for n, t in zip(fn, ft)]
        )

    def _observation(self) -> np.ndarray:
        w = self.world
        raw = np.concatenate([self._measured, w.pose_error, w.velocity, w.contact_normal, w.contact_tangent])
        k = 9 + 2 * self.n
        obs = np.empty(k + self.n, dtype=np.float32)
        obs[:k] = _clip(raw * self._obs_scale[:k], -OBS_BOUND, OBS_BOUND)
        obs[k:] = self._prev_action
        return obs

    def _info(self, forces, quality: tuple[float, float], terms: dict | None = None) -> dict:
        value, ratio = quality
        mu_ratio = self._measured_ratio()
        states = [
            "separate" if n <= SEPARATION_FORCE else ("slip" if r >= SLIP_RATIO else "stick")
            for n, r in zip(self.world.contact_normal, mu_ratio)
        ]
        return {
            "optimal_normal_forces": self._optimal.normal,
            "normal_forces": np.asarray(forces, float),
            "objective": value,
            "optimal_objective": self._optimal.objective,
            "objective_ratio": ratio,
            "mu_ratio": mu_ratio,
            "pose_error": self.world.pose_error,
            "pattern": "/".join(states),
            "disturbance": self._wrench,
            "blew_up": self.world.blew_up,
            "reward_terms": terms or {},
        }

    # -- rendering -----------------------------------------------------------------------
    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' to gym.make")
            return None
        from .rendering import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.world, self.max_force, self.metadata["render_fps"])
        frame = self._renderer.draw(self._command, self._wrench, self._measured_ratio())
        if self.render_mode == "human":
            self._renderer.show(frame)
            return None
        return frame

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

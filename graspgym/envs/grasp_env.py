"""``graspgym/ThreeFinger-v0``, ``graspgym/PolygonGrasp-v0``,
``graspgym/RandomGrasp-v0`` and the three variants of ThreeFinger-v0
(section Variants): hold an object between force-controlled fingers under
random disturbances.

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
       with levels (``grasp="random"``): per contact ``i``,   ``D_max / 2``, 1
       its position ``(x_i, y_i)`` about the centre of mass
       and inward normal ``(nx_i, ny_i)`` (4n); the design
       friction ``mu * safety`` (1)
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
limit, ``horizon`` = 200 steps = 4 s at 50 Hz (the ``T`` the drop penalty is
sized for, so an env given ``horizon`` alone ends its episodes there), or
sooner where ``max_episode_steps`` (the registered time limit) is smaller.

info: ``optimal_normal_forces``, ``normal_forces`` (commanded), ``objective``,
``optimal_objective``, ``objective_ratio``, ``mu_ratio`` (measured
``|f_t| / (mu f_n)``, NaN where separated; measured in each finger's design
contact frame, so above 1 where a finger has slid past its edge's end onto
a vertex or the next edge, as on RandomGrasp-v0's short edges while the
object slips away), ``pose_error``, ``pattern``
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
``render_mode`` (``rgb_array`` or ``human``); with ``grasp="random"``
(drawn levels, below) ``n_fingers`` (2 to 5), ``num_levels`` (0: unlimited)
and ``start_level``.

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
* ``graspgym/RandomGrasp-v0`` (``grasp="random"``, disturbance magnitudes
  0.25-1 N): every episode draws a level, a deterministic convex object and
  grasp (:mod:`graspgym.envs.levels`: 3 to 8 vertices, 4 to 12 cm across,
  aspect ratio up to 3, ``n_fingers`` fingers with force closure at a
  Ferrari-Canny margin of at least 0.15, friction ``U[0.3, 0.7]``, mass
  ``U[0.2, 0.8]`` kg), from ``[start_level, start_level + num_levels)``
  with the env's generator (``num_levels = 0``: any level from
  ``start_level`` on), as Procgen's ``num_levels`` and ``start_level`` do;
  train on some levels and evaluate on others (``start_level=1_000_000``),
  or name one with ``reset(options={"level": k})``.
  The world rebuilds the object at reset; the design friction is the
  level's times ``safety``, and the observation ends with the level's
  geometry ``D_max / 2`` = 6 cm per unit (``4n + 1`` entries: 31 for three
  fingers). ``info["level"]`` names the level; ``design_grasp``,
  ``design_solver()`` and ``object_inertia()`` describe the current one.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .. import checks
from .core import (
    EPISODE_STEPS,
    OBS_BOUND,
    CoreReadout,
    GraspCore,
    check_reset_options,
    with_core_arguments,
)
from .task import DEFAULT_REWARD_WEIGHTS, REWARD_TERMS
from .world import WorldView

__all__ = ["GraspEnv", "DEFAULT_REWARD_WEIGHTS", "EPISODE_STEPS"]


class GraspEnv(CoreReadout, gym.Env):
    """See the module docstring for the MDP: a :class:`graspgym.envs.core.GraspCore`
    of one sub-env behind Gymnasium's ``Env`` API.

    Controllers (the expert, baselines) read the env through
    :attr:`design_grasp`, :attr:`objective`, :attr:`max_force`, :attr:`n`,
    :attr:`disturbance`, :attr:`observe_wrench`, :attr:`control_dt`,
    :meth:`object_inertia`, :meth:`design_solver`, :meth:`residual_base`,
    :meth:`decode_observation`, :meth:`decode_contacts`,
    :meth:`action_to_force` and :meth:`force_to_action`.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 50}

    @with_core_arguments
    def __init__(self, render_mode: str | None = None, **kwargs):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}"
            )
        self.core = core = GraspCore(1, **kwargs)
        """the MDP (a core of one sub-env)"""
        self.render_mode = render_mode
        self.world = WorldView(core.world, 0)
        """the simulated world (row 0 of the core's batch)"""
        self.action_space = spaces.Box(-1.0, 1.0, (self.n,), np.float32)
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (core.observation_size,), np.float32)
        self._renderer = None
        self._steps = 0  # control steps of this episode

    # -- what controllers read -----------------------------------------------------------
    @property
    def episode_disturbance(self):
        """This episode's disturbance process (:mod:`graspgym.envs.disturbances`)."""
        return self.core.process(0)

    @property
    def command(self) -> np.ndarray:
        """The commanded normal forces [N] (a copy)."""
        return self.core.command[0].copy()

    # -- action mapping --------------------------------------------------------------

    # -- the MDP -----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode. ``options``: ``"disturbance"``, a dict of the
        process's arguments and of the first draw's ``theta``, ``magnitude``,
        ``torque``; ``"level"``, the level to play (drawn levels only)."""
        options = check_reset_options(options, ("disturbance", "level"))
        core = self.core
        spec = core.check_disturbance_option(options.get("disturbance"))
        levels = core.check_level_option(options.get("level"), 1)
        super().reset(seed=None if seed is None else checks.whole("seed", seed, 0))
        core.rngs[0] = self.np_random
        core.reset([0], spec, levels)
        self._steps = 0
        info = self._info(core.info(core.command, core.rules_at_rest(), row=0))
        info["reward_terms"] = {}
        info["episode_params"] = self.episode_params
        if self.render_mode == "human":
            self.render()
        return core.observation()[0], info

    def step(self, action):
        core = self.core
        a = core.check_actions(action, (self.n,))
        forces, rules = core.step(a[None])
        self._steps += 1
        dropped = bool(rules.dropped[0])
        info = self._info(core.info(forces, rules, row=0))
        info["reward_terms"] = dict(zip(REWARD_TERMS, rules.terms[0].tolist()))
        info["is_success"] = not dropped  # held so far: on the episode's last step, its outcome
        if self.render_mode == "human":
            self.render()
        truncated = self._steps >= core.task.horizon  # the drop penalty's T (a TimeLimit may end sooner)
        return core.observation()[0], float(rules.reward[0]), dropped, truncated, info

    @staticmethod
    def _info(info: dict) -> dict:
        """The core's info of sub-env 0 with its scalars as Python numbers."""
        info["objective"], info["objective_ratio"] = float(info["objective"]), float(info["objective_ratio"])
        info["blew_up"] = bool(info["blew_up"])
        return info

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
        frame = self._renderer.draw(self.core.command[0], self.core.wrench[0], mu_ratio)
        if self.render_mode == "human":
            self._renderer.show(frame)
            return None
        return frame

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

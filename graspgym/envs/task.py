"""The grasp-holding task: the rules of the MDP, apart from the world that
simulates it and the env that exposes it (in the manner of panda-gym's Task).

Every rule works elementwise on arrays, so one env and a batch of envs share
one implementation: the leading axes are the batch, the last axis (where
there is one) runs over ``(dx, dy, dphi)`` or over the fingers.

Reward, term by term (weights ``w`` in ``reward_weights``, defaults in
:data:`DEFAULT_REWARD_WEIGHTS`)::

    hold     +w_hold                                   while the object is held
    pose     -w_pose    min(|(dx, dy)| / pos_tol + |dphi| / ang_tol, 1)
    quality  -w_quality d / (1 + d)                    r: objective ratio (NaN: cost w_quality)
             d = |r - 1| (quality_cost="deviation", the default) or d = r ("effort")
    drop     -w_drop T (w_pose + w_quality)            once, when the object slips out
    shaping  w_shaping (gamma phi(s') - phi(s)),  phi = -|f_cmd - f*| / max_force   (optional)

On the step that drops, only ``drop`` (and ``shaping``) are paid. While held
a step earns at least ``w_hold - w_pose - w_quality`` (0.2 by default): the
reward pays for holding. The quality cost stays below ``w_quality`` but keeps
a slope at any ratio, so forces far from the optimum are still pulled in
(a cost capped at ``|r - 1| = 1`` is flat there, and learners stall at
several times the optimal forces). With ``w_drop = 1`` the drop penalty ``T (w_pose +
w_quality)`` (``T`` the time limit in steps) is the smallest that makes
every episode held to the time limit earn more than every episode that
drops, whatever the forces: the best dropping episode earns at most
``(T - 1) w_hold - T (w_pose + w_quality)`` and the worst held one ``T (w_hold
- w_pose - w_quality)``. Shaping, potential-based (Ng et al. 1999), leaves
the optimal policy unchanged; it is off by default, and the bound above is
stated without it.

``quality_cost`` says what the quality term pays for. ``"deviation"`` pulls
the forces to the design optimum ``f*`` from either side. ``"effort"`` pays
for the criterion itself (``d = r``, increasing in the forces for norm and
minimax; entropy, smallest at the reference force, refuses it): the design
optimum carries the safety factor and the design friction, and a learner that
holds with less is paid for it, so only the pose cost and the drop stop it
from gripping with less than the world's friction needs.

Termination: the object slips out, ``|(dx, dy)| > pos_tol`` or ``|dphi| >
ang_tol``, or the physics blows up. Contact states of the measured forces
are those of :func:`graspgym.quality.limit_states` at the measurement
thresholds :data:`SEPARATION_FORCE` and :data:`SLIP_TOL`.

The rules are compiled per element; :meth:`GraspTask.evaluate` applies all
of a step's in one call to a batch of rows (the single env is a batch of one).
The ratio is :func:`graspgym.objectives.ratio_of`; the compiled contact
states are the planar case of :func:`graspgym.quality.friction_ratio` and
:func:`graspgym.quality.limit_states`, inlined for speed (tested equal).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba import njit

from .. import checks
from ..objectives import check_objective, code, criterion_value, objective_ratio, ratio_of
from ..quality import pattern

__all__ = [
    "GraspTask",
    "DEFAULT_REWARD_WEIGHTS",
    "SEPARATION_FORCE",
    "SLIP_TOL",
    "REWARD_TERMS",
    "Evaluation",
    "QUALITY_COSTS",
]

DEFAULT_REWARD_WEIGHTS = {"hold": 1.0, "pose": 0.3, "quality": 0.5, "drop": 1.0, "shaping": 1.0}
REWARD_TERMS: tuple[str, ...] = tuple(DEFAULT_REWARD_WEIGHTS)
SEPARATION_FORCE = 1e-3  # [N] a measured normal force at or below this counts as separated
SLIP_TOL = 0.02  # a measured friction ratio within this of 1 counts as slipping
QUALITY_COSTS = ("deviation", "effort")
STATE_NAMES = ("stick", "slip", "separate")  # the contact state codes 0, 1, 2
# indices of GraspTask._c, the compiled rules' constants
_KIND, _POS_TOL, _ANG_TOL, _HOLD, _POSE, _QUALITY, _DROP, _SHAPING, _GAMMA, _SHAPED, _EFFORT = range(11)


# -- the rules, compiled: one element each (numpy's operations in numpy's order, so
# the results are bitwise those of the array expressions in the docstrings) ----------
@njit(cache=True)
def _pose_cost(dx, dy, dphi, c):
    return math.hypot(dx, dy) / c[_POS_TOL] + abs(dphi) / c[_ANG_TOL]


@njit(cache=True)
def _dropped(dx, dy, dphi, blew, c):
    return math.hypot(dx, dy) > c[_POS_TOL] or abs(dphi) > c[_ANG_TOL] or blew


@njit(cache=True)
def _reward(ratio, cost, dropped, phi, phi_prev, c, terms):
    """The terms (module docstring) into ``terms`` in REWARD_TERMS' order; their sum."""
    held = 0.0 if dropped else 1.0
    if c[_EFFORT]:  # d = r (a ratio of criteria >= 0; clamped at 0, NaN kept)
        d = ratio if ratio >= 0.0 or np.isnan(ratio) else 0.0
    else:
        d = abs(ratio - 1.0)
    miss = 1.0 - 1.0 / (1.0 + d)
    miss = miss if miss < 1.0 else 1.0  # fmin: NaN costs 1
    pose = cost if cost < 1.0 else 1.0  # a NaN pose (a blown-up world) costs 1
    terms[0] = c[_HOLD] * held
    terms[1] = -c[_POSE] * pose * held
    terms[2] = -c[_QUALITY] * miss * held
    terms[3] = -c[_DROP] * (1.0 - held)
    terms[4] = c[_SHAPING] * (c[_GAMMA] * phi * held - phi_prev) if c[_SHAPED] else 0.0 * held
    return 0.0 + terms[0] + terms[1] + terms[2] + terms[3] + terms[4]


@njit(cache=True)
def _contacts(normal, tangent, mu, ratio, states):
    """Friction ratios ``|f_t| / (mu f_n)`` (NaN where separated or ``mu = 0``)
    and state codes (:data:`STATE_NAMES`) of one row of contacts (``mu`` one per contact, or one for all)."""
    limit = 1.0 - SLIP_TOL
    for i in range(normal.shape[0]):
        fn = normal[i]
        separated = fn <= SEPARATION_FORCE * 1.0
        m = mu[i] if mu.shape[0] > 1 else mu[0]
        r = np.nan if separated or m == 0 else abs(tangent[i]) / (m * fn)
        ratio[i] = r
        slip = r >= limit or (limit <= 0.0 and np.isnan(r))
        states[i] = 2 if separated else (1 if slip else 0)


@njit(cache=True)
def _rows_pose(pose, blew, c, cost, dropped):
    for k in range(pose.shape[0]):
        cost[k] = _pose_cost(pose[k, 0], pose[k, 1], pose[k, 2], c)
        dropped[k] = _dropped(pose[k, 0], pose[k, 1], pose[k, 2], blew[k], c)


@njit(cache=True)
def _rows_reward(ratio, pose, dropped, phi, phi_prev, c, terms, total):
    for k in range(ratio.shape[0]):
        cost = _pose_cost(pose[k, 0], pose[k, 1], pose[k, 2], c)
        total[k] = _reward(ratio[k], cost, dropped[k], phi[k], phi_prev[k], c, terms[k])


@njit(cache=True)
def _rows_contacts(normal, tangent, mu, ratio, states):
    for k in range(normal.shape[0]):
        _contacts(normal[k], tangent[k], mu[k], ratio[k], states[k])


@njit(cache=True)
def _rows(value, optimum, pose, blew, normal, tangent, mu, phi, phi_prev, c, dropped, real, codes):
    """Every rule of a step, row by row (:meth:`GraspTask.evaluate`): into
    ``real`` the ratio, the reward, its terms and the friction ratios, into
    ``codes`` the pattern's code ``sum_i s_i 3^i`` and the states ``s_i``."""
    n = normal.shape[1]
    for k in range(value.shape[0]):
        dx, dy, dphi = pose[k, 0], pose[k, 1], pose[k, 2]
        dropped[k] = _dropped(dx, dy, dphi, blew[k], c)
        real[k, 0] = ratio_of(c[_KIND], value[k], optimum[k])
        cost = _pose_cost(dx, dy, dphi, c)
        real[k, 1] = _reward(real[k, 0], cost, dropped[k], phi[k], phi_prev[k], c, real[k, 2:7])
        _contacts(normal[k], tangent[k], mu[k : k + 1], real[k, 7:], codes[k, 1:])
        d = 0
        for i in range(n, 0, -1):
            d = 3 * d + codes[k, i]
        codes[k, 0] = d


class Evaluation(NamedTuple):
    """A step's rules on a batch of rows (:meth:`GraspTask.evaluate`)."""

    value: np.ndarray  # (N,) the criterion of the commanded forces
    ratio: np.ndarray  # (N,) its ratio to the optimum
    dropped: np.ndarray  # (N,) bool
    reward: np.ndarray  # (N,)
    terms: np.ndarray  # (N, 5) in REWARD_TERMS' order
    mu_ratio: np.ndarray  # (N, n) measured friction ratios
    states: np.ndarray  # (N, n) contact state codes (STATE_NAMES)
    pattern: np.ndarray  # (N,) the states' pattern strings


def check_reward_weights(weights: dict | None) -> dict:
    """The default weights updated by ``weights`` (unknown names, negative or
    non-finite values raise ``ValueError``: the terms' signs are the rules',
    and the guarantees of the module docstring need every weight >= 0)."""
    out = dict(DEFAULT_REWARD_WEIGHTS)
    for k, v in (weights or {}).items():
        if k not in out:
            raise ValueError(f"unknown reward weight {k!r}; choose from {', '.join(out)}")
        out[k] = checks.finite(f"reward weight {k!r}", v, minimum=0)
    return out


@dataclass(frozen=True)
class GraspTask:
    """The rules of the task (module docstring); ``horizon`` is the time limit
    ``T`` in control steps."""

    objective: str
    pos_tol: float = 0.01  # [m]
    ang_tol: float = 0.15  # [rad]
    max_force: float = 6.0  # [N]
    mu: float = 0.4  # world friction, for the measured friction ratios
    horizon: int = 200
    shaping: bool = False
    gamma: float = 0.99
    weights: dict = field(default_factory=lambda: dict(DEFAULT_REWARD_WEIGHTS))
    quality_cost: str = "deviation"

    def __post_init__(self):
        check_objective(self.objective)
        if self.quality_cost not in QUALITY_COSTS:
            raise ValueError(
                f"quality_cost must be one of {', '.join(map(repr, QUALITY_COSTS))},"
                f" got {self.quality_cost!r}"
            )
        if self.quality_cost == "effort" and self.objective == "entropy":
            raise ValueError(
                "quality_cost='effort' needs a criterion that grows with the forces (norm or minimax);"
                " entropy is smallest at the reference force, so use quality_cost='deviation'"
            )
        object.__setattr__(self, "weights", check_reward_weights(self.weights))
        object.__setattr__(self, "horizon", checks.whole("horizon", self.horizon, 1, unit="steps"))
        object.__setattr__(self, "_c", self._constants())
        object.__setattr__(self, "_pattern_tables", {})

    @property
    def drop_penalty(self) -> float:
        w = self.weights
        return w["drop"] * self.horizon * (w["pose"] + w["quality"])

    def _constants(self) -> np.ndarray:
        """The compiled rules' constants (indices ``_KIND`` ...)."""
        w = self.weights
        return np.array(
            [code(self.objective), self.pos_tol, self.ang_tol, w["hold"], w["pose"], w["quality"],
             self.drop_penalty, w["shaping"], self.gamma, float(self.shaping),
             float(self.quality_cost == "effort")]
        )  # fmt: skip

    def _pose(self, pose_error, blew_up=False) -> tuple[np.ndarray, np.ndarray]:
        e = np.asarray(pose_error, float)
        blew = np.broadcast_to(np.asarray(blew_up, bool), e.shape[:-1])
        shape = np.broadcast_shapes(e.shape[:-1], blew.shape)
        rows = np.ascontiguousarray(np.broadcast_to(e, shape + (3,))).reshape(-1, 3)
        cost, dropped = np.empty(len(rows)), np.empty(len(rows), dtype=bool)
        _rows_pose(rows, np.ascontiguousarray(blew).ravel(), self._c, cost, dropped)
        return cost.reshape(shape)[()], dropped.reshape(shape)[()]

    def pose_cost(self, pose_error) -> np.ndarray:
        """``|(dx, dy)| / pos_tol + |dphi| / ang_tol`` (1 at either limit)."""
        return self._pose(pose_error)[0]

    def dropped(self, pose_error, blew_up) -> np.ndarray:
        """The object slipped out (or the physics blew up)."""
        return self._pose(pose_error, blew_up)[1]

    def quality(self, forces, optimal_objective) -> tuple[np.ndarray, np.ndarray]:
        """The criterion's value ``J`` of the commanded normal forces (clipped
        at 0) and its ratio to the optimum ``J*``: ``J / J*`` (``(1 + J) / (1 +
        J*)`` for entropy, whose optimum can be 0), NaN unless ``0 < J* < inf``."""
        value = criterion_value(self.objective, np.maximum(np.asarray(forces, float), 0.0))
        return value, objective_ratio(self.objective, value, optimal_objective)

    def potential(self, command, optimal) -> np.ndarray:
        """``phi = -|f_cmd - f*| / max_force`` (0 where ``f*`` is unknown)."""
        d = np.asarray(command, float) - np.asarray(optimal, float)
        phi = -np.sqrt(np.einsum("...i,...i->...", d, d)) / self.max_force
        return np.where(np.isfinite(phi), phi, 0.0)

    def reward(self, ratio, pose_error, dropped, phi=0.0, phi_prev=0.0) -> tuple[np.ndarray, dict]:
        """Total reward and its terms (module docstring)."""
        pose = np.asarray(pose_error, float)
        ratio, dropped, phi, phi_prev = np.broadcast_arrays(
            np.asarray(ratio, float), np.asarray(dropped, bool), np.asarray(phi, float),
            np.asarray(phi_prev, float), np.empty(pose.shape[:-1]),
        )[:4]  # fmt: skip
        shape = ratio.shape
        pose = np.broadcast_to(pose, shape + (3,)).reshape(-1, 3)
        terms, total = np.empty((pose.shape[0], len(REWARD_TERMS))), np.empty(pose.shape[0])
        rows = [a.ravel() for a in (ratio, dropped, phi, phi_prev)]
        _rows_reward(rows[0], pose, rows[1], rows[2], rows[3], self._c, terms, total)
        out = {k: terms[:, j].reshape(shape) for j, k in enumerate(REWARD_TERMS)}
        return total.reshape(shape), out

    def contact_states(self, normal, tangent, mu=None) -> tuple[np.ndarray, np.ndarray]:
        """Measured friction ratios ``|f_t| / (mu f_n)`` (NaN where separated
        or ``mu = 0``) and limit states of the measured contact forces:
        ``separate`` (``f_n <= SEPARATION_FORCE``), ``slip`` (ratio ``>= 1 -
        SLIP_TOL``), ``stick``; ``mu`` (default :attr:`mu`) is the world
        friction, per episode where it is drawn (broadcast against ``normal``)."""
        mu = self.mu if mu is None else mu
        normal, tangent, mu = np.broadcast_arrays(
            np.asarray(normal, float), np.asarray(tangent, float), np.asarray(mu, float)
        )
        n = normal.shape[-1] if normal.ndim else 1
        rows = [np.ascontiguousarray(a).reshape(-1, n) for a in (normal, tangent, mu)]
        ratio, states = np.empty(rows[0].shape), np.empty(rows[0].shape, dtype=np.int64)
        _rows_contacts(*rows, ratio, states)
        return ratio.reshape(normal.shape), np.array(STATE_NAMES)[states].reshape(normal.shape)

    def evaluate(self, forces, optimum, world, phi, phi_prev) -> Evaluation:
        """Every rule of a step on a batch of ``N`` rows at once: the quality
        of ``forces`` (N, n) against the optima ``optimum`` (N,), termination,
        reward (shaping potentials ``phi``, ``phi_prev`` (N,)) and the contact
        states of ``world`` (a :class:`graspgym.envs.world.BatchWorld`: its
        pose errors, ``blew_up``, measured contact forces and friction ``mus``)."""
        N, n = forces.shape
        c = self._c
        value = criterion_value(self.objective, np.maximum(forces, 0.0))
        dropped, real, codes = np.empty(N, np.bool_), np.empty((N, 7 + n)), np.empty((N, 1 + n), np.int64)
        _rows(
            value, optimum, world.pose_error, world.blew_up, world.contact_normal,
            world.contact_tangent, world.mus, phi, phi_prev, c, dropped, real, codes,
        )  # fmt: skip
        pattern = self._patterns(n)[codes[:, 0]]
        ratio, reward, terms, mu_ratio = real[:, 0], real[:, 1], real[:, 2:7], real[:, 7:]
        return Evaluation(value, ratio, dropped, reward, terms, mu_ratio, codes[:, 1:], pattern)

    def _patterns(self, n: int) -> np.ndarray:
        """Pattern strings of the ``3^n`` state rows, by the code ``sum_i s_i 3^i``."""
        if n not in self._pattern_tables:
            rows = np.array(np.meshgrid(*[range(3)] * n, indexing="ij")).reshape(n, -1).T
            rows = rows[np.argsort(rows @ 3 ** np.arange(n))]  # row r has the code r
            table = np.array([pattern([STATE_NAMES[d] for d in row]) for row in rows], dtype=object)
            self._pattern_tables[n] = table
        return self._pattern_tables[n]

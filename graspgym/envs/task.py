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
for the criterion itself (``d = r``, increasing in the forces): the design
optimum carries the safety factor and the design friction, and a learner that
holds with less is paid for it, so only the pose cost and the drop stop it
from squeezing below what the world's friction allows.

Termination: the object slips out, ``|(dx, dy)| > pos_tol`` or ``|dphi| >
ang_tol``, or the physics blows up. Contact states of the measured forces use
:func:`graspgym.quality.limit_states` with the measurement thresholds
:data:`SEPARATION_FORCE` and :data:`SLIP_TOL`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..objectives import check_objective, criterion_value, objective_ratio
from ..quality import friction_ratio, limit_states

__all__ = [
    "GraspTask",
    "DEFAULT_REWARD_WEIGHTS",
    "SEPARATION_FORCE",
    "SLIP_TOL",
    "REWARD_TERMS",
    "QUALITY_COSTS",
]

DEFAULT_REWARD_WEIGHTS = {"hold": 1.0, "pose": 0.3, "quality": 0.5, "drop": 1.0, "shaping": 1.0}
REWARD_TERMS: tuple[str, ...] = tuple(DEFAULT_REWARD_WEIGHTS)
SEPARATION_FORCE = 1e-3  # [N] a measured normal force at or below this counts as separated
SLIP_TOL = 0.02  # a measured friction ratio within this of 1 counts as slipping
QUALITY_COSTS = ("deviation", "effort")


def check_reward_weights(weights: dict | None) -> dict:
    """The default weights updated by ``weights`` (unknown names or
    non-finite values raise ``ValueError``)."""
    out = dict(DEFAULT_REWARD_WEIGHTS)
    for k, v in (weights or {}).items():
        if k not in out:
            raise ValueError(f"unknown reward weight {k!r}; choose from {', '.join(out)}")
        try:
            value = float(v)
        except (TypeError, ValueError):
            value = math.nan
        if not math.isfinite(value):
            raise ValueError(f"reward weight {k!r} must be a finite number, got {v!r}")
        out[k] = value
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
        object.__setattr__(self, "weights", check_reward_weights(self.weights))
        if int(self.horizon) != self.horizon or self.horizon < 1:
            raise ValueError(f"horizon must be a whole number of steps >= 1, got {self.horizon!r}")

    @property
    def drop_penalty(self) -> float:
        w = self.weights
        return w["drop"] * self.horizon * (w["pose"] + w["quality"])

    def pose_cost(self, pose_error) -> np.ndarray:
        """``|(dx, dy)| / pos_tol + |dphi| / ang_tol`` (1 at either limit)."""
        e = np.asarray(pose_error, float)
        return np.hypot(e[..., 0], e[..., 1]) / self.pos_tol + np.abs(e[..., 2]) / self.ang_tol

    def dropped(self, pose_error, blew_up) -> np.ndarray:
        """The object slipped out (or the physics blew up)."""
        e = np.asarray(pose_error, float)
        out = (np.hypot(e[..., 0], e[..., 1]) > self.pos_tol) | (np.abs(e[..., 2]) > self.ang_tol)
        return out | np.asarray(blew_up, bool)

    def quality(self, forces, optimal_objective) -> tuple[np.ndarray, np.ndarray]:
        """The criterion's value ``J`` of the commanded normal forces and its
        ratio to the optimum (:func:`graspgym.objectives.objective_ratio`)."""
        value = criterion_value(self.objective, np.maximum(np.asarray(forces, float), 0.0))
        return value, objective_ratio(self.objective, value, optimal_objective)

    def potential(self, command, optimal) -> np.ndarray:
        """``phi = -|f_cmd - f*| / max_force`` (0 where ``f*`` is unknown)."""
        d = np.asarray(command, float) - np.asarray(optimal, float)
        phi = -np.sqrt(np.einsum("...i,...i->...", d, d)) / self.max_force
        return np.where(np.isfinite(phi), phi, 0.0)

    def reward(self, ratio, pose_error, dropped, phi=0.0, phi_prev=0.0) -> tuple[np.ndarray, dict]:
        """Total reward and its terms (module docstring)."""
        w = self.weights
        held = 1.0 - np.asarray(dropped, float)  # 1 while held, 0 on the drop
        r = np.asarray(ratio, float)
        d = np.abs(r - 1.0) if self.quality_cost == "deviation" else np.maximum(r, 0.0)
        miss = np.fmin(1.0 - 1.0 / (1.0 + d), 1.0)  # d / (1 + d), 1 at d = inf; fmin: NaN costs 1
        pose = np.fmin(self.pose_cost(pose_error), 1.0)  # a NaN pose (a blown-up world) costs 1
        terms = {
            "hold": w["hold"] * held,
            "pose": -w["pose"] * pose * held,
            "quality": -w["quality"] * miss * held,
            "drop": -self.drop_penalty * (1.0 - held),
            "shaping": 0.0 * held,
        }
        if self.shaping:
            terms["shaping"] = w["shaping"] * (self.gamma * np.asarray(phi) * held - phi_prev)
        return sum(terms.values()), terms

    def contact_states(self, normal, tangent, mu=None) -> tuple[np.ndarray, np.ndarray]:
        """Measured friction ratios ``|f_t| / (mu f_n)`` (NaN where separated)
        and limit states of the measured contact forces; ``mu`` (default
        :attr:`mu`) is the world friction, per episode where it is drawn
        (broadcast against ``normal``)."""
        mu = self.mu if mu is None else mu
        ratio = friction_ratio(normal, tangent, mu, separation_tol=SEPARATION_FORCE)
        return ratio, limit_states(normal, ratio, separation_tol=SEPARATION_FORCE, slip_tol=SLIP_TOL)

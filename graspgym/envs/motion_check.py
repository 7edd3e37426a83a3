"""The impending motion of every arc, checked in the world.

For a sweep of one criterion, every arc at least ``min_width`` degrees wide
is read at its middle direction: :class:`GraspWorld` starts at rest with
friction ``(1 - eps) mu`` (``mu`` the design friction), the fingers command
the design-optimal normal forces and the unit disturbance acts at the centre
of mass. After ``duration`` seconds the object's velocity ``(vx, vy, omega)``
(grasp units per second, about the centre) is the measured twist; it is
compared with the predicted twist of the finger model
(:func:`graspgym.quality.impending_twist`).

An arc agrees when

* the prediction is ``static`` and the measured speed ``|(v, L omega)|``
  (``L`` the grasp's reach) is below ``STATIC_FRACTION`` of ``v_ref = eps mu
  |w| duration / m`` (grasp units per second; ``|w| = max(|(fx, fy)|, |mz| /
  L)`` the disturbance, ``m`` the object's mass), the speed a force of the
  friction deficit's order would give the free object; or
* the prediction moves, the measured speed is above that, and the angle
  between the twists ``(v, L omega)`` is at most ``TWIST_TOL_DEG``
  (``held`` twists have no sign: the angle to the nearer of ``+-``).

A ``held`` pattern that allows several twists (``free``) never agrees.

Beside it, ``control`` is the angle to the twist the deficit adds over a
control run at the design friction itself (measured minus control). The
control run moves too: pymunk's first substep loads the contacts from zero
impulse, the contacts at their limit slide during it, and with kinetic equal
to static friction that sliding goes on; the difference removes it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .. import presets
from ..graphs.sweep import sweep
from ..grasp import Grasp
from ..quality import check_fingers, impending_twist, motion_label, reach
from .world import DEFAULT_DT, DEFAULT_SUBSTEPS, GraspWorld

__all__ = [
    "EPS",
    "DURATION",
    "TWIST_TOL_DEG",
    "STATIC_FRACTION",
    "MIN_ARC_DEG",
    "ArcCheck",
    "MotionCheck",
    "measure_twist",
    "twist_angle",
    "check_motion",
]

EPS = 0.05
"""World friction is ``(1 - EPS)`` times the design friction."""
DURATION = 0.1
"""Time [s] after which the twist is measured (five control steps of the world)."""
TWIST_TOL_DEG = 20.0
"""Largest angle [deg] between predicted and measured twists ``(v, L omega)`` that agree."""
STATIC_FRACTION = 0.1
"""A measured speed below this fraction of ``v_ref`` (module docstring) is ``static``."""
MIN_ARC_DEG = 2.0
"""Arcs narrower than this [deg] are not checked."""


@dataclass(frozen=True)
class ArcCheck:
    """One arc: its range and ``mid`` direction [deg], ``pattern``, the
    ``predicted`` and ``measured`` labels and twists ``(vx, vy, omega)``
    (measured in grasp units per second), their ``angle`` [deg] (NaN when
    either is static), ``speed`` the measured ``|(v, L omega)| / v_ref``, and
    ``agree``, and ``control`` the angle [deg] of the prediction to the
    measured twist minus the control run's."""

    start: float
    end: float
    mid: float
    pattern: str
    predicted: str
    measured: str
    predicted_twist: tuple[float, float, float] | None
    measured_twist: tuple[float, float, float]
    angle: float
    speed: float
    agree: bool
    control: float


@dataclass(frozen=True)
class MotionCheck:
    """All checked arcs of one grasp, criterion and finger model."""

    grasp: str
    criterion: str
    fingers: str
    eps: float
    duration: float
    arcs: tuple[ArcCheck, ...]
    tol_deg: float = TWIST_TOL_DEG

    @property
    def agreement(self) -> float:
        """Fraction of checked arcs that agree (NaN without arcs)."""
        return float(np.mean([a.agree for a in self.arcs])) if self.arcs else math.nan

    def as_dict(self) -> dict:
        d = asdict(self)
        d["arcs"] = [
            {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in a.items()}
            for a in d["arcs"]
        ]
        d["agreement"] = self.agreement
        return d

    def table(self) -> str:
        """Predicted and measured motion side by side, one arc a line."""
        lines = [
            f"{self.grasp}, {self.criterion} criterion, {self.fingers} fingers, world friction "
            f"{1 - self.eps:.2f} x design, twist after {self.duration:g} s",
            f"{'arc [deg]':>17}  {'pattern':<28} {'predicted':<30} {'measured':<30} "
            f"{'angle':>6} {'speed':>6}  agree  control",
        ]
        for a in self.arcs:
            angle, control = ("     -" if not math.isfinite(v) else f"{v:6.1f}" for v in (a.angle, a.control))
            lines.append(
                f"{a.start:7.1f} .. {a.end:6.1f}  {a.pattern:<28} {a.predicted:<30} {a.measured:<30} "
                f"{angle} {a.speed:6.2f}  {'yes' if a.agree else 'NO ':<5}  {control}"
            )
        n = sum(a.agree for a in self.arcs)
        lines.append(f"agreement: {n}/{len(self.arcs)} arcs ({100 * self.agreement:.0f}%)")
        return "\n".join(lines)


def measure_twist(world: GraspWorld, normal, wrench, duration: float = DURATION) -> np.ndarray:
    """Step ``world`` (reset first) with ``normal`` forces [N] and the
    ``wrench`` ``(fx, fy, mz)`` in grasp units (moment in N per grasp unit)
    for ``duration`` seconds (a whole number of control steps); return its
    twist ``(vx, vy, omega)`` in grasp units per second."""
    steps = control_steps(duration, world.control_dt)
    w = np.asarray(wrench, float) * np.array([1.0, 1.0, world.scale])
    world.reset()
    for _ in range(steps):
        world.step(normal, w)
    if world.blew_up:
        raise RuntimeError(f"the world blew up measuring the twist of normal forces {normal}")
    return world.velocity * np.array([1.0 / world.scale, 1.0 / world.scale, 1.0])


def control_steps(duration: float, dt: float) -> int:
    """``duration`` [s] as a whole number (>= 1) of control steps of ``dt``; ``ValueError`` otherwise
    (the world steps whole control steps, so another duration would not be the one simulated)."""
    steps = round(float(duration) / dt) if math.isfinite(duration) and duration > 0 else 0
    if steps < 1 or abs(steps * dt - duration) > 1e-9 * duration:
        raise ValueError(
            f"duration must be a whole number >= 1 of control steps ({dt:g} s), got {duration!r}"
        )
    return steps


def twist_angle(grasp: Grasp, a, b, signed: bool = True) -> float:
    """Angle [deg] between twists ``(v, L omega)``, ``L = reach(grasp)``;
    unsigned: to the nearer of ``+-b``."""
    L = reach(grasp)
    u, v = (np.asarray(t, float) * np.array([1.0, 1.0, L]) for t in (a, b))
    norms = float(np.linalg.norm(u) * np.linalg.norm(v))
    if not (np.isfinite(norms) and norms > 0):
        raise ValueError(f"twist_angle needs two finite non-zero twists, got {list(a)} and {list(b)}")
    c = float(u @ v / norms)
    return math.degrees(math.acos(min(1.0, abs(c) if not signed else max(-1.0, c))))


def check_motion(
    grasp: str | Grasp,
    objective: str = "norm",
    *,
    fingers: str = "force",
    eps: float = EPS,
    duration: float = DURATION,
    step_deg: float = 0.5,
    min_width: float = MIN_ARC_DEG,
) -> MotionCheck:
    """Check every arc at least ``min_width`` wide (module docstring)."""
    check_fingers(fingers)
    if not 0.0 < eps < 1.0:
        raise ValueError(f"eps must be in (0, 1), got {eps!r}")
    control_steps(duration, DEFAULT_DT * DEFAULT_SUBSTEPS)  # the world's control step, before any work
    g = presets.get(grasp) if isinstance(grasp, str) else grasp
    if g.dim != 2:
        raise ValueError(f"{g.name} is spatial; the world simulates planar grasps")
    mu = g.mu
    if not np.allclose(mu, mu[0]):
        raise ValueError(f"the world has one friction coefficient; {g.name} has {mu.tolist()}")
    world = GraspWorld(g, mu=float(mu[0]) * (1.0 - eps))
    control_world = GraspWorld(g, mu=float(mu[0]))
    L = reach(g)
    s = sweep(g, objective, step_deg=step_deg, fingers=fingers)
    out = []
    for arc in s.arcs():
        if arc["end"] - arc["start"] < min_width or arc["pattern"] == "infeasible":
            continue
        i = int(np.flatnonzero(s.theta_deg == arc["mid"])[0])
        sol = s.solution[i]
        pred = impending_twist(g, sol.states, sol.normal, sol.tangential, fingers=fingers)
        meas = measure_twist(world, sol.normal, sol.wrench, duration)
        added = meas - measure_twist(control_world, sol.normal, sol.wrench, duration)
        force = max(float(np.hypot(*sol.wrench[:2])), abs(float(sol.wrench[2])) / L)
        v_ref = eps * float(mu[0]) * force * duration / (world.mass * world.scale)
        speed = float(np.linalg.norm(meas * np.array([1.0, 1.0, L]))) / v_ref
        moving = speed >= STATIC_FRACTION
        if pred is None:
            angle, agree = math.nan, False
        elif not np.any(pred):
            angle, agree = math.nan, not moving
        else:
            angle = twist_angle(g, pred, meas, signed=fingers == "force") if moving else math.nan
            agree = moving and angle <= TWIST_TOL_DEG
        control = math.nan
        if moving and pred is not None and np.any(pred) and np.any(added):
            control = twist_angle(g, pred, added, signed=fingers == "force")
        out.append(
            ArcCheck(
                start=arc["start"],
                end=arc["end"],
                mid=arc["mid"],
                pattern=arc["pattern"],
                predicted=arc["motion"],
                measured=motion_label(g, meas) if moving else "static",
                predicted_twist=None if pred is None else tuple(float(v) for v in pred),
                measured_twist=tuple(float(v) for v in meas),
                angle=angle,
                speed=speed,
                agree=bool(agree),
                control=control,
            )
        )
    return MotionCheck(g.name, s.criterion, fingers, float(eps), float(duration), tuple(out))

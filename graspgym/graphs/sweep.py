"""Sweeps of the optimal forces over the disturbance direction.

A force sweep applies ``w(theta) = (F cos theta, F sin theta, M)`` at the
centre for theta on a grid over [0, 360) degrees. With ``offset`` the force
acts through a point ``r`` off the centre, so the moment ``r x F`` varies with
the direction. With ``plane=("fx", "mz")`` (or ``("fy", "mz")``) the
direction turns in a plane of wrench space that contains the pure moment:
``w(theta) = F (cos theta e_fx + sin theta L e_mz)``, ``L = torque_scale``,
so theta = 90 and 270 deg are pure torques. The result holds every array the
paper's graphs need and writes them as CSV. Its arcs (runs of equal limit
pattern) are labelled by the impending motion of its finger model
(``fingers``, :func:`graspgym.quality.impending_motion`), read at the arc's
middle direction: its design forces decide the force-controlled twist.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import checks
from ..forces.solver import BatchSolution, solve_forces_batch
from ..grasp import Grasp
from ..objectives import check_objective
from ..quality import arcs, check_fingers, contact_names, impending_motion

__all__ = ["Sweep", "SphereSweep", "sweep", "sphere_sweep", "directions", "csv_header"]


def directions(step_deg: float = 1.0) -> np.ndarray:
    """Grid of angles in degrees, ``0, step, ..., < 360``."""
    step_deg = checks.interval("step_deg", step_deg, 0.0, 180.0, open_lo=True)
    return np.arange(0.0, 360.0 - 1e-9, step_deg)


def csv_header(n: int) -> list[str]:
    """``theta_deg,fn1..fnN,ft1..ftN,objective,norm,mu_ratio1..N,pattern``."""
    idx = range(1, n + 1)
    return (
        ["theta_deg"]
        + [f"fn{i}" for i in idx]
        + [f"ft{i}" for i in idx]
        + ["objective", "norm"]
        + [f"mu_ratio{i}" for i in idx]
        + ["pattern"]
    )


@dataclass(frozen=True, eq=False)
class Sweep:
    """A sweep of one criterion: ``theta_deg`` (N,) and the batch solution.
    Directions whose answer is not usable (infeasible, or inaccurate beyond
    :data:`~graspgym.forces.solution.USABLE_RTOL`) read NaN forces and their
    status as pattern, so graphs leave them out."""

    grasp: Grasp
    criterion: str
    theta_deg: np.ndarray
    solution: BatchSolution = field(repr=False)
    plane: tuple[str, str] = ("fx", "fy")
    fingers: str = "force"

    def __post_init__(self) -> None:
        check_fingers(self.fingers)

    def _usable(self, a: np.ndarray, fill: float = np.nan) -> np.ndarray:
        ok = self.solution.usable.reshape((-1,) + (1,) * (np.ndim(a) - 1))
        return np.where(ok, a, fill)

    @property
    def normal(self) -> np.ndarray:
        return self._usable(self.solution.normal)

    @property
    def tangential(self) -> np.ndarray:
        return self._usable(self.solution.tangential)

    @property
    def objective(self) -> np.ndarray:
        return self._usable(self.solution.objective, np.inf)

    @property
    def norm(self) -> np.ndarray:
        return self._usable(self.solution.norm)

    @property
    def mu_ratio(self) -> np.ndarray:
        return self._usable(self.solution.mu_ratio)

    @property
    def patterns(self) -> list[str]:
        return self.solution.patterns

    def arcs(self) -> list[dict]:
        """Runs of equal limit pattern: ``start``/``end`` (deg), ``pattern``,
        ``motion`` (of ``fingers``), ``mid``: the sample direction (deg) nearest
        the arc's middle, whose forces label it."""
        out = []
        theta = self.theta_deg
        patterns = self.patterns
        for a, b, p in arcs(theta, patterns):
            gap = np.abs((theta - (a + b) / 2 + 180.0) % 360.0 - 180.0)
            i = int(np.argmin(np.where([q == p for q in patterns], gap, np.inf)))
            if p in ("infeasible", "inaccurate"):
                motion = p
            else:
                motion = impending_motion(
                    self.grasp, p.split("/"), self.normal[i], self.tangential[i], fingers=self.fingers
                )
            out.append({"start": a, "end": b, "pattern": p, "motion": motion, "mid": float(theta[i])})
        return out

    def describe_arcs(self) -> str:
        names = contact_names(self.grasp.n)
        lines = []
        for arc in self.arcs():
            states = arc["pattern"].split("/")
            who = (
                ", ".join(f"{n} {s}" for n, s in zip(names, states))
                if arc["pattern"] not in ("infeasible", "inaccurate")
                else ""
            )
            lines.append(f"{arc['start']:7.1f} .. {arc['end']:7.1f} deg  {arc['motion']:<30} {who}")
        return "\n".join(lines)

    def rows(self) -> list[list]:
        def num(v):
            return "" if not np.isfinite(v) else f"{v:.10g}"

        if self.grasp.dim != 2:
            raise ValueError("CSV rows are defined for planar sweeps (one tangential force per contact)")
        out = []
        for i, th in enumerate(self.theta_deg):
            out.append(
                [f"{th:g}"]
                + [num(v) for v in self.normal[i]]
                + [num(v) for v in self.tangential[i]]
                + [num(self.objective[i]), num(self.norm[i])]
                + [num(v) for v in self.mu_ratio[i]]
                + [self.patterns[i]]
            )
        return out

    def to_csv(self, path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(csv_header(self.grasp.n))
            writer.writerows(self.rows())
        return path


AXES = {"fx": 0, "fy": 1, "mz": 2}
"""the wrench components a planar sweep's plane names"""


def _check_wrench_plane(plane, offset, moment) -> tuple:
    """``(plane, offset, moment)`` of :func:`sweep`, checked: two different axes of
    :data:`AXES`, an offset ``(x, y)`` in the force plane only, a moment only where
    neither the plane nor the offset sets it."""
    plane = tuple(plane)
    if len(plane) != 2 or plane[0] == plane[1] or not set(plane) <= set(AXES):
        raise ValueError(f"plane must name two different axes of fx, fy, mz, got {plane!r}")
    if offset is not None:
        if plane != ("fx", "fy"):
            raise ValueError("offset applies to the force plane ('fx', 'fy') only")
        given = offset
        offset = np.asarray(offset, float) if np.ndim(offset) == 1 else np.full(3, np.nan)
        if offset.shape != (2,) or not np.isfinite(offset).all():
            raise ValueError(f"offset must be a finite point (x, y) about the centre, got {given!r}")
    moment = checks.finite("moment", moment)
    if moment != 0.0 and ("mz" in plane or offset is not None):
        where = f"plane {plane!r} sweeps the moment" if "mz" in plane else "offset makes the moment"
        raise ValueError(f"moment must be 0 where the {where}, got {moment!r}")
    return plane, offset, moment


def sweep(
    grasp: Grasp,
    objective: str = "norm",
    *,
    step_deg: float = 1.0,
    magnitude: float = 1.0,
    moment: float = 0.0,
    offset: tuple[float, float] | None = None,
    plane: tuple[str, str] = ("fx", "fy"),
    torque_scale: float = 1.0,
    f_ref: float = 1.0,
    fingers: str = "force",
) -> Sweep:
    """Solve ``objective`` for every direction (see module docstring).

    ``moment`` adds a constant moment (to a sweep of the force plane without
    ``offset``: anywhere else it is refused); ``offset`` applies the force at
    that point (relative to the centre) instead, so the moment varies with theta.
    ``fingers`` (``force`` or ``held``) is the finger model of the arcs' motions.
    """
    check_objective(objective)
    check_fingers(fingers)
    if grasp.dim != 2:
        raise ValueError("sweep() sweeps planar grasps; use sphere_sweep() for spatial ones")
    magnitude = checks.finite("magnitude", magnitude, positive=True)
    torque_scale = checks.finite("torque_scale", torque_scale, positive=True)
    plane, offset, moment = _check_wrench_plane(plane, offset, moment)
    theta = directions(step_deg)
    t = np.radians(theta)
    W = np.zeros((len(t), 3))
    for axis, wave in zip(plane, (np.cos(t), np.sin(t))):
        W[:, AXES[axis]] = magnitude * wave * (torque_scale if axis == "mz" else 1.0)
    if offset is not None:
        r = offset
        W[:, 2] = r[0] * W[:, 1] - r[1] * W[:, 0]
    elif "mz" not in plane:
        W[:, 2] = float(moment)
    return Sweep(
        grasp, objective, theta, solve_forces_batch(grasp, W, objective, f_ref=f_ref), plane, fingers
    )


@dataclass(frozen=True, eq=False)
class SphereSweep:
    """A spatial sweep: force directions over the sphere on an
    (elevation, azimuth) grid; arrays shaped ``(E, A, ...)``."""

    grasp: Grasp
    criterion: str
    azimuth_deg: np.ndarray
    elevation_deg: np.ndarray
    solution: BatchSolution = field(repr=False)

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.elevation_deg), len(self.azimuth_deg)

    def _grid(self, a: np.ndarray) -> np.ndarray:
        return a.reshape(self.shape + a.shape[1:])

    @property
    def normal(self) -> np.ndarray:
        return self._grid(self.solution.normal)

    @property
    def objective(self) -> np.ndarray:
        return self._grid(self.solution.objective)

    @property
    def max_mu_ratio(self) -> np.ndarray:
        r = self.solution.mu_ratio
        with np.errstate(all="ignore"):
            worst = np.nanmax(np.where(np.isnan(r), -np.inf, r), axis=1)
        return self._grid(np.where(np.isfinite(worst), worst, np.nan))

    @property
    def patterns(self) -> np.ndarray:
        return np.array(self.solution.patterns, dtype=object).reshape(self.shape)


def sphere_sweep(
    grasp: Grasp,
    objective: str = "norm",
    *,
    step_deg: float = 10.0,
    magnitude: float = 1.0,
    f_ref: float = 1.0,
    cone_edges: int | None = None,
) -> SphereSweep:
    """Solve ``objective`` for unit-force directions over the sphere:
    azimuth ``0, step, ... < 360``, elevation ``-90 + step / 2 ... < 90``."""
    check_objective(objective)
    if grasp.dim != 3:
        raise ValueError("sphere_sweep() sweeps spatial grasps; use sweep() for planar ones")
    if not np.isfinite(magnitude) or magnitude <= 0:
        raise ValueError(f"magnitude must be a positive number, got {magnitude!r}")
    az = directions(step_deg)
    el = np.arange(-90.0 + step_deg / 2, 90.0 - 1e-9, step_deg)
    E, A = np.meshgrid(np.radians(el), np.radians(az), indexing="ij")
    F = magnitude * np.stack([np.cos(E) * np.cos(A), np.cos(E) * np.sin(A), np.sin(E)], axis=-1).reshape(
        -1, 3
    )
    W = np.hstack([F, np.zeros_like(F)])
    sol = solve_forces_batch(grasp, W, objective, f_ref=f_ref, cone_edges=cone_edges)
    return SphereSweep(grasp, objective, az, el, sol)

"""Seeded disturbance processes: the external wrench ``(fx, fy, mz)`` on the
held object at every control step, drawn from the environment's generator.

* ``constant``: direction ``theta ~ U[0, 2 pi)``, magnitude ``F ~ U[lo, hi]``,
  moment ``M ~ U[-m, m]``, held for the episode;
* ``piecewise``: like ``constant``, redrawn with probability ``switch_prob``
  at every step;
* ``random_walk``: ``theta`` and ``F`` (and ``M``) diffuse, ``F`` reflected
  into ``[lo, hi]``;
* ``impulse``: a constant wrench plus, with probability ``impulse_prob`` per
  step, a kick of up to ``impulse_scale * hi`` in a random direction lasting
  ``impulse_steps`` steps;
* ``walk_impulse``: a ``random_walk`` wrench plus ``impulse``'s kicks (a fast
  disturbance when ``walk_angle`` and ``walk_magnitude`` are large).

``reset(rng, theta=..., magnitude=..., torque=...)`` fixes the first draw;
``replaced(process=..., switch_prob=..., ...)`` is the same process with
some arguments changed (the environment's ``reset(options={"disturbance":
{...}})`` uses both). :meth:`Disturbance.grid` is the grid of wrenches that
warms up a solver and that a robust controller designs against.
"""

from __future__ import annotations

import math

import numpy as np

from .. import checks

__all__ = ["PROCESSES", "Disturbance", "make_disturbance", "uniform"]

PROCESSES: tuple[str, ...] = ("constant", "piecewise", "random_walk", "impulse", "walk_impulse")
_WALKS = ("random_walk", "walk_impulse")
_KICKS = ("impulse", "walk_impulse")
GRID_STEP_DEG = 2.0  # [deg] direction step of Disturbance.grid


def uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    """``rng.uniform(lo, hi)`` of scalars, the same draw by numpy's own
    formula ``lo + (hi - lo) u`` with ``u = rng.random()``, without its
    array handling (a third of the time)."""
    return lo + (hi - lo) * rng.random()


class Disturbance:
    """One disturbance process (see module docstring)."""

    def __init__(
        self,
        process: str = "piecewise",
        magnitude: tuple[float, float] = (0.5, 2.0),
        torque: float = 0.0,
        switch_prob: float = 0.02,
        walk_angle: float = 0.05,
        walk_magnitude: float = 0.05,
        impulse_prob: float = 0.02,
        impulse_scale: float = 1.0,
        impulse_steps: int = 2,
    ):
        if process not in PROCESSES:
            raise ValueError(f"unknown disturbance process {process!r}; choose from {', '.join(PROCESSES)}")
        try:
            lo, hi = (float(v) for v in magnitude)
        except (TypeError, ValueError):
            lo = hi = math.nan
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo <= hi and hi > 0):
            raise ValueError(
                f"magnitude must be a range (lo, hi) with 0 <= lo <= hi, hi > 0, got {magnitude!r}"
            )
        torque = checks.finite("torque", torque, minimum=0)  # the moment bound
        switch_prob = checks.interval("switch_prob", switch_prob, 0.0, 1.0)  # the checked floats are kept
        impulse_prob = checks.interval("impulse_prob", impulse_prob, 0.0, 1.0)
        walk_angle = checks.finite("walk_angle", walk_angle, minimum=0)
        walk_magnitude = checks.finite("walk_magnitude", walk_magnitude, minimum=0)
        impulse_scale = checks.finite("impulse_scale", impulse_scale, minimum=0)
        impulse_steps = checks.whole("impulse_steps", impulse_steps, 1, unit="steps")
        self.process, self.lo, self.hi, self.torque = process, lo, hi, torque
        self.switch_prob, self.walk_angle, self.walk_magnitude = switch_prob, walk_angle, walk_magnitude
        self.impulse_prob, self.impulse_scale, self.impulse_steps = (
            impulse_prob,
            impulse_scale,
            int(impulse_steps),
        )
        self.theta = self.magnitude = self.moment = 0.0
        self._kick = np.zeros(3)
        self._kick_left = 0
        self._piecewise = process == "piecewise"
        self._walks, self._kicks = process in _WALKS, process in _KICKS
        self._current = None  # the wrench of the current state (read-only), once made
        self._parent = None  # the process this one is an unchanged episode copy of

    @property
    def params(self) -> dict:
        """The constructor arguments of this process."""
        return {
            "process": self.process,
            "magnitude": (self.lo, self.hi),
            "torque": self.torque,
            "switch_prob": self.switch_prob,
            "walk_angle": self.walk_angle,
            "walk_magnitude": self.walk_magnitude,
            "impulse_prob": self.impulse_prob,
            "impulse_scale": self.impulse_scale,
            "impulse_steps": self.impulse_steps,
        }

    def scaled(self, factor: float) -> Disturbance:
        """A fresh process whose wrenches are ``factor`` times as large: the
        magnitude range and the moment bound scaled (kicks scale with ``hi``)."""
        factor = checks.finite("factor", factor, positive=True)
        return self.replaced(magnitude=(self.lo * factor, self.hi * factor), torque=self.torque * factor)

    def replaced(self, **changes) -> Disturbance:
        """A fresh process with the arguments ``changes`` replaced (unknown
        names raise ``ValueError``)."""
        params = self.params
        unknown = sorted(set(changes) - set(params))
        if unknown:
            raise ValueError(f"unknown disturbance arguments {unknown}; choose from {', '.join(params)}")
        return Disturbance(**{**params, **changes})

    def episode(self, previous: Disturbance | None = None, magnitude: float | None = None, **changes):
        """The process of a new episode: :meth:`replaced` with ``changes``,
        scaled so that its largest force ``hi`` is ``magnitude`` when given;
        ``previous`` itself (the last episode's) when both made it without
        changes or magnitude: :meth:`reset` sets its whole state."""
        plain = not changes and magnitude is None
        if plain and previous is not None and previous._parent is self:
            return previous
        process = self.replaced(**changes)
        if magnitude is not None:
            process = process.scaled(magnitude / process.hi)
        process._parent = self if plain else None
        return process

    def grid(self, step_deg: float = GRID_STEP_DEG, magnitudes=None) -> np.ndarray:
        """Wrenches ``(m cos t, m sin t, M)`` on a grid of directions ``t`` every
        ``step_deg`` degrees, for each force ``m`` in ``magnitudes`` (default:
        the largest, :attr:`max_magnitude`) and each moment ``M`` in ``{-m_max,
        +m_max}`` if the process has a moment bound, else 0."""
        step_deg = checks.interval("step_deg", step_deg, 0.0, 360.0, open_lo=True)
        t = np.radians(np.arange(0.0, 360.0, step_deg))
        ring = np.column_stack([np.cos(t), np.sin(t), np.zeros_like(t)])
        mags = (self.max_magnitude,) if magnitudes is None else tuple(magnitudes)
        if not mags:
            raise ValueError("magnitudes must hold at least one force")
        mags = tuple(checks.finite("magnitudes", m, minimum=0) for m in mags)
        W = np.concatenate([m * ring for m in mags])
        if self.torque:
            W = np.concatenate([W + [0.0, 0.0, s * self.torque] for s in (-1.0, 1.0)])
        return W

    @property
    def max_magnitude(self) -> float:
        """Largest force the process can apply [N] (impulses included)."""
        return self.hi * (1.0 + (self.impulse_scale if self.process in _KICKS else 0.0))

    def _draw(self, rng: np.random.Generator) -> None:
        self._current = None
        self.theta = uniform(rng, 0.0, 2 * math.pi)
        self.magnitude = uniform(rng, self.lo, self.hi)
        self.moment = uniform(rng, -self.torque, self.torque) if self.torque else 0.0

    def reset(self, rng: np.random.Generator, theta=None, magnitude=None, torque=None) -> np.ndarray:
        """Start an episode; returns the first wrench."""
        self._draw(rng)
        if theta is not None or magnitude is not None or torque is not None:  # the draws are finite
            if theta is not None:
                self.theta = float(theta)
            if magnitude is not None:
                self.magnitude = float(magnitude)
            if torque is not None:
                self.moment = float(torque)
            for name, v in (("theta", self.theta), ("magnitude", self.magnitude), ("torque", self.moment)):
                if not math.isfinite(v):
                    raise ValueError(f"disturbance {name} must be finite, got {v!r}")
        self._kick_left = 0
        self._current = None
        return self.wrench()

    def wrench(self) -> np.ndarray:
        """The current wrench: one read-only array for as long as it holds
        (a new array means a new wrench)."""
        if self._current is None:
            w = np.array(
                [self.magnitude * math.cos(self.theta), self.magnitude * math.sin(self.theta), self.moment]
            )
            w = w + self._kick if self._kick_left > 0 else w
            w.flags.writeable = False
            self._current = w
        return self._current

    def step(self, rng: np.random.Generator) -> np.ndarray:
        """Advance one control step; returns the new wrench."""
        if self._piecewise:
            if rng.random() < self.switch_prob:
                self._draw(rng)
        if self._walks:
            self._current = None
            da, dm, dt = rng.standard_normal(3)
            self.theta = (self.theta + self.walk_angle * da) % (2 * math.pi)
            span = self.hi - self.lo
            m = self.magnitude + self.walk_magnitude * span * dm
            if span > 0:  # reflect into [lo, hi]
                m = self.lo + abs((m - self.lo + span) % (2 * span) - span)
            self.magnitude = m
            if self.torque:
                self.moment = float(
                    np.clip(self.moment + self.walk_magnitude * self.torque * dt, -self.torque, self.torque)
                )
        if self._kicks:
            if self._kick_left > 0:
                self._kick_left -= 1
                if not self._kick_left:  # the kick ends
                    self._current = None
            elif rng.random() < self.impulse_prob:
                self._current = None
                a = uniform(rng, 0.0, 2 * math.pi)
                k = uniform(rng, 0.0, self.impulse_scale * self.hi)
                self._kick = np.array([k * math.cos(a), k * math.sin(a), 0.0])
                self._kick_left = self.impulse_steps
        return self.wrench()


def make_disturbance(spec) -> Disturbance:
    """A :class:`Disturbance` from a process name, a dict of its arguments,
    or an existing instance."""
    if isinstance(spec, Disturbance):
        return spec
    if isinstance(spec, str):
        return Disturbance(spec)
    if isinstance(spec, dict):
        return Disturbance(process=spec.get("process", "piecewise")).replaced(**spec)
    raise ValueError(f"disturbance must be a process name, a dict or a Disturbance, got {spec!r}")

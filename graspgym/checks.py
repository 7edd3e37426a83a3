"""Argument checks: one home for the whole-number, positive, finite, interval
and range checks of every constructor and command.

Each check returns the value converted (``float`` or ``int``) or raises a
one-line ``ValueError`` that names the argument, shows the value given and
says what was expected.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["number", "finite", "whole", "interval", "value_range", "choice", "flag"]


def number(name: str, value) -> float:
    """``float(value)``; ``"{name} must be a number"`` otherwise."""
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None


def finite(name: str, value, *, positive: bool = False, minimum: float | None = None) -> float:
    """A finite number, ``> 0`` if ``positive``, ``>= minimum`` if given."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        x = math.nan  # reported as out of the domain below
    if positive and not (math.isfinite(x) and x > 0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    if minimum is not None and not (math.isfinite(x) and x >= minimum):
        raise ValueError(f"{name} must be a finite number >= {minimum:g}, got {value!r}")
    if not math.isfinite(x):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return x


def whole(name: str, value, minimum: int = 0, *, unit: str | None = None, maximum: int | None = None) -> int:
    """A whole number ``>= minimum`` (and ``<= maximum``): ``3`` and ``3.0``
    pass, ``3.5``, ``True``, ``True``-like strings and NaN do not."""
    try:
        if isinstance(value, (bool, np.bool_)):
            raise TypeError("a flag is not a number")
        x = float(value)
        ok = math.isfinite(x) and int(x) == x and x >= minimum and (maximum is None or x <= maximum)
    except (TypeError, ValueError):
        ok = False
    if not ok:
        what = f"a whole number{' of ' + unit if unit else ''} >= {minimum}"
        if maximum is not None:
            what += f" and <= {maximum}"
        raise ValueError(f"{name} must be {what}, got {value!r}")
    return int(x)


def interval(name: str, value, lo: float, hi: float, *, open_lo: bool = False) -> float:
    """A number in ``[lo, hi]`` (``(lo, hi]`` with ``open_lo``)."""
    x = number(name, value)
    inside = (lo < x if open_lo else lo <= x) and x <= hi
    if not inside:
        raise ValueError(f"{name} must be in {'(' if open_lo else '['}{lo:g}, {hi:g}], got {value!r}")
    return x


def value_range(name: str, value, *, positive: bool = False) -> tuple[float, float] | None:
    """``(lo, hi)`` floats, finite, ``0 <= lo <= hi`` (``0 < lo`` if
    ``positive``); ``None`` stays ``None`` (a fixed value)."""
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


def choice(name: str, value, choices) -> str:
    """``value`` if it is one of ``choices``."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, choices))}, got {value!r}")
    return value


def flag(name: str, value) -> bool:
    """``value`` if it is a ``bool`` (numpy's too): a string such as ``"False"``
    is not, since ``bool("False")`` is true."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)

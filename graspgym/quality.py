"""Quality measures of a grasp and of its optimal forces.

Per contact (docs/model.md: the statics of a grasp and the graphical representation):

* normalized friction coefficient ``mu_i / mu_s = |f_t| / (mu_s f_n)`` in
  ``[0, 1]``, NaN where ``f_n = 0`` (separating) or the contact is frictionless;
* limit state: ``separate`` (``f_n = 0``), ``slip`` (ratio 1), ``stick``;
* the pattern of states and the impending motion it implies, in one of two
  finger models (``fingers``):

  - ``force`` (the default; the fingers the world simulates): the normal
    forces are commanded, so when friction falls slightly below its design
    value every contact at its limit slides; the initial twist solves the
    rigid-body contact problem of the object and the fingers with their
    masses (:func:`graspgym.motion.initial_twist`), and is ``static`` only
    where it is zero;
  - ``held`` (the paper's kinematics: rigid fingers held in place): the rigid
    twists ``(v, omega)`` that keep every sticking contact fixed and every
    slipping one on the surface (``n . v_c = 0``); none but zero is
    ``static``, a single one is named, several are ``free`` (the pattern does
    not decide).

  A twist is named by :func:`motion_label`: ``translate along (+dx, +dy)``
  (unit direction) when ``|omega| * reach <= TRANSLATE_TOL * |v|``, else
  ``rotate about A`` when its instantaneous centre ``c + (-vy, vx) / omega``
  lies within ``CONTACT_TOL * reach`` of contact A, else
  ``rotate about (x, y)``; ``reach`` is the largest distance of a contact
  from the centre.

Scalar measures beside them: the input/output ratio ``f.f / F.F``, the
minimum singular value and the volume (product of singular values) of ``G``,
force closure, and the Ferrari-Canny epsilon: the radius of the largest ball
about the origin inside the convex hull of the primitive wrenches (cone edges
at unit normal force; exact in the plane, ``edges`` per cone in space; a soft
finger adds its torsional limits ``+- torsion`` about the normal).
"""

from __future__ import annotations

import math
import string

import numpy as np
from numba import njit

from .grasp import Grasp, grasp_matrix
from .motion import check_states, initial_twist, reach

__all__ = [
    "hull_epsilon",
    "SEPARATION_TOL",
    "SLIP_TOL",
    "contact_names",
    "friction_ratio",
    "limit_states",
    "pattern",
    "impending_motion",
    "impending_twist",
    "check_fingers",
    "motion_label",
    "reach",
    "FINGER_MODELS",
    "CONTACT_TOL",
    "TRANSLATE_TOL",
    "arcs",
    "input_output_ratio",
    "min_singular_value",
    "grasp_volume",
    "ferrari_canny",
    "force_closure",
    "primitive_wrenches",
]

SEPARATION_TOL = 1e-9
"""A normal force at or below this fraction of the wrench size counts as zero."""
SLIP_TOL = 1e-6
"""A friction ratio within this of 1 counts as slipping."""
FINGER_MODELS: tuple[str, ...] = ("force", "held")
"""Finger models of :func:`impending_motion`: force-controlled (default) or held in place."""
CONTACT_TOL = 0.05
"""An instantaneous centre within this fraction of the reach of a contact is named after it."""
TRANSLATE_TOL = 1e-3
"""A twist whose rotation moves points at the reach by at most this fraction of
its translation is a translation (its centre lies beyond 1000 reaches)."""


_STATE_NAMES = np.array(["stick", "slip", "separate"])


def contact_names(n: int) -> list[str]:
    """``A, B, C, ...`` (the paper's names for the contacts)."""
    return list(string.ascii_uppercase[:n]) if n <= 26 else [f"c{i + 1}" for i in range(n)]


def _separated(normal, scale, separation_tol) -> np.ndarray:
    scale = np.asarray(scale, float)
    return normal <= separation_tol * (scale[..., None] if scale.ndim else scale)


def friction_ratio(normal, tangential, mu, scale=1.0, separation_tol=SEPARATION_TOL) -> np.ndarray:
    """``|f_t| / (mu f_n)`` over the last axis of ``normal`` (NaN where
    ``f_n <= separation_tol * scale`` or ``mu = 0``)."""
    normal = np.asarray(normal, float)
    tangential = np.asarray(tangential, float)
    t = np.abs(tangential) if tangential.ndim == normal.ndim else np.linalg.norm(tangential, axis=-1)
    sep = _separated(normal, scale, separation_tol)
    mu = np.asarray(mu, float)
    d = mu * normal
    bad = sep | (mu == 0)
    r = np.divide(t, d, out=np.full(np.broadcast(t, d).shape, np.nan), where=~bad)
    return r


def limit_states(normal, ratio, scale=1.0, separation_tol=SEPARATION_TOL, slip_tol=SLIP_TOL) -> np.ndarray:
    """``separate`` (``f_n <= separation_tol * scale``) / ``slip`` (friction
    ratio ``>= 1 - slip_tol``) / ``stick`` per contact (same shape as ``normal``)."""
    normal = np.asarray(normal, float)
    sep = _separated(normal, scale, separation_tol)
    ratio, limit = np.asarray(ratio, float), 1.0 - slip_tol
    slip = ratio >= limit  # NaN (no ratio) counts as 0
    if limit <= 0.0:
        slip |= np.isnan(ratio)
    return _STATE_NAMES[np.where(sep, 2, slip.astype(np.intp))]


def pattern(states) -> str:
    """One row of limit states as ``stick/slip/separate``."""
    return "/".join(str(s) for s in states)


def check_fingers(fingers: str) -> str:
    """``fingers`` itself if it names a finger model, else ValueError."""
    if fingers not in FINGER_MODELS:
        raise ValueError(f"unknown fingers {fingers!r}; choose from {', '.join(FINGER_MODELS)}")
    return fingers


def _num(v: float, signed: bool) -> str:
    text = f"{v:+.2f}" if signed else f"{v:.2f}"
    return text.replace("-0.00", "+0.00" if signed else "0.00")


def motion_label(grasp: Grasp, twist) -> str:
    """Name a planar twist ``(vx, vy, omega)`` about ``grasp.center`` (module
    docstring); a zero twist is ``static``."""
    vx, vy, om = (float(v) for v in np.asarray(twist, float).reshape(3))
    if not all(math.isfinite(v) for v in (vx, vy, om)):
        raise ValueError(f"twist must be finite, got {[vx, vy, om]}")
    L = reach(grasp)
    speed = np.hypot(vx, vy)
    if speed == 0.0 and om == 0.0:
        return "static"
    if abs(om) * L <= TRANSLATE_TOL * speed:
        return f"translate along ({_num(vx / speed, True)}, {_num(vy / speed, True)})"
    centre = grasp.center + np.array([-vy / om, vx / om])
    for name, c in zip(contact_names(grasp.n), grasp.contacts):
        if np.linalg.norm(centre - c.position) <= CONTACT_TOL * L:
            return f"rotate about {name}"
    return f"rotate about ({_num(centre[0], False)}, {_num(centre[1], False)})"


def _held_twist(grasp: Grasp, states: list[str]) -> np.ndarray | None:
    rows = []
    for c, s in zip(grasp.contacts, states):
        r = c.position - grasp.center
        vel = np.array([[1.0, 0.0, -r[1]], [0.0, 1.0, r[0]]])  # v_c = v + omega x r
        if s == "stick":
            rows += list(vel)
        elif s == "slip":
            rows.append(c.normal @ vel)
    A = np.array(rows) if rows else np.zeros((0, 3))
    _, sv, Vt = np.linalg.svd(A) if len(A) else (None, np.zeros(0), np.eye(3))
    rank = int(np.sum(sv > 1e-9))
    if rank == 3:
        return np.zeros(3)
    if rank < 2:
        return None
    return Vt[-1]


def impending_twist(
    grasp: Grasp, states, normal=None, tangential=None, *, fingers: str = "force"
) -> np.ndarray | None:
    """The planar twist ``(vx, vy, omega)`` about the centre that a pattern
    starts (module docstring): ``force``: the initial acceleration of
    :func:`graspgym.motion.initial_twist` (per unit friction deficit; zero
    where the grasp holds), needing the design forces ``normal`` and
    ``tangential``; ``held``: the one rigid twist the pattern allows (its sign
    and size arbitrary), zero when none does, None when several do."""
    check_fingers(fingers)
    states = check_states(states, grasp.n)
    if grasp.dim != 2:
        raise ValueError(f"impending_twist takes planar grasps, got a grasp of dimension {grasp.dim}")
    if all(s == "stick" for s in states):
        return np.zeros(3)
    if fingers == "held":
        return _held_twist(grasp, states)
    if normal is None or tangential is None:
        raise ValueError("fingers='force' needs the contact forces: pass normal and tangential")
    acc = initial_twist(grasp, states, normal, tangential).acc
    scale = max(float(np.abs(np.asarray(normal, float)).max()), 1e-300)
    return np.where(np.abs(acc) <= 1e-9 * scale, 0.0, acc)  # round-off of a zero twist


def impending_motion(grasp: Grasp, states, normal=None, tangential=None, *, fingers: str = "force") -> str:
    """Name the motion a pattern of limit states starts: the
    :func:`motion_label` of its :func:`impending_twist` (``free`` where the
    held pattern allows several). Spatial grasps get ``static`` or
    ``moving`` (held: fewer than three sticking contacts; force: a contact
    slips)."""
    check_fingers(fingers)
    states = check_states(states, grasp.n)
    if grasp.dim != 2:
        if all(s == "stick" for s in states):
            return "static"
        if fingers == "held":
            return "static" if sum(s == "stick" for s in states) >= 3 else "moving"
        return "moving" if "slip" in states else "static"
    twist = impending_twist(grasp, states, normal, tangential, fingers=fingers)
    return "free" if twist is None else motion_label(grasp, twist)


def arcs(theta_deg, patterns) -> list[tuple[float, float, str]]:
    """Maximal runs of equal pattern along a sweep: ``(start, end, pattern)``
    in degrees, ends at the midpoint to the next sample; a run crossing 360
    deg on a full circle is joined with the first one."""
    theta = np.asarray(theta_deg, float)
    patterns = list(patterns)
    if len(theta) != len(patterns):
        raise ValueError(f"theta_deg and patterns differ in length: {len(theta)} and {len(patterns)}")
    if not len(theta):
        return []
    step = float(np.median(np.diff(theta))) if len(theta) > 1 else 360.0
    out = []
    start = 0
    for i in range(1, len(theta) + 1):
        if i == len(theta) or patterns[i] != patterns[start]:
            out.append([theta[start] - step / 2, theta[i - 1] + step / 2, patterns[start]])
            start = i
    full = len(theta) > 1 and abs(theta[-1] + step - theta[0] - 360.0) < 1e-6
    if full and len(out) > 1 and out[0][2] == out[-1][2]:
        last = out.pop()
        out[0][0] = last[0] - 360.0
    return [(float(a), float(b), p) for a, b, p in out]


def input_output_ratio(forces, wrench) -> float:
    """``f.f / F.F``: squared contact forces over the squared disturbance."""
    f = np.asarray(forces, float).ravel()
    w = np.asarray(wrench, float).ravel()
    ww = float(w @ w)
    if ww == 0.0:
        raise ValueError("wrench must be non-zero for the input/output ratio")
    return float(f @ f) / ww


def min_singular_value(grasp: Grasp) -> float:
    """Smallest singular value of ``G``: the weakest direction of the grasp."""
    return float(np.linalg.svd(grasp_matrix(grasp), compute_uv=False)[-1])


def grasp_volume(grasp: Grasp) -> float:
    """Product of the singular values of ``G`` (volume of the wrench ellipsoid)."""
    return float(np.prod(np.linalg.svd(grasp_matrix(grasp), compute_uv=False)))


def primitive_wrenches(grasp: Grasp, edges: int = 8, torque_scale: float = 1.0) -> np.ndarray:
    """Wrenches of the friction-cone edges at unit normal force (rows);
    moments divided by ``torque_scale``."""
    if edges < 3:
        raise ValueError(f"edges must be >= 3, got {edges}")
    if not np.isfinite(torque_scale) or torque_scale <= 0:
        raise ValueError(f"torque_scale must be a positive number, got {torque_scale!r}")
    out = []
    for c in grasp.contacts:
        r = c.position - grasp.center
        if c.mu == 0:
            dirs = [c.normal]
        elif grasp.dim == 2:
            dirs = [c.normal + s * c.mu * c.tangents[:, 0] for s in (-1.0, 1.0)]
        else:
            ang = 2 * np.pi * np.arange(edges) / edges
            dirs = [
                c.normal + c.mu * (np.cos(a) * c.tangents[:, 0] + np.sin(a) * c.tangents[:, 1]) for a in ang
            ]
        twists = [np.zeros(1 if grasp.dim == 2 else 3)]
        if c.soft:  # a soft finger's torsional limits, +- torsion about its normal (spatial only)
            twists = [-c.torsion * c.normal, c.torsion * c.normal]
        for f in dirs:
            m = np.atleast_1d(r[0] * f[1] - r[1] * f[0] if grasp.dim == 2 else np.cross(r, f))
            out += [np.concatenate([f, (m + tw) / torque_scale]) for tw in twists]
    return np.array(out)


@njit(cache=True)
def hull_epsilon(W: np.ndarray) -> float:
    """Distance from the origin to the boundary of the convex hull of a few
    points ``W`` (K, 3), 0 unless the origin is strictly inside: every plane
    through three points with all points on one side is a facet (O(K^4),
    for the K <= 16 primitive wrenches of a planar grasp)."""
    K = W.shape[0]
    scale = 0.0
    for i in range(K):
        for d in range(3):
            scale = max(scale, abs(W[i, d]))
    tol = 1e-12 * max(scale, 1e-300)
    best, facets = np.inf, 0
    for i in range(K):
        for j in range(i + 1, K):
            for k in range(j + 1, K):
                a0, a1, a2 = W[j, 0] - W[i, 0], W[j, 1] - W[i, 1], W[j, 2] - W[i, 2]
                b0, b1, b2 = W[k, 0] - W[i, 0], W[k, 1] - W[i, 1], W[k, 2] - W[i, 2]
                u0, u1, u2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
                norm = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
                if norm <= tol * tol:
                    continue
                u0, u1, u2 = u0 / norm, u1 / norm, u2 / norm
                off = -(u0 * W[i, 0] + u1 * W[i, 1] + u2 * W[i, 2])
                above = below = False
                for m in range(K):
                    s = u0 * W[m, 0] + u1 * W[m, 1] + u2 * W[m, 2] + off
                    above = above or s > tol
                    below = below or s < -tol
                if above and below:
                    continue  # points on both sides: not a facet
                facets += 1
                inside = -off if not above else off  # the origin's depth behind the facet
                best = min(best, inside)
    if facets == 0 or best <= 0.0:
        return 0.0
    return best


def ferrari_canny(grasp: Grasp, edges: int = 8, torque_scale: float = 1.0) -> float:
    """Ferrari-Canny epsilon (L1 version, sum of normal forces <= 1); 0 when the
    origin is not strictly inside the primitive wrench hull. Planar grasps of
    up to 8 contacts take :func:`hull_epsilon`, others Qhull."""
    from scipy.spatial import ConvexHull, QhullError

    W = primitive_wrenches(grasp, edges, torque_scale)
    if np.linalg.matrix_rank(W) < W.shape[1]:
        return 0.0
    if W.shape[1] == 3 and len(W) <= 16:
        return float(hull_epsilon(np.ascontiguousarray(W)))
    try:
        hull = ConvexHull(W)
    except QhullError:
        return 0.0
    offsets = hull.equations[:, -1]  # normal . x + offset <= 0 inside, unit normals
    return float(max(0.0, -offsets.max()))


def force_closure(grasp: Grasp, edges: int = 8) -> bool:
    """True when the contacts can resist every wrench (epsilon > 0)."""
    return ferrari_canny(grasp, edges) > 1e-12

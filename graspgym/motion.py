"""The initial motion of a grasp held by force-controlled fingers (numpy).

The bodies are those of the simulated world (:mod:`graspgym.envs.world`
imports the masses from here): a uniform plate of mass ``m`` over the grasp's
outline, moment of inertia ``I`` about the grasp centre, and one finger of
mass ``m_f`` per contact that slides along its inward normal ``n_i``, is rigid
tangentially and pushes with the commanded normal force ``F_i``.

Coordinates ``q = (x, y, phi, s_1..s_n)`` (object pose about the centre,
finger travels along ``n_i``), ``M = diag(m, m, I, m_f, ...)``. Contact ``i``
(lever ``r_i`` from the centre, tangent ``t_i = n_i`` turned +90 deg) has the
rows ``J_n,i = (n_i, r_i x n_i, -e_i)`` (normal gap acceleration, >= 0 opens)
and ``J_t,i = (t_i, r_i x t_i, 0)`` (sliding acceleration of the object's
point against the finger). At rest with the design forces ``(F, f_t)`` the
statics hold exactly. Lowering friction to ``(1 - eps) mu`` leaves the slipping
contacts a deficit ``eps mu F_i``; with increments ``dn, dt`` of the normal
and tangential forces (all of order ``eps``; below, ``eps = 1``)::

    M a = J_n^T dn + J_t^T dt
    F_i > 0:  J_n,i a = 0                                 (the finger follows)
    F_i = 0:  0 <= J_n,i a  _|_  dn_i >= 0,  |dt_i| <= mu dn_i, dt_i opposing sliding
    stick:    J_t,i a = 0                                 (tangentially rigid)
    slip (f_t,i = s_i mu F_i):  0 <= -s_i J_t,i a  _|_  mu (dn_i - F_i) - s_i dt_i >= 0

(a frictionless contact has ``dt_i = 0`` and no sliding condition), a linear
complementarity problem solved exactly by enumerating the modes of the
contacts at a limit (two per slipping contact, four per separated one).
Masses are in kg and lengths in grasp units; the direction of the twist does
not depend on the world's metres per unit.
Its object part ``a[:3] = (ax, ay, alpha)`` is the initial twist's direction;
it is positively homogeneous in ``eps``, so its direction is the limit
``eps -> 0+``. Where several modes are consistent (frictional LCPs need not
have one solution) the one of least kinetic energy ``a^T M a`` is returned
and ``unique`` says so.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from .grasp import Grasp

__all__ = [
    "OBJECT_MASS", "FINGER_MASS", "STATES", "Twist", "reach", "plate_moment", "initial_twist", "check_states",
]  # fmt: skip

OBJECT_MASS = 0.5
"""Mass of the simulated object [kg] (the world's default)."""
FINGER_MASS = 0.02
"""Mass of one simulated finger [kg]; its rotation is locked (infinite moment)."""
_TOL = 1e-9  # relative tolerance of the mode equations and of the complementarity signs


@dataclass(frozen=True)
class Twist:
    """The initial acceleration: ``acc`` ``(ax, ay, alpha)`` of the object
    about the grasp centre (per unit friction deficit ``eps``), ``fingers``
    (n,) the fingers' accelerations along their normals, ``modes`` the
    contact mode chosen (``closed``/``open``, ``stick``/``slide``), and
    ``unique`` whether no other mode fits."""

    acc: np.ndarray
    fingers: np.ndarray
    modes: tuple[str, ...]
    unique: bool


def reach(grasp: Grasp) -> float:
    """Largest distance of a contact from the grasp centre (the length of its twists)."""
    return max(float(np.linalg.norm(c.position - grasp.center)) for c in grasp.contacts)


def plate_moment(grasp: Grasp, mass: float = OBJECT_MASS) -> float:
    """Moment of inertia about ``grasp.center`` of a uniform plate of ``mass``
    over the outline, ``m sum c_k (x_k^2 + x_k x_k+1 + x_k+1^2 + y...) / (6 sum c_k)``
    with ``c_k = x_k y_k+1 - x_k+1 y_k`` (pymunk's ``moment_for_poly``); a
    grasp without an outline is taken as a disc through its farthest contact."""
    if grasp.outline is None:
        return 0.5 * mass * reach(grasp) ** 2
    V = np.asarray(grasp.outline, float) - grasp.center
    x, y = V[:, 0], V[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    c = x * yn - xn * y
    return float(mass * np.sum(c * (x * x + x * xn + xn * xn + y * y + y * yn + yn * yn)) / (6 * np.sum(c)))


def _rows(grasp: Grasp) -> tuple[np.ndarray, np.ndarray]:
    """``J_n`` and ``J_t`` (n x (3 + n)), see module docstring."""
    n = grasp.n
    Jn, Jt = np.zeros((n, 3 + n)), np.zeros((n, 3 + n))
    for i, c in enumerate(grasp.contacts):
        r = c.position - grasp.center
        nv, tv = c.normal, c.tangents[:, 0]
        Jn[i, :3] = (nv[0], nv[1], r[0] * nv[1] - r[1] * nv[0])
        Jn[i, 3 + i] = -1.0
        Jt[i, :3] = (tv[0], tv[1], r[0] * tv[1] - r[1] * tv[0])
    return Jn, Jt


def _mode_choices(states, mu) -> list[list[tuple[str, str]]]:
    """Per contact, the (normal, tangential) modes its limit state allows."""
    choices = []
    for s, mu_i in zip(states, mu):
        if mu_i == 0:  # frictionless: no tangential force, free to slide
            choices.append([("closed", "free")] if s != "separate" else [("open", "-"), ("closed", "free")])
        elif s == "stick":
            choices.append([("closed", "stick")])
        elif s == "slip":
            choices.append([("closed", "slide"), ("closed", "stick")])
        else:
            choices.append([("open", "-"), ("closed", "stick"), ("closed", "slide+"), ("closed", "slide-")])
    return choices


def _mode_system(combo, states, Mdiag, Jn, Jt, F, sign, mu) -> tuple[np.ndarray, np.ndarray]:
    """The linear equations of one combination of contact modes, in the
    unknowns ``z = (a (3 + n), dn (n), dt (n))``: dynamics, then two rows per contact."""
    n = len(states)
    m = 3 + n
    A = np.zeros((m + 2 * n, m + 2 * n))
    b = np.zeros(m + 2 * n)
    A[:m, :m] = np.diag(Mdiag)
    A[:m, m : m + n] = -Jn.T
    A[:m, m + n :] = -Jt.T
    for i, ((normal_mode, tangent_mode), s) in enumerate(zip(combo, states)):
        rn, rt = m + 2 * i, m + 2 * i + 1
        if normal_mode == "open":
            A[rn, m + i] = 1.0  # dn_i = 0
            A[rt, m + n + i] = 1.0  # dt_i = 0
            continue
        A[rn, :m] = Jn[i]
        if tangent_mode == "free":
            A[rt, m + n + i] = 1.0  # dt_i = 0
        elif tangent_mode == "stick":
            A[rt, :m] = Jt[i]
        elif s == "slip":  # s_i dt_i = mu (dn_i - F_i)
            A[rt, m + n + i] = sign[i]
            A[rt, m + i] = -mu[i]
            b[rt] = -mu[i] * F[i]
        else:  # separated contact sliding in direction d: dt_i = -d mu dn_i
            d = 1.0 if tangent_mode == "slide+" else -1.0
            A[rt, m + n + i] = 1.0
            A[rt, m + i] = d * mu[i]
    return A, b


def _admissible(combo, states, gap, slide, dn, dt, F, sign, mu, tol) -> bool:
    """The inequalities of the modes: contact forces push, friction bounds
    hold, open contacts open and sliding contacts slide the way friction resists."""
    ok = True
    for i, ((normal_mode, tangent_mode), s) in enumerate(zip(combo, states)):
        if s == "stick" or tangent_mode == "free":
            ok &= normal_mode == "open" or s != "separate" or dn[i] >= -tol
            continue
        if s == "slip":
            ok &= (
                -sign[i] * slide[i] >= -tol
                if tangent_mode == "slide"
                else mu[i] * (dn[i] - F[i]) - sign[i] * dt[i] >= -tol
            )
        elif normal_mode == "open":
            ok &= gap[i] >= -tol
        else:
            ok &= dn[i] >= -tol
            if tangent_mode == "stick":
                ok &= abs(dt[i]) <= mu[i] * dn[i] + tol
            else:
                ok &= (1.0 if tangent_mode == "slide+" else -1.0) * slide[i] >= -tol
    return bool(ok)


STATES = ("stick", "slip", "separate")
"""The limit states of a contact."""


def check_states(states, n: int) -> list[str]:
    """``states`` as strings, one of :data:`STATES` for each of the ``n`` contacts."""
    states = [str(s) for s in states]
    if len(states) != n:
        raise ValueError(f"states must have one entry per contact ({n}), got {len(states)}")
    bad = [s for s in states if s not in STATES]
    if bad:
        raise ValueError(f"states must be stick, slip or separate, got {bad[0]!r}")
    return states


def _check_problem(grasp, states, normal, tangential, mass, finger_mass):
    if grasp.dim != 2:
        raise ValueError(f"initial_twist models planar grasps, got a grasp of dimension {grasp.dim}")
    n, states = grasp.n, list(states)
    F = np.asarray(normal, float).reshape(-1)
    ft = np.asarray(tangential, float).reshape(-1)
    if len(states) != n or F.shape != (n,) or ft.shape != (n,):
        raise ValueError(
            f"states, normal and tangential must have one entry per contact ({n}), "
            f"got {len(states)}, {F.shape[0]} and {ft.shape[0]}"
        )
    states = check_states(states, n)
    for name, value in (("mass", mass), ("finger_mass", finger_mass)):
        if not np.isfinite(value) or value <= 0:
            raise ValueError(f"{name} must be a positive number, got {value!r}")
    return states, F, ft


def initial_twist(
    grasp: Grasp,
    states,
    normal,
    tangential,
    *,
    mass: float = OBJECT_MASS,
    finger_mass: float = FINGER_MASS,
    moment: float | None = None,
) -> Twist:
    """Solve the contact problem of the module docstring for a planar grasp.

    ``states`` are the limit states (``stick``/``slip``/``separate``) of the
    design forces ``normal`` (n,) and ``tangential`` (n,); ``moment`` defaults
    to :func:`plate_moment`. Every combination of contact modes is tried:
    its equations (:func:`_mode_system`) solved, its inequalities
    (:func:`_admissible`) checked; the least kinetic energy wins."""
    states, F, ft = _check_problem(grasp, states, normal, tangential, mass, finger_mass)
    if moment is not None and not (np.isfinite(moment) and moment > 0):
        raise ValueError(f"moment must be a positive number (an inertia [kg m^2]), got {moment!r}")
    n = grasp.n
    if "slip" not in states:  # no deficit anywhere: rest (a = 0, dn = dt = 0) solves the problem
        # (a frictionless contact is never at a friction limit: its design tangential force is zero)
        return Twist(
            np.zeros(3), np.zeros(n), tuple("closed/stick" if s == "stick" else "open" for s in states), True
        )
    inertia = plate_moment(grasp, mass) if moment is None else float(moment)
    Jn, Jt = _rows(grasp)
    Mdiag = np.concatenate([[mass, mass, inertia], np.full(n, float(finger_mass))])
    mu, sign, m = grasp.mu, np.sign(ft), 3 + n
    scale = max(float(np.abs(F).max()), 1e-300)
    found = []
    for combo in itertools.product(*_mode_choices(states, mu)):
        A, b = _mode_system(combo, states, Mdiag, Jn, Jt, F, sign, mu)
        z = np.linalg.lstsq(A, b, rcond=None)[0]  # redundant sticking rows leave forces, not a, free
        if np.linalg.norm(A @ z - b) > _TOL * (1.0 + np.linalg.norm(b)):
            continue
        a, dn, dt = z[:m], z[m : m + n], z[m + n :]
        if _admissible(combo, states, Jn @ a, Jt @ a, dn, dt, F, sign, mu, _TOL * scale):
            found.append(
                (float(a @ (Mdiag * a)), a, tuple(f"{p}/{q}" if p == "closed" else p for p, q in combo))
            )
    if not found:  # pragma: no cover - the problem has a solution for positive masses
        raise RuntimeError("no contact mode fits; the contact problem has no solution")
    found.sort(key=lambda item: item[0])
    energy, a, modes = found[0]
    unique = all(np.allclose(f[1][:3], a[:3], atol=1e-9 * scale + 1e-9 * np.abs(a[:3]).max()) for f in found)
    return Twist(a[:3].copy(), a[3:].copy(), modes, unique)

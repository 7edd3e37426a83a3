"""The pymunk world: a convex object held by force-controlled fingers.

Units are SI (m, kg, s, N). The object is the outline of a planar grasp
(a preset name or a :class:`graspgym.Grasp` with an outline, in its own
units, times ``scale`` metres per unit), a uniform plate of ``mass`` with its
centre of mass at the origin; one finger stands at each contact. Each finger is a small disc
on a groove joint along its contact normal, with infinite moment of inertia:
it slides freely along the normal and is rigid tangentially and in rotation.
At every physics substep finger ``i`` is pushed into the object by its
commanded normal force ``f_i n_i`` (a very soft spring anchored far behind
the finger and tensioned for the finger's nominal position, so the force is
applied inside pymunk's step; it deviates by ``SPRING_STIFFNESS`` times the
finger's travel from there, below 1e-4 N for a travel of 1 cm), and the
disturbance wrench ``(fx, fy, mz)`` acts at the object's centre of mass.
Contact friction is Coulomb friction with coefficient ``mu`` (pymunk
multiplies the shapes' coefficients; the fingers carry 1).

The default is the paper's layout at 4 cm per unit: an 8 cm square with
fingers at the middles of its left (A), right (B) and top (C) sides.
:attr:`GraspWorld.grasp` is the simulated geometry as a :class:`graspgym.Grasp`
in the object frame, so the force solver works on exactly what is simulated.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk
from pymunk._chipmunk import lib as _cp  # direct calls in the substep loop (no Python bookkeeping needed)

from .. import presets
from ..grasp import Contact, Grasp
from ..motion import FINGER_MASS, OBJECT_MASS  # one source for the bodies the statics' motion model uses

__all__ = ["GraspWorld", "DEFAULT_DT", "DEFAULT_SUBSTEPS", "OBJECT_MASS", "FINGER_MASS"]

DEFAULT_DT = 1.0 / 200.0  # physics substep [s]
DEFAULT_SUBSTEPS = 4  # substeps per control step: 50 Hz control
FINGER_RADIUS = 0.004  # finger tip disc [m]
FINGER_TRAVEL = 0.03  # groove half-length along the normal [m]
SPRING_STIFFNESS = 0.01  # [N/m] of the force-applying springs
SPRING_ANCHOR = 0.5  # distance of the spring anchor behind the finger [m]
MAX_SPEED = 5.0  # [m/s] beyond this the physics is deemed to have blown up
MAX_SPIN = 200.0  # [rad/s]


def _check_mu(mu) -> float:
    value = float(mu)
    if not math.isfinite(value) or value < 0:
        raise ValueError(f"mu must be a finite number >= 0, got {mu!r}")
    return value


def _check_positive(name, value):
    value = float(value)
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return value


class GraspWorld:
    """The simulated grasp (see module docstring).

    After every :meth:`step`: ``pose_error`` ``(dx, dy, dphi)`` from the initial
    pose [m, m, rad], ``velocity`` ``(vx, vy, omega)``, ``contact_normal`` and
    ``contact_tangent`` (measured, per finger [N]) and ``blew_up``.
    """

    def __init__(
        self,
        grasp: str | Grasp = "paper",
        scale: float = 0.04,
        mass: float = OBJECT_MASS,
        mu: float = 0.4,
        gravity: float = 0.0,
        dt: float = DEFAULT_DT,
        substeps: int = DEFAULT_SUBSTEPS,
        iterations: int = 20,
    ):
        self.scale = _check_positive("scale", scale)
        self.mass = _check_positive("mass", mass)
        self.mu = _check_mu(mu)
        self.gravity = float(gravity)
        self.dt = _check_positive("dt", dt)
        if int(substeps) < 1:
            raise ValueError(f"substeps must be >= 1, got {substeps!r}")
        self.substeps = int(substeps)
        self.iterations = int(iterations)
        source = presets.get(grasp) if isinstance(grasp, str) else grasp
        if not isinstance(source, Grasp) or source.dim != 2 or source.outline is None:
            raise ValueError(f"grasp must be a preset name or a planar Grasp with an outline, got {grasp!r}")
        centre = source.center
        self.outline = (source.outline - centre) * self.scale
        self.contact_points = np.array([(c.position - centre) * self.scale for c in source.contacts])
        self.normals = np.array([c.normal for c in source.contacts])
        self.tangents = np.column_stack([-self.normals[:, 1], self.normals[:, 0]])
        self.n = len(self.normals)
        self.grasp = Grasp(
            tuple(Contact(p, n, self.mu) for p, n in zip(self.contact_points, self.normals)),
            name=source.name,
            outline=self.outline,
        )
        self.reach = float(np.linalg.norm(self.contact_points, axis=1).max())
        """largest distance of a contact from the centre of mass [m]"""
        cos = self.normals @ self.normals.T - 2 * np.eye(self.n)
        self._normals_distinct = bool(cos.max() < math.cos(0.2))
        self._build()
        self.reset()

    @property
    def finger_mass(self) -> float:
        """Mass of each finger [kg] (``FINGER_MASS``; rotation locked, infinite moment)."""
        return float(self.fingers[0].mass)

    @property
    def moment(self) -> float:
        """Moment of inertia of the object about its centre of mass [kg m^2]."""
        return float(self.body.moment)

    @property
    def control_dt(self) -> float:
        """Duration of one control step [s]."""
        return self.dt * self.substeps

    def _moment(self, mass: float) -> float:
        """Moment of inertia of the uniform plate about its centre of mass [kg m^2]."""
        return pymunk.moment_for_poly(mass, [tuple(v) for v in self.outline.tolist()])

    def _build(self) -> None:
        """Create the bodies and shapes once; :meth:`reset` (re)adds them."""
        space = pymunk.Space()
        space.iterations = self.iterations
        space.gravity = (0.0, -self.gravity)
        space.collision_slop = 1e-5
        space.collision_persistence = 3
        vertices = [tuple(v) for v in self.outline.tolist()]
        body = pymunk.Body(self.mass, self._moment(self.mass))
        box = pymunk.Poly(body, vertices)
        box.friction = self.mu
        box.elasticity = 0.0
        fingers, discs = [], []
        for _ in range(self.n):
            f = pymunk.Body(FINGER_MASS, float("inf"))
            disc = pymunk.Circle(f, FINGER_RADIUS)
            disc.friction = 1.0
            disc.elasticity = 0.0
            fingers.append(f)
            discs.append(disc)
        space.add(body, *fingers)
        self.space, self.body, self._box = space, body, box
        self.fingers, self._finger_shapes = fingers, discs
        # fingers sharing a side cannot be told apart by the contact normal: map their shapes
        self._finger_index = None if self._normals_distinct else {id(s): i for i, s in enumerate(discs)}
        self._shapes = [box, *discs]
        self._constraints: list = []
        self._springs: list = []
        self._normals = [tuple(n) for n in self.normals.tolist()]
        self._centres = [tuple(c - n * FINGER_RADIUS) for c, n in zip(self.contact_points, self.normals)]

    def reset(self, mu: float | None = None, mass: float | None = None) -> None:
        """Put the object and fingers back at rest in their initial pose,
        optionally with a new world friction ``mu`` and object ``mass``
        (its moment of inertia follows: a uniform plate).

        Shapes and constraints are removed and re-added in a fixed order (new
        constraints, so no warm-start impulse survives; no arbiter survives
        its shapes, and a new arbiter takes its friction from the shapes),
        and one empty step in between clears the bodies' bias velocities, so
        a reset world steps bitwise like a new one built with the same
        ``mu`` and ``mass``."""
        space = self.space
        if self._constraints:
            space.remove(*self._shapes, *self._constraints)
        if mu is not None:
            self.mu = _check_mu(mu)
            self._box.friction = self.mu
            self.grasp = self.grasp.with_mu(self.mu)
        if mass is not None:
            self.mass = _check_positive("mass", mass)
            self.body.mass, self.body.moment = self.mass, self._moment(self.mass)
        for b in (self.body, *self.fingers):
            b.velocity, b.angular_velocity, b.force, b.torque = (0.0, 0.0), 0.0, (0.0, 0.0), 0.0
        space.step(self.dt)  # nothing to collide or constrain: clears pymunk's bias velocities
        body = self.body
        body.position, body.angle = (0.0, 0.0), 0.0
        body.velocity, body.angular_velocity = (0.0, 0.0), 0.0
        body.force, body.torque = (0.0, 0.0), 0.0
        constraints, springs = [], []
        static = space.static_body
        for f, centre, (nx, ny) in zip(self.fingers, self._centres, self._normals):
            cx, cy = centre
            f.position, f.velocity, f.force = centre, (0.0, 0.0), (0.0, 0.0)
            groove = pymunk.GrooveJoint(
                static,
                f,
                (cx - nx * FINGER_TRAVEL, cy - ny * FINGER_TRAVEL),
                (cx + nx * FINGER_TRAVEL, cy + ny * FINGER_TRAVEL),
                (0, 0),
            )
            spring = pymunk.DampedSpring(
                static,
                f,
                (cx - nx * SPRING_ANCHOR, cy - ny * SPRING_ANCHOR),
                (0, 0),
                SPRING_ANCHOR,
                SPRING_STIFFNESS,
                0.0,
            )
            constraints += [groove, spring]
            springs.append(spring)
        space.add(*self._shapes, *constraints)
        self._constraints, self._springs = constraints, springs
        self.contact_normal = np.zeros(self.n)
        self.contact_tangent = np.zeros(self.n)
        self.pose_error = np.zeros(3)
        self.velocity = np.zeros(3)
        self.blew_up = False
        self.time = 0.0

    # -- stepping ------------------------------------------------------------------
    def step(self, normal_forces: np.ndarray, wrench: np.ndarray) -> None:
        """Advance one control step with the fingers pushing ``normal_forces``
        [N] and the disturbance ``wrench`` ``(fx, fy, mz)`` [N, N, N m]."""
        if self.blew_up:
            return
        fx, fy, mz = (float(v) for v in wrench)
        for spring, f in zip(self._springs, normal_forces):
            spring.rest_length = SPRING_ANCHOR + float(f) / SPRING_STIFFNESS
        body, space, dt = self.body, self.space, self.dt
        force = (fx, fy)
        body.force, body.torque = force, mz
        space.step(dt)  # the first substep through pymunk keeps its bookkeeping
        handle, space_handle = body._body, space._space
        for _ in range(self.substeps - 1):
            _cp.cpBodySetForce(handle, force)
            _cp.cpBodySetTorque(handle, mz)
            _cp.cpSpaceStep(space_handle, dt)
        self.time += self.control_dt
        self._measure()
        (x, y), angle = body.position, body.angle
        (vx, vy), spin = body.velocity, body.angular_velocity
        self.pose_error = np.array([x, y, angle])
        self.velocity = np.array([vx, vy, spin])
        finite = all(math.isfinite(v) for v in (x, y, angle, vx, vy, spin))
        if not finite or math.hypot(vx, vy) > MAX_SPEED or abs(spin) > MAX_SPIN:
            self.blew_up = True

    def _measure(self) -> None:
        """Contact forces on the object from its arbiters in the last substep,
        in each contact's frame (``f_n`` along the inward normal). Iterating
        from the object, the arbiter normal points from the object to the
        finger: the finger whose inward normal is most opposed to it is the one
        touching (with two fingers on one side, the arbiter's shapes decide)."""
        n = self.n
        fn = [0.0] * n
        ft = [0.0] * n
        angle = self.body.angle
        c, s = math.cos(angle), math.sin(angle)
        inv_dt = 1.0 / self.dt
        normals = self._normals
        index = self._finger_index

        def collect(arbiter):
            if index is None:
                mx, my = arbiter.normal
                ox, oy = c * mx + s * my, -s * mx + c * my  # object frame
                i = max(range(n), key=lambda k: -(normals[k][0] * ox + normals[k][1] * oy))
            else:
                i = index[id(arbiter.shapes[1])]
            jx, jy = arbiter.total_impulse
            fx, fy = inv_dt * (c * jx + s * jy), inv_dt * (-s * jx + c * jy)
            nx, ny = normals[i]
            fn[i] += fx * nx + fy * ny
            ft[i] += -fx * ny + fy * nx

        self.body.each_arbiter(collect)
        self.contact_normal = np.array(fn)
        self.contact_tangent = np.array(ft)

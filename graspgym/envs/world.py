"""The pymunk world: a convex object held by force-controlled fingers, one
world (:class:`GraspWorld`) or N of them stepped together (:class:`BatchWorld`).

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

Every world has its own pymunk space, stepped by direct calls into
Chipmunk; states and contact impulses come out through ``pymunk.batch`` into
one buffer for all worlds. The worlds share nothing, so world ``k`` of a
batch steps bitwise like a lone :class:`GraspWorld` given the same forces.
A reset puts a world back into the exact state of a new one without
rebuilding it (see :meth:`BatchWorld.reset`).
"""

from __future__ import annotations

import math

import numpy as np
import pymunk
from numba import njit

from .. import presets
from ..checks import finite, whole
from ..grasp import Contact, Grasp
from ..motion import FINGER_MASS, OBJECT_MASS  # one source for the bodies the statics' motion model uses

__all__ = [
    "GraspWorld",
    "BatchWorld",
    "WorldView",
    "DEFAULT_DT",
    "DEFAULT_SUBSTEPS",
    "OBJECT_MASS",
    "FINGER_MASS",
    "PYMUNK_TESTED",
    "check_pymunk",
]

PYMUNK_TESTED = ">=7.4,<8"  # pyproject.toml's range (7.4: the floor CI tests)
"""The pymunk versions whose private Chipmunk access (below) is tested."""


# -- pymunk's private API, in one place ------------------------------------------------
# The substep loop calls Chipmunk directly through pymunk's cffi handles and reads
# states and impulses through pymunk.batch buffers: pymunk 7's internals, which its
# public API does not cover at this speed. Every such access is in this section.
_CHIPMUNK_FUNCTIONS = (
    "cpBodySetAngle", "cpBodySetAngularVelocity", "cpBodySetForce", "cpBodySetMass", "cpBodySetMoment",
    "cpBodySetPosition", "cpBodySetTorque", "cpBodySetVelocity", "cpBodyUpdatePosition",
    "cpDampedSpringSetRestLength", "cpGrooveJointInit", "cpShapeSetFriction", "cpSpaceAddConstraint",
    "cpSpaceAddShape", "cpSpaceEachBody", "cpSpaceEachCachedArbiter", "cpSpaceRemoveConstraint",
    "cpSpaceRemoveShape", "cpSpaceSetCurrentTimeStep", "cpSpaceSetShapeIDCounter", "cpSpaceStep",
    "pmSpaceBodyGetIteratorFuncBatched", "pmSpaceArbiterIteratorFuncBatched",
)  # fmt: skip
_BATCH_NAMES = ("Buffer", "BodyFields", "ArbiterFields")
_HANDLES = (("Space", "_space"), ("Body", "_body"), ("Shape", "_shape"), ("Constraint", "_constraint"))


def check_pymunk() -> None:
    """Raise ``ImportError`` naming what is missing when the installed pymunk
    lacks the internals this module uses (tested with pymunk ``PYMUNK_TESTED``)."""
    where = f"graspgym's world needs pymunk{PYMUNK_TESTED} (pip install 'pymunk{PYMUNK_TESTED}')"
    try:
        import pymunk.batch as batch
        from pymunk._chipmunk import ffi, lib
    except ImportError as e:
        raise ImportError(f"{where}; pymunk {pymunk.version} has no {e.name or e}") from e
    missing = [f"pymunk._chipmunk.lib.{f}" for f in _CHIPMUNK_FUNCTIONS if not hasattr(lib, f)]
    missing += [f"pymunk.batch.{a}" for a in _BATCH_NAMES if not hasattr(batch, a)]
    probes = {
        "Space": pymunk.Space(),
        "Body": pymunk.Body(1.0, 1.0),
        "Shape": pymunk.Circle(None, 1.0),
        "Constraint": pymunk.PinJoint(pymunk.Body(1.0, 1.0), pymunk.Body(1.0, 1.0)),
    }
    missing += [f"pymunk.{c}.{a}" for c, a in _HANDLES if not hasattr(probes[c], a)]
    buf = batch.Buffer() if hasattr(batch, "Buffer") else None
    missing += [f"pymunk.batch.Buffer.{a}" for a in ("_float_arr", "_int_arr") if not hasattr(buf, a)]
    if not hasattr(ffi, "addressof"):
        missing.append("pymunk._chipmunk.ffi.addressof")
    if missing:
        raise ImportError(f"{where}; pymunk {pymunk.version} lacks {', '.join(missing)}")


check_pymunk()
import pymunk.batch as _batch  # noqa: E402 - checked first, for a clear error
from pymunk._chipmunk import ffi as _ffi  # noqa: E402
from pymunk._chipmunk import lib as _cp  # noqa: E402

_BODY_FIELDS = (
    _batch.BodyFields.ANGLE
    | _batch.BodyFields.POSITION
    | _batch.BodyFields.VELOCITY
    | _batch.BodyFields.ANGULAR_VELOCITY
)  # records (angle, x, y, vx, vy, omega)
_ARBITER_FIELDS = (
    _batch.ArbiterFields.BODY_A_ID | _batch.ArbiterFields.BODY_B_ID | _batch.ArbiterFields.TOTAL_IMPULSE
)
_BODY_GET = _ffi.addressof(_cp, "pmSpaceBodyGetIteratorFuncBatched")
_ARBITER_GET = _ffi.addressof(_cp, "pmSpaceArbiterIteratorFuncBatched")


def _handle(obj):
    """The Chipmunk pointer of a pymunk space, body, shape or constraint."""
    for cls, attr in _HANDLES:
        if isinstance(obj, getattr(pymunk, cls)):
            return getattr(obj, attr)
    raise TypeError(f"no Chipmunk handle on {type(obj).__name__}")


def _per_world(value, count: int) -> list | None:
    """``value`` (None, a number, or ``count`` numbers) as a list of ``count`` floats, or None."""
    if value is None:
        return None
    value = np.asarray(value, float)
    if value.ndim == 0:
        return [float(value)] * count
    return (value if value.shape == (count,) else np.broadcast_to(value, (count,))).tolist()


def _vect(xy) -> object:
    """A Chipmunk ``cpVect`` of ``(x, y)`` (passes to Chipmunk without a conversion per call)."""
    return _ffi.new("cpVect *", (float(xy[0]), float(xy[1])))[0]


def _reader(fields, floats: int, ints: int) -> tuple:
    """A ``pymunk.batch`` buffer over numpy arrays of ``floats`` and ``ints``
    entries, and the C struct that appends ``fields`` to it (one struct for
    every space, so a step costs one call per world). The arrays must hold
    every record with room to spare: pymunk would reallocate memory it does not own."""
    buf = _batch.Buffer()
    f, i = np.zeros(floats + 16), np.zeros(ints + 16, dtype=np.uint64)  # room: growth would reallocate
    buf.set_float_buf(f)
    buf.set_int_buf(i)
    buf.clear()
    data = _ffi.new("pmBatchedData *")
    data.fields = fields.value
    data.floatArray = buf._float_arr  # pymunk's private API: this section's only reads of the buffer
    data.intArray = buf._int_arr
    return buf, data, f, i


def _arbiter_pairs(buf) -> int:
    """Arbiters read into a ``pymunk.batch`` buffer of arbiter ids (two ids each)."""
    return buf._int_arr.num // 2


# -- the world ---------------------------------------------------------------------------
DEFAULT_DT = 1.0 / 200.0  # physics substep [s]
DEFAULT_SUBSTEPS = 4  # substeps per control step: 50 Hz control
FINGER_RADIUS = 0.004  # finger tip disc [m]
FINGER_TRAVEL = 0.03  # groove half-length along the normal [m]
SPRING_STIFFNESS = 0.01  # [N/m] of the force-applying springs
SPRING_ANCHOR = 0.5  # distance of the spring anchor behind the finger [m]
MAX_SPEED = 5.0  # [m/s] beyond this the physics is deemed to have blown up
MAX_SPIN = 200.0  # [rad/s]
# Arbiters live only for the substep whose collision made them, so every cached
# arbiter is a current contact and its impulse is this substep's (pymunk.batch
# reads the cached set; with a longer persistence it would include stale ones).
PERSISTENCE = 1


@njit(cache=True)
def _read_out(
    states, records, live, ids, impulses, pairs, table, owner, normals, inv_dt, control_dt, block, blew
):
    """Write the worlds' new state from the batched reads into ``block`` (the
    rows of :meth:`BatchWorld._publish`) and ``blew``, and tell whether any
    world has blown up: ``states`` (flat: live worlds, ``records`` bodies each,
    ``(angle, x, y, vx, vy, omega)``, the object first) give
    the pose and velocity, the arbiters' total impulses the contact forces of
    each object in the contact frames (``pairs`` arbiters, flat ``(a, b)``
    ids and ``(jx, jy)`` impulses), and a live world's clock advances by
    ``control_dt``. ``table`` (sorted body ids) and ``owner`` (world, finger
    or -1 for the object) name the bodies; the impulse on the object is
    ``+J`` when it is body A, ``-J`` when it is body B; it is rotated into
    the object frame, divided by the substep and projected on ``(n_i, t_i)``."""
    n = normals.shape[1]
    for r in range(live.shape[0]):
        k, o = live[r], 6 * records * r
        angle, x, y = states[o], states[o + 1], states[o + 2]
        vx, vy, spin = states[o + 3], states[o + 4], states[o + 5]
        block[k, 0], block[k, 1], block[k, 2] = x, y, angle
        block[k, 3], block[k, 4], block[k, 5] = vx, vy, spin
        finite = np.isfinite(x) and np.isfinite(y) and np.isfinite(angle)
        finite = finite and np.isfinite(vx) and np.isfinite(vy) and np.isfinite(spin)
        blew[k] = not finite or math.hypot(vx, vy) > MAX_SPEED or abs(spin) > MAX_SPIN
        for i in range(2 * n):
            block[k, 6 + i] = 0.0
        block[k, 6 + 2 * n] += control_dt
    for r in range(pairs):
        ka = np.searchsorted(table, ids[2 * r])
        kb = np.searchsorted(table, ids[2 * r + 1])
        w, fa, fb = owner[ka, 0], owner[ka, 1], owner[kb, 1]
        if fa < 0 and fb >= 0:
            i, jx, jy = fb, impulses[2 * r], impulses[2 * r + 1]
        elif fb < 0 and fa >= 0:
            i, jx, jy = fa, -impulses[2 * r], -impulses[2 * r + 1]
        else:
            continue  # finger against finger: not a grasp contact
        c, s = math.cos(block[w, 2]), math.sin(block[w, 2])
        fx, fy = inv_dt * (c * jx + s * jy), inv_dt * (-s * jx + c * jy)
        nx, ny = normals[w, i, 0], normals[w, i, 1]
        block[w, 6 + i] += fx * nx + fy * ny
        block[w, 6 + n + i] += -fx * ny + fy * nx
    return blew.any()


class BatchWorld:
    """``num_worlds`` copies of the simulated grasp (module docstring), stepped together.

    After every :meth:`step`, arrays over the worlds: ``pose_error`` (N, 3)
    ``(dx, dy, dphi)`` from the initial pose [m, m, rad], ``velocity`` (N, 3)
    ``(vx, vy, omega)``, ``contact_normal`` and ``contact_tangent`` (N, n)
    (measured, per finger [N]), ``blew_up`` (N,) and ``time`` (N,) [s]. Each
    step makes new arrays, so earlier ones stay valid.
    """

    def __init__(
        self,
        num_worlds: int = 1,
        grasp: str | Grasp = "paper",
        scale: float = 0.04,
        mass: float = OBJECT_MASS,
        mu: float = 0.4,
        gravity: float = 0.0,
        dt: float = DEFAULT_DT,
        substeps: int = DEFAULT_SUBSTEPS,
        iterations: int = 15,
    ):
        self._args = (num_worlds, grasp, scale, mass, mu, gravity, dt, substeps, iterations)
        self.num_worlds = whole("num_worlds", num_worlds, 1)
        self.scale = finite("scale", scale, positive=True)
        self.mass = finite("mass", mass, positive=True)
        self.mu = finite("mu", mu, minimum=0)
        self.gravity = finite("gravity", gravity)
        self.dt = finite("dt", dt, positive=True)
        self.substeps = whole("substeps", substeps, 1)
        self.iterations = whole("iterations", iterations, 1)
        source = presets.get(grasp) if isinstance(grasp, str) else grasp
        if not isinstance(source, Grasp) or source.dim != 2 or source.outline is None:
            raise ValueError(f"grasp must be a preset name or a planar Grasp with an outline, got {grasp!r}")
        self.outline, self.contact_points, self.normals = self._geometry(source)
        self.tangents = np.column_stack([-self.normals[:, 1], self.normals[:, 0]])
        self.n = len(self.normals)
        self.grasp = Grasp(
            tuple(Contact(p, n, self.mu) for p, n in zip(self.contact_points, self.normals)),
            name=source.name,
            outline=self.outline,
        )
        self.reach = float(np.linalg.norm(self.contact_points, axis=1).max())
        """largest distance of a contact from the centre of mass [m]"""
        self._centres = [tuple(c - n * FINGER_RADIUS) for c, n in zip(self.contact_points, self.normals)]
        N = self.num_worlds
        self.outlines = [self.outline] * N
        """each world's object outline [m] (``reset(grasps=...)`` changes it)"""
        self.world_points = np.tile(self.contact_points, (N, 1, 1))
        """each world's contact points (N, n, 2) [m], object frame"""
        self.world_normals = np.tile(self.normals, (N, 1, 1))
        """each world's inward contact normals (N, n, 2)"""
        self.spaces, self.bodies, self.fingers = [], [], []
        self._worlds = [self._build() for _ in range(self.num_worlds)]
        self._space_h = [_handle(w["space"]) for w in self._worlds]
        self._body_h = [_handle(w["body"]) for w in self._worlds]
        self._spring_h = [[_handle(s) for s in w["springs"]] for w in self._worlds]
        ids, owner = [], []
        for k, w in enumerate(self._worlds):
            ids.append(w["body"].id)
            owner.append((k, -1))
            for i, f in enumerate(w["fingers"]):
                ids.append(f.id)
                owner.append((k, i))
        order = np.argsort(np.array(ids, dtype=np.uint64))
        self._table = np.array(ids, dtype=np.uint64)[order]
        self._owner = np.array(owner, dtype=np.int64)[order]
        self._records = self.n + 2  # the object, the fingers and the static body, in that order
        pairs = N * (self.n + 1) * self.n // 2  # at most one arbiter per pair of shapes
        self._bodies_buf, self._bodies_data, self._states, _ = _reader(_BODY_FIELDS, 6 * N * self._records, 0)
        self._arbiters_buf, self._arbiters_data, self._impulses, self._ids = _reader(
            _ARBITER_FIELDS, 2 * pairs, 2 * pairs
        )
        self._all = np.arange(N)
        self._push = _ffi.new("cpVect *")  # the disturbance force of the world being stepped
        self._zero = _vect((0.0, 0.0))
        self._publish(np.zeros((N, 7 + 2 * self.n)))
        self.blew_up = np.zeros(N, dtype=bool)
        self._blown = False  # any world has blown up
        self.mus = np.full(N, self.mu)
        """world friction of each world (``reset(mu=...)`` changes it)"""
        self.masses = np.full(N, self.mass)
        """object mass of each world [kg] (``reset(mass=...)`` changes it)"""
        self.reset()

    def __reduce__(self):
        """Pickles as its arguments: an unpickled batch is new (every world reset)."""
        return (BatchWorld, self._args)

    @property
    def control_dt(self) -> float:
        """Duration of one control step [s]."""
        return self.dt * self.substeps

    def _publish(self, block: np.ndarray) -> None:
        """Make ``block`` (N, 7 + 2n), rows ``(pose error, velocity, contact
        normal, contact tangent, time)``, the state: the attributes are its views."""
        n = self.n
        self._block = block
        self.pose_error, self.velocity = block[:, 0:3], block[:, 3:6]
        self.contact_normal, self.contact_tangent = block[:, 6 : 6 + n], block[:, 6 + n : 6 + 2 * n]
        self.time = block[:, 6 + 2 * n]

    def _geometry(self, grasp: Grasp) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(outline, contact points, normals)`` of a planar grasp in metres
        about its centre (``scale`` metres per grasp unit)."""
        if not isinstance(grasp, Grasp) or grasp.dim != 2 or grasp.outline is None:
            raise ValueError(f"grasp must be a preset name or a planar Grasp with an outline, got {grasp!r}")
        centre = grasp.center
        outline = (grasp.outline - centre) * self.scale
        points = (np.array([c.position for c in grasp.contacts]) - centre) * self.scale
        return outline, points, np.array([c.normal for c in grasp.contacts])

    def _moment(self, mass: float, k: int = 0) -> float:
        """Moment of inertia of world ``k``'s uniform plate about its centre of mass [kg m^2]."""
        return pymunk.moment_for_poly(mass, [tuple(v) for v in self.outlines[k].tolist()])

    def _reshape(self, k: int, grasp: Grasp) -> None:
        """Give world ``k`` (its shapes and grooves out of its space) the
        object and finger placement of ``grasp``: the polygon's vertices, the
        grooves along the new normals, the springs' anchors and the fingers'
        resting places."""
        outline, points, normals = self._geometry(grasp)
        if len(points) != self.n:
            raise ValueError(f"grasps must have {self.n} contacts like the world's, got {len(points)}")
        w = self._worlds[k]
        box = w["keep"][0]
        box.unsafe_set_vertices([tuple(v) for v in outline.tolist()])
        self.outlines[k] = outline
        self.world_points[k], self.world_normals[k] = points, normals
        centres = points - normals * FINGER_RADIUS
        places = w["places"][:1]
        for i, ((cx, cy), (nx, ny)) in enumerate(zip(centres.tolist(), normals.tolist())):
            joint, static, finger, _, _, anchor = w["grooves"][i]
            a = (cx - nx * FINGER_TRAVEL, cy - ny * FINGER_TRAVEL)
            b = (cx + nx * FINGER_TRAVEL, cy + ny * FINGER_TRAVEL)
            w["grooves"][i] = (joint, static, finger, _vect(a), _vect(b), anchor)
            w["springs"][i].anchor_a = (cx - nx * SPRING_ANCHOR, cy - ny * SPRING_ANCHOR)
            places.append((finger, _vect((cx, cy))))
        w["places"] = places

    def _build(self) -> dict:
        """One world's space, bodies, shapes and constraints; :meth:`reset` (re)adds
        the shapes and constraints."""
        space = pymunk.Space()
        space.iterations = self.iterations
        space.gravity = (0.0, -self.gravity)
        space.collision_slop = 1e-5  # [m] overlap allowed before contacts push apart
        space.collision_persistence = PERSISTENCE
        vertices = [tuple(v) for v in self.outline.tolist()]
        body = pymunk.Body(self.mass, self._moment(self.mass))
        box = pymunk.Poly(body, vertices)
        box.friction = self.mu
        box.elasticity = 0.0
        fingers, discs = [], []
        for _ in range(self.n):
            f = pymunk.Body(FINGER_MASS, float("inf"))
            disc = pymunk.Circle(f, FINGER_RADIUS)
            disc.friction = (
                1.0  # pymunk multiplies the two shapes' coefficients: the box's mu is the contact's
            )
            disc.elasticity = 0.0
            fingers.append(f)
            discs.append(disc)
        space.add(body, *fingers)
        static = space.static_body
        grooves, springs, constraints = [], [], []
        for f, (cx, cy), (nx, ny) in zip(fingers, self._centres, self.normals.tolist()):
            a = (cx - nx * FINGER_TRAVEL, cy - ny * FINGER_TRAVEL)
            b = (cx + nx * FINGER_TRAVEL, cy + ny * FINGER_TRAVEL)
            groove = pymunk.GrooveJoint(static, f, a, b, (0, 0))
            anchor = (cx - nx * SPRING_ANCHOR, cy - ny * SPRING_ANCHOR)
            spring = pymunk.DampedSpring(static, f, anchor, (0, 0), SPRING_ANCHOR, SPRING_STIFFNESS, 0.0)
            joint = _ffi.cast("cpGrooveJoint *", _handle(groove))
            grooves.append((joint, _handle(static), _handle(f), _vect(a), _vect(b), _vect((0, 0))))
            springs.append(spring)
            constraints.append(groove)
        for (
            spring
        ) in springs:  # the springs stay (no state survives a step); reset re-adds the grooves after them
            _cp.cpSpaceAddConstraint(_handle(space), _handle(spring))
        # the shapes and the grooves go in (and out) through Chipmunk directly: see reset
        handles = [_handle(f) for f in fingers]
        self.spaces.append(space)
        self.bodies.append(body)
        self.fingers.append(fingers)
        return {
            "space": space,
            "body": body,
            "fingers": fingers,
            "static": static,
            "shapes": [_handle(box), *(_handle(d) for d in discs)],
            "constraints": [_handle(c) for c in constraints],
            "grooves": grooves,  # cpGrooveJointInit's arguments
            "springs": springs,
            "places": list(zip([_handle(body), *handles], map(_vect, [(0, 0), *self._centres]))),
            "added": False,
            "keep": (box, discs, constraints, springs),
        }

    def reset(self, mask=None, mu=None, mass=None, grasps=None) -> None:  # noqa: C901 - one pass per world
        """Put the worlds where ``mask`` (all by default; a boolean array or
        indices) back at rest in their initial pose, in exactly a new world's
        state, optionally with a new world friction ``mu`` and object
        ``mass`` (a number, or one per reset world; the moment of inertia
        follows: a uniform plate) and a new object and finger placement
        ``grasps`` (one planar :class:`graspgym.Grasp` with an outline and
        ``n`` contacts per reset world, in grasp units like the
        constructor's).

        A world's shapes and groove joints leave its space (no arbiter, so no
        warm-start impulse, survives), each body's bias velocity is cleared
        by a position update and its state set, the shape counter is rewound
        (so the shapes get their first ids again and the spatial index the
        same layout), the grooves are re-initialized in place (zero
        accumulated impulse), and everything is re-added in the first order
        (the springs, which keep no state, stay first)."""
        N = self.num_worlds
        idx = np.arange(N) if mask is None else np.arange(N)[np.asarray(mask)]
        dt = self.dt
        cp = _cp
        zero = self._zero
        mus, masses = _per_world(mu, len(idx)), _per_world(mass, len(idx))
        if mus is not None or masses is not None:
            self.mus, self.masses = self.mus.copy(), self.masses.copy()
        if grasps is not None and len(grasps) != len(idx):
            raise ValueError(f"grasps must hold one grasp per reset world ({len(idx)}), got {len(grasps)}")
        remove_shape, remove_constraint = cp.cpSpaceRemoveShape, cp.cpSpaceRemoveConstraint
        add_shape, add_constraint = cp.cpSpaceAddShape, cp.cpSpaceAddConstraint
        update, set_angle, set_position = cp.cpBodyUpdatePosition, cp.cpBodySetAngle, cp.cpBodySetPosition
        set_velocity, set_spin = cp.cpBodySetVelocity, cp.cpBodySetAngularVelocity
        set_force, set_torque, init_groove = cp.cpBodySetForce, cp.cpBodySetTorque, cp.cpGrooveJointInit
        blown = self.blew_up[idx].tolist()
        for j, k in enumerate(idx.tolist()):
            w = self._worlds[k]
            s = self._space_h[k]
            shapes, constraints = w["shapes"], w["constraints"]
            if w["added"]:
                for h in shapes:
                    remove_shape(s, h)
                for h in constraints:
                    remove_constraint(s, h)
            if mus is not None:  # arbiters take their friction from the shapes
                self.mus[k] = finite("mu", mus[j], minimum=0)
                cp.cpShapeSetFriction(shapes[0], self.mus[k])
            if grasps is not None:
                self._reshape(k, grasps[j])
            if masses is not None:
                self.masses[k] = finite("mass", masses[j], positive=True)
                cp.cpBodySetMass(self._body_h[k], self.masses[k])
            if masses is not None or grasps is not None:
                cp.cpBodySetMoment(self._body_h[k], self._moment(self.masses[k], k))
            places = w["places"]
            for h, p in places if blown[j] else places[:1]:  # every state variable
                update(h, dt)  # clears the bias velocities
                set_angle(h, 0.0)
                set_position(h, p)
                set_velocity(h, zero)
                set_spin(h, 0.0)
                set_force(h, zero)
                set_torque(h, 0.0)
            if not blown[j]:
                # finite fingers never turn (infinite moment: no spin, no bias spin) nor carry a
                # force (the springs push by impulses), and Chipmunk zeroes forces every step
                for h, p in places[1:]:
                    update(h, dt)
                    set_position(h, p)
                    set_velocity(h, zero)
            cp.cpSpaceSetShapeIDCounter(s, 0)
            for h in shapes:
                add_shape(s, h)
            for args in w["grooves"]:
                init_groove(*args)
            for h in constraints:
                add_constraint(s, h)
            cp.cpSpaceSetCurrentTimeStep(s, 0.0)  # a new space's: no warm start on the first step
            w["added"] = True
        if mask is None:
            self._publish(np.zeros_like(self._block))
            self.blew_up, self._blown = np.zeros_like(self.blew_up), False
        else:
            block, self.blew_up = self._block.copy(), self.blew_up.copy()
            block[idx], self.blew_up[idx] = 0.0, False
            self._publish(block)
            self._blown = bool(self.blew_up.any()) if self._blown else False

    # -- stepping ------------------------------------------------------------------
    def step(self, normal_forces, wrenches, active=None) -> None:
        """Advance one control step: world ``k``'s fingers push
        ``normal_forces[k]`` [N] (N, n) and the disturbance ``wrenches[k]``
        ``(fx, fy, mz)`` [N, N, N m] (N, 3) acts. Worlds that blew up, and
        those not ``active`` (a boolean mask, default all), stay put."""
        N, n, cp = self.num_worlds, self.n, _cp
        rest = (SPRING_ANCHOR + np.asarray(normal_forces, float).reshape(N, n) / SPRING_STIFFNESS).tolist()
        wrenches = np.asarray(wrenches, float).reshape(N, 3).tolist()
        if active is None:
            live = np.flatnonzero(~self.blew_up) if self._blown else self._all
        else:
            live = np.flatnonzero(~self.blew_up & np.asarray(active, bool))
        bbuf, abuf = self._bodies_buf, self._arbiters_buf
        bbuf.clear()
        abuf.clear()
        bdata, adata = self._bodies_data, self._arbiters_data
        set_rest, set_force, set_torque, step = (
            cp.cpDampedSpringSetRestLength,
            cp.cpBodySetForce,
            cp.cpBodySetTorque,
            cp.cpSpaceStep,
        )
        each_body, each_arbiter = cp.cpSpaceEachBody, cp.cpSpaceEachCachedArbiter
        dt, substeps = self.dt, range(self.substeps)
        space_h, body_h, spring_h, push = self._space_h, self._body_h, self._spring_h, self._push
        for k in live.tolist():
            for h, r in zip(spring_h[k], rest[k]):
                set_rest(h, r)
            push.x, push.y, mz = wrenches[k]
            force = push[0]  # a view of push: Chipmunk reads it without a conversion per call
            b, s = body_h[k], space_h[k]
            if mz:
                for _ in substeps:
                    set_force(b, force)
                    set_torque(b, mz)
                    step(s, dt)
            else:  # Chipmunk zeroes the torque after every step
                for _ in substeps:
                    set_force(b, force)
                    step(s, dt)
            each_body(s, _BODY_GET, bdata)
            each_arbiter(s, _ARBITER_GET, adata)
        block, blew = self._block.copy(), self.blew_up.copy()
        self._blown = _read_out(
            self._states, self._records, live, self._ids, self._impulses, _arbiter_pairs(abuf),
            self._table, self._owner, self.world_normals, 1.0 / dt, self.control_dt, block, blew,
        )  # fmt: skip
        self._publish(block)
        self.blew_up = blew


class WorldView:
    """World ``k`` of a :class:`BatchWorld`, read as one world: ``pose_error``,
    ``velocity``, ``contact_normal``, ``contact_tangent``, ``blew_up``,
    ``time``, ``mu``, ``mass``, ``moment``, ``grasp`` (at the world's
    friction), ``body`` and ``fingers`` (the pymunk bodies) and the batch's
    geometry (``outline``, ``contact_points``, ``normals``, ``tangents``,
    ``n``, ``reach``, ``scale``, ...)."""

    def __init__(self, batch: BatchWorld, k: int = 0):
        self._batch, self._k = batch, int(k)
        for name in ("scale", "gravity", "dt", "substeps", "iterations", "n"):
            setattr(self, name, getattr(batch, name))
        self.space, self.body, self.fingers = batch.spaces[k], batch.bodies[k], batch.fingers[k]
        self._grasp = None

    def __reduce__(self):
        """Pickles as its batch and row (the batch pickles as a new one: its worlds reset)."""
        return (WorldView, (self._batch, self._k))

    @property
    def batch(self) -> BatchWorld:
        """The :class:`BatchWorld` this world is row ``k`` of."""
        return self._batch

    @property
    def control_dt(self) -> float:
        """Duration of one control step [s]."""
        return self._batch.control_dt

    @property
    def mu(self) -> float:
        """World friction [-] (changed by resets with ``mu``)."""
        return float(self._batch.mus[self._k])

    @property
    def mass(self) -> float:
        """Object mass [kg] (changed by resets with ``mass``)."""
        return float(self._batch.masses[self._k])

    @property
    def outline(self) -> np.ndarray:
        """The object's outline [m], object frame."""
        return self._batch.outlines[self._k]

    @property
    def contact_points(self) -> np.ndarray:
        """Contact points (n, 2) [m], object frame."""
        return self._batch.world_points[self._k]

    @property
    def normals(self) -> np.ndarray:
        """Inward contact normals (n, 2)."""
        return self._batch.world_normals[self._k]

    @property
    def tangents(self) -> np.ndarray:
        """Contact tangents (n, 2): the normals turned a quarter counter-clockwise."""
        nrm = self.normals
        return np.column_stack([-nrm[:, 1], nrm[:, 0]])

    @property
    def reach(self) -> float:
        """Largest distance of a contact from the centre of mass [m]."""
        return float(np.linalg.norm(self.contact_points, axis=1).max())

    @property
    def grasp(self) -> Grasp:
        """The simulated geometry at the world's friction, in the object frame."""
        g, mu, pts = self._grasp, self.mu, self.contact_points
        if g is None or g.contacts[0].mu != mu or not np.array_equal(g.outline, self.outline):
            contacts = tuple(Contact(p, n, mu) for p, n in zip(pts, self.normals))
            self._grasp = Grasp(contacts, name=self._batch.grasp.name, outline=self.outline)
        return self._grasp

    @property
    def finger_mass(self) -> float:
        """Mass of each finger [kg] (``FINGER_MASS``; rotation locked, infinite moment)."""
        return float(self.fingers[0].mass)

    @property
    def moment(self) -> float:
        """Moment of inertia of the object about its centre of mass [kg m^2]."""
        return float(self.body.moment)

    pose_error = property(lambda self: self._batch.pose_error[self._k])
    velocity = property(lambda self: self._batch.velocity[self._k])
    contact_normal = property(lambda self: self._batch.contact_normal[self._k])
    contact_tangent = property(lambda self: self._batch.contact_tangent[self._k])
    blew_up = property(lambda self: bool(self._batch.blew_up[self._k]))
    time = property(lambda self: float(self._batch.time[self._k]))


class GraspWorld(WorldView):
    """One simulated grasp (see module docstring): a :class:`BatchWorld` of
    one, read through :class:`WorldView`, that it resets and steps."""

    def __init__(self, grasp: str | Grasp = "paper", **kwargs):
        self._args = (grasp, kwargs)
        super().__init__(BatchWorld(1, grasp, **kwargs), 0)

    def __reduce__(self):
        """Pickles as its arguments: an unpickled world is new (reset)."""
        return (_new_world, self._args)

    def reset(self, mu: float | None = None, mass: float | None = None) -> None:
        """Put the object and fingers back at rest in their initial pose,
        optionally with a new world friction ``mu`` and object ``mass`` (its
        moment of inertia follows: a uniform plate): a new world's state,
        bitwise, for the same ``mu`` and ``mass``."""
        self._batch.reset(mu=mu, mass=mass)

    def step(self, normal_forces: np.ndarray, wrench: np.ndarray) -> None:
        """Advance one control step with the fingers pushing ``normal_forces``
        [N] and the disturbance ``wrench`` ``(fx, fy, mz)`` [N, N, N m]."""
        self._batch.step(normal_forces, wrench)


def _new_world(grasp, kwargs) -> GraspWorld:
    return GraspWorld(grasp, **kwargs)

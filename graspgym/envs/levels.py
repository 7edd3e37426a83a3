"""Levels of ``graspgym/RandomGrasp-v0``: a deterministic object and grasp for
every level index, as Procgen's levels are.

Level ``k`` is drawn from its own generator, ``numpy.random.default_rng((k,
LEVEL_SALT))`` (PCG64 seeded through a ``SeedSequence``: the same numbers on
every machine), in this order:

1. the object, a convex polygon: ``V ~ U{3..8}`` vertices at sorted angles
   ``~ U[0, 2 pi)`` on the unit circle (convex by construction; the angles
   are redrawn while any gap exceeds ``MAX_GAP``, so no vertex is nearly
   flat), stretched along a random axis by ``a ~ U[1, 3]``, then scaled so
   that its diameter (largest vertex distance) is ``D ~ U[across]``
   (default 4 to 12 cm); redrawn while its aspect ratio, the diameter over
   the smallest width, exceeds ``MAX_ASPECT`` = 3;
2. the friction ``mu ~ U[mu_range]`` (default [0.3, 0.7]) and the mass ``m
   ~ U[mass_range]`` (default [0.2, 0.8] kg);
3. the grasp: ``n_fingers`` fingers on edges drawn uniformly among those at
   least ``2 CLEARANCE`` long (``CLEARANCE`` = 6 mm, more than a finger's
   radius: a finger touches only its own edge), each at a point ``~ U`` over
   the edge less ``CLEARANCE`` at either end, inward normals; redrawn until
   every two contacts are ``SEPARATION`` = 12 mm apart (the finger discs
   never touch) and the grasp has force closure with a Ferrari-Canny margin
   (the L1 epsilon of the grasp scaled to unit radius ``D / 2``, moments per
   unit radius) of at least ``MIN_EPSILON`` = 0.15, at most
   ``PLACEMENT_TRIES`` = 200 times per polygon; a polygon that admits none is
   redrawn (step 1), at most ``POLYGON_TRIES`` = 50 times. A level that
   cannot be drawn raises ``RuntimeError``: a grasp without force closure is
   never returned. The floor keeps the forces a level needs within reach:
   for the disturbances of ``RandomGrasp-v0`` (up to 1 N) the design optimum
   stays of the order of ``|w| / epsilon``.

The level's grasp is in metres with its centre at the polygon's area
centroid (the centre of mass of a uniform plate), contacts at the level's
friction.

The draws run in one compiled loop (:func:`_draw`) whose arithmetic is
specified to the bit, so a level is the same on every machine: IEEE 754
operations without contraction, a two-term product ``a_0 b_0 + a_1 b_1`` of
the matrix products as one fused multiply-add ``fma(a_1, b_1, a_0 b_0)``,
and sums in numpy's summation order (:func:`graspgym.forces.kernels.numpy_sum`); cosines and sines of
the vertex angles from the C library, as numpy takes them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from numba import njit, types
from numba.extending import intrinsic

from .. import checks
from ..forces.kernels import numpy_sum
from ..grasp import Contact, Grasp
from ..quality import hull_epsilon

__all__ = ["Level", "LevelSpec", "draw_level", "epsilon_of", "LEVEL_SALT", "MIN_EPSILON", "MAX_ACROSS"]

LEVEL_SALT = 0x6C6576656C  # mixes the level index into its generator's seed ("level")
MIN_EPSILON = 0.15  # Ferrari-Canny floor of a level's grasp (unit radius)
CLEARANCE = 0.006  # [m] least distance of a contact from its edge's ends
SEPARATION = 0.012  # [m] least distance between two contacts
MAX_ASPECT = 3.0  # largest diameter / smallest width of a level's polygon
MAX_GAP = 0.75 * math.pi  # [rad] largest angle between neighbouring vertices on the circle
PLACEMENT_TRIES = 200
POLYGON_TRIES = 50
MAX_ACROSS = 0.12  # [m] the largest diameter the default range allows
VERTICES = (3, 8)


@dataclass(frozen=True)
class LevelSpec:
    """What a level is drawn from (module docstring); validated."""

    n_fingers: int = 3
    across: tuple[float, float] = (0.04, MAX_ACROSS)  # [m] diameter range
    mu_range: tuple[float, float] = (0.3, 0.7)
    mass_range: tuple[float, float] = (0.2, 0.8)  # [kg]

    def __post_init__(self):
        object.__setattr__(self, "n_fingers", checks.whole("n_fingers", self.n_fingers, 2, maximum=5))
        for name, positive in (("across", True), ("mu_range", False), ("mass_range", True)):
            object.__setattr__(self, name, checks.value_range(name, getattr(self, name), positive=positive))


@dataclass(frozen=True)
class Level:
    """One drawn level: its index, grasp (metres, at its friction), friction,
    mass [kg], Ferrari-Canny margin, the draws it took, and its grasp's
    contact positions and unit inward normals (n, 2), read-only."""

    index: int
    grasp: Grasp
    mu: float
    mass: float
    epsilon: float
    tries: int
    points: np.ndarray = field(compare=False)  # the grasp's, as arrays: equal and hashed with it
    normals: np.ndarray = field(compare=False)

    @property
    def reach(self) -> float:
        """Largest distance of a contact from the centre of mass [m]."""
        return float(np.linalg.norm(self.points - self.grasp.center, axis=1).max())


@intrinsic
def _fma(typingctx, a, b, c):
    """``a b + c`` rounded once (IEEE 754 fused multiply-add: the same bits on
    every machine, hardware FMA or libm's)."""

    def codegen(context, builder, signature, args):
        return builder.fma(*args)

    return types.float64(types.float64, types.float64, types.float64), codegen


@njit(cache=True, inline="always")
def _dot2(a0, a1, b0, b1):
    """``a0 b0 + a1 b1`` as a 2-term matrix product rounds it: ``fma(a1, b1, a0 b0)``."""
    return _fma(a1, b1, a0 * b0)


@njit(cache=True)
def _matmul(A, B):
    """``A @ B`` for an inner dimension of 2, each entry :func:`_dot2`."""
    out = np.empty((A.shape[0], B.shape[1]))
    for i in range(A.shape[0]):
        for j in range(B.shape[1]):
            out[i, j] = _dot2(A[i, 0], A[i, 1], B[0, j], B[1, j])
    return out


@njit(cache=True)
def _diameter(P):
    """Largest distance between two vertices."""
    best = 0.0
    for i in range(P.shape[0]):
        for j in range(P.shape[0]):
            dx, dy = P[i, 0] - P[j, 0], P[i, 1] - P[j, 1]
            best = max(best, dx * dx + dy * dy)
    return math.sqrt(best)


@njit(cache=True)
def _centroid(P):
    """The area centroid of a counter-clockwise polygon (:func:`graspgym.presets.polygon_centroid`)."""
    V = P.shape[0]
    cross, cx, cy = np.empty(V), np.empty(V), np.empty(V)
    for i in range(V):
        j = (i + 1) % V
        cross[i] = P[i, 0] * P[j, 1] - P[j, 0] * P[i, 1]
    for i in range(V):
        j = (i + 1) % V
        cx[i] = (P[i, 0] + P[j, 0]) * cross[i]
        cy[i] = (P[i, 1] + P[j, 1]) * cross[i]
    six_area = 6 * (numpy_sum(cross) / 2)
    return np.array([numpy_sum(cx) / six_area, numpy_sum(cy) / six_area])


@njit(cache=True)
def _edge_normals(P):
    """Each edge's unit inward normal (V, 2) and length (V,) of a counter-clockwise polygon."""
    V = P.shape[0]
    normals, lengths = np.empty((V, 2)), np.empty(V)
    for i in range(V):
        j = (i + 1) % V
        ex, ey = P[j, 0] - P[i, 0], P[j, 1] - P[i, 1]
        lengths[i] = math.sqrt(ex * ex + ey * ey)
        normals[i, 0], normals[i, 1] = -ey / lengths[i], ex / lengths[i]
    return normals, lengths


@njit(cache=True)
def _polygon(rng, lo, hi):
    """A convex polygon (V, 2) counter-clockwise, and whether its aspect is within ``MAX_ASPECT``."""
    V = rng.integers(VERTICES[0], VERTICES[1] + 1)
    while True:
        angles = np.sort(rng.uniform(0.0, 2 * math.pi, V))
        widest = angles[0] + 2 * math.pi - angles[V - 1]
        for i in range(V - 1):
            widest = max(widest, angles[i + 1] - angles[i])
        if widest <= MAX_GAP:
            break
    P = np.empty((V, 2))
    for i in range(V):
        P[i, 0], P[i, 1] = np.cos(angles[i]), np.sin(angles[i])
    stretch = rng.uniform(1.0, 3.0)
    axis = rng.uniform(0.0, math.pi)
    c, s = math.cos(axis), math.sin(axis)
    R = np.array([[c, -s], [s, c]])
    S = np.array([[stretch, 0.0], [0.0, 1.0]])
    P = _matmul(_matmul(_matmul(P, R), S), R.T.copy())  # stretched along the direction `axis`
    P *= rng.uniform(lo, hi) / _diameter(P)
    normals, _ = _edge_normals(P)
    proj = _matmul(P, normals.T.copy())  # a convex polygon's width is attained along an edge normal
    narrowest = np.inf
    for j in range(V):
        narrowest = min(narrowest, proj[:, j].max() - proj[:, j].min())
    return P, _diameter(P) / narrowest <= MAX_ASPECT


@njit(cache=True)
def _wrenches(points, normals, mu, center, radius):
    """The primitive wrenches (2n, 3) of planar point contacts (:func:`epsilon_of`)."""
    n = points.shape[0]
    W = np.empty((2 * n, 3))
    for i in range(n):
        nx, ny = normals[i, 0], normals[i, 1]
        tx, ty = -ny, nx
        rx, ry = points[i, 0] - center[0], points[i, 1] - center[1]
        for row, sign in ((i, 1.0), (n + i, -1.0)):
            fx, fy = (nx + mu * tx, ny + mu * ty) if sign > 0 else (nx - mu * tx, ny - mu * ty)
            W[row, 0], W[row, 1] = fx, fy
            W[row, 2] = (rx * fy - ry * fx) / radius
    return W


@njit(cache=True)
def _draw(rng, n_fingers, across, mu_range, mass_range, min_epsilon, polygon_tries, placement_tries):  # noqa: C901 - one compiled rejection loop
    """The draws of one level (module docstring) from ``rng``: ``(P, edges,
    ts, mu, mass, epsilon, tries)``, the fingers sorted by ``(edge, t)``;
    ``P`` has no rows when no level was found."""
    tries = 0
    for _ in range(polygon_tries):
        P, fits = _polygon(rng, across[0], across[1])
        tries += 1
        if not fits:
            continue
        mu = rng.uniform(mu_range[0], mu_range[1])
        mass = rng.uniform(mass_range[0], mass_range[1])
        radius = 0.5 * _diameter(P)
        centre = _centroid(P)
        V = P.shape[0]
        normals, lengths = _edge_normals(P)
        eligible = np.flatnonzero(lengths >= 2 * CLEARANCE)
        for _ in range(placement_tries if len(eligible) else 0):
            tries += 1
            edges = eligible[rng.integers(0, len(eligible), n_fingers)]
            margin = CLEARANCE / lengths[edges]
            ts = margin + (1.0 - 2.0 * margin) * rng.random(n_fingers)
            for i in range(1, n_fingers):  # sorted by (edge, t)
                j = i
                while j and (edges[j - 1], ts[j - 1]) > (edges[j], ts[j]):
                    edges[j - 1], edges[j] = edges[j], edges[j - 1]
                    ts[j - 1], ts[j] = ts[j], ts[j - 1]
                    j -= 1
            points = np.empty((n_fingers, 2))
            for i in range(n_fingers):
                a, b = P[edges[i]], P[(edges[i] + 1) % V]
                points[i, 0] = a[0] + ts[i] * (b[0] - a[0])
                points[i, 1] = a[1] + ts[i] * (b[1] - a[1])
            apart = True
            for i in range(n_fingers):
                for j in range(i + 1, n_fingers):
                    dx, dy = points[i, 0] - points[j, 0], points[i, 1] - points[j, 1]
                    apart = apart and math.sqrt(dx * dx + dy * dy) >= SEPARATION
            if not apart:
                continue
            epsilon = hull_epsilon(_wrenches(points, normals[edges], mu, centre, radius))
            if epsilon >= min_epsilon:
                return P, edges, ts, mu, mass, epsilon, tries
    return np.empty((0, 2)), np.empty(0, np.int64), np.empty(0), 0.0, 0.0, 0.0, tries


def epsilon_of(
    points: np.ndarray, normals: np.ndarray, mu: float, center: np.ndarray, radius: float
) -> float:
    """:func:`graspgym.quality.ferrari_canny` of planar point contacts
    ``points`` with unit inward ``normals`` (n, 2) at friction ``mu``, about
    ``center``, all lengths over ``radius``: the hull of the primitive
    wrenches ``(n_i +- mu t_i, r_i x (n_i +- mu t_i))``."""
    points, normals = np.ascontiguousarray(points, float), np.ascontiguousarray(normals, float)
    center = np.ascontiguousarray(center, float)
    return float(hull_epsilon(_wrenches(points, normals, float(mu), center, float(radius))))


@lru_cache(maxsize=4096)
def draw_level(index: int, spec: LevelSpec = LevelSpec()) -> Level:
    """Level ``index`` under ``spec`` (module docstring); cached."""
    index = checks.whole("level", index, 0)
    rng = np.random.default_rng((index, LEVEL_SALT))
    P, edges, ts, mu, mass, epsilon, tries = _draw(
        rng, spec.n_fingers, spec.across, spec.mu_range, spec.mass_range,
        MIN_EPSILON, POLYGON_TRIES, PLACEMENT_TRIES,
    )  # fmt: skip
    if len(P):
        V, contacts = len(P), []
        for e, t in zip(edges.tolist(), ts.tolist()):  # presets.polygon's contacts, checked by construction
            a, d = P[e], P[(e + 1) % V] - P[e]
            contacts.append(Contact.planar(a + t * d, np.array((-d[1], d[0])), mu))
        grasp = Grasp.planar(tuple(contacts), _centroid(P), f"level {index}", P)  # checked by construction
        points, normals = np.array([c.position for c in contacts]), np.array([c.normal for c in contacts])
        points.setflags(write=False)
        normals.setflags(write=False)
        return Level(index, grasp, mu, mass, epsilon, tries, points, normals)
    raise RuntimeError(
        f"level {index}: no convex polygon with a force-closure grasp of {spec.n_fingers} fingers"
        f" (epsilon >= {MIN_EPSILON}) in {POLYGON_TRIES} polygons x {PLACEMENT_TRIES} placements"
    )

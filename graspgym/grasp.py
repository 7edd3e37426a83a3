"""Point contacts and the grasp matrix.

A contact force is written in its contact frame: a normal component ``f_n``
along the inward normal ``n`` and tangential components ``f_t`` along the
tangent basis ``T`` (one vector in the plane, two in space). The grasp matrix
maps the stacked local forces to the wrench they exert about the centre::

    G = [G_1 ... G_n],   G_i = [ R_i ; [p_i - c]_x R_i ],   R_i = [n_i  T_i]

so that ``G f`` is ``(Fx, Fy, Mz)`` in the plane (3 x 2n) or ``(F, M)`` in space
(6 x 3n). Equilibrium under an external wrench ``w`` is ``G f = -w``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from . import checks

__all__ = ["CONTACT_MODELS", "Contact", "Grasp", "grasp_matrix", "tangent_basis", "wrench_dim"]


def _vector(name: str, value, dims: tuple[int, ...] = (2, 3)) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 1 or arr.shape[0] not in dims:
        raise ValueError(
            f"{name} must be a vector with {' or '.join(map(str, dims))} components, got {value!r}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return arr


def tangent_basis(normal: np.ndarray) -> np.ndarray:
    """Tangent vectors as columns: the normal rotated +90 deg in the plane; in
    space an orthonormal pair ``(t1, t2)`` with ``t1 x t2 = n``."""
    if normal.shape[0] == 2:
        return np.array([[-normal[1]], [normal[0]]])
    helper = np.eye(3)[int(np.argmin(np.abs(normal)))]
    t1 = np.cross(normal, helper)
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(normal, t1)
    return np.column_stack([t1, t2])


CONTACT_MODELS: tuple[str, ...] = ("point", "frictionless", "soft")


@dataclass(frozen=True, eq=False)
class Contact:
    """A contact on the object.

    ``position`` and ``normal`` have 2 components (planar) or 3 (spatial); the
    normal points into the object and is normalized; ``mu`` is the static
    friction coefficient. ``model`` is ``point`` (point contact with
    friction), ``frictionless`` (``mu`` is then 0) or ``soft`` (a soft finger,
    spatial only: a point contact with friction that also transmits a moment
    ``m`` about its normal with ``|m| <= torsion * f_n``; ``torsion`` is a
    length).
    """

    position: np.ndarray
    normal: np.ndarray
    mu: float = 0.5
    model: str = "point"
    torsion: float = 0.0
    tangents: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        position = _vector("position", self.position)
        normal = _vector("normal", self.normal)
        if position.shape != normal.shape:
            raise ValueError(
                f"position and normal must have the same dimension, got "
                f"{position.shape[0]} and {normal.shape[0]}"
            )
        length = float(np.linalg.norm(normal))
        if length < 1e-12:
            raise ValueError(f"normal must be non-zero, got {self.normal!r}")
        mu = checks.finite("mu", self.mu, minimum=0)
        if self.model not in CONTACT_MODELS:
            raise ValueError(f"unknown contact model {self.model!r}; choose from {', '.join(CONTACT_MODELS)}")
        if self.model == "frictionless":
            mu = 0.0
        torsion = float(self.torsion)
        if self.model == "soft":
            if position.shape[0] != 3:
                raise ValueError(
                    "soft fingers need spatial contacts (their torsion axis, the normal, lies in the plane)"
                )
            if not np.isfinite(torsion) or torsion <= 0:
                raise ValueError(
                    f"a soft finger needs torsion > 0 (|m| <= torsion f_n), got {self.torsion!r}"
                )
        elif torsion != 0.0:
            raise ValueError(
                f"torsion applies to model='soft' only, got torsion={self.torsion!r} for {self.model!r}"
            )
        normal = normal / length
        position.setflags(write=False)
        normal.setflags(write=False)
        tangents = tangent_basis(normal)
        tangents.setflags(write=False)
        object.__setattr__(self, "position", position)
        object.__setattr__(self, "normal", normal)
        object.__setattr__(self, "mu", mu)
        object.__setattr__(self, "torsion", torsion)
        object.__setattr__(self, "tangents", tangents)

    @classmethod
    def planar(cls, position: np.ndarray, normal: np.ndarray, mu: float) -> Contact:
        """A planar point contact from finite float (2,) arrays, ``normal``
        non-zero and ``mu >= 0`` (the caller's guarantee; nothing is checked):
        the same contact as ``Contact(position, normal, mu)``, without its checks."""
        normal = normal / float(np.linalg.norm(normal))
        tangents = np.array([[-normal[1]], [normal[0]]])
        for a in (position, normal, tangents):
            a.setflags(write=False)
        c = object.__new__(cls)
        c.__dict__.update(
            position=position, normal=normal, mu=float(mu), model="point", torsion=0.0, tangents=tangents
        )
        return c

    def with_mu(self, mu: float) -> Contact:
        """``Contact(position, normal, mu, model, torsion)`` without re-checking
        the rest (a frictionless contact stays so)."""
        mu = 0.0 if self.model == "frictionless" else checks.finite("mu", mu, minimum=0)
        if self.dim == 2 and self.model == "point":
            return Contact.planar(self.position, self.normal, mu)  # normalized again, as __init__ does
        return Contact(self.position, self.normal, mu, self.model, self.torsion)

    @property
    def dim(self) -> int:
        """2 for a planar contact, 3 for a spatial one."""
        return int(self.position.shape[0])

    @property
    def soft(self) -> bool:
        return self.model == "soft"

    def key(self) -> tuple:
        return (*self.position.tolist(), *self.normal.tolist(), self.mu, self.model, self.torsion)


def wrench_dim(dim: int) -> int:
    """Wrench size for a space of ``dim`` dimensions: 3 in the plane, 6 in space."""
    return 3 if dim == 2 else 6


@dataclass(frozen=True, eq=False)
class Grasp:
    """Contacts on one rigid object; wrenches are taken about ``center``.

    ``outline`` optionally holds the object's convex outline (planar: vertices
    counter-clockwise), used to simulate and draw it.
    """

    contacts: tuple[Contact, ...]
    center: np.ndarray | None = None
    name: str = "grasp"
    outline: np.ndarray | None = None

    def __post_init__(self) -> None:
        contacts = tuple(self.contacts)
        if not contacts:
            raise ValueError("contacts must hold at least one Contact, got none")
        for i, c in enumerate(contacts):
            if not isinstance(c, Contact):
                raise ValueError(f"contacts[{i}] must be a Contact, got {c!r}")
        dims = {c.dim for c in contacts}
        if len(dims) != 1:
            raise ValueError(f"contacts mix planar and spatial points: dims {sorted(dims)}")
        dim = dims.pop()
        center = np.zeros(dim) if self.center is None else _vector("center", self.center, (dim,))
        center.setflags(write=False)
        object.__setattr__(self, "contacts", contacts)
        object.__setattr__(self, "center", center)
        if self.outline is not None:
            outline = np.asarray(self.outline, dtype=float)
            if (
                outline.ndim != 2
                or outline.shape[1] != dim
                or len(outline) < 3
                or not np.all(np.isfinite(outline))
            ):
                raise ValueError(
                    f"outline must be finite vertices of shape (V >= 3, {dim}), got {outline.shape}"
                )
            outline.setflags(write=False)
            object.__setattr__(self, "outline", outline)

    @classmethod
    def planar(cls, contacts: tuple, center: np.ndarray, name: str, outline: np.ndarray) -> Grasp:
        """A planar grasp from :meth:`Contact.planar` contacts, a float (2,)
        ``center`` and a finite float (V >= 3, 2) ``outline`` (the caller's
        guarantee; nothing is checked): the same grasp as ``Grasp(contacts,
        center, name, outline)``, without its checks."""
        for a in (center, outline):
            a.setflags(write=False)
        g = object.__new__(cls)
        g.__dict__.update(contacts=tuple(contacts), center=center, name=name, outline=outline)
        return g

    @property
    def dim(self) -> int:
        return self.contacts[0].dim

    @property
    def n(self) -> int:
        """Number of contacts."""
        return len(self.contacts)

    @property
    def n_tangent(self) -> int:
        """Tangential components per contact: 1 planar, 2 spatial."""
        return self.dim - 1

    @property
    def mu(self) -> np.ndarray:
        return np.array([c.mu for c in self.contacts])

    def key(self) -> tuple:
        """A hashable value that identifies the geometry (used to cache solvers)."""
        return (tuple(c.key() for c in self.contacts), tuple(self.center.tolist()))

    def grasp_matrix(self) -> np.ndarray:
        """The grasp matrix ``G`` (3 x 2n planar, 6 x 3n spatial), columns per
        contact ordered ``(f_n, f_t...)``."""
        return grasp_matrix(self)

    @property
    def soft(self) -> np.ndarray:
        """Indices of the soft-finger contacts."""
        return np.array([i for i, c in enumerate(self.contacts) if c.soft], dtype=int)

    def torsion_matrix(self) -> np.ndarray:
        """``G_m`` (6 x n_soft): the wrench ``(0, n_i)`` of a unit moment about
        each soft contact's normal; equilibrium is ``G f + G_m m = -w``."""
        cols = [np.concatenate([np.zeros(3), self.contacts[i].normal]) for i in self.soft]
        return np.array(cols).T if cols else np.zeros((wrench_dim(self.dim), 0))

    def normal_tangent_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """``(G_n, G_t)``: the columns of ``G`` acting on the normal components
        (m x n) and on the tangential ones (m x n k, contact-major)."""
        G = self.grasp_matrix()
        per = self.dim
        normal_cols = np.arange(self.n) * per
        tangent_cols = np.array([i * per + 1 + j for i in range(self.n) for j in range(per - 1)])
        return G[:, normal_cols], G[:, tangent_cols]

    def transformed(self, rotation: np.ndarray, translation: Sequence[float] | None = None) -> Grasp:
        """A rigidly moved copy (contacts and centre)."""
        R = np.asarray(rotation, dtype=float)
        t = np.zeros(self.dim) if translation is None else np.asarray(translation, dtype=float)
        return Grasp(
            tuple(Contact(R @ c.position + t, R @ c.normal, c.mu, c.model, c.torsion) for c in self.contacts),
            R @ self.center + t,
            self.name,
            None if self.outline is None else self.outline @ R.T + t,
        )

    def with_mu(self, mu: float) -> Grasp:
        """The same geometry with every friction coefficient set to ``mu``
        (frictionless contacts stay frictionless)."""
        return self._replaced(contacts=tuple(c.with_mu(mu) for c in self.contacts))

    def _replaced(self, **fields) -> Grasp:
        """A copy with ``fields`` (already valid) replaced, without the checks."""
        g = object.__new__(Grasp)
        g.__dict__.update(self.__dict__, **fields)
        return g

    def renamed(self, name: str) -> Grasp:
        return Grasp(self.contacts, self.center, name, self.outline)


def grasp_matrix(grasp: Grasp) -> np.ndarray:
    """Stack ``[R_i ; (p_i - c) x R_i]`` for every contact (see module docstring)."""
    if grasp.dim == 2:  # all contacts at once; the moment of v is r_x v_y - r_y v_x
        n = len(grasp.contacts)
        G = np.empty((3, n, 2))  # rows (x, y, moment), contacts, columns (normal, tangent)
        G[:2, :, 0] = np.array([c.normal for c in grasp.contacts]).T
        G[:2, :, 1] = np.array([c.tangents[:, 0] for c in grasp.contacts]).T
        r = (np.array([c.position for c in grasp.contacts]) - grasp.center).T
        G[2] = r[0, :, None] * G[1] - r[1, :, None] * G[0]
        return G.reshape(3, 2 * n)
    blocks = []
    for c in grasp.contacts:
        R = np.column_stack([c.normal, c.tangents])
        blocks.append(np.vstack([R, np.cross(c.position - grasp.center, R.T).T]))
    return np.hstack(blocks)

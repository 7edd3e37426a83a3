"""Certified piecewise-linear solution maps of small parametric QPs.

For the parametric program (``H`` positive semidefinite)::

    minimize    1/2 x' H x
    subject to  E x  = D_E p
                C x >= D_C p

fixing the active set ``A`` turns the KKT conditions into the linear system::

    [ H   -E'  -C_A' ] [x ]   [ 0     ]
    [ E    0    0    ] [l ] = [ D_E   ] p
    [ C_A  0    0    ] [v ]   [ D_C,A ]

whose (pseudo-)inverse gives ``x = Q_A p`` and ``v = N_A p``. The map is
optimal exactly on the polyhedral cone of parameters where the inactive
constraints hold and the multipliers are non-negative, ``T_A p >= 0``. A
:class:`RegionCache` stores the regions it has learned and answers a query by
one matrix product over all of them: a hit is certified optimal by the KKT
conditions themselves, so the cache can never return a wrong answer, only
miss. Regions are learned from an accurate solution of the full program.

Ill-conditioned systems make this certificate fragile, so the stored maps
are kept scale-free: the caller passes equations with rows of order one
(moment rows divided by the grasp's size), entries of ``Z`` below
``1e-15`` of their block's column are rounded to zero, a system whose
solution leaves a residual above ``1e-9`` of its terms is valid only where
that residual vanishes (its rows join the test), and every test row is
divided by its largest entry so that ``TOL`` is relative to the row, not to
the units of the parameters.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np

from .kernels import region_map, region_solve, region_solve_batch

__all__ = ["RegionCache", "TOL", "STRICT"]

TOL = 1e-11
"""Relative tolerance of the region tests (constraint slack and multipliers)."""
STRICT = 1e-6
"""Relative margin of :meth:`RegionCache.learn_strict`, far above an accurate solution's error."""
WELL_POSED = 1e-8
"""Least ratio of the smallest singular value of a KKT matrix to its largest (learn_strict)."""


@dataclass(frozen=True)
class _Region:
    active: frozenset
    Q: np.ndarray  # (nx, np): x = Q p
    T: np.ndarray  # (rows, np): valid where T p >= -TOL |p|


class RegionCache:
    """Learned regions of one parametric QP (see module docstring)."""

    def __init__(self, H, E, D_E, C, D_C, max_regions: int = 512):
        self.H, self.E, self.D_E, self.C, self.D_C = (
            np.ascontiguousarray(a, dtype=float) for a in (H, E, D_E, C, D_C)
        )
        self.nx = self.H.shape[0]
        self.max_regions = max_regions
        self._regions: list[_Region] = []
        self._known: dict[frozenset, _Region | None] = {}
        self._built: dict[frozenset, _Region] = {}  # shared with every copy: what _build has built
        self._posed: dict[frozenset, bool] = {}  # ... and whether each one's KKT matrix is well posed
        self.revision = 0
        """counts the changes to what the cache knows (its answers change only with it)"""
        self._T = np.zeros((0, self.D_E.shape[1]))
        self._starts = np.zeros(0, dtype=np.int64)
        self._ends = np.zeros(0, dtype=np.int64)
        self._Q = np.zeros((0, self.nx, self.D_E.shape[1]))

    def __len__(self) -> int:
        return len(self._regions)

    def copy(self) -> RegionCache:
        """An independent cache that knows what this one knows."""
        new = object.__new__(RegionCache)
        new.__dict__.update(self.__dict__)
        new._regions = list(self._regions)
        new._known = dict(self._known)
        return new

    # -- building -------------------------------------------------------------
    def region(self, active: frozenset) -> _Region | None:
        """The region of active set ``active`` (built once, ``None`` if empty)."""
        if active in self._known:
            return self._known[active]
        reg = self._known[active] = self._build(active)
        self.revision += 1
        return reg

    def _build(self, active: frozenset) -> _Region:
        """The region of active set ``active`` (module docstring), learning
        nothing: built once for the cache and all its copies (a region is a
        function of the program and ``active`` alone)."""
        reg = self._built.get(active)
        if reg is None:
            reg = self._built[active] = self._region_of(active)
        return reg

    def _region_of(self, active: frozenset) -> _Region:
        mask = np.zeros(self.C.shape[0], dtype=bool)
        mask[list(active)] = True
        Q, T, self._posed[active] = region_map(self.H, self.E, self.D_E, self.C, self.D_C, mask, WELL_POSED)
        return _Region(active, Q, T)

    def _insert(self, reg: _Region) -> None:
        if len(self._regions) >= self.max_regions:
            return
        self._regions.append(reg)
        self.revision += 1
        rows, start = reg.T.shape[0], self._T.shape[0]
        self._T = np.concatenate([self._T, reg.T])
        self._starts = np.append(self._starts, start)
        self._ends = np.append(self._ends, start + rows)
        self._Q = np.concatenate([self._Q, reg.Q[None]])

    @staticmethod
    def contains(reg: _Region, p: np.ndarray, tol: float = TOL) -> bool:
        scale = max(float(np.abs(p).max()), 1e-300)
        return bool(np.all(reg.T @ p >= -tol * scale))

    def learn(self, p: np.ndarray, x: np.ndarray, multipliers: np.ndarray, accept=None) -> np.ndarray | None:
        """Learn the region around an accurate solution ``(x, multipliers)`` of
        the program at ``p``; return the region's exact ``x`` or ``None``.
        ``accept(x)``, when given, must approve the region's answer at ``p``
        (a region it refuses is rejected for good)."""
        scale = max(float(np.abs(p).max()), float(np.abs(x).max(initial=0.0)), 1e-300)
        slack = self.C @ x - self.D_C @ p
        near = slack <= 1e-6 * scale
        strong = multipliers >= 1e-7 * scale
        candidates = [
            frozenset(np.flatnonzero(mask).tolist())
            for mask in (multipliers > slack, near, near & strong, near | strong)
        ]
        base = sorted(candidates[1])  # degenerate points: try faces of the near-active set
        for drop in (1, 2):
            candidates += [frozenset(base) - set(c) for c in combinations(base, drop)]
        for active in dict.fromkeys(candidates):
            reg = self.region(active)
            if reg is not None and self.contains(reg, p, 1e-9):
                if accept is not None and not accept(reg.Q @ p):
                    self.reject(active)
                    continue
                if reg not in self._regions:
                    self._insert(reg)
                # learned within the interior point's accuracy; exact only inside at TOL
                return reg.Q @ p if self.contains(reg, p) else None
        return None

    def learn_strict(self, p: np.ndarray, active: frozenset, accept=None) -> np.ndarray | None:
        """Learn the region of ``active`` if ``p`` lies inside it by ``STRICT``
        and return its exact ``x``; ``None``, learning nothing, otherwise.

        Inside by ``STRICT`` means every test row (inactive slack, multiplier)
        is at least ``STRICT`` times ``max |p|`` times the row's largest
        entry, and the KKT matrix is well posed (its singular values within
        ``WELL_POSED`` of its largest: the active rows with ``E`` linearly
        independent and ``x`` unique): then ``x`` is the optimum, with strict
        complementarity and unique multipliers,
        ``active`` is the active set of every optimum, and an accurate
        solution at ``p`` gives :meth:`learn` this region first (its first
        candidate, multipliers above slacks); what the cache learns here is
        what :meth:`learn` learns there. ``accept`` as in :meth:`learn`."""
        scale = float(np.abs(p).max())
        reg = self._known[active] if active in self._known else self._build(active)
        if reg is None or scale == 0.0:
            return None
        widest = np.abs(reg.T).max(axis=1)
        if not (np.all(widest > 0.0) and np.all(reg.T @ p >= STRICT * scale * widest)):
            return None
        if not self._posed[active]:
            return None
        x = reg.Q @ p
        if accept is not None and not accept(x):
            return None  # learn rejects it for good on the way to its next candidate
        if active not in self._known:
            self._known[active] = reg
            self.revision += 1
        if reg not in self._regions:
            self._insert(reg)
        return x

    def learn_iterate(self, p: np.ndarray, s: float, x, z, slack, accept=None) -> np.ndarray | None:
        """Learn from an interior point's iterate at ``p`` of the program
        scaled by ``1 / s`` (``x``, multipliers ``z`` and ``slack`` of the
        rows, all over ``s``): the region of its active set (multipliers
        above slacks) if :meth:`learn_strict` takes it, else :meth:`learn`'s
        candidates from the iterate; the region's exact ``x`` or ``None``."""
        x_new = self.learn_strict(p, frozenset(np.flatnonzero(z > slack).tolist()), accept)
        return x_new if x_new is not None else self.learn(p, s * x, s * z, accept)

    def reject(self, active: frozenset) -> None:
        """Forget the region of ``active`` for good (its answer failed the caller's check)."""
        self._known[active] = None
        self.revision += 1
        keep = [r for r in self._regions if r.active != active]
        if len(keep) != len(self._regions):
            self._regions, self._T = [], np.zeros((0, self.D_E.shape[1]))
            self._Q = np.zeros((0, self.nx, self.D_E.shape[1]))
            self._starts = self._ends = np.zeros(0, dtype=np.int64)
            for r in keep:
                self._insert(r)

    # -- querying ---------------------------------------------------------------
    def lookup(self, p: np.ndarray) -> np.ndarray | None:
        """Certified solution at ``p`` from a learned region, or ``None``."""
        if not self._regions:
            return None
        x = np.empty(self.nx)
        return x if region_solve(self._T, self._starts, self._ends, self._Q, p, TOL, x) >= 0 else None

    def lookup_batch(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Solutions ``X`` (N, nx) for parameters ``P`` (N, np) and a hit mask."""
        N = P.shape[0]
        X = np.full((N, self.nx), np.nan)
        if not self._regions or N == 0:
            return X, np.zeros(N, dtype=bool)
        r = region_solve_batch(self._T, self._starts, self._ends, self._Q, np.ascontiguousarray(P), TOL, X)
        return X, r >= 0

"""Exact entropy-criterion solutions by active-set Newton.

With the set ``A`` of friction-cone sides at their limit fixed, the entropy
program is smooth and equality constrained::

    minimize  sum_i phi(f_n,i / f_ref),   phi(u) = u log u - u + 1
    s.t.      E x = b,  C_A x = 0

Parametrize its feasible set as ``x = Q b + X y`` (``X`` spans the null space
directions that move ``f_n``), so ``u = a + B y``, and run Newton on ``y``
(``grad = B' log u``, ``hess = B' diag(1/u) B``) from the minimizer of the
quadratic model ``sum (u - 1)^2 / 2``. ``phi`` is continued quadratically
below ``eps`` so that every iterate is defined; a solution with all ``u > eps``
is a solution of the true program. The active set is then corrected
(primal-dual active-set rule: add violated cone sides, drop sides with negative
multipliers) until the KKT conditions hold. The iteration starts from the
active set of the nearest parameter solved before, so after a short warm-up
one Newton solve is the rule.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np

from .kernels import (
    FACE_NO_SOLUTION,
    entropy_active_set_batch,
    entropy_face,
    entropy_work,
    nearest,
    nearest_batch,
)
from .program import ForceProgram

__all__ = ["EntropyActiveSet"]

_TOL = 1e-10  # relative KKT tolerance
_MEMORY = 1024  # remembered (parameter, active set) pairs for the first guess
_EPS = np.array([1e-3, 1e-6, 1e-9, 1e-12])  # quadratic continuation thresholds, tried in turn
_MAX_PACKED = 729  # faces packed for the batch iteration (3^6: six planar contacts)


@dataclass(frozen=True)
class _Face:
    Q: np.ndarray  # (nx, m): particular solution x = Q p
    X: np.ndarray  # (nx, r): directions moving f_n
    a: np.ndarray  # (n, m): u = a p + B y
    B: np.ndarray  # (n, r)
    Bpinv: np.ndarray  # (r, n)
    Ci: np.ndarray  # inactive cone rows
    inactive: np.ndarray
    active: np.ndarray
    W: np.ndarray  # (|A|, n): cone multipliers v = W log(u) / f_ref (f_ref > 0: sign of W log u)
    consistency: np.ndarray  # rows that must vanish at p (rank-deficient faces)

    @property
    def arrays(self) -> tuple:
        """The face as :func:`graspgym.forces.kernels.entropy_face` takes it:
        stacks of one face, then ``(f, r, ci, wi)``."""
        stacks = tuple(v[None] for v in (self.a, self.B, self.Bpinv, self.Q, self.X, self.Ci, self.W))
        return (*stacks, 0, self.B.shape[1], self.Ci.shape[0], self.W.shape[0])


class EntropyActiveSet:
    """Entropy solutions for one planar program (see module docstring)."""

    def __init__(self, program: ForceProgram, f_ref: float = 1.0):
        self.program = program
        self.f_ref = f_ref
        self._faces: dict[frozenset, _Face | None] = {}
        self._contact_of_row = self._row_contacts()
        self._seen_p = np.zeros((_MEMORY, program.m))
        self._seen_face: list[frozenset] = []
        self._seen_mask = np.zeros(_MEMORY, dtype=np.int64)  # the same active sets as bit masks
        self._next = 0
        self._packed = None
        self._work = entropy_work(program.n, program.nx)

    def copy(self) -> EntropyActiveSet:
        """An independent solver that knows the faces and guesses of this one."""
        new = object.__new__(EntropyActiveSet)
        new.__dict__.update(self.__dict__)
        new._faces = dict(self._faces)
        new._seen_p = self._seen_p.copy()
        new._seen_face = list(self._seen_face)
        new._seen_mask = self._seen_mask.copy()
        return new

    def _row_contacts(self) -> np.ndarray:
        C = self.program.C
        return np.argmax(np.abs(C[:, : self.program.n]), axis=1) if C.size else np.zeros(0, int)

    def face(self, active: frozenset) -> _Face | None:
        if active in self._faces:
            return self._faces[active]
        pr = self.program
        n, m, me = pr.n, pr.m, pr.E.shape[0]
        act = np.array(sorted(active), dtype=np.intp)
        inactive = np.setdiff1d(np.arange(pr.C.shape[0]), act)
        r_E = pr.units()[0]  # rows of order one, parameter p_s = r p: the length unit drops out
        M = np.vstack([pr.E * r_E[:, None], pr.C[act]])
        R = np.zeros((M.shape[0], m))
        R[:m] = np.eye(m)
        Minv = np.linalg.pinv(M, rcond=1e-12)
        Q = Minv @ R
        _, s, Vt = np.linalg.svd(M)
        rank = int(np.sum(s > 1e-10 * s[0]))
        N = Vt[rank:].T
        U, sb, Vb = np.linalg.svd(N[:n], full_matrices=False)
        r = int(np.sum(sb > 1e-10)) if sb.size else 0
        X = N @ Vb[:r].T
        B = (U[:, :r] * sb[:r]) / self.f_ref
        consistency = M @ Q - R
        c = np.ascontiguousarray
        face = _Face(
            Q=c(Q),
            X=c(X),
            a=c(Q[:n] / self.f_ref),
            B=c(B),
            Bpinv=c(np.linalg.pinv(B)) if r else np.zeros((0, n)),
            Ci=c(pr.C[inactive]),
            inactive=inactive,
            active=act,
            W=c(Minv.T[me:, :n]),  # v = W log(u) / f_ref; the test needs only the sign
            consistency=consistency if np.abs(consistency).max() > 1e-9 else np.zeros((0, m)),
        )
        self._faces[active] = face
        return face

    def solve_on(self, active: frozenset, p: np.ndarray) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
        """Newton on one face: ``(x or None, violated inactive rows, active rows with v < 0)``."""
        face = self.face(active)
        none = np.zeros(0, dtype=np.intp)
        if face.consistency.size:
            scale = max(float(np.abs(p).max()), 1e-300)
            if np.abs(face.consistency @ p).max() > 1e-9 * scale:
                return None, none, none
        x = np.empty(self.program.nx)
        violated = np.zeros(face.Ci.shape[0], dtype=np.bool_)
        negative = np.zeros(face.W.shape[0], dtype=np.bool_)
        code = entropy_face(
            *face.arrays,
            p[None],
            0,
            self.f_ref,
            _EPS,
            _TOL,
            x,
            violated,
            negative,
            *self._work,
        )
        if code == FACE_NO_SOLUTION:
            return None, none, none
        return x, face.inactive[violated], face.active[negative]

    def solve(self, p: np.ndarray, start: frozenset | None = None) -> np.ndarray | None:
        """The certified entropy solution at ``p = r (-w)`` (moment rows / L), or ``None`` (use the
        interior-point path)."""
        remember_any = start is not None  # a start from elsewhere: the nearest guess failed here
        if start is None:
            i = nearest(self._seen_p, len(self._seen_face), p)
            start = self._seen_face[i] if i >= 0 else frozenset()
        active = guess = start
        seen = set()
        rows = self._contact_of_row
        for _ in range(3 * self.program.n + 3):
            seen.add(active)
            x, violated, negative = self.solve_on(active, p)
            if x is None:
                return None
            if violated.size == 0 and negative.size == 0:
                if active != guess or remember_any:
                    self._remember(p, active)
                return x
            new = set(active) - set(negative.tolist())
            for row in violated.tolist():
                if self.program.k == 1:  # a planar contact slips one way at a time
                    new = {r for r in new if rows[r] != rows[row]}
                new.add(row)
            active = frozenset(new)
            if active in seen:
                return None
        return None

    def _pack(self):
        """Every face with at most one cone side active per contact, packed in
        padded arrays for :func:`graspgym.forces.kernels.entropy_active_set_batch`,
        with the active set of each face's bit mask (built once and shared by
        copies; ``None`` when there are too many)."""
        if self._packed is not None:
            return self._packed or None
        pr = self.program
        rows = self._contact_of_row
        choices = [[None, *np.flatnonzero(rows == i).tolist()] for i in range(pr.n)]
        if pr.C.shape[0] > 62 or np.prod([len(c) for c in choices]) > _MAX_PACKED:
            self._packed = False
            return None
        sets = [frozenset(r for r in combo if r is not None) for combo in product(*choices)]
        faces = [self.face(a) for a in sets]
        F, n, m, nx = len(faces), pr.n, pr.m, pr.nx
        rmax = max(f.B.shape[1] for f in faces)
        cmax = max(max(len(f.inactive), len(f.active)) for f in faces)
        packed = {
            "A": np.zeros((F, n, m)),
            "B": np.zeros((F, n, rmax)),
            "Bpinv": np.zeros((F, rmax, n)),
            "Q": np.zeros((F, nx, m)),
            "X": np.zeros((F, nx, rmax)),
            "Ci": np.zeros((F, cmax, nx)),
            "W": np.zeros((F, cmax, n)),
            "r": np.array([f.B.shape[1] for f in faces], dtype=np.int64),
            "nci": np.array([len(f.inactive) for f in faces], dtype=np.int64),
            "nw": np.array([len(f.active) for f in faces], dtype=np.int64),
            "inactive": np.zeros((F, cmax), dtype=np.int64),
            "active": np.zeros((F, cmax), dtype=np.int64),
            "usable": np.array([f.consistency.size == 0 for f in faces]),
            "face_of": np.full(1 << pr.C.shape[0], -1, dtype=np.int64),
            "contact": rows.astype(np.int64),
            "set_of": {sum(1 << r for r in a): a for a in sets},  # bit mask -> active set
        }
        for k, (a, f) in enumerate(zip(sets, faces)):
            r, ci, wi = f.B.shape[1], len(f.inactive), len(f.active)
            packed["A"][k], packed["Q"][k] = f.a, f.Q
            packed["B"][k, :, :r], packed["Bpinv"][k, :r, :], packed["X"][k, :, :r] = f.B, f.Bpinv, f.X
            packed["Ci"][k, :ci], packed["W"][k, :wi] = f.Ci, f.W
            packed["inactive"][k, :ci], packed["active"][k, :wi] = f.inactive, f.active
            packed["face_of"][sum(1 << r for r in a)] = k
        self._packed = packed
        return packed

    def solve_batch(
        self, P: np.ndarray, learn: bool = False, iterate: bool = True
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`solve` for the rows of ``P`` in one compiled call: ``(X,
        ok)``, row ``X[k]`` bitwise what :meth:`solve` gives where ``ok`` (the
        answer is the final face's Newton solution, whichever face the
        iteration started from); rows not ``ok`` need :meth:`solve` (which
        may need the interior point). ``learn`` remembers the final faces as
        :meth:`solve` does. ``iterate=False`` accepts only rows whose guessed
        face is optimal: where several faces are (grasps whose tangential
        forces are not unique), the answer then does not depend on how the
        iteration would walk."""
        N, nx = P.shape[0], self.program.nx
        X = np.full((N, nx), np.nan)
        packed = self._pack()
        if packed is None or N == 0:
            return X, np.zeros(N, dtype=bool)
        P = np.ascontiguousarray(P, dtype=float)
        if self._seen_face:
            start = nearest_batch(self._seen_p, len(self._seen_face), P, self._seen_mask)
        else:
            start = np.zeros(N, dtype=np.int64)
        final = np.zeros(N, dtype=np.int64)
        k = packed
        codes = entropy_active_set_batch(
            k["A"], k["B"], k["Bpinv"], k["Q"], k["X"], k["Ci"], k["W"], k["r"], k["nci"], k["nw"],
            k["inactive"], k["active"], k["usable"], k["face_of"], k["contact"],
            self.program.k == 1, P, start, self.f_ref, _EPS, _TOL, 3 * self.program.n + 3 if iterate else 1,
            iterate, X, final,
        )  # fmt: skip
        ok = codes == 0
        if learn:
            set_of = k["set_of"]
            for i in np.flatnonzero(ok & (final != start)).tolist():
                self._remember(P[i], set_of[int(final[i])])
        return X, ok

    @property
    def revision(self) -> tuple[int, int]:
        """Changes with what answers depend on: the remembered guesses (and the built faces)."""
        return self._next, len(self._faces)

    def _remember(self, p: np.ndarray, active: frozenset) -> None:
        slot = self._next % _MEMORY
        self._seen_p[slot] = p
        self._seen_mask[slot] = sum(1 << r for r in active)
        if slot < len(self._seen_face):
            self._seen_face[slot] = active
        else:
            self._seen_face.append(active)
        self._next += 1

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

import numpy as np

from .kernels import entropy_face, entropy_face_batch, nearest, nearest_batch
from .program import ForceProgram

__all__ = ["EntropyActiveSet"]

_TOL = 1e-10  # relative KKT tolerance
_MEMORY = 1024  # remembered (parameter, active set) pairs for the first guess
_EPS = np.array([1e-3, 1e-6, 1e-9, 1e-12])  # quadratic continuation thresholds, tried in turn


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
        """The face as :func:`graspgym.forces.kernels.entropy_face` takes it."""
        return self.a, self.B, self.Bpinv, self.Q, self.X, self.Ci, self.W


class EntropyActiveSet:
    """Entropy solutions for one planar program (see module docstring)."""

    def __init__(self, program: ForceProgram, f_ref: float = 1.0):
        self.program = program
        self.f_ref = f_ref
        self._faces: dict[frozenset, _Face | None] = {}
        self._contact_of_row = self._row_contacts()
        self._seen_p = np.zeros((_MEMORY, program.m))
        self._seen_face: list[frozenset] = []
        self._next = 0

    def copy(self) -> EntropyActiveSet:
        """An independent solver that knows the faces and guesses of this one."""
        new = object.__new__(EntropyActiveSet)
        new.__dict__.update(self.__dict__)
        new._faces = dict(self._faces)
        new._seen_p = self._seen_p.copy()
        new._seen_face = list(self._seen_face)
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
            p,
            self.f_ref,
            _EPS,
            _TOL,
            x,
            violated,
            negative,
        )
        if code == 2:
            return None, none, none
        return x, face.inactive[violated], face.active[negative]

    def solve(self, p: np.ndarray, start: frozenset | None = None) -> np.ndarray | None:
        """The certified entropy solution at ``p = r (-w)`` (moment rows / L), or ``None`` (use the
        interior-point path)."""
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
                if active != guess:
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

    def solve_batch(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Solutions for the rows of ``P`` on their guessed faces, batched by
        face: ``(X, ok)``; rows not ``ok`` need :meth:`solve`."""
        N = P.shape[0]
        X = np.full((N, self.program.nx), np.nan)
        ok = np.zeros(N, dtype=bool)
        if not self._seen_face:
            return X, ok
        guess = nearest_batch(self._seen_p, len(self._seen_face), P)
        for g in np.unique(guess):
            face = self.face(self._seen_face[g])
            if face.consistency.size:
                continue
            rows = np.flatnonzero(guess == g)
            out = np.empty((len(rows), self.program.nx))
            codes = entropy_face_batch(
                *face.arrays,
                np.ascontiguousarray(P[rows]),
                self.f_ref,
                _EPS,
                _TOL,
                out,
            )
            good = codes == 0
            X[rows[good]] = out[good]
            ok[rows[good]] = True
        return X, ok

    def _remember(self, p: np.ndarray, active: frozenset) -> None:
        slot = self._next % _MEMORY
        self._seen_p[slot] = p
        if slot < len(self._seen_face):
            self._seen_face[slot] = active
        else:
            self._seen_face.append(active)
        self._next += 1

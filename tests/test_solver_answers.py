"""The solver's answers, pinned bitwise.

A fixed seeded set of wrenches goes through every planar preset and
criterion and a spatial preset (exact cones and pyramids), in sequences
that exercise learning: a fresh solver's single solves, then copies
(``solve_batch``, ``lookup_batch`` with ``checked_batch``, ``solve_cached``
over repeated wrenches), then the original's own batch. Each case's
answers (status, method, normal, tangential, torsion, objective,
violation, and the lookups' hits and rows) are hashed; a change to any bit
of them changes the hash. NaN is hashed as one value (its payload is no
answer).

The hashes depend on the numerical libraries' versions (Clarabel's
iterates, numba's and numpy's rounding); they are pinned with the
versions below and skipped, saying so, where those differ; per machine
kind (:func:`tests.pinning.machine`: BLAS chooses its kernels per
processor), the first for kinds :data:`KINDS` does not name.
``python -m tests.test_solver_answers`` prints the current hashes.
"""

from __future__ import annotations

import hashlib
import platform

import clarabel
import numba
import numpy as np
import pytest
import scipy

import graspgym as gg
from graspgym import presets
from graspgym.forces.solver import ForceSolver
from graspgym.objectives import OBJECTIVES

from .pinning import machine

VERSIONS = {
    "numpy": "2.4.6",
    "scipy": "1.17.1",
    "numba": "0.68.1",
    "clarabel": "0.11.1",
    "machine": "x86_64",
}

KINDS = (None, "82ce93f5a415fb08")  # machine kinds (tests.pinning.machine); None: any other
PINNED = {  # case: its hash on each kind, BLAS rounding otherwise on each
    ("paper", "norm", None): ("b3fce871df89f12f", "faad65236266c7b0"),
    ("paper", "minimax", None): ("0310f63556e70bfd", "f973512ccd8fd5c9"),
    ("paper", "entropy", None): ("48ad7c8d267f1cee", "e5e8753e14e48ba5"),
    ("two_finger", "norm", None): ("eeaa2033adcc56f2", "f75265a9ef844cfb"),
    ("two_finger", "minimax", None): ("12aaf38a1989ed02", "14d929f986310685"),
    ("two_finger", "entropy", None): ("e2b1ac3600654981", "6d3c404ada5d660e"),
    ("four_finger", "norm", None): ("35121a1241996d3b", "4b7964a65375cd2c"),
    ("four_finger", "minimax", None): ("1ca793cf5f39587d", "812573ed0bed5a18"),
    ("four_finger", "entropy", None): ("2097c333c18e97c6", "88cf895a26baee24"),
    ("mixed_planar", "norm", None): ("c645b90c1c478b25", "980bffe43fdf3252"),
    ("mixed_planar", "minimax", None): ("b18bcf6ac10de414", "bb7d82138c1e3168"),
    ("mixed_planar", "entropy", None): ("58f971dc66463238", "e346df3b1cd4dba2"),
    ("cube_four", "norm", None): ("a557d2e5ce30db41", "a557d2e5ce30db41"),
    ("cube_four", "minimax", None): ("bbe5ba1fd6a19caf", "bbe5ba1fd6a19caf"),
    ("cube_four", "entropy", None): ("a3d2619cb59a0bf8", "a3d2619cb59a0bf8"),
    ("cube_four", "norm", 6): ("06e6629a6192d86e", "06e6629a6192d86e"),
    ("cube_four", "minimax", 6): ("d9837f57b81f87fa", "d9837f57b81f87fa"),
    ("cube_four", "entropy", 6): ("74dab47578870fb2", "74dab47578870fb2"),
    ("soft_cube", "norm", None): ("b146cc38fa527552", "b146cc38fa527552"),
    ("soft_cube", "minimax", None): ("db34698258047ca6", "db34698258047ca6"),
    ("soft_cube", "entropy", None): ("cd0653efc18d0629", "ef060b9a40fe0475"),
    ("soft_cube", "norm", 6): ("10df7846f10e0dde", "10df7846f10e0dde"),
    ("soft_cube", "minimax", 6): ("47eeda21c2fd55a6", "47eeda21c2fd55a6"),
    ("soft_cube", "entropy", 6): ("636f39d1d23cb58b", "636f39d1d23cb58b"),
}
_KIND = KINDS.index(machine()) if machine() in KINDS else 0
EXPECTED = {case: hashes[_KIND] for case, hashes in PINNED.items()}


def _versions() -> dict:
    return {
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "numba": numba.__version__,
        "clarabel": clarabel.__version__,
        "machine": platform.machine(),
    }


PLANAR = ("paper", "two_finger", "four_finger", "mixed_planar")
CASES = [(name, objective, None) for name in PLANAR for objective in OBJECTIVES]
CASES += [
    (name, objective, edges)
    for name in ("cube_four", "soft_cube")
    for edges in (None, 6)
    for objective in OBJECTIVES
]


def _grasp(name: str) -> gg.Grasp:
    """A preset, or one of two grasps that reach the paths the presets do not:
    ``mixed_planar`` (a frictionless finger, loads it cannot hold: infeasible
    programs) and ``soft_cube`` (soft fingers: torsional moments)."""
    if name == "mixed_planar":
        return gg.Grasp(
            (
                gg.Contact((-1.0, 0.2), (1.0, 0.1), 0.3),
                gg.Contact((1.0, -0.4), (-1.0, 0.3), 0.0, "frictionless"),
                gg.Contact((0.1, 1.0), (0.0, -1.0), 0.6),
            )
        )
    if name == "soft_cube":
        return gg.Grasp(
            tuple(gg.Contact(c.position, c.normal, c.mu, "soft", 0.2) for c in presets.cube_four().contacts)
        )
    return presets.get(name)


def _wrenches(m: int, dim: int, seed: int, k: int) -> np.ndarray:
    """``k`` wrenches: unit-ish loads, a few scaled over many orders, a zero
    wrench, pure forces and pure moments."""
    rng = np.random.default_rng(seed)
    W = rng.normal(size=(k, m))
    W[:, dim:] *= 0.3
    W[1] = 0.0
    W[2, dim:] = 0.0  # pure force
    W[3, :dim] = 0.0  # pure moment
    W[4:8] *= np.array([1e-7, 1e-3, 1e3, 1e8])[:, None]
    return W


def _digest(h, *parts) -> None:
    for part in parts:
        if isinstance(part, str):
            h.update(part.encode() + b"\0")
        elif part is None:
            h.update(b"none\0")
        else:
            a = np.array(part, dtype=float)
            h.update(np.where(np.isnan(a), np.nan, a).tobytes() + str(a.shape).encode())


def _digest_single(h, sol) -> None:
    _digest(h, sol.status, sol.method, sol.normal, sol.tangential, sol.torsion, sol.objective, sol.violation)


def _digest_batch(h, b) -> None:
    _digest(h, *b.status.tolist(), b.normal, b.tangential, b.torsion, b.objective, b.violation)


def answers_hash(name: str, objective: str, cone_edges: int | None) -> str:
    grasp = _grasp(name)
    m = 3 if grasp.dim == 2 else 6
    k = 24 if grasp.dim == 2 else 12
    W1, W2, W3 = (_wrenches(m, grasp.dim, seed, k) for seed in (1, 2, 3))
    h = hashlib.sha256()
    solver = ForceSolver(grasp, objective, 1.0, cone_edges)
    for w in W1:  # a fresh solver learns
        _digest_single(h, solver.solve(w))
    _digest_batch(h, solver.copy().solve_batch(W2))  # a copy learns more in one batch
    copy = solver.copy()
    X, hit = copy.lookup_batch(W2)  # what the first solver knows, without learning
    _digest(h, hit.astype(float), X[hit], *copy.checked_batch(X[hit], W2[hit]))
    if grasp.dim == 2:
        _digest(h, str(solver.answers_for(copy)))
    cached, last, previous = solver.copy(), None, None
    for w in np.vstack([W3[:4], W3[:4], W3[3:5], W3[3:5]]):  # repeats: the cache answers
        sol, last = cached.solve_cached(w, last)
        _digest(h, str(sol is previous))
        _digest_single(h, sol)
        previous = sol
    _digest_batch(h, solver.solve_batch(W3))  # the original's own batch, after its copies
    singles = solver.copy()
    for w in W3:
        _digest_single(h, singles.solve(w))
    return h.hexdigest()[:16]


@pytest.mark.parametrize("name, objective, cone_edges", CASES)
def test_answers_are_pinned(name, objective, cone_edges):
    now = _versions()
    if now != VERSIONS:
        pytest.skip(f"the hashes are pinned with {VERSIONS}; installed: {now}")
    assert answers_hash(name, objective, cone_edges) == EXPECTED[(name, objective, cone_edges)]


if __name__ == "__main__":
    print(_versions())
    print(repr(machine()))
    for case in CASES:
        print(f"    {case!r}: {answers_hash(*case)!r},")

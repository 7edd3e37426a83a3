"""Clarabel's data as conic.py builds it: the same CSC arrays scipy makes,
built once per program, with the right-hand side stacked like the rows."""

import numpy as np
from scipy import sparse

from graspgym import presets
from graspgym.forces import conic
from graspgym.forces.program import ForceProgram


def test_csc_is_scipys_bit_for_bit():
    rng = np.random.default_rng(0)
    for _ in range(50):
        M = rng.normal(size=rng.integers(1, 9, 2)) * (rng.random(size=1) < 0.5)
        M[rng.random(M.shape) < 0.4] = 0.0
        M[rng.random(M.shape) < 0.1] = -0.0
        got, want = conic._csc(M), sparse.csc_matrix(M)
        assert got.shape == want.shape
        for attr in ("indptr", "indices", "data"):
            np.testing.assert_array_equal(getattr(got, attr), getattr(want, attr))


def test_matrices_are_built_once_and_rows_match_the_rhs():
    for name, objective in (
        ("paper", "norm"),
        ("paper", "minimax"),
        ("paper", "tangent"),
        ("cube_four", "norm"),
    ):
        program = ForceProgram.of(presets.get(name))
        P, q, A, cones = conic._matrices(program, objective, 1.0, None)
        assert conic._matrices(program, objective, 1.0, None)[2] is A
        b = np.arange(program.E.shape[0], dtype=float)
        fixed = np.ones(program.n) if objective == "tangent" else None
        rhs = conic._rhs(program, objective, b, None, fixed)
        assert A.shape[0] == len(rhs)
        np.testing.assert_array_equal(rhs[: len(b)], b)

"""The check every answer passes before it is called optimal.

With ``x_c`` the answer (``f_n`` clipped at 0), ``X_F`` its largest force
component and ``X_M`` its largest torsional moment, and for each row ``i`` of
the equilibrium ``E x = b`` or of the linear cone rows ``C x >= 0``
``s_i = sum_j |A_ij| X_j`` (``X_j`` the magnitude of column ``j``'s unit),
the answer passes when::

    |E_i x_c - b_i|          <= CHECK_RTOL (|b_i| + s_i) + CHECK_ATOL
    max(0, -C_i x_c)         <= CHECK_RTOL s_i + CHECK_ATOL
    ||f_t,j|| - mu_j f_n,j   <= CHECK_RTOL (1 + mu_j) X_F + CHECK_ATOL   (second-order cones)
    -f_n,j (before clipping) <= CHECK_RTOL X_F + CHECK_ATOL

so the test is invariant to the force and length units (moment rows carry
the lengths in ``|A_ij|``). Relative to the terms, it lets an answer whose
forces are 1e9 times the load leave the load unbalanced; so the answer must
also balance the applied wrench ``w = (F, M)``: with ``r_F`` and ``r_M`` the
residuals of the force and the moment rows of ``G f + w`` and ``L`` the
grasp's size (:attr:`ForceProgram.length`),::

    |r_F| <= BALANCE_RTOL W + CHECK_ATOL,   |r_M| <= (BALANCE_RTOL W + CHECK_ATOL) L,
    W = max(|F|, |M| / L)

each row group in its own units, against the wrench's size ``W`` (a force:
the moment part converted by ``L``). Each residual is bounded above by its
computed value plus its rounding, ``gamma (|b_i| + s_i)`` with ``gamma ~ (nx
+ 1) 2^-53``, so an answer that passes leaves at most 1e-6 of the wrench
unbalanced exactly, not only as computed (at forces 1e9 times the load the
rounding alone is some 1e-7 of it). Against ``|M|`` alone, a moment that is
zero up to rounding (``|M| << |F| L``) would fail on the rounding of the
forces' moments; ``W`` keeps the test at 1e-6 of the wrench either way. A
zero wrench has no size: its answers may leave ``CHECK_RTOL X_F`` unbalanced
in place of ``BALANCE_RTOL W`` (the rounding of forces that cancel, as
entropy's do; norm and minimax answer it with zero forces, exactly balanced).

It checks feasibility and balance, in O(rows x columns) flops fused with the
answer's finish (single and batch paths alike); optimality is what each path
certifies (KKT conditions of the region, the face or the polish; Clarabel's
gap). The answer's ``violation`` is the check's largest left side over
right side (a relative figure), or where the answer does not balance, the
larger of that and ``CHECK_RTOL`` times the residual over the allowed one
(above ``CHECK_RTOL`` then): ``violation <= CHECK_RTOL`` exactly when the
answer passes both, and optimal answers are those.
"""

from __future__ import annotations

import numpy as np

from ..objectives import code
from .kernels import finish_checked, finish_checked_batch
from .program import ForceProgram

__all__ = ["CHECK_RTOL", "CHECK_ATOL", "BALANCE_RTOL", "AnswerCheck"]

CHECK_RTOL = 1e-9
"""Relative tolerance of the answer check (module docstring)."""
CHECK_ATOL = 1e-300
"""Absolute floor of the answer check, in the wrench's units: it only lets
through answers whose every term underflows (``w = 0``), so it never masks
a violation at any scale the relative test resolves."""
BALANCE_RTOL = 1e-6
"""Largest share of the applied wrench an optimal answer may leave unbalanced (module docstring)."""


class AnswerCheck:
    """The check of one program and criterion (module docstring), with the
    answer's finish: ``f_n`` clipped at 0 and the criterion's value."""

    def __init__(self, program: ForceProgram, objective: str, f_ref: float):
        A, S, me, nf, soc, mu = program.check_arrays
        self._setup(
            program, program.n, (A, S, me, nf, soc, mu), program.grasp.dim, program.length, objective, f_ref
        )

    @classmethod
    def of_arrays(
        cls, arrays: tuple, n: int, dim: int, length: float, objective: str, f_ref: float
    ) -> AnswerCheck:
        """The check of a program given by ``arrays`` (:attr:`ForceProgram.check_arrays`),
        ``n`` contacts, the dimension ``dim`` and size ``length``, without the
        program (:attr:`program` is ``None``)."""
        check = object.__new__(cls)
        check._setup(None, n, arrays, dim, length, objective, f_ref)
        return check

    def _setup(self, program, n, arrays, dim, length, objective, f_ref) -> None:
        A, S, me, nf, soc, mu = arrays
        self.program = program
        self._n = n
        self._head = (nf, code(objective), f_ref)
        self._tail = (A, S, me, soc, mu, CHECK_RTOL, CHECK_ATOL, dim, length, BALANCE_RTOL)

    def finish(self, x: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, float, float]:
        """``(f_n, value, violation)`` of answer ``x`` at ``p = -w``."""
        return finish_checked(x, self._n, *self._head, p, *self._tail)

    def violation(self, x: np.ndarray, p: np.ndarray) -> float:
        """The relative violation of answer ``x`` at ``p = -w`` (NaN when ``x`` is not finite)."""
        return self.finish(x, p)[2]

    def batch(self, X: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(f_n (N, n), values (N,), violations (N,))`` of the rows of ``X`` at the rows of ``P = -W``."""
        return finish_checked_batch(
            np.ascontiguousarray(X), self._n, *self._head, np.ascontiguousarray(P), *self._tail
        )

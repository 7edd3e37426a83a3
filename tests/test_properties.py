"""Property-based tests of the solver over the domain of :mod:`tests.domain`
(1-8 contacts, friction 1e-9..50, positions over many orders of magnitude,
coincident and parallel contacts, point / frictionless / soft contacts in
the plane and in space, wrenches 1e-12..1e12):

* an ``optimal`` answer passes the documented check, evaluated here
  independently from the solution's public fields, and balances the applied
  wrench to ``BALANCE_RTOL`` of it, its residual evaluated exactly (rational
  arithmetic) — also on ill-conditioned grasps (friction near 1e-9, forces
  1e8-1e9 times the load), where a check relative to the terms alone passes
  answers that leave much of the load unbalanced;
* an ``inaccurate`` answer says so (violation above the tolerance, or NaN);
* ``infeasible`` agrees with the cvxpy reference on the dimensionless
  problem, or the reference's answer fails the check an optimal answer must
  pass (near-infeasible programs, balanced only by forces ~1e7 times the
  wrench to ~1e-8, are then infeasible to one and inaccurate to the other);
* batch and single answers agree;
* invalid input raises ``ValueError`` and nothing else.

Derandomized (fixed examples in CI), modest example counts, no deadline.
"""

from __future__ import annotations

import warnings
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import graspgym as gg
from graspgym.forces.solver import BALANCE_RTOL, CHECK_ATOL, CHECK_RTOL

from .domain import OBJECTIVES, RngSource, random_case, random_grasp, random_wrench
from .reference import feasible_forces

SETTINGS = dict(deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])


class HypothesisSource:
    """The domain's draws through hypothesis (so failures shrink)."""

    def __init__(self, data):
        self.data = data

    def integer(self, lo: int, hi: int) -> int:
        return self.data.draw(st.integers(lo, hi))

    def uniform(self, lo: float, hi: float) -> float:
        return self.data.draw(st.floats(lo, hi, allow_nan=False, allow_infinity=False))

    def choice(self, options):
        return self.data.draw(st.sampled_from(options))


def check_violation(grasp, wrench, normal, tangential, torsion) -> float:
    """The solver module's rule, from the solution's public fields (numpy,
    not the compiled kernel): the largest relative violation."""
    n, k = grasp.n, grasp.n_tangent
    fn = np.asarray(normal, float)
    ft = np.asarray(tangential, float).reshape(n, k)
    f = np.column_stack([fn, ft]).ravel()
    G = grasp.grasp_matrix()
    xf = np.abs(f).max()
    terms = np.abs(G).sum(axis=1) * xf
    r = G @ f + wrench
    if torsion is not None and len(torsion):
        Gm = grasp.torsion_matrix()
        r = r + Gm @ torsion
        terms = terms + np.abs(Gm).sum(axis=1) * np.abs(torsion).max()
        gamma = np.array([grasp.contacts[i].torsion for i in grasp.soft])
        over = np.abs(torsion) - gamma * fn[grasp.soft]
        soft_scale = gamma * xf + np.abs(torsion).max() + CHECK_ATOL / CHECK_RTOL
        torsion_worst = float(np.max(np.maximum(over, 0) / soft_scale, initial=0.0))
    else:
        torsion_worst = 0.0
    floor = CHECK_ATOL / CHECK_RTOL
    eq = np.max(np.abs(r) / (np.abs(wrench) + terms + floor))
    cone = np.max(np.maximum(np.linalg.norm(ft, axis=1) - grasp.mu * fn, 0) / ((1 + grasp.mu) * xf + floor))
    sign = np.max(np.maximum(-fn, 0)) / (xf + floor)
    return float(max(eq, cone, sign, torsion_worst))


def unbalance(grasp, wrench, normal, tangential, torsion) -> float:
    """How much of the applied wrench the forces leave unbalanced (the check
    module's rule), from the solution's public fields: ``max(|r_F|, |r_M| / L) /
    W``, ``W = max(|F|, |M| / L)``, the residual ``G f + G_m m + w`` in exact
    rational arithmetic; where ``W = 0``, over ``X_F CHECK_RTOL / BALANCE_RTOL``
    (the documented floor), so that ``<= BALANCE_RTOL`` is the rule either way."""
    d, n = grasp.dim, grasp.n
    fn = np.asarray(normal, float)
    f = np.column_stack([fn, np.asarray(tangential, float).reshape(n, -1)]).ravel()
    G, x = grasp.grasp_matrix(), f
    if torsion is not None and len(torsion):
        G, x = np.hstack([G, grasp.torsion_matrix()]), np.concatenate([f, torsion])
    r = [sum((Fraction(a) * Fraction(b) for a, b in zip(row, x)), Fraction(wi)) for row, wi in zip(G, wrench)]
    arms = np.array([c.position for c in grasp.contacts]) - grasp.center
    L = float(np.abs(arms).max()) or 1.0
    size = max(np.linalg.norm(wrench[:d]), np.linalg.norm(wrench[d:]) / L)
    if size == 0.0:
        size = float(np.abs(f).max(initial=0.0)) * CHECK_RTOL / BALANCE_RTOL
    left = max(float(sum(v * v for v in r[:d])) ** 0.5, float(sum(v * v for v in r[d:])) ** 0.5 / L)
    return left / size if size > 0 else (0.0 if left == 0 else np.inf)


def dimensionless(grasp, wrench):
    """The same program in units where max|w| = 1 and the grasp's size is 1."""
    arms = np.array([c.position for c in grasp.contacts]) - grasp.center
    L = float(np.abs(arms).max()) or 1.0
    s = float(np.abs(wrench).max()) or 1.0
    contacts = tuple(
        gg.Contact((c.position - grasp.center) / L, c.normal, c.mu, c.model, c.torsion / L)
        for c in grasp.contacts
    )
    w = np.asarray(wrench, float) / s
    w[grasp.dim :] /= L
    return gg.Grasp(contacts), w


def _solve(case):
    grasp, wrench, objective, f_ref, cone_edges = case
    return gg.solve_forces(grasp, wrench, objective, f_ref=f_ref, cone_edges=cone_edges)


@settings(max_examples=300, **SETTINGS)
@given(st.data())
def test_statuses_are_honest(data):
    case = random_case(HypothesisSource(data))
    grasp, wrench = case[:2]
    sol = _solve(case)
    assert sol.status in ("optimal", "inaccurate", "infeasible")
    if sol.status == "infeasible":
        assert np.all(np.isnan(sol.normal)) and sol.objective == np.inf
        return
    finite = np.all(np.isfinite(sol.normal))
    if sol.status == "optimal":
        assert finite and np.all(np.isfinite(sol.tangential))
        # the kernel and numpy round differently: a little room
        assert check_violation(grasp, wrench, sol.normal, sol.tangential, sol.torsion) <= 2 * CHECK_RTOL
        assert unbalance(grasp, wrench, sol.normal, sol.tangential, sol.torsion) <= BALANCE_RTOL * (1 + 1e-12)
        assert sol.violation <= CHECK_RTOL and sol.usable
    else:
        assert not sol.found and (np.isnan(sol.violation) or sol.violation > CHECK_RTOL)
        if finite and case[4] is None:  # the same figure up to |f_t| per component or as a norm
            v = check_violation(grasp, wrench, sol.normal, sol.tangential, sol.torsion)
            assert v <= 1.5 * sol.violation + 2 * CHECK_RTOL


@settings(max_examples=80, **SETTINGS)
@given(st.data())
def test_infeasible_agrees_with_the_reference(data):
    case = random_case(HypothesisSource(data))
    grasp, wrench, _, _, cone_edges = case
    sol = _solve(case)
    if sol.status != "infeasible" or cone_edges is not None:
        return  # pyramids are inner approximations: the exact-cone reference may be feasible
    g, w = dimensionless(grasp, wrench)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        status, fn, ft, torsion = feasible_forces(g, w)
    if status == "optimal":  # the reference balances w: not well enough to pass as optimal
        # (the kernel and numpy round differently: a factor 2 of room either way, as above)
        assert check_violation(g, w, fn, ft, torsion) > 0.5 * CHECK_RTOL


@settings(max_examples=25, **SETTINGS)
@given(st.data())
def test_batch_agrees_with_single(data):
    src = HypothesisSource(data)
    grasp, wrench, objective, f_ref, cone_edges = random_case(src)
    W = np.vstack([wrench, -wrench, 0.5 * wrench, np.roll(wrench, 1)])
    solver = gg.ForceSolver(grasp, objective, f_ref, cone_edges)
    batch = solver.solve_batch(W)
    single = [solver.solve(w) for w in W]
    for i, sol in enumerate(single):
        if sol.found and batch.status[i] == "optimal":
            scale = max(np.abs(sol.normal).max(), 1e-300)
            np.testing.assert_allclose(batch.normal[i], sol.normal, rtol=0, atol=1e-6 * scale)
        assert (batch.status[i] == "infeasible") == (sol.status == "infeasible") or "inaccurate" in (
            batch.status[i],
            sol.status,
        )
        if batch.status[i] == "optimal":
            g = batch[i]
            assert check_violation(grasp, W[i], g.normal, g.tangential, g.torsion) <= 2 * CHECK_RTOL


def ill_conditioned_grasp(src) -> gg.Grasp:
    """A grasp of the domain whose every friction coefficient is ``10^U(-9.5, -8)``
    (frictionless contacts stay so): loads carried by friction need normal
    forces 1e8-1e9 times the load."""
    grasp = random_grasp(src)
    contacts = tuple(
        gg.Contact(
            c.position, c.normal, 10 ** src.uniform(-9.5, -8.0) if c.mu > 0 else 0.0, c.model, c.torsion
        )
        for c in grasp.contacts
    )
    return gg.Grasp(contacts, grasp.center)


def ill_conditioned_wrenches(src, grasp, objective) -> tuple[np.ndarray, float]:
    """``(W (3, m), f_ref)``: three wrenches of the domain for ``grasp``; for
    entropy, whose forces are of order ``f_ref`` at small loads, of size
    ``f_ref 10^U(-10, -7)`` (forces 1e7-1e10 times the load)."""
    W = np.array([random_wrench(src, grasp) for _ in range(3)])
    if objective != "entropy":
        return W, 1.0
    f_ref = 10 ** src.uniform(-3.0, 3.0)
    for w in W:
        if w.any():
            w /= np.abs(w).max()  # first: a subnormal largest component must not overflow
            w *= f_ref * 10 ** src.uniform(-10.0, -7.0)
    return W, f_ref


def ill_conditioned_case(src):
    """``(grasp, wrench, objective, f_ref)`` of the ill-conditioned domain."""
    grasp = ill_conditioned_grasp(src)
    objective = src.choice(OBJECTIVES)
    W, f_ref = ill_conditioned_wrenches(src, grasp, objective)
    return grasp, W[0], objective, f_ref


def _assert_balanced_if_optimal(grasp, wrench, sol):
    if sol.found:
        u = unbalance(grasp, wrench, sol.normal, sol.tangential, sol.torsion)
        assert u <= BALANCE_RTOL * (1 + 1e-12), (u, sol.method)
    else:
        assert np.isnan(sol.violation) or sol.violation > CHECK_RTOL


@settings(max_examples=100, **SETTINGS)
@given(st.data())
def test_optimal_answers_balance_the_wrench_on_ill_conditioned_grasps(data):
    """Every criterion on one grasp, three wrenches each: single solves, then
    a batch of them (lookups once learned)."""
    src = HypothesisSource(data)
    grasp = ill_conditioned_grasp(src)
    for objective in OBJECTIVES:
        W, f_ref = ill_conditioned_wrenches(src, grasp, objective)
        solver = gg.ForceSolver(grasp, objective, f_ref)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for w in W:
                _assert_balanced_if_optimal(grasp, w, solver.solve(w))
            batch = solver.solve_batch(np.vstack([W, 0.5 * W]))
        for i in range(len(batch)):
            _assert_balanced_if_optimal(grasp, batch.wrench[i], batch[i])


def test_the_ill_conditioned_domain_reaches_huge_forces_and_the_balance_rule_matters():
    """Over a seeded sample: answers with forces 1e7 times the load or more
    occur; answers that pass the check relative to the terms but leave more
    than BALANCE_RTOL of the wrench unbalanced occur, and are inaccurate;
    the optimal ones balance."""
    rng = np.random.default_rng(1)
    huge = demoted = optimal = 0
    for _ in range(400):
        grasp, wrench, objective, f_ref = ill_conditioned_case(RngSource(rng))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sol = gg.solve_forces(grasp, wrench, objective, f_ref=f_ref)
        if sol.status == "infeasible" or not np.all(np.isfinite(sol.normal)):
            continue
        _assert_balanced_if_optimal(grasp, wrench, sol)
        optimal += sol.found
        L = float(np.abs(np.array([c.position for c in grasp.contacts]) - grasp.center).max()) or 1.0
        size = max(np.linalg.norm(wrench[: grasp.dim]), np.linalg.norm(wrench[grasp.dim :]) / L)
        huge += size > 0 and sol.normal.max() > 1e7 * size
        u = unbalance(grasp, wrench, sol.normal, sol.tangential, sol.torsion)
        terms_only = check_violation(grasp, wrench, sol.normal, sol.tangential, sol.torsion)
        demoted += not sol.found and terms_only <= 0.5 * CHECK_RTOL and u > BALANCE_RTOL
    assert huge >= 5 and demoted >= 2 and optimal >= 20, (huge, demoted, optimal)


BAD_NUMBERS = (np.nan, np.inf, -np.inf, -1.0, 0.0, 2.5, 1e400)


@settings(max_examples=120, **SETTINGS)
@given(st.data())
def test_invalid_input_raises_value_error_only(data):  # noqa: C901 - one case per kind of bad input
    src = HypothesisSource(data)
    grasp, wrench, objective, f_ref, cone_edges = random_case(src)
    bad = data.draw(st.sampled_from(BAD_NUMBERS))
    what = data.draw(
        st.sampled_from(
            ["wrench_value", "wrench_shape", "objective", "f_ref", "cone_edges", "mu", "normal", "position",
             "torsion", "model", "batch_shape", "batch_value", "grasp"]
        )
    )  # fmt: skip
    c0 = grasp.contacts[0]
    with pytest.raises(ValueError):
        if what == "wrench_value":
            w = wrench.copy()
            w[data.draw(st.integers(0, len(w) - 1))] = np.nan if np.isfinite(bad) else bad
            gg.solve_forces(grasp, w, objective)
        elif what == "wrench_shape":
            gg.solve_forces(grasp, np.append(wrench, 1.0)[: data.draw(st.sampled_from([2, 4, 7]))], objective)
        elif what == "objective":
            gg.solve_forces(grasp, wrench, data.draw(st.sampled_from(["l1", "", "Norm", "max"])))
        elif what == "f_ref":
            gg.solve_forces(grasp, wrench, "entropy", f_ref=bad if bad <= 0 or not np.isfinite(bad) else -bad)
        elif what == "cone_edges":
            gg.solve_forces(grasp, wrench, objective, cone_edges=data.draw(st.sampled_from([2, 2.5, 0, -3])))
        elif what == "mu":
            gg.Contact(c0.position, c0.normal, bad if not bad >= 0 or not np.isfinite(bad) else -1.0)
        elif what == "normal":
            gg.Contact(c0.position, np.zeros(grasp.dim) if np.isfinite(bad) else np.full(grasp.dim, bad))
        elif what == "position":
            gg.Contact(np.full(grasp.dim, np.nan), c0.normal)
        elif what == "torsion":
            gg.Contact(
                np.zeros(3), np.eye(3)[0], 0.5, "soft", bad if not bad > 0 or not np.isfinite(bad) else -bad
            )
        elif what == "model":
            gg.Contact(c0.position, c0.normal, 0.5, "sticky")
        elif what == "batch_shape":
            gg.solve_forces_batch(grasp, wrench, objective)
        elif what == "batch_value":
            gg.solve_forces_batch(grasp, np.vstack([wrench, np.full_like(wrench, np.nan)]), objective)
        else:
            gg.solve_forces(object(), wrench, objective)


@pytest.mark.parametrize("objective", ["norm", "minimax", "entropy"])
def test_a_subnormal_wrench_is_answered_not_raised(objective):
    """Hypothesis found it: a wrench of 5e-324 made the balance check's moment
    unit underflow to 0 (ZeroDivisionError in the compiled check)."""
    grasp = gg.Grasp((gg.Contact((-0.1, 0.0), (1.0, 0.0), 1e-9), gg.Contact((0.1, 0.0), (-1.0, 0.0), 1e-9)))
    sol = gg.solve_forces(grasp, np.array([0.0, 5e-324, 0.0]), objective)
    assert sol.status in ("optimal", "inaccurate", "infeasible")


@pytest.mark.parametrize("objective", ["norm", "minimax", "entropy"])
def test_a_point_like_feasible_set_is_not_called_infeasible(objective):
    """Hypothesis found it: one contact pushes straight against a wrench of
    1e10 N that six nearly frictionless contacts cannot help with, so the
    feasible set is one point; Clarabel's exponential cones certified it
    empty. The norm QP on the same constraints does not, so entropy is not
    ``infeasible`` (and the reference finds the point); norm and minimax,
    whose interior point leaves -4e-9 on the contacts that carry nothing,
    find the point exactly."""
    thin = [gg.Contact((0.0, 2.0), (0.0, -1.0), 1e-9) for _ in range(5)]
    contacts = thin[:3] + [gg.Contact((0.0, 2.0), (0.0, -1.0), model="frictionless")]
    grasp = gg.Grasp(tuple(contacts + [gg.Contact((1.0, 1.0), (-1.0, 0.0), 1e-9)] + thin[3:]), (0.0, 1.0))
    wrench = np.array([1e10, 0.0, 0.0])
    sol = gg.solve_forces(grasp, wrench, objective)
    assert sol.status != "infeasible"
    if objective != "entropy":  # the one point: the interior point's answer polished onto its vertex
        assert sol.status == "optimal"
        np.testing.assert_array_equal(sol.normal, [0.0, 0.0, 0.0, 0.0, 1e10, 0.0, 0.0])
    g, w = dimensionless(grasp, wrench)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert feasible_forces(g, w)[0] == "optimal"

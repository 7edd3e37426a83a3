"""The deferred planar norm solver answers bitwise as the solver it defers."""

from __future__ import annotations

import pickle
import runpy
from functools import partial
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import graspgym  # noqa: F401
from graspgym.envs.core import level_deferred, level_design_grasp, level_solver
from graspgym.envs.levels import LevelSpec
from graspgym.forces.deferred import DeferredNormSolver, planar_program
from graspgym.forces.paths.planar import parameter_scale, scaled_equilibrium
from graspgym.forces.paths.planar_norm import PlanarNorm
from graspgym.forces.solver import ForceSolver
from graspgym.forces.tangential import TangentialTieBreak

FIRST = 7 * 10**7  # levels no other test draws


def _pair(index: int, spec: LevelSpec, safety: float = 0.8):
    """A copy of a deferred solver and of the solver it defers, both having learned nothing."""
    deferred = level_deferred(index, spec, safety)
    assert deferred.revision == (0, 0)  # the cached prototype never learns: its copies do
    return deferred.copy(), level_solver(index, spec, "norm", safety).copy()


def _contacts(index: int, spec: LevelSpec, safety: float) -> tuple:
    """``(points, normals, center, mu)`` of level ``index``'s design grasp."""
    g = level_design_grasp(index, spec, safety)
    return (
        np.array([c.position for c in g.contacts]),
        np.array([c.normal for c in g.contacts]),
        g.center,
        g.contacts[0].mu,
    )


def _wrenches(rng, count: int) -> np.ndarray:
    """A first wrench, then ones near it (mostly in its region) and anywhere (mostly not)."""
    theta = rng.uniform(0, 2 * np.pi)
    first = rng.uniform(0.25, 1.0) * np.array([np.cos(theta), np.sin(theta), 0.0])
    near = first + rng.normal(0.0, 0.01, (count, 3)) * [1, 1, 0]
    far = rng.uniform(-1, 1, (count, 3)) * [1, 1, 0.02]
    mixed = np.where(rng.random((count, 1)) < 0.5, near, far)
    return np.vstack([first, first, mixed])


@pytest.mark.parametrize("n_fingers", [2, 3, 4])
def test_deferred_answers_and_revisions_are_the_real_solvers(n_fingers):
    spec = LevelSpec(n_fingers=n_fingers)
    rng = np.random.default_rng(n_fingers)
    deferred_kept = materialized = tie_breaks = 0
    for index in range(FIRST, FIRST + 60):
        deferred, real = _pair(index, spec)
        for k, w in enumerate(_wrenches(rng, 6)):
            if k == 2:  # the first wrench, twice
                deferred_kept += deferred._real is None
            before = (deferred.revision, real.revision)
            fn, value, usable = deferred.answer(w)
            sol = real.solve(w)
            assert np.array_equal(fn, sol.normal, equal_nan=True), (index, w)
            assert value == sol.objective or (np.isnan(value) and np.isnan(sol.objective))
            assert usable == sol.usable
            assert (deferred.revision != before[0]) == (real.revision != before[1]), (index, w)
        materialized += deferred._real is not None
        tie_breaks += real.tangential is not None
    if n_fingers <= 3:  # most levels answer without the solver, which is built where Clarabel answers
        assert deferred_kept > 30 and materialized < 20
    else:  # 4 tangential forces, 3 equations: every level has the tie-break, whose region, where a
        # contact carries no normal force, Clarabel's answer teaches more often than the interior point's
        assert tie_breaks == 60


def test_the_clarabel_fallback_builds_the_solver_and_hands_it_the_path():
    """A fresh solver answers a zero wrench with Clarabel (nothing learned,
    no interior point): the deferred solver builds the real one there, and
    every later answer and revision change is still the real solver's."""
    spec, rng = LevelSpec(), np.random.default_rng(9)
    for index in range(FIRST + 500, FIRST + 520):
        deferred, real = _pair(index, spec)
        for w in [np.zeros(3), *_wrenches(rng, 5)]:
            before = (deferred.revision, real.revision)
            fn, value, usable = deferred.answer(w)
            sol = real.solve(w)
            assert np.array_equal(fn, sol.normal) and value == sol.objective and usable == sol.usable
            assert (deferred.revision != before[0]) == (real.revision != before[1])
        assert deferred._real is not None


def test_planar_program_is_the_force_programs():
    spec = LevelSpec()
    for index in range(FIRST + 100, FIRST + 130):
        points, normals, center, mu = _contacts(index, spec, 1.0)
        E_s, C, scale, L, _, _, A, S = planar_program(points, normals, np.asarray(center), mu)
        program = level_solver(index, spec, "norm", 1.0).program
        assert np.array_equal(A[:3], program.E)
        assert np.array_equal(E_s, scaled_equilibrium(program)[0])
        assert np.array_equal(C, program.C)
        assert np.array_equal(scale, parameter_scale(program))
        assert L == program.length
        assert np.array_equal(A, program.check_arrays[0]) and np.array_equal(S, program.check_arrays[1])


def test_the_tie_break_is_deferred_where_the_solvers_has_one():
    """Where f_n leaves f_t free (rank-deficient tangential columns), the
    deferred solver has the tie-break the solver has, and nowhere else."""
    spec = LevelSpec()
    found = 0
    for index in range(FIRST + 200, FIRST + 400):
        deferred, real = _pair(index, spec)
        assert (deferred.tangential is None) == (real.tangential is None)
        found += real.tangential is not None
    assert found > 10


@pytest.mark.parametrize("n_fingers", [3, 4])
def test_a_contact_without_normal_force_gets_the_compiled_tie_break_clarabels(n_fingers):
    """Where the optimum leaves a contact without normal force, its cone
    pins ``f_t,i = 0``: the tie-break's interior point runs on the other
    contacts and learns the region Clarabel's answer teaches, or, where the
    equations fix the other forces, keeps the answer's ``f_t`` as Clarabel's
    path does. Either way its ``f_t`` is Clarabel's path's to the bit,
    balances the wrench and lies in the cones: always with three fingers,
    mostly with four (where Clarabel's answer may teach a region the interior point's does not)."""
    spec, rng, seen, compiled = LevelSpec(n_fingers=n_fingers), np.random.default_rng(4), 0, 0
    for index in range(FIRST + 700, FIRST + 1000):
        solver = level_solver(index, spec, "norm", 0.8).copy()
        if solver.tangential is None:
            continue
        for w in _wrenches(rng, 3):
            p = -w
            x, _ = solver.path.solve(p)
            n = solver.program.n
            if x is None or not (x[:n] <= 1e-9 * np.abs(x[:n]).max()).any():
                continue
            seen += 1
            tie = solver.tangential.copy()
            ft = tie.answer_compiled(p, x)
            if ft is None:  # Clarabel's to answer
                continue
            compiled += 1
            assert np.array_equal(tie.with_tangential(x, ft), solver.tangential.copy().answer_conic(p, x))
            fn, mu = x[:n], solver.program.C[0, 0]
            tol = 1e-10 * np.abs(x).max()  # the answer's rounding (on a cone's edge)
            assert np.all(np.abs(ft) <= mu * fn + tol), (np.abs(ft) - mu * fn, tol)
            np.testing.assert_allclose(solver.program.E @ np.concatenate([fn, ft]), p, atol=tol)
    assert seen >= 10 and compiled >= (seen if n_fingers == 3 else 0.8 * seen), (seen, compiled)


@pytest.mark.parametrize("n_fingers", [4, 5])
def test_the_tie_break_is_the_least_norm_tangential_forces(n_fingers):
    """Every answer's ``f_t`` is the least-norm one for its ``f_n`` (Clarabel's
    ``tangent`` program at tight tolerances, an independent solve), also where
    no region is learned and where the equations fix the forces."""
    from graspgym.forces.conic import solve_conic

    spec, rng, worst = LevelSpec(n_fingers=n_fingers), np.random.default_rng(n_fingers), 0.0
    for index in range(FIRST + 1000, FIRST + 1080):
        solver = level_solver(index, spec, "norm", 0.8).copy()
        for w in _wrenches(rng, 2):
            sol = solver.solve(w)
            if not sol.found:
                continue
            fn, ft = sol.normal, sol.tangential.ravel()
            ref = solve_conic(solver.program, solver.program.rhs(w), "tangent", fixed_normal=fn, tight=True)
            assert ref.ok, (index, w)
            gap = (np.linalg.norm(ft) - np.linalg.norm(ref.x[len(fn) :])) / np.abs(fn).max()
            worst = max(worst, gap)
            mu = solver.program.C[0, 0]  # the levels' one friction
            assert np.all(np.abs(ft) <= mu * fn + 1e-10 * max(1.0, fn.max())), (index, w)  # in the cones
    assert worst < 1e-6, worst


def test_a_reset_random_grasp_env_pickles():
    """The episodes' deferred solvers pickle (their build is a partial of a module function)."""
    env = gym.make("graspgym/RandomGrasp-v0").unwrapped
    first, _ = env.reset(seed=1)
    again, _ = pickle.loads(pickle.dumps(env)).reset(seed=1)
    np.testing.assert_array_equal(first, again)
    env.close()


def test_copies_learn_alone_and_a_built_one_copies_as_its_solver():
    spec, w = LevelSpec(), np.array([0.4, -0.3, 0.0])
    prototype = level_deferred(FIRST + 600, spec, 0.8)
    a = prototype.copy()
    a.answer(w)
    b = prototype.copy()
    assert a.revision != (0, 0) and b.revision == (0, 0) and prototype.revision == (0, 0)
    assert np.array_equal(b.answer(w)[0], a.answer(w)[0])
    c = prototype.copy()
    c.answer(np.zeros(3))  # a fresh solver answers it with Clarabel: the solver is built
    d = c.copy()  # the real solver's copy, knowing what it knows
    assert isinstance(d, ForceSolver) and d is not c._real and d.revision == c.revision
    assert np.array_equal(d.answer(w)[0], c.answer(w)[0])


def test_bad_contacts_are_refused_by_name():
    build = partial(level_solver, FIRST, LevelSpec(), "norm", 1.0)
    points, normals, center, mu = _contacts(FIRST, LevelSpec(), 1.0)
    with pytest.raises(ValueError, match=r"mu must be > 0"):
        DeferredNormSolver(points, normals, center, 0.0, build)
    with pytest.raises(ValueError, match=r"got shapes \(3, 2\), \(2, 2\) and \(2,\)"):
        DeferredNormSolver(points, normals[:2], center, mu, build)
    with pytest.raises(ValueError, match=r"and \(3,\)"):
        DeferredNormSolver(points, normals, [0.0, 0.0, 0.0], mu, build)
    deferred = DeferredNormSolver(points, normals, center, mu, build)
    with pytest.raises(ValueError, match=r"wrench must have shape \(3,\)"):
        deferred.answer([1.0, 0.0])
    with pytest.raises(ValueError, match="wrench must be finite"):
        deferred.answer([np.nan, 0.0, 0.0])
    assert deferred.revision == (0, 0) and deferred._real is None  # nothing learned or built
    grasp = level_design_grasp(FIRST, LevelSpec(), 1.0)
    mixed = grasp._replaced(contacts=(grasp.contacts[0].with_mu(0.9), *grasp.contacts[1:]))
    with pytest.raises(ValueError, match="grasp must be of planar point contacts at one friction"):
        DeferredNormSolver.of_grasp(mixed)


def test_clarabel_share_counts_and_restores_the_solver():
    """experiments/clarabel_share.py counts the Clarabel calls of its queries and puts the methods back."""
    before = PlanarNorm.solve_conic, TangentialTieBreak.answer_conic
    script = runpy.run_path(str(Path(__file__).parents[1] / "experiments" / "clarabel_share.py"))
    calls = script["count"](5, 20, 3, 0)  # five fingers: Clarabel answers some tie-breaks
    assert calls["queries"] == 60 and 0 < calls["answer_conic"] < 60
    assert (PlanarNorm.solve_conic, TangentialTieBreak.answer_conic) == before

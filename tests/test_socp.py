"""The compiled interior point and polish of the spatial programs."""

import numpy as np
import pytest

import graspgym as gg
from graspgym import presets
from graspgym.forces.polish import SURFACE, cone_columns, rank, solve_polished
from graspgym.forces.program import ForceProgram
from graspgym.forces.socp import CONVERGED, _jordan_div, _nt, _soc_step, _w, ipm
from graspgym.objectives import NORM


def _interior(rng):
    v = rng.normal(size=3)
    v[0] = np.linalg.norm(v[1:]) * (1 + rng.uniform(0.01, 2))
    return v


def test_nesterov_todd_scaling_maps_z_and_s_to_one_point():
    rng = np.random.default_rng(0)
    for _ in range(50):
        s, z = _interior(rng), _interior(rng)
        eta, *w = _nt(*s, *z)
        lam = np.array(_w(eta, *w, *z, False))
        np.testing.assert_allclose(lam, _w(eta, *w, *s, True), rtol=1e-12, atol=1e-12)
        # W^-1 undoes W
        back = _w(eta, *w, *_w(eta, *w, *s, False), True)
        np.testing.assert_allclose(back, s, rtol=1e-12, atol=1e-12)
        # Jordan division inverts lam o x
        x = rng.normal(size=3)
        prod = (lam @ x, *(lam[0] * x[1:] + x[0] * lam[1:]))
        np.testing.assert_allclose(_jordan_div(*lam, *prod), x, rtol=1e-9, atol=1e-9)


def test_step_to_the_cone_boundary():
    rng = np.random.default_rng(1)
    for _ in range(200):
        u, d = _interior(rng), rng.normal(size=3)
        a = _soc_step(*u, *d)
        if np.isinf(a):  # the whole ray stays inside
            far = u + 1e6 * d
            assert far[0] >= np.linalg.norm(far[1:]) - 1e-6 * np.abs(far).max()
            continue
        assert a > 0
        edge = u + a * d
        assert abs(edge[0] - np.linalg.norm(edge[1:])) < 1e-9 * np.abs(edge).max()
        inside = u + 0.999 * a * d
        assert inside[0] > np.linalg.norm(inside[1:])


def test_rank_by_complete_pivoting():
    rng = np.random.default_rng(2)
    B = rng.normal(size=(8, 3))
    assert rank(B @ rng.normal(size=(3, 6)), 1e-9) == 3
    assert rank(rng.normal(size=(5, 7)), 1e-9) == 5
    assert rank(np.zeros((3, 3)), 1e-9) == 0


def _norm_program(grasp, w):
    pr = ForceProgram.of(grasp)
    soc, mu = cone_columns(pr)
    b = pr.rhs(np.asarray(w, float))
    x0 = np.zeros(pr.nx)
    x0[: pr.n] = 1.0
    return pr, soc, mu, b, x0


def test_interior_point_keeps_its_iterates_inside_the_cones_and_converges():
    pr, soc, mu, b, x0 = _norm_program(presets.cube_four(), (0.3, -0.2, -1.0, 0.05, 0.02, 0.01))
    st, x, y, z, it = ipm(
        NORM, pr.n, 1.0, np.zeros(pr.nx), pr.E, b, pr.C, np.zeros(0), soc, mu, x0, 1e-10, 60
    )
    assert st == CONVERGED and it < 20
    assert np.abs(pr.E @ x - b).max() < 1e-10
    for (a, b1, b2), m in zip(soc, mu):  # strictly inside: the start and every step stay there
        assert m * x[a] > np.hypot(x[b1], x[b2])
    # stationarity: grad = E'y + G'z, G'z = (mu z0, z1, z2) per cone
    g = np.zeros(pr.nx)
    g[: pr.n] = x[: pr.n]
    gz = np.zeros(pr.nx)
    for j, ((a, b1, b2), m) in enumerate(zip(soc, mu)):
        gz[[a, b1, b2]] += [m * z[3 * j], z[3 * j + 1], z[3 * j + 2]]
    assert np.abs(g - pr.E.T @ y - gz).max() < 1e-6


def test_polish_certifies_rounding_level_answers_and_classifies_contacts():
    grasp = presets.cube_four()
    pr, soc, mu, b, x0 = _norm_program(grasp, (0.0, 0.0, -1.0, 0.0, 0.0, 0.0))
    done, exact, x, z, tight, state = solve_polished(
        NORM, pr.n, 1.0, np.zeros(pr.nx), pr.E, b, pr.C, np.zeros(0), soc, mu, x0, True, 1e-10, 60
    )
    assert done and exact
    # a vertical load: every finger slides on its cone's surface, mu f_n = 1/4 exactly
    assert np.all(state == SURFACE)
    np.testing.assert_allclose(x[: pr.n], 0.25 / 0.4, rtol=1e-14)
    assert np.abs(pr.E @ x - b).max() < 1e-15


def test_separated_contacts_are_found_exactly():
    # a push along +x is held by the finger on the +x face; the one opposite lets go
    grasp = presets.cube_four()
    sol = gg.solve_forces(grasp, (1.0, 0.0, 0.0, 0.0, 0.0, 0.0), "norm")
    assert sol.method == "polished" and sol.residual < 1e-15
    opposite = [i for i, c in enumerate(grasp.contacts) if c.normal[0] > 0.5]
    assert [sol.states[i] for i in opposite] == ["separate"]
    assert abs(sol.normal[opposite[0]]) < 1e-15


@pytest.mark.parametrize("objective", gg.OBJECTIVES)
def test_the_interior_point_path_and_clarabel_agree_on_the_cube(objective):
    from graspgym.forces.conic import solve_conic

    rng = np.random.default_rng(5)
    solver = gg.ForceSolver(presets.cube_four(), objective)
    for _ in range(10):
        w = np.concatenate([rng.normal(size=3), 0.1 * rng.normal(size=3)])
        sol = solver.solve(w)
        res = solve_conic(solver.program, solver.program.rhs(w), objective)
        assert sol.method == "polished"
        if objective != "minimax":  # Clarabel's minimax f_n is not unique
            np.testing.assert_allclose(sol.normal, res.x[: sol.grasp.n], atol=1e-5)
        assert sol.objective <= gg.objectives.criterion_value(objective, res.x[:4]) + 1e-8


@pytest.mark.parametrize("cone_edges", [None, 6])
def test_mixed_contact_models_match_clarabel(cone_edges):
    """Point, soft and frictionless contacts mixed at random, exact cones or
    their pyramids: the compiled path gives Clarabel's verdict, never a worse
    objective, balances the wrench, and certifies every answer."""
    from graspgym.forces.conic import solve_conic

    rng = np.random.default_rng(8)
    feasible = certified = 0
    for _ in range(30):
        contacts = []
        for _ in range(int(rng.integers(3, 6))):
            p = rng.uniform(-1, 1, 3)
            model = rng.choice(["point", "soft", "frictionless"], p=[0.5, 0.3, 0.2])
            kw = {"torsion": rng.uniform(0.05, 0.3)} if model == "soft" else {}
            normal = -p / np.linalg.norm(p) + 0.5 * rng.normal(size=3)
            contacts.append(gg.Contact(p, normal, rng.uniform(0.2, 1.0), str(model), **kw))
        grasp = gg.Grasp(tuple(contacts))
        w = rng.normal(size=6) * [1, 1, 1, 0.3, 0.3, 0.3]
        for objective in gg.OBJECTIVES:
            solver = gg.ForceSolver(grasp, objective, cone_edges=cone_edges)
            sol = solver.solve(w)
            res = solve_conic(solver.program, solver.program.rhs(w), objective)
            assert sol.found == (res.ok and not res.infeasible)
            if not sol.found:
                continue
            feasible += 1
            certified += sol.method == "polished"
            theirs = gg.objectives.criterion_value(objective, res.x[: grasp.n])
            assert sol.objective <= theirs + 1e-7 * max(1.0, abs(theirs))
            assert sol.residual < 1e-9 * max(1.0, np.abs(w).max())
    assert feasible >= 20
    assert certified == feasible

import numpy as np
import pytest

import graspgym as gg
from graspgym import presets
from graspgym.forces.solver import CHECK_RTOL, ForceSolver

from .reference import reference_forces

OBJECTIVES = gg.OBJECTIVES


def unit(deg):
    t = np.radians(deg)
    return np.array([np.cos(t), np.sin(t), 0.0])


def assert_admissible(grasp, sol, tol_eq=1e-9, tol_cone=1e-10):
    """Equilibrium, cones and signs of a returned solution."""
    assert sol.residual < tol_eq * max(1.0, np.abs(sol.wrench).max())
    ft = np.abs(sol.tangential) if grasp.dim == 2 else np.linalg.norm(sol.tangential, axis=1)
    scale = max(1.0, np.abs(sol.normal).max())
    assert np.all(sol.normal >= -tol_cone * scale)
    assert np.all(ft <= grasp.mu * sol.normal + tol_cone * scale)


# -- the paper's worked example (PAPER.md section 3) ----------------------------
@pytest.mark.parametrize(
    "objective, deg, expected",
    [
        ("norm", 0, (0, 1, 0)),
        ("norm", 180, (1, 0, 0)),
        ("norm", 90, (0.3030, 0.3030, 0.7576)),
        ("norm", 225, (1.5910, 0.8839, 0)),
        ("entropy", 90, (1, 1, 1)),
        ("entropy", 0, (0.8941, 1.7502, 0.5714)),
        ("minimax", 90, (0.5556, 0.5556, 0.5556)),
        ("minimax", 0, (0, 1, 0)),
    ],
)
def test_paper_values(objective, deg, expected):
    sol = gg.solve_forces(presets.paper(), unit(deg), objective)
    assert sol.status == "optimal"
    np.testing.assert_allclose(sol.normal, expected, atol=5e-5)
    assert_admissible(presets.paper(), sol)


def test_paper_norm_squared_at_225():
    sol = gg.solve_forces(presets.paper(), unit(225), "norm")
    assert sol.norm**2 == pytest.approx(3.3125, abs=1e-9)


def test_paper_entropy_is_exact_at_90():
    sol = gg.solve_forces(presets.paper(), unit(90), "entropy")
    np.testing.assert_allclose(sol.normal, 1.0, atol=1e-12)
    assert sol.objective == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_fingers_one_and_two_mirror_about_90(objective):
    deg = np.arange(0.0, 360.0, 7.0)
    a = gg.solve_forces_batch(presets.paper(), np.array([unit(d) for d in deg]), objective)
    b = gg.solve_forces_batch(presets.paper(), np.array([unit(180 - d) for d in deg]), objective)
    np.testing.assert_allclose(a.normal[:, 0], b.normal[:, 1], atol=1e-9)
    np.testing.assert_allclose(a.normal[:, 2], b.normal[:, 2], atol=1e-9)


def test_downward_forces_are_largest():
    deg = np.arange(0.0, 360.0, 1.0)
    sweep = gg.solve_forces_batch(presets.paper(), np.array([unit(d) for d in deg]), "norm")
    down = (deg > 180) & (deg < 360)
    assert sweep.norm[down].max() > 1.5 * sweep.norm[~down].max()


def test_norm_has_zero_arcs_entropy_never():
    W = np.array([unit(d) for d in np.arange(0.0, 360.0, 1.0)])
    norm = gg.solve_forces_batch(presets.paper(), W, "norm")
    ent = gg.solve_forces_batch(presets.paper(), W, "entropy")
    zero = norm.normal <= 1e-12
    # whole arcs: some finger is exactly zero over more than 30 consecutive degrees
    runs = [np.max(np.diff(np.flatnonzero(np.diff(np.r_[0, z, 0])))[::2]) for z in zero.T.astype(int)]
    assert max(runs) > 30
    assert ent.normal.min() > 1e-3


# -- agreement with the independent reference -----------------------------------
def random_grasp(rng, n, dim=2):
    contacts = []
    for _ in range(n):
        pos = rng.uniform(-1, 1, dim)
        inward = -pos / np.linalg.norm(pos) + 0.6 * rng.normal(size=dim)
        contacts.append(gg.Contact(pos, inward, rng.choice([0.0, rng.uniform(0.05, 1.0)], p=[0.1, 0.9])))
    return gg.Grasp(tuple(contacts))


@pytest.mark.long
def test_agrees_with_reference_on_random_planar_grasps():
    rng = np.random.default_rng(7)
    verdicts = {"optimal": 0, "infeasible": 0}
    for _ in range(200):
        grasp = random_grasp(rng, int(rng.integers(2, 6)))
        wrench = rng.normal(size=3) * [1, 1, 0.5]
        for objective in OBJECTIVES:
            sol = gg.solve_forces(grasp, wrench, objective)
            status, fn = reference_forces(grasp, wrench, objective)
            assert sol.status == status, (grasp, wrench, objective)
            verdicts[status] += 1
            if status == "optimal":
                scale = max(1.0, np.abs(fn).max())
                np.testing.assert_allclose(sol.normal, fn, atol=1e-6 * scale, err_msg=objective)
                assert_admissible(grasp, sol)
                ref_value = gg.criterion_value(objective, np.maximum(fn, 0))
                assert sol.objective <= ref_value + 1e-8 * max(1.0, abs(ref_value))
    assert verdicts["optimal"] > 150 and verdicts["infeasible"] > 50


# -- batch, determinism, errors ---------------------------------------------------
@pytest.mark.parametrize("objective", OBJECTIVES)
def test_batch_equals_single(objective):
    rng = np.random.default_rng(3)
    grasp = random_grasp(rng, 4)
    W = rng.normal(size=(60, 3))
    batch = gg.solve_forces_batch(grasp, W, objective)
    for i, w in enumerate(W):
        single = gg.solve_forces(grasp, w, objective)
        assert batch.status[i] == single.status
        if single.found:
            np.testing.assert_allclose(batch.normal[i], single.normal, atol=1e-12)
            np.testing.assert_allclose(batch.tangential[i], single.tangential, atol=1e-12)
            assert batch.objective[i] == pytest.approx(single.objective, abs=1e-12)


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_learning_changes_answers_only_in_the_last_bits(objective):
    rng = np.random.default_rng(11)
    W = rng.normal(size=(80, 3))
    warm = ForceSolver(presets.paper(), objective).warm_up(rng.normal(size=(300, 3)))
    for w in W:
        cold = ForceSolver(presets.paper(), objective).solve(w)
        np.testing.assert_allclose(warm.solve(w).normal, cold.normal, rtol=0, atol=1e-12)


def _learned(solver):
    """What the solver's planar path has learned: its active sets or its regions."""
    return solver.path.active_set if solver.objective == "entropy" else solver.path.regions


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_copies_fed_the_same_wrenches_agree_bitwise(objective):
    rng = np.random.default_rng(5)
    template = ForceSolver(presets.paper(), objective).warm_up(rng.normal(size=(50, 3)))
    learned = dict(vars(_learned(template)))
    W = rng.normal(size=(200, 3))
    a, b = template.copy(), template.copy()
    first = np.array([a.solve(w).normal for w in W])
    second = np.array([b.solve(w).normal for w in W])
    np.testing.assert_array_equal(first, second)
    after = vars(_learned(template))
    for name, value in learned.items():  # the template learned nothing from its copies
        assert after[name] is value or len(after[name]) == len(value)


def test_infeasible_is_a_status():
    one = gg.Grasp((gg.Contact((-1.0, 0.0), (1.0, 0.0), 0.3),))
    sol = gg.solve_forces(one, (1.0, 0.0, 0.0), "norm")  # pushing away from the only finger
    assert sol.status == "infeasible" and not sol.found
    assert np.all(np.isnan(sol.normal)) and sol.objective == np.inf


@pytest.mark.parametrize(
    "wrench, match",
    [
        ((1.0, 0.0), r"shape \(3,\)"),
        ((np.nan, 0.0, 0.0), "finite"),
        ([[1, 0, 0]], "shape"),
        ("0,1,0", "wrench must be numbers, got '0,1,0'"),
        ((1.0, None, 0.0), "wrench must be finite"),  # None reads as NaN
    ],
)
def test_bad_wrench(wrench, match):
    with pytest.raises(ValueError, match=match):
        gg.solve_forces(presets.paper(), wrench, "norm")


def test_bad_objective_and_f_ref():
    with pytest.raises(ValueError, match="unknown objective 'l1'.*norm, minimax, entropy"):
        gg.solve_forces(presets.paper(), unit(0), "l1")
    with pytest.raises(ValueError, match="f_ref"):
        gg.solve_forces(presets.paper(), unit(0), "entropy", f_ref=0.0)
    with pytest.raises(ValueError, match="f_ref must be a positive finite number, got 'a'"):
        gg.solve_forces(presets.paper(), unit(0), "entropy", f_ref="a")
    with pytest.raises(ValueError, match="wrenches must be numbers"):
        gg.solve_forces_batch(presets.paper(), [["0", "x", "1"]], "norm")


def test_cone_edges_are_refused_for_planar_grasps_whose_cones_are_exact():
    with pytest.raises(ValueError, match="cone_edges applies to spatial grasps"):
        gg.solve_forces(presets.paper(), unit(0), "norm", cone_edges=4)
    with pytest.raises(ValueError, match="cone_edges must be a whole number >= 3, got 2.5"):
        gg.solve_forces(presets.cube_four(), np.ones(6), "norm", cone_edges=2.5)


def test_f_ref_scales_entropy():
    sol = gg.solve_forces(presets.paper(), 2.0 * unit(90), "entropy", f_ref=2.0)
    np.testing.assert_allclose(sol.normal, 2.0, atol=1e-12)


@pytest.mark.parametrize("objective", ["norm", "minimax"])
def test_norm_and_minimax_are_positively_homogeneous(objective):
    w = np.array([0.3, -0.8, 0.1])
    base = gg.solve_forces(presets.paper(), w, objective)
    for lam in (1e-6, 1e-2, 1e3, 1e6):
        scaled = gg.solve_forces(presets.paper(), lam * w, objective)
        np.testing.assert_allclose(scaled.normal / lam, base.normal, rtol=1e-12, atol=1e-14)
    zero = gg.solve_forces(presets.paper(), np.zeros(3), objective)
    assert zero.found and np.all(zero.normal == 0.0)


def test_entropy_without_load_keeps_every_finger_pressing():
    sol = gg.solve_forces(presets.paper(), np.zeros(3), "entropy")
    assert sol.found and sol.normal.min() > 0.5 and sol.residual < 1e-12


# -- the paths ----------------------------------------------------------------------
@pytest.mark.parametrize("objective", OBJECTIVES)
@pytest.mark.parametrize("name, cone_edges", [("paper", None), ("cube_four", None), ("cube_four", 4)])
def test_each_program_and_criterion_has_its_registered_path(name, cone_edges, objective):
    from graspgym.forces.paths import PATHS

    solver = ForceSolver(presets.get(name), objective, cone_edges=cone_edges)
    kind = "planar" if name == "paper" else "spatial"
    assert type(solver.path) is PATHS[kind, objective]
    assert (solver.revision is None) == (kind == "spatial")
    # the spatial path learns nothing: a copy answers what the original does
    w = np.r_[0.3, -1.0, 0.2, np.zeros(3)][: solver.program.m]
    copy = solver.copy()
    assert solver.answers_for(copy)
    np.testing.assert_array_equal(copy.solve(w).normal, solver.solve(w).normal)


# -- optimal means balanced -----------------------------------------------------------
@pytest.mark.parametrize(
    "name, wrench", [("two_finger", [0.0, -1.0, 0.0]), ("cube_four", [0.0, 0.0, -1.0, 0.0, 0.0, 0.0])]
)
def test_an_answer_that_passes_the_terms_check_but_leaves_the_load_unbalanced_is_not_optimal(name, wrench):
    """Squeezing with 1e9 times the load keeps the answer balanced; a 1e-4
    slip of one finger's force passes the check relative to the terms
    (1e-13 of them) but leaves 1e-4 of the wrench unbalanced."""
    solver = ForceSolver(presets.get(name), "norm")
    w = np.array(wrench)
    sol = solver.solve(w)
    assert sol.found
    X = np.concatenate([sol.normal + 1e9, np.ravel(sol.tangential)])[None]  # opposite fingers in pairs
    assert solver.checked_batch(X, [w])[2][0] <= CHECK_RTOL
    X[0, 0] += 1e-4
    violation = solver.checked_batch(X, [w])[2][0]
    assert violation > CHECK_RTOL
    assert violation == pytest.approx(CHECK_RTOL * 1e-4 / 1e-6, rel=1e-3)  # its share of the allowed 1e-6


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_a_moment_zero_up_to_rounding_is_measured_against_the_force(objective):
    grasp = presets.paper()
    for w in ([0.3, -1.0, 1e-17], [0.0, 0.0, 1e-3], [1e-14, 0.0, 0.7]):
        sol = gg.solve_forces(grasp, w, objective)
        assert sol.found, (w, sol.violation)

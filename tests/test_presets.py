import numpy as np
import pytest

import graspgym as gg
from graspgym import presets, quality
from graspgym.cli import main


def test_polygon_normals_point_inwards_and_centre_is_the_centroid():
    tri = [(0.0, 0.0), (2.0, 0.0), (1.0, 1.5)]
    g = presets.polygon(tri, [(0, 0.5), (1, 0.25), (2, 0.5)])
    np.testing.assert_allclose(g.center, [1.0, 0.5])
    for c in g.contacts:  # a small step along the normal enters the triangle
        p = c.position + 1e-3 * c.normal
        assert p[1] > 0 and p[1] < 1.5 * (1 - abs(p[0] - 1.0))
    clockwise = presets.polygon(tri[::-1], [(0, 0.5), (1, 0.5)])
    assert clockwise.n == 2


@pytest.mark.parametrize(
    "vertices, placements, match",
    [
        ([(0, 0), (1, 0)], [(0, 0.5), (0, 0.6)], "at least 3 points"),
        ([(0, 0), (2, 0), (1, 0.2), (1, 2)], [(0, 0.5), (1, 0.5)], "convex"),
        ([(0, 0), (1, 0), (0, 1)], [(0, 0.5)], "2 to 8 fingers"),
        ([(0, 0), (1, 0), (0, 1)], [(0, 0.5), (5, 0.5)], "edge must be an index"),
        ([(0, 0), (1, 0), (0, 1)], [(0, 0.5), (1, 1.0)], r"t must be in \(0, 1\)"),
    ],
)
def test_polygon_rejects_bad_input(vertices, placements, match):
    with pytest.raises(ValueError, match=match):
        presets.polygon(vertices, placements)


def test_the_squares_two_three_four_fingers():
    two, three, four = presets.two_finger(), presets.paper(), presets.four_finger()
    assert (two.n, three.n, four.n) == (2, 3, 4)
    # same epsilon and weakest direction for two and three fingers, different graphs
    assert quality.ferrari_canny(two) == pytest.approx(quality.ferrari_canny(three))
    assert quality.min_singular_value(two) == pytest.approx(quality.min_singular_value(three))
    up = (0.0, 1.0, 0.0)
    assert gg.solve_forces(two, up).norm > 1.5 * gg.solve_forces(three, up).norm
    # four fingers: the paper's three plus one underneath never need more force
    W = np.array([[np.cos(t), np.sin(t), 0.0] for t in np.radians(np.arange(0, 360, 5))])
    assert np.all(gg.solve_forces_batch(four, W).norm <= gg.solve_forces_batch(three, W).norm + 1e-9)


def test_compare_cli(tmp_path, capsys):
    argv = [
        "compare",
        "--grasp",
        "two_finger",
        "--grasp",
        "paper",
        "--grasp",
        "four_finger",
        "--out",
        str(tmp_path),
    ]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "Ferrari-Canny" in out and "four_finger" in out
    assert (tmp_path / "compare_norm.png").stat().st_size > 10000
    assert (tmp_path / "compare_norm.md").read_text().count("\n") == 5


def test_cube_four_vertical_load_is_carried_by_friction_alone():
    g = presets.cube_four()
    assert g.dim == 3 and quality.force_closure(g)
    sol = gg.solve_forces(g, (0.0, 0.0, -1.0, 0.0, 0.0, 0.0), "norm")
    # by symmetry each finger carries a quarter through friction: mu f_n = 1/4
    np.testing.assert_allclose(sol.normal, 0.25 / 0.4, rtol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(sol.tangential, axis=1), 0.25, rtol=1e-6)
    assert sol.residual < 1e-9


@pytest.mark.parametrize("objective", gg.OBJECTIVES)
def test_planar_grasp_embedded_in_space_gives_the_planar_answer(objective):
    planar = presets.paper()
    spatial = gg.Grasp(tuple(gg.Contact((*c.position, 0.0), (*c.normal, 0.0), c.mu) for c in planar.contacts))
    for deg in (0.0, 60.0, 135.0, 250.0):
        t = np.radians(deg)
        a = gg.solve_forces(planar, (np.cos(t), np.sin(t), 0.2), objective)
        b = gg.solve_forces(spatial, (np.cos(t), np.sin(t), 0.0, 0.0, 0.0, 0.2), objective)
        np.testing.assert_allclose(b.normal, a.normal, atol=1e-9)


def test_pyramid_cones_approach_the_exact_cone_from_inside():
    g = presets.cube_four()
    w = (0.3, -0.2, -1.0, 0.05, 0.02, 0.01)
    exact = gg.solve_forces(g, w, "norm")
    previous = np.inf
    for k in (4, 8, 32):
        approx = gg.solve_forces(g, w, "norm", cone_edges=k)
        assert approx.objective >= exact.objective - 1e-7  # a smaller cone never needs less force
        gap = approx.objective - exact.objective
        assert gap < previous
        previous = gap
        assert np.all(np.linalg.norm(approx.tangential, axis=1) <= 0.4 * approx.normal + 1e-7)
    with pytest.raises(ValueError, match="cone_edges"):
        gg.solve_forces(g, w, "norm", cone_edges=2)


def test_sphere_sweep_and_heat_maps(tmp_path):
    from graspgym.graphs.plots import figure_sphere, save
    from graspgym.graphs.sweep import sphere_sweep

    ss = sphere_sweep(presets.cube_four(), "norm", step_deg=30)
    assert ss.normal.shape == (6, 12, 4) and ss.objective.shape == (6, 12)
    # down and up are symmetric for the cube's vertical faces
    np.testing.assert_allclose(ss.objective[0], ss.objective[-1], rtol=1e-6)
    assert save(figure_sphere(ss), tmp_path / "s.png").stat().st_size > 10000
    with pytest.raises(ValueError, match="spatial"):
        sphere_sweep(presets.paper())


def _random_spatial_grasp(rng):
    contacts = []
    for _ in range(int(rng.integers(3, 6))):
        p = rng.uniform(-1, 1, 3)
        normal = -p / np.linalg.norm(p) + 0.5 * rng.normal(size=3)
        contacts.append(gg.Contact(p, normal, rng.uniform(0.2, 1.0)))
    return gg.Grasp(tuple(contacts))


@pytest.mark.long
@pytest.mark.parametrize("objective", gg.OBJECTIVES)
def test_spatial_solutions_agree_with_the_cvxpy_reference(objective):
    """Random spatial grasps (3-5 contacts, random geometry, friction and
    wrench), exact second-order cones: the verdict matches the cvxpy
    reference, normal forces agree within 1e-6, and every returned solution
    is in equilibrium and inside its cones; nearly all are certified to rounding."""
    from .reference import reference_forces

    rng = np.random.default_rng(4)
    feasible = polished = 0
    for _ in range(60):
        grasp = _random_spatial_grasp(rng)
        w = rng.normal(size=6) * [1, 1, 1, 0.3, 0.3, 0.3]
        sol = gg.solve_forces(grasp, w, objective)
        status, fn = reference_forces(grasp, w, objective)
        assert sol.status == status
        if status != "optimal":
            continue
        feasible += 1
        scale = max(1.0, np.abs(fn).max())
        np.testing.assert_allclose(sol.normal, fn, atol=1e-6 * scale)
        ft = np.linalg.norm(sol.tangential, axis=1)
        tol = (1e-12 if sol.method == "polished" else 1e-9) * scale
        assert sol.residual < tol
        assert np.all(ft <= grasp.mu * sol.normal + 1e-10 * scale)
        polished += sol.method == "polished"
    assert feasible >= 20 and polished >= feasible - 2


def _fields(contact):
    return [contact.position, contact.normal, contact.tangents, contact.mu, contact.model, contact.torsion]


def test_unchecked_constructors_give_the_checked_contacts_bitwise():
    rng = np.random.default_rng(7)
    for _ in range(200):
        p, n, mu = rng.normal(size=2), rng.normal(size=2) * rng.uniform(1e-3, 1e3), rng.uniform(0, 1)
        for fast, slow in (
            (gg.Contact.planar(p, n, mu), gg.Contact(p, n, mu)),
            (
                gg.Contact(p, n, 0.3).with_mu(mu),
                gg.Contact(gg.Contact(p, n, 0.3).position, gg.Contact(p, n).normal, mu),
            ),
        ):
            for a, b in zip(_fields(fast), _fields(slow)):
                np.testing.assert_array_equal(a, b)
    square = presets.get("paper")
    moved = square.with_mu(0.7)
    assert [c.mu for c in moved.contacts] == [0.7] * 3 and moved.outline is square.outline
    with pytest.raises(ValueError, match="mu"):
        square.with_mu(-0.1)
    frictionless = gg.Contact((0.0, 1.0), (0.0, -1.0), model="frictionless").with_mu(0.5)
    assert frictionless.mu == 0.0

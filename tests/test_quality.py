from itertools import combinations

import numpy as np
import pytest

import graspgym as gg
from graspgym import presets, quality


def antipodal(mu=0.5, half=1.0):
    return gg.Grasp((gg.Contact((-half, 0.0), (1.0, 0.0), mu), gg.Contact((half, 0.0), (-1.0, 0.0), mu)))


def rotation(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


def brute_force_epsilon(grasp):
    """Independent epsilon: enumerate every plane through three primitive
    wrenches; those with all wrenches on one side are facets of the hull."""
    W = quality.primitive_wrenches(grasp)
    best = np.inf
    for i, j, k in combinations(range(len(W)), 3):
        normal = np.cross(W[j] - W[i], W[k] - W[i])
        if np.linalg.norm(normal) < 1e-12:
            continue
        normal /= np.linalg.norm(normal)
        side = (W - W[i]) @ normal
        if np.all(side <= 1e-12) or np.all(side >= -1e-12):
            best = min(best, abs(W[i] @ normal))
    return best


def test_friction_ratio_and_states():
    ratio = quality.friction_ratio([1.0, 0.0, 2.0], [0.5, 0.0, 0.8], [0.5, 0.5, 0.4])
    np.testing.assert_allclose(ratio[[0, 2]], [1.0, 1.0])
    assert np.isnan(ratio[1])
    states = quality.limit_states([1.0, 0.0, 2.0], [0.3, np.nan, 1.0])
    assert list(states) == ["stick", "separate", "slip"]


def test_antipodal_grasp_measures():
    g = antipodal(mu=0.5)
    assert quality.force_closure(g)
    eps = quality.ferrari_canny(g)
    # the hull is the tetrahedron (1, +-mu, -+mu), (-1, -+mu, -+mu); its faces lie mu / sqrt(mu^2 + 2) away
    assert eps == pytest.approx(0.5 / np.sqrt(0.5**2 + 2), rel=1e-12)
    assert brute_force_epsilon(g) == pytest.approx(eps, rel=1e-12)
    sv = np.linalg.svd(g.grasp_matrix(), compute_uv=False)
    # G G' = diag(2, 2, 2 half^2): singular values sqrt(2) each for half = 1
    np.testing.assert_allclose(sv, np.sqrt(2.0), atol=1e-12)
    assert quality.min_singular_value(g) == pytest.approx(np.sqrt(2.0))
    assert quality.grasp_volume(g) == pytest.approx(2.0**1.5)


def test_frictionless_two_fingers_are_not_force_closure():
    g = antipodal(mu=0.0)
    assert not quality.force_closure(g)
    assert quality.ferrari_canny(g) == 0.0
    sol = gg.solve_forces(g, (0.0, 1.0, 0.0), "norm")  # nothing resists a force along the jaw
    assert sol.status == "infeasible"


def test_paper_grasp_is_force_closure_and_epsilon_matches_brute_force():
    g = presets.paper()
    assert quality.force_closure(g)
    eps = quality.ferrari_canny(g)
    assert eps > 0 and brute_force_epsilon(g) == pytest.approx(eps, rel=1e-12)


@pytest.mark.parametrize("angle", [0.3, 1.7, -2.2])
def test_rotated_grasp_has_the_same_measures(angle):
    g = presets.paper()
    R = rotation(angle)
    h = g.transformed(R, (0.4, -0.3))
    assert quality.ferrari_canny(h) == pytest.approx(quality.ferrari_canny(g), rel=1e-9)
    assert quality.min_singular_value(h) == pytest.approx(quality.min_singular_value(g), rel=1e-9)
    assert quality.grasp_volume(h) == pytest.approx(quality.grasp_volume(g), rel=1e-9)
    for objective in gg.OBJECTIVES:
        w = np.array([0.6, -0.8, 0.1])
        a = gg.solve_forces(g, w, objective)
        b = gg.solve_forces(h, np.r_[R @ w[:2], w[2]], objective)
        np.testing.assert_allclose(a.normal, b.normal, atol=1e-9)
        np.testing.assert_allclose(a.mu_ratio, b.mu_ratio, atol=1e-9)


def test_input_output_ratio():
    sol = gg.solve_forces(presets.paper(), (1.0, 0.0, 0.0), "norm")
    assert quality.input_output_ratio(sol.forces, sol.wrench) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="non-zero"):
        quality.input_output_ratio(sol.forces, [0, 0, 0])


def test_held_motion_labels_of_the_paper_example():
    """The paper's kinematics (fingers held in place) reads the pattern alone."""
    g = presets.paper()
    held = {"fingers": "held"}
    assert quality.impending_motion(g, ["stick", "slip", "separate"], **held) == "rotate about A"
    assert quality.impending_motion(g, ["slip", "stick", "separate"], **held) == "rotate about B"
    assert quality.impending_motion(g, ["stick", "stick", "stick"], **held) == "static"
    assert quality.impending_motion(g, ["slip", "slip", "separate"], **held) == "free"
    assert quality.impending_motion(g, ["slip", "slip", "stick"], **held) == "static"
    assert quality.impending_motion(g, ["separate", "slip", "slip"], **held) == "rotate about (0.00, 0.00)"
    with pytest.raises(ValueError, match="one entry per contact"):
        quality.impending_motion(g, ["stick"], **held)


@pytest.mark.parametrize("fingers", ["held", "force"])
@pytest.mark.parametrize("grasp", [presets.paper(), presets.cube_four()], ids=["planar", "spatial"])
def test_unknown_state_names_are_refused_whatever_the_fingers(grasp, fingers):
    """A misspelt state is an error for held fingers too, where it would read as separated."""
    states = ["stick"] * (grasp.n - 1) + ["slipping"]
    forces = {} if fingers == "held" else {"normal": np.ones(grasp.n), "tangential": np.zeros(grasp.n)}
    for measure in (quality.impending_motion, quality.impending_twist):
        if measure is quality.impending_twist and grasp.dim == 3:
            continue  # planar only
        with pytest.raises(ValueError, match="states must be stick, slip or separate, got 'slipping'"):
            measure(grasp, states, fingers=fingers, **forces)


def test_force_motion_labels_of_the_paper_example():
    """The default, force-controlled fingers: the same patterns with their
    design forces; a contact at its limit slides, the fingers follow."""
    g = presets.paper()

    def label(deg, objective="norm"):
        sol = gg.solve_forces(g, (np.cos(np.radians(deg)), np.sin(np.radians(deg)), 0.0), objective)
        return quality.impending_motion(g, sol.states, sol.normal, sol.tangential)

    assert label(225) == "rotate about A" and label(315) == "rotate about B"
    assert label(90) == "translate along (+0.00, +1.00)"  # held: static
    assert label(90, "entropy") == "static"
    assert label(20).startswith("rotate about (1.00, ")  # held: static; B sticks, so the centre is on x = 1
    with pytest.raises(ValueError, match="one entry per contact"):
        quality.impending_motion(g, ["stick"], [1.0], [0.0])


def test_motion_label_formats():
    g = presets.paper()
    assert quality.motion_label(g, (0.0, 0.0, 0.0)) == "static"
    assert quality.motion_label(g, (-1e-17, 2.0, 0.0)) == "translate along (+0.00, +1.00)"
    assert quality.motion_label(g, (-3.0, -4.0, 1e-9)) == "translate along (-0.60, -0.80)"
    assert quality.motion_label(g, (0.0, 0.0, 1.0)) == "rotate about (0.00, 0.00)"
    assert quality.motion_label(g, (-1e-17, 1e-17, 1.0)) == "rotate about (0.00, 0.00)"
    assert quality.motion_label(g, (0.0, 1.0, 1.0)) == "rotate about A"  # centre (-vy, vx) / omega = (-1, 0)
    tol = quality.CONTACT_TOL * quality.reach(g)
    assert quality.motion_label(g, (0.9 * tol, 1.0, 1.0)) == "rotate about A"
    assert quality.motion_label(g, (2 * tol, 1.0, 1.0)) == "rotate about (-1.00, 0.10)"


def test_arcs_join_across_360():
    theta = np.arange(0, 360, 10.0)
    pats = ["a" if (t < 50 or t >= 300) else "b" for t in theta]
    out = quality.arcs(theta, pats)
    assert [p for *_, p in out] == ["a", "b"]
    assert out[0][0] == pytest.approx(-65.0) and out[0][1] == pytest.approx(45.0)


def pinch(model, torsion=0.0, mu=0.5):
    kw = {"torsion": torsion} if model == "soft" else {}
    return gg.Grasp(tuple(gg.Contact((s, 0.0, 0.0), (-s, 0.0, 0.0), mu, model, **kw) for s in (-1.0, 1.0)))


def test_soft_fingers_resist_a_torque_about_the_pinch_axis():
    """Two antipodal contacts on the x axis under a moment M about x: point
    contacts cannot resist it; soft fingers share it, |m_i| <= gamma f_n,i, so
    the norm optimum is f_n = M / (2 gamma) each with both at the torsion limit."""
    M, gamma = 0.2, 0.1
    w = (0.0, 0.0, 0.0, M, 0.0, 0.0)
    assert gg.solve_forces(pinch("point"), w, "norm").status == "infeasible"
    for objective in gg.OBJECTIVES:  # one answer, exact to rounding, for every criterion
        sol = gg.solve_forces(pinch("soft", gamma), w, objective)
        assert sol.status == "optimal" and sol.method == "polished" and sol.residual < 1e-15
        np.testing.assert_allclose(sol.normal, M / (2 * gamma), rtol=1e-14)
        np.testing.assert_allclose(np.abs(sol.torsion), M / 2, rtol=1e-14)
        np.testing.assert_allclose(sol.torsion_ratio, 1.0, rtol=1e-14)
        assert np.allclose(sol.tangential, 0.0, atol=1e-15)
    G = np.hstack([sol.grasp.grasp_matrix(), sol.grasp.torsion_matrix()])
    assert G.shape == (6, 8)


def test_frictionless_contacts_push_only_along_their_normals():
    g = gg.Grasp(
        tuple(gg.Contact(c.position, c.normal, model="frictionless") for c in presets.paper().contacts)
    )
    assert all(c.mu == 0.0 for c in g.contacts)
    up = gg.solve_forces(g, (0.0, 1.0, 0.0), "norm")  # pushed up: only the top finger resists
    np.testing.assert_allclose(up.normal, [0.0, 0.0, 1.0], atol=1e-9)
    np.testing.assert_allclose(up.tangential, 0.0, atol=1e-12)
    assert gg.solve_forces(g, (0.0, -1.0, 0.0), "norm").status == "infeasible"  # nothing underneath
    assert not quality.force_closure(g)


def test_contact_model_validation():
    with pytest.raises(ValueError, match="unknown contact model"):
        gg.Contact((0, 0, 0), (1, 0, 0), 0.5, "sticky")
    with pytest.raises(ValueError, match="spatial"):
        gg.Contact((0, 0), (1, 0), 0.5, "soft", torsion=0.1)
    with pytest.raises(ValueError, match="torsion > 0"):
        gg.Contact((0, 0, 0), (1, 0, 0), 0.5, "soft")
    with pytest.raises(ValueError, match="model='soft' only"):
        gg.Contact((0, 0, 0), (1, 0, 0), 0.5, torsion=0.1)


def test_soft_fingers_make_a_pinch_force_closure():
    # two point contacts cannot resist a torque about their common axis; soft fingers can
    assert not quality.force_closure(pinch("point"))
    assert quality.force_closure(pinch("soft", 0.1))
    sol = gg.solve_forces(pinch("soft", 0.1), (0.0, 0.0, 0.0, 0.2, 0.0, 0.0), "norm")
    assert list(sol.states) == ["slip", "slip"]  # both at their torsion limit


def test_with_mu_keeps_the_contact_models():
    g = pinch("soft", 0.1).with_mu(0.3)
    assert [c.model for c in g.contacts] == ["soft", "soft"] and all(c.torsion == 0.1 for c in g.contacts)
    assert all(c.mu == 0.3 for c in g.contacts)
    f = gg.Grasp((gg.Contact((0.0, 1.0), (0.0, -1.0), model="frictionless"),)).with_mu(0.5)
    assert f.contacts[0].mu == 0.0


def test_batch_carries_the_soft_fingers_torsion():
    g = pinch("soft", 0.1)
    W = np.array([[0.0, 0.0, 0.0, 0.2, 0.0, 0.0], [0.0, 0.3, -0.5, 0.1, 0.0, 0.0]])
    batch = gg.solve_forces_batch(g, W, "norm")
    for i, w in enumerate(W):
        single = gg.solve_forces(g, w, "norm")
        np.testing.assert_allclose(batch.torsion[i], single.torsion, atol=1e-12)
        assert batch.residual[i] < 1e-8 and batch[i].residual < 1e-8
        assert list(batch.states[i]) == list(single.states)

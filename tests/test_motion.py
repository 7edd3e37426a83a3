"""Impending motion under force control: hand-derived cases, the contact
problem's invariants, and agreement with the simulated world."""

import json

import numpy as np
import pytest

import graspgym as gg
from graspgym import presets, quality
from graspgym.cli import main
from graspgym.envs import motion_check as mc
from graspgym.envs.world import FINGER_MASS, OBJECT_MASS, GraspWorld
from graspgym.graphs.sweep import sweep
from graspgym.motion import initial_twist, plate_moment

MU = presets.PAPER_MU


def unit_force(deg):
    t = np.radians(deg)
    return np.array([np.cos(t), np.sin(t), 0.0])


def solve(deg, objective, grasp=None):
    return gg.solve_forces(grasp or presets.paper(), unit_force(deg), objective)


def world_twist(sol, grasp="paper", eps=mc.EPS):
    """Measured twist (grasp units / s) after mc.DURATION and the static speed scale v_ref."""
    world = GraspWorld(grasp, mu=MU * (1 - eps))
    v = mc.measure_twist(world, sol.normal, sol.wrench)
    v_ref = eps * MU * np.hypot(*sol.wrench[:2]) * mc.DURATION / (world.mass * world.scale)
    return v, v_ref


def test_the_model_uses_the_worlds_bodies():
    world = GraspWorld("paper")
    assert world.mass == OBJECT_MASS and world.finger_mass == FINGER_MASS
    for name in ("paper", "two_finger", "four_finger"):
        w = GraspWorld(name)
        assert plate_moment(w.grasp, w.mass) == pytest.approx(w.moment, rel=1e-12)


def test_vertical_disturbance_translates_straight_up():
    """Norm, theta = 90 deg: A and B slip (friction pointing down), C sticks.
    Lowering friction removes mu F_A + mu F_B of the downward friction; the
    object rises with finger C following: (m + m_f) a_y = mu (F_A + F_B)."""
    sol = solve(90.0, "norm")
    assert list(sol.states) == ["slip", "slip", "stick"]
    tw = initial_twist(presets.paper(), sol.states, sol.normal, sol.tangential)
    a_y = MU * (sol.normal[0] + sol.normal[1]) / (OBJECT_MASS + FINGER_MASS)
    np.testing.assert_allclose(tw.acc, [0.0, a_y, 0.0], atol=1e-12)
    np.testing.assert_allclose(tw.fingers, [0.0, 0.0, -a_y], atol=1e-12)  # C is pushed back along its normal
    label = quality.impending_motion(presets.paper(), sol.states, sol.normal, sol.tangential)
    assert label == "translate along (+0.00, +1.00)"
    assert quality.impending_motion(presets.paper(), sol.states, fingers="held") == "static"
    v, v_ref = world_twist(sol)  # design friction minus 5 %
    assert np.linalg.norm(v) > mc.STATIC_FRACTION * v_ref
    assert mc.twist_angle(presets.paper(), tw.acc, v) < 2.0


def test_an_all_stick_direction_holds():
    sol = solve(90.0, "entropy")  # f_n = (1, 1, 1), no friction needed
    assert list(sol.states) == ["stick", "stick", "stick"]
    assert quality.impending_motion(presets.paper(), sol.states, sol.normal, sol.tangential) == "static"
    v, v_ref = world_twist(sol)
    assert np.linalg.norm(v * [1, 1, quality.reach(presets.paper())]) < mc.STATIC_FRACTION * v_ref


@pytest.mark.parametrize("deg, name", [(225.0, "A"), (315.0, "B")])
def test_one_sticking_one_sliding_rotates_about_the_sticking_contact(deg, name):
    """Norm, 225 deg: A sticks, B slides, C is separated. A sticking fixes A's
    tangential (vertical) motion, v_y = -omega r_A,x; along x both fingers
    only add inertia and no force acts (B's deficit is vertical), so v_x = 0:
    the centre is A itself."""
    g = presets.paper()
    sol = solve(deg, "norm")
    i = "ABC".index(name)
    assert sol.states[i] == "stick" and sol.states[2] == "separate" and "slip" in sol.states
    vx, vy, om = initial_twist(g, sol.states, sol.normal, sol.tangential).acc
    assert abs(vx) < 1e-12 and abs(om) > 0
    np.testing.assert_allclose(g.center + [-vy / om, vx / om], g.contacts[i].position, atol=1e-12)
    assert quality.impending_motion(g, sol.states, sol.normal, sol.tangential) == f"rotate about {name}"
    v, _ = world_twist(sol)
    assert mc.twist_angle(g, (vx, vy, om), v) < mc.TWIST_TOL_DEG
    assert quality.motion_label(g, v) == f"rotate about {name}"  # the measured centre is within CONTACT_TOL


def test_the_contact_problem_holds_its_constraints():
    """Over a norm sweep of the four-finger grasp: sticking contacts do not
    slide, contacts with force do not open, slipping ones slide against their
    friction (or not at all), and separated ones do not penetrate."""
    g = presets.four_finger()
    s = sweep(g, "norm", step_deg=7.0)
    for i in range(len(s.theta_deg)):
        sol = s.solution[i]
        tw = initial_twist(g, sol.states, sol.normal, sol.tangential)
        for k, (c, st) in enumerate(zip(g.contacts, sol.states)):
            r = c.position - g.center
            acc = tw.acc[:2] + tw.acc[2] * np.array([-r[1], r[0]])
            gap, slide = c.normal @ acc - tw.fingers[k], c.tangents[:, 0] @ acc
            if st == "separate":
                assert gap >= -1e-9
            else:
                assert abs(gap) < 1e-9
            if st == "stick":
                assert abs(slide) < 1e-9
            if st == "slip":
                assert -np.sign(sol.tangential[k]) * slide >= -1e-9


def test_random_directions_agree_with_the_world():
    """Random directions of the paper grasp, every criterion: the predicted
    and simulated twists agree within TWIST_TOL_DEG (or both hold). Directions
    whose design forces sit within 2 eps of a limit they are not at (a
    sticking ratio above 0.9, a positive normal force below 0.05) are drawn
    again: there the 5 % lower world friction changes the pattern itself."""
    rng = np.random.default_rng(12)
    g = presets.paper()
    checked = 0
    while checked < 18:
        objective = gg.OBJECTIVES[checked % 3]
        sol = solve(rng.uniform(0, 360), objective)
        r = np.nan_to_num(sol.mu_ratio)
        if np.any((sol.states == "stick") & (r > 1 - 2 * mc.EPS)) or np.any(
            (sol.normal > 0) & (sol.normal < 0.05)
        ):
            continue
        checked += 1
        pred = quality.impending_twist(g, sol.states, sol.normal, sol.tangential)
        v, v_ref = world_twist(sol)
        speed = np.linalg.norm(v * [1, 1, quality.reach(g)]) / v_ref
        if not np.any(pred):
            assert speed < mc.STATIC_FRACTION, (objective, sol.wrench, speed)
        else:
            assert speed >= mc.STATIC_FRACTION
            assert mc.twist_angle(g, pred, v) <= mc.TWIST_TOL_DEG, (objective, sol.wrench, pred, v)


def test_check_motion_agrees_where_the_held_reading_does_not():
    force = mc.check_motion("paper", "norm")
    held = mc.check_motion("paper", "norm", fingers="held")
    assert [a.mid for a in force.arcs] == [a.mid for a in held.arcs] and len(force.arcs) == 7
    assert force.agreement >= 0.9 and held.agreement < 0.5
    assert all(a.end - a.start >= mc.MIN_ARC_DEG for a in force.arcs)
    up = next(a for a in force.arcs if a.pattern == "slip/slip/stick")
    assert up.predicted == "translate along (+0.00, +1.00)" and up.agree
    assert next(a for a in held.arcs if a.pattern == "slip/slip/stick").predicted == "static"


def test_motion_cli_json_and_errors(tmp_path, capsys):
    out = tmp_path / "m.json"
    assert main(["motion", "--grasp", "two_finger", "--objective", "norm", "--json", str(out)]) == 0
    assert "agreement per criterion: norm 100%" in capsys.readouterr().out
    data = json.loads(out.read_text())
    assert data[0]["criterion"] == "norm" and data[0]["fingers"] == "force" and data[0]["agreement"] == 1.0
    assert all(a["agree"] for a in data[0]["arcs"])
    with pytest.raises(SystemExit) as exc:
        main(["motion", "--fingers", "rigid"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "invalid choice: 'rigid'" in err and len(err.splitlines()) == 1
    assert main(["motion", "--eps", "1.5"]) == 2
    assert "eps must be in (0, 1)" in capsys.readouterr().err


def test_bad_fingers_are_a_value_error_naming_them():
    g = presets.paper()
    with pytest.raises(ValueError, match="unknown fingers 'rigid'; choose from force, held"):
        quality.impending_motion(g, ["stick", "slip", "separate"], fingers="rigid")
    with pytest.raises(ValueError, match="unknown fingers 'rigid'"):
        sweep(g, "norm", fingers="rigid")
    with pytest.raises(ValueError, match="needs the contact forces"):
        quality.impending_motion(g, ["stick", "slip", "separate"])
    with pytest.raises(ValueError, match="unknown fingers"):
        mc.check_motion("paper", "norm", fingers="loose")


def test_motion_inputs_that_would_give_numbers_for_nothing_are_refused():
    """A duration the world cannot step (whole control steps only), a zero or non-finite twist,
    and a non-positive moment of inertia are errors, never a number."""
    g = presets.paper()
    assert mc.control_steps(0.1, 0.02) == 5
    for bad in (0.01, 0.03, 0.0, -0.1):
        with pytest.raises(ValueError, match="duration must be a whole number >= 1 of control steps"):
            mc.check_motion("paper", duration=bad, step_deg=10)
    with pytest.raises(ValueError, match="two finite non-zero twists"):
        mc.twist_angle(g, [0, 0, 0], [1, 0, 0])
    for twist in ([np.nan, 0, 0], [np.inf, 0, 0]):
        with pytest.raises(ValueError, match="twist must be finite"):
            quality.motion_label(g, twist)
    for moment in (-1.0, 0.0, np.nan):
        with pytest.raises(ValueError, match="moment must be a positive number"):
            initial_twist(g, ["slip", "stick", "stick"], [1, 1, 1], [0.5, 0, 0], moment=moment)

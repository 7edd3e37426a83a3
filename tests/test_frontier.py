"""The benchmark's statistics (agents.stats), the per-episode evaluation, the
expert's design friction and the frontier's rules (agents.frontier)."""

import json

import gymnasium as gym
import numpy as np
import pytest

import graspgym  # noqa: F401
from agents import frontier, stats
from agents.evaluate import evaluate, evaluate_vector, make_env, pooled_means
from agents.expert import OptimalForceExpert, WrenchEstimator

BLIND = "graspgym/ThreeFingerBlind-v0"
NOMINAL = "graspgym/ThreeFinger-v0"


def test_wilson_matches_the_closed_form_and_covers_the_rate():
    lo, hi = stats.wilson(50, 100)
    assert lo == pytest.approx(0.4038, abs=1e-4) and hi == pytest.approx(0.5962, abs=1e-4)
    lo, hi = stats.wilson(200, 200)
    assert hi == 1.0 and lo == pytest.approx(0.98116, abs=1e-4)  # 1 / (1 + z^2 / n)
    for k in (0, 3, 17, 20):
        lo, hi = stats.wilson(k, 20)
        assert lo <= k / 20 <= hi
    with pytest.raises(ValueError, match="successes"):
        stats.wilson(5, 4)


def test_bootstrap_of_a_mean_is_seeded_and_near_the_normal_interval():
    x = np.random.default_rng(1).normal(size=400)
    ci = stats.bootstrap_ci(lambda idx: x[idx].mean(-1), len(x), seed=3)
    assert ci == stats.bootstrap_ci(lambda idx: x[idx].mean(-1), len(x), seed=3)
    half = 1.96 * x.std() / np.sqrt(len(x))
    assert ci[0] == pytest.approx(x.mean() - half, abs=0.25 * half)
    assert ci[1] == pytest.approx(x.mean() + half, abs=0.25 * half)


def test_iqm_drops_the_outer_quartiles():
    assert stats.iqm([1, 2, 3, 4, 100]) == pytest.approx(3.0)
    assert stats.iqm([0, 1, 1, 1, 1, 1, 1, 50]) == pytest.approx(1.0)


def test_stratified_bootstrap_resamples_within_each_task():
    scores = {"a": [0.0, 0.0, 0.0], "b": [1.0, 1.0, 1.0]}
    assert stats.stratified_bootstrap_ci(scores, np.mean, reps=200) == (0.5, 0.5)
    lo, hi = stats.stratified_bootstrap_ci({"a": [0.1, 0.5, 0.9, 0.3, 0.7]}, reps=500)
    assert 0.1 <= lo < stats.iqm([0.1, 0.5, 0.9, 0.3, 0.7]) < hi <= 0.9


def test_probability_of_improvement_and_profiles():
    assert stats.probability_of_improvement([2, 3], [0, 1]) == 1.0
    assert stats.probability_of_improvement([1, 1], [1, 1]) == 0.5
    assert stats.probability_of_improvement([0, 2], [1]) == 0.5
    prof = stats.performance_profile({"a": [0.0, 1.0], "b": [0.5, 2.0]}, [-1, 0.25, 1.5, 3], reps=100)
    assert prof["fraction"] == [1.0, 0.75, 0.25, 0.0]
    assert all(lo <= f <= hi for lo, f, hi in zip(prof["lo"], prof["fraction"], prof["hi"]))


def _expert_actor(venv, **kw):
    return frontier.expert_actor(venv, kw)


def test_per_episode_records_give_back_the_pooled_metrics_and_match_the_single_env():
    venv = gym.make_vec(BLIND, 6)
    m = evaluate_vector(_expert_actor(venv), venv, seed=40, per_episode=True)
    back = pooled_means(m["per_episode"])
    for key in ("success_rate", "mean_force_norm", "mean_objective_ratio"):
        assert back[key] == pytest.approx(m[key], rel=1e-12)
    env = make_env(BLIND)
    one = evaluate(OptimalForceExpert(env), env, 6, 40, per_episode=True)["per_episode"]
    for key in ("success", "length", "force_norm", "objective_ratio", "ratio_steps"):
        assert one[key] == pytest.approx(m["per_episode"][key], rel=1e-9), key


def test_design_friction_is_the_env_design_at_its_value_and_reaches_above_safety_one():
    env = make_env(NOMINAL)
    u = env.unwrapped
    obs, _ = env.reset(seed=3)
    default = OptimalForceExpert(env)
    same = OptimalForceExpert(env, design_friction=u.design_mu * u.safety)
    above = OptimalForceExpert(env, design_friction=1.5 * u.mu)
    np.testing.assert_allclose(same.forces(obs), default.forces(obs), rtol=1e-9)
    assert above.solver.grasp.contacts[0].mu == pytest.approx(1.5 * u.mu)
    assert np.sum(above.forces(obs)) < np.sum(default.forces(obs))  # more friction assumed: less squeeze
    with pytest.raises(ValueError, match="design_friction"):
        OptimalForceExpert(env, design_friction=0.0)


def test_estimator_smoothing_is_the_exponential_filter_of_the_raw_estimate():
    env = make_env(BLIND)
    raw, smooth = WrenchEstimator(env), WrenchEstimator(env, smoothing=0.4)
    obs, _ = env.reset(seed=5)
    expert = OptimalForceExpert(env)
    prev = None
    for step in range(6):
        r, s = raw(obs, [step == 0]), smooth(obs, [step == 0])
        expected = r if prev is None else 0.6 * r + 0.4 * prev
        np.testing.assert_allclose(s, expected, rtol=1e-12, atol=1e-12)
        prev = s
        obs, *_ = env.step(expert.predict(obs)[0])
    with pytest.raises(ValueError, match="smoothing"):
        WrenchEstimator(env, smoothing=1.0)


def test_a_larger_disturbance_keeps_the_sensor_scale():
    plain = frontier.evaluation_venv(NOMINAL, 3)
    large = frontier.evaluation_venv(NOMINAL, 3, {"largest_disturbance": [3.0, 3.0]})
    np.testing.assert_array_equal(plain.unwrapped.core.wrench_scale, large.unwrapped.core.wrench_scale)
    plain.reset(seed=0)
    large.reset(seed=0)
    assert [large.unwrapped.core.process(i).hi for i in range(3)] == [3.0] * 3  # each episode's top force
    assert [plain.unwrapped.core.process(i).hi for i in range(3)] == [2.0] * 3
    with pytest.raises(ValueError, match="largest_disturbance"):
        frontier.evaluation_venv(NOMINAL, 1, {"largest_disturbance": [2.0, 1.0]})


def _point(df, success, force, n=200):
    ci = list(stats.wilson(round(success * n), n))
    return {"design_friction": df, "success": success, "success_ci": ci, "force_norm": force}


def test_domination_needs_success_within_the_interval_and_no_more_force():
    points = [_point(0.2, 1.0, 2.5), _point(0.3, 0.99, 2.6), _point(0.4, 0.995, 1.8), _point(0.6, 0.9, 1.5)]
    points = frontier.mark_pareto(points)
    assert [p["pareto"] for p in points] == [True, False, True, True]
    held = stats.wilson(200, 200)[0]  # a policy that held 200 of 200
    assert frontier.dominated_by(held, 1.9, points)["design_friction"] == 0.4  # 199/200 overlaps
    assert frontier.dominated_by(held, 1.7, points) is None  # less force than any setting that holds
    assert frontier.dominated_by(stats.wilson(1000, 1000)[0], 1.9, points)["design_friction"] == 0.4
    assert frontier.dominated_by(1.0, 1.9, points) is None  # only 200/200 reaches 1, with 2.5 N
    assert frontier.dominated_by(1.0, 2.6, points)["design_friction"] == 0.2
    assert frontier.dominated_by(0.85, 1.6, points)["design_friction"] == 0.6
    assert frontier.reference_setting(2.0, points)["design_friction"] == 0.4
    assert frontier.reference_setting(1.0, points)["design_friction"] == 0.6


def test_conditions_leave_every_training_range():
    conds = frontier.beyond_training("graspgym/ThreeFingerUncertain-v0")
    lo, hi = 0.25, 0.5
    frictions = [c["env_kwargs"]["mu_range"][0] for n, c in conds.items() if n.startswith("friction")]
    assert min(frictions) < lo and max(frictions) > hi
    assert conds["disturbance 4.5 N"] == {"largest_disturbance": [4.5, 4.5]}
    assert not any(n.startswith("noise") for n in frontier.beyond_training(BLIND))  # no wrist sensor


@pytest.mark.long
def test_the_sweep_on_blind_holds_at_the_knee_and_marks_its_pareto_points():
    result = frontier.sweep(BLIND, 20, 10_000, factors=(0.5, 1.0, 1.5), refine=1, knobs=False, reps=100,
                            log=lambda *_: None)  # fmt: skip
    pts = result["points"]
    frictions = [p["design_friction"] for p in pts]
    assert 3 < len(pts) <= 6 and frictions == sorted(frictions)
    assert any(p["pareto"] for p in pts) and result["default"]["design_friction"] == pytest.approx(0.32)
    for p in pts:
        assert p["success_ci"][0] <= p["success"] <= p["success_ci"][1]
        assert p["force_norm_ci"][0] <= p["force_norm"] <= p["force_norm_ci"][1]


def test_the_evaluate_cli_writes_per_episode_outcomes_on_request(tmp_path):
    from agents.evaluate import main

    path = tmp_path / "m.json"
    argv = ["--policy", "expert", "--episodes", "3", "--seed", "7", "--json", str(path)]
    assert main([*argv, "--per-episode"]) == 0
    m = json.loads(path.read_text())
    assert len(m["per_episode"]["success"]) == 3
    assert sum(m["per_episode"]["success"]) / 3 == pytest.approx(m["success_rate"])
    assert main(["--policy", "expert", "--episodes", "1", "--json", str(path)]) == 0
    assert "per_episode" not in json.loads(path.read_text())


UNCERTAIN = "graspgym/ThreeFingerUncertain-v0"
DELAY = "graspgym/ThreeFingerDelay-v0"


def test_the_oracle_on_uncertain_designs_at_each_episodes_true_friction_and_mass():
    env = make_env(UNCERTAIN)
    u = env.unwrapped
    oracle = OptimalForceExpert(env, design_friction=1.2 * u.mu, oracle=True)
    told = OptimalForceExpert(env, design_friction=1.2 * u.mu)  # the same setting, not told
    assert oracle.told == ("friction", "mass") and told.told == ()
    mass, inertia = u.object_inertia()
    seen = set()
    for seed in (3, 4, 5):
        obs, info = env.reset(seed=seed)
        mu, m = info["episode_params"]["mu"], info["episode_params"]["mass"]
        seen.add(round(mu, 6))
        oracle.predict(obs)
        told.predict(obs)
        assert [c.mu for c in oracle.solver.grasp.contacts] == pytest.approx([1.2 * mu] * 3, rel=1e-12)
        assert told.solver.grasp.contacts[0].mu == pytest.approx(1.2 * u.mu)
        w2 = 15.0**2
        np.testing.assert_allclose(oracle.kp, [m * w2, m * w2, inertia * m / mass * w2], rtol=1e-12)
        assert u.world.mu == pytest.approx(mu)  # the world's friction this episode: what the oracle read
    assert len(seen) == 3


def test_the_oracle_on_blind_commands_what_the_expert_with_the_wrist_sensor_does():
    blind, nominal = make_env(BLIND), make_env(NOMINAL)
    ob, _ = blind.reset(seed=7)
    on, _ = nominal.reset(seed=7)
    oracle = OptimalForceExpert(blind, design_friction=0.5, oracle=True)
    sensed = OptimalForceExpert(nominal, design_friction=0.5)
    estimated = OptimalForceExpert(blind, design_friction=0.5)
    assert oracle.told == ("wrench",) and oracle.estimator is None and estimated.estimator is not None
    gap, estimate_gap = 0.0, 0.0
    for _ in range(200):
        fb = blind.unwrapped.action_to_force(oracle.predict(ob)[0])
        fn = nominal.unwrapped.action_to_force(sensed.predict(on)[0])
        gap = max(gap, np.abs(fb - fn).max())
        fe = blind.unwrapped.action_to_force(estimated.predict(ob)[0])  # on the same observations
        estimate_gap = max(estimate_gap, np.abs(fe - fn).max())
        ob, _, end_b, trunc_b, _ = blind.step(blind.unwrapped.force_to_action(fb))
        on, _, end_n, trunc_n, _ = nominal.step(nominal.unwrapped.force_to_action(fn))
        assert (end_b, trunc_b) == (end_n, trunc_n)
        if end_b or trunc_b:
            break
    assert gap < 1e-5  # the same episode, float32 actions apart
    assert estimate_gap > 1e-2  # the estimate is not the wrench


def test_the_oracle_on_delay_reads_the_current_wrench_not_the_late_noisy_reading():
    env = make_env(DELAY)
    obs, _ = env.reset(seed=2)
    oracle, sensed = OptimalForceExpert(env, oracle=True), OptimalForceExpert(env)
    diff = 0.0
    for _ in range(30):
        obs, _, end, trunc, info = env.step(oracle.predict(obs)[0])
        truth = info["disturbance"]  # the wrench the coming step applies
        np.testing.assert_allclose(oracle.forces(obs), sensed.forces(obs, wrench=truth), rtol=1e-12)
        diff = max(diff, np.abs(oracle.forces(obs) - sensed.forces(obs)).max())
        assert not (end or trunc)
    assert diff > 1e-2


def test_the_lagged_oracle_is_told_the_wrench_the_last_step_applied():
    env = make_env(DELAY)
    obs, _ = env.reset(seed=2)
    lagged, sensed = OptimalForceExpert(env, oracle=True, oracle_lag=1), OptimalForceExpert(env)
    current = OptimalForceExpert(env, oracle=True)
    applied, gap = env.unwrapped.wrench, 0.0  # at the start: the first wrench
    for step in range(20):
        action = lagged.predict(obs, episode_start=np.array([step == 0]))[0]
        expected = sensed.forces(obs, wrench=applied)
        np.testing.assert_allclose(env.unwrapped.action_to_force(action), expected, atol=1e-5)
        gap = max(gap, np.abs(current.forces(obs) - expected).max())
        coming = env.unwrapped.wrench  # what this step applies
        obs, *_ = env.step(action)
        applied = coming
    assert gap > 1e-3  # one step old is not the current wrench
    with pytest.raises(ValueError, match="oracle_lag"):
        OptimalForceExpert(make_env(UNCERTAIN), oracle=True, oracle_lag=1)
    with pytest.raises(ValueError, match="one observation per predict call"):
        lagged.predict(np.stack([obs, obs]))


def test_the_oracle_needs_something_hidden_and_does_not_estimate():
    assert frontier.hidden(NOMINAL) == () and frontier.hidden(DELAY) == ("wrench",)
    with pytest.raises(ValueError, match="hides none"):
        OptimalForceExpert(make_env(NOMINAL), oracle=True)
    with pytest.raises(ValueError, match="estimate_wrench=True and oracle=True"):
        OptimalForceExpert(make_env(DELAY), oracle=True, estimate_wrench=True)
    with pytest.raises(ValueError, match="hides nothing"):
        frontier.sweep(NOMINAL, 1, oracle=True, log=lambda *_: None)
    assert all(set(k) <= {"design_friction", "natural_frequency", "damping_ratio"}
               for k in frontier.knob_settings(DELAY, 0.3, oracle=True))  # fmt: skip


def test_the_margin_rule_beats_by_success_or_by_force_within_the_tie():
    setting = {"success": 1.0, "force_norm": 2.0}
    assert frontier.beats({"success": 0.99, "force_norm": 1.8}, setting)  # within 0.01, 0.9x
    assert not frontier.beats({"success": 0.985, "force_norm": 1.0}, setting)  # not within 0.01
    assert not frontier.beats({"success": 1.0, "force_norm": 1.81}, setting)  # 0.905x
    assert frontier.beats({"success": 0.95, "force_norm": 9.0}, {"success": 0.9, "force_norm": 1.0})
    assert not frontier.beats({"success": 0.94, "force_norm": 9.0}, {"success": 0.9, "force_norm": 1.0})


def test_winnable_where_an_oracle_point_beats_every_setting_and_not_elsewhere():
    experts = [_point(0.4, 1.0, 2.0), _point(0.6, 0.9, 1.5), _point(0.8, 0.5, 1.0)]
    win = frontier.winnable([_point(0.4, 1.0, 2.1), _point(0.5, 1.0, 1.7)], experts, ("wrench",))
    assert win["verdict"] == "winnable" and win["oracle"]["force_norm"] == 1.7
    assert win["force_ratio"] == pytest.approx(0.85) and win["not_beaten"] is None
    assert "wrench" in win["evidence"] and "0.850x" in win["evidence"]
    lose = frontier.winnable([_point(0.5, 1.0, 1.9), _point(0.7, 0.8, 1.2)], experts, ("wrench",))
    assert lose["verdict"] == "not winnable" and lose["force_ratio"] == pytest.approx(0.95)
    assert lose["oracle"]["force_norm"] == 1.9 and lose["not_beaten"]["force_norm"] == 2.0
    # 0.85x the best, but not 0.9x a setting of nearly its success with less force
    near = [*experts, _point(0.5, 0.97, 1.6)]
    tie = frontier.winnable([_point(0.5, 1.0, 1.7)], near)
    assert tie["verdict"] == "not winnable" and tie["force_ratio"] == pytest.approx(0.85)
    assert tie["not_beaten"]["force_norm"] == 1.6
    # a success gain of 0.05 wins whatever the force
    low = [_point(0.3, 0.86, 2.5), _point(0.5, 0.4, 1.5)]
    gain = frontier.winnable([_point(0.3, 0.95, 2.6)], low)
    assert gain["verdict"] == "winnable" and gain["force_ratio"] == pytest.approx(2.6 / 2.5)
    with pytest.raises(ValueError, match="empty"):
        frontier.winnable([], experts)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--task", NOMINAL, "--oracle"], "hides nothing"),
        (["--task", "graspgym/Nope-v0", "--oracle"], "Nope-v0"),
        (["--task", BLIND, "--oracle", "--episodes", "0"], "--episodes must be >= 1"),
        (["--task", UNCERTAIN, "--oracle", "--oracle-lag", "1"], "--oracle-lag must be >= 0 and needs"),
        (["--task", BLIND, "--oracle-lag", "1"], "without --oracle"),
    ],
)
def test_the_frontier_cli_rejects_bad_input_in_one_line(capsys, argv, message):
    assert frontier.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err

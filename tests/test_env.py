import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest

import graspgym
from agents.expert import OptimalForceExpert
from graspgym.envs.disturbances import PROCESSES, make_disturbance
from graspgym.envs.world import GraspWorld

ENV_ID = "graspgym/ThreeFinger-v0"


def rollout(env, seed, steps=60, policy=None, options=None):
    obs, info = env.reset(seed=seed, options=options)
    rng = np.random.default_rng(123)
    out = [obs]
    rewards, infos = [], [info]
    for _ in range(steps):
        a = (
            policy.predict(obs)[0]
            if policy
            else rng.uniform(-0.2, 0.2, 3).astype(np.float32)
            + env.unwrapped.force_to_action(info["optimal_normal_forces"])
        )
        obs, r, term, trunc, info = env.step(a)
        out.append(obs)
        rewards.append(r)
        infos.append(info)
        if term or trunc:
            break
    return np.array(out), np.array(rewards), infos


def test_registered_and_listed():
    assert ENV_ID in graspgym.ENV_IDS and ENV_ID in gym.registry
    env = gym.make("graspgym:graspgym/ThreeFinger-v0")
    assert env.spec.max_episode_steps == 200


def test_gymnasium_and_sb3_checkers_without_warnings():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(gym.make(ENV_ID).unwrapped)
        sb3_check_env(gym.make(ENV_ID).unwrapped, warn=True)
        check_env(gym.make(ENV_ID, render_mode="rgb_array").unwrapped)
    assert not [str(w.message) for w in caught]


def test_same_seed_same_rollout_bitwise_and_different_seeds_differ():
    a = gym.make(ENV_ID, objective="entropy")
    b = gym.make(ENV_ID, objective="entropy")
    rollout(b, 9)  # b has a history; it must not matter
    oa, ra, ia = rollout(a, 3)
    ob, rb, ib = rollout(b, 3)
    np.testing.assert_array_equal(oa, ob)
    np.testing.assert_array_equal(ra, rb)
    for x, y in zip(ia, ib):
        for k in ("optimal_normal_forces", "mu_ratio", "pose_error", "normal_forces"):
            np.testing.assert_array_equal(x[k], y[k])
        assert (
            x["pattern"] == y["pattern"]
            and x["objective_ratio"] == y["objective_ratio"]
            or (np.isnan(x["objective_ratio"]) and np.isnan(y["objective_ratio"]))
        )
    oc, _, _ = rollout(a, 4)
    assert not np.array_equal(oa[:10], oc[:10])


@pytest.mark.parametrize(
    "bad", [np.array([np.nan, 0, 0]), np.array([np.inf, 0, 0]), np.zeros(2), np.zeros((1, 3))]
)
def test_bad_actions_raise_and_leave_the_state_alone(bad):
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    u = env.unwrapped
    before = u.world.pose_error.copy(), u.command, u.np_random.bit_generator.state
    with pytest.raises(ValueError, match="action"):
        env.step(bad)
    assert np.array_equal(u.world.pose_error, before[0]) and np.array_equal(u.command, before[1])
    assert u.np_random.bit_generator.state == before[2]


def test_is_success_marks_the_last_step():
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    _, _, term, _, info = env.step(np.array([1.0, -1.0, -1.0], np.float32))  # shove it sideways
    while not term:
        assert info["is_success"] is True
        _, _, term, _, info = env.step(np.array([1.0, -1.0, -1.0], np.float32))
    assert info["is_success"] is False


def test_out_of_range_actions_are_clipped():
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0)
    np.testing.assert_allclose(env.action_to_force([5.0, -5.0, 0.0]), [env.max_force, 0.0, env.max_force / 2])
    f = np.array([1.0, 2.5, 0.3])
    np.testing.assert_allclose(env.action_to_force(env.force_to_action(f)), f, atol=1e-6)
    res = gym.make(ENV_ID, action_mode="residual").unwrapped
    res.reset(seed=0)
    np.testing.assert_allclose(res.action_to_force(np.zeros(3)), res.residual_base())
    np.testing.assert_allclose(
        res.action_to_force(res.force_to_action(res.residual_base() + 0.2)),
        res.residual_base() + 0.2,
        atol=1e-6,
    )


def test_reset_option_fixes_the_disturbance():
    env = gym.make(ENV_ID)
    _, info = env.reset(
        seed=0, options={"disturbance": {"process": "constant", "theta": 1.2, "magnitude": 1.5}}
    )
    np.testing.assert_allclose(info["disturbance"], [1.5 * np.cos(1.2), 1.5 * np.sin(1.2), 0.0])
    for _ in range(5):
        _, _, _, _, info = env.step(env.action_space.sample())
    np.testing.assert_allclose(info["disturbance"][:2], [1.5 * np.cos(1.2), 1.5 * np.sin(1.2)])
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"gravity": 1})
    with pytest.raises(ValueError, match="unknown disturbance process"):
        env.reset(options={"disturbance": {"process": "storm"}})


def test_bad_constructor_arguments():
    with pytest.raises(ValueError, match="objective"):
        gym.make(ENV_ID, objective="l3")
    with pytest.raises(ValueError, match="action_mode"):
        gym.make(ENV_ID, action_mode="delta")
    with pytest.raises(ValueError, match="max_force"):
        gym.make(ENV_ID, max_force=-1.0)
    with pytest.raises(ValueError, match="unknown reward weight"):
        gym.make(ENV_ID, reward_weights={"speed": 1.0})


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        ({"observe_wrench": "False"}, "observe_wrench must be True or False, got 'False'"),
        ({"shaping": "no"}, "shaping must be True or False, got 'no'"),
        ({"gamma": 2}, "gamma must be in [0, 1], got 2"),
        ({"gamma": float("nan")}, "gamma must be in [0, 1], got nan"),
        ({"gamma": "x"}, "gamma must be a number, got 'x'"),
        ({"reward_weights": {"pose": -1}}, "reward weight 'pose' must be a finite number >= 0, got -1"),
    ],
)
def test_bad_flags_discounts_and_weights_are_value_errors_naming_them(kwargs, needle):
    """A string is not a flag (``bool("False")`` is true), a discount is in [0, 1] and a
    reward weight is >= 0 (the rules fix the terms' signs)."""
    with pytest.raises(ValueError) as exc:
        gym.make(ENV_ID, **kwargs)
    assert needle in str(exc.value)
    with pytest.raises(ValueError, match="full_info must be True or False"):
        gym.make_vec(ENV_ID, num_envs=2, full_info="yes")
    assert gym.make(ENV_ID, observe_wrench=np.bool_(False)).observation_space.shape == (15,)


def test_a_negative_first_magnitude_is_refused_and_the_env_keeps_its_state():
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=0)
    spec = {"process": "constant", "theta": 1.2, "magnitude": -1.0}
    needle = r"options\[.disturbance.\]\[.magnitude.\] must be a positive finite number"
    with pytest.raises(ValueError, match=needle):
        env.reset(options={"disturbance": spec})
    np.testing.assert_array_equal(env.unwrapped.core.observation()[0], obs)


@pytest.mark.parametrize("process", PROCESSES)
@pytest.mark.parametrize("objective", graspgym.OBJECTIVES)
def test_optimal_force_controller_holds_every_episode(process, objective):
    env = gym.make(ENV_ID, disturbance=process, objective=objective)
    expert = OptimalForceExpert(env)
    for seed in range(8):
        obs, _ = env.reset(seed=seed)
        for _ in range(200):
            obs, _, term, trunc, info = env.step(expert.predict(obs)[0])
            assert not term, (seed, info["pose_error"])
            if trunc:
                break
        assert trunc and info["is_success"] is True


@pytest.mark.parametrize("deg", np.arange(0.0, 360.0, 15.0))
def test_statics_fidelity_hold_below_and_slip_above_the_friction_cone(deg):
    """Forces designed for mu_design; the world has mu_world < mu_design. Where
    the statics' friction ratio at mu_world is below 0.9 the object holds;
    where it is above 1.15 (excess >= 5% of the load) it slips."""
    from graspgym import solve_forces
    from graspgym.quality import friction_ratio

    mu_world, load = 0.3, 2.0
    world = GraspWorld(mu=mu_world)
    t = np.radians(deg)
    w = load * np.array([np.cos(t), np.sin(t), 0.0])
    for mu_design in (0.25, 0.45):
        sol = solve_forces(world.grasp.with_mu(mu_design), w, "norm")
        ratio = np.nanmax(friction_ratio(sol.normal, sol.tangential, mu_world))
        excess = np.max(np.abs(sol.tangential) - mu_world * sol.normal)
        world.reset()
        for _ in range(50):  # one second
            world.step(sol.normal, w)
        drift = np.hypot(*world.pose_error[:2])
        if ratio < 0.9:
            assert drift < 0.002, (mu_design, ratio, drift)
        elif ratio > 1.15 and excess > 0.05 * load:
            assert drift > 0.01, (mu_design, ratio, drift)


def test_measured_contact_forces_match_the_statics():
    from graspgym import solve_forces

    world = GraspWorld(mu=0.4)
    w = np.array([0.8, -1.1, 0.0])
    sol = solve_forces(world.grasp.with_mu(0.3), w, "entropy")
    for _ in range(20):
        world.step(sol.normal, w)
    np.testing.assert_allclose(world.contact_normal, sol.normal, atol=2e-3)
    np.testing.assert_allclose(world.contact_tangent, sol.tangential, atol=2e-2)


def test_rendering_returns_an_image_and_costs_nothing_otherwise(monkeypatch):
    env = gym.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (480, 480, 3) and frame.dtype == np.uint8 and frame.std() > 0
    from graspgym.envs import rendering

    quiet = gym.make(ENV_ID)
    monkeypatch.setattr(rendering.Renderer, "draw", lambda *a: (_ for _ in ()).throw(AssertionError))
    quiet.reset(seed=0)
    quiet.step(quiet.action_space.sample())


def test_vector_envs_wrappers_and_pickling():
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    for mode in ("sync", "async"):
        venv = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode=mode)
        obs, _ = venv.reset(seed=0)
        assert obs.shape == (2, 18)
        obs, r, term, trunc, info = venv.step(venv.action_space.sample())
        assert r.shape == (2,)
        venv.close()
    # forkserver workers start a fresh interpreter: the "module:" prefix imports graspgym there
    sub = make_vec_env("graspgym:" + ENV_ID, n_envs=2, vec_env_cls=SubprocVecEnv, seed=0)
    assert sub.reset().shape == (2, 18)
    sub.step(np.zeros((2, 3), np.float32))
    sub.close()
    env = gym.wrappers.RecordEpisodeStatistics(gym.make(ENV_ID))
    env.reset(seed=0)
    for _ in range(300):
        _, _, term, trunc, info = env.step(env.action_space.sample())
        if term or trunc:
            assert "episode" in info
            break
    clone = pickle.loads(pickle.dumps(gym.make(ENV_ID)))
    assert clone.reset(seed=0)[0].shape == (18,)


@pytest.mark.parametrize("grasp, n", [("two_finger", 2), ("four_finger", 4), ("paper", 3)])
def test_polygon_grasp_env_follows_the_finger_count(grasp, n):
    from gymnasium.utils.env_checker import check_env

    env = gym.make("graspgym/PolygonGrasp-v0", grasp=grasp)
    assert env.action_space.shape == (n,) and env.observation_space.shape == (9 + 3 * n,)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert not [str(w.message) for w in caught]
    expert = OptimalForceExpert(env)
    for seed in range(4):
        obs, _ = env.reset(seed=seed)
        for _ in range(200):
            obs, _, term, trunc, info = env.step(expert.predict(obs)[0])
            assert not term, (grasp, seed, info["pose_error"])
            if trunc:
                break
    frame = gym.make("graspgym/PolygonGrasp-v0", grasp=grasp, render_mode="rgb_array")
    frame.reset(seed=0)
    assert frame.render().shape == (480, 480, 3)


def test_any_convex_polygon_grasp_can_be_simulated():
    from graspgym import presets

    tri = presets.polygon(
        [(-1.0, -0.8), (1.0, -0.8), (0.0, 1.2)], [(0, 0.5), (1, 0.5), (2, 0.5)], name="triangle"
    )
    env = gym.make("graspgym/PolygonGrasp-v0", grasp=tri)
    expert = OptimalForceExpert(env)
    obs, _ = env.reset(
        seed=1, options={"disturbance": {"process": "constant", "theta": 4.0, "magnitude": 1.0}}
    )
    for _ in range(100):
        obs, _, term, _, info = env.step(expert.predict(obs)[0])
        assert not term
    with pytest.raises(ValueError, match="outline"):
        gym.make("graspgym/PolygonGrasp-v0", grasp=graspgym.Grasp((graspgym.Contact((0, 1), (0, -1)),) * 2))


def test_decode_observation_inverts_the_scaling():
    env = gym.make(ENV_ID, obs_noise=0.0)
    u = env.unwrapped
    obs, info = env.reset(seed=2)
    for _ in range(5):  # near the optimum, so the object moves a little
        obs, _, _, _, info = env.step(u.force_to_action(1.05 * info["optimal_normal_forces"]))
    wrench, pose, vel = u.decode_observation(obs)
    np.testing.assert_allclose(wrench, u.measured_wrench, rtol=1e-6)
    np.testing.assert_allclose(pose, u.world.pose_error, rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(vel, u.world.velocity, rtol=1e-5, atol=1e-9)


def test_fingers_on_one_side_are_measured_apart():
    from graspgym import presets, solve_forces

    # two fingers under the bottom edge, one on top: their normals coincide
    g = presets.polygon(
        [(-1, -1), (1, -1), (1, 1), (-1, 1)], [(0, 0.25), (0, 0.75), (2, 0.5), (3, 0.5)], name="pair"
    )
    world = GraspWorld(g, mu=0.4)
    assert np.abs(world.normals @ world.normals.T - 1).min() < 1e-12  # two normals coincide
    w = np.array([0.7, 0.4, 0.0])
    sol = solve_forces(world.grasp.with_mu(0.3), w, "entropy")
    for _ in range(20):
        world.step(sol.normal, w)
    np.testing.assert_allclose(world.contact_normal, sol.normal, atol=2e-3)


@pytest.mark.parametrize(
    "spec, needle",
    [
        ({"foo": 1}, "unknown disturbance arguments ['foo']"),
        ({"magnitude": 3}, "magnitude must be a range (lo, hi)"),
        ({"walk_angle": float("nan")}, "walk_angle must be a finite number >= 0, got nan"),
        ({"impulse_scale": -1.0}, "impulse_scale must be a finite number >= 0"),
        ({"impulse_steps": 1.5}, "impulse_steps must be a whole number of steps >= 1, got 1.5"),
    ],
)
def test_bad_disturbance_arguments_are_value_errors_naming_them(spec, needle):
    with pytest.raises(ValueError) as exc:
        make_disturbance(spec)
    assert needle in str(exc.value)


def test_horizon_alone_is_the_time_limit_of_both_envs():
    """The drop penalty is sized for ``horizon`` steps, so ``horizon`` alone ends the episodes
    there (a registered time limit of 200 would let a late drop outearn a held episode)."""
    env = gym.make(ENV_ID, horizon=5)
    env.reset(seed=0)
    ends = []
    for _ in range(5):
        _, _, term, trunc, _ = env.step(env.unwrapped.force_to_action(env.unwrapped.core.base[0]))
        ends.append((term, trunc))
    assert ends == [(False, False)] * 4 + [(False, True)]
    venv = gym.make_vec(ENV_ID, num_envs=2, horizon=5)
    venv.reset(seed=0)
    core = venv.unwrapped.core
    truncs = [venv.step(core.force_to_action(core.base, core.base))[3].tolist() for _ in range(5)]
    assert truncs == [[False, False]] * 4 + [[True, True]]
    short = gym.make_vec(ENV_ID, num_envs=1, horizon=50, max_episode_steps=3)  # a shorter limit wins
    short.reset(seed=0)
    core = short.unwrapped.core
    assert [short.step(core.force_to_action(core.base, core.base))[3][0] for _ in range(3)][-1]


def test_disturbance_arguments_are_kept_as_the_checked_numbers():
    """A string that passes as a number is stored as the number (it crashed mid-episode), a zero
    first magnitude is refused (no optimum to compare with), and a warm-up grid is checked."""
    env = gym.make(ENV_ID, disturbance={"process": "piecewise", "switch_prob": "0.5"})
    env.reset(seed=0)
    env.step(env.action_space.sample())
    assert env.unwrapped.disturbance.params["switch_prob"] == 0.5
    with pytest.raises(ValueError, match="must be a positive finite number, got 0.0"):
        env.reset(options={"disturbance": {"process": "constant", "theta": 0.0, "magnitude": 0.0}})
    with pytest.raises(ValueError, match="seed must be a whole number"):
        env.reset(seed=True)
    d = make_disturbance("piecewise")
    with pytest.raises(ValueError, match=r"step_deg must be in \(0, 360\]"):
        d.grid(0)
    with pytest.raises(ValueError, match="magnitudes must hold at least one force"):
        d.grid(magnitudes=[])


@pytest.mark.parametrize("env_id", [ENV_ID, "graspgym/RandomGrasp-v0"])
def test_a_copy_mid_episode_steps_only_after_a_reset_then_as_its_original(env_id):
    """copy.deepcopy and pickle restart the world (its contact state cannot
    be copied): the copy refuses to step before a reset, then follows its original bitwise."""
    import copy

    from gymnasium.error import ResetNeeded

    env = gym.make(env_id)
    env.reset(seed=0)
    env.action_space.seed(0)
    a = env.action_space.sample()
    env.step(a)
    for clone in (copy.deepcopy(env), pickle.loads(pickle.dumps(env))):
        with pytest.raises(ResetNeeded, match="reset it before stepping"):
            clone.step(a)
        np.testing.assert_array_equal(clone.reset(seed=3)[0], env.reset(seed=3)[0])
        for _ in range(10):
            np.testing.assert_array_equal(clone.step(a)[0], env.step(a)[0])


def test_a_vector_copy_steps_once_every_sub_env_is_reset():
    import copy

    from gymnasium.error import ResetNeeded

    venv = gym.make_vec(ENV_ID, num_envs=3)
    venv.reset(seed=0)
    venv.action_space.seed(0)
    venv.step(venv.action_space.sample())
    core = copy.deepcopy(venv).unwrapped.core
    core.reset([0, 2])
    with pytest.raises(ResetNeeded, match=r"not reset yet: \[1\]"):
        core.step(np.zeros((3, core.n)))
    core.reset([1])  # partial resets that cover every sub-env
    core.step(np.zeros((3, core.n)))

import json

import gymnasium as gym
import numpy as np
import pytest
import yaml

import graspgym  # noqa: F401
from agents.assets import shipped_policy
from agents.evaluate import METRICS, evaluate, evaluate_specs
from agents.evaluate import main as evaluate_main
from agents.expert import ConstantSqueeze, OptimalForceExpert, RandomPolicy
from agents.imitation import BCConfig, action_error, collect, fit
from graspgym.envs.disturbances import PROCESSES

ENV_ID = "graspgym/ThreeFinger-v0"
TINY_PPO = {"n_timesteps": 256, "n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 1}
TINY_WARM = {
    "bc": {"expert_steps": 400, "dagger_iterations": 1, "dagger_steps": 200, "epochs": 2},
    "eval": {"freq": 128, "episodes": 1},
}


@pytest.mark.parametrize("process", PROCESSES)
def test_expert_holds_at_least_99_percent(process):
    env = gym.make(ENV_ID, disturbance=process)
    result = evaluate(OptimalForceExpert(env), env, episodes=25, seed=100)
    assert result["success_rate"] >= 0.99
    assert result["mean_objective_ratio"] < 1.1


def test_expert_accepts_batches_and_speaks_sb3():
    env = gym.make(ENV_ID)
    expert = OptimalForceExpert(env)
    obs, _ = env.reset(seed=0)
    single, state = expert.predict(obs, state=None, episode_start=None, deterministic=True)
    batch, _ = expert.predict(np.stack([obs, obs]))
    assert state is None and single.shape == (3,) and batch.shape == (2, 3)
    np.testing.assert_array_equal(batch[0], single)
    assert env.action_space.contains(single)
    with pytest.raises(ValueError, match="observation must have shape"):
        expert.predict(np.zeros(5))


def test_evaluation_is_deterministic_for_a_seed():
    env = gym.make(ENV_ID)
    a = evaluate(RandomPolicy(env, seed=3), env, episodes=3, seed=7)
    b = evaluate(RandomPolicy(env, seed=3), gym.make(ENV_ID), episodes=3, seed=7)
    a.pop("step_time_us"), b.pop("step_time_us")
    assert a == b
    e1 = evaluate_specs(["expert"], episodes=2, seed=5)["expert"]
    e2 = evaluate_specs(["expert"], episodes=2, seed=5)["expert"]
    e1.pop("step_time_us"), e2.pop("step_time_us")
    assert e1 == e2


def test_constant_squeeze_holds_every_direction_when_it_says_so():
    env = gym.make(ENV_ID, max_force=20.0)
    squeeze = ConstantSqueeze(env)
    assert squeeze.holds_all
    grasp = env.unwrapped.design_grasp
    G_n, G_t = grasp.normal_tangent_matrices()
    F = env.unwrapped.disturbance.max_magnitude
    for deg in np.arange(0.5, 360, 7.0):  # off the LP's grid
        w = F * np.array([np.cos(np.radians(deg)), np.sin(np.radians(deg)), 0.0])
        ft = np.linalg.solve(G_t, -w - G_n @ squeeze.squeeze)
        assert np.all(np.abs(ft) <= grasp.mu * squeeze.squeeze * 1.01 + 1e-9)
    assert not ConstantSqueeze(gym.make(ENV_ID, max_force=6.0)).holds_all


def test_behaviour_cloning_reduces_the_action_error_on_held_out_states():
    from stable_baselines3 import PPO

    env = gym.make(ENV_ID)
    expert = OptimalForceExpert(env)
    model = PPO("MlpPolicy", env, seed=0, device="cpu", policy_kwargs={"net_arch": [64, 64]})
    obs, act, ret = collect(env, expert, 3000, seed=0)
    held_obs, held_act, _ = collect(env, expert, 1000, seed=500)
    before = action_error(model, held_obs, held_act)
    after = fit(model, obs, act, ret, BCConfig(epochs=15), seed=0)
    held = action_error(model, held_obs, held_act)
    assert after < before and held < 0.25 * before


@pytest.mark.long
@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_off_policy_algorithms_train_from_the_clone(tmp_path, algo):
    from agents.policies import load_policy
    from agents.train import train

    params = {
        "n_timesteps": 300,
        "env_kwargs": {"disturbance": "constant"},
        "learning_starts": 100,
        "batch_size": 32,
        "policy_kwargs": "dict(net_arch=[32, 32])",
    }
    if algo == "sac":
        params["normalize"] = "dict(norm_obs=True, norm_reward=False)"
    warm = {
        "bc": {"expert_steps": 300, "dagger_iterations": 1, "dagger_steps": 100, "epochs": 2},
        "eval": {"freq": 150, "episodes": 1},
    }
    out = tmp_path / f"{algo}.zip"
    meta = train(
        algo, "entropy", None, 0, str(out), hyperparams=params, warm=warm, log_dir=str(tmp_path), progress=0
    )
    assert meta["algo"] == algo and out.exists() and out.with_suffix(".safetensors").exists()
    assert meta["timesteps"] == 300
    assert meta["env_kwargs"] == {"disturbance": "constant", "objective": "entropy"}
    assert meta["normalize"] == (algo == "sac")
    if algo == "sac":
        assert out.with_suffix(".vecnormalize.pkl").exists()
    env = gym.make(ENV_ID)
    obs = env.reset(seed=0)[0]
    action, _ = load_policy(str(out.with_suffix("")), env).predict(obs, deterministic=True)
    assert env.action_space.contains(action)
    sb3, _ = load_policy(str(out), env, trust_pickle=True).predict(obs, deterministic=True)
    np.testing.assert_array_equal(action, sb3)  # the safe file acts as SB3's zip beside it


def test_tiny_end_to_end_training_save_load_evaluate(tmp_path, capsys):
    from agents.train import train

    out = tmp_path / "tiny.zip"
    meta = train(
        "ppo", "norm", None, 0, str(out), hyperparams=TINY_PPO, warm=TINY_WARM, log_dir=str(tmp_path / "runs")
    )
    assert out.exists() and out.with_suffix(".json").exists()
    assert meta["train_wall_time_s"] > 0 and meta["timesteps"] == 256
    # RL Zoo's run folder: Monitor logs and the hyperparameters it read from rlzoo.yml
    run = tmp_path / "runs" / "ppo" / "graspgym-ThreeFinger-v0_1"
    assert meta["zoo_run"] == str(run) and list(run.glob("*monitor.csv"))
    saved = yaml.load((run / "graspgym-ThreeFinger-v0" / "config.yml").read_text(), Loader=yaml.UnsafeLoader)
    # the string rlzoo.yml holds, evaluated by agents.zoo_config (RL Zoo evaluates nothing)
    assert dict(saved)["n_steps"] == 64 and dict(saved)["policy_kwargs"] == {"net_arch": [128, 128]}
    stem = str(out.with_suffix(""))
    assert evaluate_main(["--policy", stem, "--episodes", "2", "--json", str(tmp_path / "r.json")]) == 0
    data = json.loads((tmp_path / "r.json").read_text())
    assert set(METRICS) <= set(data)
    assert data["episodes"] == 2


@pytest.mark.parametrize("objective", ["norm", "minimax", "entropy"])
def test_shipped_policy_loads_and_holds(objective):
    path = shipped_policy(objective)
    meta = json.loads(shipped_policy(f"{objective}.json").read_text())
    assert meta["train_wall_time_s"] < 15 * 60
    result = evaluate_specs([str(path)], objective, episodes=5, seed=2024)[str(path)]
    assert result["success_rate"] >= 0.8


@pytest.mark.parametrize("mode", ["none", "bc", "dagger"])
def test_warm_start_modes_are_recorded_and_none_clones_nothing(tmp_path, mode):
    from agents.train import train

    out = tmp_path / f"{mode}.zip"
    params = {**TINY_PPO, "n_timesteps": 128}
    meta = train(
        "ppo",
        "norm",
        None,
        0,
        str(out),
        hyperparams=params,
        warm=TINY_WARM,
        warm_start=mode,
        log_dir=str(tmp_path / "runs"),
        progress=False,
    )
    saved = json.loads(out.with_suffix(".json").read_text())
    assert saved["warm_start"] == mode and out.with_suffix(".safetensors").exists()
    fits = {"none": 0, "bc": 1, "dagger": 2}[mode]  # BC, then one DAgger round in TINY_WARM
    assert len(meta["bc_action_mse"]) == fits
    assert meta["bc_env_steps"] == {"none": 0, "bc": 400, "dagger": 600}[mode]


def test_scratch_training_reads_the_scratch_hyperparameters():
    from agents.train import zoo_conf_file

    assert zoo_conf_file("ppo", warm_start="none").endswith("rlzoo_scratch.yml")
    assert zoo_conf_file("sac", warm_start="none").endswith("rlzoo_sac_scratch.yml")
    assert zoo_conf_file("ppo", warm_start="bc").endswith("rlzoo.yml")
    with pytest.raises(ValueError, match="unknown warm start 'clone'"):
        zoo_conf_file("ppo", warm_start="clone")


def test_shipped_scratch_policy_learned_without_the_expert_and_holds():
    path = shipped_policy("scratch/ppo_norm")
    meta = json.loads(shipped_policy("scratch/ppo_norm.json").read_text())
    assert meta["warm_start"] == "none" and meta["bc_env_steps"] == 0 and meta["bc_action_mse"] == []
    assert meta["train_wall_time_s"] < 20 * 60 and meta["normalize"]
    result = evaluate_specs([str(path)], "norm", episodes=5, seed=2024)[str(path)]
    assert result["success_rate"] >= 0.8 and result["mean_objective_ratio"] < 1.5


def test_train_cli_bad_input_is_one_line_and_status_2(capsys, tmp_path):
    from agents.train import main as train_main

    bad = (
        (["--env", "graspgym/Nope-v0"], "unknown env id 'graspgym/Nope-v0'"),
        (["--algo", "dqn"], "invalid choice: 'dqn'"),
        (["--conf-file", str(tmp_path / "missing.yml")], "no RL Zoo config file"),
        (["--warm-config", str(tmp_path / "missing.yml")], "no warm-start config file"),
        (["--warm-start", "clone"], "invalid choice: 'clone'"),
    )
    for argv, message in bad:
        with pytest.raises(SystemExit) as exit_:
            train_main(argv)
        err = capsys.readouterr().err
        assert exit_.value.code == 2 and message in err and err.count("\n") == 1, err


def test_unknown_policy_is_a_clear_error(capsys):
    assert evaluate_main(["--policy", "nope.zip", "--episodes", "1"]) == 2
    assert "neither one of expert, random, squeeze" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize("objective", ["norm"])
def test_full_training_reaches_the_targets(tmp_path, objective):
    from agents.train import train

    out = tmp_path / objective
    meta = train("ppo", objective, None, 1, str(out), log_dir=str(tmp_path))
    result = evaluate_specs([str(out)], objective, episodes=100, seed=0)[str(out)]
    assert result["success_rate"] >= 0.98 and result["mean_objective_ratio"] <= 1.15
    assert meta["train_wall_time_s"] < 15 * 60


@pytest.mark.long
def test_demo_writes_the_report_and_its_figures(tmp_path):
    from agents.demo import run_demo

    report = run_demo(tmp_path, episodes=1, seed=0)
    text = report.read_text()
    names = ("paper/norm_friction.png", "policy/policy_norm_forces.png", "episode.gif", "episode_strip.png")
    for name in names:
        assert (tmp_path / name).exists() and name in text
    assert "| shipped norm policy |" in text and "| expert |" in text


def test_unloadable_policies_are_one_line_errors(capsys, tmp_path):
    corrupt = tmp_path / "corrupt.zip"
    corrupt.write_text("not a model")
    corrupt.with_suffix(".json").write_text('{"algo": "ppo"}')
    foreign = tmp_path / "foreign.zip"
    foreign.write_text("not a model")
    foreign.with_suffix(".json").write_text('{"algo": "tqc"}')
    bad_safe = tmp_path / "bad.safetensors"
    bad_safe.write_text("not tensors")
    bad_safe.with_suffix(".json").write_text(
        json.dumps({"policy": {"format": "graspgym-policy/1", "activation": "tanh"}})
    )
    for spec, needle, trust in (
        (corrupt, f"could not load '{corrupt}' as a PPO model", True),
        (foreign, "is a 'tqc' model (sidecar); loadable: ppo, sac, td3", True),
        (tmp_path, "is not an RLlib checkpoint directory", False),  # no ray needed to say so
        (tmp_path / "bad", "could not read safe policy", False),
    ):
        trusting = ["--trust-pickle"] if trust else []
        assert evaluate_main(["--policy", str(spec), "--episodes", "1", *trusting]) == 2
        err = capsys.readouterr().err
        assert needle in err and err.count("\n") == 1, err


def test_a_shipped_policy_is_found_by_its_name_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no experiments/policies here: the installed agents/shipped answers
    from agents.policies import load_policy, policy_env_kwargs, resolve

    assert resolve("random_grasp") == str(shipped_policy("random_grasp"))
    assert resolve("expert") == "expert" and resolve("nope") == "nope"
    (tmp_path / "norm.zip").write_bytes(b"")  # a local file of that name wins over the shipped one
    assert resolve("norm") == "norm"
    env = gym.make("graspgym/ThreeFinger-v0")
    obs, _ = env.reset(seed=0)
    a, _ = load_policy("scratch/ppo_norm", env).predict(obs, deterministic=True)
    b, _ = load_policy(str(shipped_policy("scratch/ppo_norm")), env).predict(obs, deterministic=True)
    assert np.array_equal(a, b)
    assert policy_env_kwargs("blind") == policy_env_kwargs(str(shipped_policy("blind")))


@pytest.mark.slow
def test_ppo_from_scratch_reaches_the_targets(tmp_path):
    """The shipped scratch/ppo_norm's command (the fast backend, under a minute here)."""
    from agents.train import train

    out = tmp_path / "ppo_norm"
    meta = train("ppo", "norm", None, 0, str(out), warm_start="none", log_dir=str(tmp_path), progress=False)
    result = evaluate_specs([str(out)], "norm", episodes=100, seed=0)[str(out)]
    assert result["success_rate"] >= 0.95 and result["mean_objective_ratio"] <= 1.3
    assert meta["warm_start"] == "none" and meta["train_wall_time_s"] < 20 * 60


def test_outputs_and_policies_are_checked_before_the_long_work(tmp_path, capsys):
    """An unwritable --json, or a policy for another observation space, is one line and
    exit 2 before any episode or graph runs (nothing written)."""
    from agents.demo import run_demo

    blocker = tmp_path / "a_file"
    blocker.write_text("")
    assert evaluate_main(["--policy", "expert", "--episodes", "1", "--json", str(blocker / "r.json")]) == 2
    out = capsys.readouterr()
    assert f"cannot write {blocker / 'r.json'}" in out.err and "| success" not in out.out
    with pytest.raises(ValueError, match=r"policy '.*random_grasp' takes observations of shape \(31,\)"):
        run_demo(tmp_path / "demo", episodes=1, policy=str(shipped_policy("random_grasp")))
    assert not (tmp_path / "demo").exists()


def test_policy_graphs_take_any_number_of_fingers():
    from agents.policy_graph import policy_overlay

    env = gym.make("graspgym/PolygonGrasp-v0")
    overlay = policy_overlay(OptimalForceExpert(env), env, step_deg=120.0, settle_steps=4, average_steps=2)
    assert overlay.normal.shape == (3, env.unwrapped.n) == (3, 4) and np.isfinite(overlay.normal).all()

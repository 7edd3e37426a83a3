"""RL Zoo compatibility: rlzoo*.yml through rl_zoo3's own loader, training and
loading through its command lines, and Optuna tuning through agents.tune."""

import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest
import yaml

import graspgym
from agents.assets import config_file

pytest.importorskip("rl_zoo3", reason="RL Zoo is the optional extra 'zoo'")

ROOT = Path(__file__).resolve().parent.parent
ZOO_FILES = {"ppo": "rlzoo.yml", "sac": "rlzoo_sac.yml", "td3": "rlzoo_td3.yml"}
TINY = ["-params", "n_envs:2", "n_steps:64", "batch_size:64", "n_epochs:1"]


def _run(module: str, *args: str) -> subprocess.CompletedProcess:
    """``python -m module args`` from the repository root (its graspgym wins)."""
    cmd = [sys.executable, "-m", module, *args]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("algo", sorted(ZOO_FILES))
def test_every_registered_id_reads_through_rl_zoo3s_loader(algo, tmp_path):
    from rl_zoo3.exp_manager import ExperimentManager

    path = config_file(ZOO_FILES[algo])
    ids = set(yaml.safe_load(path.read_text()))
    assert ids == set(graspgym.ENV_IDS)  # every id, the variants included
    for env_id in graspgym.ENV_IDS:
        exp = ExperimentManager(None, algo, env_id, str(tmp_path), config=str(path))
        params, _ = exp.read_hyperparameters()
        assert params["policy"] == "MlpPolicy" and params["n_timesteps"] > 0


@pytest.mark.long
def test_rl_zoo3_train_saves_and_enjoy_loads(tmp_path):
    from agents.evaluate import evaluate
    from agents.policies import load_policy

    env_id = "graspgym/ThreeFinger-v0"
    logs = tmp_path / "logs"
    common = ["--algo", "ppo", "--env", env_id, "--gym-packages", "graspgym", "-f", str(logs)]
    conf = ["--conf-file", "experiments/configs/rlzoo.yml"]
    train = _run(
        "rl_zoo3.train",
        *common,
        *conf,
        *TINY,
        *("-n", "256", "--eval-freq", "128", "--eval-episodes", "1", "--seed", "3", "--num-threads", "1"),
    )
    assert train.returncode == 0, train.stderr[-2000:]
    run = logs / "ppo" / "graspgym-ThreeFinger-v0_1"
    model = run / "graspgym-ThreeFinger-v0.zip"
    assert model.exists() and (run / "best_model.zip").exists()
    saved = yaml.load((run / "graspgym-ThreeFinger-v0" / "config.yml").read_text(), Loader=yaml.UnsafeLoader)
    assert dict(saved)["learning_rate"] == 5.0e-5  # from rlzoo.yml; n_steps from -params
    assert dict(saved)["n_steps"] == 64

    enjoy = _run("rl_zoo3.enjoy", *common, "--no-render", "-n", "250", "--deterministic")
    assert enjoy.returncode == 0, enjoy.stderr[-2000:]
    assert "Loading" in enjoy.stdout and str(model) in enjoy.stdout

    # the same file through graspgym's loader and the paper's measures
    env = gym.make(env_id)
    metrics = evaluate(load_policy(str(model), env, trust_pickle=True), env, episodes=1, seed=0)
    assert 0.0 <= metrics["success_rate"] <= 1.0 and metrics["mean_length"] >= 1


def test_rl_zoo3_train_names_an_unknown_id():
    result = _run("rl_zoo3.train", "--env", "graspgym/Nope-v0", "--gym-packages", "graspgym")
    assert result.returncode != 0 and "graspgym/Nope-v0 not found in gym registry" in result.stderr


@pytest.mark.long
def test_tuning_writes_a_resumable_study_and_an_entry_rl_zoo_reads(tmp_path):
    import argparse

    import optuna
    from rl_zoo3.exp_manager import ExperimentManager

    from agents.tune import tune

    env_id, storage, out = (
        "graspgym/ThreeFinger-v0",
        f"sqlite:///{tmp_path / 'study.db'}",
        tmp_path / "best.yml",
    )
    kwargs = dict(evaluations=2, eval_episodes=1, hyperparams={"n_envs": 1}, log_dir=str(tmp_path))
    tune(env_id, 2, 128, storage, "tiny", str(out), **kwargs)
    study = optuna.load_study(study_name="tiny", storage=storage)
    first = [t.params for t in study.trials]
    assert len(first) == 2
    entry = yaml.safe_load(out.read_text())[env_id]
    best = study.best_trial
    assert (
        entry["n_steps"] == 2 ** best.params["n_steps_pow"]
        and entry["learning_rate"] == best.params["learning_rate"]
    )
    assert entry["n_envs"] == 1 and entry["n_timesteps"] == 30000  # the rest of the rlzoo.yml entry

    # resuming tops the study up to the requested number of trials
    tune(env_id, 3, 128, storage, "tiny", str(out), **kwargs)
    study = optuna.load_study(study_name="tiny", storage=storage)
    assert len(study.trials) == 3 and [t.params for t in study.trials[:2]] == first

    # the entry is a valid rlzoo.yml entry: RL Zoo builds the model it describes
    args = argparse.Namespace(env_kwargs=None)
    exp = ExperimentManager(
        args, "ppo", env_id, str(tmp_path / "zoo"), eval_freq=-1, config=str(out), device="cpu"
    )
    model, _ = exp.setup_experiment()
    entry = yaml.safe_load(out.read_text())[env_id]
    assert model.n_steps == entry["n_steps"] and model.gamma == pytest.approx(entry["gamma"])
    assert entry["policy_kwargs"].startswith("dict(net_arch=")


def test_tune_cli_bad_input_is_one_line_and_status_2(capsys, tmp_path):
    from agents.tune import main as tune_main

    base = ["--trials", "1", "--timesteps", "64", "--storage", f"sqlite:///{tmp_path / 's.db'}"]
    bad = (
        (["--env", "graspgym/Nope-v0"], "unknown env id 'graspgym/Nope-v0'"),
        (["--env", "graspgym/ThreeFinger-v0", "--algo", "a2c"], "invalid choice: 'a2c'"),
        (
            ["--env", "graspgym/ThreeFinger-v0", "--conf-file", str(tmp_path / "no.yml")],
            "no RL Zoo config file",
        ),
        (["--env", "graspgym/ThreeFinger-v0", "--storage", "bogus://x"], "bad storage 'bogus://x'"),
        (["--env", "graspgym/ThreeFinger-v0", "--seed", "-1"], "seed must be a whole number >= 0, got -1"),
        (["--env", "graspgym/ThreeFinger-v0", "--eval-episodes", "0"], "eval_episodes must be a whole"),
        (
            ["--env", "graspgym/ThreeFinger-v0", "--timesteps", "10"],
            "timesteps must be >= evaluations x n_envs",
        ),
    )
    for argv, message in bad:
        with pytest.raises(SystemExit) as exit_:
            tune_main(base + argv)
        err = capsys.readouterr().err
        assert exit_.value.code == 2 and message in err and err.count("\n") == 1, err


def test_rl_zoo_files_are_read_as_values_and_code_in_them_is_refused(tmp_path, capsys):
    """RL Zoo evaluates strings and runs .py configs; graspgym hands it evaluated values
    (agents.zoo_config), so a config's code runs only with --trust-config."""
    import torch.nn as nn

    from agents.train import main as train_main
    from agents.tune import main as tune_main
    from agents.zoo_config import literal, zoo_overrides

    assert literal("dict(net_arch=dict(pi=[64], vf=[64]), activation_fn=nn.Tanh, log_std_init=-1.0)") == {
        "net_arch": {"pi": [64], "vf": [64]},
        "activation_fn": nn.Tanh,
        "log_std_init": -1.0,
    }
    for name in ZOO_FILES.values():  # every shipped entry reads without running anything
        for env_id in yaml.safe_load(config_file(name).read_text()):
            zoo_overrides(config_file(name), env_id)
    marker = tmp_path / "ran"
    code = f"__import__('pathlib').Path({str(marker)!r}).write_text('x')"
    env_id = "graspgym/ThreeFinger-v0"
    cases = {
        "evaluated.yml": ({env_id: {"policy": "MlpPolicy", "policy_kwargs": code}}, "is code, not a value"),
        "wrapped.yml": ({env_id: {"policy": "MlpPolicy", "env_wrapper": "os.system"}}, "names code"),
        "config.py": ("hyperparams = {}", "must be YAML (.yml or .yaml)"),
    }
    for file, (content, message) in cases.items():
        path = tmp_path / file
        path.write_text(content if isinstance(content, str) else yaml.safe_dump(content))
        train_args = ["--algo", "ppo", "--warm-start", "none", "--backend", "sb3", "--conf-file", str(path)]
        for main, argv in (
            (train_main, [*train_args, "--out", str(tmp_path / "p")]),
            (tune_main, ["--env", env_id, "--trials", "1", "--timesteps", "64", "--conf-file", str(path)]),
        ):
            with pytest.raises(SystemExit) as exit_:
                main(argv)
            err = capsys.readouterr().err
            assert exit_.value.code == 2 and message in err and "--trust-config" in err, err
    assert not marker.exists()
    assert zoo_overrides(tmp_path / "evaluated.yml", env_id, trust_config=True) == {}  # RL Zoo's to run

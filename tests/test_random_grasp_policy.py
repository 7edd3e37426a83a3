"""The shipped RandomGrasp-v0 policy (experiments/train_random_grasp.py): it
loads through the safe loader, holds held-out levels near the optimum, and
its sidecar records the held-out figures it was shipped with."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

import graspgym  # noqa: F401
from agents.assets import shipped_policy
from agents.evaluate import main as evaluate_main
from agents.policies import load_policy
from agents.safe_policy import SafePolicy

ROOT = Path(__file__).resolve().parent.parent
STEM = ROOT / "experiments" / "policies" / "random_grasp"
sys.path.insert(0, str(ROOT / "experiments"))

from generalization import HELD_OUT, held_out  # noqa: E402


def test_sidecar_records_the_target_on_the_held_out_levels():
    meta = json.loads(STEM.with_suffix(".json").read_text())
    figures = meta["held_out"]
    assert figures["first_level"] == HELD_OUT and figures["levels"] == 200
    assert figures["policy"]["episodes"] == figures["expert"]["episodes"] == 200
    assert figures["policy"]["success_rate"] >= 0.95
    assert figures["policy"]["mean_objective_ratio"] <= 1.3
    assert figures["expert"]["success_rate"] == 1.0
    assert meta["policy"]["env_id"] == "graspgym/RandomGrasp-v0"
    assert not STEM.with_suffix(".zip").exists()  # no pickle ships


def test_policy_holds_held_out_levels_near_the_optimum():
    assert shipped_policy("random_grasp") == STEM  # as package data
    policy = load_policy(str(STEM), None)
    assert isinstance(policy, SafePolicy)
    result = held_out(lambda env: policy, 10)
    assert result["success_rate"] >= 0.9
    assert result["mean_objective_ratio"] <= 1.3
    again = held_out(lambda env: load_policy(str(STEM), None), 10)
    assert again == {**result, "step_time_us": again["step_time_us"]}  # deterministic


def test_evaluate_cli_runs_the_policy_on_held_out_levels(tmp_path, capsys):
    out = tmp_path / "eval.json"
    args = ["--policy", str(STEM), "--env", "graspgym/RandomGrasp-v0", "--episodes", "3"]
    args += ["--env-kwargs", json.dumps({"start_level": HELD_OUT}), "--json", str(out)]
    assert evaluate_main(args) == 0
    result = json.loads(out.read_text())
    assert result["episodes"] == 3
    assert np.isfinite(result["mean_objective_ratio"])
    assert "| success |" in capsys.readouterr().out


def test_cloned_mlp_is_written_as_it_acts(tmp_path):
    """The safe format reproduces the MLP's action, its output scale and the
    observation normalization included (agents.imitation)."""
    import torch as th

    from agents.imitation import MLP, ObsNorm, fit_mlp
    from agents.safe_policy import read_policy, write_policy

    rng = np.random.default_rng(0)
    obs = (rng.standard_normal((512, 7)) * [1, 2, 3, 0.1, 5, 1, 1] + 4).astype(np.float32)
    target = np.tanh(obs[:, :2] / 4).astype(np.float32) * 0.2 - 0.7
    norm = ObsNorm(obs)
    th.manual_seed(0)
    net = MLP(7, 2, (32, 32))
    before = float(np.mean((net.act(norm(obs)) - target) ** 2))
    after = fit_mlp(net, norm(obs), target, epochs=40, batch_size=64)
    assert after < 0.1 * before
    write_policy(
        tmp_path / "p", net.layers(), algo="dagger", activation="relu", squash=False, action_low=-np.ones(2),
        action_high=np.ones(2), obs_shape=(7,), env_id="none", env_kwargs={}, obs_norm=norm.spec(),
    )  # fmt: skip
    loaded = read_policy(tmp_path / "p")
    np.testing.assert_allclose(loaded.predict(obs)[0], net.act(norm(obs)), atol=1e-5)


@pytest.mark.long
def test_quick_training_run_writes_a_loadable_policy(tmp_path):
    from train_random_grasp import Config, main

    cfg = Config(quick=True, work=str(tmp_path))
    assert main(cfg) == 0
    meta = json.loads((tmp_path / "quick" / "random_grasp.json").read_text())
    assert meta["held_out"]["levels"] == 20
    assert len(meta["rounds"]) == 2 and meta["rounds"][-1]["states"] > meta["rounds"][0]["states"]
    policy = load_policy(str(tmp_path / "quick" / "random_grasp"), None)
    assert policy.predict(np.zeros(31, np.float32))[0].shape == (3,)


@pytest.mark.parametrize(
    "change, name", [({"rounds": -1}, "rounds"), ({"noise": -0.1}, "noise"), ({"hidden": ()}, "hidden")]
)
def test_training_refuses_bad_arguments_before_any_work(tmp_path, capsys, change, name):
    from train_random_grasp import Config, main

    assert main(Config(work=str(tmp_path / "work"), **change)) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("train_random_grasp: error: ") and name in err and "\n" not in err
    assert not (tmp_path / "work").exists()


def test_generalization_cells_are_reused_only_under_their_own_settings(tmp_path):
    """The committed cells ran under the script's defaults (the plain command reuses them);
    a run with another budget refuses them instead of relabelling their numbers."""
    from generalization import OUT, Config, run_cell, settings

    cells = sorted((OUT / "cells").glob("*.json"))
    assert len(cells) == 15
    assert all(json.loads(f.read_text())["settings"] == settings(Config()) for f in cells)
    (tmp_path / "cells").mkdir()
    (tmp_path / "cells" / cells[0].name).write_bytes(cells[0].read_bytes())
    reused = json.loads(cells[0].read_text())
    L, seed = reused["num_levels"], reused["seed"]
    assert run_cell(Config(), L, seed, tmp_path / "cells") == reused
    with pytest.raises(ValueError, match="ran under .* not .*'total_timesteps': 60000"):
        run_cell(Config(total_timesteps=60_000), L, seed, tmp_path / "cells")

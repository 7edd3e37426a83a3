"""Resumable training: a run killed (SIGKILL) after its first checkpoint,
rerun with the same command, resumes from the checkpoint and ends at the same
total step count, its learning curve continued (every backend)."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest
import yaml

from agents.checkpoint import checkpoint_dir

ENV_ID = "graspgym/ThreeFinger-v0"


def _kill_after_first_checkpoint(argv, out, timeout=180.0) -> dict:
    """Start ``argv``, SIGKILL it once ``out``'s checkpoint exists; the checkpoint's state."""
    run = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    state = checkpoint_dir(out) / "state.json"
    deadline = time.monotonic() + timeout
    while not state.exists() and run.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert run.poll() is None, f"the run ended before its first checkpoint: {run.stderr.read()[-2000:]}"
    os.kill(run.pid, signal.SIGKILL)
    run.wait()
    assert run.returncode == -signal.SIGKILL
    return json.loads(state.read_text())


def _rerun(argv, out, total: int, killed: dict, every: int) -> dict:
    done = subprocess.run(argv, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    meta = json.loads(out.with_suffix(".json").read_text())
    before = [p["step"] for p in killed["keeper"]["curve"]]
    steps = [p["step"] for p in meta["curve"]]
    assert meta["timesteps"] == total and 0 < meta["resumed_from"] < total
    assert steps[: len(before)] == before  # the curve continues the killed run's
    assert steps == sorted(set(steps)) and steps[0] == 0 and steps[-1] >= total - every
    assert len(steps) > len(before)
    return meta


@pytest.mark.parametrize("module", ["agents.fast_ppo", "agents.fast_recurrent"])
def test_fast_backend_resumes_a_killed_run(tmp_path, module):
    out = tmp_path / "p"
    argv = [sys.executable, "-m", module, "--out", str(out), "--total-timesteps", "16384"]
    argv += ["--checkpoint-freq", "1024", "--num-envs", "8", "--num-steps", "32", "--num-minibatches", "4"]
    argv += ["--update-epochs", "2", "--eval-freq", "2048", "--eval-episodes", "2"]
    killed = _kill_after_first_checkpoint(argv, out)
    assert "checkpoint" in checkpoint_dir(out).name and 1024 <= killed["step"] < 16384
    meta = _rerun(argv, out, 16384, killed, 2048)
    assert meta["resumed_from"] == killed["step"]
    assert [p["step"] for p in meta["curve"]] == list(range(0, 16385, 2048))  # none lost or repeated


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_sb3_backend_resumes_a_killed_run(tmp_path, algo):
    tiny = {
        "ppo": {"n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 1},
        "sac": {"learning_starts": 64, "batch_size": 32, "buffer_size": 5000, "train_freq": 1},
    }[algo]
    entry = {"policy": "MlpPolicy", "n_timesteps": 3072, "policy_kwargs": "dict(net_arch=[32, 32])", **tiny}
    entry["normalize"] = "dict(norm_obs=True, norm_reward=False)"
    conf = tmp_path / "zoo.yml"
    conf.write_text(yaml.safe_dump({ENV_ID: entry}))
    warm = tmp_path / "warm.yml"
    warm.write_text(yaml.safe_dump({algo: {"eval": {"freq": 512, "episodes": 1, "seed": 1000}}}))
    out = tmp_path / "p"
    argv = [sys.executable, "-m", "agents.train", "--algo", algo, "--warm-start", "none", "--backend", "sb3"]
    argv += [
        "--conf-file",
        str(conf),
        "--warm-config",
        str(warm),
        "--out",
        str(out),
        "--checkpoint-freq",
        "256",
    ]
    argv += ["--log-dir", str(tmp_path / "runs"), "--timesteps", "3072"]
    killed = _kill_after_first_checkpoint(argv, out)
    meta = _rerun(argv, out, 3072, killed, 512)
    assert meta["resumed_from"] == killed["sb3"]["counters"]["num_timesteps"]
    if algo == "sac":  # the replay buffer came back with the run
        assert killed["sb3"]["replay"]["pos"] > 0


def test_a_swap_cut_short_leaves_a_checkpoint_and_damage_is_named(tmp_path):
    """A kill between the swap's two renames leaves the folder missing and .tmp and .old
    complete: load reads the newer .tmp (or .old when .tmp was cut short while written).
    A checkpoint that does not read is a ValueError naming its folder, never a traceback."""
    import numpy as np

    from agents import checkpoint

    folder = tmp_path / "p.checkpoint"
    checkpoint.save(folder, {"x": np.arange(3.0)}, {"step": 1})
    folder.rename(tmp_path / "p.checkpoint.old")
    checkpoint.save(tmp_path / "p.checkpoint.tmp", {"x": np.arange(4.0)}, {"step": 2})  # the complete .tmp
    assert not folder.exists() and checkpoint.exists(folder)
    tensors, state = checkpoint.load(folder)
    assert state == {"step": 2} and tensors["x"].tolist() == [0.0, 1.0, 2.0, 3.0]
    (tmp_path / "p.checkpoint.tmp" / "state.json").write_text('{"step": ')  # cut short while written
    assert checkpoint.load(folder)[1] == {"step": 1}
    checkpoint.save(folder, {"x": np.arange(2.0)}, {"step": 3})
    (folder / "state.json").write_text("[1]")
    with pytest.raises(ValueError, match=r"p\.checkpoint holds no state object"):
        checkpoint.load(folder)
    (folder / "state.safetensors").write_bytes(b"garbage")
    (folder / "state.json").write_text("{}")
    with pytest.raises(ValueError, match=r"p\.checkpoint does not read"):
        checkpoint.load(folder)

    @checkpoint.reading
    def resume(folder, state):
        return state["adam_step"]

    lacks = r"p\.checkpoint lacks what a resume reads \(KeyError\('adam_step'\)\)"
    with pytest.raises(ValueError, match=lacks):
        resume(folder, {})

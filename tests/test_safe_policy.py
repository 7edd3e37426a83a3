"""The safe policy format: the shipped policies act as the SB3 zips they were
converted from, and no loading command unpickles a file unless told to."""

import base64
import json
import pickle
import subprocess
import sys
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import graspgym  # noqa: F401
from agents.assets import shipped_policy
from agents.evaluate import evaluate
from agents.evaluate import main as evaluate_main
from agents.policies import UntrustedPickle, load_policy, sidecar
from agents.safe_policy import FORMAT, read_policy, write_policy

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = ("norm", "minimax", "entropy", "blind", "delay", "uncertain")
SHIPPED += ("scratch/sac_norm",)  # scratch/ppo_norm is the fast backend's: no SB3 zip (test_fast_ppo.py)


def _observations(env, policy, episodes: int = 1) -> np.ndarray:
    """Observations the policy visits, and random ones well outside them."""
    obs = []
    for seed in range(episodes):
        o, _ = env.reset(seed=seed)
        for _ in range(200):
            obs.append(o)
            o, _, term, trunc, _ = env.step(policy.predict(o, deterministic=True)[0])
            if term or trunc:
                break
    rng = np.random.default_rng(0)
    noise = 3.0 * rng.standard_normal((200, len(obs[0]))).astype(np.float32)
    return np.concatenate([np.array(obs, np.float32), noise])


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_safe_policy_acts_as_its_sb3_zip_bitwise(name):
    stem = shipped_policy(name)
    meta = sidecar(stem)
    assert meta["policy"]["format"] == FORMAT and meta["policy"]["env_id"] == meta["env_id"]
    env = gym.make(meta["env_id"], **meta["env_kwargs"])
    safe = load_policy(str(stem), env)
    sb3 = load_policy(str(shipped_policy(name + ".zip")), env, trust_pickle=True)
    X = _observations(env, safe)
    np.testing.assert_array_equal(safe.predict(X)[0], sb3.predict(X, deterministic=True)[0])
    for x in X[::25]:
        np.testing.assert_array_equal(safe.predict(x)[0], sb3.predict(x, deterministic=True)[0])
    a = evaluate(safe, env, episodes=1, seed=77)
    b = evaluate(sb3, env, episodes=1, seed=77)
    a.pop("step_time_us"), b.pop("step_time_us")
    assert a == b


def test_safe_policy_stem_and_files_name_the_same_policy():
    stem = shipped_policy("norm")
    env = gym.make("graspgym/ThreeFinger-v0")
    obs = env.reset(seed=3)[0]
    names = (stem, f"{stem}.safetensors", f"{stem}.json")
    actions = [load_policy(str(p), env).predict(obs)[0] for p in names]
    for a in actions[1:]:
        np.testing.assert_array_equal(a, actions[0])


def test_written_policy_normalizes_and_stacks_frames(tmp_path):
    """A hand-made MLP: action = clip(W2 tanh(W1 x + b1) + b2) of the normalized, stacked observation."""
    rng = np.random.default_rng(1)
    W1, b1 = rng.standard_normal((4, 6)), rng.standard_normal(4)
    W2, b2 = rng.standard_normal((2, 4)), rng.standard_normal(2)
    mean, var = rng.standard_normal(6), rng.uniform(0.5, 2.0, 6)
    norm = {"mean": mean, "var": var, "epsilon": 1e-8, "clip": 5.0}
    write_policy(
        tmp_path / "p",
        [(W1, b1), (W2, b2)],
        algo="ppo",
        activation="tanh",
        squash=False,
        action_low=[-1, -1],
        action_high=[1, 1],
        obs_shape=(3,),
        env_id="graspgym/ThreeFinger-v0",
        env_kwargs={},
        obs_norm=norm,
        frame_stack=2,
    )
    policy = read_policy(tmp_path / "p")

    def reference(stacked):
        x = np.clip((stacked - mean) / np.sqrt(var + 1e-8), -5, 5).astype(np.float32)
        f = lambda M: M.astype(np.float32)  # noqa: E731
        return np.clip(f(W2) @ np.tanh(f(W1) @ x + f(b1)) + f(b2), -1, 1)

    o1, o2, o3 = (rng.standard_normal(3).astype(np.float32) for _ in range(3))
    steps = ((o1, True), (o2, False), (o3, True))
    got = [policy.predict(o, episode_start=np.array([s]))[0] for o, s in steps]
    want = [reference(np.concatenate([np.zeros(3), o1])), reference(np.concatenate([o1, o2]))]
    want.append(reference(np.concatenate([np.zeros(3), o3])))  # a new episode forgets the old frames
    for g, w in zip(got, want):
        np.testing.assert_allclose(g, w, rtol=1e-5, atol=1e-6)


# -- files whose unpickling creates a marker ---------------------------------------------


class _Marker:
    """Unpickling calls ``open(path, "w")``: the file's existence proves code ran."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return open, (self.path, "w")


def _evil_files(root: Path, marker: Path) -> dict[str, Path]:
    """An SB3 zip (cloudpickled ``data`` entry), ``.vecnormalize.pkl`` statistics
    and an RLlib checkpoint directory, each making ``marker`` when unpickled."""
    root.mkdir(parents=True, exist_ok=True)
    payload = base64.b64encode(pickle.dumps(_Marker(marker))).decode()
    data = {"policy_class": {":type:": "<class 'type'>", ":serialized:": payload}}
    zip_path = root / "norm.zip"
    with zipfile.ZipFile(zip_path, "w") as z:
        z.writestr("data", json.dumps(data))
        z.writestr("_stable_baselines3_version", "2.3.0")
    zip_path.with_suffix(".json").write_text(json.dumps({"algo": "ppo", "normalize": True, "env_kwargs": {}}))
    pkl = root / "norm.vecnormalize.pkl"
    pkl.write_bytes(pickle.dumps(_Marker(marker)))
    ckpt = root / "checkpoint"
    ckpt.mkdir(exist_ok=True)
    (ckpt / "rllib_checkpoint.json").write_text(json.dumps({"type": "Algorithm"}))
    (ckpt / "class_and_ctor_args.pkl").write_bytes(pickle.dumps(_Marker(marker)))
    return {"zip": zip_path, "stem": root / "norm", "pkl": pkl, "rllib": ckpt}


def test_the_evil_files_do_run_code_when_trusted(tmp_path):
    """The control: these files are what the refusals below protect against."""
    marker = tmp_path / "ran"
    files = _evil_files(tmp_path / "evil", marker)
    with pytest.raises(ValueError):  # the zip unpickles (and then is no model)
        load_policy(str(files["zip"]), None, trust_pickle=True)
    assert marker.exists()
    marker.unlink()
    pickle.loads(files["pkl"].read_bytes())  # what SB3's VecNormalize.load does with the statistics
    assert marker.exists()


def test_loading_refuses_pickles_without_trust_and_runs_nothing(tmp_path, capsys):
    marker = tmp_path / "ran"
    files = _evil_files(tmp_path / "evil", marker)
    for spec in files.values():
        with pytest.raises(UntrustedPickle, match="--trust-pickle"):
            load_policy(str(spec), None)
        assert evaluate_main(["--policy", str(spec), "--episodes", "1"]) == 2
        err = capsys.readouterr().err
        assert "--trust-pickle" in err and err.count("\n") == 1, err
    from graspgym.cli import main as graspgym_main

    assert graspgym_main(["demo", "--policy", str(files["zip"]), "--out", str(tmp_path / "demo")]) == 2
    err = capsys.readouterr().err
    assert "--trust-pickle" in err and err.count("\n") == 1, err
    assert not marker.exists()


@pytest.mark.parametrize(
    "command",
    [
        ["experiments/policy_graphs.py", "--policies", "{dir}"],
        ["experiments/compare_policies.py", "--policies", "{dir}", "--episodes", "1", "--out", "{out}"],
        ["experiments/robustness.py", "--policies", "{dir}", "--episodes", "1", "--out", "{out}"],
        ["-m", "agents.safe_policy", "{dir}/norm.zip"],
    ],
)
def test_every_loading_command_refuses_pickles_without_trust(tmp_path, command):
    marker = tmp_path / "ran"
    files = _evil_files(tmp_path / "evil", marker)
    args = [a.format(dir=files["zip"].parent, out=tmp_path / "out") for a in command]
    if args[0].endswith(".py"):
        args[0] = str(ROOT / args[0])
    done = subprocess.run([sys.executable, *args], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 2, done.stderr[-2000:]
    err = done.stderr.strip()
    assert "--trust-pickle" in err and "\n" not in err, err
    assert not marker.exists()


def _tampered(tmp_path, name: str, edit, shipped: str = "delay") -> Path:
    """A shipped policy (``delay``: with observation statistics) copied to ``tmp_path / name``,
    its sidecar's spec passed through ``edit``."""
    stem = shipped_policy(shipped)
    out = tmp_path / name
    out.with_suffix(".safetensors").write_bytes(stem.with_suffix(".safetensors").read_bytes())
    meta = json.loads(stem.with_suffix(".json").read_text())
    edit(meta["policy"])
    out.with_suffix(".json").write_text(json.dumps(meta))
    return out


@pytest.mark.parametrize(
    "edit, needle",
    [
        (lambda p: p.update(layers=0), "layers must be a whole number >= 1"),
        (lambda p: p.update(recurrent=[1]), "recurrent must be null or"),
        (lambda p: p.pop("squash"), "'squash'"),
        (lambda p: p["obs_norm"].update(epsilon="a"), "could not convert string to float"),
        (lambda p: p["obs_norm"].update(mean=[0.0]), "obs_norm's mean and var must be 18 numbers"),
        (lambda p: p.update(action_low=[-1.0]), "action_low and action_high must be 3 numbers"),
    ],
)
def test_a_tampered_sidecar_is_a_value_error_naming_the_files(tmp_path, edit, needle):
    """A sidecar whose spec does not fit the weights never loads as another policy."""
    stem = _tampered(tmp_path, "p", edit)
    with pytest.raises(ValueError) as exc:
        read_policy(stem)
    assert needle in str(exc.value) and str(stem.with_suffix(".safetensors")) in str(exc.value), exc.value


def test_malformed_sidecars_and_a_zip_without_one_are_refused(tmp_path, capsys):
    from agents.safe_policy import main as convert

    stem = _tampered(tmp_path, "p", lambda p: None)
    stem.with_suffix(".json").write_bytes(b"\xff\xfe")
    with pytest.raises(ValueError, match=r"p\.json has no readable 'policy' entry"):
        read_policy(stem)
    stem.with_suffix(".json").write_text("[1]")
    with pytest.raises(ValueError, match=r"p\.json must hold a JSON object, got list"):
        sidecar(stem)
    stem.with_suffix(".json").write_text('{"policy": null}')
    with pytest.raises(ValueError, match="policy format must be"):
        read_policy(stem)
    zipped = tmp_path / "bare.zip"
    zipped.write_bytes(shipped_policy("norm.zip").read_bytes())  # an SB3 zip without its sidecar
    with pytest.raises(SystemExit) as exit_:
        convert(["--trust-pickle", str(zipped)])
    assert exit_.value.code == 2 and "has no sidecar" in capsys.readouterr().err
    assert not zipped.with_suffix(".safetensors").exists()

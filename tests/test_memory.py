"""Memory (agents.memory): the frame stack is the last k observations, zero
padded, in training and evaluation alike; RecurrentPPO and frame-stacked
policies act the same in memory, from the safe format and from SB3's zip;
agents.train trains them reproducibly and resumably and refuses what they
do not support."""

import json
import sys

import gymnasium as gym
import numpy as np
import pytest
import yaml
from safetensors.numpy import load_file
from stable_baselines3.common.vec_env import VecFrameStack, VecNormalize

import graspgym  # noqa: F401
from agents.evaluate import evaluate, evaluate_specs, evaluate_vector, vector_actor
from agents.memory import FrameStack, stack_env
from agents.policies import load_policy, raw_policy, sidecar
from agents.policy_graph import policy_overlay
from agents.safe_policy import from_sb3, read_policy
from agents.safe_policy import main as safe_main
from agents.train import main as train_main
from agents.train import train
from agents.vec_env import make_vec_env

from .test_resume import _kill_after_first_checkpoint, _rerun

BLIND = "graspgym/ThreeFingerBlind-v0"


@pytest.fixture(autouse=True)
def _one_torch_thread():
    """Small LSTMs run several times faster on one thread than contending for two."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def test_frame_stack_is_the_last_k_observations_zero_padded():
    """VecFrameStack on the training env, FrameStack (evaluation, the safe format) and
    Gymnasium's FrameStackObservation (zero padding) all give [o_{t-k+1}, ..., o_t]
    with zeros before an episode's first observation."""
    k, n = 3, 2
    raw, stacked = make_vec_env(BLIND, n_envs=n, seed=4), VecFrameStack(make_vec_env(BLIND, n, 4), k)
    stack = FrameStack(k)
    history = [[] for _ in range(n)]  # each env's observations since its episode began
    obs, s = raw.reset(), stacked.reset()
    starts = np.ones(n, bool)
    rng = np.random.default_rng(0)
    boundaries = 0
    for _ in range(60):
        for i in range(n):
            history[i] = [obs[i]] if starts[i] else [*history[i], obs[i]]
        want = np.stack([np.concatenate([np.zeros(15)] * max(k - len(h), 0) + h[-k:]) for h in history])
        np.testing.assert_array_equal(s, want)
        np.testing.assert_array_equal(stack.push(obs, starts), want)
        actions = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
        obs, _, starts, _ = raw.step(actions)
        s, *_ = stacked.step(actions)
        boundaries += starts.sum()
    assert boundaries >= 4  # episodes ended and the stack restarted from zeros

    env = gym.make(BLIND)
    wrapped = gym.wrappers.FrameStackObservation(gym.make(BLIND), k, padding_type="zero")
    single = FrameStack(k)
    for seed in (1, 2):
        o, _ = env.reset(seed=seed)
        w, _ = wrapped.reset(seed=seed)
        start = True
        for _ in range(30):
            np.testing.assert_array_equal(single.push(o, np.array([start])), w.reshape(-1))
            a = rng.uniform(-1, 1, 3).astype(np.float32)
            (o, _, term, trunc, _), (w, *_) = env.step(a), wrapped.step(a)
            start = False
            if term or trunc:
                break


def _tiny_model(algo: str, k: int, seed: int = 0):
    """A briefly trained SB3 model on Blind's k-stacked, normalized training env."""
    from sb3_contrib import RecurrentPPO
    from stable_baselines3 import PPO, SAC

    venv = VecNormalize(stack_env(make_vec_env(BLIND, 2, seed), k), norm_reward=False)
    kwargs = {"policy_kwargs": {"net_arch": [16, 16]}, "seed": seed, "device": "cpu"}
    if algo == "sac":  # off-policy: the replay buffer stores VecNormalize's original (stacked) observations
        model = SAC("MlpPolicy", venv, learning_starts=64, batch_size=32, buffer_size=1000, **kwargs)
    else:
        kwargs.update(n_steps=64, batch_size=64, n_epochs=1)
        if algo == "recurrent_ppo":
            kwargs["policy_kwargs"]["lstm_hidden_size"] = 8
        cls, name = (RecurrentPPO, "MlpLstmPolicy") if algo == "recurrent_ppo" else (PPO, "MlpPolicy")
        model = cls(name, venv, **kwargs)
    model.learn(256)
    return model, model.get_vec_normalize_env()


@pytest.mark.parametrize(("algo", "k"), [("recurrent_ppo", 1), ("ppo", 3), ("recurrent_ppo", 2), ("sac", 2)])
def test_safe_policy_acts_as_the_in_memory_model(tmp_path, algo, k):
    model, normalizer = _tiny_model(algo, k)
    from_sb3(tmp_path / "p", model, normalizer, env_id=BLIND, env_kwargs={}, frame_stack=k)
    spec = sidecar(tmp_path / "p")["policy"]
    assert spec["frame_stack"] == k and spec["obs_shape"] == [15]
    lstm = {"cell": "lstm", "hidden_size": 8, "num_layers": 1}
    assert spec["recurrent"] == (lstm if algo == "recurrent_ppo" else None)
    safe, memory = read_policy(tmp_path / "p"), raw_policy(model, normalizer, k)
    env = gym.make(BLIND)
    obs, _ = env.reset(seed=3)
    s1 = s2 = None
    for t in range(40):  # bitwise, step by step, the state carried
        start = np.array([t == 0])
        a1, s1 = safe.predict(obs, s1, start)
        a2, s2 = memory.predict(obs, s2, start, deterministic=True)
        np.testing.assert_array_equal(a1, a2)
        obs, *_ = env.step(a1)
    if algo == "recurrent_ppo":  # the LSTM's state matters: forgetting it changes the action
        assert not np.array_equal(safe.predict(obs, s1)[0], read_policy(tmp_path / "p").predict(obs)[0])
    a, b = evaluate(safe, env, 3, 7), evaluate(memory, env, 3, 7)
    a.pop("step_time_us"), b.pop("step_time_us")
    assert a == b
    venv = gym.make_vec(BLIND, 3)
    c = evaluate_vector(vector_actor(read_policy(tmp_path / "p")), venv, 7)
    d = evaluate_vector(vector_actor(memory), venv, 7)
    c.pop("step_time_us"), d.pop("step_time_us")
    assert c == d
    for key in ("success_rate", "mean_length"):  # side by side: the single runs' episodes
        assert c[key] == a[key]
    np.testing.assert_allclose(c["mean_force_norm"], a["mean_force_norm"], rtol=1e-6)
    overlay = policy_overlay(safe, gym.make(BLIND), step_deg=120.0, settle_steps=4, average_steps=2)
    assert np.isfinite(overlay.normal).all()


def _tiny_configs(tmp_path, algo: str) -> list[str]:
    policy = "MlpLstmPolicy" if algo == "recurrent_ppo" else "MlpPolicy"
    kwargs = (
        "dict(net_arch=[16, 16], lstm_hidden_size=8)" if algo == "recurrent_ppo" else "dict(net_arch=[16])"
    )
    entry = {"policy": policy, "n_timesteps": 2048, "n_envs": 2, "batch_size": 64, "policy_kwargs": kwargs}
    entry["normalize"] = "dict(norm_obs=True, norm_reward=False)"
    sac = {"learning_starts": 256, "buffer_size": 5000, "train_freq": 4}
    more = sac if algo == "sac" else {"n_steps": 64, "n_epochs": 2}
    entry.update(more)
    (tmp_path / "zoo.yml").write_text(yaml.safe_dump({BLIND: entry}))
    (tmp_path / "warm.yml").write_text(yaml.safe_dump({algo: {"eval": {"freq": 512, "episodes": 2}}}))
    return ["--conf-file", str(tmp_path / "zoo.yml"), "--warm-config", str(tmp_path / "warm.yml")]


@pytest.mark.long
@pytest.mark.parametrize(("algo", "k"), [("recurrent_ppo", 1), ("ppo", 2), ("sac", 2)])
def test_train_is_seeded_and_its_policy_loads_everywhere(tmp_path, algo, k):
    """Same seed, same learning curve and weights (another seed: other weights); the
    safe policy evaluates as SB3's zip, through agents.evaluate's loader."""
    _tiny_configs(tmp_path, algo)
    warm = yaml.safe_load((tmp_path / "warm.yml").read_text())[algo]
    runs = {}
    for name, seed in (("a", 0), ("b", 0), ("c", 1)):
        meta = train(
            algo, "norm", 1024, seed, str(tmp_path / name), env_id=BLIND, conf_file=str(tmp_path / "zoo.yml"),
            warm=warm, warm_start="none", log_dir=str(tmp_path / "runs"), progress=False, checkpoint_freq=0,
            frame_stack=k,
        )  # fmt: skip
        curve = [{key: v for key, v in p.items() if key != "wall_time_s"} for p in meta["curve"]]
        runs[name] = curve, load_file(str(tmp_path / f"{name}.safetensors"))
        assert meta["frame_stack"] == k and [p["step"] for p in curve] == [0, 512, 1024]
    assert runs["a"][0] == runs["b"][0]
    assert runs["a"][1].keys() == runs["b"][1].keys() and ("lstm.weight_ih_l0" in runs["a"][1]) == (k == 1)
    for key, w in runs["a"][1].items():
        np.testing.assert_array_equal(w, runs["b"][1][key])
    assert any(not np.array_equal(w, runs["c"][1][key]) for key, w in runs["a"][1].items())
    stem = str(tmp_path / "a")
    results = evaluate_specs([stem, stem + ".zip"], episodes=2, seed=5, env_id=BLIND, trust_pickle=True)
    for r in results.values():
        r.pop("step_time_us")
    assert results[stem] == results[stem + ".zip"]
    assert json.loads((tmp_path / "a.json").read_text())["policy"]["algo"] == algo
    converted = tmp_path / "conv"  # python -m agents.safe_policy rebuilds the export from the zip
    converted.mkdir()
    for suffix in (".zip", ".vecnormalize.pkl"):
        (converted / f"a{suffix}").write_bytes((tmp_path / f"a{suffix}").read_bytes())
    meta = json.loads((tmp_path / "a.json").read_text())
    meta.pop("policy")
    (converted / "a.json").write_text(json.dumps(meta))
    assert safe_main(["--trust-pickle", str(converted / "a.zip")]) == 0
    assert (converted / "a.safetensors").read_bytes() == (tmp_path / "a.safetensors").read_bytes()


@pytest.mark.long
@pytest.mark.parametrize(("algo", "k"), [("recurrent_ppo", 1), ("ppo", 2)])
def test_memory_training_resumes_a_killed_run(tmp_path, algo, k):
    out = tmp_path / "p"
    argv = [sys.executable, "-m", "agents.train", "--algo", algo, "--warm-start", "none", "--env", BLIND]
    argv += [*_tiny_configs(tmp_path, algo), "--frame-stack", str(k), "--out", str(out), "--backend", "sb3"]
    argv += ["--checkpoint-freq", "256", "--log-dir", str(tmp_path / "runs"), "--timesteps", "2048"]
    killed = _kill_after_first_checkpoint(argv, out)
    meta = _rerun(argv, out, 2048, killed, 512)
    assert meta["resumed_from"] == killed["sb3"]["counters"]["num_timesteps"]
    assert load_policy(str(out), gym.make(BLIND)).frame_stack == k


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--frame-stack", "0", "--warm-start", "none"], "--frame-stack must be a whole number >= 1"),
        (["--frame-stack", "-2", "--warm-start", "none"], "got -2"),
        (["--frame-stack", "two"], "invalid int value"),
        (["--algo", "recurrent_ppo"], "--algo recurrent_ppo trains from scratch (--warm-start none)"),
        (["--algo", "ppo", "--frame-stack", "2", "--warm-start", "bc"], "got --warm-start bc"),
        (["--algo", "recurrent_ppo", "--frame-stack", "2", "--backend", "fast"], "trains from scratch"),
        (
            ["--algo", "recurrent_ppo", "--frame-stack", "2", "--warm-start", "none", "--backend", "fast"],
            "on the sb3 backend, not fast",
        ),
        (["--algo", "lstm"], "invalid choice: 'lstm'"),
    ],
)
def test_bad_memory_arguments_are_one_line_and_exit_2(tmp_path, capsys, argv, words):
    with pytest.raises(SystemExit) as exc:
        train_main([*argv, "--out", str(tmp_path / "p")])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and words in err and err.count("\n") == 1
    assert not any(tmp_path.iterdir())  # nothing written

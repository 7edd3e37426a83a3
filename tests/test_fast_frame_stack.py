"""The fast backend's frame stack (agents.fast_ppo ``frame_stack``): its rollouts act on
the k newest observations with agents.memory's convention (zeros before an episode's
first), its safe policy carries the stack and evaluates as the run did, the same seed
gives the same curve, and agents.train routes ``--frame-stack`` with PPO from scratch
to it."""

import json

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import graspgym  # noqa: F401
from agents.evaluate import evaluate_specs, evaluate_vector, vector_actor
from agents.fast_ppo import Args, _collect_shard, train
from agents.memory import FrameStack
from agents.memory import check as check_memory
from agents.policies import load_policy
from agents.safe_policy import read_policy
from agents.train import _backend

from .test_fast_ppo import TINY, _curve

UNCERTAIN = "graspgym/ThreeFingerUncertain-v0"


def test_the_rollout_acts_on_the_last_k_observations_zero_padded():
    """Replayed with the rollout's actions, each sub-env's single observations since its
    episode began, zero padded to k, are the stacks the rollout acted on, across the
    drops that reset sub-envs at the same step."""
    k, n, T, d = 3, 4, 120, 18
    layers = [(np.zeros((2, d * k, 8), np.float32), np.zeros((2, 1, 8), np.float32))]
    layers.append((np.zeros((2, 8, 3), np.float32), np.zeros((2, 1, 3), np.float32)))  # mu = 0: a = noise
    noise = 3 * np.random.default_rng(1).normal(size=(T, n, 3)).astype(np.float32)
    stats = (np.zeros(d * k), np.ones(d * k), 1e-8, 10.0)
    env = gym.make_vec(UNCERTAIN, n, autoreset_mode=AutoresetMode.SAME_STEP)
    raw, _ = env.reset(seed=5)
    out = _collect_shard(
        env, 0, n, (layers, np.zeros(3)), stats, noise, (0.9, 0.8), FrameStack(k).push(raw), k
    )
    replay = gym.make_vec(UNCERTAIN, n, autoreset_mode=AutoresetMode.SAME_STEP)
    obs, _ = replay.reset(seed=5)
    history, starts = [[o] for o in obs], 0
    low, high = replay.single_action_space.low, replay.single_action_space.high
    for t in range(T):
        obs, _, term, trunc, _ = replay.step(np.clip(out["actions"][t], low, high))
        for i in range(n):
            history[i] = [obs[i]] if term[i] or trunc[i] else [*history[i], obs[i]]
        starts += int((term | trunc).sum())
        want = [np.concatenate([np.zeros(d, np.float32)] * max(k - len(h), 0) + h[-k:]) for h in history]
        np.testing.assert_array_equal(out["raw"][t], np.stack(want))
    np.testing.assert_array_equal(out["last_raw"], out["raw"][-1])
    assert starts >= 2  # episodes ended and their stacks restarted from zeros
    env.close(), replay.close()


def test_a_frame_stacked_run_is_seeded_and_its_policy_evaluates_as_it_did(tmp_path):
    """Same seed, same curve (without the stack, another); the safe policy carries the
    stack (its spec's frame_stack, single observations in) and agents.evaluate's loaders
    give the metrics the run kept."""
    tiny = dict(TINY, total_timesteps=1536, seed=3, env_id=UNCERTAIN)
    metas = {
        name: train(Args(frame_stack=k, out=str(tmp_path / name), **tiny))
        for name, k in (("a", 3), ("b", 3), ("c", 1))
    }
    assert _curve(metas["a"]) == _curve(metas["b"]) != _curve(metas["c"])
    saved = json.loads((tmp_path / "a.json").read_text())
    assert saved["frame_stack"] == 3 == saved["hyperparams"]["frame_stack"] == saved["policy"]["frame_stack"]
    assert saved["policy"]["obs_shape"] == [18] and len(saved["policy"]["obs_norm"]["mean"]) == 54
    best = {k: v for k, v in metas["a"]["eval"].items() if k != "step_time_us"}
    venv = gym.make_vec(UNCERTAIN, 3)
    for policy in (read_policy(tmp_path / "a"), load_policy(str(tmp_path / "a"), None)):
        assert policy.frame_stack == 3
        again = evaluate_vector(vector_actor(policy), venv, seed=1000)
        again.pop("step_time_us")
        assert again == best
    stem = str(tmp_path / "a")
    single = evaluate_specs([stem], "norm", 3, 1000, env_id=UNCERTAIN)[stem]
    assert single["success_rate"] == best["success_rate"]
    np.testing.assert_allclose(single["mean_force_norm"], best["mean_force_norm"], rtol=1e-6)


def test_train_routes_a_frame_stacked_ppo_from_scratch_to_the_fast_backend():
    assert _backend(check_memory("ppo", "none", 4, "auto"), "ppo", "none") == "fast"
    assert check_memory("ppo", "none", 4, "fast") == "fast" and check_memory("ppo", "none", 4, "sb3") == "sb3"
    assert check_memory("sac", "none", 2, "auto") == "sb3"
    assert check_memory("recurrent_ppo", "none", 1, "fast") == "fast"  # agents.fast_recurrent
    with pytest.raises(ValueError, match="sb3 backend, not fast"):
        check_memory("recurrent_ppo", "none", 2, "fast")
    with pytest.raises(ValueError, match="got --warm-start dagger"):
        check_memory("ppo", "dagger", 2, "auto")


def test_frame_stack_below_one_names_the_argument():
    with pytest.raises(ValueError, match="frame_stack must be a whole number >= 1, got 0"):
        train(Args(frame_stack=0, **TINY))


def test_the_env_ids_preset_is_the_default_and_arguments_override_it(tmp_path):
    """Uncertain's preset (PRESETS) reaches agents.train's fast path and the fast CLI; what
    the caller gives wins, and other ids keep Args' defaults."""
    from agents.fast_ppo import PRESETS, cli_args, preset_args
    from agents.train import train_fast

    preset = PRESETS[UNCERTAIN]
    assert preset_args(UNCERTAIN).net_arch == preset["net_arch"] != Args().net_arch
    assert (
        preset_args(UNCERTAIN, net_arch=(16,)).net_arch == (16,) and preset_args().net_arch == Args().net_arch
    )
    assert cli_args(["--env-id", UNCERTAIN]).env_kwargs == preset["env_kwargs"]
    assert cli_args(["--env-id", UNCERTAIN, "--net-arch", "32"]).net_arch == (32,)
    assert cli_args([]) == Args()
    tiny = {k: v for k, v in TINY.items() if k != "eval_episodes"}
    meta = train_fast("norm", 512, 0, tmp_path / "p", env_id=UNCERTAIN, eval_episodes=2, **tiny)
    assert tuple(meta["hyperparams"]["net_arch"]) == preset["net_arch"]
    drop = preset["env_kwargs"]["reward_weights"]["drop"]
    spec = json.loads((tmp_path / "p.json").read_text())["policy"]
    assert (
        meta["env_kwargs"]["reward_weights"]["drop"] == drop == spec["env_kwargs"]["reward_weights"]["drop"]
    )


@pytest.mark.parametrize("algo, module", [("sac", "fast_sac"), ("recurrent_ppo", "fast_recurrent")])
def test_every_fast_learner_starts_from_its_own_modules_preset(monkeypatch, tmp_path, algo, module):
    """agents.train's fast path reads the learner module's PRESETS, not fast_ppo's: a preset
    put there reaches the learner's Args, and fast_ppo's Uncertain entry does not."""
    import importlib

    from agents.train import train_fast

    learner = importlib.import_module(f"agents.{module}")
    seen = {}
    monkeypatch.setattr(learner, "train", lambda args: seen.setdefault("args", args))
    monkeypatch.setitem(learner.PRESETS, UNCERTAIN, {"net_arch": (24, 24)})
    train_fast("norm", 1000, 0, tmp_path / "p", algo=algo, env_id=UNCERTAIN)
    args = seen["args"]
    assert isinstance(args, learner.Args) and args.net_arch == (24, 24) and args.env_kwargs == {}
    assert args.total_timesteps == 1000 and args.env_id == UNCERTAIN

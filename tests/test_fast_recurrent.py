"""The fast recurrent PPO backend: its unrolled LSTM is torch's cell step by step
(resets included), the numpy cell of the rollouts is torch's, a tiny run writes
the safe recurrent policy it evaluated, the same seed gives the same curve,
and bad input names the argument."""

import json

import gymnasium as gym
import numpy as np
import pytest
import torch

import graspgym  # noqa: F401
from agents.evaluate import evaluate_vector, vector_actor
from agents.fast_recurrent import Args, RecurrentActorCritic, _cell_numpy, check_args, train
from agents.policies import load_policy

TINY = dict(num_envs=8, num_steps=16, num_minibatches=2, update_epochs=2, eval_freq=256, eval_episodes=3)


def _reference(lstm, x, starts, h, c):
    """torch's ``nn.LSTM`` one step at a time, the state zeroed at the starts."""
    out = []
    for t in range(x.shape[0]):
        keep = (1.0 - starts[t])[None, :, None]
        y, (h, c) = lstm(x[t : t + 1], (h * keep, c * keep))
        out.append(y[0])
    return torch.stack(out)


@pytest.mark.parametrize("chunked", [True, False])
@pytest.mark.parametrize("rate", [0.0, 0.03, 0.3])
def test_the_unrolled_lstm_is_torchs_step_by_step(chunked, rate):
    g = torch.Generator().manual_seed(1)
    T, B, n = 12, 5, 7
    model = RecurrentActorCritic(n, 3, Args(lstm_hidden=6, net_arch=(4,)))
    x, h, c = (
        torch.randn(T, B, n, generator=g),
        torch.randn(B, 6, generator=g),
        torch.randn(B, 6, generator=g),
    )
    starts = (torch.rand(T, B, generator=g) < rate).float()
    starts[0, 1] = 1.0  # a sub-env whose first step starts an episode: its carried state is dropped
    with torch.no_grad():
        got = model.unroll(model.actor_lstm, x, starts, h, c, chunked=chunked)
        want = _reference(model.actor_lstm, x, starts, h[None], c[None])
    assert got.shape == (T, B, 6)
    np.testing.assert_allclose(got.numpy(), want.numpy(), rtol=0, atol=1e-6)


def test_the_rollouts_numpy_cell_is_torchs():
    g = torch.Generator().manual_seed(2)
    model = RecurrentActorCritic(9, 3, Args(lstm_hidden=8, net_arch=(5,)))
    x, h, c = torch.randn(4, 9, generator=g), torch.randn(4, 8, generator=g), torch.randn(4, 8, generator=g)
    with torch.no_grad():
        _, (h1, c1) = model.critic_lstm(x[None], (h[None], c[None]))
    cell = model.numpy_cells()[1]
    h2, c2 = _cell_numpy(cell, x.numpy(), h.numpy(), c.numpy())
    np.testing.assert_allclose(h2, h1[0].numpy(), atol=1e-6)
    np.testing.assert_allclose(c2, c1[0].numpy(), atol=1e-6)


def _curve(meta):
    return [{k: v for k, v in p.items() if k != "wall_time_s"} for p in meta["curve"]]


def test_a_tiny_run_writes_the_recurrent_policy_it_evaluated_and_repeats(tmp_path):
    env_id = "graspgym/ThreeFingerBlind-v0"
    meta = train(Args(env_id=env_id, total_timesteps=512, seed=3, out=str(tmp_path / "p"), **TINY))
    saved = json.loads((tmp_path / "p.json").read_text())
    assert saved["algo"] == "recurrent_ppo" and saved["backend"] == "fast" and saved["timesteps"] == 512
    assert saved["policy"]["recurrent"] == {"cell": "lstm", "hidden_size": 64, "num_layers": 1}
    assert [p["step"] for p in saved["curve"]] == [0, 256, 512]
    policy = load_policy(str(tmp_path / "p"), None)
    venv = gym.make_vec(env_id, 3, objective="norm")
    again = evaluate_vector(vector_actor(policy), venv, seed=1000)
    best = dict(meta["eval"])
    again.pop("step_time_us"), best.pop("step_time_us")
    assert again == best  # the file holds the evaluated policy, its LSTM and normalization included
    twice = train(Args(env_id=env_id, total_timesteps=512, seed=3, out=str(tmp_path / "q"), **TINY))
    assert _curve(twice) == _curve(meta)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(num_envs=8, num_minibatches=3, num_steps=16), "num_minibatches"),
        (dict(lstm_hidden=0), "lstm_hidden"),
        (dict(workers=2), "workers"),
        (dict(overlap=True), "workers"),
    ],
)
def test_check_args_names_the_argument(kwargs, name):
    with pytest.raises(ValueError, match=name):
        check_args(Args(**kwargs))

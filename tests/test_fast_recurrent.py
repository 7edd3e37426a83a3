"""The fast recurrent PPO backend: its LSTMs and their hand-written gradient are
torch's (resets included), the numpy cells of the rollouts are torch's, a tiny run writes
the safe recurrent policy it evaluated, the same seed gives the same curve,
and bad input names the argument."""

import json

import gymnasium as gym
import numpy as np
import pytest
import torch

import graspgym  # noqa: F401
from agents.evaluate import evaluate_vector, vector_actor
from agents.fast_recurrent import Args, RecurrentActorCritic, TwinLSTM, _cells_numpy, check_args, train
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


def _cells(twin: TwinLSTM) -> list:
    cells = []
    for k in range(2):
        cell = torch.nn.LSTM(twin.W_ih.shape[1], twin.hidden)
        cell.load_state_dict(twin.state_dict(k))
        cells.append(cell)
    return cells


@pytest.mark.parametrize("rate", [0.0, 0.05, 0.4])
def test_the_twin_lstm_and_its_gradient_are_torchs(rate):
    """Forward: both cells are nn.LSTM step by step (resets included), from the state dicts
    the safe format stores; backward: autograd's gradient of a loss of the hidden states."""
    g = torch.Generator().manual_seed(1)
    T, B, n, H = 9, 5, 7, 6
    twin = TwinLSTM(n, H)
    x, h, c = (
        torch.randn(T, B, n, generator=g),
        torch.randn(2, B, H, generator=g),
        torch.randn(2, B, H, generator=g),
    )
    starts = (torch.rand(T, B, generator=g) < rate).float()
    starts[0, 1] = 1.0  # a sub-env whose first step starts an episode: its carried state is dropped
    weights = torch.randn(2, T, B, H, generator=g)  # the loss sum(weights * h)
    got, cache = twin.forward(x, starts, h, c)
    twin.backward(cache, weights)
    for k, cell in enumerate(_cells(twin)):
        want = _reference(cell, x, starts, h[k][None], c[k][None])
        np.testing.assert_allclose(got[k].numpy(), want.detach().numpy(), rtol=0, atol=1e-6)
        (weights[k] * want).sum().backward()
        grads = {name: p.grad for name, p in cell.named_parameters()}
        np.testing.assert_allclose(twin.grads[0][k].numpy(), grads["weight_ih_l0"].T.numpy(), atol=1e-5)
        np.testing.assert_allclose(twin.grads[1][k].numpy(), grads["weight_hh_l0"].T.numpy(), atol=1e-5)
        np.testing.assert_allclose(twin.grads[2][k, 0].numpy(), grads["bias_ih_l0"].numpy(), atol=1e-5)


def test_the_rollouts_numpy_cells_are_torchs():
    g = torch.Generator().manual_seed(2)
    model = RecurrentActorCritic(9, 3, Args(lstm_hidden=8, net_arch=(5,)))
    x, h, c = (
        torch.randn(4, 9, generator=g),
        torch.randn(2, 4, 8, generator=g),
        torch.randn(2, 4, 8, generator=g),
    )
    h2, c2 = _cells_numpy(model.numpy_cells(), x.numpy(), h.numpy(), c.numpy())
    for k, cell in enumerate(_cells(model.lstm)):
        with torch.no_grad():
            _, (h1, c1) = cell(x[None], (h[k][None], c[k][None]))
        np.testing.assert_allclose(h2[k], h1[0].numpy(), atol=1e-6)
        np.testing.assert_allclose(c2[k], c1[0].numpy(), atol=1e-6)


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


def test_agents_train_routes_recurrent_ppo_from_scratch_here(tmp_path):
    from agents.train import main

    out = tmp_path / "p"
    argv = ["--algo", "recurrent_ppo", "--warm-start", "none", "--env", "graspgym/ThreeFingerBlind-v0"]
    assert main([*argv, "--timesteps", "20480", "--checkpoint-freq", "0", "--out", str(out)]) == 0
    saved = json.loads(out.with_suffix(".json").read_text())
    assert saved["backend"] == "fast" and saved["algo"] == "recurrent_ppo" and saved["timesteps"] == 20480
    assert saved["policy"]["recurrent"]["cell"] == "lstm"

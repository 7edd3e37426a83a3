"""The fast PPO backend: a tiny run writes a safe policy that is the one it
evaluated, the same seed gives the same learning curve (in one process and on
two workers), and bad input is one line (resuming: test_resume.py)."""

import json

import gymnasium as gym
import numpy as np
import pytest
from safetensors.numpy import load_file

import graspgym  # noqa: F401
from agents.evaluate import evaluate_vector
from agents.fast_ppo import Args, check_args, train
from agents.policies import load_policy
from graspgym.envs.shards import max_workers

TINY = dict(num_envs=8, num_steps=32, num_minibatches=4, update_epochs=2, eval_freq=512, eval_episodes=3)


def _curve(meta):
    return [{k: v for k, v in p.items() if k != "wall_time_s"} for p in meta["curve"]]


def test_tiny_run_writes_the_policy_it_evaluated(tmp_path):
    meta = train(Args(total_timesteps=1024, out=str(tmp_path / "p"), **TINY))
    assert (tmp_path / "p.safetensors").exists() and (tmp_path / "p.json").exists()
    saved = json.loads((tmp_path / "p.json").read_text())
    assert saved["backend"] == "fast" and saved["timesteps"] == 1024 == meta["timesteps"]
    assert [p["step"] for p in saved["curve"]] == [0, 512, 1024]
    assert saved["train_wall_time_s"] > 0 and saved["rl_env_steps_per_s"] > 0
    assert saved["policy"]["obs_norm"] is not None and saved["resumed_from"] is None
    policy = load_policy(str(tmp_path / "p"), None)
    venv = gym.make_vec("graspgym/ThreeFinger-v0", 3, objective="norm")
    again = evaluate_vector(lambda o: policy.predict(o)[0], venv, seed=1000)
    best = dict(meta["eval"])
    again.pop("step_time_us"), best.pop("step_time_us")
    assert again == best  # the file holds the evaluated policy, normalization included


def test_same_seed_gives_the_same_curve_twice_and_on_two_workers(tmp_path):
    runs = [(1, "a"), (1, "b")] + ([(2, "c")] if max_workers() >= 2 else [])
    metas = [
        train(Args(total_timesteps=1536, seed=3, workers=w, out=str(tmp_path / n), **TINY)) for w, n in runs
    ]
    assert all(_curve(m) == _curve(metas[0]) for m in metas)
    weights = [load_file(str(tmp_path / f"{n}.safetensors")) for _, n in runs]
    for w in weights[1:]:
        assert all(np.array_equal(w[k], weights[0][k]) for k in weights[0])
    other = train(Args(total_timesteps=1536, seed=4, out=str(tmp_path / "d"), **TINY))
    assert _curve(other) != _curve(metas[0])  # the seed matters


def test_overlapped_collection_gives_the_same_curve_twice_and_lags_one_update(tmp_path):
    """With ``overlap`` the workers collect under the policy one update behind: the same
    curve twice, on one worker or two, and not the synchronous run's."""
    runs = [(1, "a"), (1, "b")] + ([(2, "c")] if max_workers() >= 2 else [])
    metas = [
        train(Args(total_timesteps=1536, seed=3, workers=w, overlap=True, out=str(tmp_path / n), **TINY))
        for w, n in runs
    ]
    assert all(_curve(m) == _curve(metas[0]) for m in metas)
    sync = train(Args(total_timesteps=1536, seed=3, out=str(tmp_path / "s"), **TINY))
    assert _curve(sync)[0] == _curve(metas[0])[0] and _curve(sync) != _curve(metas[0])


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--backend", "nope"], "unknown backend 'nope'"),
        (["--workers", "0"], "workers must be a whole number >= 1, got 0"),
        (["--workers", str(max_workers() + 1)], "workers must be at most min(cores, num_envs)"),
        (["--timesteps", "1000"], "total_timesteps must reach an evaluation"),
        (["--backend", "fast", "--warm-start", "bc"], "backend 'fast' trains --algo ppo --warm-start none"),
        (["--backend", "sb3", "--workers", "2"], "--workers is the fast backend's"),
        (["--conf-file", "x.yml"], "configure the sb3 backend"),
    ],
)
def test_train_cli_bad_input_is_one_line_and_status_2(argv, message, capsys, tmp_path):
    from agents.train import main

    base = ["--algo", "ppo", "--warm-start", "none", "--out", str(tmp_path / "p")]
    with pytest.raises(SystemExit) as exit_:
        main(base + argv)
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and message in err and err.count("\n") == 1, err
    assert not list(tmp_path.iterdir())  # nothing written


def test_env_kwargs_on_the_command_line_are_one_json_object(capsys):
    """``--env-kwargs`` of the fast learners is JSON: booleans, numbers and lists keep their
    types (a key/value string would keep "false" truthy); anything else exits 2 naming it."""
    from agents.fast_ppo import cli_args

    given = {"observe_wrench": False, "sensor_delay": 3, "magnitude_range": [0.2, 0.5]}
    assert cli_args(["--env-kwargs", json.dumps(given)]).env_kwargs == given
    for bad in ("observe_wrench false", "[1, 2]"):
        with pytest.raises(SystemExit) as exit_:
            cli_args(["--env-kwargs", bad])
        assert exit_.value.code == 2 and "--env-kwargs must be a JSON object" in capsys.readouterr().err


def test_check_args_names_the_argument():
    for kwargs, message in (
        ({"num_minibatches": 7}, "num_minibatches must divide"),
        ({"gamma": 1.5}, "gamma must be in [0, 1]"),
        ({"net_arch": ()}, "net_arch must be"),
        ({"objective": "nope"}, "unknown objective"),
        ({"env_id": "graspgym/Nope-v0"}, "unknown env id"),
    ):
        with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
            check_args(Args(**kwargs))


def test_a_run_stops_only_on_a_confirmed_evaluation(tmp_path):
    """An evaluation reaching the target is rerun on ``confirm_episodes`` from the same seed, and
    that one stands for it: a target every policy reaches stops the run at its first evaluation,
    with the confirmation's metrics; one the confirmation misses does not stop it."""
    easy = dict(TINY, screen_episodes=0, confirm_episodes=6, target_success=0.0, target_ratio=float("inf"))
    meta = train(Args(total_timesteps=1024, out=str(tmp_path / "a"), **easy))
    assert meta["stopped_at_target"] and meta["timesteps"] == 0 and meta["eval"]["episodes"] == 6
    policy = load_policy(str(tmp_path / "a"), None)
    venv = gym.make_vec("graspgym/ThreeFinger-v0", 6, objective="norm")
    again = evaluate_vector(lambda o: policy.predict(o)[0], venv, seed=1000)
    assert again["success_rate"] == meta["eval"]["success_rate"]
    # the untrained policy's objective ratio is about 2.05 on the first 3 episodes, 2.47 on 6
    meta = train(Args(total_timesteps=512, out=str(tmp_path / "b"), **dict(easy, target_ratio=2.2)))
    assert not meta["stopped_at_target"] and meta["timesteps"] == 512
    assert meta["eval"]["episodes"] == 6 and meta["eval"]["mean_objective_ratio"] > 2.2


def test_the_shipped_scratch_policy_is_the_default_commands_and_safe():
    """experiments/policies/scratch/ppo_norm: the default from-scratch command's policy, in
    the safe format only (no pickle beside it), stopped by its rule and holding on unseen episodes."""
    from agents.assets import shipped_policy
    from agents.fast_ppo import STOP_RATIO, STOP_SUCCESS, TARGET_RATIO, TARGET_SUCCESS

    stem = shipped_policy("scratch/ppo_norm")
    meta = json.loads(stem.with_suffix(".json").read_text())
    assert meta["backend"] == "fast" and meta["warm_start"] == "none" and meta["stopped_at_target"]
    assert meta["command"].startswith("python -m agents.train --algo ppo --warm-start none --seed 0 --out")
    assert meta["train_wall_time_s"] > 0 and meta["rl_env_steps_per_s"] > 0 and meta["curve"][0]["step"] == 0
    best = meta["eval"]
    assert best["episodes"] == 300 and best["success_rate"] >= STOP_SUCCESS
    assert best["mean_objective_ratio"] <= STOP_RATIO
    assert not list(stem.parent.glob("ppo_norm*.zip")) and not list(stem.parent.glob("ppo_norm*.pkl"))
    policy = load_policy(str(stem), None)
    venv = gym.make_vec("graspgym/ThreeFinger-v0", 20, objective="norm")
    m = evaluate_vector(lambda o: policy.predict(o)[0], venv, seed=0)
    assert m["success_rate"] >= TARGET_SUCCESS and m["mean_objective_ratio"] <= TARGET_RATIO


@pytest.mark.parametrize("own_inputs", [False, True])
def test_the_hand_written_gradient_is_autograds(own_inputs):
    """ppo_gradient's loss and gradient equal autograd's on the PPO loss written out with
    torch.distributions (the actor and the critic as two MLPs of the twin's weights), on a
    minibatch with ratios inside and outside the clip range and an entropy bonus; with each
    net's own inputs (the recurrent heads'), the gradient of the inputs too."""
    import torch
    from torch.distributions import Normal

    from agents.fast_ppo import TwinMLP, ppo_gradient

    torch.manual_seed(0)
    args = Args(net_arch=(16, 8), vf_coef=0.7)
    twin = TwinMLP(5, 3, args.net_arch, log_std_init=-0.5, action_init=0.1)
    with torch.no_grad():
        twin.theta.add_(0.3 * torch.randn_like(twin.theta))  # the critic's unused columns too
    B, ent_coef = 64, 0.01
    x, a, adv, ret = torch.randn(B, 5), torch.randn(B, 3), torch.randn(B), torch.randn(B)
    x = torch.randn(2, B, 5).requires_grad_() if own_inputs else x
    weights = [w.clone().requires_grad_() for w in twin.weights]
    biases = [b.clone().requires_grad_() for b in twin.biases]
    log_std = twin.log_std.clone().requires_grad_()

    def net(k):
        h = x[k] if own_inputs else x
        for i, (w, b) in enumerate(zip(weights, biases)):
            h = h @ w[k] + b[k, 0]
            h = torch.tanh(h) if i < len(weights) - 1 else h
        return h

    mu, value = net(0), net(1)[:, 0]
    pi = Normal(mu, log_std.exp())
    logp_old = (pi.log_prob(a).sum(-1) + 0.5 * torch.randn(B)).detach()
    ratio = torch.exp(pi.log_prob(a).sum(-1) - logp_old)
    eps = args.clip_coef
    surrogate = -torch.min(ratio * adv, torch.clamp(ratio, 1 - eps, 1 + eps) * adv).mean()
    loss = surrogate + args.vf_coef * ((value - ret) ** 2).mean() - ent_coef * pi.entropy().sum(-1).mean()
    loss.backward()
    clipped = ((ratio - 1).abs() > eps).float().mean()
    assert 0.2 < clipped < 0.8  # both sides of the clip

    ratio_out = torch.empty(B)
    minibatch = (x.detach() if own_inputs else x, a, logp_old, adv, ret)
    got, dx = ppo_gradient(twin, minibatch, args, ent_coef, ratio_out, loss=True, grad_input=own_inputs)
    assert got == pytest.approx(float(loss.detach()), rel=1e-5)
    assert (dx is None) != own_inputs
    if own_inputs:
        assert torch.allclose(dx, x.grad, rtol=1e-4, atol=1e-6), (dx - x.grad).abs().max()
    assert torch.allclose(ratio_out, ratio.detach(), rtol=1e-5)
    pairs = [(twin.grad_log_std, log_std.grad)]
    pairs += list(zip(twin.grad_weights, [w.grad for w in weights]))
    pairs += list(zip(twin.grad_biases, [b.grad for b in biases]))
    for mine, reference in pairs:
        assert torch.allclose(mine, reference, rtol=1e-4, atol=1e-6), (mine - reference).abs().max()
    assert not twin.grad_weights[-1][1, :, 1:].any()  # the critic's unused columns: no gradient


def test_adam_is_torchs_adam():
    import torch

    from agents.fast_ppo import Adam

    torch.manual_seed(0)
    theta = torch.randn(50)
    start, reference = theta.clone(), theta.clone().requires_grad_()
    theta.grad = torch.zeros(50)
    mine, torchs = Adam(theta, eps=1e-5), torch.optim.Adam([reference], lr=1e-3, eps=1e-5)
    for step in range(20):
        g = torch.randn(50) * (step + 1)
        theta.grad.copy_(g)
        reference.grad = g.clone()
        for group in torchs.param_groups:
            group["lr"] = 1e-3 / (step + 1)
        mine.step(1e-3 / (step + 1)), torchs.step()
    assert torch.allclose(theta, reference.detach(), rtol=0, atol=1e-6)
    assert (theta - start).abs().mean() > 5e-4  # it moved


def test_the_dagger_warm_start_starts_from_a_clone_of_the_expert(tmp_path):
    """The first evaluation (step 0) is the clone's: it holds more often than the untrained
    actor, with forces nearer the optimum; the sidecar records the cloning."""
    bc = dict(bc_states=16384, bc_rounds=1, bc_round_states=4096, bc_epochs=20)
    tiny = dict(TINY, eval_episodes=5, early_stop=False, checkpoint_freq=0)
    scratch = train(Args(total_timesteps=512, out=str(tmp_path / "s"), **tiny))
    clone = train(Args(total_timesteps=512, warm_start="dagger", out=str(tmp_path / "d"), **tiny, **bc))
    assert clone["warm_start"] == "dagger" and clone["bc_env_steps"] == 16384 + 4096
    assert len(clone["bc_action_mse"]) == 2 and max(clone["bc_action_mse"]) < 0.01
    first, untrained = clone["curve"][0], scratch["curve"][0]
    assert first["success_rate"] > untrained["success_rate"], (first, untrained)
    assert first["mean_objective_ratio"] < 0.6 * untrained["mean_objective_ratio"], (first, untrained)


@pytest.mark.parametrize(
    "module, kwargs, message",
    [
        ("fast_ppo", {"ent_coef": float("nan")}, "ent_coef must be a finite number >= 0, got nan"),
        ("fast_ppo", {"vf_coef": -1.0}, "vf_coef must be a finite number >= 0"),
        ("fast_ppo", {"learning_rate": float("inf")}, "learning_rate must be a positive finite number"),
        ("fast_ppo", {"target_success": 1.5}, "target_success must be in [0, 1], got 1.5"),
        ("fast_ppo", {"action_init": float("nan")}, "action_init must be a finite number"),
        ("fast_sac", {"action_noise": float("nan")}, "action_noise must be a finite number >= 0"),
        ("fast_sac", {"target_entropy": float("inf")}, "target_entropy must be a finite number"),
        ("fast_recurrent", {"warm_start": "dagger"}, "warm_start must be 'none' for the recurrent backend"),
    ],
)
def test_every_fast_learners_real_arguments_are_checked(module, kwargs, message):
    """NaN, inf and out-of-range reals are named before any env is built (NaN used to surface
    as 'action must be finite'); an ignored warm start is refused, not recorded as used."""
    import importlib

    mod = importlib.import_module(f"agents.{module}")
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        mod.check_args(mod.Args(**kwargs))

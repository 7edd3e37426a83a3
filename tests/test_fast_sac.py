"""The fast off-policy backend (agents.fast_sac): its losses are SB3's SAC and TD3
formulas on the same networks, its gradient step is each loss's own gradient, a
tiny run writes the policy it evaluated, and the same seed gives the same run."""

import json
import re
import sys

import gymnasium as gym
import numpy as np
import pytest
import torch
from safetensors.numpy import load_file

import graspgym  # noqa: F401
from agents.evaluate import evaluate_vector, vector_actor
from agents.fast_sac import Args, Learner, check_args, sac_losses, td3_losses, train
from agents.policies import load_policy
from agents.safe_policy import read_policy
from graspgym.envs.shards import max_workers

ENV_ID = "graspgym/ThreeFinger-v0"
TINY = dict(
    num_envs=4, gradient_steps=2, learning_starts=64, batch_size=32, buffer_size=1000, net_arch=(16, 16),
    eval_freq=128, eval_episodes=3, checkpoint_freq=0,
)  # fmt: skip


def _curve(meta):
    return [{k: v for k, v in p.items() if k != "wall_time_s"} for p in meta["curve"]]


def _batch(n_obs=18, n_act=3, B=64, seed=0):
    g = torch.Generator().manual_seed(seed)
    x, x2 = torch.randn(B, n_obs, generator=g), torch.randn(B, n_obs, generator=g)
    a = torch.rand(B, n_act, generator=g) * 2 - 1
    r, d = torch.rand(B, generator=g), (torch.rand(B, generator=g) < 0.2).float()
    return x, a, r, x2, d


def _sb3_model(algo: str, learner: Learner):
    """An SB3 ``SAC``/``TD3`` on the env with ``learner``'s weights copied in."""
    from stable_baselines3 import SAC, TD3

    cls = {"sac": SAC, "td3": TD3}[algo]
    model = cls("MlpPolicy", gym.make(ENV_ID), policy_kwargs={"net_arch": [16, 16]}, device="cpu", seed=0)
    n_act = learner.n_act
    actor = learner.actor
    with torch.no_grad():
        if algo == "sac":
            linears = [*model.actor.latent_pi[::2]]
            w, b = actor.weights[-1], actor.biases[-1]
            model.actor.mu.weight.copy_(w[:n_act]), model.actor.mu.bias.copy_(b[:n_act])
            model.actor.log_std.weight.copy_(w[n_act:]), model.actor.log_std.bias.copy_(b[n_act:])
        else:
            linears = [*model.actor.mu[::2]]
            half = len(learner.actor_target) // 2
            for m, w, b in zip(
                model.actor_target.mu[::2], learner.actor_target[:half], learner.actor_target[half:]
            ):
                m.weight.copy_(w), m.bias.copy_(b)
        for m, w, b in zip(linears, actor.weights, actor.biases):
            m.weight.copy_(w), m.bias.copy_(b)
        for net, critic in (
            (model.critic, learner.critic.parameters()),
            (model.critic_target, learner.critic_target),
        ):
            weights, biases = critic[: len(critic) // 2], critic[len(critic) // 2 :]
            for i, q in enumerate(net.q_networks):
                for m, w, b in zip(q[::2], weights, biases):
                    m.weight.copy_(w[i].T), m.bias.copy_(b[i, 0])
    return model


def test_sac_losses_and_gradients_are_sb3s():
    """On the same weights, minibatch and noise: SB3's SAC formulas (its squashed Gaussian's
    log-probability, critics, temperature), and the one backward pass's gradient equals each
    loss's own (SB3's actor and critic gradients, d L_alpha / d log alpha = -mean(log pi + H))."""
    from stable_baselines3.common.distributions import SquashedDiagGaussianDistribution

    args = Args(net_arch=(16, 16), ent_coef_init=0.3)
    learner = Learner(18, 3, args, torch.Generator().manual_seed(1))
    model = _sb3_model("sac", learner)
    batch = _batch()
    x, a, r, x2, d = batch
    noise = torch.randn(2, 64, 3, generator=torch.Generator().manual_seed(2))
    losses = sac_losses(
        learner.actor, learner.critic, learner.critic_target, learner.log_alpha, batch, noise, args
    )

    def sb3_sample(obs, eps):
        mu, log_std, _ = model.actor.get_action_dist_params(obs)
        u = mu + log_std.exp() * eps
        dist = SquashedDiagGaussianDistribution(3).proba_distribution(mu, log_std)
        return torch.tanh(u), dist.log_prob(torch.tanh(u), u)

    a_pi, logp = sb3_sample(x, noise[0])
    alpha = torch.tensor(0.3)
    with torch.no_grad():
        a2, logp2 = sb3_sample(x2, noise[1])
        q2 = torch.cat(model.critic_target(x2, a2), 1).min(1).values - alpha * logp2
        y = (r + (1 - d) * 0.8 * q2)[:, None]
    log_ent = torch.log(alpha).requires_grad_()
    ent_loss = -(log_ent * (logp + args.target_entropy).detach()).mean()
    critic_loss = 0.5 * sum(torch.nn.functional.mse_loss(q, y) for q in model.critic(x, a))
    actor_loss = (alpha * logp - torch.cat(model.critic(x, a_pi), 1).min(1).values).mean()
    for mine, theirs in zip(losses, (ent_loss, critic_loss, actor_loss)):
        assert torch.allclose(mine, theirs, rtol=1e-5, atol=1e-6), (mine, theirs)

    sum(losses).backward()
    (ent_loss + actor_loss).backward()
    model.critic.zero_grad()  # as SB3's next critic step: the actor's loss steps only the actor
    critic_loss.backward()
    assert torch.allclose(learner.log_alpha.grad, -(logp.detach() + args.target_entropy).mean(), atol=1e-6)
    assert torch.allclose(learner.log_alpha.grad, log_ent.grad, atol=1e-6)
    for m, w in zip(model.actor.latent_pi[::2], learner.actor.weights):
        assert torch.allclose(m.weight.grad, w.grad, atol=1e-6)
    n = 3
    assert torch.allclose(model.actor.mu.weight.grad, learner.actor.weights[-1].grad[:n], atol=1e-6)
    assert torch.allclose(model.actor.log_std.bias.grad, learner.actor.biases[-1].grad[n:], atol=1e-6)
    weights = learner.critic.weights
    for i, q in enumerate(model.critic.q_networks):
        for m, w in zip(q[::2], weights):
            assert torch.allclose(m.weight.grad, w.grad[i].T, atol=1e-6)  # only L_Q reaches the critics


def test_td3_losses_and_gradients_are_sb3s():
    args = Args(algo="td3", net_arch=(16, 16))
    learner = Learner(18, 3, args, torch.Generator().manual_seed(1))
    model = _sb3_model("td3", learner)
    batch = _batch(seed=3)
    x, a, r, x2, d = batch
    noise = torch.randn(64, 3, generator=torch.Generator().manual_seed(4))
    targets = (learner.actor_target, learner.critic_target)
    critic_loss, actor_loss = td3_losses(
        learner.actor, learner.critic, targets, batch, noise, args, policy=True
    )
    with torch.no_grad():
        smooth = (noise * 0.2).clamp(-0.5, 0.5)
        a2 = (model.actor_target(x2) + smooth).clamp(-1, 1)
        y = (r + (1 - d) * 0.8 * torch.cat(model.critic_target(x2, a2), 1).min(1).values)[:, None]
    sb3_critic = sum(torch.nn.functional.mse_loss(q, y) for q in model.critic(x, a))
    sb3_actor = -model.critic.q1_forward(x, model.actor(x)).mean()
    assert torch.allclose(critic_loss, sb3_critic, rtol=1e-5) and torch.allclose(
        actor_loss, sb3_actor, rtol=1e-5
    )
    (critic_loss + actor_loss).backward()
    sb3_actor.backward()
    model.critic.zero_grad()
    sb3_critic.backward()
    for m, w in zip(model.actor.mu[::2], learner.actor.weights):
        assert torch.allclose(m.weight.grad, w.grad, atol=1e-6)
    for i, q in enumerate(model.critic.q_networks):
        for m, w in zip(q[::2], learner.critic.weights):
            assert torch.allclose(m.weight.grad, w.grad[i].T, atol=1e-6)


def test_td3_steps_the_actor_and_the_targets_every_policy_delay():
    args = Args(algo="td3", net_arch=(16, 16), policy_delay=2)
    learner = Learner(18, 3, args, torch.Generator().manual_seed(0))
    actor0 = [p.detach().clone() for p in learner.actor.parameters()]
    target0 = [p.clone() for p in learner.critic_target]
    learner.update(_batch())
    assert all(torch.equal(p, q) for p, q in zip(learner.actor.parameters(), actor0))
    assert all(torch.equal(p, q) for p, q in zip(learner.critic_target, target0))
    learner.update(_batch(seed=1))
    assert not any(torch.equal(p, q) for p, q in zip(learner.actor.parameters(), actor0))
    assert not any(torch.equal(p, q) for p, q in zip(learner.critic_target, target0))


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_tiny_run_writes_the_policy_it_evaluated(tmp_path, algo):
    meta = train(Args(algo=algo, total_timesteps=256, out=str(tmp_path / "p"), **TINY))
    saved = json.loads((tmp_path / "p.json").read_text())
    assert saved["backend"] == "fast" and saved["algo"] == algo and saved["timesteps"] == 256
    assert [p["step"] for p in saved["curve"]] == [0, 128, 256]
    assert saved["train_wall_time_s"] > 0 and saved["rl_env_steps_per_s"] > 0
    spec = saved["policy"]
    assert spec["squash"] and spec["activation"] == "relu" and spec["algo"] == algo and spec["obs_norm"]
    for policy in (read_policy(tmp_path / "p"), load_policy(str(tmp_path / "p"), None)):
        venv = gym.make_vec(ENV_ID, 3, objective="norm")
        again = evaluate_vector(vector_actor(policy), venv, seed=1000)
        best = dict(meta["eval"])
        again.pop("step_time_us"), best.pop("step_time_us")
        assert again == best  # the file holds the evaluated policy: normalization, tanh, action box
        a, _ = policy.predict(np.zeros((5, 18), np.float32))
        assert a.shape == (5, 3) and np.all(np.abs(a) < 1)  # squashed into the box


def test_same_seed_gives_the_same_curve_twice_and_on_two_workers(tmp_path):
    runs = [(1, "a"), (1, "b")] + ([(2, "w")] if max_workers() >= 2 else [])
    metas = [
        train(Args(total_timesteps=256, seed=3, workers=w, out=str(tmp_path / n), **TINY)) for w, n in runs
    ]
    assert all(_curve(m) == _curve(metas[0]) and m["alpha"] == metas[0]["alpha"] for m in metas)
    weights = [load_file(str(tmp_path / f"{n}.safetensors")) for _, n in runs]
    assert all(np.array_equal(w[k], weights[0][k]) for w in weights[1:] for k in weights[0])
    other = train(Args(total_timesteps=256, seed=4, out=str(tmp_path / "c"), **TINY))
    assert _curve(other) != _curve(metas[0])  # the seed matters


def test_a_finished_run_resumes_to_nothing_left_from_its_checkpoint(tmp_path):
    """The checkpoint (networks, Adam, temperature) loads back: the rerun of a finished
    run resumes at its end and keeps its curve and policy; the finished checkpoint keeps
    no replay buffer (nothing learns from it again)."""
    from agents.checkpoint import checkpoint_dir, load

    args = dict(TINY, checkpoint_freq=128)
    first = train(Args(total_timesteps=256, seed=1, out=str(tmp_path / "p"), **args))
    tensors, state = load(checkpoint_dir(tmp_path / "p"))
    assert state["step"] == 256 and state["replay"] == {"pos": 0, "size": 0}
    assert all(v.shape[0] == 0 for k, v in tensors.items() if k.startswith("replay."))
    before = load_file(str(tmp_path / "p.safetensors"))
    again = train(Args(total_timesteps=256, seed=1, out=str(tmp_path / "p"), **args))
    assert again["resumed_from"] == 256 and _curve(again) == _curve(first)
    after = load_file(str(tmp_path / "p.safetensors"))
    assert all(np.array_equal(before[k], after[k]) for k in before)
    with pytest.raises(ValueError, match="is of another run"):
        train(Args(total_timesteps=256, seed=2, out=str(tmp_path / "p"), **args))


def test_check_args_names_the_argument():
    for kwargs, message in (
        ({"algo": "ppo"}, "unknown algo 'ppo' for the fast off-policy backend"),
        ({"total_timesteps": 1000}, "total_timesteps must reach an evaluation of a trained policy"),
        ({"gradient_steps": 0}, "gradient_steps must be a whole number >= 1"),
        ({"gamma": 1.5}, "gamma must be in [0, 1]"),
        ({"tau": 2.0}, "tau must be in (0, 1]"),
        ({"net_arch": ()}, "net_arch must be"),
        ({"objective": "nope"}, "unknown objective"),
        ({"env_id": "graspgym/Nope-v0"}, "unknown env id"),
    ):
        with pytest.raises(ValueError, match=re.escape(message)):
            check_args(Args(**kwargs))


@pytest.mark.parametrize(
    "argv, message",
    [
        (
            ["--algo", "sac", "--timesteps", "1000"],
            "total_timesteps must reach an evaluation of a trained policy",
        ),
        (["--algo", "td3", "--backend", "fast", "--warm-start", "bc"], "backend 'fast' trains --algo ppo"),
        (["--algo", "sac", "--conf-file", "x.yml"], "configure the sb3 backend"),
    ],
)
def test_train_cli_bad_input_is_one_line_and_status_2(argv, message, capsys, tmp_path):
    from agents.train import main

    with pytest.raises(SystemExit) as exit_:
        main(["--warm-start", "none", "--out", str(tmp_path / "p"), *argv])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and message in err and err.count("\n") == 1, err
    assert not list(tmp_path.iterdir())  # nothing written


def test_train_routes_sac_and_td3_from_scratch_to_the_fast_backend(tmp_path):
    from agents.train import _backend, main

    assert _backend("auto", "sac", "none") == _backend("auto", "td3", "none") == "fast"
    assert _backend("auto", "sac", "dagger") == _backend("sb3", "td3", "none") == "sb3"
    main(["--algo", "td3", "--warm-start", "none", "--timesteps", "5120", "--out", str(tmp_path / "p")])
    meta = json.loads((tmp_path / "p.json").read_text())
    assert meta["backend"] == "fast" and meta["algo"] == "td3" and meta["timesteps"] == 5120


@pytest.mark.slow
def test_sac_from_scratch_holds_most_unseen_episodes_by_300k(tmp_path):
    """The default command learns: after its 300k env steps (about 3 minutes here) the best
    snapshot holds at least 90% of 100 unseen episodes."""
    meta = train(Args(out=str(tmp_path / "p"), early_stop=False, checkpoint_freq=0))
    policy = read_policy(tmp_path / "p")
    venv = gym.make_vec(ENV_ID, 100, objective="norm")
    m = evaluate_vector(vector_actor(policy), venv, seed=50_000)
    assert meta["timesteps"] == 300_000 and m["success_rate"] >= 0.9, m


def test_a_killed_run_resumes_from_its_checkpoint(tmp_path):
    """SIGKILLed after its first checkpoint and rerun, a run continues from it (the replay
    buffer and the temperature with it) to the same step count, no evaluation lost or repeated."""
    from agents.checkpoint import checkpoint_dir
    from tests.test_resume import _kill_after_first_checkpoint, _rerun

    out = tmp_path / "p"
    argv = [sys.executable, "-m", "agents.fast_sac", "--out", str(out), "--total-timesteps", "6144"]
    argv += [
        "--checkpoint-freq",
        "2048",
        "--num-envs",
        "16",
        "--gradient-steps",
        "1",
        "--learning-starts",
        "256",
    ]
    argv += ["--batch-size", "32", "--net-arch", "16", "16", "--eval-freq", "1024", "--eval-episodes", "2"]
    killed = _kill_after_first_checkpoint(argv, out)
    assert 2048 <= killed["step"] < 6144 and killed["replay"]["size"] == killed["step"]
    meta = _rerun(argv, out, 6144, killed, 1024)
    assert meta["resumed_from"] == killed["step"] and not checkpoint_dir(out).with_suffix(".tmp").exists()
    assert [p["step"] for p in meta["curve"]] == list(range(0, 6145, 1024))  # none lost or repeated

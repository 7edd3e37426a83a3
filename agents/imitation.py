"""Behaviour cloning and DAgger from the optimal-force expert, in torch, on a
stable-baselines3 policy (the ``imitation`` library pins Gymnasium 0.29).

The policy's deterministic action ``pi(o)`` (``policy._predict(o,
deterministic=True)``: the Gaussian mean for PPO, the squashed mean for SAC
and TD3) is regressed on the expert's action ``a*(o)`` by mean squared error.
DAgger then rolls out a mixture (the expert with probability ``beta``, else
the learner), labels every visited observation with the expert's action,
aggregates and refits, so the learner also sees the states its own mistakes
lead to. For PPO the value head is fitted to the discounted returns of the
rollouts as well, so RL fine-tuning starts with a sensible critic.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch as th

__all__ = ["BCConfig", "collect", "fit", "dagger", "action_error"]


@dataclass
class BCConfig:
    expert_steps: int = 20000
    """environment steps of pure expert rollouts before the first fit"""
    dagger_iterations: int = 3
    """DAgger rounds after the first fit"""
    dagger_steps: int = 10000
    """environment steps per DAgger round"""
    epochs: int = 30
    """passes over the aggregated data per fit"""
    batch_size: int = 256
    learning_rate: float = 1e-3
    log_std: float = -1.6
    """PPO's exploration log standard deviation after cloning"""
    gamma: float = 0.99
    """discount of the returns the PPO value head is fitted to"""


def collect(
    env,
    expert,
    steps: int,
    learner=None,
    beta: float = 1.0,
    seed: int = 0,
    progress=None,
    gamma: float = 0.99,
):
    """Roll out ``steps`` steps; act with the expert with probability ``beta``
    (else the learner); return observations, expert actions and the
    ``gamma``-discounted returns."""
    rng = np.random.default_rng(seed)
    obs_list, act_list, ret_list = [], [], []
    episode = 0
    obs, _ = env.reset(seed=seed)
    rewards = []
    while len(obs_list) < steps:
        label, _ = expert.predict(obs)
        obs_list.append(obs)
        act_list.append(label)
        if learner is None or rng.random() < beta:
            action = label
        else:
            action, _ = learner.predict(obs, deterministic=True)
        obs, reward, term, trunc, _ = env.step(action)
        rewards.append(reward)
        if progress is not None:
            progress.update()
        if term or trunc or len(obs_list) == steps:
            ret, out = 0.0, []
            for r in reversed(rewards):
                ret = r + gamma * ret
                out.append(ret)
            ret_list.extend(reversed(out))
            rewards = []
            episode += 1
            obs, _ = env.reset(seed=seed + episode)
    return np.array(obs_list, np.float32), np.array(act_list, np.float32), np.array(ret_list, np.float32)


def _deterministic(policy, obs: th.Tensor) -> th.Tensor:
    return policy._predict(obs, deterministic=True)


def fit(model, obs, actions, returns, cfg: BCConfig, seed: int = 0, progress=None) -> float:
    """Regress the policy's deterministic action on ``actions``; returns the
    final mean squared error."""
    from stable_baselines3.common.policies import ActorCriticPolicy

    policy = model.policy
    policy.set_training_mode(True)
    is_ppo = isinstance(policy, ActorCriticPolicy)
    params = list(policy.actor.parameters()) if hasattr(policy, "actor") else list(policy.parameters())
    optimizer = th.optim.Adam(params, lr=cfg.learning_rate)
    gen = th.Generator().manual_seed(seed)
    X = th.as_tensor(obs, device=policy.device)
    A = th.as_tensor(actions, device=policy.device)
    R = th.as_tensor(returns, device=policy.device)
    n = len(X)
    for _ in range(cfg.epochs):
        perm = th.randperm(n, generator=gen)
        for start in range(0, n, cfg.batch_size):
            idx = perm[start : start + cfg.batch_size]
            pred = _deterministic(policy, X[idx])
            loss = th.mean((pred - A[idx]) ** 2)
            if is_ppo:
                values = policy.predict_values(X[idx]).flatten()
                loss = loss + 0.5 * th.mean((values - R[idx]) ** 2) / (1.0 + R.abs().mean())
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        if progress is not None:
            progress.update()
    if is_ppo and hasattr(policy, "log_std"):
        with th.no_grad():
            policy.log_std.fill_(cfg.log_std)
    if hasattr(model, "actor_target"):  # TD3: start the target actor at the clone
        model.actor_target.load_state_dict(model.actor.state_dict())
    policy.set_training_mode(False)
    return action_error(model, obs, actions)


def action_error(model, obs, actions) -> float:
    """Mean squared error of the deterministic action against ``actions``."""
    with th.no_grad():
        pred = _deterministic(model.policy, th.as_tensor(obs, device=model.policy.device)).cpu().numpy()
    return float(np.mean((np.clip(pred, -1, 1) - actions) ** 2))


def dagger(
    model, env, expert, cfg: BCConfig, seed: int = 0, progress: bool = True, normalizer=None
) -> list[float]:
    """Behaviour cloning then ``cfg.dagger_iterations`` DAgger rounds; returns
    the action error after each fit. With a ``VecNormalize`` ``normalizer``
    its statistics are set from the expert's observations and the policy is
    fitted on normalized observations."""
    from tqdm import tqdm

    from .policies import NormalizedPolicy

    learner, norm = model, (lambda o: o)
    if normalizer is not None:
        learner, norm = NormalizedPolicy(model, normalizer), normalizer.normalize_obs

    total = cfg.expert_steps + cfg.dagger_iterations * cfg.dagger_steps
    bar = tqdm(total=total, desc="expert rollouts (BC + DAgger)", disable=not progress)
    obs, act, ret = collect(env, expert, cfg.expert_steps, seed=seed, progress=bar, gamma=cfg.gamma)
    if normalizer is not None:
        normalizer.obs_rms.mean = obs.mean(axis=0).astype(np.float64)
        normalizer.obs_rms.var = obs.var(axis=0).astype(np.float64) + 1e-6
        normalizer.obs_rms.count = float(len(obs))
    errors = [fit(model, norm(obs), act, ret, cfg, seed)]
    for k in range(cfg.dagger_iterations):
        beta = 0.5 ** (k + 1)
        o, a, r = collect(
            env,
            expert,
            cfg.dagger_steps,
            learner=learner,
            beta=beta,
            seed=seed + 10_000 * (k + 1),
            progress=bar,
            gamma=cfg.gamma,
        )
        obs, act, ret = np.concatenate([obs, o]), np.concatenate([act, a]), np.concatenate([ret, r])
        errors.append(fit(model, norm(obs), act, ret, cfg, seed + k + 1))
    bar.close()
    return errors

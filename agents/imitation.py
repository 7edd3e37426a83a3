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

The same recipe at scale, on a native vector env and a plain torch MLP
(:func:`collect_vector`, :class:`MLP`, :func:`fit_mlp`): every sub-env has
its own expert (levels of ``RandomGrasp-v0`` differ per sub-env), the
learner acts on all sub-envs in one batch, and the MLP regresses the
expert's action on observations normalized as the safe format does,
``x = clip((o - mean) / sqrt(var + eps), -clip, clip)``, so it is written
with :func:`agents.safe_policy.write_policy` as it was trained.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch as th

from .safe_policy import normalize

__all__ = [
    "BCConfig",
    "collect",
    "fit",
    "dagger",
    "action_error",
    "collect_vector",
    "ObsNorm",
    "MLP",
    "fit_mlp",
    "clone_vector",
]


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


def collect_vector(venv, experts, steps: int, act=None, beta: float = 1.0, noise: float = 0.0, seed: int = 0):
    """Roll out the native vector env ``venv`` (``NEXT_STEP`` autoreset) for
    at least ``steps`` states over its sub-envs; ``experts[i]`` labels
    sub-env ``i``'s observations. Each sub-env's step is driven by its
    expert with probability ``beta``, else by ``act(observations) ->
    actions`` (batched), plus Gaussian ``noise`` (action units) clipped to
    the box. Returns observations (float32) and expert actions (float32),
    sub-env after sub-env within each step."""
    rng = np.random.default_rng(seed)
    N = venv.num_envs
    obs, _ = venv.reset(seed=seed)
    obs_out, act_out = [], []
    for _ in range(-(-steps // N)):
        labels = np.stack([experts[i].predict(obs[i])[0] for i in range(N)]).astype(np.float32)
        obs_out.append(obs.astype(np.float32, copy=True))
        act_out.append(labels)
        action = labels
        if act is not None and beta < 1.0:
            own = rng.random(N) >= beta
            action = np.where(own[:, None], act(obs), labels)
        if noise > 0.0:
            action = np.clip(action + noise * rng.standard_normal(action.shape), -1.0, 1.0)
        obs, _, _, _, _ = venv.step(action.astype(np.float32))
    return np.concatenate(obs_out), np.concatenate(act_out)


class ObsNorm:
    """Observation normalization of the safe format: ``mean``, ``var`` of a
    data set, ``clip((o - mean) / sqrt(var + eps), -clip, clip)`` in float64,
    then float32 (as :class:`agents.safe_policy.SafePolicy` computes it)."""

    def __init__(self, obs: np.ndarray, epsilon: float = 1e-8, clip: float = 10.0):
        obs = np.asarray(obs, dtype=np.float64)
        self.mean, self.var = obs.mean(axis=0), obs.var(axis=0)
        self.epsilon, self.clip = float(epsilon), float(clip)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return normalize(np.asarray(obs, dtype=np.float32), self.mean, self.var, self.epsilon, self.clip)

    def spec(self) -> dict:
        """The ``obs_norm`` entry of :func:`agents.safe_policy.write_policy`."""
        return {"mean": self.mean, "var": self.var, "epsilon": self.epsilon, "clip": self.clip}


class MLP(th.nn.Module):
    """``y = s * (W_k act(... act(W_1 x + b_1) ...) + b_k) + m``: the safe
    format's actor (the output scale ``s`` and shift ``m``, the spread and
    mean of the targets, folded into the last layer by :meth:`layers`); the
    action is ``clip(y, -1, 1)``."""

    def __init__(self, n_in: int, n_out: int, hidden=(256, 256, 256), activation: str = "relu"):
        super().__init__()
        act = {"tanh": th.nn.Tanh, "relu": th.nn.ReLU}[activation]
        sizes, modules = [n_in, *hidden, n_out], []
        for k in range(len(sizes) - 1):
            modules.append(th.nn.Linear(sizes[k], sizes[k + 1]))
            if k < len(sizes) - 2:
                modules.append(act())
        self.net, self.activation = th.nn.Sequential(*modules), activation
        self.register_buffer("scale", th.ones(n_out))
        self.register_buffer("shift", th.zeros(n_out))

    def forward(self, x: th.Tensor) -> th.Tensor:
        return self.net(x) * self.scale + self.shift

    def layers(self) -> list:
        """``(W, b)`` of every linear layer, in order (the output scale and shift in the last)."""
        linear = [m for m in self.net if isinstance(m, th.nn.Linear)]
        out = [(m.weight.detach(), m.bias.detach()) for m in linear]
        W, b = out[-1]
        out[-1] = (W * self.scale[:, None], b * self.scale + self.shift)
        return out

    def act(self, x: np.ndarray) -> np.ndarray:
        """``clip(y, -1, 1)`` for normalized observations ``x`` (numpy)."""
        with th.no_grad():
            return np.clip(self(th.as_tensor(x, dtype=th.float32)).numpy(), -1.0, 1.0)


def fit_mlp(
    net: MLP,
    x: np.ndarray,
    y: np.ndarray,
    epochs: int,
    batch_size: int = 1024,
    learning_rate: float = 1e-3,
    final_learning_rate: float = 1e-5,
    weight_decay: float = 0.0,
    seed: int = 0,
) -> float:
    """Minimize the mean squared error of ``net(x)`` against ``y`` in units
    of the targets' spread (``net``'s output scale, set from ``y`` on the
    first fit) with AdamW, the learning rate decaying from ``learning_rate``
    to ``final_learning_rate`` on a cosine over all ``epochs``; returns the
    last epoch's mean squared error in ``y``'s units."""
    gen = th.Generator().manual_seed(seed)
    X, Y = th.as_tensor(x), th.as_tensor(y)
    if bool(th.all(net.scale == 1.0)) and bool(th.all(net.shift == 0.0)):
        net.shift.copy_(Y.mean(0))
        net.scale.copy_(Y.std(0).clamp_min(1e-3))
    n = len(X)
    optimizer = th.optim.AdamW(net.parameters(), lr=learning_rate, weight_decay=weight_decay)
    total = epochs * -(-n // batch_size)
    schedule = th.optim.lr_scheduler.CosineAnnealingLR(optimizer, total, eta_min=final_learning_rate)
    net.train()
    loss_sum = 0.0
    for _ in range(epochs):
        perm, loss_sum = th.randperm(n, generator=gen), 0.0
        for start in range(0, n, batch_size):
            idx = perm[start : start + batch_size]
            error = net(X[idx]) - Y[idx]
            loss = th.mean((error / net.scale) ** 2)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            schedule.step()
            loss_sum += float(th.mean(error.detach() ** 2)) * len(idx)
    net.eval()
    return loss_sum / n


def clone_vector(venv, cfg: BCConfig, hidden, activation: str = "tanh", seed: int = 0) -> tuple:
    """Behaviour cloning and DAgger of each sub-env's optimal-force expert on the native
    vector env ``venv`` (``NEXT_STEP`` autoreset): ``cfg.expert_steps`` expert states, an
    :class:`MLP` of ``hidden`` layers fitted by :func:`fit_mlp` on them (normalized by
    :class:`ObsNorm` of the first round), then ``cfg.dagger_iterations`` rounds of
    ``cfg.dagger_steps`` states under the learner mixed with the expert (``beta = 0.5^k``),
    refitted on all states so far. Returns ``(net, norm, record)``, ``record`` the states,
    each fit's error and the wall time."""
    import time

    from .expert import OptimalForceExpert

    t0 = time.perf_counter()
    experts = [OptimalForceExpert(venv.unwrapped.sub_env(i)) for i in range(venv.num_envs)]
    n_obs, n_act = venv.single_observation_space.shape[0], venv.single_action_space.shape[0]
    obs, acts, errors, net, norm = [], [], [], None, None
    for k in range(cfg.dagger_iterations + 1):
        act = None if net is None else (lambda o, net=net, norm=norm: net.act(norm(o)))
        steps = cfg.expert_steps if k == 0 else cfg.dagger_steps
        o, a = collect_vector(venv, experts, steps, act, 0.5**k, seed=seed + 100_000 * k)
        obs.append(o), acts.append(a)
        if net is None:
            norm = ObsNorm(o)
            th.manual_seed(seed)
            net = MLP(n_obs, n_act, hidden, activation)
        x, y = norm(np.concatenate(obs)), np.concatenate(acts)
        errors.append(fit_mlp(net, x, y, cfg.epochs, cfg.batch_size, cfg.learning_rate, seed=seed + k))
    record = {"states": int(len(x)), "action_mse": errors, "wall_time_s": time.perf_counter() - t0}
    return net, norm, record

"""The optimal-force expert and the baseline controllers.

The expert reads the disturbance ``w`` (the wrist sensor), the pose error
``e`` and the velocity ``v`` from the observation, adds a PD corrective
wrench that pulls drift back, and commands the optimal normal forces of the
env's criterion at the design friction ``mu * safety`` (the friction safety
margin)::

    f = argmin J(f_n)  s.t.  G f = -(w - w_pd),  |f_t| <= safety mu f_n,
    w_pd = -(K_p e + K_d v)

Every controller here speaks stable-baselines3's
``predict(observation, state=None, episode_start=None, deterministic=True)``
and accepts one observation or a batch, so the same evaluation code runs
experts, baselines and learned policies.
"""

from __future__ import annotations

import numpy as np

__all__ = ["OptimalForceExpert", "RandomPolicy", "ConstantSqueeze", "make_baseline"]


class _Policy:
    def __init__(self, env):
        self.env = env.unwrapped
        self.action_space = self.env.action_space
        self.observation_space = self.env.observation_space

    def _act(self, obs: np.ndarray) -> np.ndarray:  # one observation -> one action
        raise NotImplementedError

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(observation, dtype=np.float64)
        if obs.shape == self.observation_space.shape:
            return self._act(obs), state
        if obs.ndim == 2 and obs.shape[1:] == self.observation_space.shape:
            return np.stack([self._act(o) for o in obs]), state
        raise ValueError(
            f"observation must have shape {self.observation_space.shape} or (N, ...), got {obs.shape}"
        )


class OptimalForceExpert(_Policy):
    """Solver forces for the sensed wrench plus PD correction (module docstring).

    ``natural_frequency`` [rad/s] and ``damping_ratio`` set the PD gains from
    the object's mass and inertia. The expert reads only what the env
    documents for controllers (:class:`graspgym.envs.grasp_env.GraspEnv`):
    its design-friction solver, the observation's decoding and the action
    mapping.
    """

    def __init__(self, env, natural_frequency: float = 15.0, damping_ratio: float = 1.0):
        super().__init__(env)
        mass, inertia = self.env.object_inertia()
        self.solver = self.env.design_solver()
        w2, zw = natural_frequency**2, 2 * damping_ratio * natural_frequency
        self.kp = np.array([mass * w2, mass * w2, inertia * w2])
        self.kd = np.array([mass * zw, mass * zw, inertia * zw])

    def forces(self, obs: np.ndarray) -> np.ndarray:
        """Commanded normal forces [N] for one observation."""
        u = self.env
        w, e, v = u.decode_observation(obs)
        w_pd = -(self.kp * e + self.kd * v)
        sol = self.solver.solve(w - w_pd)
        return u.residual_base(sol) if sol.found else np.full(u.n, u.max_force)

    def _act(self, obs):
        u = self.env
        if u.action_mode == "absolute":
            return u.force_to_action(self.forces(obs))
        base = u.residual_base(self.solver.solve(u.decode_observation(obs)[0]))  # as the env computes it
        return u.force_to_action(self.forces(obs), base)


class RandomPolicy(_Policy):
    """Uniform random actions from a seeded generator."""

    def __init__(self, env, seed: int = 0):
        super().__init__(env)
        self.rng = np.random.default_rng(seed)

    def _act(self, obs):
        return self.rng.uniform(-1.0, 1.0, self.action_space.shape).astype(np.float32)


class ConstantSqueeze(_Policy):
    """The smallest constant forces that hold every disturbance of the
    configured range (the naive controller a user would otherwise write):
    the robust LP

        minimize sum(f_n)  s.t. for every w on a 2-degree grid at the largest
        magnitude (and +-torque): exists f_t(w) with G_n f_n + G_t f_t(w) = -w,
        |f_t(w)| <= mu f_n,   0 <= f_n <= max_force

    at the design friction. When no such forces exist below ``max_force``
    (``holds_all`` is False) it squeezes with the largest forces allowed.
    """

    def __init__(self, env):
        super().__init__(env)
        from scipy.optimize import linprog
        from scipy.sparse import lil_matrix

        u = self.env
        W = u.disturbance.grid()
        G_n, G_t = u.design_grasp.normal_tangent_matrices()
        n, K, mu = G_n.shape[1], len(W), u.design_grasp.mu
        nv = n + K * n
        A_eq, b_eq = lil_matrix((3 * K, nv)), np.zeros(3 * K)
        A_ub, b_ub = lil_matrix((2 * n * K, nv)), np.zeros(2 * n * K)
        for k, w in enumerate(W):
            cols = n + k * n + np.arange(n)
            A_eq[3 * k : 3 * k + 3, :n] = G_n
            A_eq[3 * k : 3 * k + 3, cols] = G_t
            b_eq[3 * k : 3 * k + 3] = -w
            for i in range(n):
                for s, row in ((1.0, 2 * (k * n + i)), (-1.0, 2 * (k * n + i) + 1)):
                    A_ub[row, cols[i]] = s
                    A_ub[row, i] = -mu[i]
        c = np.zeros(nv)
        c[:n] = 1.0
        bounds = [(0.0, u.max_force)] * n + [(None, None)] * (K * n)
        res = linprog(
            c, A_ub=A_ub.tocsr(), b_ub=b_ub, A_eq=A_eq.tocsr(), b_eq=b_eq, bounds=bounds, method="highs"
        )
        self.holds_all = bool(res.status == 0)
        self.squeeze = res.x[:n] if self.holds_all else np.full(n, u.max_force)

    def _act(self, obs):
        u = self.env
        if u.action_mode == "absolute":
            return u.force_to_action(self.squeeze)
        raise ValueError(
            "ConstantSqueeze needs action_mode='absolute' (a residual action depends on the state)"
        )


def make_baseline(name: str, env, seed: int = 0) -> _Policy:
    """``expert``, ``random`` or ``squeeze``."""
    if name == "expert":
        return OptimalForceExpert(env)
    if name == "random":
        return RandomPolicy(env, seed)
    if name == "squeeze":
        return ConstantSqueeze(env)
    raise ValueError(f"unknown baseline {name!r}; choose from expert, random, squeeze")

"""The optimal-force expert and the baseline controllers.

The expert reads the disturbance ``w`` (the wrist sensor), the pose error
``e`` and the velocity ``v`` from the observation, adds a PD corrective
wrench that pulls drift back, and commands the optimal normal forces of the
env's criterion at a design friction ``mu_d`` (by default the env's
``design_mu * safety``; ``design_friction`` sets it to any value > 0, below
or above the world's friction)::

    f = argmin J(f_n)  s.t.  G f = -(w - w_pd),  |f_t| <= mu_d f_n,
    w_pd = -(K_p e + K_d v)

Without the wrist sensor (``observe_wrench=False``, ThreeFingerBlind-v0)
the expert estimates ``w`` with :class:`WrenchEstimator` from the measured
contact forces and the velocity, optionally smoothed over steps.

The oracle expert (``oracle=True``) is the same controller told what the
env hides from its observation (:func:`hidden_from`): the true wrench ``w``
the coming step applies (no wrist sensor, or a delayed or noisy one), the
episode's friction ``mu`` (the design friction scales with it, ``mu_d
mu / mu_nominal``) and mass ``m`` (the PD gains follow it). It bounds what
a policy that infers these could gain over the expert. ``oracle_lag=k``
tells it the wrench ``k`` steps old, exactly (1: the wrench the step just
taken applied, the most a policy infers from the past without predicting).

Every controller here speaks stable-baselines3's
``predict(observation, state=None, episode_start=None, deterministic=True)``
and accepts one observation or a batch, so the same evaluation code runs
experts, baselines and learned policies.
"""

from __future__ import annotations

import numpy as np

from graspgym import checks
from graspgym.envs.core import template_solver
from graspgym.forces.solver import ForceSolver

__all__ = [
    "OptimalForceExpert",
    "WrenchEstimator",
    "RandomPolicy",
    "ConstantSqueeze",
    "make_baseline",
    "hidden_from",
]


def hidden_from(env) -> tuple[str, ...]:
    """What ``env``'s observation hides that an oracle expert is told:
    ``"wrench"`` (no wrist sensor, or a delayed or noisy one), ``"friction"``
    and ``"mass"`` (drawn per episode, ``mu_range`` and ``mass_range``)."""
    u = env.unwrapped
    hidden = ("wrench",) if not u.observe_wrench or u.sensor_delay or u.obs_noise else ()
    hidden += ("friction",) if u.mu_range is not None else ()
    return hidden + (("mass",) if u.mass_range is not None else ())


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


class WrenchEstimator:
    """The disturbance wrench from what a blind controller observes.

    Newton-Euler for the object over one control step ``dt`` (world frame,
    ``M = diag(m, m, I)`` the nominal inertia, ``R(phi)`` the object's
    rotation, ``G`` the grasp matrix in the object frame)::

        M (v_k - v_{k-1}) / dt = w_ext + R(phi) G f_meas

    where ``f_meas`` holds the measured normal and tangential contact forces,
    so ``w_est = M (v_k - v_{k-1}) / dt - R(phi) G f_meas`` (``R`` rotates the
    force rows; the moment row is frame-free). The estimate is the wrench of
    the step just taken (one step old), and exact up to the contact forces'
    change within the step (they are measured on its last physics substep).

    ``smoothing`` ``a`` in ``[0, 1)`` filters the estimate exponentially,
    ``w_k = (1 - a) w_est,k + a w_{k-1}`` (0: no filter), trading lag for
    noise.

    Stateful (the last velocity and estimate) and batched over leading axes.
    A new episode starts where ``episode_start`` says so or, when that is not
    given, where the observation is the reset one (pose error, velocity and
    contact forces all exactly zero); there the previous velocity is taken
    as zero and the filter restarts from the raw estimate.
    """

    def __init__(self, env, smoothing: float = 0.0):
        u = env.unwrapped
        self.env = u
        self.smoothing = checks.finite("smoothing", smoothing, minimum=0)
        if self.smoothing >= 1.0:
            raise ValueError(f"smoothing must be in [0, 1), got {smoothing!r}")
        self._design = None
        self._sync()
        self.dt = u.control_dt
        self._v = None
        self._w = None

    def _sync(self) -> None:
        """Read the object's inertia and grasp matrices again when the design
        grasp changed (a new level of ``RandomGrasp-v0``)."""
        u = self.env
        if u.design_grasp is self._design:
            return
        self._design = u.design_grasp
        mass, inertia = u.object_inertia()
        self.inertia = np.array([mass, mass, inertia])
        self.G_n, self.G_t = (
            u.design_grasp.normal_tangent_matrices()
        )  # geometry only: friction does not enter

    def reset(self) -> None:
        self._v = self._w = None

    def __call__(self, observation, episode_start=None) -> np.ndarray:
        """``w_est`` (shape ``(..., 3)``) for observations ``(..., d)``."""
        u = self.env
        self._sync()
        _, pose, v = u.decode_observation(observation)
        fn, ft = u.decode_contacts(observation)
        start = np.all(pose == 0, -1) & np.all(v == 0, -1) & np.all(fn == 0, -1) & np.all(ft == 0, -1)
        if episode_start is not None:
            start = np.asarray(episode_start, bool).reshape(start.shape)
        prev = self._v if self._v is not None and self._v.shape == v.shape else np.zeros_like(v)
        prev = np.where(start[..., None], 0.0, prev)
        self._v = v.copy()
        body = fn @ self.G_n.T + ft @ self.G_t.T  # contact wrench, object frame
        c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
        contact = np.stack(
            [c * body[..., 0] - s * body[..., 1], s * body[..., 0] + c * body[..., 1], body[..., 2]], -1
        )
        w = self.inertia * (v - prev) / self.dt - contact
        a = self.smoothing
        if a and self._w is not None and self._w.shape == w.shape:
            w = np.where(start[..., None], w, (1.0 - a) * w + a * self._w)
        self._w = w.copy()
        return w


class OptimalForceExpert(_Policy):
    """Solver forces for the sensed wrench plus PD correction (module docstring).

    ``natural_frequency`` [rad/s] and ``damping_ratio`` set the PD gains from
    the object's mass and inertia. The expert reads only what the env
    documents for controllers (:class:`graspgym.envs.grasp_env.GraspEnv`):
    its design-friction solver, the observation's decoding and the action
    mapping. Without the wrist sensor it reads the wrench from its
    :class:`WrenchEstimator` (:attr:`estimator`, None when it reads the
    sensor); ``estimate_wrench=True`` uses the estimator even with a sensor
    (on ThreeFingerDelay-v0 a fresh estimate beats the late, noisy reading),
    ``estimator_smoothing`` its filter. ``design_friction`` (> 0) is the
    friction coefficient the solver designs at, in place of the env's
    ``design_mu * safety``: one argument from far below to above the world's
    friction (the env's ``objective_ratio`` still compares with the env's
    optimum, so every setting is measured against the same reference).

    ``oracle=True`` tells it what the env hides (:func:`hidden_from`; module
    docstring), read off the env (:class:`graspgym.envs.core.CoreReadout`): the
    wrench the coming step applies (``wrench``) in place of the reading or the
    estimate, and the episode's friction and mass (``episode_params``; the
    moment of inertia scaled with the mass: the same plate). The solver
    then designs at ``design_friction * mu / mu_nominal`` (``design_friction``
    None: the env's ``design_mu * safety``), so the same sweep of
    ``design_friction`` is a sweep of the factor on the true friction.
    :attr:`told` names what it is told. ``oracle_lag`` (steps, with the
    wrench told) tells it the wrench that many steps old (at an episode's
    start, its first wrench): :meth:`predict` remembers the wrenches of the
    episode, one observation per call, ``episode_start`` marking the first.
    """

    def __init__(
        self,
        env,
        natural_frequency: float = 15.0,
        damping_ratio: float = 1.0,
        estimate_wrench: bool | None = None,
        design_friction: float | None = None,
        estimator_smoothing: float = 0.0,
        oracle: bool = False,
        oracle_lag: int = 0,
    ):
        super().__init__(env)
        checks.finite("natural_frequency", natural_frequency, positive=True)
        checks.finite("damping_ratio", damping_ratio, minimum=0)
        if design_friction is not None:
            design_friction = checks.finite("design_friction", design_friction, positive=True)
        self.design_friction = design_friction
        """the solver's friction coefficient (None: the env's design friction)"""
        self.told = hidden_from(self.env) if oracle else ()
        """what the oracle is told (:func:`hidden_from`; empty: not an oracle)"""
        if oracle and not self.told:
            raise ValueError(
                "oracle=True needs an env that hides the wrench, friction or mass from its observation;"
                " this one hides none"
            )
        self.oracle_lag = checks.whole("oracle_lag", oracle_lag, 0, unit="steps")
        if self.oracle_lag and "wrench" not in self.told:
            raise ValueError("oracle_lag needs oracle=True on an env that hides the wrench")
        self._seen: list = []  # the lagged oracle's wrenches of the episode, the oldest told first
        if oracle and estimate_wrench:
            raise ValueError("estimate_wrench=True and oracle=True: the oracle is told, it does not estimate")
        if estimate_wrench is None:
            estimate_wrench = not self.env.observe_wrench and not oracle
        if not estimate_wrench and not self.env.observe_wrench and "wrench" not in self.told:
            raise ValueError(
                "estimate_wrench=False needs an env that observes the wrench (observe_wrench=True)"
            )
        if estimate_wrench and self.env.action_mode == "residual":
            raise ValueError(
                "estimate_wrench=True needs action_mode='absolute' (residual actions use the sensor)"
            )
        self.estimator = WrenchEstimator(self.env, estimator_smoothing) if estimate_wrench else None
        self._gains, self._design, self._truth = (natural_frequency, damping_ratio), None, None
        self._sync()

    def _episode_truth(self) -> tuple[float | None, float | None]:
        """The episode's ``(friction, mass)`` as far as the oracle is told them (None: not told)."""
        u = self.env
        if "friction" not in self.told and "mass" not in self.told:
            return None, None
        params = u.episode_params
        mu, mass = params["mu"], params["mass"]
        return (mu if "friction" in self.told else None), (mass if "mass" in self.told else None)

    def _sync(self) -> None:
        """The design solver and the PD gains of the env's current design
        grasp (read again on a new level of ``RandomGrasp-v0``) and, for the
        oracle, of the episode's friction and mass."""
        truth = self._episode_truth()
        if self.env.design_grasp is self._design and truth == self._truth:
            return
        self._design, self._truth = self.env.design_grasp, truth
        natural_frequency, damping_ratio = self._gains
        mass, inertia = self.env.object_inertia()
        mu_true, mass_true = truth
        if mass_true is not None:  # the same plate: the moment scales with the mass
            mass, inertia = mass_true, inertia * mass_true / mass
        self._env_solver = self.env.design_solver()  # the env's own: the residual base
        self.solver = self._env_solver
        grasp = self.env.design_grasp
        if mu_true is not None:  # a solver of the episode's design friction (not warmed up: one episode)
            design = self.design_friction
            if design is None:
                design = float(self.env.design_mu * self.env.safety)
            self.solver = ForceSolver(grasp.with_mu(design * mu_true / self.env.mu), self.env.objective)
        elif self.design_friction is not None:
            grasp = grasp.with_mu(self.design_friction)
            self.solver = template_solver(grasp, self.env.objective, self.env.disturbance).copy()
        w2, zw = natural_frequency**2, 2 * damping_ratio * natural_frequency
        self.kp = np.array([mass * w2, mass * w2, inertia * w2])
        self.kd = np.array([mass * zw, mass * zw, inertia * zw])

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        if self.oracle_lag:
            self._remember(observation, episode_start)
        if self.estimator is None:
            return super().predict(observation, state, episode_start, deterministic)
        obs = np.asarray(observation, dtype=np.float64)
        shape = self.observation_space.shape
        if obs.shape != shape and not (obs.ndim == 2 and obs.shape[1:] == shape):
            raise ValueError(f"observation must have shape {shape} or (N, ...), got {obs.shape}")
        w = self.estimator(obs, episode_start)
        if obs.ndim == 1:
            return self.env.force_to_action(self.forces(obs, w)), state
        return np.stack([self.env.force_to_action(self.forces(o, wi)) for o, wi in zip(obs, w)]), state

    def _remember(self, observation, episode_start) -> None:
        """The lagged oracle's memory ``[w_(k - lag), ..., w_k]``: the wrench the
        coming step applies joins the last ``oracle_lag``; all of it where an episode starts."""
        if np.asarray(observation).shape != self.observation_space.shape:
            raise ValueError("oracle_lag needs one observation per predict call (one expert per episode)")
        u = self.env
        now = u.wrench
        start = not self._seen or (episode_start is not None and bool(np.any(episode_start)))
        self._seen = [now] * (self.oracle_lag + 1) if start else self._seen[1:] + [now]

    def forces(self, obs: np.ndarray, wrench=None) -> np.ndarray:
        """Commanded normal forces [N] for one observation (``wrench``: the
        disturbance to design for, default the sensed one)."""
        u = self.env
        self._sync()
        w, e, v = u.decode_observation(obs)
        if wrench is not None:
            w = wrench
        elif "wrench" in self.told:  # the oracle's: what the coming step applies, or oracle_lag steps old
            w = self._seen[0] if self._seen else u.wrench
        w_pd = -(self.kp * e + self.kd * v)
        sol = self.solver.solve(w - w_pd)
        return u.residual_base(sol) if sol.usable else np.full(u.n, u.max_force)

    def _act(self, obs):
        u = self.env
        if u.action_mode == "absolute":
            return u.force_to_action(self.forces(obs))
        base = u.residual_base(self._env_solver.solve(u.decode_observation(obs)[0]))  # as the env has it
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

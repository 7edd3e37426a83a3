import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import graspgym  # noqa: F401
from agents.expert import OptimalForceExpert
from graspgym.envs.task import DEFAULT_REWARD_WEIGHTS, QUALITY_COSTS, SEPARATION_FORCE, SLIP_TOL, GraspTask

ENV_ID = "graspgym/ThreeFinger-v0"
LIMIT = np.array([0.01, 0.0, 0.15])  # at both pose limits (still held)


def _bounds(task: GraspTask) -> tuple[float, float, float]:
    """Best and worst reward of a held step, and the reward of the drop step,
    over extreme inputs."""
    best = max(float(task.reward(r, np.zeros(3), False)[0]) for r in (0.0, 1.0))
    worst = min(
        float(task.reward(r, e, False)[0]) for r in (np.nan, np.inf, 0.0, 1e9) for e in (LIMIT, 10 * LIMIT)
    )
    drop = max(float(task.reward(r, e, True)[0]) for r in (1.0, np.nan) for e in (np.zeros(3), LIMIT))
    return float(best), worst, drop


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    hold=st.floats(0.01, 10.0),
    pose=st.floats(0.0, 5.0),
    quality=st.floats(0.0, 5.0),
    drop=st.floats(1.0, 3.0),
    horizon=st.integers(1, 500),
    cost=st.sampled_from(QUALITY_COSTS),
)
def test_every_held_episode_outearns_every_dropped_one(hold, pose, quality, drop, horizon, cost):
    weights = {"hold": hold, "pose": pose, "quality": quality, "drop": drop}
    task = GraspTask("norm", horizon=horizon, weights=weights, quality_cost=cost)
    best, worst, drop_step = _bounds(task)
    worst_held = horizon * worst
    best_dropped = max((k - 1) * best + drop_step for k in range(1, horizon + 1))
    assert worst_held > best_dropped


def test_default_reward_pays_for_holding():
    task = GraspTask("entropy")
    best, worst, drop_step = _bounds(task)
    assert best == DEFAULT_REWARD_WEIGHTS["hold"]
    assert worst == pytest.approx(0.2)  # a held step earns at least hold - pose - quality
    assert drop_step == pytest.approx(-task.horizon * 0.8)


def test_effort_cost_pays_for_less_force_and_deviation_for_the_optimum():
    ratios = np.array([0.0, 0.5, 0.9, 1.0, 1.1, 2.0, 10.0])
    effort = GraspTask("norm", quality_cost="effort").reward(ratios, np.zeros(3), False)[1]["quality"]
    deviation = GraspTask("norm").reward(ratios, np.zeros(3), False)[1]["quality"]
    assert np.all(np.diff(effort) < 0)  # every newton less earns more
    assert effort[0] == 0.0 and np.all(effort > -DEFAULT_REWARD_WEIGHTS["quality"])
    assert deviation[3] == 0.0 and np.all(deviation[:3] < 0)  # below the optimum costs too
    for cost in QUALITY_COSTS:  # an unknown optimum costs the whole weight, under either cost
        nan = GraspTask("minimax", quality_cost=cost).reward(np.nan, np.zeros(3), False)[1]["quality"]
        assert nan == -DEFAULT_REWARD_WEIGHTS["quality"]
    with pytest.raises(ValueError, match="quality_cost must be one of 'deviation', 'effort', got 'l1'"):
        GraspTask("norm", quality_cost="l1")
    with pytest.raises(ValueError, match="needs a criterion that grows with the forces"):
        GraspTask("entropy", quality_cost="effort")


def test_reward_batches_like_single_steps():
    task = GraspTask("minimax", shaping=True)
    rng = np.random.default_rng(0)
    ratio = rng.uniform(0, 3, 16)
    ratio[3] = np.nan
    pose = rng.normal(0, 0.01, (16, 3))
    dropped = rng.random(16) < 0.3
    phi, prev = -rng.random(16), -rng.random(16)
    total, terms = task.reward(ratio, pose, dropped, phi, prev)
    for i in range(16):
        t_i, terms_i = task.reward(ratio[i], pose[i], dropped[i], phi[i], prev[i])
        assert total[i] == t_i
        assert all(terms[k][i] == terms_i[k] for k in terms)


def _episode(env, seed, squeeze=0.0, release_at=None):
    expert = OptimalForceExpert(env)
    obs, _ = env.reset(seed=seed)
    total, held = 0.0, True
    for step in range(400):
        f = expert.forces(obs) + [squeeze, squeeze, 0.0]  # A and B face each other: an internal force
        if release_at is not None and step >= release_at:
            f = np.zeros(3)
        obs, r, term, trunc, info = env.step(env.unwrapped.force_to_action(np.minimum(f, 6.0)))
        total += r
        if term or trunc:
            held = info["is_success"]
            break
    return total, held


def test_in_the_env_holding_badly_beats_dropping_late():
    env = gym.make(ENV_ID)
    badly, held = _episode(env, 0, squeeze=1.5)  # holds with forces far from optimal
    assert held
    late, held_late = _episode(env, 0, release_at=195)  # optimal forces, let go near the end
    assert not held_late
    assert badly > late


def test_contact_states_follow_the_measurement_thresholds():
    task = GraspTask("norm", mu=0.5)
    normal = np.array([[1.0, 5e-4, 2.0]])
    tangent = np.array([[0.499, 0.0, 0.1]])
    ratio, states = task.contact_states(normal, tangent)
    assert states.tolist() == [["slip", "separate", "stick"]]
    assert np.isnan(ratio[0, 1]) and ratio[0, 0] == pytest.approx(0.998)


def test_bad_reward_weights_raise():
    with pytest.raises(ValueError, match="unknown reward weight 'speed'"):
        GraspTask("norm", weights={"speed": 1.0})
    with pytest.raises(ValueError, match="must be a finite number"):
        GraspTask("norm", weights={"hold": float("nan")})
    with pytest.raises(ValueError, match="reward weight 'hold' must be a finite number >= 0, got 'x'"):
        GraspTask("norm", weights={"hold": "x"})
    with pytest.raises(ValueError, match="horizon"):
        GraspTask("norm", horizon=0)


@pytest.mark.parametrize("objective", ["norm", "minimax", "entropy"])
def test_compiled_rules_are_the_library_definitions(objective):
    from graspgym.objectives import criterion_value
    from graspgym.quality import friction_ratio, limit_states

    task = GraspTask(objective, mu=0.5)
    rng = np.random.default_rng(1)
    forces = rng.uniform(0, 3, (64, 3))
    optimum = np.concatenate([rng.uniform(0, 3, 60), [0.0, np.inf, np.nan, -1.0]])
    value, ratio = task.quality(forces, optimum)
    assert np.array_equal(value, criterion_value(objective, forces))
    shift = 1.0 if objective == "entropy" else 0.0  # (1 + J) / (1 + J*) for entropy
    ok = (optimum + shift > 0) & (optimum + shift < np.inf)
    want = np.full(64, np.nan)
    want[ok] = (value[ok] + shift) / (optimum[ok] + shift)
    assert np.array_equal(ratio, want, equal_nan=True)
    normal = np.concatenate([rng.uniform(0, 3, (60, 3)), [[0.0, 5e-4, 1e-3]] * 4])
    tangent = rng.uniform(-1.5, 1.5, (64, 3))
    tangent[:, 0] = 0.5 * normal[:, 0] * rng.choice([0.97, 0.98, 0.99, 1.0], 64)  # about the slip threshold
    mu_ratio, states = task.contact_states(normal, tangent)
    want = friction_ratio(normal, tangent, 0.5, separation_tol=SEPARATION_FORCE)
    assert np.array_equal(mu_ratio, want, equal_nan=True)
    codes = limit_states(normal, want, separation_tol=SEPARATION_FORCE, slip_tol=SLIP_TOL)
    assert np.array_equal(states, codes)

"""RandomGrasp-v0's levels: deterministic objects and grasps with force
closure, rebuilt in the world at reset, drawn from the env's generator."""

import gymnasium as gym
import numpy as np
import pytest
from scipy.spatial import ConvexHull

import graspgym  # noqa: F401
from graspgym import Grasp
from graspgym.envs import levels
from graspgym.envs.levels import MIN_EPSILON, LevelSpec, draw_level
from graspgym.envs.world import BatchWorld
from graspgym.forces.kernels import numpy_sum

RANDOM = "graspgym/RandomGrasp-v0"


def qhull_epsilon(level):
    """Independent Ferrari-Canny epsilon of a level (Qhull, unit radius)."""
    g, V = level.grasp, level.grasp.outline
    radius = 0.5 * max(np.linalg.norm(a - b) for a in V for b in V)
    rows = []
    for c in g.contacts:
        t = np.array([-c.normal[1], c.normal[0]])
        for f in (c.normal + c.mu * t, c.normal - c.mu * t):
            r = c.position - g.center
            rows.append([f[0], f[1], (r[0] * f[1] - r[1] * f[0]) / radius])
    hull = ConvexHull(np.array(rows))
    return max(0.0, -hull.equations[:, -1].max())


@pytest.mark.parametrize("n_fingers", [2, 3, 4, 5])
def test_levels_are_convex_sized_and_in_force_closure(n_fingers):
    spec = LevelSpec(n_fingers=n_fingers)
    for k in range(25 if n_fingers == 2 else 60):
        level = draw_level(k, spec)
        V = level.grasp.outline
        assert 3 <= len(V) <= 8
        edges = np.roll(V, -1, axis=0) - V
        turns = (
            edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1] - edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]
        )
        assert (turns > 0).all()  # convex, counter-clockwise
        diameter = max(np.linalg.norm(a - b) for a in V for b in V)
        assert spec.across[0] - 1e-12 <= diameter <= spec.across[1] + 1e-12
        widths = [np.ptp(V @ np.array([-e[1], e[0]]) / np.linalg.norm(e)) for e in edges]
        assert diameter / min(widths) <= levels.MAX_ASPECT + 1e-9
        assert level.grasp.n == n_fingers and spec.mu_range[0] <= level.mu <= spec.mu_range[1]
        assert spec.mass_range[0] <= level.mass <= spec.mass_range[1]
        points = np.array([c.position for c in level.grasp.contacts])
        gaps = np.linalg.norm(points[:, None] - points[None], axis=-1) + np.eye(n_fingers)
        assert gaps.min() >= levels.SEPARATION - 1e-12
        assert level.epsilon >= MIN_EPSILON
        assert level.epsilon == pytest.approx(qhull_epsilon(level), rel=1e-9)


def test_a_level_index_always_gives_the_same_level():
    first = [draw_level(k) for k in (0, 1, 7, 10**6)]
    draw_level.cache_clear()
    again = [draw_level(k) for k in (0, 1, 7, 10**6)]
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a.grasp.outline, b.grasp.outline)
        assert (a.mu, a.mass, a.epsilon) == (b.mu, b.mass, b.epsilon)
    # PCG64 through a SeedSequence: the same stream on every machine
    assert [len(L.grasp.outline) for L in first] == [7, 6, 8, 8]
    assert [round(L.mu, 6) for L in first] == [0.69249, 0.677482, 0.349784, 0.684886]


def test_a_level_that_cannot_be_drawn_raises(monkeypatch):
    monkeypatch.setattr(levels, "MIN_EPSILON", 10.0)  # no grasp has this margin
    monkeypatch.setattr(levels, "POLYGON_TRIES", 3)
    draw_level.cache_clear()
    with pytest.raises(RuntimeError, match="no convex polygon with a force-closure grasp"):
        draw_level(0)
    draw_level.cache_clear()


def test_a_reshaped_world_steps_bitwise_like_a_new_one():
    a, b = draw_level(3), draw_level(4)
    batch = BatchWorld(2, a.grasp, scale=1.0, mass=a.mass, mu=a.mu)
    batch.reset([1], mu=[b.mu], mass=[b.mass], grasps=[b.grasp])
    fresh = BatchWorld(1, b.grasp, scale=1.0, mass=b.mass, mu=b.mu)
    rng = np.random.default_rng(0)
    for _ in range(40):
        f, w = rng.uniform(0.5, 3.0, (1, 3)), rng.uniform(-0.5, 0.5, (1, 3))
        batch.step(np.vstack([f, f]), np.vstack([w, w]))
        fresh.step(f, w)
        for name in ("pose_error", "velocity", "contact_normal", "contact_tangent"):
            np.testing.assert_array_equal(getattr(batch, name)[1], getattr(fresh, name)[0], err_msg=name)


def test_levels_come_from_the_range_and_the_observation_shows_the_grasp():
    env = gym.make(RANDOM, num_levels=5, start_level=100)
    u = env.unwrapped
    seen = set()
    for seed in range(20):
        obs, info = env.reset(seed=seed)
        level = draw_level(info["level"], u.core.level_spec)
        seen.add(info["level"])
        assert info["episode_params"]["mu"] == level.mu and info["episode_params"]["mass"] == level.mass
        geometry = obs[-(4 * u.n + 1) :]
        half = 0.5 * u.core.level_spec.across[1]
        for i, c in enumerate(level.grasp.contacts):
            np.testing.assert_allclose(
                geometry[4 * i : 4 * i + 2], (c.position - level.grasp.center) / half, rtol=1e-6
            )
            np.testing.assert_allclose(geometry[4 * i + 2 : 4 * i + 4], c.normal, rtol=1e-6)
        assert geometry[-1] == pytest.approx(level.mu * u.safety, rel=1e-6)
        assert u.design_grasp.mu[0] == pytest.approx(level.mu * u.safety)
    assert seen <= set(range(100, 105)) and len(seen) > 1
    env = gym.make(RANDOM, num_levels=1, start_level=42)
    assert {env.reset(seed=s)[1]["level"] for s in range(5)} == {42}
    far = 3_000_000_000  # a finite level set may lie anywhere; only unlimited ones end at MAX_LEVEL
    assert gym.make(RANDOM, num_levels=2, start_level=far).reset(seed=0)[1]["level"] in (far, far + 1)


@pytest.mark.parametrize(
    "kwargs,name",
    [
        ({"n_fingers": 1}, "n_fingers"),
        ({"n_fingers": 6}, "n_fingers"),
        ({"num_levels": -1}, "num_levels"),
        ({"start_level": -3}, "start_level"),
        ({"start_level": 1.5}, "start_level"),
        ({"start_level": 2**31 - 1}, "start_level must be a whole number >= 0 and <= 2147483646"),
        ({"mu_range": (0.2, 0.4)}, "mu_range"),
    ],
)
def test_bad_level_arguments_raise_naming_the_argument(kwargs, name):
    with pytest.raises(ValueError, match=name):
        gym.make(RANDOM, **kwargs)


def test_level_arguments_need_drawn_levels():
    with pytest.raises(ValueError, match="grasp='random'"):
        gym.make("graspgym/ThreeFinger-v0", num_levels=10)


def test_inverted_level_ranges_raise():
    with pytest.raises(ValueError, match="mu_range"):
        LevelSpec(mu_range=(0.7, 0.3))


@pytest.mark.parametrize("n_fingers", [2, 4])
def test_the_spaces_follow_the_finger_count(n_fingers):
    env = gym.make(RANDOM, n_fingers=n_fingers)
    obs, _ = env.reset(seed=0)
    assert env.action_space.shape == (n_fingers,)
    assert obs.shape == env.observation_space.shape == (9 + 3 * n_fingers + 4 * n_fingers + 1,)
    assert env.observation_space.contains(obs)


def test_the_expert_holds_on_new_levels():
    from agents.evaluate import evaluate
    from agents.expert import OptimalForceExpert

    env = gym.make(RANDOM, start_level=10**6)
    result = evaluate(OptimalForceExpert(env), env, episodes=20, seed=0)
    assert result["success_rate"] >= 0.9
    assert result["mean_objective_ratio"] < 1.1


def test_render_draws_the_level():
    env = gym.make(RANDOM, render_mode="rgb_array")
    env.reset(seed=0)
    a = env.render()
    env.reset(seed=1)
    b = env.render()
    assert a.shape == b.shape and a.dtype == np.uint8 and not np.array_equal(a, b)


def test_a_reset_option_names_the_level_in_both_envs():
    env = gym.make(RANDOM)
    _, info = env.reset(seed=0, options={"level": 777})
    assert info["level"] == 777
    venv = gym.make_vec(RANDOM, num_envs=2)
    _, info = venv.reset(seed=0, options={"level": [5, 6]})
    assert info["level"].tolist() == [5, 6]
    with pytest.raises(ValueError, match="level"):
        env.reset(options={"level": -1})
    with pytest.raises(ValueError, match="grasp='random'"):
        gym.make("graspgym/ThreeFinger-v0").reset(options={"level": 3})


def test_a_sub_env_view_reads_its_own_level_like_the_single_env():
    venv = gym.make_vec(RANDOM, num_envs=3)
    venv.reset(seed=10)
    for i in range(3):
        single = gym.make(RANDOM).unwrapped
        single.reset(seed=10 + i)
        view = venv.sub_env(i)
        assert view.design_grasp.key() == single.design_grasp.key()
        assert view.object_inertia() == single.object_inertia()
        np.testing.assert_array_equal(view.residual_base(), single.residual_base())
    with pytest.raises(ValueError, match="row"):
        venv.sub_env(3)


def test_the_dataset_expert_holds_random_levels_row_by_row(tmp_path):
    from agents.datasets import Behaviour, episode_metrics, rollout

    act = Behaviour(RANDOM, ["expert"] * 4, seed=0)
    episodes = rollout(RANDOM, act, episodes=4, seed=0, num_envs=4)
    assert episode_metrics(episodes)["success_rate"] == 1.0


def test_compiled_sums_add_in_numpys_order():
    """The level arithmetic's sums are numpy's, bit for bit (pairwise blocks from 8 terms)."""
    rng = np.random.default_rng(0)
    for n in list(range(1, 40)) * 20:
        a = rng.normal(size=n) * 10.0 ** rng.integers(-6, 6, n)
        assert numpy_sum(a) == a.sum()


def test_the_fused_product_rounds_once():
    """``_dot2`` is ``a0 b0 + a1 b1`` with the second product not rounded:
    exactly the rounded exact value (checked in rationals)."""
    from fractions import Fraction

    rng = np.random.default_rng(1)
    for a0, a1, b0, b1 in rng.normal(size=(500, 4)):
        prod = float(a0 * b0)
        exact = Fraction(a1) * Fraction(b1) + Fraction(prod)
        assert levels._dot2(a0, a1, b0, b1) == float(exact)


def test_a_levels_grasp_is_the_checked_constructors():
    """``Grasp.planar`` (unchecked) builds what ``Grasp`` builds, read-only arrays included."""
    for k in range(5):
        g = draw_level(k).grasp
        checked = Grasp(g.contacts, g.center.copy(), g.name, g.outline.copy())
        assert vars(g).keys() == vars(checked).keys() and g.key() == checked.key()
        np.testing.assert_array_equal(g.outline, checked.outline)
        assert not (g.center.flags.writeable or g.outline.flags.writeable)

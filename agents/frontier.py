"""The expert's frontier: what the optimal-force expert achieves over its knobs.

    python -m agents.frontier --task graspgym/ThreeFingerBlind-v0 --episodes 200 --json blind.json

A learned policy beats a controller with a tuning knob only where no setting
of the knob does as well, so the expert (:class:`agents.expert.OptimalForceExpert`)
is swept over its settings, each evaluated on the same seeded episodes on
the native vector env (one expert per sub-env):

* its design friction ``mu_d`` (``design_friction``) from 0.3 to 2 times the
  world's nominal friction ``mu`` (:data:`FACTORS`, geometric), then
  :data:`REFINE` more points on each side of the knee (the least-force
  setting whose success is within :data:`KNEE_TOL` of the best) and past the
  edge (the highest friction there, where success starts to fall);
* at the knee's friction, its other knobs (:func:`knob_settings`), one at a
  time: the PD gains (``natural_frequency``, ``damping_ratio``), the Blind
  estimator's filter (``estimator_smoothing``) and, with a delayed or noisy
  wrist sensor, the estimate in place of the reading (``estimate_wrench``);
  when the best of them beats the knee, the coarse design frictions again
  with that setting (one round of coordinate search).

The oracle's frontier (``sweep(..., oracle=True)``, ``--oracle``) is the
same sweep of the expert told what the task hides (:func:`hidden`;
:func:`agents.expert.hidden_from`: the true wrench, the episode's friction
and mass), its design friction scaled with the episode's true friction
where it is told that; the estimator's knobs do not apply to it.
``oracle_lag=1`` tells it the wrench one step old instead (the wrench the
step just taken applied, exactly: what a policy infers from the past at
best, without predicting the coming step).

Each point (:func:`episode_stats`): success rate with its 95% Wilson
interval, mean force norm ``||f_cmd||`` [N] and objective ratio (step-weighted
over the episodes) with 95% percentile-bootstrap intervals over episodes,
mean return. ``pareto`` marks the points no other point beats on both
success and force. A policy is dominated (:func:`dominated_by`) when some
setting's success interval overlaps the policy's and its mean force is at
most the policy's. A policy *beats* a setting by the margin (:func:`beats`)
with success >= the setting's + :data:`GAIN`, or success >= the setting's -
:data:`TIE` with mean force <= :data:`FORCE_FACTOR` times the setting's; it
beats the frontier when it beats every setting. :func:`winnable` asks that
of the oracle's points: no policy that knows only what the oracle is told
beats the frontier where the oracle does not.

:func:`beyond_training` lists a task's conditions outside its training
ranges (friction, delay, mass, disturbance, noise); :func:`evaluation_venv`
builds the vector env of a condition.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

from graspgym.envs import ENV_KWARGS

from .evaluate import evaluate_vector, pooled_means, vector_actor
from .expert import OptimalForceExpert, hidden_from
from .stats import REPS, bootstrap_ci, wilson

__all__ = [
    "FACTORS",
    "REFINE",
    "KNEE_TOL",
    "DEFAULT_KNOBS",
    "evaluation_venv",
    "expert_actor",
    "episode_stats",
    "evaluate_setting",
    "knob_settings",
    "sweep",
    "mark_pareto",
    "dominated_by",
    "reference_setting",
    "GAIN",
    "TIE",
    "FORCE_FACTOR",
    "hidden",
    "beats",
    "winnable",
    "beyond_training",
    "nominal_friction",
    "main",
]

FACTORS = tuple(np.round(np.geomspace(0.3, 2.0, 9), 4).tolist())
"""coarse design frictions, as multiples of the world's nominal friction"""
REFINE = 2
"""extra points on each side of the knee"""
KNEE_TOL = 0.01
"""success within this of the best counts as the best (the knee: the least force there)"""
DEFAULT_KNOBS = {"natural_frequency": 15.0, "damping_ratio": 1.0, "estimator_smoothing": 0.0}
GAIN, TIE, FORCE_FACTOR = 0.05, 0.01, 0.9
"""the margin by which a policy beats an expert setting (:func:`beats`)"""
OBJECTIVE = "norm"


def evaluation_venv(task: str, episodes: int, condition: dict | None = None, objective: str = OBJECTIVE):
    """The vector env of ``episodes`` sub-envs of ``task`` under ``condition``
    (``{"env_kwargs": {...}, "largest_disturbance": [lo, hi]}``, both optional).
    ``largest_disturbance`` replaces the range each episode's largest force is
    drawn from after the env is built, so the wrist sensor keeps the scale of
    the training configuration (a larger configured range would rescale the
    observed wrench, which no policy was trained to read)."""
    condition = condition or {}
    venv = gym.make_vec(task, episodes, objective=objective, **condition.get("env_kwargs", {}))
    largest = condition.get("largest_disturbance")
    if largest is not None:
        lo, hi = (float(x) for x in largest)
        if not 0 < lo <= hi:
            raise ValueError(f"largest_disturbance must be 0 < lo <= hi, got {largest!r}")
        venv.unwrapped.core.magnitude_range = (lo, hi)
    return venv


def nominal_friction(task: str) -> float:
    """The world's nominal friction coefficient of ``task`` (its ``mu``)."""
    env = gym.make(task)
    try:
        return float(env.unwrapped.mu)
    finally:
        env.close()


def hidden(task: str) -> tuple[str, ...]:
    """What ``task`` hides from the expert (:func:`agents.expert.hidden_from`)."""
    env = gym.make(task)
    try:
        return hidden_from(env)
    finally:
        env.close()


def expert_actor(venv, setting: dict):
    """``act(observations)`` of one :class:`OptimalForceExpert` per sub-env with
    ``setting`` (its keyword arguments; ``design_friction`` None: the env's)."""
    experts = [OptimalForceExpert(venv.unwrapped.sub_env(i), **setting) for i in range(venv.num_envs)]

    class Experts:  # the experts side by side, as one policy
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            start = np.zeros(len(obs), bool) if episode_start is None else np.asarray(episode_start)
            rows = [e.predict(o, episode_start=s[None])[0] for e, o, s in zip(experts, obs, start)]
            return np.stack(rows), state

    return vector_actor(Experts())


def episode_stats(per_episode: dict, reps: int = REPS, seed: int = 0) -> dict:
    """The point of a ``per_episode`` record (module docstring)."""
    n = len(per_episode["success"])
    means = pooled_means(per_episode)
    boot = lambda key: bootstrap_ci(lambda idx: pooled_means(per_episode, idx)[key], n, reps, seed)  # noqa: E731
    return {
        "episodes": n,
        "success": float(means["success_rate"]),
        "success_ci": list(wilson(int(np.sum(per_episode["success"])), n)),
        "force_norm": float(means["mean_force_norm"]),
        "force_norm_ci": list(boot("mean_force_norm")),
        "objective_ratio": float(means["mean_objective_ratio"]),
        "objective_ratio_ci": list(boot("mean_objective_ratio")),
        "return": float(np.mean(per_episode["return"])),
    }


def evaluate_setting(task, setting, episodes, seed, condition=None, reps=REPS) -> dict:
    """One expert setting on ``episodes`` episodes from ``seed``: its point
    (with its ``per_episode`` record)."""
    venv = evaluation_venv(task, episodes, condition)
    try:
        m = evaluate_vector(expert_actor(venv, setting), venv, seed, per_episode=True)
    finally:
        venv.close()
    point = episode_stats(m["per_episode"], reps, seed)
    return {**_setting_entry(setting), **point, "per_episode": m["per_episode"]}


def _setting_entry(setting: dict) -> dict:
    """The setting's arguments as the summary names them (the defaults filled in)."""
    return {"design_friction": setting.get("design_friction"), **DEFAULT_KNOBS, **setting}


def knob_settings(task: str, design_friction: float, oracle: bool = False) -> list[dict]:
    """The other knobs at ``design_friction`` (module docstring), one changed
    at a time (the oracle's: the PD gains)."""
    kwargs = ENV_KWARGS[task]
    out = [{"natural_frequency": w} for w in (10.0, 22.0)] + [{"damping_ratio": z} for z in (0.7, 1.4)]
    if oracle:  # told the wrench or observing it exactly: no estimator
        return [{"design_friction": design_friction, **k} for k in out]
    if not kwargs.get("observe_wrench", True):
        out += [{"estimator_smoothing": a} for a in (0.3, 0.6)]
    elif kwargs.get("sensor_delay", 0) or kwargs.get("obs_noise", 0):
        out += [{"estimate_wrench": True}, {"estimate_wrench": True, "estimator_smoothing": 0.3}]
    return [{"design_friction": design_friction, **k} for k in out]


def _knee(points: list[dict]) -> int:
    """Index of the least-force point whose success is within KNEE_TOL of the best."""
    best = max(p["success"] for p in points)
    near = [i for i, p in enumerate(points) if p["success"] >= best - KNEE_TOL]
    return min(near, key=lambda i: points[i]["force_norm"])


def _edge(points: list[dict]) -> int:
    """Index of the highest design friction whose success is within KNEE_TOL of
    the best (beyond it the success falls: the frontier's cliff)."""
    best = max(p["success"] for p in points)
    return max(i for i, p in enumerate(points) if p["success"] >= best - KNEE_TOL)


def sweep(
    task: str,
    episodes: int = 200,
    seed: int = 0,
    factors=FACTORS,
    refine: int = REFINE,
    knobs: bool = True,
    reps: int = REPS,
    log=print,
    oracle: bool = False,
    oracle_lag: int = 0,
) -> dict:
    """The frontier of ``task`` (module docstring): ``{"nominal_friction",
    "default", "points"}``, the points sorted by design friction (the knob
    settings after them), ``default`` the expert as the env configures it;
    ``oracle``: the oracle's (with ``"told"``; ``ValueError`` where the task
    hides nothing), told the wrench ``oracle_lag`` steps old."""
    mu = nominal_friction(task)
    told = hidden(task) if oracle else ()
    if oracle and not told:
        raise ValueError(f"{task} hides nothing from the expert: there is no oracle to sweep")
    if oracle_lag and "wrench" not in told:
        what = ", ".join(told) or "nothing"
        raise ValueError(f"oracle_lag needs an oracle told the wrench; {task}'s is told {what}")
    told_setting = {"oracle": True, **({"oracle_lag": oracle_lag} if oracle_lag else {})}

    def run(setting):
        setting = {**setting, **told_setting} if oracle else setting
        point = evaluate_setting(task, setting, episodes, seed, reps=reps)
        log(
            f"  {task} {setting}: success {point['success']:.3f}, force {point['force_norm']:.3f} N, "
            f"ratio {point['objective_ratio']:.3f}"
        )
        return point

    frictions = sorted({round(f * mu, 6) for f in factors})
    points = [run({"design_friction": d}) for d in frictions]
    if refine and len(points) > 1:
        k, edge = _knee(points), _edge(points)
        extra = set()
        for i, j in {(k - 1, k), (k, k + 1), (edge, edge + 1)}:
            if 0 <= i and j < len(points):
                extra |= set(np.geomspace(frictions[i], frictions[j], refine + 2)[1:-1].round(6).tolist())
        points += [run({"design_friction": d}) for d in sorted(extra)]
        points.sort(key=lambda p: p["design_friction"])
    if knobs:
        knee = points[_knee(points)]
        tried = [run(s) for s in knob_settings(task, knee["design_friction"], oracle)]
        points += tried
        best = max(tried, key=lambda p: (p["success"], -p["force_norm"]))
        if (best["success"], -best["force_norm"]) > (knee["success"], -knee["force_norm"]):
            # a knob that beats the knee: the design friction swept again with it
            more = {k: v for k, v in setting_of(best).items() if k != "design_friction"}
            points += [run({**more, "design_friction": d}) for d in frictions if d != best["design_friction"]]
    default = run({})
    default["design_friction"] = _env_design_friction(task)
    result = {"nominal_friction": mu, "default": default, "points": mark_pareto(points)}
    return {**result, "told": list(told)} if oracle else result


def _env_design_friction(task: str) -> float:
    env = gym.make(task)
    try:
        return float(env.unwrapped.design_mu * env.unwrapped.safety)
    finally:
        env.close()


def mark_pareto(points: list[dict]) -> list[dict]:
    """``points`` with ``pareto``: no other point has success >= and force <= it, one strictly."""
    for p in points:
        p["pareto"] = not any(
            q["success"] >= p["success"]
            and q["force_norm"] <= p["force_norm"]
            and (q["success"] > p["success"] or q["force_norm"] < p["force_norm"])
            for q in points
        )
    return points


def setting_of(point: dict) -> dict:
    """The expert's keyword arguments of a point."""
    keys = ("design_friction", *DEFAULT_KNOBS, "estimate_wrench", "oracle", "oracle_lag")
    return {k: point[k] for k in keys if k in point}


def dominated_by(success_lo: float, force_norm: float, points: list[dict]) -> dict | None:
    """Of the expert points whose success interval reaches the lower end
    ``success_lo`` of the policy's (the intervals overlap: no significant
    difference in success) with mean force <= ``force_norm``, the one of the
    highest success (then the least force); None if there is none."""
    hits = [p for p in points if p["success_ci"][1] >= success_lo and p["force_norm"] <= force_norm]
    if not hits:
        return None
    best = max(hits, key=lambda p: (p["success"], -p["force_norm"]))
    return {**setting_of(best), "success": best["success"], "force_norm": best["force_norm"]}


def reference_setting(force_norm: float, points: list[dict]) -> dict:
    """The expert's best point on a policy's force budget: the highest success
    among points with mean force <= ``force_norm`` (ties: the least force);
    the least-force point when every point needs more."""
    within = [p for p in points if p["force_norm"] <= force_norm]
    if not within:
        return min(points, key=lambda p: p["force_norm"])
    return max(within, key=lambda p: (p["success"], -p["force_norm"]))


def beats(point: dict, setting: dict) -> bool:
    """Whether ``point`` beats the expert ``setting`` by the margin:
    ``s >= s_e + GAIN``, or ``s >= s_e - TIE`` and ``F <= FORCE_FACTOR F_e``
    (success rates ``s``, mean force norms ``F``)."""
    s, s_e, eps = point["success"], setting["success"], 1e-9
    less = point["force_norm"] <= FORCE_FACTOR * setting["force_norm"] + eps
    return s >= s_e + GAIN - eps or (s >= s_e - TIE - eps and less)


def winnable(oracle_points: list[dict], expert_points: list[dict], told=()) -> dict:
    """Whether a policy that knows what the oracle is told (``told``) could
    beat every one of ``expert_points`` by the margin (:func:`beats`), with
    the oracle's points as the evidence. The bound: the least-force oracle
    point whose success is within :data:`TIE` of the expert's best (the
    highest success, then the least force), ``force_ratio`` its force over
    the best's. ``verdict`` "winnable" names the least-force oracle point
    that beats every setting (``oracle``); "not winnable" the bound, with
    the setting it does not beat of the least force (``not_beaten``)."""
    if not oracle_points or not expert_points:
        raise ValueError("winnable needs oracle points and expert points, got an empty list")
    brief = lambda p: {**setting_of(p), "success": p["success"], "force_norm": p["force_norm"]}  # noqa: E731
    best = max(expert_points, key=lambda p: (p["success"], -p["force_norm"]))
    holding = [p for p in oracle_points if p["success"] >= best["success"] - TIE - 1e-9]
    bound = min(holding or oracle_points, key=lambda p: p["force_norm"] if holding else -p["success"])
    winners = [p for p in oracle_points if all(beats(p, e) for e in expert_points)]
    gain = max(p["success"] for p in oracle_points) - best["success"]
    what = " and ".join(told) or "what it is told"
    head = (
        f"told the {what}, the oracle holds {bound['success']:.3f} with {bound['force_norm']:.3f} N, "
        f"{bound['force_norm'] / best['force_norm']:.3f}x the expert's best {best['force_norm']:.3f} N "
        f"(success {best['success']:.3f}), and its highest success is {gain:+.3f} on the best's"
    )
    out = {"expert_best": brief(best), "force_ratio": bound["force_norm"] / best["force_norm"]}
    if winners:
        w = min(winners, key=lambda p: p["force_norm"])
        evidence = (
            f"{head}; with {w['success']:.3f} at {w['force_norm']:.3f} N it beats every expert setting by "
            f"the margin: a policy that infers the {what} as well can win"
        )
        return {"oracle": brief(w), **out, "verdict": "winnable", "evidence": evidence, "not_beaten": None}
    missed = min((e for e in expert_points if not beats(bound, e)), key=lambda e: e["force_norm"])
    evidence = (
        f"{head}; no oracle setting beats every expert setting by the margin (the bound does not beat "
        f"{missed['success']:.3f} with {missed['force_norm']:.3f} N): no policy that only infers the "
        f"{what} meets the margin by statics; what is left is the dynamics"
    )
    return {"oracle": brief(bound), **out, "verdict": "not winnable", "evidence": evidence,
            "not_beaten": brief(missed)}  # fmt: skip


def beyond_training(task: str) -> dict:
    """``{name: condition}`` (:func:`evaluation_venv`'s) outside ``task``'s
    training ranges: friction 0.75x below and 1.25x above the range, an object
    0.6x lighter and 1.6x heavier than its range (the expert's gains keep
    the nominal mass), the largest disturbance force 1.5x the range's top,
    the sensor delay 0 and +3 steps, and obs noise +0.05 (with a wrist
    sensor). Friction and mass are fixed per condition (a range of one value)."""
    kw = ENV_KWARGS[task]
    env = gym.make(task)
    u = env.unwrapped
    mu_lo, mu_hi = kw.get("mu_range") or (u.mu, u.mu)
    m_lo, m_hi = kw.get("mass_range") or (u.object_inertia()[0],) * 2
    top = (kw.get("magnitude_range") or (u.disturbance.hi, u.disturbance.hi))[1]
    delay, noise, design = u.sensor_delay, u.obs_noise, u.design_mu
    env.close()
    pin = {"design_mu": design}  # the design stays the training one
    out = {
        "nominal": {},
        f"friction {0.75 * mu_lo:.3g}": {"env_kwargs": {**pin, "mu_range": [round(0.75 * mu_lo, 6)] * 2}},
        f"friction {1.25 * mu_hi:.3g}": {"env_kwargs": {**pin, "mu_range": [round(1.25 * mu_hi, 6)] * 2}},
        f"mass {0.6 * m_lo:.3g} kg": {"env_kwargs": {"mass_range": [round(0.6 * m_lo, 6)] * 2}},
        f"mass {1.6 * m_hi:.3g} kg": {"env_kwargs": {"mass_range": [round(1.6 * m_hi, 6)] * 2}},
        f"disturbance {1.5 * top:.3g} N": {"largest_disturbance": [1.5 * top] * 2},
        f"delay {delay + 3} steps": {"env_kwargs": {"sensor_delay": delay + 3}},
    }
    if delay:
        out["delay 0 steps"] = {"env_kwargs": {"sensor_delay": 0}}
    if kw.get("observe_wrench", True):
        out[f"noise {noise + 0.05:.3g}"] = {"env_kwargs": {"obs_noise": noise + 0.05}}
    else:
        del out[f"delay {delay + 3} steps"]  # no wrist sensor: nothing to delay
    return out


def evaluate_policy(task, policy, episodes, seed, condition=None) -> dict:
    """A loaded policy (SB3's ``predict``) on the episodes of a condition:
    :func:`evaluate_vector`'s metrics with ``per_episode``."""
    venv = evaluation_venv(task, episodes, condition)
    try:
        return evaluate_vector(vector_actor(policy), venv, seed, per_episode=True)
    finally:
        venv.close()


def main(argv=None) -> int:
    from .cli import Parser, check_env_id

    p = Parser(prog="python -m agents.frontier", description=__doc__.split("\n")[0])
    p.add_argument("--task", default="graspgym/ThreeFinger-v0")
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--seed", type=int, default=10_000, help="first episode seed")
    p.add_argument("--json", default=None, help="write the sweep as JSON")
    p.add_argument("--oracle", action="store_true", help="the oracle's frontier (told what is hidden)")
    p.add_argument(
        "--oracle-lag", type=int, default=0, help="with --oracle: the wrench told this many steps old"
    )
    args = p.parse_args(argv)
    try:
        check_env_id(args.task)
        if args.episodes < 1 or args.seed < 0:
            raise ValueError(f"--episodes must be >= 1 and --seed >= 0, got {args.episodes}, {args.seed}")
        if args.oracle and not hidden(args.task):
            raise ValueError(f"--oracle: {args.task} hides nothing from the expert (no oracle to sweep)")
        if args.oracle_lag and (args.oracle_lag < 0 or not args.oracle or "wrench" not in hidden(args.task)):
            raise ValueError(
                f"--oracle-lag must be >= 0 and needs --oracle on a task that hides the wrench, got "
                f"{args.oracle_lag} on {args.task}{'' if args.oracle else ' without --oracle'}"
            )
    except ValueError as exc:
        print(f"{p.prog}: error: {exc}", file=sys.stderr)
        return 2
    result = sweep(args.task, args.episodes, args.seed, oracle=args.oracle, oracle_lag=args.oracle_lag)
    for q in result["points"]:
        print(
            f"{setting_of(q)}: success {q['success']:.3f} {q['success_ci']}, force {q['force_norm']:.3f}"
            f" N, ratio {q['objective_ratio']:.3f}{' (pareto)' if q['pareto'] else ''}"
        )
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Train the shipped ``graspgym/RandomGrasp-v0`` policy: DAgger from the expert on unlimited levels.

    python experiments/train_random_grasp.py            # writes experiments/policies/random_grasp.*
    python experiments/train_random_grasp.py --quick    # a smoke run (under a minute), into the work folder

The learner is an MLP (``hidden`` layers, ReLU) on normalized observations
(the safe format's normalization, statistics of the first data set),
regressing the expert's action in units of its spread (:class:`agents.imitation.MLP`)
and acting ``clip(y, -1, 1)``. Training (:mod:`agents.imitation`) runs on a
64-env ``RandomGrasp-v0`` (``num_levels = 0``: a new level every episode,
drawn from ``[0, 2^31 - 1)``), every sub-env labelled by its own
:class:`agents.expert.OptimalForceExpert`, Gaussian noise ``noise`` (action
units) on every executed action:

1. ``expert_states`` states of expert rollouts, a first fit;
2. DAgger rounds ``k = 1 .. rounds`` of ``round_states`` states each: each
   sub-env step driven by the learner with probability ``1 - 0.5^k`` (else
   by the expert), every state labelled by the expert; the data aggregated
   and refitted (``epochs`` per fit, ``final_epochs`` for the last, cosine
   learning-rate decay, warm-started from the previous fit).

After every fit the learner plays ``val_levels`` validation levels (from
level 2,000,000; one episode each), so the rounds can be compared without
touching the test levels. The final policy is measured once on the 200
held-out test levels of ``experiments/generalization.py`` (from level
1,000,000, one episode each, :func:`generalization.held_out`), with the
expert on the same levels; both go into the sidecar. Every round's data and
model are saved in ``work`` (resumable: a finished round is read back, not
rerun), and the same seed gives the same policy.
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np

import graspgym  # noqa: F401 - registers the ids

sys.path.insert(0, str(Path(__file__).resolve().parent))
from generalization import ENV_ID, HELD_OUT, held_out  # noqa: E402

ROOT = Path(__file__).resolve().parent
VALIDATION = 2_000_000  # first validation level (training levels are drawn from [0, 2^31 - 1))
KEYS = ("success_rate", "mean_objective_ratio", "mean_force_norm", "mean_mu_ratio", "episodes")


@dataclass
class Config:
    seed: int = 0
    num_envs: int = 64
    """sub-envs of the training vector env"""
    expert_states: int = 256_000
    """states of expert rollouts before the first fit"""
    rounds: int = 3
    """DAgger rounds after the first fit"""
    round_states: int = 256_000
    """states per DAgger round"""
    noise: float = 0.05
    """Gaussian noise on the executed actions (action units), to visit states off the expert's path"""
    hidden: tuple[int, ...] = (256, 256, 256)
    epochs: int = 10
    """passes over the aggregated data per fit"""
    final_epochs: int = 20
    """passes of the last fit"""
    batch_size: int = 2048
    learning_rate: float = 1e-3
    val_levels: int = 200
    """validation levels (from level 2,000,000) played after every fit"""
    test_levels: int = 200
    """held-out test levels (from level 1,000,000) of the final measurement"""
    out: str = str(ROOT / "policies" / "random_grasp")
    """the shipped policy's stem"""
    work: str = str(ROOT / "results" / "random_grasp")
    """rounds' data and models (resumable)"""
    table: str = str(ROOT / "results" / "random_grasp.md")
    """the held-out table the docs include"""
    quick: bool = False
    """a smoke run: small data, 20 validation and test levels, the policy into work"""


def play_levels(act, levels: list[int], seed: int = 0) -> dict:
    """One episode per level side by side (sub-env ``e``: level
    ``levels[e]``, seed ``seed + e``), ``act(observations) -> actions``:
    success rate, mean objective ratio and the levels dropped."""
    venv = gym.make_vec(ENV_ID, num_envs=len(levels))
    obs, _ = venv.reset(seed=seed, options={"level": list(levels)})
    alive = np.ones(len(levels), bool)
    held = np.ones(len(levels), bool)
    ratios = []
    while alive.any():
        obs, _, term, trunc, info = venv.step(act(obs))
        ratios.append(np.where(alive, info["objective_ratio"], np.nan))
        held &= ~(term & alive)
        alive &= ~(term | trunc)
    venv.close()
    return {
        "success_rate": float(held.mean()),
        "mean_objective_ratio": float(np.nanmean(ratios)),
        "dropped": [int(k) for k in np.asarray(levels)[~held]],
    }


def experts_of(venv) -> list:
    from agents.expert import OptimalForceExpert

    u = venv.unwrapped
    return [OptimalForceExpert(u.sub_env(i)) for i in range(venv.num_envs)]


def learner(net, norm):
    """``act(observations)`` of the MLP ``net`` on ``norm``-alized observations."""
    return lambda obs: net.act(norm(obs))


def train(cfg: Config) -> dict:
    import torch as th

    from agents.imitation import MLP, ObsNorm, collect_vector, fit_mlp

    th.set_num_threads(1)
    work = Path(cfg.work)
    work.mkdir(parents=True, exist_ok=True)
    recipe = {k: v for k, v in asdict(cfg).items() if k not in ("out", "work", "table", "test_levels")}
    recipe = json.loads(json.dumps(recipe))  # tuples as lists, as the file holds them
    stamp = work / "config.json"
    if stamp.is_file() and json.loads(stamp.read_text()) != recipe:
        raise ValueError(
            f"work folder {work} holds rounds of another config ({stamp}): choose another --work"
        )
    stamp.write_text(json.dumps(recipe, indent=2))
    venv = gym.make_vec(ENV_ID, num_envs=cfg.num_envs)
    experts = experts_of(venv)
    n_obs, n_act = venv.single_observation_space.shape[0], venv.single_action_space.shape[0]
    val = list(range(VALIDATION, VALIDATION + cfg.val_levels))
    net, norm, history = None, None, []
    obs_all, act_all = [], []
    for k in range(cfg.rounds + 1):
        t0 = time.perf_counter()
        data, model = work / f"round{k}.npz", work / f"round{k}.pt"
        if data.is_file():
            d = np.load(data)
            o, a, collect_s = d["obs"], d["act"], float(d["seconds"])
        else:
            beta = 1.0 if k == 0 else 0.5**k
            act = None if net is None else learner(net, norm)
            states = cfg.expert_states if k == 0 else cfg.round_states
            o, a = collect_vector(venv, experts, states, act, beta, cfg.noise, seed=cfg.seed + 100_000 * k)
            collect_s = time.perf_counter() - t0
            np.savez(data, obs=o, act=a, seconds=collect_s)
        obs_all.append(o)
        act_all.append(a)
        if norm is None:
            norm = ObsNorm(o)
            th.manual_seed(cfg.seed)
            net = MLP(n_obs, n_act, cfg.hidden)
        if model.is_file():
            state = th.load(model, weights_only=True)
            net.load_state_dict(state["net"])
            record = state["record"]
        else:
            t1 = time.perf_counter()
            x, y = norm(np.concatenate(obs_all)), np.concatenate(act_all)
            epochs = cfg.final_epochs if k == cfg.rounds else cfg.epochs
            loss = fit_mlp(net, x, y, epochs, cfg.batch_size, cfg.learning_rate, seed=cfg.seed + k)
            v = play_levels(learner(net, norm), val)
            fit_s = time.perf_counter() - t1
            record = {"round": k, "states": len(x), "loss": loss, "val": v, "seconds": collect_s + fit_s}
            th.save({"net": net.state_dict(), "record": record}, model)
        history.append(record)
        v = record["val"]
        print(
            f"round {k}: {record['states']} states, loss {record['loss']:.2e}, validation success"
            f" {v['success_rate']:.3f} ratio {v['mean_objective_ratio']:.3f} dropped {v['dropped'][:8]}",
            flush=True,
        )
    venv.close()
    wall = sum(r["seconds"] for r in history)
    return {"net": net, "norm": norm, "history": history, "train_wall_time_s": wall}


def shown(path: str) -> str:
    """``path`` relative to the repository when inside it (the sidecar ships)."""
    p = Path(path).resolve()
    return p.relative_to(ROOT.parent).as_posix() if p.is_relative_to(ROOT.parent) else str(p)


def markdown(meta: dict) -> str:
    """The held-out figures of the policy and the expert, and how the policy was trained."""
    h, cfg = meta["held_out"], meta["config"]
    lines = [
        "| controller | success | objective ratio | force norm [N] | mean mu/mu_s |",
        "|---|---|---|---|---|",
    ]
    for name, r in (("shipped policy (`random_grasp`)", h["policy"]), ("expert", h["expert"])):
        lines.append(
            f"| {name} | {r['success_rate']:.3f} | {r['mean_objective_ratio']:.3f}"
            f" | {r['mean_force_norm']:.2f} | {r['mean_mu_ratio']:.3f} |"
        )
    last = meta["rounds"][-1]
    return (
        f"Held-out levels: {h['levels']} (from level {h['first_level']:,}), one episode each. The"
        f" policy: an MLP {'x'.join(map(str, cfg['hidden']))} (ReLU) cloned from the expert by DAgger"
        f" ({cfg['rounds']} rounds, {last['states']:,} labelled states of unlimited training levels),"
        f" {meta['train_wall_time_s'] / 60:.0f} min of training on one CPU thread.\n\n"
        + "\n".join(lines)
        + "\n"
    )


def check(cfg: Config) -> None:
    """``ValueError`` naming the first argument out of its range."""
    from graspgym import checks

    for name, least in (("seed", 0), ("rounds", 0), ("epochs", 1), ("final_epochs", 1), ("batch_size", 1)):
        checks.whole(name, getattr(cfg, name), least)
    for name in ("num_envs", "expert_states", "round_states", "val_levels", "test_levels"):
        checks.whole(name, getattr(cfg, name), 1)
    checks.finite("noise", cfg.noise, minimum=0.0)
    checks.finite("learning_rate", cfg.learning_rate, positive=True)
    if not cfg.hidden or any(int(h) != h or h < 1 for h in cfg.hidden):
        raise ValueError(f"hidden must be one or more layer sizes >= 1, got {cfg.hidden!r}")


def main(cfg: Config) -> int:
    from agents.expert import OptimalForceExpert
    from agents.safe_policy import read_policy, write_policy

    try:
        check(cfg)
    except ValueError as exc:
        print(f"train_random_grasp: error: {exc}", file=sys.stderr)
        return 2
    if cfg.quick:
        cfg.expert_states, cfg.rounds, cfg.round_states = 20_000, 1, 10_000
        cfg.epochs, cfg.final_epochs, cfg.val_levels, cfg.test_levels = 3, 3, 20, 20
        cfg.work = str(Path(cfg.work) / "quick")
        cfg.out = str(Path(cfg.work) / "random_grasp")
        cfg.table = str(Path(cfg.work) / "random_grasp.md")
    try:
        result = train(cfg)
    except ValueError as exc:
        print(f"train_random_grasp: error: {exc}", file=sys.stderr)
        return 2
    net, norm = result["net"], result["norm"]
    space = gym.make(ENV_ID).action_space
    meta = {
        "env_id": ENV_ID,
        "env_kwargs": {},
        "method": "dagger",
        "command": " ".join(["python", "experiments/train_random_grasp.py", *sys.argv[1:]]),
        "config": {**asdict(cfg), **{k: shown(getattr(cfg, k)) for k in ("out", "work", "table")}},
        "rounds": result["history"],
        "train_wall_time_s": result["train_wall_time_s"],
    }
    write_policy(
        cfg.out,
        net.layers(),
        algo="dagger",
        activation=net.activation,
        squash=False,
        action_low=space.low,
        action_high=space.high,
        obs_shape=(net.net[0].in_features,),
        env_id=ENV_ID,
        env_kwargs={},
        obs_norm=norm.spec(),
        meta=meta,
    )
    test = held_out(lambda env: read_policy(cfg.out), cfg.test_levels)
    expert = held_out(OptimalForceExpert, cfg.test_levels)
    meta["held_out"] = {
        "first_level": HELD_OUT,
        "levels": cfg.test_levels,
        "policy": {k: test[k] for k in KEYS},
        "expert": {k: expert[k] for k in KEYS},
    }
    from agents.safe_policy import write_sidecar

    write_sidecar(cfg.out, meta)
    Path(cfg.table).write_text(markdown(meta))
    print(markdown(meta))
    return 0


if __name__ == "__main__":
    import tyro

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    sys.exit(main(tyro.cli(Config)))

"""Tune hyperparameters with Optuna: ``python -m agents.tune``.

    python -m agents.tune --env graspgym/ThreeFinger-v0 --trials 50 --timesteps 30000 \
        --storage sqlite:///runs/tune/ppo.db --study-name ppo_threefinger --out runs/tune/ppo.yml

Each trial is RL Zoo's: its sampler for ``--algo`` (TPE, seeded by ``--seed``)
draws the hyperparameters over the ``--env`` entry of the RL Zoo file
(``experiments/configs/rlzoo.yml`` for PPO), trains ``--timesteps`` steps and
reports the mean evaluation return ``--evaluations`` times; the median pruner
stops trials below the median of earlier ones at the same step (after
``--startup-trials`` trials and the first third of the evaluations). The
study lives in ``--storage`` (SQLite), so the same command resumes it: it
runs trials until the study holds ``--trials`` finished or pruned ones. The
best trial is written to ``--out`` as an entry keyed by the env id, ready to
paste into ``rlzoo.yml``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import yaml

from .cli import Parser, check_counts, check_env_id, fail, require
from .policies import ALGOS
from .train import ZOO_ALGOS, zoo_conf_file
from .zoo_config import zoo_overrides

__all__ = ["tune", "best_entry", "main"]


def _yaml_value(value):
    """A hyperparameter as rlzoo.yml spells it (torch classes as ``nn.<Name>``)."""
    if isinstance(value, type):
        return f"nn.{value.__name__}"
    if hasattr(value, "item"):  # numpy scalars
        return value.item()
    return value


def best_entry(algo: str, base: dict, params: dict) -> dict:
    """The rlzoo.yml entry of Optuna trial ``params`` over the entry ``base``."""
    from rl_zoo3.hyperparams_opt import HYPERPARAMS_CONVERTER

    entry = {**base, **HYPERPARAMS_CONVERTER[ZOO_ALGOS.get(algo, algo)](params)}
    if isinstance(entry.get("policy_kwargs"), dict):  # RL Zoo evaluates this string, with torch.nn as nn
        entry["policy_kwargs"] = _python(entry["policy_kwargs"])
    return {k: _yaml_value(v) for k, v in sorted(entry.items())}


def _python(value) -> str:
    """Python source for ``value``: ``dict(k=...)``, ``nn.<Name>``, literals."""
    if isinstance(value, dict):
        return "dict(" + ", ".join(f"{k}={_python(v)}" for k, v in value.items()) + ")"
    value = _yaml_value(value)
    return value if isinstance(value, str) and value.startswith("nn.") else repr(value)


def tune(
    env_id: str,
    trials: int,
    timesteps: int,
    storage: str,
    study_name: str,
    out: str,
    *,
    algo: str = "ppo",
    evaluations: int = 4,
    eval_episodes: int = 5,
    startup_trials: int = 5,
    seed: int = 0,
    conf_file: str | None = None,
    hyperparams: dict | None = None,
    log_dir: str = "runs/tune",
    trust_config: bool = False,
) -> dict:
    """Run the study to ``trials`` trials; write and return the best entry (``{env_id: entry}``).
    The RL Zoo file runs no code unless ``trust_config`` (:mod:`agents.zoo_config`)."""
    import argparse

    import optuna
    import torch as th
    from optuna.trial import TrialState
    from rl_zoo3.exp_manager import ExperimentManager
    from sqlalchemy.exc import SQLAlchemyError

    check_counts(
        trials=(trials, 1),
        timesteps=(timesteps, 1),
        evaluations=(evaluations, 1),
        eval_episodes=(eval_episodes, 1),
        startup_trials=(startup_trials, 0),
        seed=(seed, 0),
    )
    check_env_id(env_id)
    th.set_num_threads(1)
    if storage.startswith("sqlite:///"):
        Path(storage.removeprefix("sqlite:///")).parent.mkdir(parents=True, exist_ok=True)

    class Experiment(ExperimentManager):
        def read_hyperparameters(self):
            params, self.saved = super().read_hyperparameters()
            return params, self.saved

    config = zoo_conf_file(algo, conf_file, trust_config=trust_config)

    exp = Experiment(
        argparse.Namespace(env=env_id, algo=ZOO_ALGOS.get(algo, algo)),
        ZOO_ALGOS.get(algo, algo),
        env_id,
        log_dir,
        n_timesteps=timesteps,
        n_eval_episodes=eval_episodes,
        hyperparams={**zoo_overrides(config, env_id, trust_config), **(hyperparams or {})},
        optimize_hyperparameters=True,
        storage=storage,
        study_name=study_name,
        n_trials=trials,
        pruner="median",
        n_startup_trials=startup_trials,
        n_evaluations=evaluations,
        seed=seed,
        verbose=0,
        device="cpu",
        config=config,
    )
    exp.setup_experiment()  # reads the entry, makes no model in this mode
    if timesteps // evaluations < exp.n_envs:  # RL Zoo would evaluate after every env step
        raise ValueError(
            f"timesteps must be >= evaluations x n_envs = {evaluations * exp.n_envs} "
            f"(one evaluation every timesteps / evaluations steps), got {timesteps}"
        )
    # RL Zoo's objective, sampler and pruner; its own report (a pandas table) is left out
    try:
        study = optuna.create_study(
            sampler=exp._create_sampler("tpe"),
            pruner=exp._create_pruner("median"),
            storage=storage,
            study_name=study_name,
            load_if_exists=True,
            direction="maximize",
        )
    except (ImportError, ValueError, SQLAlchemyError) as exc:  # unknown scheme, malformed URL
        raise ValueError(
            f"bad storage {storage!r}, expected e.g. sqlite:///runs/tune/ppo.db ({exc})"
        ) from None
    counted = (TrialState.COMPLETE, TrialState.PRUNED)
    remaining = trials - len(study.get_trials(states=counted))
    if remaining > 0:
        study.optimize(exp.objective, n_trials=remaining, gc_after_trial=True)
    complete = study.get_trials(states=(TrialState.COMPLETE,))
    if not complete:
        raise ValueError(
            f"study {study_name!r} has no finished trial (all {len(study.trials)} pruned or failed)"
        )
    best = study.best_trial
    entry = {env_id: best_entry(algo, dict(exp.saved), best.params)}
    header = (
        f"# {algo} on {env_id}: best of {len(study.trials)} trials of study {study_name!r} in {storage}\n"
        f"# (trial {best.number}, mean evaluation return {best.value:.3f} after {timesteps} steps)\n"
    )
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    Path(out).write_text(header + yaml.safe_dump(entry, sort_keys=False))
    return entry


def main(argv=None) -> int:
    p = Parser(prog="python -m agents.tune", description=__doc__.split("\n")[0])
    p.add_argument("--env", required=True, help="Gymnasium id with an entry in the RL Zoo file")
    p.add_argument("--algo", choices=ALGOS, default="ppo")
    p.add_argument("--trials", type=int, required=True, help="trials the study holds when done")
    p.add_argument("--timesteps", type=int, required=True, help="training steps per trial")
    p.add_argument("--evaluations", type=int, default=4, help="evaluations (pruning points) per trial")
    p.add_argument("--eval-episodes", type=int, default=5)
    p.add_argument("--startup-trials", type=int, default=5, help="trials before TPE and pruning start")
    p.add_argument("--storage", default=None, help="Optuna storage (default: sqlite:///runs/tune/<study>.db)")
    p.add_argument("--study-name", default=None, help="default: <algo>_<env name>")
    p.add_argument("--out", default=None, help="best entry as YAML (default: runs/tune/<study>.yml)")
    p.add_argument("--conf-file", default=None, help="RL Zoo hyperparameters (default: configs/rlzoo*.yml)")
    p.add_argument(
        "--trust-config",
        action="store_true",
        help="let RL Zoo run the code a --conf-file may hold (.py configs, evaluated strings, wrappers)",
    )
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    try:
        require("tuning", "zoo", "rl_zoo3", "optuna")
    except ValueError as exc:
        fail(p.prog, exc)
    study = args.study_name or f"{args.algo}_{args.env.replace('/', '-')}"
    storage = args.storage or f"sqlite:///runs/tune/{study}.db"
    out = args.out or f"runs/tune/{study}.yml"
    try:
        check_env_id(args.env)
        conf = zoo_conf_file(args.algo, args.conf_file, trust_config=args.trust_config)
        zoo_overrides(conf, args.env, args.trust_config)
        entry = tune(
            args.env,
            args.trials,
            args.timesteps,
            storage,
            study,
            out,
            algo=args.algo,
            evaluations=args.evaluations,
            eval_episodes=args.eval_episodes,
            startup_trials=args.startup_trials,
            seed=args.seed,
            conf_file=args.conf_file,
            trust_config=args.trust_config,
        )
    except ValueError as exc:
        fail(p.prog, exc)
    print(f"wrote {out}: the best entry for {args.env} of study {study!r} in {storage}")
    print(yaml.safe_dump(entry, sort_keys=False), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Train a policy: ``python -m agents.train``.

    python -m agents.train --algo ppo --warm-start none --seed 0 --out runs/ppo_norm
    python -m agents.train --algo ppo --objective norm --timesteps 20000 --seed 0 \
        --out experiments/policies/norm

Two backends (``--backend``, default ``auto``): PPO from scratch (``--algo
ppo --warm-start none``) trains on the fast backend, :mod:`agents.fast_ppo`
(PPO on the native vector env, ``--workers`` processes stepping it; it stops
once 300 evaluation episodes reach success >= 0.995 and objective ratio <= 1.08,
a margin above the target of 0.99 and 1.10 on unseen episodes, or at its
budget, 250k env steps unless ``--timesteps``), and so do recurrent PPO
from scratch (``--algo recurrent_ppo --warm-start none``,
:mod:`agents.fast_recurrent`, in one process) and SAC and TD3 from scratch
(:mod:`agents.fast_sac`, budget 300k); with ``--backend fast``, PPO
warm-started by DAgger too (the fast PPO's ``warm_start``: a vector-env clone
of the expert, no SB3 zip); everything else, and
``--backend sb3``, on stable-baselines3 through RL Zoo, below. Both write the
best evaluated policy in the safe format at ``--out``'s stem ``P``
(:mod:`agents.safe_policy`) with the sidecar ``P.json`` (the learning curve,
``train_wall_time_s``, ``rl_env_steps_per_s``), and checkpoint every
``--checkpoint-freq`` env steps (default 100000; 0: never) in
``P.checkpoint/``: rerunning the same command resumes there and ends at the
same total step count (``resumed_from`` in the sidecar; the envs start new
episodes; the wall time is the killed run's up to its checkpoint plus the
rerun's; a checkpoint of other arguments is refused).

RL Zoo (``rl_zoo3``'s ``ExperimentManager``) does what it already does: it
reads the ``--env`` entry of ``experiments/configs/rlzoo.yml`` (SAC:
``rlzoo_sac.yml``, TD3: ``rlzoo_td3.yml``; ``--conf-file`` picks another)
with its own loader, builds the vectorized (with ``normalize``, normalized)
envs and the model, and logs under ``--log-dir/<algo>/<env>_<run>/`` (Monitor
files, ``config.yml``, ``args.yml``, the last model; TensorBoard under
``--log-dir/tb``). ``--objective`` is layered on the entry's ``env_kwargs``.
agents.train adds what RL Zoo does not have, configured per algorithm in
``experiments/configs/warmstart.yml`` (``--warm-config`` picks another):

1. warm start (``--warm-start``): ``dagger`` (the default: the shipped
   policies are fine-tuned clones, and a clone meets the targets within
   minutes) clones the optimal-force expert by behaviour cloning, then
   DAgger rounds (:mod:`agents.imitation`); ``bc`` stops after the cloning;
   ``none`` trains from scratch, and then the hyperparameters come from
   ``rlzoo_scratch.yml`` (SAC: ``rlzoo_sac_scratch.yml``), tuned for RL
   without a clone, unless ``--conf-file`` says otherwise;
2. the paper's evaluation (:func:`agents.evaluate.evaluate`) after the warm
   start, every ``eval.freq`` RL steps (``scratch_eval`` overrides ``eval``
   from scratch) and after ``--timesteps`` RL steps (0
   skips RL); the best model by (success rate, -objective ratio), the clone
   included, is written at ``--out``'s stem ``P`` in the safe format
   (:mod:`agents.safe_policy`: ``P.safetensors`` and the ``"policy"`` entry of
   ``P.json``), with SB3's ``P.zip`` beside it for SB3 and RL Zoo users;
3. a ``.json`` sidecar beside ``--out``: the algorithm, env id and arguments,
   hyperparameters, ``warm_start`` (the mode) and its config, evaluation
   (of the best model, and ``curve``: every evaluation against RL steps), training wall time and
   environment steps per second (and, for the zip, ``VecNormalize``
   statistics in ``P.vecnormalize.pkl`` when ``normalize`` is set).

Memory (:mod:`agents.memory`): ``--algo recurrent_ppo`` (the fast backend's
LSTM policy, or with ``--backend sb3`` sb3-contrib's RecurrentPPO, RL Zoo's
``ppo_lstm``, ``rlzoo_recurrent_ppo.yml``) and ``--frame-stack k`` (any
algorithm: the ``k`` newest observations, SB3's ``VecFrameStack`` under
``VecNormalize``; PPO's on the fast backend by default) train from scratch;
the sidecar's ``frame_stack`` and the safe policy carry them.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import gymnasium as gym
import yaml

import graspgym  # noqa: F401 - registers the environments
from graspgym.objectives import OBJECTIVES

from . import checkpoint
from .assets import config_file
from .best import BestKeeper
from .checkpoint import checkpoint_dir
from .cli import Parser, check_counts, check_env_id, command_line, fail, has, require
from .evaluate import ENV_ID, evaluate, evaluate_vector, vector_actor
from .expert import OptimalForceExpert
from .imitation import BCConfig, dagger
from .memory import check as check_memory
from .memory import stack_env
from .policies import ALGOS, raw_policy
from .safe_policy import from_sb3, policy_stem, write_sidecar
from .sb3_resume import checkpoint_callback, load_sb3, save_sb3
from .zoo_config import check_conf_suffix, zoo_overrides

__all__ = ["train", "main", "zoo_conf_file", "load_warm_start", "clone_expert", "WARM_STARTS"]

ZOO_FILES = {"ppo": "rlzoo.yml", "sac": "rlzoo_sac.yml", "td3": "rlzoo_td3.yml"}
ZOO_FILES["recurrent_ppo"] = "rlzoo_recurrent_ppo.yml"  # from scratch only (agents.memory)
ZOO_ALGOS = {"recurrent_ppo": "ppo_lstm"}  # RL Zoo's names where they differ
SCRATCH_FILES = {"ppo": "rlzoo_scratch.yml", "sac": "rlzoo_sac_scratch.yml"}
WARM_STARTS = ("none", "bc", "dagger")


def _check_algo(algo: str) -> str:
    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r}; choose from {', '.join(ALGOS)}")
    return algo


def zoo_conf_file(
    algo: str, path: str | None = None, warm_start: str = "dagger", trust_config: bool = False
) -> str:
    """The RL Zoo hyperparameter file for ``algo`` (or the file ``path``, YAML
    unless ``trust_config``: :mod:`agents.zoo_config`): from scratch
    (``warm_start="none"``) its scratch file where there is one."""
    names = SCRATCH_FILES if _check_warm_start(warm_start) == "none" and algo in SCRATCH_FILES else ZOO_FILES
    file = Path(path) if path else config_file(names[_check_algo(algo)])
    if not trust_config:
        check_conf_suffix(file)
    if not file.is_file():
        raise ValueError(f"no RL Zoo config file {file}")
    return str(file)


def _check_warm_start(mode: str) -> str:
    if mode not in WARM_STARTS:
        raise ValueError(f"unknown warm start {mode!r}; choose from {', '.join(WARM_STARTS)}")
    return mode


def load_warm_start(algo: str, path: str | None = None) -> dict:
    """The ``algo`` section (``bc``, ``eval``) of the warm-start config."""
    file = Path(path) if path else config_file("warmstart.yml")
    if not file.is_file():
        raise ValueError(f"no warm-start config file {file}")
    sections = yaml.safe_load(file.read_text()) or {}
    if _check_algo(algo) not in sections:
        raise ValueError(f"no {algo!r} section in {file}")
    return sections[algo]


def clone_expert(model, env, cfg: dict, seed: int, progress: bool = True, normalizer=None) -> list[float]:
    """Start ``model`` from the optimal-force expert by BC + DAgger (``cfg``'s
    :class:`~agents.imitation.BCConfig` fields); returns the action error
    after each fit."""
    return dagger(model, env, OptimalForceExpert(env), BCConfig(**cfg), seed, progress, normalizer)


def training_env(env_id: str, env_kwargs: dict | None, n_envs: int, seed: int | None, monitor_dir=None):
    """The training ``VecEnv`` (RL Zoo's ``create_envs`` calls it; its
    ``VecNormalize`` goes on top): ``n_envs`` sub-envs of the native vector
    env (:class:`graspgym.envs.vector_env.GraspVectorEnv`) through
    :class:`agents.vec_env.SB3VecEnv`, sub-env ``i`` seeded ``seed + i``,
    ``Monitor`` files in ``monitor_dir``."""
    from .vec_env import make_vec_env

    return make_vec_env(env_id, n_envs=n_envs, seed=seed, env_kwargs=env_kwargs, monitor_dir=monitor_dir)


def _experiment(
    algo, env_id, objective, timesteps, seed, conf_file, hyperparams, log_dir, progress, warm_start,
    trust_config,
):  # fmt: skip
    """RL Zoo's ExperimentManager with ``objective`` layered on the entry's env_kwargs,
    evaluating nothing from the file unless ``trust_config`` (:mod:`agents.zoo_config`)."""
    from rl_zoo3.exp_manager import ExperimentManager

    config = zoo_conf_file(algo, conf_file, warm_start, trust_config)
    hyperparams = {**zoo_overrides(config, env_id, trust_config), **(hyperparams or {})}

    class Experiment(ExperimentManager):
        def create_envs(self, n_envs, eval_env=False, no_log=False):
            if self.env_wrapper is not None or self.vec_env_wrapper is not None:
                return super().create_envs(n_envs, eval_env, no_log)
            kwargs = self.eval_env_kwargs if eval_env else self.env_kwargs
            log_dir = None if eval_env or no_log else self.save_path
            env = training_env(self.env_name.gym_id, kwargs, n_envs, self.seed, log_dir)
            env = stack_env(env, self.frame_stack or 1)  # under VecNormalize, as SAC and TD3 need (memory)
            return self._maybe_normalize(env, eval_env)

        def read_hyperparameters(self):
            params, saved = super().read_hyperparameters()
            env_kwargs = {**(params.get("env_kwargs") or {}), "objective": objective}
            params["env_kwargs"] = saved["env_kwargs"] = self.eval_env_kwargs = env_kwargs
            self.args.env_kwargs = env_kwargs  # args.yml: what rl_zoo3.enjoy reads back
            return params, saved

    zoo_algo = ZOO_ALGOS.get(algo, algo)
    args = argparse.Namespace(
        algo=zoo_algo, env=env_id, objective=objective, seed=seed, n_timesteps=timesteps, env_kwargs=None
    )
    return Experiment(
        args,
        zoo_algo,
        env_id,
        log_dir,
        tensorboard_log=str(Path(log_dir) / "tb") if has("tensorboard") else "",
        n_timesteps=timesteps or 0,
        eval_freq=-1,  # the paper's evaluation below replaces RL Zoo's mean-reward one
        hyperparams=hyperparams,
        seed=seed,
        log_interval=-1,  # SB3's default
        verbose=0,
        device="cpu",
        config=config,
        show_progress=progress and has("rich") and has("tqdm"),
    )


def _check_inputs(algo: str, objective: str, env_id: str, warm_start: str, checkpoint_freq: int) -> None:
    _check_algo(algo)
    if objective not in OBJECTIVES:
        raise ValueError(f"unknown objective {objective!r}; choose from {', '.join(OBJECTIVES)}")
    check_env_id(env_id)
    _check_warm_start(warm_start)
    check_counts(checkpoint_freq=(checkpoint_freq, 0))


def _evaluation(acting, eval_env, env_kwargs: dict, episodes: int, seed: int, vector: bool):
    """The paper's evaluation of ``acting``: ``episodes`` episodes from ``seed``,
    one by one on ``eval_env`` or side by side on a vector env (``vector``)."""
    if not vector:
        return lambda: evaluate(acting, eval_env, episodes, seed)
    venv = gym.make_vec(eval_env.spec.id, episodes, **env_kwargs)
    return lambda: evaluate_vector(vector_actor(acting), venv, seed)


def _saver(stem: Path, model, normalizer, frame_stack: int, identity: dict):
    """``save()``: the safe policy at ``stem``, and SB3's zip (and statistics) beside it."""

    def save() -> None:
        kw = {"env_id": identity["env_id"], "env_kwargs": identity["env_kwargs"], "frame_stack": frame_stack}
        from_sb3(stem, model, normalizer, **kw, meta=identity)
        model.save(stem.parent / (stem.name + ".zip"))
        if normalizer is not None:
            normalizer.save(str(stem.parent / (stem.name + ".vecnormalize.pkl")))

    return save


def _learn(model, steps: int, callbacks: list, fresh: bool) -> None:
    """RL Zoo's ``ExperimentManager.learn``, continuing the step count unless ``fresh``."""
    try:
        model.learn(steps, callback=callbacks, reset_num_timesteps=fresh)
    finally:
        callbacks[0].on_training_end()  # RL Zoo's progress bar, if any: closed


def train(
    algo: str,
    objective: str,
    timesteps: int | None,
    seed: int,
    out: str,
    *,
    env_id: str = ENV_ID,
    conf_file: str | None = None,
    hyperparams: dict | None = None,
    warm: dict | None = None,
    warm_start: str = "dagger",
    log_dir: str = "runs",
    progress: bool = True,
    target: tuple[float, float] | None = None,
    vector_eval: bool = False,
    checkpoint_freq: int = 100_000,
    frame_stack: int = 1,
    trust_config: bool = False,
) -> dict:
    """Warm-start and fine-tune ``algo`` on ``env_id`` with criterion ``objective``
    on stable-baselines3 through RL Zoo.

    ``hyperparams`` override the RL Zoo entry (as ``rl_zoo3.train -params``);
    ``warm`` replaces the algorithm's section of ``warmstart.yml``;
    ``warm_start`` is ``"none"``, ``"bc"`` or ``"dagger"`` (module docstring);
    ``timesteps`` None takes the entry's ``n_timesteps``; ``target``
    ``(success, ratio)`` stops the RL at the first evaluation that reaches
    it; ``vector_eval`` evaluates the episodes side by side
    (:func:`agents.evaluate.evaluate_vector`, the fast backend's way).
    Every ``checkpoint_freq`` RL steps (0: never) the run is checkpointed in
    ``P.checkpoint/`` (:mod:`agents.sb3_resume`); a rerun with a checkpoint
    there resumes after the warm start, from the checkpoint's step, to the
    same ``timesteps`` (``resumed_from`` in the sidecar). ``frame_stack``
    ``k`` > 1 trains on the ``k`` newest observations (:mod:`agents.memory`).
    The RL Zoo file runs no code unless ``trust_config`` (:mod:`agents.zoo_config`).
    Returns the sidecar's metadata."""
    import torch as th
    from stable_baselines3.common.utils import set_random_seed

    _check_inputs(algo, objective, env_id, warm_start, checkpoint_freq)
    check_memory(algo, warm_start, frame_stack, "sb3")
    stack = {"frame_stack": frame_stack} if frame_stack > 1 else {}  # RL Zoo's key (config.yml records it)
    hyperparams = {**(hyperparams or {}), **stack} if stack else hyperparams
    warm = load_warm_start(algo) if warm is None else warm
    ckpt = checkpoint_dir(out)
    run_args = dict(
        algo=algo, objective=objective, timesteps=timesteps, seed=seed, env_id=env_id, conf_file=conf_file,
        hyperparams=hyperparams, warm=warm, warm_start=warm_start, target=target, vector_eval=vector_eval,
    )  # fmt: skip
    saved = checkpoint.load(ckpt)
    if saved is not None:
        checkpoint.check_same_run(saved[1]["args"], run_args, ckpt)
    set_random_seed(seed)
    th.set_num_threads(1)
    exp = _experiment(
        algo, env_id, objective, timesteps, seed, conf_file, hyperparams, log_dir, progress, warm_start,
        trust_config,
    )  # fmt: skip
    model, saved_hyperparams = exp.setup_experiment()
    timesteps = exp.n_timesteps if timesteps is None else int(timesteps)
    env_kwargs = dict(exp.env_kwargs)
    normalizer = model.get_vec_normalize_env()
    frame_stack = int(exp.frame_stack or 1)  # the argument, or the RL Zoo entry's frame_stack
    check_memory(algo, warm_start, frame_stack, "sb3")
    acting = raw_policy(model, normalizer, frame_stack)

    eval_env = gym.make(env_id, **env_kwargs)
    eval_cfg = {**warm.get("eval", {}), **(warm.get("scratch_eval", {}) if warm_start == "none" else {})}
    eval_episodes, eval_seed = int(eval_cfg.get("episodes", 20)), int(eval_cfg.get("seed", 1000))
    t_start, offset = time.perf_counter(), 0.0 if saved is None else saved[1]["wall_time_s"]
    bc_env = gym.make(env_id, **env_kwargs)
    bc = {**warm.get("bc", {}), **({"dagger_iterations": 0} if warm_start == "bc" else {})}
    bc_cfg = BCConfig(**bc)
    if saved is not None:  # the warm start is in the checkpoint
        errors, bc_time = saved[1]["bc_action_mse"], saved[1]["bc_wall_time_s"]
        load_sb3(saved[0], saved[1]["sb3"], model, normalizer)
    else:
        errors = [] if warm_start == "none" else clone_expert(model, bc_env, bc, seed, progress, normalizer)
        bc_time = time.perf_counter() - t_start
    clock = lambda: offset + time.perf_counter() - t_start  # noqa: E731
    stem = policy_stem(out)
    identity = {
        "algo": algo,
        "objective": objective,
        "seed": seed,
        "env_id": env_id,
        "env_kwargs": env_kwargs,
    }

    save = _saver(stem, model, normalizer, frame_stack, identity)
    evaluation = _evaluation(acting, eval_env, env_kwargs, eval_episodes, eval_seed, vector_eval)
    keeper = BestKeeper(evaluation, save, clock=clock, target=target)
    done, rl_time = 0, 0.0
    if saved is None:
        keeper.evaluate(0)
    else:
        keeper.load(saved[1]["keeper"])
        done, rl_time = model.num_timesteps, saved[1]["rl_wall_time_s"]

    def save_checkpoint() -> None:
        state = {
            "args": run_args,
            "keeper": keeper.state(),
            "bc_action_mse": errors,
            "bc_wall_time_s": bc_time,
        }
        state.update(wall_time_s=clock(), rl_wall_time_s=rl_time + time.perf_counter() - t_rl)
        save_sb3(ckpt, model, normalizer, state)

    if timesteps > done and not keeper.done():
        callbacks = [*exp.callbacks, keeper.callback(int(eval_cfg.get("freq", 10000)), start=done)]
        if checkpoint_freq:
            callbacks.append(checkpoint_callback(checkpoint_freq, done, save_checkpoint))
        t_rl = time.perf_counter()
        _learn(model, timesteps - done, callbacks, fresh=saved is None)
        rl_time += time.perf_counter() - t_rl
        if keeper.curve[-1]["step"] != model.num_timesteps:
            keeper.evaluate(model.num_timesteps)
        if checkpoint_freq:  # the finished run: a rerun has nothing left to do
            t_rl = time.perf_counter()
            save_checkpoint()
    else:
        model.env.close()
    rl_sps = (model.num_timesteps - done) / rl_time if rl_time > 0 else float("nan")
    exp.save_trained_model(model)  # the last model, where rl_zoo3.enjoy finds it
    bc_steps = (bc_cfg.expert_steps + bc_cfg.dagger_iterations * bc_cfg.dagger_steps) * (warm_start != "none")
    wall = clock()
    meta = {
        "algo": algo,
        "objective": objective,
        "seed": seed,
        "env_id": env_id,
        "env_kwargs": env_kwargs,
        "hyperparams": dict(saved_hyperparams),
        "normalize": normalizer is not None,
        "frame_stack": frame_stack,
        "warm_start": warm_start,
        "warm_start_config": {**warm, "bc": bc} if warm_start != "none" else {"eval": eval_cfg},
        "timesteps": timesteps,
        "bc_action_mse": errors,
        "best_step": keeper.best_step,
        "curve": keeper.curve,
        "eval": keeper.best,
        "train_wall_time_s": wall,
        "bc_wall_time_s": bc_time,
        "bc_env_steps": bc_steps,
        "rl_wall_time_s": rl_time,
        "rl_env_steps_per_s": rl_sps,
        "backend": "sb3",
        "stopped_at_target": keeper.done(),
        "resumed_from": None if saved is None else done,
        "zoo_run": exp.save_path,
        "command": command_line("agents.train"),
    }
    write_sidecar(stem, meta)
    for env in (eval_env, bc_env):
        env.close()
    return meta


BACKENDS = ("auto", "fast", "sb3")
FAST_LEARNERS = {
    ("ppo", "none"): "fast_ppo",
    ("ppo", "dagger"): "fast_ppo",
    ("recurrent_ppo", "none"): "fast_recurrent",
    ("sac", "none"): "fast_sac",
    ("td3", "none"): "fast_sac",
}
"""``(--algo, --warm-start) -> module`` of the fast backend"""


def _backend(name: str, algo: str, warm_start: str) -> str:
    """``fast`` (:data:`FAST_LEARNERS`) or ``sb3`` (RL Zoo) for ``--backend name``:
    ``auto`` is fast where it has a learner from scratch, SB3 otherwise (so the
    default, DAgger, warm-starts SB3's PPO and writes its zip beside the safe policy)."""
    if name not in BACKENDS:
        raise ValueError(f"unknown backend {name!r}; choose from {', '.join(BACKENDS)}")
    fast = (algo, warm_start) in FAST_LEARNERS
    if name == "auto":
        return "fast" if fast and warm_start == "none" else "sb3"
    if name == "fast" and not fast:
        pairs = ", ".join(f"--algo {a} --warm-start {w}" for a, w in FAST_LEARNERS)
        raise ValueError(f"backend 'fast' trains {pairs}, got --algo {algo} --warm-start {warm_start}")
    return name


def train_fast(
    objective, timesteps, seed, out, *, algo="ppo", warm_start="none", env_id=ENV_ID, workers=1, log_dir=None,
    **more,
) -> dict:  # fmt: skip
    """``algo`` on the fast backend (:data:`FAST_LEARNERS`: :func:`agents.fast_ppo.train`,
    :func:`agents.fast_recurrent.train`, SAC and TD3 :func:`agents.fast_sac.train`), each from
    its module's ``PRESETS`` entry for ``env_id`` (:func:`agents.fast_ppo.preset_args`);
    ``timesteps`` None: its default budget; ``more``: other fields of its ``Args``; returns
    the sidecar's metadata."""
    import importlib

    name = FAST_LEARNERS[algo, warm_start]
    learner = importlib.import_module(f".{name}", __package__)
    from .fast_ppo import preset_args

    known = {f.name for f in dataclasses.fields(learner.Args)}  # the learner's own choices among these
    own = {k: v for k, v in (("algo", algo), ("warm_start", warm_start)) if k in known}
    fields = dict(objective=objective, seed=seed, out=str(out), workers=workers, **own, **more)
    args = preset_args(env_id, learner.Args, learner.PRESETS, **fields)
    if timesteps is not None:
        args.total_timesteps = int(timesteps)
    if log_dir is not None and has("tensorboard"):
        args.tensorboard = str(Path(log_dir) / name / f"{env_id.replace('/', '-')}_seed{seed}")
    args.command = args.command or command_line("agents.train")
    return learner.train(args)


def main(argv=None) -> int:
    p = Parser(prog="python -m agents.train", description=__doc__.split("\n")[0])
    p.add_argument("--algo", choices=ALGOS, default="ppo")
    p.add_argument("--objective", choices=OBJECTIVES, default="norm")
    p.add_argument("--env", default=ENV_ID, help=f"Gymnasium id (default {ENV_ID})")
    p.add_argument(
        "--timesteps",
        type=int,
        default=None,
        help="RL steps (default: the entry's / fast: 250k PPO, 300k SAC, TD3)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="policy stem (default: experiments/policies/<objective>)")
    p.add_argument(
        "--backend",
        default="auto",
        help="fast (agents.fast_ppo, agents.fast_recurrent, agents.fast_sac: PPO, recurrent PPO, SAC "
        "and TD3 from scratch), sb3 (RL Zoo), or auto (default): fast where it has the learner, else sb3",
    )
    p.add_argument(
        "--workers", type=int, default=None, help="fast: processes stepping the envs (default 1: this one)"
    )
    p.add_argument(
        "--checkpoint-freq",
        type=int,
        default=None,
        help="checkpoint every K env steps under --out's folder; rerunning resumes (fast default: 100000)",
    )
    p.add_argument("--conf-file", default=None, help="RL Zoo hyperparameters (default: configs/rlzoo*.yml)")
    p.add_argument(
        "--trust-config",
        action="store_true",
        help="let RL Zoo run the code a --conf-file may hold (.py configs, evaluated strings, wrappers)",
    )
    p.add_argument(
        "--warm-start",
        choices=WARM_STARTS,
        default="dagger",
        help="clone the expert first: dagger (BC + DAgger, default), bc, or none (RL from scratch)",
    )
    p.add_argument("--warm-config", default=None, help="warm start (default: configs/warmstart.yml)")
    p.add_argument("--log-dir", default="runs")
    p.add_argument(
        "--frame-stack",
        type=int,
        default=1,
        help="act on the K newest observations (default 1: the newest; K > 1: from scratch)",
    )
    args = p.parse_args(argv)
    out = args.out or f"experiments/policies/{args.objective}"
    try:
        memory = check_memory(args.algo, args.warm_start, args.frame_stack, args.backend)
        backend = _backend(memory, args.algo, args.warm_start)
        check_env_id(args.env)
        if backend == "sb3":
            require("training", "zoo", "rl_zoo3")
            conf = zoo_conf_file(args.algo, args.conf_file, args.warm_start, args.trust_config)
            zoo_overrides(conf, args.env, args.trust_config)
            warm = load_warm_start(args.algo, args.warm_config)
        elif args.conf_file or args.warm_config or args.trust_config:
            raise ValueError(
                "--conf-file, --trust-config and --warm-config configure the sb3 backend, not the fast one"
            )
        if backend == "sb3" and args.workers is not None:
            raise ValueError("--workers is the fast backend's; the sb3 backend steps its envs in-process")
        workers = 1 if args.workers is None else args.workers
        ckpt = {} if args.checkpoint_freq is None else {"checkpoint_freq": args.checkpoint_freq}
        if backend == "fast":
            meta = train_fast(
                args.objective, args.timesteps, args.seed, out, algo=args.algo, warm_start=args.warm_start,
                env_id=args.env, workers=workers, log_dir=args.log_dir, **ckpt,
                **({"frame_stack": args.frame_stack} if args.frame_stack > 1 else {}),
            )  # fmt: skip
        else:
            meta = train(
                args.algo, args.objective, args.timesteps, args.seed, out, env_id=args.env,
                conf_file=args.conf_file, warm=warm, warm_start=args.warm_start, log_dir=args.log_dir, **ckpt,
                frame_stack=args.frame_stack, trust_config=args.trust_config,
            )  # fmt: skip
    except ValueError as exc:  # bad arguments, or e.g. no entry for --env in the RL Zoo file
        fail(p.prog, exc)
    m = meta["eval"]
    print(
        f"saved {out}: success {m['success_rate']:.3f}, objective ratio {m['mean_objective_ratio']:.3f}, "
        f"wall time {meta['train_wall_time_s']:.0f} s (best at step {meta['best_step']}, "
        f"{meta['rl_env_steps_per_s']:.0f} env steps/s, backend {meta['backend']})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

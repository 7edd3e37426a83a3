"""A native vector env: N grasp envs in one process, stepped together.

``gym.make_vec(id, num_envs=N, **env_kwargs)`` returns a
:class:`GraspVectorEnv` for every registered id (``vectorization_mode="sync"``
or ``"async"`` still give gymnasium's wrappers around N :class:`GraspEnv`).
Sub-env ``i`` is the MDP of :mod:`graspgym.envs.grasp_env` with the
arguments ``env_kwargs``, and it reproduces ``gym.make(id, **env_kwargs)``
bitwise: after ``reset(seed=s)`` sub-env ``i`` (seeded ``s + i``) gives the
observations, rewards, terminations and infos that the single env reset
with ``seed=s + i`` gives for the same actions, episode after episode.

Both envs are the one MDP of :class:`graspgym.envs.core.GraspCore` (this
env a core of N sub-envs, the single env a core of one), which says what is
batched and what stays per sub-env; this module adds Gymnasium's vector API:
seeding, reset masks, the time limit, autoreset and the infos' masks.

Autoreset (``autoreset_mode``, declared in ``metadata["autoreset_mode"]``):
``NEXT_STEP`` (default, as gymnasium's ``SyncVectorEnv``): the step after an
episode ends resets that sub-env and returns its first observation, reward 0
and no termination; ``SAME_STEP``: the ending step resets at once and puts
the last observation and info in ``info["final_obs"]`` and
``info["final_info"]``; ``DISABLED``: reset ended sub-envs with
``reset(options={"reset_mask": mask})``. Infos follow gymnasium's vector
convention: every key holds an array over the sub-envs and ``"_key"`` marks
the sub-envs that set it; ``full_info=False`` keeps only ``is_success``
(and the final observation and info of ``SAME_STEP``), which is all a
learner reads. Episodes are truncated at ``horizon`` steps, or sooner at
``max_episode_steps`` (the registered time limit), as the single env's.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .. import checks
from .core import (
    EPISODE_STEPS,
    OBS_BOUND,
    CoreReadout,
    GraspCore,
    SubEnvView,
    check_reset_options,
    with_core_arguments,
)
from .task import REWARD_TERMS
from .world import WorldView

__all__ = ["GraspVectorEnv"]


class GraspVectorEnv(CoreReadout, VectorEnv):
    """``num_envs`` grasp envs stepped together (module docstring); what
    controllers read (:class:`graspgym.envs.core.CoreReadout`) is every sub-env's."""

    @with_core_arguments
    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = EPISODE_STEPS,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        full_info: bool = True,
        **env_kwargs,
    ):
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            choices = ", ".join(m.value for m in AutoresetMode)
            raise ValueError(f"autoreset_mode must be one of {choices}, got {autoreset_mode!r}") from None
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be 'rgb_array' or None, got {render_mode!r}")
        if max_episode_steps is not None:
            max_episode_steps = checks.whole("max_episode_steps", max_episode_steps, 1)
        self.core = core = GraspCore(num_envs, **env_kwargs)
        """the MDP (a core of ``num_envs`` sub-envs)"""
        N = self.num_envs = core.num_envs
        self.metadata = {"render_modes": ["rgb_array"], "render_fps": 50, "autoreset_mode": mode}
        self.autoreset_mode = mode
        self.render_mode = render_mode
        self.full_info = checks.flag("full_info", full_info)
        self.max_episode_steps = max_episode_steps
        horizon = core.task.horizon
        self._limit = horizon if max_episode_steps is None else min(max_episode_steps, horizon)  # truncation
        self.world = core.world
        one = np.float32
        self.single_action_space = spaces.Box(-1.0, 1.0, (self.n,), one)
        self.single_observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (core.observation_size,), one)
        self.observation_space = batch_space(self.single_observation_space, N)
        self.action_space = batch_space(self.single_action_space, N)
        self.steps = np.zeros(N, dtype=np.int64)
        """each sub-env's steps in its episode"""
        self._ended = np.zeros(N, dtype=bool)
        self._renderer = None

    def sub_env(self, i: int) -> SubEnvView:
        """Sub-env ``i`` as a controller reads a single env (its design,
        action mapping and decoding; with levels its own level)."""
        return SubEnvView(self.core, i, self.single_action_space, self.single_observation_space)

    # -- the MDP -----------------------------------------------------------------------
    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        """Reset every sub-env, or those in ``options["reset_mask"]``; ``seed``
        an int seeds sub-env ``i`` with ``seed + i``, a list one seed each.
        ``options["disturbance"]`` as the single env takes it."""
        N = self.num_envs
        options = check_reset_options(options, ("disturbance", "reset_mask", "level"))
        mask = options.get("reset_mask")
        if mask is None:
            mask = np.ones(N, dtype=bool)
        else:
            mask = np.asarray(mask)
            if mask.shape != (N,) or mask.dtype != np.bool_:
                raise ValueError(
                    f"options['reset_mask'] must be a boolean array of shape ({N},),"
                    f" got an array of shape {mask.shape} and dtype {mask.dtype}"
                )
        seeds = self._seeds(seed)
        spec = self.core.check_disturbance_option(options.get("disturbance"))
        envs = np.flatnonzero(mask)
        levels = self.core.check_level_option(options.get("level"), len(envs))
        for i in envs.tolist():
            if seeds[i] is not None:
                self.core.rngs[i], _ = seeding.np_random(seeds[i])
        self._reset(envs, spec, levels)
        return self.core.observation(), self._reset_info(envs)

    def _seeds(self, seed) -> list:
        """One seed (a whole number >= 0, or None) per sub-env: ``seed + i``
        for an int, the entries of a list of ``num_envs``."""
        N = self.num_envs
        if seed is None:
            return [None] * N
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            return [checks.whole("seed", seed, 0) + i for i in range(N)]
        try:
            seeds = list(seed)
        except TypeError:
            seeds = []
        if len(seeds) != N:
            raise ValueError(f"seed must be an int, None or a list of {N} seeds, got {seed!r}")
        return [None if s is None else checks.whole(f"seed[{i}]", s, 0) for i, s in enumerate(seeds)]

    def _reset(self, envs: np.ndarray, spec: dict | None = None, levels: list | None = None) -> None:
        self.core.reset(envs, spec, levels)
        self.steps[envs] = 0
        self._ended[envs] = False

    def step(self, actions):
        core, N = self.core, self.num_envs
        a = core.check_actions(actions, (N, self.n))
        restart = self._ended if self.autoreset_mode == AutoresetMode.NEXT_STEP else np.zeros(N, bool)
        if self.autoreset_mode == AutoresetMode.DISABLED and self._ended.any():
            raise ValueError(
                f"sub-envs {np.flatnonzero(self._ended).tolist()} have ended: with autoreset_mode "
                "DISABLED, reset them with reset(options={'reset_mask': mask}) before stepping"
            )
        going = ~restart
        forces, rules = core.step(a, going if restart.any() else None)
        self.steps += going
        terminated = rules.dropped & going
        truncated = (self.steps >= self._limit) & going
        success = {"is_success": ~rules.dropped & going, "_is_success": going.copy()}
        ended = terminated | truncated
        reward = np.where(going, rules.reward, 0.0)
        if restart.any():  # NEXT_STEP: the sub-envs that ended last step start again
            again = np.flatnonzero(restart)
            self._reset(again)
            info = {**self._reset_info(again, stepped=(rules, going)), **success}
        else:
            info = self._masked(core.info(forces, rules), going)
            if self.full_info:
                info["reward_terms"] = self._terms(rules)
                info["_reward_terms"] = going
            info.update(success)
        obs = core.observation()
        self._ended = ended
        if self.autoreset_mode == AutoresetMode.SAME_STEP and ended.any():
            done = np.flatnonzero(ended)
            info["final_obs"], info["_final_obs"] = obs.copy(), ended.copy()
            final = {"final_info": self._subset(info, ended), "_final_info": ended.copy()}
            self._reset(done)
            obs = core.observation()
            last = {k: info[k] for k in ("final_obs", "_final_obs")}
            info = {**self._reset_info(done, stepped=(rules, going)), **success, **last, **final}
            self._ended = np.zeros(N, dtype=bool)
        return obs, reward, terminated, truncated, info

    # -- infos -----------------------------------------------------------------------
    def _masked(self, info: dict, rows: np.ndarray) -> dict:
        """``info`` with the mask ``_key`` = ``rows`` for every key (nothing without ``full_info``)."""
        if not self.full_info:
            return {}
        for key in list(info):  # one mask for all keys: infos replace masks, never write into them
            info["_" + key] = rows
        return info

    def _reset_info(self, envs: np.ndarray, stepped: tuple | None = None) -> dict:
        """The single env's reset info for ``envs``, with ``episode_params``;
        after a step that reset ``envs`` (``stepped``: the step's rules and
        the mask of the sub-envs that stepped), the step's info too: every
        other row is the state its sub-env stepped to, as the step's info has it."""
        if not self.full_info:
            return {}
        core, N = self.core, self.num_envs
        rows = np.zeros(N, dtype=bool)
        rows[envs if stepped is None else slice(None)] = True
        info = self._masked(core.info(core.command, core.rules_at_rest()), rows)
        if stepped is not None:
            step_rules, going = stepped
            info["reward_terms"], info["_reward_terms"] = self._terms(step_rules), going.copy()
        info["episode_params"] = core.episode_params()
        info["_episode_params"] = np.zeros(N, dtype=bool)
        info["_episode_params"][envs] = True
        return info

    @staticmethod
    def _terms(rules) -> dict:
        """The reward terms of every sub-env, by name."""
        return {k: rules.terms[:, j].copy() for j, k in enumerate(REWARD_TERMS)}

    @staticmethod
    def _subset(info: dict, rows: np.ndarray) -> dict:
        """``info`` with its masks cut to ``rows`` (the final infos of ended sub-envs)."""
        out = {}
        for key, value in info.items():
            if key.startswith("_"):
                out[key] = value & rows
            elif isinstance(value, dict):
                out[key] = {k: v.copy() for k, v in value.items()}
            else:
                out[key] = value.copy()
        return out

    # -- rendering -----------------------------------------------------------------------
    def render(self):
        """The first sub-env's frame (``render_mode="rgb_array"``)."""
        if self.render_mode is None:
            return None
        from .rendering import Renderer

        if self._renderer is None:
            self._renderer = Renderer(
                WorldView(self.world, 0), self.core.max_force, self.metadata["render_fps"]
            )
        w = self.world
        mu_ratio, _ = self.task.contact_states(w.contact_normal[0], w.contact_tangent[0], w.mus[0])
        return self._renderer.draw(self.core.command[0], self.core.wrench[0], mu_ratio)

    def close_extras(self, **kwargs):
        if getattr(self, "_renderer", None) is not None:  # (a constructor that raised made none)
            self._renderer.close()
            self._renderer = None

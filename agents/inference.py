"""Inference: :func:`load` a trained agent from a run directory or a model file, and the
:class:`LoadedAgent` that acts with it (what :func:`scole_gym.evaluation.evaluate` flies).

The files themselves belong to :class:`agents.rundir.RunDirectory`.
"""

from __future__ import annotations

import copy
import os

import numpy as np

from .persistence import MissingFileError, load_model, load_vecnormalize
from .rundir import RunDirectory

__all__ = ["LoadedAgent", "load"]


class LoadedAgent:
    """A trained agent with the SB3 ``predict`` interface, acting on the *plain* env's observation.

    ``predict(observation, state=None, episode_start=None, deterministic=True)`` applies the run's
    ``observation_transform``, the saved ``VecNormalize`` statistics (if trained with
    ``norm_obs``) and the policy, and for a residual agent returns
    ``clip(base.predict(observation) + scale * a, -1, 1)``; a 2-D batch gives a batch of actions.
    ``reset()`` resets the base controller (``evaluate`` calls it at every episode start).
    Trained with ``past_actions`` k, it appends its own last k actions to what the policy
    observes (:class:`agents.wrappers.ActionHistory`, of the batch it was last given, each
    :meth:`policy_action` one step), cleared by ``reset()`` and by ``episode_start``.
    Trained with ``frame_stack`` k, it keeps its own stack of the last k (transformed)
    observations (:class:`agents.wrappers.ObservationStack`: oldest first, zeros before the
    episode's first, as the training env stacked them), cleared alike; the policy observes the
    stack, then the history, then ``VecNormalize`` over both, the training env's order.

    The base is built lazily for ``gym.make(env_id, **env_kwargs)`` (it depends on the maneuver,
    modes, control interval, record length, reference, actuators and model overrides, not on the
    dynamics, randomization or reward); ``agent.for_env(env)`` returns a copy built for ``env``.
    A run with ``eval_env_kwargs`` is evaluated on them: :attr:`env_options` carry its evaluation
    ``max_time_s``, which rescales the observation's first time entry (``t / max_time_s``; trained
    on 30 s, evaluated on 53 s, the policy observes ``t / 53``), so that record length is part of
    the agent's interface (an evaluator that sets another is refused).

    Attributes: ``model``, ``algo``, ``env_id``, ``env_kwargs``, ``env_options`` (the interface
    options of ``env_kwargs``, which the evaluators set), ``residual``, ``observation_transform``,
    ``vecnormalize`` (or None), ``num_timesteps``, ``path``.
    """

    def __init__(self, model, config, vecnormalize=None, path=None):
        self.model = model
        self.algo = config["algo"]
        self.env_id = config["env_id"]
        self.env_kwargs = dict(config.get("env_kwargs") or {})
        self.residual = dict(config.get("residual") or {"base": None})
        self.config = dict(config)
        from .wrappers import DEFAULT_OBSERVATION_TRANSFORM, transform_observation, unscaled_entries

        self.observation_transform = config.get("observation_transform") or DEFAULT_OBSERVATION_TRANSFORM
        observe_target = bool(self.env_options.get("observe_target", False))
        self._transform = transform_observation(self.observation_transform, unscaled_entries(observe_target))
        #: the VecNormalize whose statistics normalize the observation (only ``normalize_obs`` is
        #: used, which reads and never updates them)
        self.vecnormalize = vecnormalize
        self.path = path
        n_act = int(np.prod(model.action_space.shape))
        from .residual import ResidualPipeline

        #: the residual rule (:class:`agents.residual.ResidualPipeline`), its base set once built
        #: (:attr:`base`); a pure agent of reduced authority is a residual over no base
        self.pipeline = ResidualPipeline(None, self.residual.get("scale", 1.0), n_act)
        #: the policy's last actions it observes (``past_actions``; 0: none)
        self.past_actions = int(config.get("past_actions") or 0)
        self._n_act = n_act
        self._history = None
        #: the observations the policy observes side by side (``frame_stack``; 1: the observation alone)
        self.frame_stack = int(config.get("frame_stack") or 1)
        self._stack = None

    @property
    def num_timesteps(self):
        return int(self.model.num_timesteps)

    @property
    def env_options(self):
        """The env options this agent needs, which every evaluator makes its env with: those of
        its ``env_kwargs`` that define its observation and action
        (:data:`scole_gym.controller_options.AGENT_INTERFACE_OPTIONS`), the run's
        ``eval_env_kwargs`` over them (a record length its evaluations fly otherwise than the
        training: :func:`agents.rundir.evaluation_env_kwargs`); the others it was trained with
        are conditions of the training."""
        from scole_gym.controller_options import AGENT_INTERFACE_OPTIONS
        from scole_gym.envs.maneuvers import distribution_interface

        from .rundir import evaluation_env_kwargs

        # (the run's evaluations' own options over the training's: eval_env_kwargs' record length)
        opts = {k: v for k, v in evaluation_env_kwargs(self.config).items() if k in AGENT_INTERFACE_OPTIONS}
        # trained on a maneuver distribution: its observation's target entries and time scale
        # (the library's record length) go with it to a fixed maneuver inside the distribution
        config = "lab" if "LabSlew" in self.env_id else "orbit"
        for k, v in distribution_interface(config, self.env_kwargs).items():
            opts.setdefault(k, v)
        return opts

    @property
    def is_residual(self):
        return self.residual.get("base") is not None

    @property
    def base(self):
        """The base controller (None for a pure agent), built on first use."""
        if self.is_residual and self.pipeline.base is None:
            import gymnasium as gym

            import scole_gym  # noqa: F401  (registers the ids)

            env = gym.make(self.env_id, disable_env_checker=True, **self.env_kwargs)
            try:
                self.pipeline.base = self._make_base(env)
            finally:
                env.close()
        return self.pipeline.base

    def _make_base(self, env):
        from .residual import make_base

        return make_base(self.residual["base"], env, **dict(self.residual.get("base_kwargs") or {}))

    def for_env(self, env):
        """A copy of this agent whose base controller is built for ``env``."""
        other = copy.copy(self)
        other.pipeline = copy.copy(self.pipeline)
        other.pipeline.base = other._make_base(env) if self.is_residual else None
        other._history = None
        other._stack = None
        return other

    def reset(self):
        """An episode starts: the base's reset (once built) and the agent's own memory cleared."""
        self.pipeline.reset()
        self._history = None
        self._stack = None

    def normalize_obs(self, observation):
        """What the policy observes: the plain env's ``observation`` transformed, then
        normalized (an agent with ``past_actions``: the observation its training env gave, the
        transformed observation with the history appended, normalized)."""
        obs = self._transform(np.asarray(observation, dtype=np.float32))
        if self.vecnormalize is not None and self.vecnormalize.norm_obs:
            obs = self.vecnormalize.normalize_obs(obs).astype(np.float32)
        return obs

    def _history_for(self, rows):
        from .wrappers import ActionHistory

        if self._history is None or self._history.buf.shape[0] != rows:
            self._history = ActionHistory(self.past_actions, rows, self._n_act)
        return self._history

    def _stack_for(self, rows, n_obs):
        from .wrappers import ObservationStack

        if self._stack is None or self._stack.buf.shape[0] != rows:
            self._stack = ObservationStack(self.frame_stack, rows, n_obs)
        return self._stack

    @property
    def has_memory(self):
        """Whether the policy observes more than this observation (``past_actions``, ``frame_stack``)."""
        return bool(self.past_actions) or self.frame_stack > 1

    def policy_action(self, observation, deterministic=True):
        """The policy's own action (the residual ``a`` for a residual agent); with
        ``past_actions`` or ``frame_stack``, one step of the episode (its observation joins the
        stack, its action the history)."""
        if self.has_memory:
            # as in training: the transform, the stack, the history appended, then VecNormalize over all
            obs = self._transform(np.asarray(observation, dtype=np.float32))
            rows = 1 if obs.ndim == 1 else obs.shape[0]
            if self.frame_stack > 1:
                stacked = self._stack_for(rows, obs.shape[-1]).push(obs)
                obs = stacked[0] if obs.ndim == 1 else stacked
            if self.past_actions:
                obs = self._history_for(rows).append_to(obs)
            if self.vecnormalize is not None and self.vecnormalize.norm_obs:
                obs = self.vecnormalize.normalize_obs(obs).astype(np.float32)
        else:
            obs = self.normalize_obs(observation)
        act, _ = self.model.predict(obs, deterministic=deterministic)
        act = np.asarray(act, dtype=np.float32)
        if self.past_actions:
            self._history.push(act)
        return act

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation, dtype=np.float32)
        if self.has_memory and episode_start is not None:
            start = np.asarray(episode_start, dtype=bool).reshape(-1)
            if start.all():
                self._history = None
                self._stack = None
            elif start.any():
                for memory in (self._history, self._stack):
                    if memory is not None and memory.buf.shape[0] == start.size:
                        memory.reset(np.flatnonzero(start))  # only the copies that start an episode
        a = self.policy_action(obs, deterministic=deterministic)
        self.base  # noqa: B018  (a residual agent's base, built on first use, into the pipeline)
        return self.pipeline.apply(obs, a)[1], state

    def __repr__(self):
        return (
            f"LoadedAgent(algo={self.algo!r}, env_id={self.env_id!r}, residual={self.residual!r}, "
            f"num_timesteps={self.num_timesteps}, path={self.path!r})"
        )


def load(path, device="cpu"):
    """Load a trained agent from a run directory or a model ``.zip``; returns a
    :class:`LoadedAgent` that :func:`scole_gym.evaluation.evaluate` accepts::

        agent = agents.load("runs/OrbitSlew-v0_ppo_0")
        evaluate(agent, "scole_gym/OrbitSlew-v0", episodes=3)   # on the options it acts on

    A directory loads its ``model.zip`` (or, if there is none, its latest checkpoint) with its
    ``vecnormalize.pkl``; a ``.zip`` path loads that model with the statistics saved beside it
    (``checkpoints/ckpt_N.zip`` -> ``ckpt_N_vecnormalize.pkl``).  The run directory's
    ``config.json`` supplies ``algo``, ``env_id``, ``env_kwargs`` and the residual base, and the
    run's ``eval_env_kwargs`` where it has them (over ``env_kwargs`` in the agent's
    ``env_options``: an evaluation ``max_time_s`` is then the record length it is flown on, its
    time entry ``t / max_time_s`` scaled by it).  A missing or corrupt file raises
    :class:`MissingFileError` / :class:`CorruptFileError` naming its path.
    """
    path = os.fspath(path)
    if os.path.isdir(path):
        run = RunDirectory(path)
        model_path, vec_path = run.model_files()
    else:
        if not os.path.exists(path):
            raise MissingFileError(f"model file {path} does not exist", path)
        model_path = path
        run, vec_path = RunDirectory.of_model_file(path)
    cfg = run.read_config()
    model = load_model(model_path, cfg["algo"], device=device)
    vecnorm = None
    if cfg.get("normalize"):
        if vec_path is None:
            raise MissingFileError(f"the agent was trained with normalization but its checkpoint lists no statistics file ({model_path})", model_path)
        vecnorm = load_vecnormalize(vec_path)
    return LoadedAgent(model, cfg, vecnorm, path=model_path)

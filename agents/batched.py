"""Training on the native batched environments: a stable-baselines3 ``VecEnv`` over them.

SB3's ``DummyVecEnv`` steps one Python environment after another; the SCOLE vector envs
(:class:`scole_gym.envs.vector.SCOLESlewVectorEnv`) step every copy in one batched affine map.
:class:`BatchedVecEnv` gives SB3 the second with the semantics of the first: same-step resets
with ``info["terminal_observation"]``, ``info["TimeLimit.truncated"]``, Monitor-style
``info["episode"]`` and per-copy seeds; for the same seeds and actions it returns what
``DummyVecEnv([Monitor(gym.make(id)) ...])`` returns (``tests/agents/test_batched.py``).  A
residual base (:mod:`agents.residual`) runs on the whole batch.

Each copy's band (:mod:`scole_gym.envs.band`) is set with ``set_band`` or
``env_method("set_band", ...)``, as on a ``DummyVecEnv`` (what a curriculum's
:class:`agents.callbacks.CurriculumCallback` calls), or with SB3's ``set_options({"tolerance_deg":
..., "initial_fraction": ...})`` (a dict, or one per copy) for the next ``reset()`` on, an unknown
key refused as a single env's reset refuses it; it is read with ``get_attr("tolerance_deg")``.
Use it through ``vec_env: batched`` in a hyperparameter file or as ``BatchedVecEnv(
"scole_gym/OrbitSlew-v0", n_envs=256, env_kwargs={...})``; the semantics: ``docs/training.md``.
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from scole_gym.envs.observation import info_of_copy
from scole_gym.envs.band import BAND_INFO_KEYS, BandAccess, split_band_options

from .residual import PER_COPY_BASES, ResidualPipeline, base_name, default_scale, make_base
from .wrappers import (DEFAULT_OBSERVATION_TRANSFORM, ActionHistory, ObservationStack, check_frame_stack, frame_stack_space,
                       past_actions_space, transform_observation, transformed_space, unscaled_entries)

__all__ = ["BatchedVecEnv"]


def _vector_class(env_id):
    """The native vector-env class registered for ``env_id`` (its ``vector_entry_point``)."""
    import scole_gym  # noqa: F401  (registers the ids)
    from scole_gym.envs import resolve_env_id

    spec = gym.spec(resolve_env_id(env_id))
    entry = spec.vector_entry_point
    if entry is None:
        raise ValueError(f"{spec.id} has no batched (vector_entry_point) implementation")
    if isinstance(entry, str):
        from gymnasium.envs.registration import load_env_creator

        entry = load_env_creator(entry)
    return spec, entry


class BatchedVecEnv(BandAccess, VecEnv):
    """``n_envs`` copies of a SCOLE slew env as one SB3 ``VecEnv`` (see the module docstring).

    Args:
        env_id: ``scole_gym/OrbitSlew-v0`` or ``scole_gym/LabSlew-v0`` (or a short name).
        n_envs: number of copies (an integer >= 1).
        env_kwargs: the env's keyword arguments (as for ``gym.make``).
        residual: ``{"base": name or None, "scale": s, "base_kwargs": {...}}``: the applied action
            is ``clip(base + s a, -1, 1)``; with no base and ``s != 1`` it is ``s a`` (a pure
            agent with reduced authority), as :func:`agents.factory.make_env` builds it.
        observation_transform: what the policy observes of the env's observation (in linear
            units): ``"asinh"`` or ``"linear"`` (its round trip; :mod:`agents.wrappers`).  The
            residual base acts on the env's own observation (:attr:`env_observation`).
        info_keys: per-step entries of the env's info to put in every copy's info dict, each in
            the single env's form (``info["maneuver"]`` a dict of a (3,) axis, an angle and an
            index; a key the env's info lacks: ValueError naming it; ``"tolerance_deg"`` is in the
            infos of the copies whose episode runs with a set band only, as in the single env's)
            (default none: only what SB3 reads, which keeps a step of 1,024 copies cheap).
        past_actions: the last ``k`` actions of each copy appended to its observation
            (:class:`agents.wrappers.ActionHistory`, as :class:`agents.wrappers.PastActions` gives
            them on the single env; default 0: none).
        frame_stack: each copy observes its last ``k`` (transformed) observations side by side,
            oldest first, zeros before the episode's first (:class:`agents.wrappers.
            ObservationStack`: SB3's ``VecFrameStack`` stacker, its terminal observations
            included), then the ``past_actions`` appended (default 1: the observation alone).
    """

    def __init__(self, env_id, n_envs, env_kwargs=None, residual=None, info_keys=(), observation_transform=DEFAULT_OBSERVATION_TRANSFORM,
                 past_actions=0, frame_stack=1):
        from scole_gym.validation import check_int

        n_envs = check_int("n_envs", n_envs, 1)
        env_kwargs = dict(env_kwargs or {})
        self.spec, cls = _vector_class(env_id)
        self.env_id = self.spec.id
        self.env_kwargs = env_kwargs
        self.venv = cls(num_envs=int(n_envs), **env_kwargs)
        self.task = self.venv.task
        self.render_mode = None

        n_unscaled = unscaled_entries(self.venv)
        self._transform = transform_observation(observation_transform, n_unscaled)
        obs_space = transformed_space(self.venv.single_observation_space, observation_transform, n_unscaled)
        n_act0 = int(np.prod(self.venv.single_action_space.shape))
        self.frame_stack = check_frame_stack(frame_stack)
        self._stack = None
        if self.frame_stack > 1:
            obs_space = frame_stack_space(obs_space, self.frame_stack)
            self._stack = ObservationStack(self.frame_stack, n_envs, obs_space.shape[0] // self.frame_stack)
        self.history = ActionHistory(past_actions, n_envs, n_act0)
        self.past_actions = self.history.k
        if self.past_actions:
            obs_space = past_actions_space(obs_space, self.past_actions, n_act0)
        super().__init__(int(n_envs), obs_space, self.venv.single_action_space)
        self.info_keys = tuple(info_keys)
        res = dict(residual or {})
        n_act = self.action_space.shape[0]
        base = None
        if base_name(res.get("base")) is not None:
            if self.task.is_distribution:
                raise ValueError(f"residual base={res['base']!r} with maneuver={env_kwargs.get('maneuver')!r}: the batched "
                                 "env runs one base for every copy, and a classical base is planned for one maneuver; "
                                 "allowed: a fixed maneuver, or vec_env: dummy (ResidualWrapper builds the base for each "
                                 "episode's maneuver), or no base")
            single = gym.make(self.env_id, **env_kwargs)
            base = make_base(res["base"], single, **dict(res.get("base_kwargs") or {}))
            single.close()
        #: the residual rule (:class:`agents.residual.ResidualPipeline`): the base on the whole
        #: batch, or with a state over the episode (:data:`agents.residual.PER_COPY_BASES`, LQG's
        #: filter) one for each copy, sharing the design (a shallow copy, its state its own)
        self.pipeline = ResidualPipeline(base, res.get("scale", default_scale(res.get("base"))), n_act,
                                         copies=self.num_envs if base_name(res.get("base")) in PER_COPY_BASES else None)
        self._rngs = None
        self._obs = None
        self._actions = None
        self._ep_return = np.zeros(self.num_envs)
        self._ep_length = np.zeros(self.num_envs, dtype=np.int64)
        self._t0 = time.time()

    @property
    def base(self):
        """The base controller (None: none); with per-copy bases, the design they copy."""
        return self.pipeline.base

    @property
    def bases(self):
        """Each copy's base (a base of :data:`agents.residual.PER_COPY_BASES`), else None."""
        return self.pipeline.bases

    @property
    def scale(self):
        """The residual authority per actuator (float32)."""
        return self.pipeline.scale

    # ---- the SB3 interface ------------------------------------------------------------------
    def set_seeds(self, seeds):
        """The seed of each copy's next reset (``num_envs`` integers, or None for a copy that
        goes on from its generator): SB3's ``seed(seed)`` gives copy ``i`` the seed ``seed + i``;
        this gives each its own (ARS: a candidate and its mirror share their initial states)."""
        seeds = [None if s is None else int(s) for s in seeds]
        if len(seeds) != self.num_envs:
            raise ValueError(f"set_seeds: {len(seeds)} seeds is not allowed; allowed: one per copy ({self.num_envs})")
        self._seeds = seeds

    def _apply_band_options(self):
        """SB3's ``set_options``: each copy's band from this reset on.  Every copy's options are
        checked (keys and values, naming the copy) before any is applied, so a bad entry changes
        no copy's band."""
        if len(self._options) != self.num_envs:
            raise ValueError(f"set_options: {len(self._options)} entries is not allowed; allowed: one dict (or None) per copy "
                             f"({self.num_envs}), or one dict for every copy")
        bands = []
        for i, options in enumerate(self._options):
            try:
                band = split_band_options(options)
                if band:
                    self.task.band.check(**band)
            except ValueError as exc:
                raise ValueError(f"set_options, copy {i}: {exc}") from None
            bands.append(band)
        for i, band in enumerate(bands):
            if band:
                self.set_band(**band, indices=[i])

    def reset(self):
        from gymnasium.utils import seeding

        self._apply_band_options()
        if self._rngs is None or any(s is not None for s in self._seeds):
            self._rngs = [seeding.np_random(s)[0] for s in self._seeds]
            self.task.ensure_variants(self._rngs[0])
        self._reset_seeds()
        self._reset_options()
        idx = np.arange(self.num_envs)
        self.task.reset(idx, self._rngs)
        m = self.task.measure(np.zeros((self.num_envs, 5)), update=False)
        self._obs = self.task.observe(m, self._rngs)
        self.last_pointing_error_deg = np.asarray(m["pointing_error_deg"], dtype=np.float64)
        self.last_diverged = np.zeros(self.num_envs, dtype=bool)
        self.pipeline.reset(idx)
        self.history.reset()
        if self._stack is not None:
            self._stack.reset()
        self._ep_return[:] = 0.0
        self._ep_length[:] = 0
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self._out(self._obs)

    @property
    def env_observation(self):
        """The env's own observation of every copy now (linear units, (n, d), a copy): what the
        residual base acts on, and what a classical controller flying the batch reads."""
        if self._obs is None:
            raise RuntimeError("call reset() before reading env_observation")
        return self._obs.copy()

    def _plain(self, obs):
        """What the policy observes of the env's observation ``obs`` alone: transformed."""
        return self._transform(obs)

    def _out(self, obs):
        """The policy's observation of every copy after a reset or step with observations
        ``obs``: transformed, stacked (``frame_stack``: this step's the newest), the history
        appended."""
        out = self._plain(obs)
        if self._stack is not None:
            out = self._stack.push(out)
        return self.history.append_to(out)

    def step_async(self, actions):
        self._actions = actions

    def step_wait(self):
        if self._obs is None:
            raise RuntimeError("call reset() before step()")
        task = self.task
        applied = self._applied(self._actions)
        self.history.push(self._actions)
        m = task.step(applied)
        terminated, truncated = m["terminated"], m["truncated"]  # (the record's: scole_gym.envs.reward.step_end)
        done = terminated | truncated
        reward = np.asarray(m["reward"], dtype=np.float32)
        #: every copy's pointing error (deg) after the last step (before any reset; the reset's
        #: sample after reset()) and its divergence flag: what BatchedARS's objective
        #: "settling_time" reads
        self.last_pointing_error_deg = np.asarray(m["pointing_error_deg"], dtype=np.float64)
        self.last_diverged = np.asarray(m["diverged"], dtype=bool)
        obs = task.observe(m, self._rngs)
        self._ep_return += m["reward"]
        self._ep_length += 1
        infos = [{} for _ in range(self.num_envs)]
        if self.info_keys:
            for i in range(self.num_envs):
                full = info_of_copy(m, i)  # copy i's info, as the single env gives it
                for key in self.info_keys:
                    if key in full:
                        infos[i][key] = full[key]
                    elif key not in BAND_INFO_KEYS:  # (a band's key: only the copies running with a set band carry it)
                        raise ValueError(f"info_keys entry {key!r} is not a key of the env's info; allowed: "
                                         f"{sorted(set(full) | set(BAND_INFO_KEYS))}")
        if done.any():
            idx = np.flatnonzero(done)
            now = time.time()
            settled = m["settled"]
            terminal = self._plain(obs[idx])
            if self._stack is not None:  # the episode's last k: its stack shifted on by this one
                terminal = np.concatenate([self._stack.buf[idx, terminal.shape[1]:], terminal], axis=1)
            terminal = self.history.append_to(terminal, idx)  # (its history before the reset)
            for j, i in enumerate(idx):
                info = infos[i]
                info["terminal_observation"] = terminal[j]
                info["TimeLimit.truncated"] = bool(truncated[i])
                info["episode"] = {
                    "r": round(float(self._ep_return[i]), 6), "l": int(self._ep_length[i]), "t": round(now - self._t0, 6),
                }
                info["is_success"] = bool(settled[i])
                info["final_pointing_error_deg"] = float(m["pointing_error_deg"][i])
            task.reset(idx, self._rngs)
            m0 = task.measure(np.zeros((len(idx), 5)), update=False, rows=idx)
            obs[idx] = task.observe(m0, self._rngs, rows=idx)  # (the noise from their generators alone)
            self.pipeline.reset(idx)
            self.history.reset(idx)
            if self._stack is not None:
                self._stack.reset(idx)
            self._ep_return[idx] = 0.0
            self._ep_length[idx] = 0
        self._obs = obs
        return self._out(obs), reward, done, infos

    def _applied(self, actions):
        a = np.asarray(actions, dtype=np.float32)
        expected = (self.num_envs,) + self.action_space.shape
        if a.shape != expected:
            raise ValueError(f"actions have shape {a.shape}; expected {expected}")
        return self.pipeline.apply(self._obs, a)[1]

    def close(self):
        self.venv.close()

    # ---- attributes (SB3 asks the copies for these) -------------------------------------------
    #: attributes with one value per copy (the others are the batch's, the same for every copy)
    _PER_COPY = ("tolerance_deg", "initial_fraction")

    def get_attr(self, attr_name, indices=None):
        idx = list(self._get_indices(indices))
        n = len(idx)
        if attr_name == "render_mode":
            return [None] * n
        if attr_name in self._PER_COPY:
            values = getattr(self.venv, attr_name)
            return [float(values[i]) for i in idx]
        return [getattr(self.venv, attr_name)] * n

    def set_attr(self, attr_name, value, indices=None):
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
        if method_name == "set_band":  # the copies' band from their next reset on, set on the batch at once
            idx = list(self._get_indices(indices))
            self.set_band(*method_args, **method_kwargs, indices=None if indices is None else idx)
            return [None] * len(idx)
        raise NotImplementedError(f"BatchedVecEnv has no per-copy env_method ({method_name!r}); allowed: 'set_band'")

    def env_is_wrapped(self, wrapper_class, indices=None):
        from stable_baselines3.common.monitor import Monitor

        return [wrapper_class is Monitor] * len(list(self._get_indices(indices)))

    def get_images(self):
        return [None] * self.num_envs

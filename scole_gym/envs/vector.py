"""Batched SCOLE environments (Gymnasium ``VectorEnv``, like ``CartPoleVectorEnv``).

The state of all copies is one array; a perturbation-dynamics step is one batched affine map.
Autoreset follows Gymnasium's ``NEXT_STEP`` mode: the step after an episode ends resets that copy
(its action is ignored) and returns the first observation with reward 0. Copy i of
``reset(seed=s)`` draws from the same generator as a single environment reset with seed s + i, so
for the same seeds and actions the batch returns what the single environments return.

Each copy's band (see :class:`scole_gym.envs.OrbitSlewEnv`, "Band") is set from outside with
``set_band(..., indices=...)`` or ``reset(options=...)`` (every copy) and fixed at the copy's own
reset, an autoreset's too (``tolerance_deg``, one entry per copy).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv

from ..validation import check_int
from .band import BandAccess, split_band_options
from .observation import infos_of_batch, observation_scale, observation_space
from .task import SlewTask, TaskOptions


class SCOLESlewVectorEnv(BandAccess, VectorEnv):
    """``num_envs`` copies of a SCOLE slew environment; see :class:`scole_gym.envs.OrbitSlewEnv`."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}
    config = "orbit"

    def __init__(self, num_envs=1, render_mode=None, **kwargs):
        if render_mode is not None:
            raise ValueError(f"render_mode={render_mode!r} is not allowed for the vector env; allowed: [None]")
        self.num_envs = check_int("num_envs", num_envs, 1)
        opts = TaskOptions(config=self.config, **kwargs)
        self.task = SlewTask(opts, n_envs=self.num_envs)
        self.model = self.task.nominal_model
        n_act = len(self.task.act_idx)
        self.single_action_space = spaces.Box(-1.0, 1.0, (n_act,), np.float32)
        self.single_observation_space = observation_space(self.task)
        self.action_space = spaces.Box(-1.0, 1.0, (self.num_envs, n_act), np.float32)
        self.observation_space = observation_space(self.task, self.num_envs)
        self.render_mode = None
        self._rngs = None
        self._prev_done = np.zeros(self.num_envs, dtype=bool)

    @property
    def max_episode_steps(self):
        """The steps after which a copy's episode is truncated (see the single env's docs)."""
        return self.task.max_steps

    @property
    def observation_scale(self):
        """The physical size of one unit of each measured entry of a copy's observation (see the
        single env's ``observation_scale``)."""
        return observation_scale(self.task)

    def reset(self, *, seed=None, options=None):
        """Reset every copy: ``seed`` an integer (copy i seeded ``seed + i``, as the single env
        reset with that seed), a list of one seed per copy, or None; ``options`` may hold the
        band of every copy's episodes from this reset on (``tolerance_deg``, ``initial_fraction``:
        :meth:`set_band`), nothing else.  Returns the observations (num_envs, d) and the info of the batch: the single
        env's keys, each an array of one entry per copy (``maneuver``'s too: ``{"axis": (n, 3),
        "angle_deg": (n,), "index": (n,)}``) with its mask ``_key`` beside it, as Gymnasium's
        ``SyncVectorEnv`` stacks the single envs' infos."""
        band = split_band_options(options)
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed has {len(seeds)} entries; expected num_envs={self.num_envs}")
        if band:
            self.set_band(**band)
        self._rngs = [seeding.np_random(s)[0] for s in seeds]
        self._np_random = self._rngs[0]
        self.task.ensure_variants()
        self.task.reset(np.arange(self.num_envs), self._rngs)
        self._prev_done[:] = False
        m = self.task.measure(np.zeros((self.num_envs, 5)), update=False)
        return self.task.observe(m, self._rngs), infos_of_batch(m)

    def step(self, actions):
        """Step every copy with ``actions`` (num_envs, n_act); a copy whose episode ended at the
        last step is reset instead (NEXT_STEP autoreset: its action ignored, reward 0).  Returns
        ``(obs, rewards, terminated, truncated, info)``, arrays of one entry per copy (the info
        as :meth:`reset` gives it)."""
        if self._rngs is None:
            raise RuntimeError("call reset() before step()")
        task = self.task
        # autoreset: the copies whose episode ended are reset instead of stepped, and their rows
        # of the record are their reset's
        idx = np.flatnonzero(self._prev_done) if self._prev_done.any() else None
        m = task.step(actions, reset=idx, rngs=self._rngs)
        terminated, truncated = m["terminated"], m["truncated"]  # (the record's arrays: reward.step_end)
        reward = m["reward"]  # (the record's arrays are made for it)
        if idx is not None:
            for val in m["reward_components"].values():
                val[idx] = 0.0
            reward[idx] = 0.0
            if "cost" in m:  # (the challenge "loads": no cost for a reset, as no reward)
                m["cost"][idx] = 0.0
            terminated[idx] = False
            truncated[idx] = False
        obs = task.observe(m, self._rngs)
        self._prev_done = terminated | truncated
        return obs, reward, terminated, truncated, infos_of_batch(m)


class OrbitSlewVectorEnv(SCOLESlewVectorEnv):
    """``num_envs`` copies of ``scole_gym/OrbitSlew-v0`` in one batch (``gymnasium.make_vec(
    "scole_gym/OrbitSlew-v0", num_envs=n, vectorization_mode="vector_entry_point")``); the
    options are the single env's (:class:`scole_gym.envs.OrbitSlewEnv`)."""

    config = "orbit"


class LabSlewVectorEnv(SCOLESlewVectorEnv):
    """``num_envs`` copies of ``scole_gym/LabSlew-v0`` in one batch (``gymnasium.make_vec(
    "scole_gym/LabSlew-v0", num_envs=n, vectorization_mode="vector_entry_point")``); the
    options are the single env's (:class:`scole_gym.envs.LabSlewEnv`)."""

    config = "lab"

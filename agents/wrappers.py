"""Wrappers for learners: the observation transform a run names, the policy's past actions and
its last observations.

The environments observe linear units (``value / scale``: one unit one tolerance, or the rate,
amplitude ... that gives it; :mod:`scole_gym.wrappers`).  A run's ``observation_transform`` is
what its policy observes of them (:data:`TRANSFORMS`):

* ``"asinh"`` (the default): ``asinh(value / scale) / asinh(1000)`` in float32
  (:class:`scole_gym.wrappers.AsinhObservation`), which keeps the small errors that matter
  visible to a neural network and a diverged state within [-10, 10];
* ``"linear"``: the linear units through that asinh and back
  (:class:`scole_gym.wrappers.AsinhRoundTrip`: ``value / scale`` up to the float32 rounding of
  the asinh), on which a linear policy is exactly a linear state feedback (the constant-gain LQR
  of ``baselines.LQR`` is one), the form that random search (ARS) finds quickly.  It is the
  round trip and not the env's own linear observation because the shipped agents of
  ``observation_transform: linear`` were trained on it, when the env observed the asinh and
  this transform undid it.

Either leaves the trailing entries that are no scaled value -- the two time entries and, on a
maneuver distribution (``observe_target``), the target's three -- as they are.  The one
implementation of each serves every path: :func:`wrap_observation` on a single env
(:func:`agents.factory.make_env`), :func:`transform_observation` on a batch
(:class:`agents.batched.BatchedVecEnv`, :class:`agents.inference.LoadedAgent`, the study's
policies), :func:`transformed_space` for their spaces; a saved agent records it
(``config.json``) and :func:`agents.load` applies it.
"""

from __future__ import annotations

import functools

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from scole_gym.validation import fail
from scole_gym.wrappers import (N_UNSCALED, AsinhObservation, AsinhRoundTrip, asinh_observation, asinh_round_trip, asinh_space,
                                linear_of_asinh, round_trip_space, unscaled_entries)

__all__ = ["DEFAULT_OBSERVATION_TRANSFORM", "FlatFrames", "MAX_FRAME_STACK", "N_UNSCALED", "OBSERVATION_TRANSFORMS", "TRANSFORMS", "TRANSFORM_WRAPPERS", "ActionHistory",
           "ObservationStack", "PastActions", "check_frame_stack", "check_past_actions", "frame_stack_space", "linear_observation",
           "stack_frames", "transform_observation", "transformed_space", "unscaled_entries", "wrap_observation"]

#: the ``observation_transform`` where none is given: the asinh observation
DEFAULT_OBSERVATION_TRANSFORM = "asinh"
#: each ``observation_transform``: its function of an observation or a batch (and the number of
#: trailing entries it leaves), its single-env wrapper, and its space of the env's space
TRANSFORMS = {
    DEFAULT_OBSERVATION_TRANSFORM: (asinh_observation, AsinhObservation, asinh_space),
    "linear": (asinh_round_trip, AsinhRoundTrip, round_trip_space),
}
#: accepted values of ``observation_transform``
OBSERVATION_TRANSFORMS = tuple(TRANSFORMS)
#: each transform's wrapper by its dotted name, as a hyperparameter file's ``env_wrapper`` lists it
#: after the residual (rl-zoo3 imports it; train.py reads the transform from ``observation_transform``)
TRANSFORM_WRAPPERS = {name: f"{entry[1].__module__}.{entry[1].__qualname__}" for name, entry in TRANSFORMS.items()}


def linear_observation(obs, n_unscaled=N_UNSCALED):
    """The linear units (float32) of an *asinh* observation (or a batch of them), the inverse
    of :func:`scole_gym.wrappers.asinh_observation` up to rounding
    (:func:`scole_gym.wrappers.linear_of_asinh`); ``n_unscaled``: its trailing entries that stay
    as they are (2, the time entries; 5 with the target's three, ``observe_target``:
    :func:`unscaled_entries`)."""
    return linear_of_asinh(obs, n_unscaled)


def _entry(name):
    if name is None:
        name = DEFAULT_OBSERVATION_TRANSFORM
    if name not in TRANSFORMS:
        fail("observation_transform", name, list(OBSERVATION_TRANSFORMS))
    return TRANSFORMS[name]


def transform_observation(name, n_unscaled=N_UNSCALED):
    """The function of the observation transform ``name`` (None: the default,
    :data:`DEFAULT_OBSERVATION_TRANSFORM`) on an env's observation or a batch of them;
    ``n_unscaled``: its trailing entries left as they are (:func:`unscaled_entries`)."""
    return functools.partial(_entry(name)[0], n_unscaled=int(n_unscaled))


def wrap_observation(env, name):
    """The single env ``env`` observed through the transform ``name``
    (:class:`scole_gym.wrappers.AsinhObservation` or :class:`scole_gym.wrappers.AsinhRoundTrip`)."""
    return _entry(name)[1](env)


def transformed_space(space, name, n_unscaled=N_UNSCALED):
    """The space of the observation transform ``name`` of an env's observation space ``space``."""
    return _entry(name)[2](space, int(n_unscaled))


# ---- the policy's past actions in its observation (``past_actions``) ---------------------------
#: the largest ``past_actions`` accepted (the record's steps are far more; a linear policy of a
#: plant with a delay of d steps needs d of them)
MAX_PAST_ACTIONS = 16


def check_past_actions(k, where=None):
    """``past_actions``: a whole number 0 .. :data:`MAX_PAST_ACTIONS` (0: none); a ValueError
    naming it otherwise."""
    ok = isinstance(k, (int, np.integer)) and not isinstance(k, (bool, np.bool_)) and 0 <= int(k) <= MAX_PAST_ACTIONS
    if not ok:
        fail("past_actions", k, f"a whole number 0 .. {MAX_PAST_ACTIONS}", where=where)
    return int(k)


class ActionHistory:
    """The last ``k`` actions of each of ``n`` copies, newest first: ``flat()`` is (n, k n_act),
    entries ``[a(t-1), a(t-2), ..., a(t-k)]`` (zeros before the episode's first step), each
    clipped to the action space [-1, 1] as the env clips it: the policy's own action (for a
    pure agent the command the env acted on; for a residual agent the residual ``a``, not the
    applied ``base + scale a``, so over a base that feeds back on the observation the history is
    not the delayed plant's whole pending command)."""

    def __init__(self, k, n, n_act):
        self.k = check_past_actions(k)
        self.buf = np.zeros((int(n), self.k, int(n_act)), dtype=np.float32)

    def push(self, actions):
        if self.k:
            self.buf[:, 1:] = self.buf[:, :-1]
            self.buf[:, 0] = np.clip(np.asarray(actions, dtype=np.float32).reshape(self.buf.shape[0], -1), -1.0, 1.0)

    def reset(self, idx=None):
        if idx is None:
            self.buf[:] = 0.0
        else:
            self.buf[idx] = 0.0

    def flat(self, rows=None):
        b = self.buf if rows is None else self.buf[rows]
        return b.reshape(b.shape[0], -1)

    def append_to(self, obs, rows=None):
        """``obs`` (n, d) (or one (d,) observation of copy ``rows``) with the history appended."""
        if not self.k:
            return obs
        obs = np.asarray(obs, dtype=np.float32)
        if obs.ndim == 1:
            return np.concatenate([obs, self.buf[0 if rows is None else rows].ravel()])
        return np.concatenate([obs, self.flat(rows)], axis=1)


def past_actions_space(observation_space, k, n_act):
    """``observation_space`` (a Box) with ``k n_act`` entries in [-1, 1] appended."""
    low = np.concatenate([observation_space.low, -np.ones(k * n_act, np.float32)]).astype(np.float32)
    high = np.concatenate([observation_space.high, np.ones(k * n_act, np.float32)]).astype(np.float32)
    return spaces.Box(low, high, low.shape, np.float32)


class PastActions(gym.Wrapper):
    """A single env whose observation has its last ``k`` actions appended (:class:`ActionHistory`:
    newest first, zeros before the first step): the actions this wrapper was stepped with, the
    policy's own (a residual wrapper under it turns them into the applied command).  A policy of a
    plant with a delay of d control steps (``challenge``'s ``action_delay`` and
    ``observation_delay``) is Markov on the observation and its last d actions."""

    def __init__(self, env, k):
        super().__init__(env)
        self.k = check_past_actions(k)
        n_act = int(np.prod(env.action_space.shape))
        self.history = ActionHistory(self.k, 1, n_act)
        self.observation_space = past_actions_space(env.observation_space, self.k, n_act)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self.history.reset()
        return self.history.append_to(obs), info

    def step(self, action):
        self.history.push(action)
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self.history.append_to(obs), reward, terminated, truncated, info


# ---- the last k observations (``frame_stack``) ---------------------------------------------------
#: the largest ``frame_stack`` accepted
MAX_FRAME_STACK = 16


def check_frame_stack(k, where=None):
    """``frame_stack``: a whole number 1 .. :data:`MAX_FRAME_STACK` (1: the observation alone);
    a ValueError naming it otherwise."""
    ok = isinstance(k, (int, np.integer)) and not isinstance(k, (bool, np.bool_)) and 1 <= int(k) <= MAX_FRAME_STACK
    if not ok:
        fail("frame_stack", k, f"a whole number 1 .. {MAX_FRAME_STACK} (1: the observation alone)", where=where)
    return int(k)


def frame_stack_space(observation_space, k):
    """The space of ``k`` observations of the Box ``observation_space`` (1-D) side by side,
    oldest first: its bounds tiled ``k`` times."""
    if len(observation_space.shape) != 1:
        raise ValueError(f"frame_stack stacks 1-D observations; got the space {observation_space!r}")
    low = np.tile(observation_space.low, k).astype(np.float32)
    high = np.tile(observation_space.high, k).astype(np.float32)
    return spaces.Box(low, high, low.shape, np.float32)


class ObservationStack:
    """The last ``k`` (1-D) observations of each of ``n`` copies side by side, oldest first and the
    newest last, zeros in place of those before the episode's first: SB3's ``VecFrameStack``
    convention, kept by its own stacker (``stable_baselines3.common.vec_env.stacked_observations.
    StackedObservations``); gymnasium's ``FrameStackObservation(env, k, padding_type="zero")``,
    flattened, gives the same entries on a single env (:func:`stack_frames`)."""

    def __init__(self, k, n, n_obs):
        from stable_baselines3.common.vec_env.stacked_observations import StackedObservations

        self.k = check_frame_stack(k)
        self.n = int(n)
        self.n_obs = int(n_obs)
        space = spaces.Box(-np.inf, np.inf, (self.n_obs,), np.float32)
        self.stacker = StackedObservations(self.n, self.k, space, channels_order="last")

    @property
    def buf(self):
        """(n, k n_obs): the stack of every copy."""
        return self.stacker.stacked_obs

    def reset(self, idx=None):
        """Clear the stack of the copies ``idx`` (all of them for None)."""
        if idx is None:
            self.stacker.stacked_obs[:] = 0.0
        else:
            self.stacker.stacked_obs[idx] = 0.0

    def push(self, obs):
        """Add ``obs`` (n, n_obs) as every copy's newest observation; returns the stacks (a copy)."""
        obs = np.asarray(obs, dtype=np.float32).reshape(self.n, self.n_obs)
        out, _ = self.stacker.update(obs, np.zeros(self.n, dtype=bool), [{} for _ in range(self.n)])
        return out.copy()


class FlatFrames(gym.ObservationWrapper):
    """A stack of frames (``FrameStackObservation``'s ``(k, n)`` Box) as one flat observation of
    ``k * n`` entries, oldest first: what gymnasium's ``FlattenObservation`` gives of a Box
    (``spaces.utils.flatten``: the array in its own dtype, flattened), as a picklable wrapper (the
    library's keeps a lambda, so an env with it cannot be pickled or sent to a subprocess)."""

    def __init__(self, env, observation_space):
        super().__init__(env)
        self.observation_space = observation_space

    def observation(self, observation):
        return np.asarray(observation, dtype=self.observation_space.dtype).reshape(-1)


def stack_frames(env, k):
    """A single env observed as its last ``k`` observations side by side (oldest first, zeros
    before the episode's first): gymnasium's ``FrameStackObservation(env, k, padding_type="zero")``
    flattened (:class:`FlatFrames`); ``k`` = 1 returns ``env`` as it is."""
    k = check_frame_stack(k)
    if k == 1:
        return env
    from gymnasium.wrappers import FrameStackObservation

    return FlatFrames(FrameStackObservation(env, k, padding_type="zero"), frame_stack_space(env.observation_space, k))

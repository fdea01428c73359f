"""Observation transforms for learners: the SCOLE observation in linear units.

The environments observe every state entry as ``asinh(value / scale) / asinh(1000)`` (one
*scale* is the 0.02 degree tolerance or the rate, modal amplitude or acceleration that produces
it), which keeps the small errors that matter visible but makes a state feedback ``u = -K x``
nonlinear in the observation.  :func:`linear_observation` undoes the asinh:

    linear = value / scale        (1 means one tolerance, or the rate, amplitude ... that gives it)

on every entry but the trailing ones that are no scaled value -- the two time entries and, on a
maneuver distribution (``observe_target``), the target's three -- which stay as they are.  A linear policy of the linear
observation is then exactly a linear state feedback (the constant-gain LQR of ``baselines.LQR``
is one), the form that random search (ARS) finds quickly.  :class:`LinearObservation` applies
it to a single env; :class:`agents.batched.BatchedVecEnv` takes ``observation_transform=
"linear"``; a saved agent records it (``config.json``) and :func:`agents.load` applies it.
"""

from __future__ import annotations

import functools
import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from scole_gym.validation import fail

__all__ = ["DEFAULT_OBSERVATION_TRANSFORM", "N_UNSCALED", "OBSERVATION_TRANSFORMS", "LinearObservation", "linear_observation",
           "transform_observation", "unscaled_entries"]

#: the ``observation_transform`` where none is given: the env's own (asinh) observation, as it is
DEFAULT_OBSERVATION_TRANSFORM = "asinh"
#: accepted values of ``observation_transform``
OBSERVATION_TRANSFORMS = (DEFAULT_OBSERVATION_TRANSFORM, "linear")
_ASINH_1000 = math.asinh(1000.0)
_LIMIT = 1.0e7  # |linear| bound (a diverged state), to keep the float32 finite


#: the trailing entries of an observation without target entries: the two time entries
N_UNSCALED = 2


def linear_observation(obs, n_unscaled=N_UNSCALED):
    """The linear-units observation (float32) of a SCOLE observation or a batch of them;
    ``n_unscaled``: its trailing entries that stay as they are (2, the time entries; 5 with the
    target's three, ``observe_target``: :func:`unscaled_entries`)."""
    obs = np.asarray(obs, dtype=np.float32)
    n = int(n_unscaled)
    if not 0 <= n <= obs.shape[-1]:
        fail("n_unscaled", n_unscaled, f"0 to the observation's {obs.shape[-1]} entries")
    out = obs.copy()
    k = obs.shape[-1] - n
    z = np.sinh(obs[..., :k].astype(np.float64) * _ASINH_1000)
    out[..., :k] = np.clip(z, -_LIMIT, _LIMIT)
    return out


def unscaled_entries(env_or_observe_target):
    """The trailing unscaled entries of a SCOLE env's observation (possibly wrapped, or its
    batched env), or of one with or without ``observe_target`` (a bool): 2 or 5."""
    if isinstance(env_or_observe_target, (bool, np.bool_)):
        return N_UNSCALED + 3 * bool(env_or_observe_target)
    from scole_gym.envs.observation import n_unscaled

    env = env_or_observe_target
    task = getattr(env, "task", None) or getattr(getattr(env, "unwrapped", env), "task", None)
    if task is None:
        raise ValueError(f"expected a SCOLE env (possibly wrapped) or a bool, got {env!r}")
    return n_unscaled(task)


def transform_observation(name, n_unscaled=N_UNSCALED):
    """The function of the observation transform ``name`` (None for ``"asinh"``, the env's own:
    :data:`DEFAULT_OBSERVATION_TRANSFORM`); ``n_unscaled`` as for :func:`linear_observation`."""
    if name in (None, DEFAULT_OBSERVATION_TRANSFORM):
        return None
    if name == "linear":
        return functools.partial(linear_observation, n_unscaled=int(n_unscaled))
    fail("observation_transform", name, list(OBSERVATION_TRANSFORMS))


class LinearObservation(gym.ObservationWrapper):
    """A single SCOLE env observed in linear units (:func:`linear_observation`)."""

    def __init__(self, env):
        super().__init__(env)
        n = env.observation_space.shape[0]
        self.n_unscaled = unscaled_entries(env)
        low = np.full(n, -_LIMIT, np.float32)
        low[n - self.n_unscaled:] = -1.0  # the time entries, and the target's rotation vector over pi
        self.observation_space = spaces.Box(low, -low, (n,), np.float32)

    def observation(self, observation):
        return linear_observation(observation, self.n_unscaled)

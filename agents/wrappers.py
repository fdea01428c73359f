"""Observation transforms for learners: the SCOLE observation in linear units.

The environments observe every state entry as ``asinh(value / scale) / asinh(1000)`` (one
*scale* is the 0.02 degree tolerance or the rate, modal amplitude or acceleration that produces
it), which keeps the small errors that matter visible but makes a state feedback ``u = -K x``
nonlinear in the observation.  :func:`linear_observation` undoes the asinh:

    linear = value / scale        (1 means one tolerance, or the rate, amplitude ... that gives it)

on every entry but the two time entries, which stay as they are.  A linear policy of the linear
observation is then exactly a linear state feedback (the constant-gain LQR of ``baselines.LQR``
is one), the form that random search (ARS) finds quickly.  :class:`LinearObservation` applies
it to a single env; :class:`agents.batched.BatchedVecEnv` takes ``observation_transform=
"linear"``; a saved agent records it (``config.json``) and :func:`agents.load` applies it.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

__all__ = ["OBSERVATION_TRANSFORMS", "LinearObservation", "linear_observation", "transform_observation"]

#: accepted values of ``observation_transform``
OBSERVATION_TRANSFORMS = ("asinh", "linear")
_ASINH_1000 = math.asinh(1000.0)
_LIMIT = 1.0e7  # |linear| bound (a diverged state), to keep the float32 finite


def linear_observation(obs):
    """The linear-units observation (float32) of a SCOLE observation or a batch of them."""
    obs = np.asarray(obs, dtype=np.float32)
    out = obs.copy()
    z = np.sinh(obs[..., :-2].astype(np.float64) * _ASINH_1000)
    out[..., :-2] = np.clip(z, -_LIMIT, _LIMIT)
    return out


def transform_observation(name):
    """The function of the observation transform ``name`` (None for ``"asinh"``, the env's own)."""
    if name in (None, "asinh"):
        return None
    if name == "linear":
        return linear_observation
    raise ValueError(f"observation_transform={name!r} is not allowed; allowed: {list(OBSERVATION_TRANSFORMS)}")


class LinearObservation(gym.ObservationWrapper):
    """A single SCOLE env observed in linear units (:func:`linear_observation`)."""

    def __init__(self, env):
        super().__init__(env)
        n = env.observation_space.shape[0]
        low = np.full(n, -_LIMIT, np.float32)
        low[-2:] = -1.0
        self.observation_space = spaces.Box(low, -low, (n,), np.float32)

    def observation(self, observation):
        return linear_observation(observation)

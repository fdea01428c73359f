"""Observation transforms of the SCOLE envs: the asinh observation, and its round trip.

The envs observe linear units (:class:`scole_gym.envs.OrbitSlewEnv`, "Observation Space"):
every measured entry -- the state relative to the nominal maneuver (or the target), or the 14
sensor readings -- is ``value / scale``, float32, one unit one tolerance (the rate, modal
amplitude or acceleration that gives it; ``env.unwrapped.observation_scale``), then the two time
entries and, with ``observe_target``, the target's three.  A state feedback ``u = -K x`` is
linear in it.

* :func:`asinh_observation` (:class:`AsinhObservation` on a single env,
  :class:`AsinhVectorObservation` on the native vector env) maps the measured entries ``v`` to
  ``asinh(v) / asinh(1000)`` in float32 (1 means 1000 tolerances: the small errors that matter
  stay visible and a diverged state stays within [-10, 10]).  It is the observation the envs
  gave themselves before they observed linear units, bit for bit: the same float32 operations
  on the same float32 ``v`` (``tests/envs/test_observation_units.py`` against a record of
  that code).  The learners' default (``observation_transform: asinh``).
* :func:`asinh_round_trip` (:class:`AsinhRoundTrip`) is ``sinh`` of the asinh observation, in
  float64, clipped to +-1e7 and cast to float32: the linear units as they came out of undoing
  the asinh observation, ``v`` up to float32 rounding of the asinh (a relative 1e-7 or so) but
  not ``v`` itself.  It is what the agents trained with ``observation_transform: linear``
  observed, kept so that they fly on the very numbers they were trained on.  The exact linear
  observation is the env's own, with no wrapper.

* :func:`asinh_round_trip64` is the float64 form, unclipped: what the classical controllers
  (``baselines``) read of the linear units, the numbers they read when they undid the env's
  asinh observation and their recorded results were made (read directly, the units differ by
  the float32 rounding of the asinh, which moves a shipped residual's replay on a quantized
  challenge tier).  :func:`linear_preimage` gives, of a recorded asinh observation (a dataset),
  linear units whose asinh observation it is, so that a controller reads of it what it read
  of the flight.

Each takes the observation's trailing entries that are no scaled value (``n_unscaled``: the
two time entries, and the target's three with ``observe_target``: :func:`unscaled_entries`)
and leaves them as they are.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .validation import fail

__all__ = ["ASINH_1000", "ASINH_BOUND", "ASINH_NORM", "N_UNSCALED", "ROUND_TRIP_LIMIT", "AsinhObservation", "AsinhRoundTrip",
           "AsinhVectorObservation", "TransformedObservation", "asinh_observation", "asinh_round_trip", "asinh_round_trip64",
           "linear_of_asinh", "linear_preimage", "transform_wrapper", "unscaled_entries"]

#: ``asinh(1000)``: the asinh observation's scale (an entry of 1000 units observes as 1)
ASINH_1000 = math.asinh(1000.0)
#: the asinh observation's factor ``1 / asinh(1000)``, float32 (the product is float32's)
ASINH_NORM = np.float32(1.0 / ASINH_1000)
#: the asinh observation's bound: ``Box(-10, 10)`` (10 is ``asinh`` of 1e33 units)
ASINH_BOUND = 10.0
#: the round trip's bound on a linear entry (a diverged state), to keep the float32 finite
ROUND_TRIP_LIMIT = 1.0e7
#: the trailing entries of an observation without target entries: the two time entries
N_UNSCALED = 2


def _measured(obs, n_unscaled):
    """``obs`` as float32 and the number of its leading (measured) entries."""
    obs = np.asarray(obs, dtype=np.float32)
    n = int(n_unscaled)
    if not 0 <= n <= obs.shape[-1]:
        fail("n_unscaled", n_unscaled, f"0 to the observation's {obs.shape[-1]} entries")
    return obs, obs.shape[-1] - n


def asinh_observation(obs, n_unscaled=N_UNSCALED):
    """The asinh observation (float32, a new array) of a SCOLE observation in linear units (or a
    batch of them, rows the last axis): ``asinh(v) * float32(1 / asinh(1000))`` of every entry
    but the trailing ``n_unscaled``, in float32 as numpy computes it (``np.arcsinh`` of the
    float32 entries, a contiguous array), clipped to [-10, 10] (only a state beyond 1e33 units
    reaches it)."""
    obs, k = _measured(obs, n_unscaled)
    out = obs.copy()
    z = np.array(obs[..., :k], order="C")  # (a copy: the caller's array stays as it is)
    np.arcsinh(z, out=z)
    np.multiply(z, ASINH_NORM, out=z)
    np.clip(z, -ASINH_BOUND, ASINH_BOUND, out=z)
    out[..., :k] = z
    return out


def linear_of_asinh(obs, n_unscaled=N_UNSCALED):
    """Linear units (float32) of an asinh observation (:func:`asinh_observation`) or a batch:
    ``sinh(obs * asinh(1000))`` in float64 on every entry but the trailing ``n_unscaled``,
    clipped to +-:data:`ROUND_TRIP_LIMIT`, cast to float32."""
    obs, k = _measured(obs, n_unscaled)
    out = obs.copy()
    z = np.sinh(obs[..., :k].astype(np.float64) * ASINH_1000)
    out[..., :k] = np.clip(z, -ROUND_TRIP_LIMIT, ROUND_TRIP_LIMIT)
    return out


def asinh_round_trip(obs, n_unscaled=N_UNSCALED):
    """The linear observation ``obs`` through the asinh and back (:func:`linear_of_asinh` of
    :func:`asinh_observation`): ``obs`` up to float32 rounding of the asinh, clipped to
    +-:data:`ROUND_TRIP_LIMIT`; what ``observation_transform: linear`` observes (see the module
    docstring)."""
    return linear_of_asinh(asinh_observation(obs, n_unscaled), n_unscaled)


def asinh_round_trip64(obs, n_measured):
    """The leading ``n_measured`` entries of a linear observation (or a batch) through the float32
    asinh observation and back by ``sinh`` in float64, not clipped: the linear units as the
    baselines read them (``baselines``' ``decode_state``, LQG's ``decode_sensors``).  They read the
    asinh observation when the env observed it and undid it so, and their recorded results and
    the residual agents trained over them were made on these numbers: ``v`` to about 1e-7
    relative, and on the quantized challenge tiers that rounding moves a recorded final error
    (ars_medium_s0's by 2.6e-5 deg, 26 times the replay's tolerance), so it stays."""
    obs = np.asarray(obs, dtype=np.float32)
    a = asinh_observation(obs[..., : int(n_measured)], 0)
    return np.sinh(a.astype(np.float64) * ASINH_1000)


def unscaled_entries(env_or_observe_target):
    """The trailing unscaled entries of a SCOLE env's observation (possibly wrapped, its vector
    env, or an SB3 batched env over it), or of one with or without ``observe_target`` (a bool):
    2 or 5."""
    if isinstance(env_or_observe_target, (bool, np.bool_)):
        return N_UNSCALED + 3 * bool(env_or_observe_target)
    env = env_or_observe_target
    task = getattr(env, "task", None) or getattr(getattr(env, "unwrapped", env), "task", None)
    if task is None:
        raise ValueError(f"expected a SCOLE env (possibly wrapped) or a bool, got {env!r}")
    from .envs.observation import n_unscaled

    return n_unscaled(task)


def asinh_space(space, n_unscaled=N_UNSCALED):
    """The asinh observation's space of an env of observation space ``space`` (a 1-D Box, or a
    vector env's batch of them): ``Box(-10, 10)`` of its shape, float32."""
    return spaces.Box(-ASINH_BOUND, ASINH_BOUND, space.shape, np.float32)


def round_trip_space(space, n_unscaled=N_UNSCALED):
    """The round trip's space (:func:`asinh_round_trip`): +-:data:`ROUND_TRIP_LIMIT` on the
    measured entries, [-1, 1] on the trailing ``n_unscaled`` (the time entries, the target's
    rotation vector over pi), float32."""
    n = space.shape[-1]
    low = np.full(space.shape, -ROUND_TRIP_LIMIT, np.float32)
    low[..., n - int(n_unscaled):] = -1.0
    return spaces.Box(low, -low, space.shape, np.float32)


class TransformedObservation(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """A single SCOLE env observed through ``transform`` (a function of the observation and its
    ``n_unscaled``), its space ``space_of(env's space, n_unscaled)``: the base of
    :class:`AsinhObservation` and :class:`AsinhRoundTrip` (:func:`transform_wrapper` finds one in
    a wrapper chain)."""

    transform = staticmethod(asinh_observation)
    space_of = staticmethod(asinh_space)

    def __init__(self, env):
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.ObservationWrapper.__init__(self, env)
        #: the observation's trailing entries left as they are (:func:`unscaled_entries`)
        self.n_unscaled = unscaled_entries(env)
        self.observation_space = self.space_of(env.observation_space, self.n_unscaled)

    def observation(self, observation):
        return self.transform(observation, self.n_unscaled)


class AsinhObservation(TransformedObservation):
    """A single SCOLE env observed as ``asinh(v) / asinh(1000)`` of its linear units ``v``
    (:func:`asinh_observation`; ``Box(-10, 10)``): ``AsinhObservation(gym.make(id, ...))``."""

    def observation(self, observation):
        # the env's own observation (1-D float32): asinh_observation's operations on the same
        # contiguous entries, with less per-call overhead (a step of one env is mostly overhead)
        if type(observation) is not np.ndarray or observation.dtype != np.float32 or observation.ndim != 1:
            return asinh_observation(observation, self.n_unscaled)
        out = observation.copy()
        z = out[: out.shape[0] - self.n_unscaled]
        np.arcsinh(z, out=z)
        np.multiply(z, ASINH_NORM, out=z)
        np.minimum(z, ASINH_BOUND, out=z)  # (np.clip's [-10, 10], NaN kept as it keeps it)
        np.maximum(z, -ASINH_BOUND, out=z)
        return out


class AsinhRoundTrip(TransformedObservation):
    """A single SCOLE env observed through the asinh and back (:func:`asinh_round_trip`): what
    ``observation_transform: linear`` observes."""

    transform = staticmethod(asinh_round_trip)
    space_of = staticmethod(round_trip_space)


def transform_wrapper(env):
    """The first :class:`TransformedObservation` (an observation transform's wrapper) in the
    wrapper chain of the single env ``env``, outermost first; None where it holds none."""
    while isinstance(env, gym.Wrapper):
        if isinstance(env, TransformedObservation):
            return env
        env = env.env
    return None


class AsinhVectorObservation(gym.vector.VectorObservationWrapper):
    """The native vector env (``gym.make_vec(id, num_envs=n, vectorization_mode=
    "vector_entry_point")``) observed as :class:`AsinhObservation` observes one env."""

    def __init__(self, env):
        super().__init__(env)
        self.n_unscaled = unscaled_entries(env)
        self.single_observation_space = asinh_space(env.single_observation_space)
        self.observation_space = asinh_space(env.observation_space)

    def observations(self, observations):
        return asinh_observation(observations, self.n_unscaled)


def linear_preimage(obs, n_unscaled=N_UNSCALED):
    """Float32 linear units whose asinh observation is ``obs`` exactly (an asinh observation or a
    batch of them, each from some linear observation: a dataset recorded in asinh units), the
    trailing ``n_unscaled`` entries as they are: ``sinh(obs * asinh(1000))`` in float32, moved by a
    few float32 steps until :func:`asinh_observation` of it gives ``obs`` back bit for bit.  A
    controller reading it reads what it read of the linear observation that gave ``obs``
    (:func:`asinh_round_trip64`).  ``ValueError`` where an entry is no asinh observation's."""
    obs, k = _measured(obs, n_unscaled)
    want = obs[..., :k]
    if np.isnan(want).any():  # (a NaN compares neither low nor high: it would pass as it is)
        raise ValueError("an observation entry is NaN, no float32 asinh observation (no linear units give it)")
    lin = obs.copy()
    big = float(np.finfo(np.float32).max)
    with np.errstate(over="ignore"):  # (beyond float32's asinh: clipped, then refused below)
        lin[..., :k] = np.clip(np.sinh(want.astype(np.float64) * ASINH_1000), -big, big)  # (not clipped to the round trip's)
    z = lin[..., :k]
    for _ in range(16):
        got = asinh_observation(z, 0)
        low, high = got < want, got > want
        if not (low.any() or high.any()):
            return lin
        with np.errstate(over="ignore"):  # (float32's largest moved up: infinity, refused)
            z[low] = np.nextafter(z[low], np.float32(np.inf))
        z[high] = np.nextafter(z[high], np.float32(-np.inf))
    raise ValueError("an observation entry is no float32 asinh observation (no linear units give it)")

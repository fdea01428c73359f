"""The env observes linear units (``value / scale``), and the asinh observation is a wrapper's.

* Every episode of tests/envs/observation_cases.py gives, through the new code -- the env's own
  observation under :class:`scole_gym.wrappers.AsinhObservation` (the native vector env under
  :class:`~scole_gym.wrappers.AsinhVectorObservation`; ``BatchedVecEnv`` and ``make_env`` with
  their ``observation_transform``) -- the very bytes main's code gave at e1aff98, when the env
  observed the asinh itself (the record, tests/envs/data/observation_record.json, made by
  tests/envs/make_observation_record.py on that code).
* The residual episodes too: the baselines read the linear units through the float32 asinh and
  back (:func:`scole_gym.wrappers.asinh_round_trip64`), the numbers they read when they undid
  the env's asinh; read directly, the units differ by float32 rounding
  (:func:`test_the_baselines_read_the_linear_units_to_float32_rounding`), and that moves a
  shipped residual's replay on a quantized tier beyond its tolerance.
* The env's observation is linear in the state, its scales are public
  (``env.unwrapped.observation_scale``), and gymnasium's env checker passes.
"""

import json
import math
import os

import gymnasium as gym
import numpy as np
import pytest

import scole_gym  # noqa: F401  (registers the ids)
from scole_gym.wrappers import (AsinhObservation, AsinhRoundTrip, AsinhVectorObservation, asinh_observation, asinh_round_trip,
                                linear_of_asinh, linear_preimage)
from tests.envs.observation_cases import CASES, ORBIT, LAB, arithmetic_probe, fly

RECORD_PATH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "observation_record.json")
RECORD = json.load(open(RECORD_PATH))


def make_new(case):
    """The env of ``case`` on this code: the asinh observation is a wrapper's."""
    name, kind, env_id, kw, n, steps, extra = case
    if kind == "single":
        return AsinhObservation(gym.make(env_id, **kw))
    if kind == "vector":
        return AsinhVectorObservation(gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw))
    if kind == "batched":
        from agents.batched import BatchedVecEnv

        return BatchedVecEnv(env_id, n, kw, observation_transform=extra["transform"])
    from agents.factory import make_env

    return make_env(env_id, kw, extra.get("residual"), observation_transform=extra["transform"],
                    past_actions=extra.get("past_actions", 0), frame_stack=extra.get("frame_stack", 1))


def test_the_record_is_of_main_before_the_change():
    assert RECORD["commit"].startswith("e1aff98"), RECORD["commit"]
    assert sorted(RECORD["cases"]) == sorted(c[0] for c in CASES)


#: this machine does the record's arithmetic (vector kernels, BLAS) as the one that made it did
SAME_ARITHMETIC = RECORD["probe"] == arithmetic_probe()

#: the cases whose flights a later change rounds otherwise, held to the recorded numbers (the
#: tolerance path) on every machine, with the reason: the intended differences.  lab-diverges:
#: the nonlinear laboratory's one state steps through the equations a batch's copies step through
#: (scole_gym.physics.nonlinear's ``parts``, one fit of the mass matrix for both): on the record's
#: arithmetic its 162 observations are the record's bytes up to the 125th, which differs by one
#: float32 rounding (9.1e-13 absolute, 8.8e-8 relative), and its recorded numbers are met to 1e-12.
ROUNDED_SINCE_THE_RECORD = {"lab-diverges": "the nonlinear equations' one fitted definition (one state and a batch)"}


@pytest.mark.parametrize("case", CASES, ids=lambda c: c[0])
def test_asinh_wrapper_gives_mains_observations_bit_for_bit(case):
    """Bit for bit (every observation's digest) where this machine's arithmetic is the record's
    (its probe), but for :data:`ROUNDED_SINCE_THE_RECORD`; elsewhere a closed loop's rounding differs from the first step, and the recorded
    numbers (every SAMPLE_EVERY-th observation) are met to float32 rounding carried over the
    episode (1e-4 relative; the asinh units' 1e-5 absolute), with as many observations."""
    samples = []
    got, want = fly(make_new, case, samples=samples), RECORD["cases"][case[0]]
    if SAME_ARITHMETIC and case[0] not in ROUNDED_SINCE_THE_RECORD:
        first = next((i for i, (a, b) in enumerate(zip(got, want)) if a != b), None)
        assert first is None and len(got) == len(want), f"{case[0]}: {len(got)} observations against {len(want)}, first differs at {first}"
    else:
        assert len(got) == len(want) and len(samples) == len(RECORD["samples"][case[0]])
        for k, (a, b) in enumerate(zip(samples, RECORD["samples"][case[0]])):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-4, atol=1e-5, err_msg=f"{case[0]} sample {k}")


def test_the_recorded_numbers_are_the_recorded_observations():
    """The sampled numbers are the observations whose digests the record holds (so the tolerance
    path compares with the same flight)."""
    from tests.envs.observation_cases import SAMPLE_EVERY, digest

    for name, digests in RECORD["cases"].items():
        for k, obs in enumerate(RECORD["samples"][name]):
            assert digest(np.asarray(obs, dtype=np.float32)) == digests[k * SAMPLE_EVERY], (name, k)


def test_the_baselines_read_the_linear_units_to_float32_rounding():
    """The baselines' state of an observation (through the float32 asinh and back) against the
    linear units read directly: within 1e-6 relative on states from 1e-3 to 1e6 tolerances,
    and not the same numbers (the difference that keeps them reading it so)."""
    from baselines import make_baseline

    env = gym.make(ORBIT, randomize={"initial": 1.0})
    lqr = make_baseline("lqr", env)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    n_x = lqr.n_x
    for mag in (1e-3, 1.0, 1e3, 1e6):
        o = obs.copy()
        o[:n_x] = (mag * rng.standard_normal(n_x)).astype(np.float32)
        direct = o[:n_x].astype(float) * lqr.state_scale
        np.testing.assert_allclose(lqr.decode_state(o), direct, rtol=1e-6)
        np.testing.assert_array_equal(lqr.decode_states(o[None]), lqr.decode_state(o)[None])
        main = np.sinh(asinh_observation(o)[:n_x].astype(float) * math.asinh(1000.0)) * lqr.state_scale  # main's, by hand
        np.testing.assert_array_equal(lqr.decode_state(o), main)
        assert not np.array_equal(lqr.decode_state(o), direct)


# ---- the env's observation ---------------------------------------------------------------------
def _observe_state(env, x):
    """The env's observation of its copy's state set to ``x`` (n_x) at the episode's start."""
    task = env.unwrapped.task
    task.sim.x[0] = x
    m = task.measure(np.zeros((1, 5)), update=False)
    return task.observe(m, None)[0]


@pytest.mark.parametrize("env_id", [ORBIT, LAB])
def test_the_observation_is_linear_in_the_state(env_id):
    """A small deviation and twice it: the measured entries double (bit for bit: the state over
    its scales, a float64 product, then float32), and times ``observation_scale`` they are the
    deviation in physical units."""
    env = gym.make(env_id)
    env.reset(seed=0)
    scale = env.unwrapped.observation_scale
    n_x = len(scale)
    assert scale.shape == (env.unwrapped.task.sim.n_x,) and np.all(scale > 0)
    dx = 0.3 * scale * np.random.default_rng(1).standard_normal(n_x)
    o1, o2 = _observe_state(env, dx), _observe_state(env, 2.0 * dx)
    np.testing.assert_array_equal(o2[:n_x], 2.0 * o1[:n_x])
    np.testing.assert_allclose(o1[:n_x] * scale, dx, rtol=1e-7)
    np.testing.assert_array_equal(o1[n_x:], o2[n_x:])  # the time entries


def test_the_sensor_observation_is_linear_in_the_state():
    """Sensors, noise-free: the rate gyros' readings double with the deviation (to the float32
    rounding), and the gyros' and LOS sensor's readings are the sensors' own (physical units)
    over ``observation_scale``."""
    env = gym.make(ORBIT, observation="sensors", sensor_noise={"gyro": 0.0, "accel": 0.0, "los": 0.0})
    env.reset(seed=0)
    task = env.unwrapped.task
    scale = env.unwrapped.observation_scale
    assert scale.shape == (14,)
    dx = 0.3 * task.state_scale * np.random.default_rng(2).standard_normal(task.sim.n_x)
    o1, o2 = _observe_state(env, dx), _observe_state(env, 2.0 * dx)
    assert np.abs(o1[:6]).min() > 1e-3  # every gyro reading moved
    np.testing.assert_allclose(o2[:6], 2.0 * o1[:6], rtol=1e-6)
    y = task.sensors(dx[None, :], np.array([0.0]), None)[0]
    gyro_los = np.r_[0:6, 12:14]  # (the accelerometers read the simulator's accelerations, not this state's)
    np.testing.assert_allclose((o1[:14] * scale)[gyro_los], y[gyro_los], rtol=1e-6, atol=1e-9 * scale.max())


def test_a_state_beyond_the_bound_is_observed_at_it():
    """A state beyond 1e30 units (and a NaN) on the batched path: observed at +-1e30 (0), inside
    the space; the asinh wrapper gives main's asinh(1e30) / asinh(1000) there."""
    env = gym.make(ORBIT)
    env.reset(seed=0)
    scale = env.unwrapped.observation_scale
    x = np.zeros(len(scale))
    x[0], x[1], x[2] = 1e40 * scale[0], -1e40 * scale[1], np.nan
    o = _observe_state(env, x)
    assert o[0] == np.float32(1e30) and o[1] == -np.float32(1e30) and o[2] == 0.0
    assert env.observation_space.contains(o)
    a = asinh_observation(o)
    assert a[0] == np.float32(np.arcsinh(np.float32(1e30)) * np.float32(1 / math.asinh(1000.0)))


@pytest.mark.parametrize("kw", [{}, {"observation": "sensors"}, {"maneuver": {"axis": "random", "angle_deg": [5.0, 30.0], "n": 2,
                                                                             "seed": 0}}, {"challenge": "hard"}],
                         ids=["state", "sensors", "target", "hard"])
def test_env_checker_passes(kw):
    """gymnasium's env checker on the env and on the asinh wrapper over it: no error and no
    warning (but the checker's note that a wrapped env is not the unwrapped one)."""
    import warnings

    from gymnasium.utils.env_checker import check_env

    env = gym.make(ORBIT, **kw)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)
        check_env(AsinhObservation(env.unwrapped), skip_render_check=True)
    assert [str(w.message) for w in caught if "different from the unwrapped" not in str(w.message)] == []
    assert AsinhObservation(env).observation_space == gym.spaces.Box(-10.0, 10.0, env.observation_space.shape, np.float32)


def test_round_trip_is_the_linear_units_to_rounding():
    """``observation_transform: linear`` (the round trip): the env's own linear units within the
    float32 rounding of the asinh, not the same bits, the trailing entries as they are."""
    env = gym.make(ORBIT, randomize={"initial": 1.0})
    obs, _ = env.reset(seed=4)
    rt = AsinhRoundTrip(gym.make(ORBIT, randomize={"initial": 1.0})).reset(seed=4)[0]
    np.testing.assert_array_equal(rt, asinh_round_trip(obs))
    np.testing.assert_array_equal(rt, linear_of_asinh(asinh_observation(obs)))
    np.testing.assert_allclose(rt, obs, rtol=1e-6)
    assert not np.array_equal(rt, obs)
    np.testing.assert_array_equal(rt[-2:], obs[-2:])


def test_transforms_leave_the_callers_array_as_it_is():
    obs = np.linspace(-3.0, 3.0, 8).astype(np.float32)
    before = obs.copy()
    asinh_observation(obs)
    asinh_round_trip(obs)
    np.testing.assert_array_equal(obs, before)


@pytest.mark.parametrize("n_unscaled", [2, 5])
def test_linear_preimage_gives_the_asinh_observation_back_bit_for_bit(n_unscaled):
    # random linear units of magnitudes 1e-8 to 1e30, both signs, the trailing entries in [-1, 1]
    rng = np.random.default_rng(31)
    n, width = 4000, 30
    mag = 10.0 ** rng.uniform(-8.0, 30.0, (n, width))
    v = (np.where(rng.random((n, width)) < 0.5, -1.0, 1.0) * mag).astype(np.float32)
    v[:, width - n_unscaled:] = rng.uniform(-1.0, 1.0, (n, n_unscaled)).astype(np.float32)
    obs = asinh_observation(v, n_unscaled)
    pre = linear_preimage(obs, n_unscaled)
    assert pre.dtype == np.float32 and pre.shape == obs.shape
    assert np.array_equal(asinh_observation(pre, n_unscaled), obs)
    assert np.array_equal(pre[:, width - n_unscaled:], obs[:, width - n_unscaled:])  # the trailing entries as they are
    # (the measured entries keep their signs)
    assert np.array_equal(np.sign(pre[:, :width - n_unscaled]), np.sign(v[:, :width - n_unscaled]))


@pytest.mark.parametrize("bad", [np.nan, 12.0])
def test_linear_preimage_refuses_an_entry_no_asinh_observation_gives(bad):
    obs = asinh_observation(np.array([3.0, -2.0, 0.5, 0.1, 0.2], np.float32))
    obs[1] = bad
    with pytest.raises(ValueError, match="no float32 asinh observation"):
        linear_preimage(obs)


@pytest.mark.parametrize("observe_target", [False, True])
def test_the_single_env_wrapper_s_fast_path_is_asinh_observation_bit_for_bit(observe_target):
    """AsinhObservation's path for the env's own 1-D float32 observation gives what
    asinh_observation gives, bit for bit: random entries from 1e-8 to 1e38 units of both signs,
    zeros, infinities and NaN, the trailing entries as they are; anything else (a float64 array,
    a batch) takes asinh_observation itself."""
    env = AsinhObservation(gym.make(ORBIT, n_modes=2, observe_target=observe_target, maneuver="roll20"))
    n = env.observation_space.shape[0]
    rng = np.random.default_rng(7)
    for _ in range(200):
        v = (rng.choice([-1.0, 1.0], n) * 10.0 ** rng.uniform(-8, 38, n)).astype(np.float32)
        v[rng.integers(n)] = rng.choice([0.0, np.inf, -np.inf, np.nan])
        got, want = env.observation(v), asinh_observation(v, env.n_unscaled)
        assert got.dtype == np.float32 and got.tobytes() == want.tobytes()
        np.testing.assert_array_equal(v[n - env.n_unscaled:], got[n - env.n_unscaled:])
    batch = rng.uniform(-1e3, 1e3, (3, n)).astype(np.float32)
    assert env.observation(batch).tobytes() == asinh_observation(batch, env.n_unscaled).tobytes()
    v64 = rng.uniform(-1e3, 1e3, n)
    assert env.observation(v64).tobytes() == asinh_observation(v64, env.n_unscaled).tobytes()

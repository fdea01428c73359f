"""LQG (Kalman filter on the sensors + LQR gains) and the input-shaped slew.

Orbit, roll20, 5 modes, perturbation dynamics unless stated (the env's default record: 53 s).
The settling times these give: ``docs/results/README.md``.
"""

import math

import numpy as np
import pytest

import scole_gym  # noqa: F401  (registers the ids)
from baselines import BASELINES, LQG, BangBang, InputShaped, TrackingLQR, make_baseline
from baselines.input_shaping import (
    convolve_shapers,
    make_shaper,
    residual_vibration,
    zv_shaper,
    zvd_shaper,
)
from scole_gym.envs import OrbitSlewEnv
from scole_gym.envs.task import TOLERANCE_DEG
from scole_gym.evaluation import evaluate

ROLL = {"maneuver": "roll20", "n_modes": 5}
SENSORS = dict(ROLL, observation="sensors")
NONE = dict(ROLL, reference="none")


@pytest.fixture(scope="module")
def sensor_env():
    env = OrbitSlewEnv(**SENSORS)
    yield env
    env.close()


# ---------------------------------------------------------------------------------------------
# LQG: the measurement model against the env's own sensors
# ---------------------------------------------------------------------------------------------
def test_lqg_measurement_model_matches_env_sensors(sensor_env):
    """For random small states set into the env's simulator, at steps before, during and after
    the slew (including the switching instants 130 and 260 of the 12.96 s slew at dt 0.05) and
    random held feedback, the env's noise-free readings equal H x + D du + o.

    Tolerances: gyros and accelerometers are exactly linear, so to 1e-9 of the reading's
    deviation from o (rounding); the LOS sensor is linearized, so its residual is second order:
    with x of 0.05 state scales (dphi ~ 2e-5 rad) below 1e-3 of its deviation plus 1e-9 rad, and
    the filter's exact LOS function matches the env to 1e-12 rad for any state."""
    task = sensor_env.unwrapped.task
    lqg = LQG.from_env(sensor_env)
    rng = np.random.default_rng(1)
    n_x = task.sim.n_x
    for k in (0, 1, 50, 129, 130, 131, 200, 259, 260, 261, 400, task.max_steps):
        H, D, o = lqg.measurement_model(k)
        assert H.shape == (14, n_x) and D.shape == (14, 5) and o.shape == (14,)
        for _ in range(3):
            x = 0.05 * task.state_scale * rng.standard_normal(n_x)
            du = np.clip(0.05 * task.u_max * rng.standard_normal(5), task.du_lo[k], task.du_hi[k])
            task.sim.x[0] = x
            task.sim.k[0] = k
            task.last_du[0] = du
            y = task.sensors(x[None, :], np.array([k * task.dt]), None)[0]
            dev = np.abs(y - o)
            err = np.abs(y - (H @ x + D @ du + o))
            assert np.all(err[:12] <= 1e-9 * dev[:12] + 1e-15), (k, err[:12], dev[:12])
            assert np.all(err[12:] <= 1e-3 * dev[12:] + 1e-9), (k, err[12:], dev[12:])
            assert np.all(dev[:12] > 0)  # every reading moved: the check is not vacuous
            y_los, _ = lqg.los(x, k)
            assert np.abs(y_los - y[12:]).max() < 1e-12
        # a large deviation (EKF rows): exact LOS and its Jacobian against central differences
        x = 300.0 * task.state_scale * rng.standard_normal(n_x)  # dphi ~ 0.1 rad
        task.sim.x[0] = x
        y = task.sensors(x[None, :], np.array([k * task.dt]), None)[0]
        y_los, J = lqg.los(x, k)
        assert np.abs(y_los - y[12:]).max() < 1e-12
        h = 1e-7
        J_fd = np.stack([(lqg.los(x + h * e, k)[0] - lqg.los(x - h * e, k)[0]) / (2 * h) for e in np.eye(n_x)], axis=1)
        assert np.abs(J - J_fd).max() < 1e-6 * max(1.0, np.abs(J).max())
    task.sim.x[0] = 0.0
    task.sim.k[0] = 0
    task.last_du[0] = 0.0


def test_lqg_decodes_the_observation():
    """The observation's y / sensor_scale (float32) times the scales: noise-free readings back to
    the env's own values within the float32 rounding (1e-6 relative + 1e-9 of the scale)."""
    env = OrbitSlewEnv(**SENSORS, sensor_noise={"gyro": 0.0, "accel": 0.0, "los": 0.0})
    task = env.unwrapped.task
    lqg = LQG.from_env(env)
    obs, _ = env.reset(seed=0)
    for _ in range(140):  # into the second half of the slew
        obs, *_ = env.step(np.zeros(5))
    x = task.sim.x[0].copy()
    y = task.sensors(x[None, :], np.array([task.sim.k[0] * task.dt]), None)[0]
    y_dec = lqg.decode_sensors(obs)
    assert np.all(np.abs(y_dec - y) <= 1e-6 * np.abs(y) + 1e-9 * task.sensor_scale)
    assert lqg.step_index(obs) == 140
    env.close()


# ---------------------------------------------------------------------------------------------
# LQG: closed loop
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("dynamics", ["perturbation", "nonlinear"])
def test_lqg_settles_roll20_with_default_noise(dynamics):
    """Settles within the record (53 s), with the env's default sensor noise, within 0.5 s of the
    full-state tracking LQR (whose gains it uses) on the same env with observation="state"."""
    kw = dict(SENSORS, dynamics=dynamics)
    res = evaluate(LQG.from_env, "orbit", episodes=1, seed=0, env_kwargs=kw, progress=False)
    ep = res.episodes[0]
    assert not ep["diverged"]
    assert math.isfinite(ep["settling_time_s"]) and ep["settling_time_s"] < ep["record_length_s"], ep["settling_time_s"]
    assert ep["final_pointing_error_deg"] <= TOLERANCE_DEG
    assert ep["env_settled"]
    full = evaluate(TrackingLQR.from_env, "orbit", env_kwargs=dict(kw, observation="state"), progress=False).episodes[0]
    assert ep["settling_time_s"] <= full["settling_time_s"] + 0.5, (ep["settling_time_s"], full["settling_time_s"])


def test_lqg_filter_tracks_the_state(sensor_env):
    """The estimate follows the true state: after the first second, every entry's error is below
    0.05 state scale (the scale: the 0.02 deg tolerance or the modal amplitude that produces it),
    and the filter's reset restores the prior."""
    task = sensor_env.unwrapped.task
    lqg = make_baseline("lqg", sensor_env)
    assert lqg.gain == "tracking" and isinstance(lqg.controller, TrackingLQR)
    obs, _ = sensor_env.reset(seed=3)
    lqg.reset()
    worst = 0.0
    for k in range(400):
        action, _ = lqg.predict(obs, episode_start=np.array([k == 0]))
        if k >= 20:
            worst = max(worst, float(np.max(np.abs(lqg.x_hat - task.sim.x[0]) / task.state_scale)))
        obs, _, terminated, truncated, _ = sensor_env.step(action)
        if terminated or truncated:  # settled (about 12.7 s in)
            break
    assert k > 200
    assert worst < 0.05, worst
    lqg.reset()
    assert np.array_equal(lqg.x_hat, lqg.x0) and lqg._k is None


# ---------------------------------------------------------------------------------------------
# shapers
# ---------------------------------------------------------------------------------------------
def _mode_response_after(amps, times, f, zeta):
    """(x, x') at the last impulse of a unit-frequency-f mode hit by the impulses (analytic)."""
    w = 2 * math.pi * f
    wd = w * math.sqrt(1 - zeta**2)
    tN = times[-1]
    tau = tN - np.asarray(times)
    e = np.exp(-zeta * w * tau)
    x = np.sum(amps * e * np.sin(wd * tau) / wd)
    v = np.sum(amps * e * (np.cos(wd * tau) - zeta * w / wd * np.sin(wd * tau)))
    return x, v


@pytest.mark.parametrize("zeta", [0.0, 0.003, 0.05])
@pytest.mark.parametrize("kind", ["zv", "zvd"])
def test_shaper_sums_to_one_and_cancels_its_mode(kind, zeta):
    f = 0.31344814
    amps, times = make_shaper(kind, f, zeta)
    assert len(amps) == (2 if kind == "zv" else 3)
    assert amps.sum() == pytest.approx(1.0, abs=1e-15) and np.all(amps > 0)
    wd = 2 * math.pi * f * math.sqrt(1 - zeta**2)
    assert times[1] == pytest.approx(math.pi / wd, rel=1e-14)
    # the vibration |sum A_i exp(zeta w t_i) exp(i wd t_i)| (relative to one unit impulse)
    assert residual_vibration(amps, times, f, zeta) < 1e-14
    assert residual_vibration([1.0], [0.0], f, zeta) == pytest.approx(1.0)
    # the mode itself, from the closed-form impulse responses: at rest after the last impulse
    x, v = _mode_response_after(amps, times, f, zeta)
    assert abs(x) * 2 * math.pi * f < 1e-14 and abs(v) < 1e-14
    # off the design frequency it does not cancel; ZVD is flat (zero derivative) at it
    assert residual_vibration(amps, times, 1.3 * f, zeta) > 0.05
    h = 1e-4 * f
    slope = (residual_vibration(amps, times, f + h, zeta) - residual_vibration(amps, times, f - h, zeta)) / (2 * h / f)
    if kind == "zvd":
        assert residual_vibration(amps, times, 1.05 * f, zeta) < 0.01
        assert abs(slope) < 1e-3
    else:
        assert residual_vibration(amps, times, 1.05 * f, zeta) > 0.05


def test_convolved_shaper_cancels_both_modes():
    z = 0.003
    f1, f2 = 0.27803413, 0.31344814
    amps, times = convolve_shapers(zvd_shaper(f1, z), zv_shaper(f2, z))
    assert amps.sum() == pytest.approx(1.0, abs=1e-14) and np.all(amps > 0) and np.all(np.diff(times) > 0)
    assert len(amps) == 6
    assert times[-1] == pytest.approx(zvd_shaper(f1, z)[1][-1] + zv_shaper(f2, z)[1][-1])
    assert residual_vibration(amps, times, f1, z) < 1e-14
    assert residual_vibration(amps, times, f2, z) < 1e-14


# ---------------------------------------------------------------------------------------------
# InputShaped on orbit roll20
# ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def shaped_runs():
    made = {}

    def build(env, **kw):
        made[kw.get("feedback", True)] = InputShaped.from_env(env, **kw)
        return made[kw.get("feedback", True)]

    closed = evaluate(lambda env: build(env), "orbit", env_kwargs=NONE, progress=False).episodes[0]
    opened = evaluate(lambda env: build(env, feedback=False), "orbit", env_kwargs=NONE, progress=False).episodes[0]
    bang = evaluate(BangBang.from_env, "orbit", env_kwargs=NONE, progress=False).episodes[0]
    return made, closed, opened, bang


def test_input_shaped_design(shaped_runs):
    made, *_ = shaped_runs
    ctl = made[True]
    # the pointing participation of roll20 is dominated by mode index 1 (0.313 Hz)
    assert int(np.argmax(ctl.participation)) == 1 and ctl.modes == [1]
    assert ctl.frequencies_hz[0] == pytest.approx(0.31344814, rel=1e-6)
    assert ctl.amplitudes.sum() == pytest.approx(1.0) and len(ctl.amplitudes) == 3
    # the slew is longer than the bang-bang by the shaper's duration (authority 0.95)
    assert ctl.duration == pytest.approx(ctl.base.duration + ctl.times[-1])
    assert ctl.base.duration == pytest.approx(ctl.maneuver.duration / math.sqrt(0.95), rel=1e-9)
    th, thd, _ = ctl.shaped_profile(np.array([ctl.duration, ctl.duration + 5.0]))
    assert np.allclose(th, ctl.maneuver.angle, rtol=0, atol=1e-15) and np.allclose(thd, 0.0, atol=1e-15)
    # within the limits; the rigid part within the authority
    assert np.all(np.abs(ctl.u_rigid) <= 0.95 * ctl.u_max * (1 + 1e-12))
    assert np.all(np.abs(ctl.u_s_full) <= ctl.u_max)
    assert np.abs(ctl.correction).max(axis=0)[:3].max() < 0.02 * ctl.u_max[:3].min()
    # the predicted trajectory ends at rest at the target (rigid states) ...
    n_p = ctl.n_p
    end = ctl.x_s[-1]
    assert np.abs(end[np.r_[0:3, 3 + n_p : 6 + n_p]]).max() < 1e-12


def test_input_shaped_prediction_is_the_env_trajectory(shaped_runs):
    """The open-loop shaped command on the perturbation env follows the predicted x_s (the env
    steps the very model it was predicted on; the float32 action is the only difference)."""
    made, *_ = shaped_runs
    ctl = made[True]
    env = OrbitSlewEnv(**NONE)
    task = env.unwrapped.task
    ol = InputShaped.from_env(env, feedback=False)
    obs, _ = env.reset(seed=0)
    worst = 0.0
    for k in range(ol.n_shaped):
        obs, *_ = env.step(ol.predict(obs)[0])
        worst = max(worst, float(np.max(np.abs(task.sim.x[0] - ctl.x_s[k + 1]) / task.state_scale)))
    assert worst < 1e-4, worst
    env.close()


def test_input_shaped_settles_and_leaves_less_vibration(shaped_runs):
    made, closed, opened, bang = shaped_runs
    ctl = made[True]
    assert not closed["diverged"]
    assert math.isfinite(closed["settling_time_s"]) and closed["settling_time_s"] < closed["record_length_s"]
    assert closed["final_pointing_error_deg"] <= TOLERANCE_DEG and closed["env_settled"]
    assert closed["peak_command_fraction"] <= 1.0
    # the shaper alone (open loop) against the rigid bang-bang alone: residual elastic energy at
    # the end of the record, and at the end of the shaped slew
    assert opened["residual_elastic_energy_j"] < 0.2 * bang["residual_elastic_energy_j"], (
        opened["residual_elastic_energy_j"], bang["residual_elastic_energy_j"])
    t = closed["trace"]["time_s"]
    i = int(np.searchsorted(t, ctl.duration - 1e-9))
    e_bang = bang["trace"]["elastic_energy_j"][i]
    assert opened["trace"]["elastic_energy_j"][i] < 0.2 * e_bang
    assert closed["trace"]["elastic_energy_j"][i] < 0.2 * e_bang
    # the energy left in the shaped mode itself, from the predicted trajectory, is nearly nil
    env = OrbitSlewEnv(**NONE)
    task = env.unwrapped.task
    j, n_p = ctl.modes[0], ctl.n_p
    w = task.nominal_model.modal_frequencies_rad[j]
    x_end = ctl.x_s[-1]
    bb = BangBang.from_env(env)
    x = np.zeros(task.sim.n_x)
    for k in range(math.ceil(task.maneuver.duration / task.dt - 1e-9)):
        x = ctl.pm.step(k, x, np.asarray(bb.table[k]))
    mode_energy = lambda s: 0.5 * (s[6 + n_p + j] ** 2 + w**2 * s[3 + j] ** 2)
    assert mode_energy(x_end) < 0.1 * mode_energy(x)
    env.close()


# ---------------------------------------------------------------------------------------------
# registration and bad options
# ---------------------------------------------------------------------------------------------
def test_registered():
    assert BASELINES["lqg"] is LQG and BASELINES["input-shaped"] is InputShaped


def test_bad_options_raise(sensor_env):
    state_env = OrbitSlewEnv(**ROLL)
    none_env = OrbitSlewEnv(**NONE)
    with pytest.raises(ValueError, match="observation"):
        LQG.from_env(state_env)
    with pytest.raises(ValueError, match="gain"):
        LQG.from_env(sensor_env, gain="kalman")
    with pytest.raises(ValueError, match="process_noise"):
        LQG.from_env(sensor_env, process_noise={"gyro": 1.0})
    with pytest.raises(ValueError, match="process_noise"):
        LQG.from_env(sensor_env, process_noise={"input": -1.0})
    with pytest.raises(ValueError, match="observation"):
        LQG.from_env(sensor_env).predict(np.zeros((2, 16)))
    with pytest.raises(ValueError, match="reference"):
        InputShaped.from_env(state_env)  # reference="bang-bang"
    with pytest.raises(ValueError, match="shaper"):
        InputShaped.from_env(none_env, shaper="zvdd")
    with pytest.raises(ValueError, match="modes"):
        InputShaped.from_env(none_env, modes=[7])
    with pytest.raises(ValueError, match="authority"):
        InputShaped.from_env(none_env, authority=0.0)
    with pytest.raises(ValueError, match="freq_hz"):
        zv_shaper(-1.0)
    with pytest.raises(ValueError, match="zeta"):
        zvd_shaper(1.0, zeta=1.0)
    with pytest.raises(ValueError, match="shaper"):
        make_shaper("ei", 1.0)
    mixed_env = OrbitSlewEnv(**NONE, observation="sensors")
    with pytest.raises(ValueError, match="gain='tracking' needs reference='bang-bang'"):
        LQG.from_env(mixed_env, gain="tracking")
    with pytest.raises(ValueError, match="observation"):
        InputShaped.from_env(mixed_env)
    reflector_env = OrbitSlewEnv(**NONE, actuators="reflector")
    with pytest.raises(ValueError, match="shuttle"):
        InputShaped.from_env(reflector_env)
    for env in (state_env, none_env, mixed_env, reflector_env):
        env.close()

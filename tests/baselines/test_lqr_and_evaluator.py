"""Baselines (bang-bang, LQR, tracking LQR) and the fixed-record evaluator."""

import math

import numpy as np
import pytest

import scole_gym  # noqa: F401  (registers the ids)
from baselines import LQR, BangBang, TrackingLQR, make_baseline
from scole_gym.envs import LabSlewEnv, OrbitSlewEnv
from scole_gym.envs.task import TOLERANCE_DEG
from scole_gym.evaluation import EvaluationResult, evaluate, settling_time

HOLD_TI = dict(maneuver="hold", n_modes=4, model_overrides={"gravity_gradient": False})
ROLL = dict(maneuver="roll20", n_modes=6)  # perturbation dynamics, orbit


# ---------------------------------------------------------------------------------------------
# settling time on hand-built records
# ---------------------------------------------------------------------------------------------
def test_settling_time_definition():
    tol = 0.02
    t = np.arange(6) * 0.5
    # ends above the tolerance: never settles
    assert settling_time(t, [1.0, 0.5, 0.01, 0.01, 0.01, 0.03], tol) == math.inf
    assert settling_time(t, np.full(6, 0.5), tol) == math.inf
    # always within: the first sample's time (0.0 for a record from t = 0)
    assert settling_time(t, np.full(6, 0.01), tol) == 0.0
    assert settling_time(t + 2.0, np.full(6, 0.01), tol) == 2.0
    # enters at 1.0, leaves at 1.5, re-enters at 2.0: the last entry counts
    assert settling_time(t, [1.0, 0.5, 0.01, 0.03, 0.01, 0.0], tol) == 2.0
    # a single excursion in the middle of a settled record
    assert settling_time(t, [0.0, 0.0, 0.0, 0.0, 0.021, 0.0], tol) == 2.5
    # at the tolerance is within; NaN is outside
    assert settling_time(t, [1.0, tol, tol, tol, tol, tol], tol) == 0.5
    assert settling_time(t, [0.0, 0.0, np.nan, 0.0, 0.0, 0.0], tol) == 1.5
    assert settling_time([0.0], [0.0], tol) == 0.0
    assert settling_time([0.0], [1.0], tol) == math.inf
    # default tolerance is the env's 0.02 deg
    assert settling_time(t, [1.0, 0.019, 0.019, 0.019, 0.019, 0.019]) == 0.5
    with pytest.raises(ValueError):
        settling_time(t, [0.0, 0.0])
    with pytest.raises(ValueError):
        settling_time([], [])
    with pytest.raises(ValueError):
        settling_time([0.0, 0.0], [0.0, 0.0])


# ---------------------------------------------------------------------------------------------
# LQR: cost identity on the env's own (time-invariant) discretization
# ---------------------------------------------------------------------------------------------
def test_lqr_cost_identity_and_env_rollout():
    """J = sum_k x'Qx + u'Ru (no 0.5 factors, as the DARE's P is defined) equals x0'P x0.

    maneuver="hold" with the gravity gradient off: the model is exactly time-invariant and c = 0.
    Initial state: the env's hold start (the first two modes ringing at 5 tolerances each); the
    commands then stay well inside the limits (checked), so nothing saturates.
    Tolerances: the truncated sum equals x0'P x0 to 1e-6 relative (the tail x_N'P x_N is below
    1e-9 of it); the algebraic identity sum_{k<N} + x_N'P x_N = x0'P x0 holds to 1e-8; the env,
    fed the LQR's actions decoded from its float32 observations, reproduces the states to
    1e-4 state-scale units.
    """
    env = OrbitSlewEnv(terminate_on_settle=False, **HOLD_TI)
    task = env.unwrapped.task
    pm = task.sim.pm
    assert np.allclose(pm.Phi, pm.Phi[0], rtol=0, atol=1e-12) and np.abs(pm.c).max() < 1e-12
    lqr = LQR.from_env(env)
    n_x = pm.n_x
    assert lqr.K.shape == (5, n_x) and lqr.P.shape == (n_x, n_x)
    assert np.allclose(lqr.P, lqr.P.T) and np.linalg.eigvalsh(lqr.P * np.outer(task.state_scale, task.state_scale)).min() > 0
    assert lqr.closed_loop_spectral_radius < 1.0

    obs, _ = env.reset(seed=0)
    x0 = task.sim.x[0].copy()
    assert np.abs(x0).max() > 0
    assert np.allclose(lqr.decode_state(obs), x0, rtol=1e-5, atol=1e-9 * task.state_scale.max())
    N = task.max_steps
    xs = [x0]
    cost = 0.0
    x = x0
    for k in range(N):
        u = -lqr.K @ x
        assert np.all(np.abs(u) <= 0.5 * task.u_max)  # far from saturation
        cost += x @ lqr.Q @ x + u @ lqr.R @ u
        du = np.zeros(5)
        du[task.act_idx] = u
        x = pm.step(k, x, du)
        xs.append(x)
    v0 = float(x0 @ lqr.P @ x0)
    tail = float(x @ lqr.P @ x)
    assert tail < 1e-9 * v0
    assert cost + tail == pytest.approx(v0, rel=1e-8)
    assert cost == pytest.approx(v0, rel=1e-6)

    # the env itself, stepped with the LQR's actions
    for k in range(N):
        action, _ = lqr.predict(obs, episode_start=np.array([k == 0]))
        assert np.all(np.abs(action) < 1.0)
        obs, _, terminated, truncated, _ = env.step(action)
        err = np.abs(task.sim.x[0] - xs[k + 1]) / task.state_scale
        assert err.max() < 1e-4, (k, err.max())
        assert not terminated
    assert truncated


# ---------------------------------------------------------------------------------------------
# the baselines on orbit roll20 (perturbation)
# ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def roll_results():
    out = {}
    for name in ("bang-bang", "lqr", "tracking-lqr"):  # reference="bang-bang" baselines
        out[name] = evaluate(lambda env, name=name: make_baseline(name, env), "orbit", env_kwargs=ROLL, progress=False)
    env = OrbitSlewEnv(**ROLL)
    return out, env.unwrapped.task


def test_bang_bang_roll20_metrics(roll_results):
    results, task = roll_results
    res = results["bang-bang"]
    assert isinstance(res, EvaluationResult) and len(res.episodes) == 1
    ep = res.episodes[0]
    assert ep["final_pointing_error_deg"] > 0.0  # the open loop leaves the mast ringing
    # the pointing error stays in the band from ~12 s on, but the env's flag waits until the
    # ringing has decayed to E_ref (its settle test), long after
    tr = ep["trace"]
    assert ep["env_settled"] and not ep["diverged"]
    assert ep["env_settle_time_s"] > ep["settling_time_s"] + 10.0
    i = int(np.searchsorted(tr["time_s"], ep["env_settle_time_s"] - 1e-9))
    between = (tr["time_s"] >= ep["settling_time_s"]) & (tr["time_s"] < ep["env_settle_time_s"])
    assert tr["elastic_energy_j"][i] <= task.energy_ref_j < tr["elastic_energy_j"][between].max()
    for key in ("peak_pointing_error_deg", "final_pointing_error_deg", "residual_elastic_energy_j",
                "control_effort", "peak_command_fraction", "return", "record_length_s"):
        assert math.isfinite(ep[key]), key
    tr = ep["trace"]
    T = task.max_steps
    assert tr["time_s"].shape == (T + 1,) and tr["pointing_error_deg"].shape == (T + 1,)
    assert tr["elastic_energy_j"].shape == (T + 1,) and tr["command"].shape == (T, 5)
    assert tr["time_s"][0] == 0.0 and tr["time_s"][-1] == pytest.approx(task.max_time_s)
    assert ep["record_length_s"] == pytest.approx(task.max_time_s)
    # the record starts at the angle between the initial and the target LOS (19.8 deg for a
    # 20 deg roll: the LOS is not perpendicular to the roll axis); the peak is at the start of
    # the slew (the mast's lag adds a little)
    l0, lt = task.nominal_model.initial_los(), task.target_los
    start = math.degrees(math.atan2(np.linalg.norm(np.cross(l0, lt)), l0 @ lt))
    assert tr["pointing_error_deg"][0] == pytest.approx(start, rel=1e-9)
    assert start <= ep["peak_pointing_error_deg"] < start + 0.01
    assert ep["peak_pointing_error_deg"] == tr["pointing_error_deg"].max()
    # the bang-bang acceleration is the largest that keeps every moment within its limit
    assert ep["peak_command_fraction"] == pytest.approx(1.0, abs=1e-9)
    # control effort against the rigid eigen-axis command M = J e theta'' + theta'^2 e x (J e),
    # integrated on a fine grid (the record holds it at each interval start: within 2 intervals
    # of the 259 of the slew)
    man, J = task.maneuver, task.nominal_model.dynamics.rigid_inertia
    a, T, e = man.alpha, man.duration, man.axis
    t = (np.arange(100_000) + 0.5) / 100_000 * T
    acc = np.where(t < T / 2, a, -a)
    rate = np.where(t < T / 2, a * t, a * (T - t))
    M = np.outer(acc, J @ e) + np.outer(rate**2, np.cross(e, J @ e))
    effort = float((np.abs(M) / task.u_max[:3]).sum(axis=1).mean() * T)
    assert ep["control_effort"] == pytest.approx(effort, rel=2 * task.dt / T)
    # a rigid LOS enters the band sqrt(2 tol / alpha) before the end of the slew (0.29 s); the
    # lag of the mast moves that by a few intervals, and the perturbation model's ringing stays
    # inside the band (12.35 s measured)
    tau = math.sqrt(2 * math.radians(TOLERANCE_DEG) / a)
    assert T - tau - 0.5 <= ep["settling_time_s"] <= T
    assert res.summary["settled_fraction"] == 1.0 and res.summary["episodes"] == 1


@pytest.mark.parametrize("name", ["lqr", "tracking-lqr"])
def test_lqr_baselines_settle_roll20(roll_results, name):
    """Orbit roll20 (perturbation, n_modes=6, default weights): both settle within 2 s of the
    bang-bang reference's end, and the env's own flag comes on within 10 % of the evaluator's
    settling time (one definition of settling)."""
    results, task = roll_results
    ep = results[name].episodes[0]
    assert not ep["diverged"]
    assert ep["settling_time_s"] < task.max_time_s
    assert ep["settling_time_s"] <= task.maneuver.duration + 2.0
    assert ep["env_settled"] and abs(ep["env_settle_time_s"] - ep["settling_time_s"]) <= 0.1 * ep["settling_time_s"]
    assert ep["final_pointing_error_deg"] < 0.01 * TOLERANCE_DEG
    assert ep["residual_elastic_energy_j"] < 1e-3 * task.energy_ref_j
    assert results[name].summary["settled_fraction"] == 1.0


def test_tracking_lqr_beats_lqr_and_bang_bang_energy(roll_results):
    results, _ = roll_results
    bb, lqr, tr = (results[n].episodes[0] for n in ("bang-bang", "lqr", "tracking-lqr"))
    assert tr["settling_time_s"] <= lqr["settling_time_s"]
    assert tr["peak_pointing_error_after_slew_deg"] < TOLERANCE_DEG < lqr["peak_pointing_error_after_slew_deg"]
    assert tr["residual_elastic_energy_j"] < 1e-5 * bb["residual_elastic_energy_j"]


def test_tracking_lqr_structure():
    env = OrbitSlewEnv(**ROLL)
    tl = TrackingLQR.from_env(env)
    lqr = LQR.from_env(env)
    N = tl.n_steps
    assert tl.K_t.shape == (N, 5, tl.n_x) and tl.u_ff.shape == (N, 5)
    # the recursion starts from the steady state and, after the maneuver, stays at it
    assert np.allclose(tl.K_t[-1], lqr.K, rtol=1e-6, atol=1e-9 * np.abs(lqr.K).max())
    k_after = int(math.ceil(env.unwrapped.task.maneuver.duration / tl.dt)) + 50
    assert np.allclose(tl.K_t[k_after], lqr.K, rtol=1e-4, atol=1e-6 * np.abs(lqr.K).max())
    # the maneuver's known forcing gives a feedforward during the slew, ~none after it
    assert np.abs(tl.u_ff[:k_after - 50]).max() > 100 * np.abs(tl.u_ff[k_after:]).max()
    plain = TrackingLQR.from_env(env, affine=False)
    assert np.all(plain.u_ff == 0.0)


def test_bang_bang_reference_none_holds_the_interval_mean():
    """With reference="none" the action is the zero-order command; held as the interval mean it
    brings the rigid slew to rest (the midpoint sample leaves a residual rate)."""
    kw = dict(maneuver="roll20", n_modes=4, reference="none", max_time_s=25.0, model_overrides={"gravity_gradient": False})
    ep = evaluate(BangBang.from_env, "orbit", env_kwargs=kw, progress=False).episodes[0]
    assert ep["final_pointing_error_deg"] < TOLERANCE_DEG
    mid = evaluate(lambda env: BangBang.from_env(env, hold="midpoint"), "orbit", env_kwargs=kw, progress=False).episodes[0]
    assert mid["final_pointing_error_deg"] > 10 * ep["final_pointing_error_deg"]
    # the reference-"bang-bang" BangBang outputs zero feedback
    env = OrbitSlewEnv(maneuver="roll20", n_modes=4, max_time_s=2.0)
    obs, _ = env.reset(seed=0)
    action, state = BangBang.from_env(env).predict(obs)
    assert np.all(action == 0.0) and action.shape == env.action_space.shape and state is None


# ---------------------------------------------------------------------------------------------
# errors
# ---------------------------------------------------------------------------------------------
def test_make_baseline_bad_name():
    env = OrbitSlewEnv(maneuver="hold", n_modes=4, max_time_s=1.0)
    with pytest.raises(ValueError, match="allowed.*bang-bang.*lqr.*tracking-lqr"):
        make_baseline("pid", env)
    assert isinstance(make_baseline("lqr", env), LQR)


def test_baseline_option_errors():
    with pytest.raises(ValueError, match="reference='bang-bang'"):
        TrackingLQR.from_env(OrbitSlewEnv(maneuver="hold", n_modes=4, max_time_s=1.0, reference="none"))
    with pytest.raises(ValueError, match="observation='state'"):
        LQR.from_env(OrbitSlewEnv(maneuver="hold", n_modes=4, max_time_s=1.0, observation="sensors"))
    # the reflector forces alone cannot hold the rigid attitude about every axis
    with pytest.raises(ValueError, match="not .*stabilizable"):
        LQR.from_env(OrbitSlewEnv(max_time_s=1.0, actuators="reflector", **HOLD_TI))
    with pytest.raises(ValueError, match="q key"):
        LQR.from_env(OrbitSlewEnv(maneuver="hold", n_modes=4, max_time_s=1.0), q={"angle": 1.0})


def test_evaluate_sets_what_a_baseline_needs():
    """evaluate reads the options a baseline cannot run without off its class (behind
    ``from_env`` too): a contradiction is the evaluators' one error, raised before anything runs;
    an option it runs on either way is the caller's."""
    with pytest.raises(ValueError, match="controller 'tracking-lqr' needs the env option reference='bang-bang', but "
                                         "env_kwargs sets reference='none'"):
        evaluate(TrackingLQR.from_env, "orbit", env_kwargs={"reference": "none"}, progress=False)
    kw = dict(maneuver="hold", n_modes=4, max_time_s=1.0, reference="none")
    assert evaluate(LQR.from_env, "orbit", env_kwargs=kw, progress=False).env_kwargs["reference"] == "none"
    kw.pop("reference")
    assert evaluate(TrackingLQR, "orbit", env_kwargs=kw, progress=False).env_kwargs["reference"] == "bang-bang"


def test_evaluate_bad_env_id():
    with pytest.raises(ValueError, match=r"'CartPole-v1'.*allowed.*orbit.*scole_gym/OrbitSlew-v0"):
        evaluate(None, "CartPole-v1")


# ---------------------------------------------------------------------------------------------
# evaluate with an SB3-shaped controller
# ---------------------------------------------------------------------------------------------
class _Dummy:
    """The stable-baselines3 predict signature, zero actions, and a record of the calls."""

    def __init__(self, n_act):
        self.n_act = n_act
        self.starts = []
        self.resets = 0

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        assert deterministic is True
        self.starts.append(bool(np.asarray(episode_start).ravel()[0]))
        return np.zeros(self.n_act, dtype=np.float32), state

    def reset(self):
        self.resets += 1


def test_evaluate_sb3_shaped_two_episodes():
    kw = dict(maneuver="roll20", n_modes=4, max_time_s=2.0, randomize={"initial": 1.0})
    dummy = _Dummy(5)
    res = evaluate(dummy, "scole_gym/OrbitSlew-v0", episodes=2, seed=7, env_kwargs=kw, progress=True)
    assert len(res.episodes) == 2 and [ep["seed"] for ep in res.episodes] == [7, 8]
    n = res.episodes[0]["n_steps"]
    assert n == 40 and dummy.resets == 2
    assert dummy.starts == ([True] + [False] * (n - 1)) * 2
    # different seeds, different initial states
    assert res.episodes[0]["trace"]["pointing_error_deg"][0] != res.episodes[1]["trace"]["pointing_error_deg"][0]
    for key in ("settling_time_s", "control_effort", "return", "settled_fraction"):
        assert key in res.summary
    from scole_gym.evaluation import SUMMARY_METRICS

    assert set(SUMMARY_METRICS) <= set(res.summary)  # what sweep.py may rank by exists
    assert res.summary["control_effort"] == pytest.approx(np.mean([ep["control_effort"] for ep in res.episodes]))
    assert res.env_kwargs["terminate_on_settle"] is False
    # the same seed reproduces the episode
    again = evaluate(_Dummy(5), "orbit", episodes=1, seed=8, env_kwargs=kw, progress=False)
    assert np.array_equal(again.episodes[0]["trace"]["pointing_error_deg"], res.episodes[1]["trace"]["pointing_error_deg"])


def test_evaluate_runs_the_fixed_record_past_settling():
    """terminate_on_settle=True in env_kwargs is overridden: the record runs to max_time_s."""
    kw = dict(maneuver="hold", n_modes=4, max_time_s=10.0, terminate_on_settle=True)
    ep = evaluate(LQR.from_env, "orbit", env_kwargs=kw, progress=False).episodes[0]
    assert ep["env_settled"] and ep["env_settle_time_s"] < 10.0
    assert ep["record_length_s"] == pytest.approx(10.0) and ep["n_steps"] == 200
    assert ep["settling_time_s"] < ep["env_settle_time_s"]


def test_lqr_equilibrium_setpoint_settles_the_laboratory_slew():
    """At the tilted target the upright sag (eta = 0) is not an equilibrium: regulating to zero
    never settles; regulating to the pointing equilibrium (about 2 N m of extra shuttle moment)
    settles within a few tenths of a second of the rigid bang-bang time."""
    kw = {"n_modes": 4, "maneuver": "roll20"}
    eq = evaluate(lambda env: LQR.from_env(env), "lab", env_kwargs=kw, progress=False).episodes[0]
    zero = evaluate(lambda env: LQR.from_env(env, setpoint="zero"), "lab", env_kwargs=kw, progress=False).episodes[0]
    env = LabSlewEnv(**kw)
    rigid = env.unwrapped.task.maneuver.duration
    assert eq["settling_time_s"] < rigid + 1.0
    assert zero["settling_time_s"] == float("inf") and zero["final_pointing_error_deg"] > 0.1
    c = LQR.from_env(env)
    assert np.all(np.abs(c.u_star) <= c.u_max_act)  # the setpoint is within the limits
    with pytest.raises(ValueError, match="setpoint='middle' is not allowed"):
        LQR.from_env(env, setpoint="middle")
    # the tracking LQR regulates to the same setpoint after the slew
    tr = evaluate(lambda env: TrackingLQR.from_env(env), "lab", env_kwargs=kw, progress=False).episodes[0]
    assert tr["settling_time_s"] < rigid + 1.0

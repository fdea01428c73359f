"""The lower bounds (scole_gym.bounds) and the time-optimal baseline (baselines/time_optimal.py).

Orbit roll20, dt 0.05 s, 4 modes unless a test says otherwise.  The bounds themselves and the
linearization error of their commands, with the commands that print them: ``docs/scole.md``
section 5 and ``docs/results/README.md``.
"""

import math

import numpy as np
import pytest

from baselines import LQR
from baselines.time_optimal import TimeOptimal
from scole_gym import bounds, make_model
from scole_gym.envs import OrbitSlewEnv

DT = 0.05
TOL_DEG = 0.02


@pytest.fixture(scope="module")
def model():
    return make_model("orbit", n_modes=4)


@pytest.fixture(scope="module")
def flex(model):
    return {
        act: bounds.flexible_min_time(model, "roll20", act, DT, return_command=True) for act in ("both", "shuttle")
    }


def _settling_time(times, pe):
    outside = np.flatnonzero(~(np.asarray(pe) <= TOL_DEG))
    if outside.size == 0:
        return float(times[0])
    if outside[-1] == len(pe) - 1:
        return math.inf
    return float(times[outside[-1] + 1])


@pytest.mark.parametrize("act", ["both", "shuttle"])
def test_flexible_bound_is_a_bound(model, flex, act):
    res = flex[act]
    N = res["n_steps"]
    assert res["feasible_at"] == N and res["infeasible_at"] == N - 1
    assert res["min_time_s"] == pytest.approx(N * DT)
    # one interval shorter: no actuator-bounded command exists
    ok, _ = bounds.flexible_feasible(model, "roll20", act, DT, N - 1)
    assert not ok
    # at N: every limit met, zero on the unused actuators
    u = res["command"]
    assert u.shape == (N, 5)
    assert np.all(np.abs(u) <= model.u_max * (1 + 1e-9))
    unused = [i for i in range(5) if i not in bounds.ACTUATORS[act]]
    assert np.all(u[:, unused] == 0.0)
    # ... and on the same discretized model (the envs' cached one, built independently here) it
    # brings every state to rest at the target: |x_N - target| <= 1e-9 |x_0 - target(0)|
    man = model.maneuver("roll20")
    pm = model.perturbation(man, DT, math.ceil(man.duration + 40.0) + DT, feedforward=False)
    x = np.zeros(pm.n_x)
    for k in range(N):
        x = pm.Phi[k] @ x + pm.Gamma[k] @ u[k] + pm.c[k]
    target_N = bounds.target_state(man, N * DT, pm.n_p)
    gap0 = np.linalg.norm(np.zeros(pm.n_x) - bounds.target_state(man, 0.0, pm.n_p))
    assert gap0 == pytest.approx(math.radians(20.0))
    assert np.linalg.norm(x - target_N) <= 1e-9 * gap0
    assert np.allclose(res["states"][-1], x, rtol=0, atol=1e-9 * gap0)
    assert res["residual"] <= 1e-9 * gap0


def test_flexible_bound_against_the_rigid_bounds(model, flex):
    T_bb = model.maneuver("roll20").duration
    assert bounds.rigid_min_time(model, "roll20", "shuttle") == pytest.approx(T_bb)
    assert bounds.rigid_min_time(model, "roll20", "shuttle", dt=DT) == pytest.approx(math.ceil(T_bb / DT) * DT)
    # the reflector forces give ~10x the shuttle's moment about x: a much faster slew
    assert flex["both"]["min_time_s"] < 0.5 * T_bb
    # with the shuttle alone the structure cannot beat the rigid body (by more than one interval)
    assert flex["shuttle"]["min_time_s"] >= T_bb - DT
    # rigid LP: shuttle within one interval of the bang-bang; all actuators faster, but not
    # faster than the flexible bound would allow to undercut (the flexible one has more to stop)
    rig_lp = bounds.rigid_min_time(model, "roll20", "shuttle", dt=DT, method="lp")
    assert abs(rig_lp - T_bb) <= DT
    rig_both = bounds.rigid_min_time(model, "roll20", "both", dt=DT)
    assert rig_both < T_bb
    assert rig_both <= flex["both"]["min_time_s"]
    # the reflector forces alone cannot turn the rigid body about every axis
    assert bounds.rigid_min_time(model, "roll20", "reflector", dt=DT) == math.inf
    assert not bounds.attitude_controllable(model, "reflector") and bounds.attitude_controllable(model, "both")


def test_rest_at_target_linearization_agrees(model, flex):
    """The same bound about rest at the target: within one interval of the slew linearization."""
    res = bounds.flexible_min_time(model, "roll20", "both", DT, linearization="target")
    assert abs(res["n_steps"] - flex["both"]["n_steps"]) <= 1
    assert res["residual"] <= 1e-9


def test_linearization_error_is_reported(model, flex):
    err = bounds.open_loop_error(model, "roll20", flex["both"], coast_s=2.0)
    # a fast 20 deg slew: the open-loop LP command misses on the nonlinear equations, by a
    # fraction of a degree, far beyond the tolerance -- hence the feedback
    assert TOL_DEG < err["pointing_error_end_deg"] < 2.0
    err_s = bounds.open_loop_error(model, "roll20", flex["shuttle"], coast_s=0.0)
    assert err_s["pointing_error_end_deg"] < 0.05  # close to the bang-bang reference: small


def test_lower_bounds_of_env():
    env = OrbitSlewEnv(reference="none", dynamics="perturbation", n_modes=4)
    info0 = bounds.cache_info()
    lb = bounds.lower_bounds(env)
    for key in ("rigid_min_time_s", "flexible_min_time_s", "rigid_min_time_shuttle_s"):
        assert key in lb and lb[key] > 0 and math.isfinite(lb[key])
    assert lb["actuators"] == "both" and lb["dt"] == DT
    assert lb["flexible_min_time_s"] < lb["rigid_min_time_shuttle_s"]
    hits = bounds.cache_info()["hits"]
    misses = bounds.cache_info()["misses"]
    lb2 = bounds.lower_bounds(env)
    assert lb2 == lb
    # the second call is served from the cache: one hit, nothing computed
    assert bounds.cache_info()["hits"] == hits + 1 and bounds.cache_info()["misses"] == misses
    assert misses >= info0["misses"]
    # wrapped env, shuttle actuators: the flexible bound is the rigid one within an interval
    import gymnasium as gym

    env_s = gym.wrappers.TimeLimit(OrbitSlewEnv(reference="none", actuators="shuttle", n_modes=4), 2000)
    lb_s = bounds.lower_bounds(env_s)
    assert lb_s["rigid_min_time_s"] == lb_s["rigid_min_time_shuttle_s"]
    assert lb_s["flexible_min_time_s"] >= lb_s["rigid_min_time_shuttle_continuous_s"] - DT


def test_time_optimal_needs_reference_none():
    env = OrbitSlewEnv(n_modes=4, dynamics="nonlinear")  # reference="bang-bang"
    with pytest.raises(ValueError, match="reference='none'"):
        TimeOptimal.from_env(env)


def _fly(dynamics):
    env = OrbitSlewEnv(reference="none", dynamics=dynamics, n_modes=4, terminate_on_settle=False)
    ctl = TimeOptimal.from_env(env)
    obs, info = env.reset(seed=0)
    ctl.reset()
    times, pe = [0.0], [info["pointing_error_deg"]]
    env_settled = False
    actions = []
    while True:
        a, _ = ctl.predict(obs)
        actions.append(a)
        obs, _, term, trunc, info = env.step(a)
        times.append(info["time_s"])
        pe.append(info["pointing_error_deg"])
        env_settled |= bool(info["settled"])
        assert not info["diverged"]
        if term or trunc:
            break
    assert trunc and times[-1] == pytest.approx(env.unwrapped.task.max_time_s)
    return ctl, np.array(times), np.array(pe), env_settled, np.array(actions), bounds.lower_bounds(env)


@pytest.mark.parametrize("dynamics", ["perturbation", "nonlinear"])
def test_time_optimal_slews_and_settles(dynamics):
    ctl, t, pe, env_settled, actions, lb = _fly(dynamics)
    assert np.all(np.abs(actions) <= 1.0)
    settle = _settling_time(t, pe)
    assert pe[-1] <= TOL_DEG and env_settled and math.isfinite(settle)
    # the settling time against the bounds (stdout with pytest -s)
    print(
        f"\nTimeOptimal orbit roll20 {dynamics}: settles at {settle:.2f} s; flexible bound "
        f"{lb['flexible_min_time_s']:.2f} s, its LP at {ctl.bound['margin']:.0%} of the limits "
        f"{ctl.bound['min_time_s']:.2f} s, rigid shuttle bang-bang {lb['rigid_min_time_shuttle_continuous_s']:.2f} s"
    )
    # exact-rest is stricter than the tolerance band: a controller may settle a little earlier
    assert settle >= lb["rigid_min_time_s"]
    if dynamics == "perturbation":
        # the plant is the LP's own model: it arrives at the end of the LP command
        assert settle <= ctl.bound["min_time_s"] + DT
        assert pe[ctl.n_lp] < 1e-4
    else:
        # the shooting correction: the nonlinear terminal miss falls below 0.1 scale units, the
        # feedback tracks the nonlinear prediction, and the slew settles within 1.3 x the bound
        miss = ctl.correction["terminal_miss"]
        assert miss[0] > 1.0 and miss[-1] < 0.1 and miss[-1] < miss[0] / 10
        # a faster linearization misses by less, but not by half: the env's one is kept
        (_, _, m_env), *others = ctl.relinearization
        assert others and ctl.linearization is ctl.maneuver and all(m >= 0.5 * m_env for _, _, m in others)
        assert settle <= 1.3 * lb["flexible_min_time_s"]
        assert settle <= ctl.n_lp * ctl.dt + 0.5


def test_time_optimal_relinearizes_a_large_slew_on_the_nonlinear_dynamics():
    """Orbit pitch90 on the nonlinear dynamics: the LP linearized about the env's 67 s bang-bang
    slew misses by ~1,500 scale units (~30 deg) flown open loop, and the shooting correction
    could not recover it (the slew never settled).  Relinearized about an eigen-axis slew as fast
    as the LP's own, the miss is less than half, the shooting brings it down by 100x, and the
    slew settles.  Without relinearization (roll20) the LP command is the env model's."""
    from scole_gym.evaluation import evaluate

    kw = {"maneuver": "pitch90", "dynamics": "nonlinear", "reference": "none", "n_modes": 4}
    built = []
    res = evaluate(lambda env: built.append(TimeOptimal.from_env(env)) or built[-1], "orbit", episodes=1, seed=0,
                   env_kwargs=kw, progress=False)
    ctl, ep = built[0], res.episodes[0]
    durations, n_steps, misses = zip(*ctl.relinearization)
    assert durations[0] == pytest.approx(ctl.maneuver.duration) and len(durations) >= 2
    assert ctl.linearization is not ctl.maneuver and ctl.linearization.duration < 0.5 * ctl.maneuver.duration
    assert min(misses) < 0.5 * misses[0]
    shots = ctl.correction["terminal_miss"]
    assert shots[0] == pytest.approx(min(misses)) and shots[-1] < shots[0] / 100
    assert math.isfinite(ep["settling_time_s"]) and ep["final_pointing_error_deg"] < 0.1 * TOL_DEG
    print(f"\nTimeOptimal orbit pitch90 nonlinear (4 modes): relinearization {ctl.relinearization}, "
          f"shooting {np.round(shots, 3).tolist()}, settles at {ep['settling_time_s']:.2f} s")
    # relinearize=False (on roll20, whose plan is a second's work: the 67 s pitch90 plan again
    # would double the test): no relinearization is tried, the LP is the env model's
    roll = {**kw, "maneuver": "roll20"}
    assert TimeOptimal.from_env(OrbitSlewEnv(**roll)).relinearization is not None
    plain = TimeOptimal.from_env(OrbitSlewEnv(**roll), relinearize=False)
    assert plain.linearization is plain.maneuver and plain.relinearization is None


def test_time_optimal_correction_off_and_bad_options():
    env = OrbitSlewEnv(reference="none", dynamics="nonlinear", n_modes=4)
    ctl = TimeOptimal.from_env(env, correct=False)
    assert ctl.correction is None
    pert = TimeOptimal.from_env(OrbitSlewEnv(reference="none", n_modes=4))
    assert pert.correction is None  # the perturbation plant is the LP's own model
    np.testing.assert_array_equal(ctl.u_lp, pert.u_lp)
    with pytest.raises(ValueError, match="max_iterations"):
        TimeOptimal.from_env(env, max_iterations=0)
    for bad in (0.0, -1.0, math.nan, True):
        with pytest.raises(ValueError, match="tolerance"):
            TimeOptimal.from_env(env, tolerance=bad)


def test_lab_bound_leaves_modes_above_nyquist_free_and_time_optimal_settles():
    """The laboratory article (10 modes, dt 0.02 s) has modes above the 25 Hz Nyquist frequency,
    one at 100.8 Hz (2.02 periods per interval: a held input barely reaches it), which made
    "every state at rest" infeasible at any horizon.  Left free, the bound exists; TimeOptimal
    ends its LP at the LQR's pointing equilibrium and holds it against gravity."""
    from scole_gym.envs import LabSlewEnv
    from scole_gym.evaluation import evaluate

    m = make_model("lab", n_modes=10)
    rows, free = bounds.constrained_states(m, 0.02)
    assert np.all(m.modal_frequencies_hz[free] > 25.0) and np.all(np.delete(m.modal_frequencies_hz, free) <= 25.0)
    assert len(rows) == 6 + 2 * m.dynamics.n_p - 2 * len(free)
    r = bounds.flexible_min_time(m, "roll20", "both", 0.02)
    assert math.isfinite(r["min_time_s"]) and r["free_modes"] == tuple(free)
    assert not bounds.flexible_feasible(m, "roll20", "both", 0.02, r["infeasible_at"])[0]
    assert r["min_time_s"] >= bounds.rigid_min_time(m, "roll20", "both", dt=0.02) - 1e-9
    kw = {"reference": "none", "n_modes": 10}
    res = evaluate(lambda env: TimeOptimal.from_env(env), "lab", episodes=1, seed=0, env_kwargs=kw, progress=False)
    ep = res.episodes[0]
    assert math.isfinite(ep["settling_time_s"]) and ep["final_pointing_error_deg"] < 0.1 * TOL_DEG
    lqr = evaluate(lambda env: LQR.from_env(env), "lab", episodes=1, seed=0, env_kwargs=kw, progress=False).episodes[0]
    assert ep["settling_time_s"] < lqr["settling_time_s"]
    ctl = TimeOptimal.from_env(LabSlewEnv(**kw))
    assert np.any(ctl.u_star != 0)  # the holding command against gravity


class _Pattern:
    """A stand-in LP whose feasibility in N is a given set (counts the LPs solved)."""

    def __init__(self, feasible, n_max):
        self.feasible, self.max_steps, self.calls = feasible, n_max, []

    def solve(self, N, limit):
        self.calls.append(N)
        ok = self.feasible(N)
        return ok, (np.zeros((N, 5)) if ok else None), {"status": 0 if ok else 2}


@pytest.mark.parametrize(
    "feasible, start, want",
    [
        (lambda N: 7 <= N <= 12 or N >= 30, 3, 7),  # an island below an infeasible stretch
        (lambda N: N >= 9, 15, 9),  # the start is already feasible: downward first
        (lambda N: N >= 250, 20, 250),  # far above the start: the doubling stage
        (lambda N: N >= 0, 5, 0),
        (lambda N: False, 5, None),  # nowhere within the horizon
    ],
)
def test_first_feasible_finds_the_smallest_horizon_without_monotonicity(feasible, start, want):
    prob = _Pattern(feasible, n_max=400)
    N, u, info, below = bounds._first_feasible(prob, np.ones(5), start, fine_until=2 * start)
    assert N == want
    if want is None:
        assert u is None and prob.max_steps in prob.calls
    else:
        assert u.shape == (want, 5) and info["status"] == 0
        assert want == 0 or (below["status"] == 2 and (want - 1) in prob.calls)
    assert len(prob.calls) == len(set(prob.calls)) and len(prob.calls) < 40  # no LP solved twice
    if want == 7:  # a bisection from a guess above the island misses it (what the bound did before)
        assert bounds._first_feasible(_Pattern(feasible, 400), np.ones(5), 20, fine_until=0)[0] == 30


def test_lab_pitch90_bound_is_found_below_an_infeasible_bang_bang_horizon():
    """The laboratory pitch90 (all actuators, 10 modes, dt 0.02 s) is feasible at 13.26 s but not
    at the 27.2 s of the bang-bang slew (in the model linearized about that slower slew, gravity
    on the tilting article is countered on top of the slew's moments): the search from the rigid
    bound finds it, where a bisection from the bang-bang time found nothing for 20 minutes."""
    m = make_model("lab", n_modes=10)
    r = bounds.flexible_min_time(m, "pitch90", "both", 0.02)
    assert r["n_steps"] == 663 and r["residual"] < 1e-9
    assert r["min_time_s"] >= bounds.rigid_min_time(m, "pitch90", "both", dt=0.02)
    assert not bounds.flexible_feasible(m, "pitch90", "both", 0.02, r["infeasible_at"])[0]
    n_bang_bang = math.ceil(m.maneuver("pitch90").duration / 0.02)
    assert not bounds.flexible_feasible(m, "pitch90", "both", 0.02, n_bang_bang)[0]

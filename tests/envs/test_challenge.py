"""The ``challenge`` option (scole_gym.envs.challenge): each single challenge does what it says,
the same seed gives the same draws in the single, vector and batched envs, bad specs raise, and
no challenge (or an empty one) steps as before."""

import copy
import math
import pickle

import numpy as np
import pytest

import scole_gym  # noqa: F401  (registers the ids)
from scole_gym.envs import LabSlewEnv, OrbitSlewEnv, OrbitSlewVectorEnv
from scole_gym.envs.challenge import CHALLENGE_KEYS, TIERS, check_challenge
from scole_gym.envs.fast_step import FastStepper
from scole_gym.envs.slew import BatchedStepper

FAST = dict(n_modes=4, max_time_s=4.0)
QUIET = dict(observation="sensors", sensor_noise={"gyro": 0.0, "accel": 0.0, "los": 0.0})


def _state(env):
    return env.unwrapped.task.current()[0][0].copy()


def _actions(n, n_act, seed=0, amp=1.0):
    return np.random.default_rng(seed).uniform(-amp, amp, (n, n_act)).astype(np.float32)


def _run(env, actions, seed=0):
    """Observations (the reset's first), infos and states of a rollout with ``actions``."""
    obs, info = env.reset(seed=seed)
    out = {"obs": [obs], "info": [info], "x": [_state(env)]}
    for a in actions:
        obs, r, te, tr, info = env.step(a)
        out["obs"].append(obs)
        out["info"].append(info)
        out["x"].append(_state(env))
        if te or tr:
            break
    return out


def _decode(env, obs):
    """The 14 sensor readings of an observation (linear units: times the sensor scales)."""
    return obs[:14].astype(float) * env.unwrapped.observation_scale


# ---- none -------------------------------------------------------------------------------------
def test_no_challenge_keeps_the_fast_path_and_an_empty_one_steps_the_same():
    acts = _actions(40, 5)
    plain = OrbitSlewEnv(**FAST)
    slow = OrbitSlewEnv(**FAST)
    slow.stepper = BatchedStepper(slow.task)  # (kept at the reset: the batched path without a challenge)
    empty = OrbitSlewEnv(challenge={}, **FAST)
    a, b, c = _run(plain, acts), _run(empty, acts), _run(slow, acts)
    assert plain.task.challenge is None and isinstance(plain.stepper, FastStepper)
    assert isinstance(empty.stepper, BatchedStepper)
    for x, y, z in zip(a["obs"], b["obs"], c["obs"]):
        np.testing.assert_allclose(x, y, rtol=1e-6, atol=1e-7)  # (the fast path: to the rounding)
        np.testing.assert_array_equal(y, z)
    for x, y in zip(b["x"], c["x"]):
        np.testing.assert_array_equal(x, y)
    # the sensors (the batched path either way): bit for bit
    c = _run(OrbitSlewEnv(observation="sensors", **FAST), acts)
    d = _run(OrbitSlewEnv(observation="sensors", challenge={}, **FAST), acts)
    for x, y in zip(c["obs"], d["obs"]):
        np.testing.assert_array_equal(x, y)


# ---- delays -----------------------------------------------------------------------------------
@pytest.mark.parametrize("d", [1, 3])
@pytest.mark.parametrize("dynamics", ["perturbation", "nonlinear"])
def test_an_action_impulse_shows_in_the_state_exactly_d_steps_later(d, dynamics):
    n = 8
    zero = np.zeros((n, 5), np.float32)
    impulse = zero.copy()
    impulse[0, 1] = 0.5  # pitch moment (roll20's reference torque is about x)
    kw = dict(FAST, dynamics=dynamics, challenge={"action_delay": d})
    a = _run(OrbitSlewEnv(**kw), impulse)
    b = _run(OrbitSlewEnv(**kw), zero)
    for k in range(d + 1):  # the states after steps 1..d are the unforced ones
        np.testing.assert_array_equal(a["x"][k], b["x"][k])
    assert not np.allclose(a["x"][d + 1], b["x"][d + 1], rtol=0, atol=1e-12)
    fb = [info["feedback"][1] for info in a["info"][1:]]
    u_max = OrbitSlewEnv(**FAST).task.u_max
    assert fb[d] == pytest.approx(0.5 * u_max[1], rel=1e-12) and not any(fb[:d]) and not any(fb[d + 1 :])


def test_an_observation_delay_shows_the_measured_entries_d_steps_late():
    d, acts = 2, _actions(15, 5)
    env = OrbitSlewEnv(challenge={"observation_delay": d}, **FAST)
    late, now = _run(env, acts), _run(OrbitSlewEnv(challenge={}, **FAST), acts)
    m = env.task.problem.time_index
    for k, obs in enumerate(late["obs"]):
        np.testing.assert_array_equal(obs[:m], now["obs"][max(k - d, 0)][:m])
        np.testing.assert_array_equal(obs[m:], now["obs"][k][m:])  # the time entries are the current ones
    for k in range(1, len(acts)):  # the state itself is not delayed
        np.testing.assert_array_equal(late["x"][k], now["x"][k])


# ---- actuators --------------------------------------------------------------------------------
@pytest.mark.parametrize("reference", ["none", "bang-bang"])
def test_a_rate_limit_holds_at_every_step(reference):
    """With reference "none" on the applied command itself; with "bang-bang" on the feedback
    before the saturation (which stays as it is: the saturated feedback is that command within
    the step's bounds)."""
    rate = {"torque": 0.5, "force": 2.0}  # of the limit per second
    env = OrbitSlewEnv(reference=reference, challenge={"rate_limit": rate}, **FAST)
    task = env.task
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    cmds, pre = [np.zeros(5)], [np.zeros(5)]
    for _ in range(60):
        k = int(task.sim.k[0])
        info = env.step(rng.uniform(-1, 1, 5).astype(np.float32))[4]
        pre.append(task.challenge._rate_prev[0].copy())
        np.testing.assert_array_equal(info["feedback"], np.clip(pre[-1], task.tables.du_lo[0][k], task.tables.du_hi[0][k]))
        cmds.append(info["command"] if reference == "none" else pre[-1])
    step = np.r_[np.full(3, rate["torque"]), np.full(2, rate["force"])] * task.u_max * task.dt
    du = np.abs(np.diff(np.stack(cmds), axis=0))
    assert np.all(du <= step * (1 + 1e-12)), (du / step).max(axis=0)
    assert np.any(du >= step * (1 - 1e-9), axis=0).all()  # the limit is reached on every axis


def test_a_first_order_lag_of_the_stated_bandwidth():
    f, c = 2.0, float(np.float32(0.3))
    env = OrbitSlewEnv(reference="none", challenge={"lag_hz": f}, **FAST)
    out = _run(env, np.full((20, 5), c, np.float32))
    task = env.task
    k = np.arange(1, 21)
    want = c * task.u_max * (1.0 - np.exp(-2 * math.pi * f * task.dt * k))[:, None]
    got = np.stack([info["command"] for info in out["info"][1:]])
    np.testing.assert_allclose(got, want, rtol=1e-12)


def test_quantization_and_dead_band():
    q, b = 0.01, 0.05
    env = OrbitSlewEnv(reference="none", challenge={"quantization": q, "dead_band": b}, **FAST)
    acts = _actions(40, 5, amp=0.2)
    out = _run(env, acts)
    u_max = env.task.u_max
    for a, info in zip(acts, out["info"][1:]):
        u = info["command"]
        n = u / (q * u_max)
        np.testing.assert_allclose(n, np.rint(n), atol=1e-9)  # multiples of the quantum
        small = np.abs(a) < b
        assert np.all(u[small] == 0.0)
        np.testing.assert_allclose(u[~small], np.rint(a[~small] / q) * q * u_max[~small], rtol=1e-6)


# ---- sensing ----------------------------------------------------------------------------------
def test_a_bias_is_constant_within_an_episode_and_differs_across_seeds():
    bias = {"gyro": 1e-4, "accel": 1e-3, "los": 1e-4}
    acts = np.zeros((30, 5), np.float32)
    env = OrbitSlewEnv(challenge={"bias": bias}, **FAST, **QUIET)
    clean = OrbitSlewEnv(**FAST, **QUIET)
    diffs = {}
    for seed in (1, 2):
        a, b = _run(env, acts, seed), _run(clean, acts, seed)
        drawn = env.task.challenge.bias[0].copy()
        y = np.stack([_decode(clean, y) for y in b["obs"]])
        d = np.stack([_decode(env, x) for x in a["obs"]]) - y
        scale = np.repeat([bias["gyro"], bias["accel"], bias["los"]], [6, 6, 2])
        # (to the float32 rounding of the observation: ~1e-6 of a reading)
        assert np.all(np.abs(d - drawn) <= 1e-5 * (np.abs(y) + np.abs(drawn)) + 1e-9 * scale), np.abs(d - drawn).max(axis=0)
        assert np.all(np.abs(drawn) > 0) and np.all(np.abs(drawn) < 6 * scale)
        diffs[seed] = drawn
    assert not np.allclose(diffs[1], diffs[2])


@pytest.mark.parametrize("kind", ["stuck", "dropped"])
def test_a_stuck_reading_repeats_and_a_dropped_one_reads_zero(kind):
    n = 4
    acts = _actions(150, 5, amp=0.3)
    kw = dict(FAST, max_time_s=10.0, **QUIET)
    env = OrbitSlewEnv(challenge={kind: {"probability": 0.05, "steps": n}}, **kw)
    a, b = _run(env, acts), _run(OrbitSlewEnv(**kw), acts)
    faults = 0
    for k in range(len(a["obs"])):
        got, clean, prev = a["obs"][k], b["obs"][k], a["obs"][k - 1] if k else None
        for lo, hi in ((0, 3), (3, 6), (6, 9), (9, 12), (12, 14)):
            if np.array_equal(got[lo:hi], clean[lo:hi]):
                continue
            faults += 1
            if kind == "stuck":
                assert k > 0  # the first observation cannot be stuck (there is no reading before it)
                np.testing.assert_array_equal(got[lo:hi], prev[lo:hi])  # it repeats
            else:
                assert np.all(got[lo:hi] == 0.0)
    assert faults >= n  # (about 150 x 5 x 0.05 x n / (1 + 0.05 n) of them)


def test_the_los_sensor_quantization():
    q = 2e-5
    env = OrbitSlewEnv(challenge={"los_quantization": q}, **FAST, **QUIET)
    clean = OrbitSlewEnv(**FAST, **QUIET)
    acts = _actions(30, 5, amp=0.01)
    a, b = _run(env, acts), _run(clean, acts)
    levels = set()
    for x, y in zip(a["obs"], b["obs"]):
        los, want = _decode(env, x)[12:], _decode(clean, y)[12:]
        tol = 1e-6 * np.abs(want) + 1e-12  # (the float32 observation's rounding)
        assert np.all(np.abs(los / q - np.rint(los / q)) <= tol / q), los / q  # multiples of q
        assert np.all(np.abs(los - want) <= q / 2 + tol)  # the nearest one
        np.testing.assert_array_equal(x[:12], y[:12])  # the other readings as they were
        levels.update(np.rint(los / q).tolist())
    assert len(levels) > 3


def test_sensing_needs_the_sensor_observation():
    with pytest.raises(ValueError, match=r"challenge\['bias'\].*observation='sensors'"):
        OrbitSlewEnv(challenge={"bias": {"gyro": 1e-6}})
    # a tier leaves its sensing out on the state observation
    assert set(check_challenge("hard", "state")) == set(TIERS["hard"]) - {"bias", "dropped", "stuck", "los_quantization"}


# ---- disturbance ------------------------------------------------------------------------------
def test_a_constant_disturbance_is_a_shuttle_torque_constant_per_episode():
    a_frac = 1e-4
    env = OrbitSlewEnv(reference="none", challenge={"disturbance": {"torque": a_frac}}, **FAST)
    env.reset(seed=3)
    d = env.task.challenge._dist_const[0].copy()
    assert np.linalg.norm(d) == pytest.approx(a_frac * env.task.u_max[0], rel=1e-12)
    out = _run(env, np.zeros((30, 5), np.float32), seed=3)
    assert np.all(np.stack([i["command"] for i in out["info"]]) == 0.0)  # not part of the command
    # the same motion as the clean env commanding that torque
    push = np.zeros(5)
    push[:3] = d / env.task.u_max[:3]
    ref = _run(OrbitSlewEnv(reference="none", **FAST), np.tile(push.astype(np.float64), (30, 1)), seed=3)
    for x, y in zip(out["x"], ref["x"]):
        np.testing.assert_allclose(x, y, rtol=1e-6, atol=1e-12 * np.abs(y).max())
    assert np.abs(out["x"][-1][:3]).max() > 0
    env.reset(seed=4)
    assert not np.allclose(env.task.challenge._dist_const[0], d)


def test_disturbance_noise_is_white_of_the_stated_size():
    s = 1e-4
    env = OrbitSlewEnv(challenge={"disturbance": {"torque": 0.0, "noise": s}}, maneuver="hold", max_time_s=60.0, n_modes=4)
    env.reset(seed=0)
    draws = []
    for _ in range(400):
        env.step(np.zeros(5, np.float32))
        draws.append(env.task.challenge.disturbance[0].copy())
    draws = np.stack(draws)
    assert np.all(draws[:, 3:] == 0.0)
    std = draws[:, :3].std(axis=0) / (s * env.task.u_max[:3])
    assert np.all(np.abs(std - 1.0) < 0.15), std
    assert abs(np.corrcoef(draws[1:, 0], draws[:-1, 0])[0, 1]) < 0.15


# ---- the structural-load cost -----------------------------------------------------------------
def test_the_root_moment_of_a_static_case_is_that_of_the_statics():
    """In the laboratory at rest the mast carries the reflector's weight at its offset: the cost's
    root moment is that moment (the mast's own weight acts along it), and the torsion zero."""
    env = LabSlewEnv(n_modes=6, challenge={"loads": True})
    _, info = env.reset(seed=0)
    p = env.model.params
    r = np.array([0.0, 0.0, -p.mast_length]) + p.reflector_offset  # the reflector c.m. from the root
    weight = p.reflector_mass * np.array([0.0, 0.0, -p.gravity])
    moment = np.cross(r, weight)
    assert moment[2] == 0.0 and np.hypot(moment[0], moment[1]) > 50.0
    loads = info["structural_loads"]
    assert loads[0] == pytest.approx(np.hypot(moment[0], moment[1]), rel=1e-9)
    assert loads[1] == pytest.approx(0.0, abs=1e-9 * loads[0])
    assert loads[2] < 0.01  # (at rest: the nominal slew's acceleration and the deviation's cancel)


@pytest.mark.parametrize("config", ["orbit", "lab"])
def test_the_root_rows_give_the_statics_of_a_tip_load(config):
    """The finite-element mast, clamped at the root, under a force and a torque at the
    reflector's c.m.: the rows' root moments are -(r x F) - T."""
    from scole_gym.envs.challenge import root_rows
    from scole_gym.physics import make_model

    model = make_model(config, n_modes=4)
    mm = model.full_mass_model
    p = model.params
    F, T = np.array([3.0, -2.0, 5.0]), np.array([0.7, 0.4, -1.1])
    psi_tip = mm.tip_psi
    f = mm.reflector_phi.T @ F + psi_tip.T @ T
    q = np.linalg.solve(mm.stiffness, f)
    r = np.array([0.0, 0.0, -p.mast_length]) + p.reflector_offset
    np.testing.assert_allclose(root_rows(model) @ q, -(np.cross(r, F) + T), rtol=1e-7, atol=1e-9)


def test_the_cost_counts_the_limits_exceeded_at_every_step():
    lim = {"bending_nm": 3e3, "torsion_nm": 400.0, "accel_ms2": 0.5}
    env = OrbitSlewEnv(n_modes=6, challenge={"loads": lim})
    out = _run(env, np.zeros((400, 5), np.float32))
    limits = np.array([lim["bending_nm"], lim["torsion_nm"], lim["accel_ms2"]])
    costs = []
    for info in out["info"]:
        assert info["cost"] == float(np.sum(info["structural_loads"] > limits))
        costs.append(info["cost"])
    assert max(costs) >= 2 and min(costs) == 0.0
    # the defaults hold the ideal slew
    env = OrbitSlewEnv(n_modes=6, challenge={"loads": True})
    assert all(info["cost"] == 0.0 for info in _run(env, np.zeros((400, 5), np.float32))["info"])
    assert "cost" not in OrbitSlewEnv(**FAST).reset(seed=0)[1]


def test_the_vector_env_gives_the_single_envs_cost():
    kw = dict(n_modes=3, max_time_s=1.0, control_dt=0.1, challenge={"loads": {"bending_nm": 1e3}, "action_delay": 1})
    venv = OrbitSlewVectorEnv(num_envs=2, **kw)
    singles = [OrbitSlewEnv(**kw) for _ in range(2)]
    venv.reset(seed=3)
    for i, e in enumerate(singles):
        e.reset(seed=3 + i)
    rng = np.random.default_rng(2)
    done, resets = [False, False], 0
    for _ in range(25):  # across autoresets: a reset's step has no cost, as no reward
        act = rng.uniform(-1, 1, (2, 5)).astype(np.float32)
        _, _, _, _, vinfo = venv.step(act)
        for i, e in enumerate(singles):
            if done[i]:
                info, cost, te, tr = e.reset()[1], 0.0, False, False
                resets += 1
            else:
                _, _, te, tr, info = e.step(act[i])
                cost = info["cost"]
            done[i] = te or tr
            assert vinfo["cost"][i] == cost
            np.testing.assert_allclose(vinfo["structural_loads"][i], info["structural_loads"], rtol=1e-9)
    assert resets >= 2


@pytest.mark.parametrize("config, drift", [("orbit", False), ("lab", False), ("orbit", True)])
def test_the_load_tables_give_the_root_rows_and_the_accelerometers_acceleration(config, drift):
    """The cost's loads from its tables (one gathered product a step) equal their definition:
    the root rows of the elastic coordinates, and the reflector accelerometer's noise-free
    reading of the model's accelerations plus the nominal slew's (the sensor model's path), on
    every copy, each on its maneuver and structure, at steps of their own, with a disturbance
    in the input, and on a reset's rows."""
    from scole_gym.envs import LabSlewVectorEnv
    from scole_gym.envs.measure import measure

    cls = OrbitSlewVectorEnv if config == "orbit" else LabSlewVectorEnv
    man = {"axis": "random", "angle_deg": [5, 20], "n": 3}
    structure = {"stiffness": 0.1, "mass": 0.1, "n_variants": 2}
    challenge = {"loads": True, "disturbance": {"torque": 1e-2, "noise": 1e-2}}
    if drift:  # (a stiffness drift: each copy switches along its chain of structures)
        challenge["structure"] = {**structure, "drift": 0.05, "drift_steps": 4}
    venv = cls(num_envs=6, n_modes=3, max_time_s=1.0, maneuver=man, randomize=None if drift else structure,
               challenge=challenge)
    venv.reset(seed=4)
    task = venv.task
    ch = task.challenge
    rng = np.random.default_rng(0)
    checked = 0
    for step in range(40):
        act = rng.uniform(-1, 1, (6, 5)).astype(np.float32)
        if step in (3, 9):  # copies reset at steps of their own (the autoreset's path)
            task.step(act, reset=np.array([step % 6, 5]), rngs=venv._rngs)
        else:
            venv.step(act)
        if step % 7:
            continue
        x = measure(task, np.broadcast_to(task.last_du, (6, 5)).copy(), update=False)["x"]  # (the copies' states)
        t = task.k * task.dt
        tables = ch._load_tables(task)
        assert tables is not None
        L, acc = ch._loads_of_sensors(task, x, t)
        want = np.concatenate([acc, L], axis=1)
        for rows in (None, np.array([4, 1])):
            got = ch._table_product(task, tables, x if rows is None else x[rows], rows)
            ref = want if rows is None else want[rows]
            for part in (slice(0, 3), slice(3, 6)):
                np.testing.assert_allclose(got[:, part], ref[:, part], rtol=1e-9, atol=1e-9 * np.abs(ref[:, part]).max())
        checked += 1
    assert checked == 6 and len(np.unique(task.m_idx)) > 1 and len(np.unique(task.variant)) > 1
    assert len(np.unique(task.k)) > 1


def test_the_loads_in_the_batchs_product_equal_the_gathered_ones(monkeypatch):
    """A batch of FUSED_LOADS_MIN_COPIES copies or more gets its loads and its LOS vectors from
    the perturbation batch's product (their rows fused into the maps', ``SlewTask._fused_rows``):
    the same loads and pointing errors (so rewards) as the gathered products to the rounding of
    the products, the same cost, and the state, observations and flags bit for bit, across resets
    at steps of their own, copies on structures and maneuvers of their own and their switches
    along a drift's chain."""
    import scole_gym.envs.task as task_module

    man = {"axis": "random", "angle_deg": [5, 20], "n": 2}
    challenge = {"loads": {"bending_nm": 60.0, "torsion_nm": 5.0, "accel_ms2": 0.05},
                 "disturbance": {"torque": 1e-2, "noise": 1e-2}, "lag_hz": 5.0, "quantization": 1e-3}
    challenge["structure"] = {"stiffness": 0.1, "mass": 0.1, "n_variants": 1, "drift": 0.05, "drift_steps": 3}
    kw = dict(num_envs=8, n_modes=3, max_time_s=1.0, control_dt=0.1, maneuver=man, challenge=challenge)
    envs = []
    for least in (10**9, 1):  # the gathered product, then the fused one
        monkeypatch.setattr(task_module, "FUSED_LOADS_MIN_COPIES", least)
        env = OrbitSlewVectorEnv(**kw)
        env.reset(seed=7)
        env.task.perturbation_batch()  # (made now, under this least)
        envs.append(env)
    rng = np.random.default_rng(3)
    costs = 0
    for step in range(120):
        act = rng.uniform(-1, 1, (8, 5)).astype(np.float32)
        if step in (5, 17, 30):  # copies reset at steps of their own (the autoreset's path)
            ma, mb = (e.task.step(act, reset=np.array([step % 8, 3]), rngs=e._rngs) for e in envs)
            np.testing.assert_array_equal(ma["x"], mb["x"])
            np.testing.assert_allclose(mb["pointing_error_deg"], ma["pointing_error_deg"], rtol=1e-9, atol=1e-12)
            np.testing.assert_allclose(mb["structural_loads"], ma["structural_loads"], rtol=1e-9,
                                       atol=1e-12 * np.abs(ma["structural_loads"]).max())
            continue
        (oa, ra, ta, tra, ia), (ob, rb, tb, trb, ib) = (e.step(act) for e in envs)
        if step == 0:
            assert envs[0].task.p_batch.extra_out is None and envs[1].task.p_batch.extra_out is not None
        for a, b in ((oa, ob), (ta, tb), (tra, trb), (envs[0].task.sim.x, envs[1].task.sim.x)):
            np.testing.assert_array_equal(a, b)
        np.testing.assert_allclose(rb, ra, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(ib["pointing_error_deg"], ia["pointing_error_deg"], rtol=1e-9, atol=1e-12)
        la, lb = ia["structural_loads"], ib["structural_loads"]
        np.testing.assert_allclose(lb, la, rtol=1e-9, atol=1e-12 * np.abs(la).max())
        np.testing.assert_array_equal(ib["cost"], ia["cost"])
        costs += int(np.count_nonzero(ia["cost"]))
    task = envs[1].task
    assert costs > 0 and len(np.unique(task.k)) > 1 and len(np.unique(task.variant)) > 1


def test_the_evaluator_totals_the_cost_per_episode():
    from scole_gym.evaluation import evaluate

    class Zero:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.zeros(5, np.float32), state

    kw = dict(n_modes=4, max_time_s=12.0, challenge={"loads": {"bending_nm": 3e3, "torsion_nm": 400.0}})
    r = evaluate(Zero(), "orbit", episodes=2, seed=0, env_kwargs=kw, progress=False)
    env = OrbitSlewEnv(terminate_on_settle=False, **kw)
    totals = []
    for seed in (0, 1):
        out = _run(env, np.zeros((10_000, 5), np.float32), seed)
        totals.append(sum(info["cost"] for info in out["info"][1:]))
    assert [ep["total_cost"] for ep in r.episodes] == totals and totals[0] > 0
    assert r.summary["total_cost"] == pytest.approx(np.mean(totals))
    assert "total_cost" not in evaluate(Zero(), "orbit", env_kwargs=dict(n_modes=4, max_time_s=2.0), progress=False).summary


# ---- one generator: the same draws in every env ---------------------------------------------
#: the hard tier with the structural challenge: variants drawn per episode and a drift's chain
#: (3 segments of the 10-step record), its sign drawn per episode
HARD_STRUCTURE = {**TIERS["hard"], "structure": {"stiffness": 0.2, "mass": 0.1, "n_variants": 2, "drift": 0.3,
                                                 "drift_steps": 3, "drift_sign": "random"}}


@pytest.mark.parametrize("challenge", ["hard", HARD_STRUCTURE], ids=["hard", "hard+structure"])
@pytest.mark.parametrize("dynamics", ["perturbation", "nonlinear"])
def test_the_same_seed_gives_the_same_draws_in_the_single_and_vector_envs(dynamics, challenge):
    """To the rounding of a batch's products (a batch of 3 and one of 1 may take other BLAS
    kernels on another machine; a draw taken otherwise would differ by far more)."""
    kw = dict(n_modes=3, max_time_s=1.0, control_dt=0.1, challenge=challenge, observation="sensors",
              randomize={"initial": 1.0}, dynamics=dynamics)
    tol = (1e-6, 1e-7) if dynamics == "perturbation" else (1e-5, 1e-6)

    def same(a, b):
        np.testing.assert_allclose(a, b, rtol=tol[0], atol=tol[1])
    n = 3
    venv = OrbitSlewVectorEnv(num_envs=n, **kw)
    singles = [OrbitSlewEnv(**kw) for _ in range(n)]
    vo, _ = venv.reset(seed=10)
    so = [e.reset(seed=10 + i)[0] for i, e in enumerate(singles)]
    same(vo, np.stack(so))
    rng = np.random.default_rng(0)
    done = [False] * n
    resets = 0
    for _ in range(35):  # three episodes a copy: the draws across autoresets
        act = rng.uniform(-1, 1, (n, 5)).astype(np.float32)
        vo, vr, vte, vtr, _ = venv.step(act)
        for i, e in enumerate(singles):
            if done[i]:
                o, _ = e.reset()
                r, te, tr = 0.0, False, False
                resets += 1
            else:
                o, r, te, tr, _ = e.step(act[i])
            done[i] = te or tr
            same(vo[i], o)
            rel = 1e-9 if dynamics == "perturbation" else 1e-6  # (a batch's rounding)
            assert vr[i] == pytest.approx(r, rel=rel) and (vte[i], vtr[i]) == (te, tr)
        for i, e in enumerate(singles):
            np.testing.assert_array_equal(venv.task.challenge.bias[i], e.task.challenge.bias[0])
            assert venv.task.variant[i] == e.task.variant[0]  # (the structure, its drift's sign and its segment)
            assert venv.task.drift_signs[i] == e.task.drift_signs[0]
    assert resets >= 2 * n
    if challenge is not HARD_STRUCTURE:
        return
    assert len(venv.task.sims) == 18  # the nominal and 2 variants, each a chain of 3 for each sign
    picked = {int(e.task.variant[0]) // 3 for e in singles} | {int(v) // 3 for v in venv.task.variant}
    assert len(picked) > 1


@pytest.mark.parametrize("challenge", ["hard", HARD_STRUCTURE], ids=["hard", "hard+structure"])
def test_the_same_seed_gives_the_same_draws_in_the_batched_env(challenge):
    pytest.importorskip("stable_baselines3")
    import gymnasium as gym

    from agents.batched import BatchedVecEnv

    kw = dict(n_modes=3, max_time_s=1.0, control_dt=0.1, challenge=challenge, observation="sensors")
    n = 2
    venv = BatchedVecEnv("scole_gym/OrbitSlew-v0", n, kw)
    venv.seed(5)
    obs = venv.reset()
    from scole_gym.wrappers import AsinhObservation

    singles = [AsinhObservation(gym.make("scole_gym/OrbitSlew-v0", **kw)) for _ in range(n)]  # (the batched env's default transform)
    so = [e.reset(seed=5 + i)[0] for i, e in enumerate(singles)]
    close = lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-7)  # noqa: E731 (batches of 2 and 1: their rounding)
    close(obs, np.stack(so))
    rng = np.random.default_rng(1)
    for _ in range(25):
        act = rng.uniform(-1, 1, (n, 5)).astype(np.float32)
        obs, rew, done, infos = venv.step(act)
        for i, e in enumerate(singles):
            o, r, te, tr, _ = e.step(act[i])
            assert done[i] == (te or tr)
            if te or tr:
                close(infos[i]["terminal_observation"], o)
                o, _ = e.reset()
            close(obs[i], o)


def test_a_copy_and_a_pickle_step_as_the_original():
    env = OrbitSlewEnv(challenge="hard", observation="sensors", **FAST)
    acts = _actions(30, 5)
    env.reset(seed=2)
    for a in acts[:10]:
        env.step(a)
    twins = [copy.deepcopy(env), pickle.loads(pickle.dumps(env))]
    for a in acts[10:]:
        want = env.step(a)[0]
        for t in twins:
            np.testing.assert_array_equal(t.step(a)[0], want)


def test_every_tier_on_both_configs_passes_the_env_checkers():
    from gymnasium.utils.env_checker import check_env

    sb3 = pytest.importorskip("stable_baselines3.common.env_checker")
    for cls in (OrbitSlewEnv, LabSlewEnv):
        for tier in TIERS:
            for observation in ("sensors", "state"):
                env = cls(challenge=tier, observation=observation, n_modes=3, max_time_s=1.0)
                check_env(env, skip_render_check=True)
                sb3.check_env(env, warn=True)
        check_env(cls(challenge={"loads": True}, n_modes=3, max_time_s=1.0), skip_render_check=True)


# ---- validation -------------------------------------------------------------------------------
@pytest.mark.parametrize("spec, match", [
    ("extreme", r"challenge='extreme' is not allowed; allowed: None, one of \['easy', 'medium', 'hard'\]"),
    (3, r"challenge=3 is not allowed"),
    ({"delay": 1}, r"challenge key='delay' is not allowed; allowed: \['action_delay'"),
    ({"action_delay": -1}, r"challenge\['action_delay'\]=-1 is not allowed; allowed: an integer in \[0, 1000\]"),
    ({"observation_delay": 1.5}, r"challenge\['observation_delay'\]=1.5 is not allowed"),
    ({"rate_limit": 0}, r"challenge\['rate_limit'\]=0 is not allowed; allowed: a finite number > 0"),
    ({"rate_limit": {"moment": 1}}, r"challenge\['rate_limit'\] key='moment' is not allowed; allowed: \['torque', 'force'\]"),
    ({"lag_hz": float("nan")}, r"challenge\['lag_hz'\]=nan is not allowed"),
    ({"quantization": 2.0}, r"challenge\['quantization'\]=2.0 is not allowed; allowed: a fraction of the limit in \(0, 1\]"),
    ({"dead_band": 1.0}, r"challenge\['dead_band'\]=1.0 is not allowed"),
    ({"disturbance": {"torque": -1}}, r"challenge\['disturbance'\]\['torque'\]=-1 is not allowed"),
    ({"disturbance": 1e-4}, r"challenge\['disturbance'\]=0.0001 is not allowed; allowed: a dict with keys \['torque', 'noise'\]"),
    ({"bias": {"gyro": -1e-6}}, r"challenge\['bias'\]\['gyro'\]=-1e-06 is not allowed"),
    ({"bias": {"mag": 1}}, r"challenge\['bias'\] key='mag' is not allowed; allowed: \['gyro', 'accel', 'los'\]"),
    ({"dropped": {"probability": 0.1}}, r"challenge\['dropped'\]=.* 'steps' required"),
    ({"stuck": {"probability": 1.5, "steps": 2}}, r"challenge\['stuck'\]\['probability'\]=1.5 is not allowed"),
    ({"stuck": {"probability": 0.5, "steps": 0}}, r"challenge\['stuck'\]\['steps'\]=0 is not allowed"),
    ({"los_quantization": 0.0}, r"challenge\['los_quantization'\]=0.0 is not allowed"),
    ({"loads": 1}, r"challenge\['loads'\]=1 is not allowed; allowed: True, False or a dict of limits"),
    ({"loads": {"bending": 1}}, r"challenge\['loads'\] key='bending' is not allowed; allowed: \['bending_nm'"),
    ({"loads": {"torsion_nm": -1.0}}, r"challenge\['loads'\]\['torsion_nm'\]=-1.0 is not allowed"),
])
def test_bad_challenges_raise_naming_the_value(spec, match):
    with pytest.raises(ValueError, match=match):
        OrbitSlewEnv(challenge=spec, observation="sensors", n_modes=3)
    with pytest.raises(ValueError, match=match):
        OrbitSlewVectorEnv(num_envs=2, challenge=spec, observation="sensors", n_modes=3)


def test_the_tiers_are_valid_and_use_only_known_keys():
    for name, spec in TIERS.items():
        assert set(spec) <= set(CHALLENGE_KEYS)
        assert check_challenge(name, "sensors") == check_challenge(spec, "sensors")


@pytest.mark.parametrize("n", [64, 8], ids=["fused", "gathered"])
def test_a_blown_up_copy_exceeds_every_load_limit(n):
    """A copy whose state is finite but huge (1e308: its products overflow) is over every load
    limit, cost 3, whether its loads come from the batch's fused product (64 copies or more) or
    from the gathered one; the others' cost is unchanged by it."""
    env = OrbitSlewVectorEnv(num_envs=n, dynamics="perturbation", n_modes=3, maneuver="roll20", challenge={"loads": True},
                             randomize={"initial": 1.0, "stiffness": 0.1, "n_variants": 2})
    env.reset(seed=0)
    a = np.zeros((n, 5), np.float32)
    for _ in range(3):
        env.step(a)
    env.task.sims[0].x[5] = 1e308
    _, _, _, _, info = env.step(a)
    assert info["cost"][5] == 3
    assert np.delete(info["cost"], 5).max() == 0

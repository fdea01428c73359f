"""A continuous maneuver distribution on the nonlinear dynamics (``"n": "continuous"``).

Each reset draws a fresh axis and angle from the episode's own generator and makes the copy's
per-maneuver tables for it; the episode length, the reward's reference time and the divergence
angle come from the distribution's bounds (its longest slew), whatever the draw.  Cheap: 4 modes,
short records.
"""

import math

import gymnasium as gym
import numpy as np
import pytest

import scole_gym  # noqa: F401  (registers the ids)
from scole_gym.envs import LabSlewEnv, LabSlewVectorEnv, OrbitSlewEnv, OrbitSlewVectorEnv
from scole_gym.envs.maneuvers import draw_maneuver, longest_slew, maneuver_set, pair_of_info
from scole_gym.envs.problem import EXTRA_TIME_S

LO, HI = 5.0, 12.0
CONT = {"axis": "random", "angle_deg": [LO, HI], "n": "continuous"}
KW = dict(dynamics="nonlinear", n_modes=4, maneuver=CONT)
ENVS = {"orbit": (OrbitSlewEnv, OrbitSlewVectorEnv), "lab": (LabSlewEnv, LabSlewVectorEnv)}


def _flight(env, seed, steps, act_seed=0):
    rng = np.random.default_rng(act_seed)
    obs, info = env.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        obs, r, te, tr, info = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        out.append(np.append(obs, r))
        if te or tr:
            break
    return env.unwrapped.task.problem.maneuver, pair_of_info(info["maneuver"]), out


def test_same_seed_same_maneuver_and_flight():
    env, other = OrbitSlewEnv(**KW), OrbitSlewEnv(**KW)
    m1, i1, f1 = _flight(env, 7, 60)
    _flight(env, 8, 5)  # another episode between: the draw is the seed's, not the env's history
    m2, i2, f2 = _flight(env, 7, 60)
    m3, i3, f3 = _flight(other, 7, 60)
    assert i1 == i2 == i3
    for a, b, c in zip(f1, f2, f3):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)
    # the episode's problem is the drawn maneuver's
    np.testing.assert_allclose(m1.axis, i1[0], atol=1e-15)
    assert math.isclose(math.degrees(m1.angle), i1[1], rel_tol=1e-12)
    assert _flight(env, 9, 0)[1] != i1


@pytest.mark.parametrize("axis", ["random", [1.0, 2.0, 0.5]])
def test_draws_cover_the_bounds(axis):
    env = OrbitSlewEnv(**{**KW, "maneuver": {"axis": axis, "angle_deg": [LO, HI], "n": "continuous"}})
    infos = [pair_of_info(env.reset(seed=s)[1]["maneuver"]) for s in range(40)]
    axes = np.array([a for a, _ in infos])
    angles = np.array([t for _, t in infos])
    np.testing.assert_allclose(np.linalg.norm(axes, axis=1), 1.0, atol=1e-12)
    assert np.all((angles >= LO) & (angles <= HI))
    assert len(set(angles.tolist())) == 40 and angles.max() - angles.min() > 0.6 * (HI - LO)
    if axis == "random":
        assert len({tuple(np.round(a, 9)) for a in axes}) == 40
        assert np.all(np.abs(axes.mean(axis=0)) < 0.4)  # spread over the sphere
    else:
        np.testing.assert_allclose(axes, np.tile(np.array(axis) / np.linalg.norm(axis), (40, 1)), atol=1e-12)


@pytest.mark.parametrize("config", ["orbit", "lab"])
def test_episode_length_and_reward_scale_fixed_by_the_bounds(config):
    env = ENVS[config][0](**KW)
    task = env.unwrapped.task
    model = task.nominal_model
    ms = maneuver_set(CONT)
    longest = model.maneuver(longest_slew(model, ms))
    fixed = (task.max_time_s, task.max_steps, task.t_ref, task.diverge_deg, task.reward)
    assert task.max_time_s == math.ceil(longest.duration + EXTRA_TIME_S[config])
    assert task.t_ref == max(longest.duration, 5.0 / model.modal_frequencies_hz[0])
    assert task.diverge_deg == HI + 30.0
    durations = []
    for s in range(6):
        env.reset(seed=s)
        assert (task.max_time_s, task.max_steps, task.t_ref, task.diverge_deg, task.reward) == fixed
        assert task.problem.max_time_s == fixed[0] and task.problem.C0_table.shape[0] == task.max_steps + 1
        durations.append(task.problem.maneuver.duration)
    assert len(set(durations)) == 6
    # the bound: no draw of many is longer than the longest slew found
    rng = np.random.default_rng(0)
    draws = [model.maneuver(draw_maneuver(ms, rng)).duration for _ in range(3000)]
    assert max(draws) <= longest.duration * (1 + 1e-9)
    assert max(draws) > 0.98 * longest.duration


@pytest.mark.parametrize("config", ["orbit", "lab"])
def test_batch_copies_draw_their_own_and_match_the_single_env(config):
    """Every copy of a vector env draws its own maneuver and flies what the single env with its
    seed flies (1e-8 relative), over a whole episode and into the next (autoreset draws again)."""
    single_cls, vec_cls = ENVS[config]
    kw = {**KW, "max_time_s": {"orbit": 14.0, "lab": 6.0}[config]}  # (past some copies' bang-bang switch)
    n = 3
    venv = vec_cls(num_envs=n, **kw)
    singles = [single_cls(**kw) for _ in range(n)]
    _, vinfo = venv.reset(seed=20)
    infos = [e.reset(seed=20 + i)[1] for i, e in enumerate(singles)]
    task = venv.task
    for i in range(n):
        assert (tuple(vinfo["maneuver"]["axis"][i]), vinfo["maneuver"]["angle_deg"][i]) == pair_of_info(infos[i]["maneuver"])
    assert len({pair_of_info(inf["maneuver"]) for inf in infos}) == n
    np.testing.assert_array_equal(vinfo["maneuver"]["index"], np.full(n, -1))  # no library
    assert [inf["maneuver"]["index"] for inf in infos] == [-1] * n
    rng = np.random.default_rng(3)
    done = [False] * n
    draws = [set() for _ in range(n)]
    for step in range(task.max_steps + 3):
        act = rng.uniform(-1, 1, (n, venv.single_action_space.shape[0])).astype(np.float32)
        vo, vr, vte, vtr, vi = venv.step(act)
        for i, e in enumerate(singles):
            if done[i]:
                o, inf = e.reset()
                r = 0.0
                te = tr = False
            else:
                o, r, te, tr, inf = e.step(act[i])
            done[i] = te or tr
            draws[i].add(pair_of_info(inf["maneuver"]))
            assert (tuple(vi["maneuver"]["axis"][i]), vi["maneuver"]["angle_deg"][i]) == pair_of_info(inf["maneuver"])
            xs, xv = e.unwrapped.task.sim.x[0], task.sim.x[i]
            assert np.abs(xv - xs).max() <= 1e-8 * np.abs(xs).max(), (step, i)
            np.testing.assert_allclose(vo[i], o, rtol=1e-5, atol=1e-6)
            assert math.isclose(vr[i], r, rel_tol=1e-6, abs_tol=1e-9)
    assert all(len(d) == 2 for d in draws)  # each copy flew two maneuvers: its first and its autoreset's


def test_make_vec_and_batched_vec_env():
    from agents.batched import BatchedVecEnv

    n = 4
    direct = OrbitSlewVectorEnv(num_envs=n, **KW)
    made = gym.make_vec("scole_gym/OrbitSlew-v0", num_envs=n, vectorization_mode="vector_entry_point", **KW)
    _, a = direct.reset(seed=5)
    _, b = made.reset(seed=5)
    np.testing.assert_array_equal(a["maneuver"]["axis"], b["maneuver"]["axis"])
    np.testing.assert_array_equal(a["maneuver"]["angle_deg"], b["maneuver"]["angle_deg"])
    assert len(set(a["maneuver"]["angle_deg"].tolist())) == n
    batched = BatchedVecEnv("scole_gym/OrbitSlew-v0", n, KW)
    batched.seed(5)
    obs = batched.reset()
    np.testing.assert_array_equal(batched.task.tables.angles_deg, a["maneuver"]["angle_deg"])
    for _ in range(3):
        obs, r, d, _ = batched.step(np.zeros((n, 5), np.float32))
    assert np.all(np.isfinite(obs))


def test_bad_specs_refused_by_name():
    with pytest.raises(ValueError, match=r"maneuver=.*'continuous'.*dynamics='nonlinear' only.*perturbation"):
        OrbitSlewEnv(maneuver=CONT, dynamics="perturbation", n_modes=4)
    with pytest.raises(ValueError, match=r"maneuver seed=3 .*no 'seed' with n='continuous'"):
        maneuver_set({**CONT, "seed": 3})
    with pytest.raises(ValueError, match=r"maneuver n='continous' .*or 'continuous'"):
        maneuver_set({**CONT, "n": "continous"})
    with pytest.raises(ValueError, match=r"more than one maneuver"):
        maneuver_set({"axis": [1, 0, 0], "angle_deg": 10, "n": "continuous"})
    with pytest.raises(ValueError, match=r"angle_deg=\[12, 5\].*reversed"):
        maneuver_set({**CONT, "angle_deg": [12, 5]})
    from scole_gym.physics import Maneuver  # noqa: F401

    model = OrbitSlewEnv(n_modes=4).model
    with pytest.raises(ValueError, match=r"reference=.*a Maneuver reference flies one maneuver"):
        OrbitSlewEnv(maneuver=CONT, dynamics="nonlinear", n_modes=4, reference=model.maneuver("roll20", authority=0.8))


def test_tracking_lqr_from_env_flies_the_drawn_maneuver_as_the_fixed_one():
    from baselines import TrackingLQR
    from scole_gym.evaluation import settling_time

    def fly(env):
        ctrl = TrackingLQR.from_env(env)
        obs, info = env.unwrapped._last_reset
        t, pe = [info["time_s"]], [info["pointing_error_deg"]]
        while True:
            act, _ = ctrl.predict(obs, deterministic=True)
            obs, r, te, tr, info = env.step(act)
            t.append(info["time_s"])
            pe.append(info["pointing_error_deg"])
            if te or tr:
                break
        return settling_time(np.array(t), np.array(pe)), np.array(pe)

    kw = {**KW, "terminate_on_settle": False, "maneuver": {"axis": "random", "angle_deg": [5, 8], "n": "continuous"}}
    env = OrbitSlewEnv(**kw)
    env._last_reset = env.reset(seed=2)
    drawn = pair_of_info(env._last_reset[1]["maneuver"])
    ts_c, pe_c = fly(env)
    fixed = OrbitSlewEnv(**{**kw, "maneuver": drawn, "max_time_s": env.max_time_s})
    fixed._last_reset = fixed.reset(seed=2)
    assert fixed.unwrapped.task.max_steps == env.unwrapped.task.max_steps
    ts_f, pe_f = fly(fixed)
    assert math.isfinite(ts_c) and ts_c < env.max_time_s - 5.0
    assert abs(ts_c - ts_f) <= env.control_dt
    np.testing.assert_allclose(pe_c, pe_f, rtol=1e-6, atol=1e-9)


def test_evaluate_plans_each_episode_for_its_draw():
    """evaluate() builds the baseline for each episode's drawn maneuver: episode 1 (seed 4) is
    what the fixed maneuver it drew gives with the same record (a controller kept from episode 0
    would fly it otherwise)."""
    from baselines import TrackingLQR
    from scole_gym.evaluation import evaluate

    kw = {**KW, "max_time_s": 12.0, "maneuver": {"axis": "random", "angle_deg": [5, 8], "n": "continuous"}}
    res = evaluate(TrackingLQR, "orbit", episodes=2, seed=3, env_kwargs=kw, progress=False)
    m = [ep["maneuver"] for ep in res.episodes]
    assert m[0] != m[1]
    fixed = evaluate(TrackingLQR, "orbit", episodes=1, seed=4, env_kwargs={**kw, "maneuver": m[1]}, progress=False)
    a, b = res.episodes[1], fixed.episodes[0]
    env = OrbitSlewEnv(**kw)
    assert [pair_of_info(env.reset(seed=s)[1]["maneuver"]) for s in (3, 4)] == m
    # the same flight (a class given as the controller is a builder too: it once passed for a ready
    # controller, having ``predict``, and was built before the first reset, for another maneuver)
    assert a["settling_time_s"] == pytest.approx(b["settling_time_s"], abs=0.05 + 1e-9, nan_ok=True)
    np.testing.assert_allclose(a["trace"]["pointing_error_deg"], b["trace"]["pointing_error_deg"], rtol=1e-9, atol=1e-12)


def test_sensors_and_loads_of_copies_on_their_own_maneuvers_and_structures():
    """The sensor readings and the load cost of a batch whose copies fly drawn maneuvers on
    structures of their own (one vectorized reading a structure) equal each copy's readings by
    its own problem (its target table) and structure, ``sensor_readings`` copy by copy, and the
    cost's acceleration the accelerometer's plus each copy's own nominal slew's."""
    from scole_gym.envs.observation import sensors
    from scole_gym.envs.sensors import sensor_readings
    from scole_gym.envs.structural_loads import nominal_acceleration

    n = 5
    venv = OrbitSlewVectorEnv(num_envs=n, dynamics="nonlinear", n_modes=3, maneuver=CONT, observation="sensors",
                              max_time_s=4.0, randomize={"initial": 1.0, "stiffness": 0.1, "n_variants": 2},
                              challenge={"loads": True})
    venv.reset(seed=4)
    rng = np.random.default_rng(1)
    for _ in range(30):  # (into the slews: the nominal rates and accelerations are not zero)
        venv.step(rng.uniform(-1, 1, (n, 5)).astype(np.float32))
    task = venv.task
    assert len(set(task.variant.tolist())) > 1 and len({p.maneuver.angle for p in task.problems}) == n
    x = np.stack([task.sims[v].deviation()[i] for i, v in enumerate(task.variant)])
    t = task.k * task.dt
    y = sensors(task, x, t, None)
    du = task.challenge.applied(task.last_du)
    for i in range(n):
        v = int(task.variant[i])
        wdot = task.sims[v].accelerations(du)[i : i + 1]
        one = sensor_readings(task.problems[int(task.m_idx[i])], x[i : i + 1], wdot, t[i : i + 1], model=task.models[v])
        np.testing.assert_allclose(y[i], one[0], rtol=1e-12, atol=1e-12 * np.abs(one).max())
    acc = nominal_acceleration(task, task.m_idx, t)
    for i in range(n):
        man = task.problems[int(task.m_idx[i])].maneuver
        w, wd = man.omega(t[i]), man.omega_dot(t[i])
        r = task.nominal_model.dynamics.los_base - task.nominal_model.dynamics.S0 / task.nominal_model.dynamics.m
        np.testing.assert_array_equal(acc[i], np.cross(wd, r) + np.cross(w, np.cross(w, r)))
    assert np.abs(acc).max() > 1e-6

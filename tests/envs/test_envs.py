"""Gymnasium contract of the SCOLE environments."""

import subprocess
import sys

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import scole_gym  # noqa: F401  (registers the ids)
from scole_gym.envs import LabSlewEnv, LabSlewVectorEnv, OrbitSlewEnv, OrbitSlewVectorEnv
from scole_gym.envs.fast_step import FastStepper
from scole_gym.envs.slew import BatchedStepper
from scole_gym.envs.task import TOLERANCE_DEG
from scole_gym.wrappers import asinh_observation

ENVS = {"orbit": (OrbitSlewEnv, OrbitSlewVectorEnv), "lab": (LabSlewEnv, LabSlewVectorEnv)}
FAST = dict(n_modes=4, max_time_s=6.0)


@pytest.mark.parametrize("config", ["orbit", "lab"])
@pytest.mark.parametrize("dynamics", ["perturbation", "nonlinear"])
@pytest.mark.parametrize("observation", ["state", "sensors"])
def test_env_checkers_pass(config, dynamics, observation):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = ENVS[config][0](dynamics=dynamics, observation=observation, **FAST)
    gym_check_env(env, skip_render_check=True)
    sb3_check_env(env, warn=True)


def test_make_by_id_in_a_fresh_interpreter():
    code = (
        "import gymnasium as gym, numpy as np\n"
        "env = gym.make('scole_gym:scole_gym/OrbitSlew-v0', n_modes=4)\n"
        "obs, info = env.reset(seed=0)\n"
        "obs, r, te, tr, info = env.step(env.action_space.sample())\n"
        "venv = gym.make_vec('scole_gym:scole_gym/LabSlew-v0', num_envs=3, vectorization_mode='vector_entry_point', n_modes=3)\n"
        "o, _ = venv.reset(seed=1)\n"
        "assert o.shape == (3, venv.single_observation_space.shape[0])\n"
        "print('OK', type(venv).__name__)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "OK LabSlewVectorEnv" in out.stdout


def _rollout(env, seed, n, action_seed=0):
    rng = np.random.default_rng(action_seed)
    obs, info = env.reset(seed=seed)
    out = [obs]
    for _ in range(n):
        obs, r, te, tr, info = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        out.append(np.r_[obs, r, info["pointing_error_deg"]])
        if te or tr:
            break
    return out


def test_seeded_determinism_and_no_global_rng():
    np.random.seed(1234)
    state = np.random.get_state()
    env = OrbitSlewEnv(randomize={"initial": 2.0, "stiffness": 0.1, "n_variants": 2}, **FAST)
    a = _rollout(env, seed=7, n=30)
    b = _rollout(OrbitSlewEnv(randomize={"initial": 2.0, "stiffness": 0.1, "n_variants": 2}, **FAST), seed=7, n=30)
    c = _rollout(env, seed=8, n=30)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    assert not np.allclose(a[0], c[0])
    after = np.random.get_state()
    assert after[0] == state[0] and np.array_equal(after[1], state[1]) and after[2:] == state[2:]


@pytest.mark.parametrize("config, dynamics", [("orbit", "perturbation"), ("lab", "perturbation"), ("orbit", "nonlinear")])
def test_batched_equals_single(config, dynamics):
    kw = dict(n_modes=3, max_time_s=1.0, randomize={"initial": 3.0}, dynamics=dynamics, control_dt=0.1)
    n = 3
    single_cls, vec_cls = ENVS[config]
    venv = vec_cls(num_envs=n, **kw)
    singles = [single_cls(**kw) for _ in range(n)]
    rng = np.random.default_rng(0)
    vo, _ = venv.reset(seed=10)
    so = [e.reset(seed=10 + i)[0] for i, e in enumerate(singles)]
    np.testing.assert_allclose(vo, np.stack(so), rtol=1e-6, atol=1e-7)
    done = [False] * n
    n_truncated = 0
    for step in range(25):  # crosses the time limit, so autoreset happens
        act = rng.uniform(-1.2, 1.2, (n, venv.single_action_space.shape[0])).astype(np.float32)
        vo, vr, vte, vtr, vinfo = venv.step(act)
        for i, e in enumerate(singles):
            if done[i]:  # NEXT_STEP autoreset: this step resets copy i, its action is ignored
                o, info = e.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, info = e.step(act[i])
            done[i] = te or tr
            np.testing.assert_allclose(vo[i], o, rtol=1e-6, atol=1e-7)
            assert vr[i] == pytest.approx(r, rel=1e-9, abs=1e-12)
            assert (vte[i], vtr[i]) == (te, tr)
            assert vinfo["pointing_error_deg"][i] == pytest.approx(info["pointing_error_deg"], rel=1e-9)
        n_truncated += int(np.sum(vtr))
    assert n_truncated == 2 * n  # the limit was reached twice per copy: autoreset was exercised


@pytest.mark.parametrize(
    "config, dynamics, reference, maneuver",
    [("orbit", "perturbation", "bang-bang", "roll20"), ("lab", "perturbation", "bang-bang", "roll20"),
     ("orbit", "perturbation", "none", "roll20"), ("lab", "perturbation", "none", "roll20"),
     ("orbit", "nonlinear", "bang-bang", "roll20"), ("lab", "nonlinear", "none", "roll20"),
     ("lab", "perturbation", "bang-bang", "hold")],
)
def test_single_env_fast_path_equals_the_batched_path(config, dynamics, reference, maneuver):
    """The single env's scalar step (FastStepper) returns what the batched path
    (step + measure + observe) does: observation, reward, flags and every info entry, over a
    whole episode with saturating actions, through a reset (whose record the fast path makes
    too); the info arrays are the caller's.
    (The laboratory hold's maps are the same at every step: the fast path keeps one copy.)"""
    kw = dict(n_modes=3, max_time_s=1.5, control_dt=0.05, randomize={"initial": 3.0}, dynamics=dynamics,
              reference=reference, maneuver=maneuver)
    fast, slow = ENVS[config][0](**kw), ENVS[config][0](**kw)
    slow.stepper = BatchedStepper(slow.task)  # the batched path
    rng = np.random.default_rng(3)
    kept = []

    def same_info(fi, si):
        assert set(fi) == set(si)
        for key in ("pointing_error_deg", "elastic_energy_j", "time_s"):
            assert fi[key] == pytest.approx(si[key], rel=1e-9, abs=1e-15), key
        assert (fi["settled"], fi["diverged"]) == (si["settled"], si["diverged"])
        for key in ("command", "feedback"):
            np.testing.assert_allclose(fi[key], si[key], rtol=1e-12, atol=1e-9 * np.abs(si[key]).max())
        for key, value in si["reward_components"].items():
            assert fi["reward_components"][key] == pytest.approx(value, rel=1e-9, abs=1e-15), key

    # the first episode stops after an odd number of steps: the second reset finds the fused
    # simulator's other buffer current
    for episode, n_steps in enumerate((7, 40)):
        if episode and fast.task.sim.is_linear:
            assert fast.task.sim.fused.cur == 1
        fo, fi = fast.reset(seed=20 + episode)
        so, si = slow.reset(seed=20 + episode)
        assert fo.dtype == np.float32 and fo.shape == so.shape
        np.testing.assert_allclose(fo, so, rtol=1e-6, atol=1e-7)
        same_info(fi, si)  # the reset's record, by the fast path too
        for _ in range(n_steps):
            act = rng.uniform(-1.5, 1.5, fast.action_space.shape).astype(np.float32)
            fo, fr, fte, ftr, fi = fast.step(act)
            so, sr, ste, s_tr, si = slow.step(act)
            assert fo.dtype == np.float32 and fo.shape == so.shape
            np.testing.assert_allclose(fo, so, rtol=1e-6, atol=1e-7)
            assert fr == pytest.approx(sr, rel=1e-9, abs=1e-12)
            assert (fte, ftr) == (ste, s_tr)
            same_info(fi, si)
            kept.append((fi["feedback"], fi["feedback"].copy(), fi["command"], fi["command"].copy()))
            if fte or ftr:
                break
    # later steps and resets did not write into arrays already handed out
    for fb, fb0, cmd, cmd0 in kept:
        np.testing.assert_array_equal(fb, fb0)
        np.testing.assert_array_equal(cmd, cmd0)
    assert isinstance(fast.stepper, FastStepper) and isinstance(slow.stepper, BatchedStepper)
    if maneuver == "hold" and config == "lab":
        assert len(fast.task.sim.fused.Gs[0]) == 1 < fast.task.max_steps


def test_initial_only_randomization_builds_no_variants_and_keeps_the_draws():
    """randomize={"initial": s} alone builds no structural variants (they would all be the
    nominal), but each reset still draws the variant index first: the same streams as before."""
    env = OrbitSlewEnv(randomize={"initial": 2.0}, n_modes=3)
    env.reset(seed=11)
    assert len(env.task.sims) == 1 and isinstance(env.stepper, FastStepper)
    rng = np.random.default_rng(11)  # what gymnasium seeds np_random with
    for _ in range(3):
        assert 0 <= rng.integers(5) < 5  # the variant draw (n_variants 4 + the nominal)
        want = 2.0 * env.task.state_scale * rng.uniform(-1, 1, env.task.sim.n_x)
        np.testing.assert_array_equal(env.task.sim.x[0], want)
        env.reset()


def test_truncation_at_the_time_limit():
    env = OrbitSlewEnv(n_modes=3, max_time_s=2.0, control_dt=0.1)
    env.reset(seed=0)
    for k in range(1, 21):
        obs, r, te, tr, info = env.step(np.zeros(5, np.float32))
        assert not te
        assert tr == (k == 20)
    assert info["time_s"] == pytest.approx(2.0)
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.zeros(5, np.float32))


def test_termination_on_settling_with_bonus():
    env = OrbitSlewEnv(maneuver="hold", n_modes=3, max_time_s=30.0)
    env.task.initial_deviation = lambda rng, fraction=1.0, maneuver=0: np.zeros(env.task.sim.n_x)  # start settled
    env.reset(seed=0)
    dwell = env.task.dwell_steps
    for k in range(1, dwell + 1):
        obs, r, te, tr, info = env.step(np.zeros(5, np.float32))
        assert te == (k == dwell)
    assert info["settled"] and info["pointing_error_deg"] <= TOLERANCE_DEG
    assert info["reward_components"]["settle_bonus"] == pytest.approx(1.0)


def test_divergence_terminates_with_penalty():
    env = OrbitSlewEnv(reference="none", n_modes=3, actuators="shuttle")
    env.reset(seed=0)
    for _ in range(2000):
        obs, r, te, tr, info = env.step(np.array([-1.0, 0.0, 0.0], np.float32))  # away from the target
        if te or tr:
            break
    assert te and info["diverged"] and not info["settled"]
    assert info["pointing_error_deg"] > env.task.diverge_deg
    assert info["reward_components"]["diverge_penalty"] == pytest.approx(-10.0)
    assert np.all(np.isfinite(obs)) and np.isfinite(r)


def test_actions_are_clipped_scaled_and_saturated():
    env = OrbitSlewEnv(n_modes=3)
    env.reset(seed=0)
    u_max = env.model.u_max
    obs, r, te, tr, info = env.step(np.array([5.0, -5.0, 0.5, 2.0, -0.25], np.float32))
    assert np.all(np.abs(info["command"]) <= u_max * (1 + 1e-12))
    # during the bang-bang the x moment is saturated by the reference: no positive x feedback left
    assert info["command"][0] == pytest.approx(u_max[0])
    np.testing.assert_allclose(info["feedback"][3:], [u_max[3], -0.25 * u_max[4]])
    env2 = OrbitSlewEnv(n_modes=3, reference="none", actuators="reflector")
    env2.reset(seed=0)
    *_, info2 = env2.step(np.array([0.5, -2.0], np.float32))
    np.testing.assert_allclose(info2["command"], [0, 0, 0, 0.5 * u_max[3], -u_max[4]])


@pytest.mark.parametrize(
    "action, match",
    [
        (np.array([np.nan, 0, 0, 0, 0]), "action must be finite"),
        (np.array([np.inf, 0, 0, 0, 0]), "action must be finite"),
        (np.zeros(4), r"action has shape \(4,\); expected \(5,\)"),
    ],
)
def test_bad_actions_raise(action, match):
    env = OrbitSlewEnv(n_modes=3)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)
    # nothing was lost: the env still steps from where it was
    obs, r, te, tr, info = env.step(np.zeros(5))
    assert info["time_s"] == pytest.approx(env.control_dt)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"maneuver": "yaw45"}, r"maneuver='yaw45' is not allowed; allowed: \['hold', 'pitch90', 'roll20'"),
        ({"maneuver": ([0, 0, 0], 10)}, "maneuver="),
        ({"dynamics": "exact"}, r"dynamics='exact' is not allowed; allowed: \['perturbation', 'nonlinear'\]"),
        ({"reference": "lqr"}, r"reference='lqr' is not allowed; allowed: \['bang-bang', 'none'"),
        ({"actuators": "thrusters"}, r"actuators='thrusters' is not allowed; allowed: \['both', 'shuttle', 'reflector'\]"),
        ({"observation": "camera"}, r"observation='camera' is not allowed; allowed: \['state', 'sensors'\]"),
        ({"n_modes": 0}, r"n_modes=0 is not allowed"),
        ({"control_dt": -0.1}, r"control_dt=-0.1 is not allowed; allowed: a finite number > 0"),
        ({"max_time_s": float("nan")}, r"max_time_s=nan is not allowed"),
        ({"randomize": {"stifness": 0.1}}, r"randomize key='stifness' is not allowed"),
        ({"randomize": {"damping": 2.0}}, r"randomize\['damping'\]=2.0 is not allowed"),
        ({"reward_weights": {"speed": 1.0}}, r"reward_weights key='speed' is not allowed"),
        ({"sensor_noise": {"gyro": -1.0}}, r"sensor_noise\['gyro'\]=-1.0 is not allowed"),
        ({"render_mode": "ascii"}, r"render_mode='ascii' is not allowed"),
    ],
)
def test_bad_options_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        OrbitSlewEnv(**kwargs)


def test_observation_layout_and_scale():
    env = OrbitSlewEnv(n_modes=6)
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.float32 and obs.shape == (6 + 2 * 6 + 2,)
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(400):
        obs, r, te, tr, info = env.step(rng.uniform(-0.2, 0.2, 5).astype(np.float32))
        assert env.observation_space.contains(obs)
        worst = max(worst, np.abs(asinh_observation(obs)).max())  # (in the learners' default asinh units)
        for key in ("pointing_error_deg", "elastic_energy_j", "settled", "time_s", "command", "reward_components"):
            assert key in info
        assert r == pytest.approx(sum(info["reward_components"].values()))
    assert 0.05 < worst < 2.0  # order one, not saturated


def test_render_rgb_array_frame():
    env = OrbitSlewEnv(n_modes=4, render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(40):
        env.step(np.zeros(5, np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 3  # not blank
    lab = LabSlewEnv(n_modes=3, render_mode="rgb_array")
    lab.reset(seed=0)
    assert lab.render().shape == frame.shape


def test_render_human_mode_runs_headless():
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    env = OrbitSlewEnv(n_modes=3, max_time_s=0.2, render_mode="human")
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.zeros(5, np.float32))
    assert env._window is not None
    env.close()
    assert env._window is None


def test_reference_none_observation_is_the_error_relative_to_the_target():
    """reference="none": the observation's attitude is the rotation from the target attitude,
    its rates absolute (the task's per-step tables against the maneuver's own formulas)."""
    import gymnasium as gym

    from scole_gym.physics.rotation import rotvec_from_dcm, rotvec_to_dcm

    env = gym.make("scole_gym/OrbitSlew-v0", reference="none", randomize={"initial": 2.0})
    task = env.unwrapped.task
    env.reset(seed=4)
    rng = np.random.default_rng(0)
    man, n_p = task.maneuver, task.nominal_model.dynamics.n_p
    C_tgt = man.dcm(man.duration + 1.0)
    for _ in range(40):
        obs, *_ = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        x = task.sim.x[0]
        t = task.sim.k[0] * task.dt
        want = x.copy()
        want[:3] = -rotvec_from_dcm(rotvec_to_dcm(x[:3]) @ man.dcm(t) @ C_tgt.T)
        want[3 + n_p : 6 + n_p] += man.omega(t)
        z = obs[: len(x)].astype(np.float64) * task.state_scale  # (linear units)
        np.testing.assert_allclose(z, want, rtol=2e-6, atol=1e-9 * task.state_scale.max())
        got_batched = task.relative_to_target(x[None, :].copy(), np.array([t]))[0]
        np.testing.assert_allclose(got_batched, want, rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize("path", ["fast", "batched", "vector", "agents-batched"])
def test_every_step_takes_the_episode_s_end_from_step_end(path, monkeypatch):
    """The single env's fast and batched steps, the vector env and agents.batched.BatchedVecEnv
    all take their flags from scole_gym.envs.reward.step_end, the one definition: with it made
    to end every episode at step 3 (a time limit of 3), each path truncates there (their own
    limit is 120 steps)."""
    from scole_gym.envs import fast_step, measure, reward

    def three_steps(unsettled, newly, diverged, k, max_steps, terminate_on_settle):
        return reward.step_end(unsettled, newly, diverged, k, 3, terminate_on_settle)

    monkeypatch.setattr(fast_step, "step_end", three_steps)
    monkeypatch.setattr(measure, "step_end", three_steps)
    kw = dict(n_modes=3, max_time_s=6.0)
    if path in ("fast", "batched"):
        env = OrbitSlewEnv(**kw)
        if path == "batched":
            env.stepper = BatchedStepper(env.task)
        env.reset(seed=0)
        assert env.max_episode_steps == 120
        flags = [env.step(np.zeros(5, np.float32))[2:4] for _ in range(3)]
        assert flags == [(False, False), (False, False), (False, True)]
        assert isinstance(env.stepper, FastStepper if path == "fast" else BatchedStepper)
        return
    if path == "vector":
        venv = OrbitSlewVectorEnv(num_envs=2, **kw)
        venv.reset(seed=0)
        for k in (1, 2, 3):
            _, _, te, tr, _ = venv.step(np.zeros((2, 5), np.float32))
            np.testing.assert_array_equal(tr, [k == 3] * 2)
            assert not te.any()
        return
    from agents.batched import BatchedVecEnv

    venv = BatchedVecEnv("scole_gym/OrbitSlew-v0", 2, kw, observation_transform="linear")
    venv.reset()
    for k in (1, 2, 3):
        venv.step_async(np.zeros((2, 5), np.float32))
        _, _, done, infos = venv.step_wait()
        np.testing.assert_array_equal(done, [k == 3] * 2)
    assert all(info["TimeLimit.truncated"] for info in infos)

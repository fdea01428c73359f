"""agents.batched.BatchedVecEnv against SB3's DummyVecEnv of Monitor-wrapped single environments.

The reference is the training env that ``vec_env: dummy`` builds (``agents.factory.make_env`` with
``monitor=True``: ``gym.make`` plus the residual wrapper when the set has one); both are seeded the
same way and get the same actions, and everything SB3 reads must be equal: observations,
rewards, dones, ``terminal_observation``, ``TimeLimit.truncated`` and the ``episode`` statistics
(return and length; ``t`` is wall-clock time), observations and rewards to float32 rounding (see
``_close``).  Records are short (3-6 s) so that episodes end, by truncation, by settling and by
divergence, within a few hundred steps.  With a residual base (LQR, TrackingLQR, TimeOptimal) the
batched env runs the base on the whole batch (``Baseline.commands``), the single envs row by row.
"""

import numpy as np
import pytest

import scole_gym  # noqa: F401  (registers the ids)

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from agents.batched import BatchedVecEnv
from agents.factory import make_env, make_vec_env
from scole_gym.wrappers import asinh_observation

ENV_ID = "scole_gym/OrbitSlew-v0"
HOLD = {"maneuver": "hold", "n_modes": 4, "max_time_s": 4.0}


def _dummy(env_kwargs, residual, n):
    return DummyVecEnv([lambda: make_env(ENV_ID, env_kwargs, residual, monitor=True) for _ in range(n)])


def _actions(rng, n, n_act, steps, amp, push=None):
    """Uniform actions in [-amp, amp]; copies in ``push`` get +1 on every actuator (they diverge)."""
    acts = rng.uniform(-amp, amp, (steps, n, n_act)).astype(np.float32)
    for i in push or ():
        acts[:, i] = 1.0
    return acts


def _close(actual, desired, msg):
    """Equal to float32 rounding: the single env steps through a fused map (one product for
    the state and its outputs) whose float64 rounding differs from the batched map's by ~1e-15
    relative.  Now and then that moves a float32 observation by one unit in its last place
    (6e-8 relative), and a residual base feeds that back into the state: differences of a few
    1e-9 in observations of order 0.01-1 (one tolerance is 1e-3).  Dones, episode lengths and
    truncation flags are compared exactly."""
    np.testing.assert_allclose(actual, desired, rtol=1e-6, atol=1e-7, err_msg=msg)


def _compare(env_kwargs, residual, n=3, steps=200, seed=11, amp=0.3, push=None):
    """Step both vec envs with the same actions; assert equality; return the episode ends seen
    as a dict of counts (truncated, settled, diverged)."""
    dummy, batched = _dummy(env_kwargs, residual, n), BatchedVecEnv(ENV_ID, n, env_kwargs, residual)
    assert batched.num_envs == dummy.num_envs == n
    assert batched.observation_space == dummy.observation_space
    assert batched.action_space == dummy.action_space
    dummy.seed(seed)
    batched.seed(seed)
    np.testing.assert_array_equal(batched.reset(), dummy.reset())
    acts = _actions(np.random.default_rng(seed), n, dummy.action_space.shape[0], steps, amp, push)
    ends = {"truncated": 0, "settled": 0, "diverged": 0}
    for t in range(steps):
        od, rd, dd, infd = dummy.step(acts[t])
        ob, rb, db, infb = batched.step(acts[t])
        assert ob.dtype == od.dtype == np.float32
        _close(ob, od, f"observations at step {t}")
        _close(rb, rd, f"rewards at step {t}")
        np.testing.assert_array_equal(db, dd, err_msg=f"dones at step {t}")
        for i in np.flatnonzero(dd):
            a, b = infd[i], infb[i]
            _close(b["terminal_observation"], a["terminal_observation"], f"terminal observation at step {t}")
            assert b["TimeLimit.truncated"] == a["TimeLimit.truncated"]
            assert b["episode"]["l"] == a["episode"]["l"]
            assert b["episode"]["r"] == pytest.approx(a["episode"]["r"], abs=2e-6)  # Monitor rounds to 6 digits
            if a["TimeLimit.truncated"]:
                ends["truncated"] += 1
                # a truncated episode ran the whole record
                assert a["episode"]["l"] == int(round(batched.task.max_time_s / batched.task.dt))
            elif np.abs(a["terminal_observation"][:-2]).max() > 0.3:  # beyond 1000 tolerances: diverged
                ends["diverged"] += 1
                assert not b["is_success"]
            else:
                ends["settled"] += 1
                assert b["is_success"]
        for i in np.flatnonzero(~dd):
            assert "terminal_observation" not in infb[i] and "episode" not in infb[i]
    dummy.close()
    batched.close()
    return ends


def test_pure_state_truncation_and_divergence():
    # copy 0 pushes every actuator to its limit and leaves the 30 deg band before the 4 s record
    # ends; the others truncate
    ends = _compare(HOLD, {"base": None, "scale": 1.0}, push=[0])
    assert ends["truncated"] >= 4 and ends["diverged"] >= 2


def test_sensors_observation_with_noise():
    # the sensor noise of every copy comes from its own generator, also after a same-step reset
    kw = {**HOLD, "observation": "sensors", "max_time_s": 3.0}
    ends = _compare(kw, {"base": None, "scale": 1.0}, steps=150, amp=0.5)
    assert ends["truncated"] >= 4


def test_randomized_initial_state_and_reduced_authority():
    kw = {"maneuver": "roll20", "n_modes": 4, "max_time_s": 3.0, "randomize": {"initial": 0.5}}
    ends = _compare(kw, {"base": None, "scale": 0.05}, n=4, steps=130)
    assert ends["truncated"] >= 8


def test_residual_base_episodes_end_by_settling():
    # the LQR base settles the ringing mast of "hold" well within 6 s: terminated, not truncated
    kw = {**HOLD, "max_time_s": 6.0}
    ends = _compare(kw, {"base": "lqr", "scale": 0.05}, steps=250, amp=0.1)
    assert ends["settled"] >= 3


def test_residual_time_optimal_base_batched():
    # the base runs on the whole batch (Baseline.commands) in BatchedVecEnv, row by row in the
    # single envs' ResidualWrapper; the copies settle (12 s, the default record: 53 s)
    kw = {"maneuver": "roll20", "n_modes": 4, "reference": "none"}
    ends = _compare(kw, {"base": "time-optimal", "scale": 0.02}, steps=260, amp=0.2)
    assert ends["settled"] >= 3


def test_residual_tracking_lqr_base_batched():
    kw = {"maneuver": "roll20", "n_modes": 4, "max_time_s": 6.0, "randomize": {"initial": 0.5}}
    ends = _compare(kw, {"base": "tracking-lqr", "scale": 0.02}, steps=250, amp=0.5)
    assert ends["truncated"] >= 6


def test_seeds_per_copy():
    kw = {"maneuver": "roll20", "n_modes": 4, "max_time_s": 3.0, "randomize": {"initial": 0.5}}
    import gymnasium as gym

    venv = BatchedVecEnv(ENV_ID, 3, kw)
    venv.seed(20)
    obs = venv.reset()
    for i in range(3):  # copy i is the single env reset with seed 20 + i
        single, _ = gym.make(ENV_ID, **kw).reset(seed=20 + i)
        np.testing.assert_array_equal(venv.env_observation[i], single)
        np.testing.assert_array_equal(obs[i], asinh_observation(single))  # (the default transform's)
    assert not np.array_equal(obs[0], obs[1])
    again = BatchedVecEnv(ENV_ID, 3, kw)
    again.seed(20)
    np.testing.assert_array_equal(again.reset(), obs)
    # a reset without a new seed continues each copy's generator: new initial states
    assert not np.array_equal(venv.reset(), obs)
    other = BatchedVecEnv(ENV_ID, 3, kw)
    other.seed(21)
    np.testing.assert_array_equal(other.reset()[:2], obs[1:])
    # set_seeds: a seed of each copy's own (ARS's candidates and their mirrors), the same states
    # as the single env reset with it; two copies given one seed start alike
    own = BatchedVecEnv(ENV_ID, 3, kw)
    own.set_seeds([22, 20, 22])
    got = own.reset()
    np.testing.assert_array_equal(got[1], obs[0])
    np.testing.assert_array_equal(got[0], got[2])
    np.testing.assert_array_equal(own.env_observation[0], gym.make(ENV_ID, **kw).reset(seed=22)[0])
    with pytest.raises(ValueError, match=r"set_seeds: 2 seeds is not allowed; allowed: one per copy \(3\)"):
        own.set_seeds([1, 2])


def _norm(venv):
    return VecNormalize(venv, norm_obs=True, norm_reward=True, clip_obs=10.0, gamma=0.99)


def test_vecnormalize_on_top_and_save_load(tmp_path):
    kw = {**HOLD, "max_time_s": 2.0}
    res = {"base": None, "scale": 1.0}
    nd, nb = _norm(_dummy(kw, res, 2)), _norm(BatchedVecEnv(ENV_ID, 2, kw, res))
    nd.seed(3)
    nb.seed(3)
    np.testing.assert_array_equal(nb.reset(), nd.reset())
    acts = _actions(np.random.default_rng(3), 2, 5, 60, 0.5)
    for a in acts:  # one episode end (40 steps) inside
        od, rd, dd, infd = nd.step(a)
        ob, rb, db, infb = nb.step(a)
        # the two paths round differently (``_close``); the normalization divides by running
        # standard deviations, so compare the normalized values to the same relative tolerance
        _close(ob, od, "normalized observations")
        _close(rb, rd, "normalized rewards")
        np.testing.assert_array_equal(db, dd)
        for i in np.flatnonzero(dd):  # VecNormalize normalizes the terminal observation too
            _close(infb[i]["terminal_observation"], infd[i]["terminal_observation"], "terminal observation")
    _close(nb.obs_rms.mean, nd.obs_rms.mean, "observation means")
    _close(nb.ret_rms.var, nd.ret_rms.var, "return variances")
    path = tmp_path / "vecnormalize.pkl"
    nb.save(str(path))
    loaded = VecNormalize.load(str(path), BatchedVecEnv(ENV_ID, 2, kw, res))
    for name in ("mean", "var", "count"):
        np.testing.assert_array_equal(getattr(loaded.obs_rms, name), getattr(nb.obs_rms, name))
        np.testing.assert_array_equal(getattr(loaded.ret_rms, name), getattr(nb.ret_rms, name))
    assert loaded.num_envs == 2 and loaded.gamma == nb.gamma
    raw = nb.get_original_obs()
    np.testing.assert_array_equal(loaded.normalize_obs(raw), nb.normalize_obs(raw))
    # a fresh reset on the same seed: the reloaded env normalizes exactly as the original
    nb.training = loaded.training = False
    nb.seed(8)
    loaded.seed(8)
    np.testing.assert_array_equal(loaded.reset(), nb.reset())
    np.testing.assert_array_equal(loaded.step(acts[0])[0], nb.step(acts[0])[0])


def test_make_vec_env_batched_key():
    hp = {"n_envs": 3, "vec_env": "batched", "env_kwargs": HOLD, "residual": {"base": None, "scale": 1.0},
          "normalize": {"norm_obs": True, "norm_reward": False, "clip_obs": 10.0, "clip_reward": 10.0}}
    venv = make_vec_env(ENV_ID, hp, seed=4)
    assert isinstance(venv, VecNormalize) and isinstance(venv.venv, BatchedVecEnv) and venv.num_envs == 3
    dummy = make_vec_env(ENV_ID, {**hp, "vec_env": "dummy"}, seed=4, normalize=False)
    np.testing.assert_array_equal(venv.venv.reset(), dummy.reset())


@pytest.mark.parametrize("n_envs", [0, -2, 2.5, True, "4", None])
def test_bad_n_envs(n_envs):
    with pytest.raises(ValueError, match="n_envs"):
        BatchedVecEnv(ENV_ID, n_envs, HOLD)


@pytest.mark.parametrize("shape", [(2, 4), (5,), (3, 5), (2, 5, 1)])
def test_bad_action_shape(shape):
    venv = BatchedVecEnv(ENV_ID, 2, HOLD)
    venv.reset()
    with pytest.raises(ValueError, match=r"shape .*expected \(2, 5\)"):
        venv.step(np.zeros(shape, dtype=np.float32))


def test_step_before_reset_and_non_finite_action():
    venv = BatchedVecEnv(ENV_ID, 2, HOLD)
    with pytest.raises(RuntimeError, match="reset"):
        venv.step(np.zeros((2, 5), dtype=np.float32))
    venv.reset()
    bad = np.zeros((2, 5), dtype=np.float32)
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match="finite"):
        venv.step(bad)


def test_nonlinear_dynamics_equal_dummy_and_ppo_trains_on_them():
    """On ``dynamics="nonlinear"`` the batch steps in one vectorized Lawson-RK4 call and the
    single envs through the integrator's fitted single-state path: the same observations,
    rewards and episode ends, with an LQR base whose copies settle at different steps (out of
    lockstep afterwards); and a short PPO run trains on the batched env (a maneuver library)."""
    from stable_baselines3 import PPO

    kw = {**HOLD, "max_time_s": 6.0, "dynamics": "nonlinear"}
    ends = _compare(kw, {"base": "lqr", "scale": 0.05}, steps=250, amp=0.1)
    assert ends["settled"] >= 3
    env_kwargs = {"n_modes": 3, "max_time_s": 2.0, "dynamics": "nonlinear", "maneuver": [((1, 0, 0), 20), ((0, 1, 0), 10)]}
    venv = BatchedVecEnv(ENV_ID, 8, env_kwargs)
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=64, n_epochs=1, seed=0, policy_kwargs={"net_arch": [16]})
    model.learn(512)
    assert model.num_timesteps == 512
    assert len(model.ep_info_buffer) >= 8  # every copy finished its 40-step episode
    assert all(np.isfinite(p.detach().numpy()).all() for p in model.policy.parameters())
    venv.close()

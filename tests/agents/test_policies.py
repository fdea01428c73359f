"""agents.policies.LinearMlpPolicy (a linear path beside the actor's MLP), its least-squares
clone of a classical controller, and agents.callbacks.CriticWarmup."""

import math

import gymnasium as gym
import numpy as np
import pytest
import torch as th

import scole_gym  # noqa: F401  (registers the ids)

pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO

from agents.batched import BatchedVecEnv
from agents.callbacks import CriticWarmup
from agents.policies import LinearMlpPolicy, clone_linear, controller_rollouts
from baselines import make_baseline

from scole_gym.wrappers import linear_preimage
from tests.tiny_config import ENV_ID, SMALL, asinh_observations

KW = {**SMALL, "max_time_s": 4.0}


def _model(n_envs=2, **policy_kwargs):
    venv = BatchedVecEnv(ENV_ID, n_envs, KW)
    venv.seed(0)
    kwargs = {"net_arch": {"pi": [8], "vf": [8]}, **policy_kwargs}
    return PPO(LinearMlpPolicy, venv, n_steps=16, batch_size=32, n_epochs=2, seed=0, device="cpu", policy_kwargs=kwargs)


def _linear_units(obs, scale=1000.0):
    """f(obs) computed independently: sinh undoes the env's asinh(v) / asinh(1000)."""
    f = np.array(obs, dtype=np.float64)
    f[..., :-2] = np.clip(np.sinh(f[..., :-2] * math.asinh(1000.0)) / scale, -1.0, 1.0)
    return f


def test_zero_start_and_set_linear_give_the_affine_feedback():
    model = _model()
    obs = asinh_observations(KW, n=30)
    mean0 = model.predict(obs, deterministic=True)[0]
    assert np.all(mean0 == 0.0)
    rng = np.random.default_rng(1)
    n_act, n_obs = model.action_space.shape[0], obs.shape[1]
    W, b = rng.normal(0, 0.3, (n_act, n_obs)), rng.normal(0, 0.1, n_act)
    model.policy.set_linear(W, b)
    got = model.predict(obs, deterministic=True)[0]
    want = np.clip(_linear_units(obs) @ W.T + b, -1, 1)
    np.testing.assert_allclose(got, want, atol=2e-5)


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="linear_scale=-1"):
        _model(linear_scale=-1.0)
    model = _model()
    with pytest.raises(ValueError, match=r"weight \(2, 3\)"):
        model.policy.set_linear(np.zeros((2, 3)), np.zeros(2))
    with pytest.raises(ValueError, match="steps=-5"):
        CriticWarmup(-5)


def _lqr_rollouts(n, seed):
    """LQR's observations (the policy's: asinh) and actions on its own randomized episodes (n
    copies of the batched env)."""
    return controller_rollouts("lqr", ENV_ID, {**KW, "randomize": {"initial": 1.0}}, episodes=n, seed=seed)


def test_clone_of_lqr_acts_as_lqr():
    """LQR is an affine state feedback, so the least-squares clone is exact (R^2 = 1) and the
    policy's actions equal LQR's on states where LQR does not saturate."""
    model = _model()
    lqr = make_baseline("lqr", gym.make(ENV_ID, **KW, randomize={"initial": 1.0}))
    obs, acts = _lqr_rollouts(4, seed=0)
    np.testing.assert_array_equal(acts, lqr.predict(linear_preimage(obs))[0])  # (LQR flew the env's linear units)
    r2 = clone_linear(model.policy, obs, acts)
    np.testing.assert_allclose(r2, 1.0, atol=1e-6)
    new, want = _lqr_rollouts(2, seed=11)
    ok = np.all(np.abs(want) < 0.99, axis=1)
    assert ok.sum() > 50
    np.testing.assert_allclose(model.predict(new, deterministic=True)[0][ok], want[ok], atol=1e-4)


def test_save_and_load_keep_the_linear_path(tmp_path):
    model = _model(linear_scale=500.0)
    rng = np.random.default_rng(2)
    model.policy.set_linear(rng.normal(0, 0.3, (5, model.observation_space.shape[0])), np.zeros(5))
    model.save(tmp_path / "m.zip")
    back = PPO.load(tmp_path / "m.zip", device="cpu")
    assert isinstance(back.policy, LinearMlpPolicy) and back.policy.linear_scale == 500.0
    obs = asinh_observations(KW, n=10)
    np.testing.assert_array_equal(back.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])


def _actor_critic_params(model):
    pol = model.policy
    actor = th.cat([p.detach().flatten() for m in (pol.action_net, pol.mlp_extractor.policy_net) for p in m.parameters()])
    critic = th.cat([p.detach().flatten() for m in (pol.value_net, pol.mlp_extractor.value_net) for p in m.parameters()])
    return actor.clone(), critic.clone()


def test_critic_warmup_freezes_the_actor_only_while_warming():
    model = _model()
    a0, c0 = _actor_critic_params(model)
    log_std0 = model.policy.log_std.detach().clone()
    model.learn(64, callback=CriticWarmup(64))  # two rollouts of 32 steps, both within the warm-up
    a1, c1 = _actor_critic_params(model)
    assert th.equal(a1, a0) and th.equal(model.policy.log_std, log_std0)
    assert not th.equal(c1, c0)
    assert all(p.requires_grad for p in model.policy.parameters())  # unfrozen at the end
    model.learn(32, callback=CriticWarmup(64), reset_num_timesteps=False)  # 96 > 64: the actor trains
    a2, _ = _actor_critic_params(model)
    assert not th.equal(a2, a1)


def test_linear_units_is_the_numpy_inverse_in_torch_clamped():
    """``agents.policies.linear_units`` (torch, in the graph) gives the linear units of
    ``scole_gym.wrappers.linear_of_asinh`` (numpy) to float32 rounding within the asinh
    observation's working range, and the state at 1.5 (1.5 asinh(1000) = ~3e4 units) beyond it;
    its constant is the public ``scole_gym.wrappers.ASINH_1000`` (agents.wrappers re-exports
    no private copy)."""
    import agents.wrappers
    from agents.policies import linear_units
    from scole_gym.wrappers import ASINH_1000, linear_of_asinh

    assert not hasattr(agents.wrappers, "_ASINH_1000")
    obs = np.linspace(-1.4, 1.4, 29).astype(np.float32)
    obs = np.concatenate([obs, [0.25, -0.5]]).astype(np.float32)
    got = linear_units(th.as_tensor(obs), 2.0).numpy()
    np.testing.assert_allclose(got[:-2], linear_of_asinh(obs)[:-2] / 2.0, rtol=2e-6)
    assert np.array_equal(got[-2:], obs[-2:])
    beyond = linear_units(th.as_tensor(np.array([3.0, -9.0, 0.0, 0.0], np.float32))).numpy()
    np.testing.assert_allclose(beyond[:2], [math.sinh(1.5 * ASINH_1000), -math.sinh(1.5 * ASINH_1000)], rtol=1e-6)

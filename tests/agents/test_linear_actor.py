"""agents.policies.LinearActorPolicy (PPO) and LinearActorSACPolicy (SAC): a linear state
feedback of the observation in tolerances as the actor, an MLP of the asinh observation as the
critic, gSDE as a perturbation of the gain; and agents.callbacks.CriticWarmup on SAC."""

import math

import numpy as np
import pytest
import torch as th

import scole_gym  # noqa: F401  (registers the ids)

pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO, SAC

from agents.batched import BatchedVecEnv
from agents.callbacks import CriticWarmup
from agents.policies import LinearActorPolicy, LinearActorSACPolicy

from tests.tiny_config import ENV_ID, SMALL, asinh_observations

KW = {**SMALL, "max_time_s": 4.0, "randomize": {"initial": 1.0}}


def _venv(n_envs=2):
    venv = BatchedVecEnv(ENV_ID, n_envs, KW)
    venv.seed(0)
    return venv


def _ppo(**policy_kwargs):
    kw = {"net_arch": {"vf": [8]}, "log_std_init": -3.9, "full_std": True, **policy_kwargs}
    return PPO(LinearActorPolicy, _venv(), n_steps=16, batch_size=32, n_epochs=2, use_sde=True, seed=0, device="cpu",
               policy_kwargs=kw)


def _sac(**policy_kwargs):
    kw = {"net_arch": {"pi": [], "qf": [8]}, "log_std_init": -3.9, **policy_kwargs}
    return SAC(LinearActorSACPolicy, _venv(), learning_starts=8, batch_size=16, train_freq=4, gradient_steps=2,
               use_sde=True, use_sde_at_warmup=True, seed=0, device="cpu", policy_kwargs=kw)


def _linear(obs, scale=1.0):
    """The observation in linear units, computed independently (sinh undoes asinh(v) / asinh(1000))."""
    f = np.array(obs, dtype=np.float64)
    f[..., :-2] = np.sinh(f[..., :-2] * math.asinh(1000.0)) / scale
    return f


def _set(layer, W, b):
    with th.no_grad():
        layer.weight[:] = th.as_tensor(W, dtype=th.float32)
        layer.bias[:] = th.as_tensor(b, dtype=th.float32)


def test_zero_start_and_the_affine_feedback_in_tolerances():
    """Both start at the policy that adds nothing, and their mean is W x + b on the state in
    tolerances (PPO clips it to the action box; SAC squashes it with tanh)."""
    obs = asinh_observations(KW, n=30)
    rng = np.random.default_rng(1)
    W, b = rng.normal(0, 0.01, (5, obs.shape[1])), rng.normal(0, 0.1, 5)
    ppo, sac = _ppo(linear_scale=10.0), _sac(linear_scale=10.0)
    for model in (ppo, sac):
        assert np.all(model.predict(obs, deterministic=True)[0] == 0.0)
    _set(ppo.policy.action_net, W, b)
    np.testing.assert_allclose(ppo.predict(obs, deterministic=True)[0], np.clip(_linear(obs, 10.0) @ W.T + b, -1, 1), atol=2e-5)
    with th.no_grad():  # SAC: every actor parameter in units of 1 / linear_scale, the bias a constant feature's weight
        sac.actor.mu[0].weight[:] = th.as_tensor(np.hstack([W, b[:, None]]) * 10.0, dtype=th.float32)
    want = np.tanh(np.clip(_linear(obs) @ W.T + b, -2.0, 2.0))  # SAC's mean is clipped to +-2 before tanh
    np.testing.assert_allclose(sac.predict(obs, deterministic=True)[0], want, atol=2e-5)


def test_the_critics_read_the_asinh_observation():
    """A state thousands of tolerances off reaches the critic within [-1.5, 1.5]: its value is
    the MLP of the observation itself, not of the linear units."""
    ppo = _ppo()
    obs = th.as_tensor(asinh_observations(KW, n=5), dtype=th.float32)
    pol = ppo.policy
    want = pol.value_net(pol.mlp_extractor.value_net(obs))
    th.testing.assert_close(pol.predict_values(obs), want)
    sac = _sac()
    assert not isinstance(sac.critic.features_extractor, type(sac.actor.features_extractor))


def test_gsde_exploration_is_a_perturbation_of_the_gain():
    """With gSDE the exploration is E x (one draw of E shared by the rows here): from the zero
    start the noise of the state 2 x is twice that of x (time entries at zero), and the zero
    state gets none."""
    x = np.array(asinh_observations(KW, n=1), dtype=np.float64)
    x[..., -2:] = 0.0
    x2 = x.copy()
    x2[..., :-2] = np.arcsinh(2 * _linear(x)[..., :-2]) / math.asinh(1000.0)
    obs = th.as_tensor(np.concatenate([x, x2, np.zeros_like(x)]), dtype=th.float32)
    ppo, sac = _ppo(), _sac()
    ppo.policy.reset_noise(1)
    with th.no_grad():
        noise_ppo = ppo.policy.get_distribution(obs).get_actions(deterministic=False).numpy()
    sac.actor.reset_noise(1)
    with th.no_grad():
        noise_sac = th.atanh(sac.actor(obs, deterministic=False)).numpy()  # the mean is 0: tanh(noise)
    np.testing.assert_array_equal(noise_ppo[2], 0.0)
    noise_sac = noise_sac - noise_sac[2]  # SAC's constant feature (its bias) is perturbed too
    for noise in (noise_ppo, noise_sac):
        assert np.abs(noise[0]).max() > 1e-3
        np.testing.assert_allclose(noise[1], 2 * noise[0], rtol=1e-3, atol=1e-6)


def test_save_load_and_bad_arguments(tmp_path):
    for model, cls in ((_ppo(linear_scale=50.0), PPO), (_sac(linear_scale=50.0), SAC)):
        model.learn(32)
        model.save(tmp_path / "m.zip")
        back = cls.load(tmp_path / "m.zip", device="cpu")
        assert back.policy.linear_scale == 50.0
        obs = asinh_observations(KW, n=10)
        np.testing.assert_array_equal(back.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    with pytest.raises(ValueError, match="linear_scale=-2"):
        _ppo(linear_scale=-2.0)
    with pytest.raises(ValueError, match="linear_scale=0"):
        _sac(linear_scale=0.0)
    with pytest.raises(ValueError, match=r"scale_all='no' is not allowed; allowed: True or False"):
        _sac(scale_all="no")
    with pytest.raises(ValueError, match=r"zero_init=1 is not allowed; allowed: True or False"):
        _ppo(zero_init=1)
    with pytest.raises(ValueError, match=r"net_arch=.*'pi': \[16\].*allowed: dict\(pi=\[\]"):
        _sac(net_arch={"pi": [16], "qf": [8]})


def test_critic_warmup_freezes_sacs_actor_only_while_warming():
    model = _sac()
    actor0 = [p.detach().clone() for p in model.actor.parameters()]
    critic0 = [p.detach().clone() for p in model.critic.parameters()]
    model.learn(64, callback=CriticWarmup(64))
    assert all(th.equal(p, q) for p, q in zip(model.actor.parameters(), actor0))
    assert not all(th.equal(p, q) for p, q in zip(model.critic.parameters(), critic0))
    assert all(p.requires_grad for p in model.actor.parameters())  # unfrozen at the end
    model.learn(32, callback=CriticWarmup(64), reset_num_timesteps=False)
    assert not all(th.equal(p, q) for p, q in zip(model.actor.parameters(), actor0))


def test_a_hyperparameter_file_with_the_policy_names_a_wrong_transform():
    from agents.hyperparams import validate_hyperparams

    hp = {"n_timesteps": 10, "policy": "LinearActorPolicy", "observation_transform": "linear"}
    for algo in ("ppo", "sac"):
        with pytest.raises(ValueError, match=r"observation_transform='linear' is not allowed with policy LinearActorPolicy; "
                                             r"allowed: \['asinh'\]"):
            validate_hyperparams(hp, algo)
    assert validate_hyperparams({**hp, "observation_transform": "asinh"}, "sac")["policy"] == "LinearActorPolicy"


def test_learn_log_std_false_holds_the_noise_through_the_critic_warmup(tmp_path):
    """learn_log_std=False: no gradient step moves the gSDE noise, not even after CriticWarmup
    releases the actor (it unfreezes only what it froze); the gain still learns; saved and
    loaded, the noise stays fixed; a value that is not a bool is refused by name."""
    model = _sac(learn_log_std=False)
    std0, gain0 = model.actor.log_std.detach().clone(), model.actor.mu[0].weight.detach().clone()
    model.learn(96, callback=CriticWarmup(32))
    assert th.equal(model.actor.log_std.detach(), std0) and not model.actor.log_std.requires_grad
    assert not th.equal(model.actor.mu[0].weight.detach(), gain0)
    model.save(tmp_path / "m.zip")
    back = SAC.load(tmp_path / "m.zip", device="cpu")
    assert back.policy.learn_log_std is False and not back.actor.log_std.requires_grad
    learned = _sac()
    std1 = learned.actor.log_std.detach().clone()
    learned.learn(96, callback=CriticWarmup(32))
    assert not th.equal(learned.actor.log_std.detach(), std1)  # the default learns it
    with pytest.raises(ValueError, match=r"learn_log_std=0 is not allowed; allowed: True or False"):
        _sac(learn_log_std=0)
    with pytest.raises(ValueError, match=r"learn_log_std=False .* needs use_sde=True"):
        SAC(LinearActorSACPolicy, _venv(), use_sde=False, device="cpu",
            policy_kwargs={"net_arch": {"pi": [], "qf": [8]}, "learn_log_std": False})


def test_quadratic_critic_is_a_quadratic_in_the_action_with_its_maximum_at_m(tmp_path):
    """critic_form="quadratic": each critic is V(s) - |L^T (a - m(s))|^2 / 2, so its action
    gradient matches central differences, Q(s, m(s)) = V(s) is the largest over the actions, and
    Q is exactly quadratic along any line in the action (its second difference is constant);
    it trains, saves and loads; a wrong form is refused by name."""
    from agents.policies import QuadraticCritic

    model = _sac(critic_form="quadratic")
    critic = model.critic
    assert isinstance(critic, QuadraticCritic) and isinstance(model.critic_target, QuadraticCritic)
    obs = th.as_tensor(asinh_observations(KW, n=4))
    gen = th.Generator().manual_seed(0)
    a = (th.rand(4, 5, generator=gen, dtype=th.float32) * 2 - 1).requires_grad_(True)
    (q,) = critic(obs, a)[:1]
    (grad,) = th.autograd.grad(q.sum(), a)
    eps = 1e-2
    fd = th.stack([(critic(obs, a + eps * e)[0] - critic(obs, a - eps * e)[0]).squeeze(-1) / (2 * eps) for e in th.eye(5)], 1)
    np.testing.assert_allclose(grad.numpy(), fd.detach().numpy(), rtol=1e-3, atol=1e-5)
    net = critic.q_networks[0]
    best = th.tanh(net(obs)[:, 1:6]).detach()
    q_best = critic.q1_forward(obs, best)
    np.testing.assert_allclose(q_best.detach().numpy(), net(obs)[:, :1].detach().numpy(), rtol=1e-6, atol=1e-6)
    assert (critic.q1_forward(obs, a.detach()) <= q_best + 1e-6).all()
    d = th.randn(4, 5, generator=gen)
    second = [critic.q1_forward(obs, a.detach() + t * d) for t in (-1.0, 0.0, 1.0, 2.0)]
    np.testing.assert_allclose((second[2] - 2 * second[1] + second[0]).detach().numpy(),
                               (second[3] - 2 * second[2] + second[1]).detach().numpy(), rtol=1e-4, atol=1e-5)
    model.learn(64)
    model.save(tmp_path / "m.zip")
    back = SAC.load(tmp_path / "m.zip", device="cpu")
    assert back.policy.critic_form == "quadratic" and isinstance(back.critic, QuadraticCritic)
    np.testing.assert_array_equal(back.critic.q1_forward(obs, best).detach().numpy(),
                                  model.critic.q1_forward(obs, best).detach().numpy())
    with pytest.raises(ValueError, match=r"critic_form='cubic' is not allowed; allowed: 'mlp' or 'quadratic'"):
        _sac(critic_form="cubic")


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_on_a_distribution_the_target_entries_stay_as_they_are(algo):
    """On a maneuver distribution the observation ends with the two time entries and the
    target's three (``observe_target``): ``make_agent`` gives the linear actor ``n_unscaled=5``,
    so its mean is ``W x + b`` with the state in tolerances and those five entries as the env
    gives them (with 2, as on a fixed maneuver, the target's were taken for asinh-scaled state)."""
    from agents.factory import make_agent

    kw = {**KW, "maneuver": [((1.0, 0.0, 0.0), 6.0), ((0.0, 1.0, 0.0), 8.0)]}
    venv = BatchedVecEnv(ENV_ID, 2, kw)
    hp = {"policy": "LinearActorPolicy", "use_sde": True,
          "policy_kwargs": {"net_arch": {"vf": [8]} if algo == "ppo" else {"pi": [], "qf": [8]}, "log_std_init": -3.9}}
    if algo == "ppo":
        hp.update(n_steps=16, batch_size=32)
    else:
        hp.update(learning_starts=8, batch_size=16)
    model = make_agent(algo, venv, hp)
    assert model.policy.n_unscaled == 5
    fixed = make_agent(algo, _venv(), hp)
    assert fixed.policy.n_unscaled == 2
    obs = asinh_observations(kw, n=20)
    want = np.array(obs, dtype=np.float64)
    want[..., :-5] = np.sinh(want[..., :-5] * math.asinh(1000.0))
    rng = np.random.default_rng(2)
    W, b = rng.normal(0, 0.01, (5, obs.shape[1])), rng.normal(0, 0.1, 5)
    if algo == "ppo":
        _set(model.policy.action_net, W, b)
        np.testing.assert_allclose(model.predict(obs, deterministic=True)[0], np.clip(want @ W.T + b, -1, 1), atol=2e-5)
    else:
        with th.no_grad():
            model.actor.mu[0].weight[:] = th.as_tensor(np.hstack([W, b[:, None]]), dtype=th.float32)
        np.testing.assert_allclose(model.predict(obs, deterministic=True)[0], np.tanh(np.clip(want @ W.T + b, -2, 2)), atol=2e-5)

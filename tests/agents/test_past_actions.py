"""``past_actions``: the policy's last k actions appended to its observation
(:class:`agents.wrappers.PastActions` on the single env, ``BatchedVecEnv(past_actions=k)``, a
trained agent's :class:`agents.inference.LoadedAgent`), what a linear policy of a plant with a
delay (``challenge``'s ``action_delay``, ``observation_delay``) needs to be a state feedback."""

import gymnasium as gym
import numpy as np
import pytest

import scole_gym  # noqa: F401  (registers the ids)

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.vec_env import DummyVecEnv

from agents.batched import BatchedVecEnv
from agents.factory import make_env
from agents.hyperparams import validate_hyperparams
from agents.wrappers import PastActions

ENV_ID = "scole_gym/OrbitSlew-v0"
SHORT = {"maneuver": "roll20", "n_modes": 4, "max_time_s": 2.0, "randomize": {"initial": 0.5}}


def test_observed_past_actions_are_the_actions_applied_d_steps_ago():
    # reference "none", no authority scaling, a delay of 2 steps and no other challenge: the
    # command applied over step t is u_max times the action of step t - 2, which is the oldest
    # entry of the observation the action of step t was chosen on
    kw = {**SHORT, "reference": "none", "challenge": {"action_delay": 2}}
    env = make_env(ENV_ID, kw, past_actions=2)
    u_max = env.unwrapped.task.u_max
    n_obs = env.unwrapped.observation_space.shape[0]
    assert env.observation_space.shape == (n_obs + 10,)
    obs, _ = env.reset(seed=3)
    np.testing.assert_array_equal(obs[n_obs:], 0.0)  # no action before the first step
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1.5, 1.5, (12, 5)).astype(np.float32)  # beyond the limits: the entries are clipped
    for t, a in enumerate(acts):
        oldest = obs[n_obs + 5 :].copy()
        obs, _, _, _, info = env.step(a)
        np.testing.assert_allclose(obs[n_obs : n_obs + 5], np.clip(a, -1, 1))  # newest first
        np.testing.assert_allclose(obs[n_obs + 5 :], np.clip(acts[t - 1], -1, 1) if t else 0.0)
        np.testing.assert_allclose(info["command"] / u_max, oldest, atol=1e-6)  # what the env applied now
    obs, _ = env.reset(seed=4)
    np.testing.assert_array_equal(obs[n_obs:], 0.0)  # the reset clears them


def test_batched_equals_single_envs_with_resets():
    # the batched env appends the same entries as the single env's wrapper, through the
    # same-step resets of a 2 s record (terminal_observation: the episode's last actions)
    kw = {**SHORT, "challenge": "hard"}
    res = {"base": None, "scale": 0.1}
    n, k = 3, 3
    dummy = DummyVecEnv([lambda: make_env(ENV_ID, kw, res, monitor=True, observation_transform="linear", past_actions=k)
                         for _ in range(n)])
    batched = BatchedVecEnv(ENV_ID, n, kw, res, observation_transform="linear", past_actions=k)
    assert batched.observation_space == dummy.observation_space
    dummy.seed(7)
    batched.seed(7)
    np.testing.assert_array_equal(batched.reset(), dummy.reset())
    rng = np.random.default_rng(1)
    ends = 0
    for t in range(70):  # 40 steps a record: every copy resets once
        a = rng.uniform(-1.2, 1.2, (n, 5)).astype(np.float32)
        ob, rb, db, ib = batched.step(a)
        od, rd, dd, id_ = dummy.step(a)
        np.testing.assert_allclose(ob, od, rtol=1e-6, atol=1e-7, err_msg=f"step {t}")
        np.testing.assert_array_equal(db, dd)
        for i in np.flatnonzero(dd):
            ends += 1
            np.testing.assert_allclose(ib[i]["terminal_observation"], id_[i]["terminal_observation"], rtol=1e-6, atol=1e-7)
            np.testing.assert_allclose(ib[i]["terminal_observation"][-3 * 5 : -2 * 5], np.clip(a[i], -1, 1))
            np.testing.assert_array_equal(ob[i, -3 * 5 :], 0.0)  # the new episode's: none yet
    assert ends == n


@pytest.mark.parametrize("bad", [-1, 1.5, True, "2", 17, None])
def test_bad_past_actions_raise_naming_it(bad):
    with pytest.raises(ValueError, match="past_actions"):
        validate_hyperparams({"n_timesteps": 1, "past_actions": bad}, "ars")
    with pytest.raises(ValueError, match="past_actions"):
        BatchedVecEnv(ENV_ID, 2, SHORT, past_actions=bad)
    with pytest.raises(ValueError, match="past_actions"):
        PastActions(make_env(ENV_ID, SHORT), bad)


def test_past_actions_refused_with_the_policies_of_the_env_layout():
    with pytest.raises(ValueError, match="past_actions"):
        validate_hyperparams({"n_timesteps": 1, "past_actions": 2, "policy": "LinearActorPolicy"}, "ppo")


def test_loaded_agent_keeps_its_own_history():
    # a trained agent (config past_actions: 2) flown on the plain env acts as its policy does on
    # the training env's wrapped observation, episode after episode (reset() clears the history)
    from agents.factory import make_agent, make_vec_env
    from agents.inference import LoadedAgent
    from scole_gym.evaluation import evaluate

    kw = {**SHORT, "challenge": "hard"}
    hp = validate_hyperparams({"n_timesteps": 1, "n_delta": 1, "n_eval_episodes": 1, "env_kwargs": kw, "past_actions": 2,
                               "observation_transform": "linear", "residual": {"base": None, "scale": 0.1}}, "ars")
    model = make_agent("ars", make_vec_env(ENV_ID, hp), hp)
    import torch as th

    (w,) = [m.weight for m in model.policy.action_net.modules() if isinstance(m, th.nn.Linear)]
    with th.no_grad():
        w.copy_(th.as_tensor(np.random.default_rng(2).normal(0, 0.3, w.shape), dtype=w.dtype))
    config = {"algo": "ars", "env_id": ENV_ID, "env_kwargs": kw, "residual": hp["residual"], "observation_transform": "linear",
              "past_actions": 2}
    agent = LoadedAgent(model, config)
    wrapped = make_env(ENV_ID, kw, hp["residual"], observation_transform="linear", past_actions=2)
    # two episodes in one evaluate call (one agent, so its history must be cleared between them)
    res = evaluate(agent, ENV_ID, episodes=2, seed=5, env_kwargs=kw, progress=False)
    for i, seed in enumerate((5, 6)):
        obs, _ = wrapped.reset(seed=seed)
        plain = []
        for _ in range(15):
            a, _ = model.predict(obs, deterministic=True)
            obs, *_, info = wrapped.step(a)
            plain.append(info["pointing_error_deg"])
        flown = res.episodes[i]["trace"]["pointing_error_deg"][1:16]
        np.testing.assert_allclose(flown, plain, rtol=1e-9)


def _loaded_ppo(past_actions, normalize):
    from agents.factory import make_agent, make_vec_env
    from agents.inference import LoadedAgent

    kw = {**SHORT, "challenge": "hard"}
    hp = validate_hyperparams({"n_timesteps": 1, "n_envs": 2, "n_steps": 8, "batch_size": 16, "env_kwargs": kw,
                               "past_actions": past_actions, "normalize": normalize}, "ppo")
    venv = make_vec_env(ENV_ID, hp, seed=0)
    model = make_agent("ppo", venv, hp, seed=0)
    config = {"algo": "ppo", "env_id": ENV_ID, "env_kwargs": kw, "residual": hp["residual"], "past_actions": past_actions}
    return model, venv, LoadedAgent(model, config, venv if normalize else None), kw


def test_loaded_agent_with_normalization_normalizes_the_history_too():
    # VecNormalize wraps the training env's observation with its history appended: a loaded
    # agent normalizes the same vector (the statistics move off zero mean / unit variance first)
    model, venv, agent, kw = _loaded_ppo(2, {"norm_obs": True, "norm_reward": False})
    venv.reset()
    for _ in range(20):
        venv.step(np.random.default_rng(0).uniform(-1, 1, (2, 5)).astype(np.float32))
    venv.training = False
    env = gym.make(ENV_ID, **kw)  # the plain env, which the loaded agent flies
    wrapped = make_env(ENV_ID, kw, past_actions=2)
    obs, _ = env.reset(seed=3)
    wobs, _ = wrapped.reset(seed=3)
    agent.reset()
    for _ in range(5):
        a = agent.policy_action(obs)
        expected, _ = model.predict(venv.normalize_obs(wobs), deterministic=True)
        np.testing.assert_array_equal(a, expected)
        obs, *_ = env.step(a)
        wobs, *_ = wrapped.step(a)


def test_loaded_agent_clears_the_history_of_the_copies_that_start_an_episode():
    model, _, agent, _ = _loaded_ppo(2, False)
    obs = np.random.default_rng(1).uniform(-3, 3, (2, model.observation_space.shape[0] - 10)).astype(np.float32)
    for _ in range(3):
        agent.predict(obs, episode_start=np.array([False, False]))
    before = agent._history.buf.copy()
    assert np.abs(before).min() > 0  # (the policy's actions are not zero)
    agent.predict(obs, episode_start=np.array([True, False]))
    # copy 0 started an episode: its history is its new action and zeros; copy 1's shifted on
    np.testing.assert_array_equal(agent._history.buf[0, 1], np.zeros(5, np.float32))
    np.testing.assert_array_equal(agent._history.buf[1, 1], before[1, 0])

"""``frame_stack``: the policy observes its last k (transformed) observations side by side, oldest
first and zeros before the episode's first (SB3's ``VecFrameStack`` convention): gymnasium's
``FrameStackObservation(padding_type="zero")`` on the single env (:func:`agents.wrappers.
stack_frames`), SB3's stacker in ``BatchedVecEnv(frame_stack=k)``, a loaded agent's own stack
(:class:`agents.inference.LoadedAgent`); the ``past_actions`` come after the stack.  And the
LQG base of a residual, which the batched env keeps one of for each copy (its filter)."""

import gymnasium as gym
import numpy as np
import pytest

import scole_gym  # noqa: F401  (registers the ids)

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.vec_env import DummyVecEnv

from agents.batched import BatchedVecEnv
from agents.factory import make_env
from agents.hyperparams import validate_hyperparams
from agents.rundir import run_config
from agents.wrappers import ObservationStack, linear_observation, stack_frames
from scole_gym.wrappers import asinh_observation

ENV_ID = "scole_gym/OrbitSlew-v0"
SHORT = {"maneuver": "roll20", "n_modes": 4, "max_time_s": 2.0, "randomize": {"initial": 0.5}, "challenge": "easy",
         "observation": "sensors"}


def test_stacked_entries_are_the_last_k_observations_then_the_past_actions():
    # the plain env flown beside the wrapped one (same seed, same actions): the stack is the
    # last 3 linear observations, oldest first, zeros before the first; the 2 past actions after
    k, p = 3, 2
    plain = make_env(ENV_ID, SHORT, observation_transform="linear")
    env = make_env(ENV_ID, SHORT, observation_transform="linear", past_actions=p, frame_stack=k)
    d = plain.observation_space.shape[0]
    assert env.observation_space.shape == (k * d + p * 5,)
    np.testing.assert_array_equal(env.observation_space.low[:k * d], np.tile(plain.observation_space.low, k))
    seen = [plain.reset(seed=3)[0]]
    obs, _ = env.reset(seed=3)
    np.testing.assert_array_equal(obs[:(k - 1) * d], 0.0)  # before the episode's first: zeros
    np.testing.assert_array_equal(obs[(k - 1) * d:k * d], seen[0])
    rng = np.random.default_rng(0)
    for t in range(6):
        a = rng.uniform(-1, 1, 5).astype(np.float32)
        seen.append(plain.step(a)[0])
        obs, *_ = env.step(a)
        last = ([np.zeros(d, np.float32)] * k + seen)[-k:]
        np.testing.assert_array_equal(obs[:k * d], np.concatenate(last), err_msg=f"step {t}")
        np.testing.assert_array_equal(obs[k * d:k * d + 5], a)  # the newest past action
    obs, _ = env.reset(seed=4)
    np.testing.assert_array_equal(obs[:(k - 1) * d], 0.0)  # the reset clears the stack
    np.testing.assert_array_equal(obs[k * d:], 0.0)


@pytest.mark.parametrize("base", [None, "lqg"])
def test_batched_equals_single_envs_through_resets(base):
    # SB3's stacker in the batched env, gymnasium's on each single env: the same entries, the
    # terminal observations (the episode's last k) included, through the same-step resets of a
    # 2 s record; over LQG the batched env keeps a filter for each copy
    res = {"base": base, "scale": 0.1}
    n, k, p = 3, 3, 2
    dummy = DummyVecEnv([lambda: make_env(ENV_ID, SHORT, res, monitor=True, observation_transform="linear", past_actions=p,
                                          frame_stack=k) for _ in range(n)])
    batched = BatchedVecEnv(ENV_ID, n, SHORT, res, observation_transform="linear", past_actions=p, frame_stack=k)
    assert batched.observation_space == dummy.observation_space
    d = (batched.observation_space.shape[0] - p * 5) // k
    dummy.seed(7)
    batched.seed(7)
    np.testing.assert_array_equal(batched.reset(), dummy.reset())
    rng = np.random.default_rng(1)
    ends = 0
    for t in range(60):  # 40 steps a record: every copy resets once
        a = rng.uniform(-1.2, 1.2, (n, 5)).astype(np.float32)
        ob, _, db, ib = batched.step(a)
        od, _, dd, id_ = dummy.step(a)
        np.testing.assert_allclose(ob, od, rtol=1e-6, atol=1e-7, err_msg=f"step {t}")
        np.testing.assert_array_equal(db, dd)
        for i in np.flatnonzero(dd):
            ends += 1
            term = ib[i]["terminal_observation"]
            np.testing.assert_allclose(term, id_[i]["terminal_observation"], rtol=1e-6, atol=1e-7)
            assert np.abs(term[:(k - 1) * d]).min() > 0  # the episode's last k, no zeros
            np.testing.assert_array_equal(ob[i, :(k - 1) * d], 0.0)  # the new episode's: one observation
            np.testing.assert_array_equal(ob[i, k * d:], 0.0)
    assert ends == n


def test_lqg_base_is_each_copys_own():
    # copies that reset at different steps keep their own filters: copy 1's residual is the
    # same as a single env's ResidualWrapper over its own LQG, though copy 0 resets in between
    from agents.residual import ResidualWrapper
    from scole_gym.wrappers import AsinhObservation

    kw = {**SHORT, "max_time_s": 1.0}
    batched = BatchedVecEnv(ENV_ID, 2, kw, {"base": "lqg", "scale": 0.1})
    assert batched.bases[0] is not batched.bases[1]
    single = AsinhObservation(ResidualWrapper(gym.make(ENV_ID, **kw), "lqg", 0.1))  # (the base on the env's own observation)
    batched.seed(11)
    batched.reset()
    obs, _ = single.reset(seed=12)
    batched.pipeline.reset([0])  # (copy 0 alone: copy 1's filter must not notice)
    for _ in range(10):
        a = np.zeros((2, 5), np.float32)
        ob, *_ = batched.step(a)
        obs, *_, info = single.step(a[1])
        np.testing.assert_allclose(ob[1], obs, rtol=1e-6, atol=1e-7)


def test_loaded_agent_flies_as_its_policy():
    # a trained agent (config frame_stack: 3, past_actions: 2) flown on the plain env acts as its
    # policy does on the training env's stacked observation, episode after episode
    import torch as th

    from agents.factory import make_agent, make_vec_env
    from agents.inference import LoadedAgent
    from scole_gym.evaluation import evaluate

    res = {"base": None, "scale": 0.1}
    hp = validate_hyperparams({"n_timesteps": 1, "n_delta": 1, "n_eval_episodes": 1, "env_kwargs": SHORT, "past_actions": 2,
                               "frame_stack": 3, "observation_transform": "linear", "residual": res}, "ars")
    model = make_agent("ars", make_vec_env(ENV_ID, hp), hp)
    (w,) = [m.weight for m in model.policy.action_net.modules() if isinstance(m, th.nn.Linear)]
    assert w.shape[1] == 3 * 16 + 2 * 5
    with th.no_grad():
        w.copy_(th.as_tensor(np.random.default_rng(2).normal(0, 0.3, w.shape), dtype=w.dtype))
    config = run_config("ars", ENV_ID, 0, hp)
    assert config["frame_stack"] == 3
    agent = LoadedAgent(model, config)
    wrapped = make_env(ENV_ID, SHORT, res, observation_transform="linear", past_actions=2, frame_stack=3)
    out = evaluate(agent, ENV_ID, episodes=2, seed=5, env_kwargs=SHORT, progress=False)
    for i, seed in enumerate((5, 6)):
        obs, _ = wrapped.reset(seed=seed)
        plain = []
        for _ in range(15):
            a, _ = model.predict(obs, deterministic=True)
            obs, *_, info = wrapped.step(a)
            plain.append(info["pointing_error_deg"])
        np.testing.assert_allclose(out.episodes[i]["trace"]["pointing_error_deg"][1:16], plain, rtol=1e-9)


def test_loaded_agent_normalizes_the_stack_and_clears_the_copies_that_start():
    from agents.factory import make_agent, make_vec_env
    from agents.inference import LoadedAgent

    hp = validate_hyperparams({"n_timesteps": 1, "n_envs": 2, "n_steps": 8, "batch_size": 16, "env_kwargs": SHORT,
                               "frame_stack": 2, "past_actions": 1, "normalize": {"norm_obs": True, "norm_reward": False}}, "ppo")
    venv = make_vec_env(ENV_ID, hp, seed=0)
    model = make_agent("ppo", venv, hp, seed=0)
    venv.reset()
    for _ in range(20):  # (the statistics move off zero mean / unit variance)
        venv.step(np.random.default_rng(0).uniform(-1, 1, (2, 5)).astype(np.float32))
    venv.training = False
    agent = LoadedAgent(model, run_config("ppo", ENV_ID, 0, hp), venv)
    env, wrapped = gym.make(ENV_ID, **SHORT), make_env(ENV_ID, SHORT, past_actions=1, frame_stack=2)  # (the plain env, the training env)
    obs, wobs = env.reset(seed=3)[0], wrapped.reset(seed=3)[0]
    agent.reset()
    for _ in range(4):
        a = agent.policy_action(obs)
        np.testing.assert_array_equal(a, model.predict(venv.normalize_obs(wobs), deterministic=True)[0])
        obs, wobs = env.step(a)[0], wrapped.step(a)[0]
    # a batch of two: copy 0 starts an episode, its stack is its new observation after zeros
    batch = np.stack([obs, obs])
    for _ in range(2):
        agent.predict(batch, episode_start=np.array([False, False]))
    agent.predict(batch, episode_start=np.array([True, False]))
    np.testing.assert_array_equal(agent._stack.buf[0, :16], 0.0)
    np.testing.assert_array_equal(agent._stack.buf[1, :16], asinh_observation(batch[1]))  # (the transformed observation)


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2", 17, None])
def test_bad_frame_stack_raises_naming_it(bad):
    with pytest.raises(ValueError, match=r"frame_stack=.* is not allowed; allowed: a whole number 1 \.\. 16"):
        validate_hyperparams({"n_timesteps": 1, "frame_stack": bad}, "ars")
    with pytest.raises(ValueError, match="frame_stack"):
        BatchedVecEnv(ENV_ID, 2, SHORT, frame_stack=bad)
    with pytest.raises(ValueError, match="frame_stack"):
        stack_frames(make_env(ENV_ID, SHORT), bad)
    with pytest.raises(ValueError, match="frame_stack"):
        ObservationStack(bad, 2, 16)


def test_frame_stack_refused_with_the_policies_of_the_env_layout_and_recorded_only_when_used():
    with pytest.raises(ValueError, match="frame_stack=2 is not allowed with policy LinearMlpPolicy"):
        validate_hyperparams({"n_timesteps": 1, "frame_stack": 2, "policy": "LinearMlpPolicy"}, "ppo")
    hp = validate_hyperparams({"n_timesteps": 1, "frame_stack": 1}, "ppo")
    assert "frame_stack" not in run_config("ppo", ENV_ID, 0, hp)


def test_linear_transform_comes_before_the_stack():
    env = make_env(ENV_ID, SHORT, frame_stack=2)
    lin = make_env(ENV_ID, SHORT, observation_transform="linear", frame_stack=2)
    a, _ = env.reset(seed=1)
    b, _ = lin.reset(seed=1)
    np.testing.assert_allclose(b, linear_observation(a.reshape(2, -1)).ravel(), rtol=1e-6)


def test_a_frame_stacked_env_pickles_and_flies_as_gymnasium_s_flatten():
    """make_env with a residual, the linear transform, a frame stack and past actions can be pickled
    and deep-copied (subprocess vector envs send their envs so; gymnasium's FlattenObservation keeps a
    lambda, which had made such an env unpicklable), and the copy flies as the original; the stack's
    flattening gives what gymnasium's FlattenObservation gives of it, bit for bit."""
    import copy
    import pickle

    from gymnasium.wrappers import FlattenObservation, FrameStackObservation

    res = {"base": "lqg", "scale": 0.1}  # (SHORT observes the sensors)
    env = make_env(ENV_ID, SHORT, res, observation_transform="linear", past_actions=1, frame_stack=2)
    env.reset(seed=3)
    twins = [pickle.loads(pickle.dumps(env)), copy.deepcopy(env)]
    rng = np.random.default_rng(0)
    for _ in range(30):
        a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        obs = env.step(a)[0]
        for twin in twins:
            np.testing.assert_array_equal(twin.step(a)[0], obs)
    plain = gym.make(ENV_ID, **SHORT)
    ours = stack_frames(gym.make(ENV_ID, **SHORT), 3)
    theirs = FlattenObservation(FrameStackObservation(plain, 3, padding_type="zero"))
    o1, o2 = ours.reset(seed=4)[0], theirs.reset(seed=4)[0]
    assert o1.dtype == o2.dtype == np.float32 and ours.observation_space.shape == o1.shape
    np.testing.assert_array_equal(o1, o2)
    for _ in range(20):
        a = rng.uniform(-1, 1, plain.action_space.shape).astype(np.float32)
        np.testing.assert_array_equal(ours.step(a)[0], theirs.step(a)[0])

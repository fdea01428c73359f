"""train.py with ``policy: LinearMlpPolicy``, ``clone`` and ``critic_warmup``: the policy's
linear path starts as the named classical controller, the actor stays frozen during the critic's
warm-up, and the saved agent then acts as that controller; bad settings are refused by name."""

import numpy as np
import pytest
import yaml

import scole_gym  # noqa: F401  (registers the ids)

pytest.importorskip("stable_baselines3")

import gymnasium as gym

import agents
import train
from agents.hyperparams import validate_hyperparams
from baselines import make_baseline

from tests.tiny_config import ENV_ID, SMALL

KW = {**SMALL, "max_time_s": 4.0, "randomize": {"initial": 1.0}}
HP = {
    "policy": "LinearMlpPolicy", "policy_kwargs": {"net_arch": {"pi": [8], "vf": [8]}, "log_std_init": -3.0},
    "n_timesteps": 256, "n_envs": 4, "n_steps": 32, "batch_size": 64, "n_epochs": 2, "gamma": 0.995,
    "normalize": {"norm_obs": False, "norm_reward": True}, "env_kwargs": KW, "residual": {"base": None, "scale": 1.0},
    "vec_env": "batched", "clone": "lqr", "critic_warmup": 10_000, "eval": {"every": 256, "episodes": 1, "seed": 7},
}
ARGS = ["--no-progress", "--no-plots", "--no-baselines", "--verbose", "0"]


def test_cloned_policy_frozen_by_the_warmup_acts_as_its_controller(tmp_path):
    path = tmp_path / "clone_ppo.yml"
    path.write_text(yaml.safe_dump({ENV_ID: HP}))
    out = str(tmp_path / "run")
    train.run(["--hyperparams", str(path), "--out", out, "--seed", "0"] + ARGS)
    agent = agents.load(out)
    env = gym.make(ENV_ID, **KW)
    lqr = make_baseline("lqr", env)
    # LQR's own states: a batch of its rollout
    obs, _ = env.reset(seed=3)
    states = []
    for _ in range(60):
        states.append(obs)
        obs, _, term, trunc, _ = env.step(lqr.predict(obs)[0])
        if term or trunc:
            obs, _ = env.reset()
    states = np.array(states)
    want = lqr.predict(states)[0]
    ok = np.all(np.abs(want) < 0.99, axis=1)
    assert ok.sum() > 20
    np.testing.assert_allclose(agent.predict(states, deterministic=True)[0][ok], want[ok], atol=1e-4)


@pytest.mark.parametrize(
    "change, match",
    [
        ({"clone": "pid"}, "clone='pid' is not allowed; allowed: "),
        ({"policy": "MlpPolicy"}, "needs algo ppo with policy: LinearMlpPolicy"),
        ({"residual": {"base": "lqr", "scale": 0.1}}, "needs a pure policy at full authority"),
        ({"observation_transform": "linear"}, "needs observation_transform: asinh"),
        ({"critic_warmup": -1}, "critic_warmup=-1 is not allowed"),
        ({"critic_warmup": 2.5}, "critic_warmup=2.5 is not allowed"),
    ],
)
def test_bad_clone_settings_are_named(change, match):
    with pytest.raises(ValueError, match=match):
        validate_hyperparams({**HP, **change}, "ppo")


def test_critic_warmup_is_ppos_and_sacs_only():
    assert validate_hyperparams({"n_timesteps": 10, "critic_warmup": 5}, "sac")["critic_warmup"] == 5
    with pytest.raises(ValueError, match=r"critic_warmup=5 is not allowed for ARS; allowed: 0 \(it is PPO's and SAC's\)"):
        validate_hyperparams({"n_timesteps": 10, "n_delta": 2, "n_eval_episodes": 1, "critic_warmup": 5}, "ars")

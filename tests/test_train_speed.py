"""benchmarks/train_speed.py: the case syntax, the per-case settings and one tiny timed case."""

import os
import sys
import time

import pytest

pytest.importorskip("stable_baselines3")

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks"))

import train_speed  # noqa: E402

from tests.tiny_config import ENV_ID, PPO_HP, SMALL  # noqa: E402


@pytest.mark.parametrize(
    "text, match",
    [
        ("ppo:batched:256", "ALGO:VEC_ENV:N_ENVS:STEPS"),
        ("a2c:batched:256:1000", "algo='a2c'"),
        ("ppo:subproc:8:1000", "vec_env='subproc'"),
        ("ppo:batched:x:1000", "integers"),
        ("ppo:batched:0:1000", "N_ENVS must be >= 1"),
        ("ppo:batched:256:100", "STEPS >= N_ENVS"),
    ],
)
def test_bad_case(text, match):
    with pytest.raises(ValueError, match=match):
        train_speed.parse_case(text)


def test_case_keeps_the_algorithm():
    assert train_speed.parse_case("sac:dummy:1:3e3") == ("sac", "dummy", 1, 3000)
    # ARS: 0 copies keeps the file's (2 n_delta n_eval_episodes)
    assert train_speed.parse_case("ars:batched:0:1000") == ("ars", "batched", 0, 1000)
    ars = train_speed.case_hyperparams({"n_envs": 128, "n_delta": 16, "n_eval_episodes": 4}, "ars", "batched", 0, 5000)
    assert (ars["n_envs"], ars["n_timesteps"], ars["vec_env"]) == (128, 5000, "batched")
    # PPO: the file's rollout (8 x 1024 = 8192 steps per update) over 256 copies
    hp = {"n_envs": 8, "n_steps": 1024, "batch_size": 512}
    ppo = train_speed.case_hyperparams(hp, "ppo", "batched", 256, 200_000)
    assert (ppo["n_steps"], ppo["batch_size"], ppo["n_envs"], ppo["vec_env"]) == (32, 512, 256, "batched")
    # SAC: one gradient step per two transitions, with 16 copies too
    sac = train_speed.case_hyperparams({"n_envs": 1, "train_freq": 2, "gradient_steps": 1}, "sac", "batched", 16, 3000)
    assert sac["gradient_steps"] / (sac["train_freq"] * sac["n_envs"]) == 1 / 2
    assert sac["learning_starts"] == 300


def test_tiny_case_is_timed():
    hp = {**PPO_HP, "n_envs": 4, "vec_env": "batched", "n_steps": 16, "n_timesteps": 128, "residual": {"base": None, "scale": 1.0},
          "env_kwargs": SMALL}
    del hp["eval"]
    t0 = time.perf_counter()
    res = train_speed.run_case(ENV_ID, hp, "ppo")
    outer = time.perf_counter() - t0
    assert res["steps"] == 128
    assert 0.0 < res["env_share"] < 1.0 and 0.0 < res["env_cpu_share"] < 1.0
    # the timed interval is the training alone, within the call (building the env and the model is
    # left out), so its rate beats the call's
    assert 0.0 < res["wall_s"] < outer and res["steps_per_s"] > res["steps"] / outer
    # the env steps counted by the timing wrapper are the steps trained: its rate on the env's own
    # CPU time beats the training's on all of it
    assert res["env_steps_per_cpu_s"] > res["steps_per_cpu_s"]


def test_overrides():
    assert train_speed.parse_overrides(["n_epochs=2", "policy_kwargs={net_arch: [8]}"]) == {
        "n_epochs": 2, "policy_kwargs": {"net_arch": [8]}}
    with pytest.raises(ValueError, match="KEY=VALUE"):
        train_speed.parse_overrides(["n_epochs"])


@pytest.mark.parametrize("vec_env", ["batched", "reference"])
def test_sac_counts_its_gradient_steps(vec_env):
    """SAC's gradient steps are SB3's own count: one per ``train_freq`` interval once past
    ``learning_starts`` (200 steps, 2 per interval, from step 20: 90 intervals), on the SCOLE env
    and on the Pendulum-v1 reference alike; their rate is over the learner's time alone."""
    case = train_speed.parse_case(f"sac:{vec_env}:1:200")
    assert case == ("sac", vec_env, 1, 200)
    hp = {"n_envs": 1, "train_freq": 2, "gradient_steps": 1, "batch_size": 16, "policy_kwargs": {"net_arch": [8]},
          "residual": {"base": None, "scale": 1.0}, "env_kwargs": SMALL}
    hp = train_speed.case_hyperparams(hp, *case)
    assert hp["learning_starts"] == 20
    res = train_speed.run_case(ENV_ID, hp, "sac")
    assert res["steps"] == 200 and res["gradient_steps"] == 90
    assert res["gradient_steps_per_cpu_s"] > res["gradient_steps"] / res["cpu_s"]


def test_reference_is_for_sac():
    with pytest.raises(ValueError, match="for sac only"):
        train_speed.parse_case("ppo:reference:1:1000")

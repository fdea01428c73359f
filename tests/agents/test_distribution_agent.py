"""A learned policy trained on a maneuver distribution (a few hundred steps: the interface, not
the skill) flies any maneuver inside it on the bare id: ``agents.load`` carries the options of
its observation (the target entries, the library's record length), the evaluator does not call
a fixed maneuver inside the distribution a contradiction, and one outside it is a clear error."""

import math

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

import agents
import train
from scole_gym.evaluation import evaluate

ENV_ID = "scole_gym/OrbitSlew-v0"
DIST = {"axis": "random", "angle_deg": [5.0, 30.0], "n": 3, "seed": 1}
HP = {
    "policy": "MlpPolicy", "policy_kwargs": {"net_arch": {"pi": [8], "vf": [8]}, "log_std_init": -2.0},
    "n_timesteps": 128, "n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 1, "learning_rate": 1.0e-3,
    "normalize": False, "env_kwargs": {"maneuver": DIST, "n_modes": 2, "reference": "none"},
    "residual": {"base": None, "scale": 0.1}, "eval": {"every": 10_000, "episodes": 1, "seed": 7},
}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("dist")
    hp = tmp / "dist.yml"
    hp.write_text(yaml.safe_dump({ENV_ID: HP}))
    out = str(tmp / "run")
    train.run(["--hyperparams", str(hp), "--algo", "ppo", "--out", out, "--no-progress", "--no-plots", "--verbose", "0",
               "--no-baselines", "--final-episodes", "2"])
    return out


def test_the_agent_carries_its_distribution_interface(run):
    agent = agents.load(run)
    opts = agent.env_options
    assert opts["maneuver"] == DIST and opts["observe_target"] is True
    import gymnasium as gym

    assert opts["max_time_s"] == gym.make(ENV_ID, **HP["env_kwargs"]).unwrapped.max_time_s  # the library's record
    assert agent.model.observation_space.shape == (6 + 2 * 2 + 2 + 3,)  # the target's three entries


def test_a_fixed_maneuver_inside_the_distribution_flies_on_the_bare_id(run):
    agent = agents.load(run)
    inside = ((0.0, 0.0, 1.0), 12.0)
    res = evaluate(agent, ENV_ID, episodes=1, seed=3, env_kwargs={"maneuver": inside}, progress=False)
    ep = res.episodes[0]
    assert ep["maneuver"] == inside and ep["n_steps"] == round(agent.env_options["max_time_s"] / 0.05)
    assert res.env_kwargs["observe_target"] is True and res.env_kwargs["max_time_s"] == agent.env_options["max_time_s"]
    assert math.isfinite(ep["final_pointing_error_deg"])
    # and the distribution itself, each episode on its own maneuver
    res = evaluate(agent, ENV_ID, episodes=3, seed=0, progress=False)
    assert len({ep["maneuver"] for ep in res.episodes}) >= 2


def test_a_maneuver_outside_the_distribution_is_an_error_naming_both(run):
    agent = agents.load(run)
    with pytest.raises(ValueError, match=r"maneuver=\(\(0.0, 0.0, 1.0\), 45.0\), which lies outside it"):
        evaluate(agent, ENV_ID, episodes=1, env_kwargs={"maneuver": ((0.0, 0.0, 1.0), 45.0)}, progress=False)
    with pytest.raises(ValueError, match="outside it"):
        evaluate(agent, ENV_ID, episodes=1, env_kwargs={"maneuver": {"axis": "random", "angle_deg": [20.0, 40.0]}},
                 progress=False)
    obs = np.zeros(agent.model.observation_space.shape, np.float32)
    assert agent.predict(obs)[0].shape == (5,)

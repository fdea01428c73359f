"""Every shipped PPO and SAC hyperparameter file trains through train.py (a short run: a few
thousand steps on 2 copies of a 4-mode model flying 4 s records, the file's settings otherwise),
loads with ``agents.load`` and evaluates on the bare id (the agent brings the env options it
needs, these two included)."""

import glob
import math
import os

import gymnasium as gym
import pytest
import yaml

import scole_gym  # noqa: F401  (registers the ids)

pytest.importorskip("stable_baselines3")

import agents
import train
from scole_gym.evaluation import evaluate

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
FILES = sorted(os.path.relpath(p, ROOT) for p in glob.glob(os.path.join(ROOT, "agents", "hyperparams", "**", "*.yml"), recursive=True)
               if p.endswith(("_ppo.yml", "_sac.yml")))


def test_the_files_are_found():
    assert "agents/hyperparams/scratch/OrbitSlew-v0_ppo.yml" in FILES and len(FILES) >= 7


@pytest.mark.parametrize("path", FILES)
def test_a_shipped_file_trains_loads_and_evaluates_on_the_bare_id(path, tmp_path):
    algo = path.rsplit("_", 1)[1][:-4]
    with open(os.path.join(ROOT, path)) as f:
        env_id = next(k for k in yaml.safe_load(f) if k != "train.py")
    out = str(tmp_path / "run")
    train.run(["--algo", algo, "--env", env_id, "--hyperparams", os.path.join(ROOT, path), "--out", out, "--timesteps", "2000", "--n-envs", "2",
               "--env-kwargs", '{"n_modes": 4, "max_time_s": 4.0}', "--eval-every", "100000000", "--eval-episodes", "1",
               "--final-episodes", "1", "--no-progress", "--no-plots", "--no-baselines",
               "--verbose", "0"])
    agent = agents.load(out)
    assert agent.algo == algo
    res = evaluate(agent, env_id, episodes=1, seed=3, progress=False)
    assert agent.env_kwargs["n_modes"] == 4 and agent.env_kwargs["max_time_s"] == 4.0
    for key, value in agent.env_options.items():
        assert res.env_kwargs[key] == value
    ep = res.episodes[0]
    dt = gym.make(env_id, **agent.env_kwargs).unwrapped.task.dt
    assert math.isfinite(ep["return"]) and ep["n_steps"] == round(4.0 / dt)  # the agent's 4 s record (fixed length)

"""train.py on the batched path (``vec_env: batched``): a short PPO run with a residual base on
the whole batch, its periodic checkpoints and evaluations by step count, resume, and the saved
agent through ``agents.load`` and ``scole_gym.evaluation.evaluate``.

4 copies of the small env of ``tests/tiny_config.py`` (4 s records) with 32-step rollouts: one rollout is 128
steps (all copies together), so the step counts at which the callbacks fire are known exactly.
"""

import csv
import json
import os

import numpy as np
import pytest
import yaml

import scole_gym  # noqa: F401  (registers the ids)

pytest.importorskip("stable_baselines3")

import agents
import train
from agents.batched import BatchedVecEnv
from scole_gym.evaluation import evaluate

from tests.tiny_config import ENV_ID, PPO_HP, SMALL

KW = {**SMALL, "max_time_s": 4.0}  # 80-step episodes: every copy ends one in the first run
HP = {**PPO_HP, "env_kwargs": KW, "vec_env": "batched", "n_envs": 4, "n_steps": 32, "batch_size": 64, "n_timesteps": 512,
      "eval": {"every": 256, "episodes": 1, "seed": 7}, "checkpoint_every": 256}
ARGS = ["--no-progress", "--no-plots", "--no-baselines", "--verbose", "0"]


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_batched_ppo_run_checkpoints_evaluates_resumes_and_loads(tmp_path):
    path = tmp_path / "batched.yml"
    path.write_text(yaml.safe_dump({ENV_ID: HP}))
    out = str(tmp_path / "run")
    res = train.run(["--hyperparams", str(path), "--out", out, "--seed", "2"] + ARGS)
    model = res["model"]
    venv = model.get_env().venv  # under the VecNormalize
    assert isinstance(venv, BatchedVecEnv) and venv.num_envs == 4 and venv.base is not None
    assert res["num_timesteps"] == 512  # 4 rollouts of 4 x 32
    # evaluations at 0 and every 256 steps (at the first rollout start past the interval)
    assert [int(r["timesteps"]) for r in _rows(os.path.join(out, "eval_log.csv"))] == [0, 256, 512]
    # checkpoints by num_timesteps: 256 (periodic) and 512 (the end of learn)
    ckpts = sorted(n for n in os.listdir(os.path.join(out, "checkpoints")) if n.endswith(".zip") and "replay" not in n)
    assert len(ckpts) == 2, ckpts
    latest = json.load(open(os.path.join(out, "checkpoints", "latest.json")))
    assert latest["num_timesteps"] == 512
    assert yaml.safe_load(open(os.path.join(out, "hyperparams.yml")))["train.py"]["vec_env"] == "batched"
    # the episodes the training saw went through Monitor-style statistics (SB3's ep_info_buffer)
    assert len(model.ep_info_buffer) >= 4 and all(e["l"] == 80 for e in model.ep_info_buffer)

    # the saved agent: agents.load, then the shared evaluator on the run's env kwargs
    agent = agents.load(out)
    assert agent.num_timesteps == 512 and agent.env_kwargs == KW
    ev = evaluate(agent, ENV_ID, episodes=1, seed=7, env_kwargs=KW, progress=False)
    last = _rows(os.path.join(out, "eval_log.csv"))[-1]  # the run's own evaluation at 512 steps
    assert ev.summary["return"] == pytest.approx(float(last["return"]), rel=1e-9)
    assert ev.summary["final_pointing_error_deg"] == pytest.approx(float(last["final_pointing_error_deg"]), rel=1e-9)
    # the loaded agent acts as the in-memory model: normalized observation, base on the batch
    obs = venv.reset()
    vn = model.get_env()
    a, _ = model.predict(vn.normalize_obs(obs), deterministic=True)
    b, _ = venv.base.predict(obs)
    np.testing.assert_array_equal(agent.predict(obs, deterministic=True)[0],
                                  np.clip(b + venv.scale * np.clip(a, -1, 1), -1, 1).astype(np.float32))

    # resume: continues from the 512-step checkpoint on a batched env, to the new budget
    count = vn.ret_rms.count
    res2 = train.run(["--resume", "--out", out, "--timesteps", "768"] + ARGS)
    assert res2["num_timesteps"] == 768
    assert isinstance(res2["model"].get_env().venv, BatchedVecEnv)
    assert res2["model"].get_env().ret_rms.count > count  # the statistics went on from the checkpoint's
    assert [int(r["end_timesteps"]) for r in _rows(os.path.join(out, "train_log.csv"))] == [512, 768]
    assert json.load(open(os.path.join(out, "checkpoints", "latest.json")))["num_timesteps"] == 768
    assert [int(r["timesteps"]) for r in _rows(os.path.join(out, "eval_log.csv"))] == [0, 256, 512, 768]

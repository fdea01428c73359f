"""ARS (sb3-contrib, the ``contrib`` extra) through train.py: a tiny BatchedARS run that trains,
checkpoints, evaluates, resumes, and whose saved agent ``agents.load`` and ``evaluate`` take on
the bare id; the ARS hyperparameter checks; the ``observation_transform`` key on both vec envs.

The env is the small one of ``tests/tiny_config.py`` cut to 2 s records (40 steps at the orbit's
0.05 s control interval; no episode settles that soon), and ARS has ``n_delta`` 2 and one
episode per candidate: 4 copies, so every iteration is exactly 4 x 40 = 160 steps.
"""

import csv
import json
import math
import os
import sys
import zipfile

import numpy as np
import pytest
import yaml

import scole_gym  # noqa: F401  (registers the ids)

pytest.importorskip("stable_baselines3")
pytest.importorskip("sb3_contrib")

import gymnasium as gym
import torch

import agents
import train
from agents.hyperparams import from_file_document, validate_hyperparams
from scole_gym.envs.maneuvers import pair_of_info
from scole_gym.evaluation import evaluate

from tests.tiny_config import ENV_ID, PPO_HP, SMALL, plain_observations

KW = {**SMALL, "max_time_s": 2.0}
ITERATION = 4 * 40  # 2 n_delta x n_eval_episodes copies x 40 steps
ARS_HP = {"policy": "LinearPolicy", "n_timesteps": 300, "n_delta": 2, "n_top": 1, "n_eval_episodes": 1,
          "learning_rate": 0.02, "delta_std": 0.02, "env_kwargs": KW, "residual": {"base": None, "scale": 0.1}}
PROJECT = {"observation_transform": "linear", "eval": {"every": ITERATION, "episodes": 1, "seed": 7}}
ARGS = ["--no-progress", "--no-plots", "--no-baselines", "--verbose", "0"]


def _file(tmp_path, hp=None, project=None, name="ars.yml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump({ENV_ID: dict(ARS_HP if hp is None else hp), "train.py": dict(PROJECT if project is None else project)}))
    return str(path)


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def _saved_weights(model_zip):
    """The linear policy's matrix, read from the zip's ``policy.pth`` (not through SB3's load)."""
    with zipfile.ZipFile(model_zip) as z, z.open("policy.pth") as f:
        state = torch.load(f, map_location="cpu", weights_only=True)
    (key,) = [k for k in state if k.endswith("weight")]
    return state[key].numpy().astype(np.float64)


def _linear_by_hand(obs, tail=2):
    """The ``linear`` transform of the env's observation (linear units) by hand: its entries
    through float32 ``asinh(v) / asinh(1000)`` and back by float64 ``sinh`` (the round trip the
    shipped linear agents observed), the ``tail`` trailing entries (the two time entries, and the
    target's three on a distribution) as they are."""
    out = np.array(obs, dtype=np.float64)
    a = np.arcsinh(np.asarray(obs, np.float32)[..., :-tail]) * np.float32(1.0 / math.asinh(1000.0))
    out[..., :-tail] = np.sinh(a.astype(np.float64) * math.asinh(1000.0))
    return out


def _plain_observations(env_kwargs, n=30, seed=3):
    return plain_observations(env_kwargs, n, seed)


def test_ars_run_trains_checkpoints_resumes_and_loads_on_the_bare_id(tmp_path):
    from agents.ars import BatchedARS
    from agents.batched import BatchedVecEnv

    out = str(tmp_path / "run")
    res = train.run(["--algo", "ars", "--hyperparams", _file(tmp_path), "--out", out, "--seed", "1"] + ARGS)
    model = res["model"]
    assert isinstance(model, BatchedARS) and isinstance(model.env, BatchedVecEnv) and model.env.num_envs == 4
    # whole iterations until the budget (300) is reached: 2 x 160
    assert res["num_timesteps"] == 2 * ITERATION
    assert [int(r["timesteps"]) for r in _rows(os.path.join(out, "eval_log.csv"))] == [0, ITERATION, 2 * ITERATION]
    assert json.load(open(os.path.join(out, "checkpoints", "latest.json")))["num_timesteps"] == 2 * ITERATION
    cfg = json.load(open(os.path.join(out, "config.json")))
    assert cfg["algo"] == "ars" and cfg["observation_transform"] == "linear" and cfg["normalize"] is False
    saved = yaml.safe_load(open(os.path.join(out, "hyperparams.yml")))
    assert saved["train.py"]["observation_transform"] == "linear" and saved[ENV_ID]["n_envs"] == 4

    # the saved agent: scale * clip(W x_linear, -1, 1), W read from the zip, x computed by hand
    agent = agents.load(out)
    W = _saved_weights(os.path.join(out, "model.zip"))
    assert W.shape == (5, model.observation_space.shape[0]) and np.any(W != 0)  # zero_policy start, then trained
    obs = _plain_observations(KW)
    expected = 0.1 * np.clip(_linear_by_hand(obs) @ W.T, -1.0, 1.0)
    np.testing.assert_allclose(agent.predict(obs)[0], expected, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(agent.predict(obs[0])[0], expected[0], rtol=1e-5, atol=1e-7)
    # evaluate on the bare id: the agent brings its maneuver, modes and record length; the same
    # episode as the run's last periodic evaluation (seed 7 on the training kwargs)
    ev = evaluate(agent, ENV_ID, episodes=1, seed=7, progress=False)
    last = _rows(os.path.join(out, "eval_log.csv"))[-1]
    assert ev.summary["return"] == pytest.approx(float(last["return"]), rel=1e-9)

    # resume: one more iteration to the new budget, from the checkpoint's weights
    res2 = train.run(["--resume", "--out", out, "--timesteps", str(2 * ITERATION + 1)] + ARGS)
    assert res2["num_timesteps"] == 3 * ITERATION
    assert isinstance(res2["model"].env, BatchedVecEnv)
    assert [int(r["end_timesteps"]) for r in _rows(os.path.join(out, "train_log.csv"))] == [2 * ITERATION, 3 * ITERATION]
    assert json.load(open(os.path.join(out, "checkpoints", "latest.json")))["num_timesteps"] == 3 * ITERATION
    assert not np.array_equal(_saved_weights(os.path.join(out, "model.zip")), W)


def test_ars_schedule_progress_counts_the_steps_of_a_continued_run():
    """``learn(n, reset_num_timesteps=False)`` continues to ``num_timesteps + n``: half-way
    through 2 x 160 steps the progress left is 1/2 (sb3-contrib's ARS computed it against ``n``
    alone: 0, and below 0 after, where a ``lin_`` schedule gives a negative learning rate)."""
    from agents.ars import BatchedARS
    from agents.batched import BatchedVecEnv

    venv = BatchedVecEnv(ENV_ID, 4, KW, {"base": None, "scale": 0.1}, observation_transform="linear")
    model = BatchedARS("LinearPolicy", venv, n_delta=2, n_eval_episodes=1, learning_rate=lambda p: 0.02 * p, seed=0)
    model.learn(ITERATION)
    assert model.num_timesteps == ITERATION
    model.learn(ITERATION, reset_num_timesteps=False)
    assert model.num_timesteps == 2 * ITERATION
    assert model._current_progress_remaining == pytest.approx(0.5)


def test_shipped_ars_files():
    """The default ARS files are residuals over TimeOptimal; the pure ones run on after settling."""
    hp = agents.load_hyperparams(ENV_ID, "ars")
    assert agents.hyperparams_path(ENV_ID, "ars").endswith("OrbitSlew-v0_ars.yml")
    assert hp["n_envs"] == 2 * 16 * 4 and hp["vec_env"] == "batched" and hp["observation_transform"] == "linear"
    assert hp["residual"] == {"base": "time-optimal", "scale": 0.02, "base_kwargs": {}} and hp["normalize"] is False
    assert hp["env_kwargs"]["reference"] == "none"
    pure = agents.load_hyperparams(ENV_ID, "ars", os.path.join(os.path.dirname(agents.hyperparams_path(ENV_ID, "ars")), "pure", "OrbitSlew-v0_ars.yml"))
    assert pure["residual"] == {"base": None, "scale": 0.1, "base_kwargs": {}}
    assert pure["env_kwargs"]["terminate_on_settle"] is False
    lab = agents.load_hyperparams("scole_gym/LabSlew-v0", "ars")
    assert lab["residual"] == {"base": "time-optimal", "scale": 0.02, "base_kwargs": {}} and lab["n_envs"] == 128
    lab_pure = agents.load_hyperparams("scole_gym/LabSlew-v0", "ars", os.path.join(
        os.path.dirname(agents.hyperparams_path(ENV_ID, "ars")), "pure", "LabSlew-v0_ars.yml"))
    assert lab_pure["residual"]["base"] is None and lab_pure["env_kwargs"]["terminate_on_settle"] is False


@pytest.mark.parametrize(
    "change, match",
    [
        ({"n_top": 3}, r"n_top=3 is not allowed with n_delta=2"),
        ({"policy": "MlpPolicy"}, r"policy='MlpPolicy' is not allowed for ARS; allowed: \['LinearPolicy'\]"),
        ({"n_envs": 8}, r"n_envs=8 is not allowed for ARS: it is 2 \* n_delta \* n_eval_episodes = 4"),
        ({"normalize": True}, r"normalize=True is not allowed for ARS"),
        ({"vec_env": "dummy"}, r"vec_env='dummy' is not allowed for ARS"),
        ({"n_delta": 0}, r"n_delta=0 is not allowed; allowed: a whole number >= 1"),
        ({"delta_std": -0.1}, r"delta_std=-0.1 is not allowed"),
        ({"gamma": 0.99}, r"unknown key\(s\) \['gamma'\] for ARS"),
        ({"observation_transform": "log"}, r"observation_transform='log' is not allowed; allowed: \['asinh', 'linear'\]"),
    ],
)
def test_bad_ars_hyperparameters_are_refused(change, match):
    with pytest.raises(ValueError, match=match):
        validate_hyperparams({**ARS_HP, **change}, "ars")


def test_bad_ars_file_is_a_usage_error_before_anything_is_written(tmp_path, capsys):
    out = tmp_path / "run"
    path = _file(tmp_path, project={**PROJECT, "observation_transform": "sqrt"})
    with pytest.raises(train.UsageExit, match="observation_transform='sqrt' is not allowed"):
        train.run(["--algo", "ars", "--hyperparams", path, "--out", str(out)] + ARGS)
    with pytest.raises(train.UsageExit, match="n_top=5 is not allowed with n_delta=2"):
        train.run(["--algo", "ars", "--hyperparams", _file(tmp_path, {**ARS_HP, "n_top": 5}), "--out", str(out)] + ARGS)
    with pytest.raises(train.UsageExit, match="n_envs=3 is not allowed for ARS"):
        train.run(["--algo", "ars", "--hyperparams", _file(tmp_path), "--out", str(out), "--n-envs", "3"] + ARGS)
    assert not out.exists()


def test_algo_ars_without_sb3_contrib_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "sb3_contrib", None)  # import sb3_contrib -> ImportError
    monkeypatch.delitem(sys.modules, "agents.ars", raising=False)
    with pytest.raises(ImportError, match=r'the optional extra "contrib": pip install -e "\.\[contrib\]"'):
        agents.algo_class("ars")


@pytest.mark.parametrize("vec_env", ["dummy", "batched"])
def test_linear_observation_transform_on_both_vec_envs(vec_env):
    """PPO's training env with ``observation_transform: linear`` observes the plain env's
    observation (linear units) through the asinh and back (seed 5 on both)."""
    kw = {**SMALL, "randomize": {"initial": 1.0}}  # initial deviations of about a tolerance
    hp = validate_hyperparams({**PPO_HP, "env_kwargs": kw, "n_envs": 1, "vec_env": vec_env, "observation_transform": "linear"}, "ppo")
    venv = agents.make_vec_env(ENV_ID, hp, seed=5, normalize=False)
    plain, _ = gym.make(ENV_ID, **kw).reset(seed=5)
    obs = venv.reset()
    assert obs.dtype == np.float32 and venv.observation_space.shape == plain.shape
    np.testing.assert_allclose(obs[0], _linear_by_hand(plain), rtol=1e-6)
    np.testing.assert_allclose(obs[0], plain, rtol=1e-5)  # the env's own, to the rounding
    assert np.abs(agents.wrappers.transform_observation("asinh")(plain) - plain).max() > 0.5  # (which the default is not)
    venv.close()


@pytest.mark.parametrize("vec_env", ["dummy", "batched"])
def test_linear_observation_leaves_the_target_entries_as_they_are(vec_env):
    """On a maneuver distribution the observation ends with the two time entries and the
    target's three (the slew's rotation vector over pi): the linear transform leaves all five,
    on both vec envs and in a loaded agent (which knows them from its env options)."""
    from agents.inference import LoadedAgent

    kw = {**SMALL, "maneuver": {"axis": "random", "angle_deg": [5.0, 30.0], "n": 3, "seed": 2}, "randomize": {"initial": 1.0}}
    hp = validate_hyperparams({**PPO_HP, "env_kwargs": kw, "n_envs": 1, "vec_env": vec_env, "normalize": False,
                               "residual": {"base": None, "scale": 1.0},
                               "observation_transform": "linear"}, "ppo")
    venv = agents.make_vec_env(ENV_ID, hp, seed=5, normalize=False)
    plain, info = gym.make(ENV_ID, **kw).reset(seed=5)
    axis, angle = pair_of_info(info["maneuver"])
    np.testing.assert_allclose(plain[-3:], np.asarray(axis) * math.radians(angle) / math.pi, rtol=1e-6)
    obs = venv.reset()
    np.testing.assert_allclose(obs[0], _linear_by_hand(plain, tail=5), rtol=1e-5)
    np.testing.assert_array_equal(obs[0, -5:], plain[-5:])
    assert venv.observation_space.low[-5:].tolist() == [-1.0] * 5
    model = agents.make_agent("ppo", venv, hp, seed=0)
    cfg = {"algo": "ppo", "env_id": ENV_ID, "env_kwargs": kw, "residual": {"base": None, "scale": 1.0},
           "observation_transform": "linear"}
    expected, _ = model.predict(_linear_by_hand(plain, tail=5).astype(np.float32), deterministic=True)
    np.testing.assert_allclose(LoadedAgent(model, cfg).predict(plain)[0], np.clip(expected, -1, 1), rtol=1e-5, atol=1e-6)
    venv.close()


def test_observation_transform_round_trips_through_the_file_layout():
    from agents.hyperparams import to_file_document

    hp = validate_hyperparams({**ARS_HP, **PROJECT}, "ars")
    doc = to_file_document(ENV_ID, hp)
    assert doc["train.py"]["observation_transform"] == "linear" and "observation_transform" not in doc[ENV_ID]
    assert from_file_document(doc, ENV_ID, "ars") == hp


def test_loaded_ppo_agent_applies_the_linear_transform():
    """A PPO run recorded with ``observation_transform: linear``: the loaded agent's policy sees
    the plain observation through the asinh and back, as in training."""
    from agents.inference import LoadedAgent

    hp = validate_hyperparams({**PPO_HP, "normalize": False, "observation_transform": "linear"}, "ppo")
    venv = agents.make_vec_env(ENV_ID, hp, seed=0)
    model = agents.make_agent("ppo", venv, hp, seed=0)
    cfg = {"algo": "ppo", "env_id": ENV_ID, "env_kwargs": SMALL, "residual": {"base": None, "scale": 1.0},
           "observation_transform": "linear"}
    obs = _plain_observations({**SMALL, "randomize": {"initial": 1.0}})
    expected, _ = model.predict(_linear_by_hand(obs).astype(np.float32), deterministic=True)
    np.testing.assert_allclose(LoadedAgent(model, cfg).predict(obs)[0], np.clip(expected, -1, 1), rtol=1e-5, atol=1e-6)
    venv.close()

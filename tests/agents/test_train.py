"""Learned controllers: train.py end to end (short PPO and SAC runs), save/load, resume,
normalization round trip, corrupt checkpoints, the residual wrapper, SB3 tooling by id.

Every run is a few hundred steps on a small problem (orbit roll20, 4 modes, 15 s records) with
tiny networks, so that the module stays well under a minute on two cores; nothing here checks
that the agents learn (see the report of a real run for that).
"""

import csv
import json
import math
import os

import numpy as np
import pytest
import yaml

import scole_gym  # noqa: F401  (registers the ids)

torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

import agents
import train
from agents.persistence import CorruptFileError, MissingFileError

from scole_gym.wrappers import AsinhObservation, asinh_observation
from tests.tiny_config import ENV_ID, PPO_HP, SMALL, plain_observations

SAC_HP = {
    "policy": "MlpPolicy",
    "policy_kwargs": {"net_arch": [16, 16]},
    "n_timesteps": 160,
    "n_envs": 1,
    "buffer_size": 1000,
    "learning_starts": 40,
    "batch_size": 32,
    "train_freq": 4,
    "gradient_steps": 1,
    "learning_rate": 1.0e-3,
    "gamma": 0.99,
    "normalize": {"norm_obs": True, "norm_reward": False},
    "env_kwargs": SMALL,
    "residual": {"base": "lqr", "scale": 0.1},
    "eval": {"every": 80, "episodes": 1, "seed": 7},
}

#: the final table on the training dynamics only: these tests are about training, saving and
#: resuming, not the table (whose default, both dynamics, test_train_cli.py tests)
ONE_DYNAMICS = ["--final-dynamics", "perturbation", "--final-episodes", "2"]  # (the final table of a few episodes: its contents are not what these tests check)


def _yaml(tmp_path, name, hp):
    path = tmp_path / name
    path.write_text(yaml.safe_dump({ENV_ID: hp}))
    return str(path)


def _obs_batch(env_kwargs, n=40, seed=3):
    """Observations of the plain env along a TrackingLQR-free rollout with random actions."""
    return plain_observations(env_kwargs, n, seed)


def _read_csv(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def _vecnorm(model):
    from agents.callbacks import vecnormalize_of

    return vecnormalize_of(model)


def _expected_actions(model, vecnorm, base, scale, obs):
    """The action a residual agent must take, from the in-memory training objects: the policy
    of the asinh observation (normalized), the base of the env's own (linear units)."""
    seen = asinh_observation(obs)
    a, _ = model.predict(vecnorm.normalize_obs(seen) if vecnorm is not None else seen, deterministic=True)
    b, _ = base.predict(obs)
    return np.clip(b + scale * np.clip(a, -1, 1), -1, 1)


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ppo")
    hp = _yaml(tmp, "ppo.yml", PPO_HP)
    out = str(tmp / "run")
    res = train.run(["--algo", "ppo", "--hyperparams", hp, "--out", out, "--seed", "3", "--no-progress", "--verbose", "0"] + ONE_DYNAMICS)
    return res, out, hp


def test_ppo_run_writes_the_run_directory(ppo_run):
    res, out, _ = ppo_run
    assert res["num_timesteps"] >= 256
    for name in ("model.zip", "vecnormalize.pkl", "config.json", "hyperparams.yml", "eval_log.csv", "train_log.csv",
                 "evaluation.md", "evaluation.csv", "pointing_error_perturbation.png", "learning_curve.png"):
        assert os.path.isfile(os.path.join(out, name)), name
    assert not os.path.exists(os.path.join(out, "pointing_error_nonlinear.png"))  # not scored on it
    assert os.listdir(os.path.join(out, "tb"))
    latest = json.load(open(os.path.join(out, "checkpoints", "latest.json")))
    assert latest["num_timesteps"] == res["num_timesteps"]
    assert os.path.isfile(os.path.join(out, "checkpoints", latest["model"]))
    assert not [n for n in os.listdir(os.path.join(out, "checkpoints")) if n.endswith(".tmp")]
    # the table compares with the baselines that run on these kwargs
    table = open(os.path.join(out, "evaluation.md")).read()
    for name in ("ppo + tracking-lqr", "bang-bang", "lqr", "tracking-lqr"):
        assert f"| {name} |" in table
    rows = _read_csv(os.path.join(out, "eval_log.csv"))
    assert [int(r["timesteps"]) for r in rows][0] == 0 and int(rows[-1]["timesteps"]) == res["num_timesteps"]
    session = _read_csv(os.path.join(out, "train_log.csv"))[0]
    assert float(session["steps_per_s"]) > 0
    # the process's CPU time of the session (one torch thread here): at most its wall time, with a margin
    cpu, wall = float(session["cpu_s"]), float(session["wall_s"])
    assert 0 < cpu <= 1.1 * wall + 0.05
    steps = int(session["end_timesteps"]) - int(session["start_timesteps"])
    assert float(session["steps_per_cpu_s"]) == pytest.approx(steps / cpu, rel=1e-2)
    cfg = json.load(open(os.path.join(out, "config.json")))
    assert cfg["env_kwargs"] == SMALL and cfg["residual"]["base"] == "tracking-lqr" and cfg["algo"] == "ppo"
    # best/: the model of the highest evaluation return, a loadable run directory
    best = json.load(open(os.path.join(out, "best", "best.json")))
    assert best["return"] == max(float(r["return"]) for r in rows)
    assert agents.load(os.path.join(out, "best")).num_timesteps == best["timesteps"]


def test_ppo_save_load_predict_identical_and_normalization_round_trip(ppo_run):
    res, out, _ = ppo_run
    model, vn = res["model"], _vecnorm(res["model"])
    agent = agents.load(out)
    assert agent.env_kwargs == SMALL and agent.env_id == ENV_ID and agent.num_timesteps == res["num_timesteps"]
    # normalization statistics survive the round trip
    np.testing.assert_array_equal(agent.vecnormalize.obs_rms.mean, vn.obs_rms.mean)
    np.testing.assert_array_equal(agent.vecnormalize.obs_rms.var, vn.obs_rms.var)
    assert agent.vecnormalize.ret_rms.var == vn.ret_rms.var and agent.vecnormalize.clip_obs == vn.clip_obs
    obs = _obs_batch(SMALL)
    base = agents.make_base("tracking-lqr", agents.make_env(ENV_ID, SMALL))
    expected = _expected_actions(model, vn, base, 0.1, obs)
    got_batch, _ = agent.predict(obs, deterministic=True)
    got_single = np.array([agent.predict(o, deterministic=True)[0] for o in obs])
    np.testing.assert_array_equal(got_batch, expected.astype(np.float32))
    expected_single = np.array([_expected_actions(model, vn, base, 0.1, o) for o in obs], dtype=np.float32)
    np.testing.assert_array_equal(got_single, expected_single)
    # one row at a time or as a batch: the same up to float32 rounding of the batched matrix product
    np.testing.assert_allclose(got_single, got_batch, rtol=0, atol=1e-6)
    # the model zip path loads the same agent; so does the latest checkpoint (same step count)
    again = agents.load(os.path.join(out, "model.zip"))
    np.testing.assert_array_equal(again.predict(obs)[0], got_batch)
    ck = agents.RunDirectory(out).latest_checkpoint()
    from_ckpt = agents.load(ck["model"])
    np.testing.assert_array_equal(from_ckpt.predict(obs)[0], got_batch)
    # the loaded agent runs in the shared evaluator on a plain env built from its env_kwargs
    from scole_gym.evaluation import evaluate

    r = evaluate(agent, agent.env_id, episodes=1, seed=7, env_kwargs=agent.env_kwargs, progress=False)
    r2 = evaluate(agent.for_env, agent.env_id, episodes=1, seed=7, env_kwargs=agent.env_kwargs, progress=False)
    assert r.summary["return"] == r2.summary["return"]


def test_ppo_resume_continues_steps_and_logs(ppo_run, tmp_path):
    res, out, hp = ppo_run
    import shutil

    run2 = str(tmp_path / "resumed")
    shutil.copytree(out, run2)
    before = res["num_timesteps"]
    rows_before = _read_csv(os.path.join(run2, "eval_log.csv"))
    tb_before = sorted(os.listdir(os.path.join(run2, "tb")))
    res2 = train.run(["--resume", "--out", run2, "--timesteps", "512", "--no-progress", "--no-plots", "--verbose", "0"] + ONE_DYNAMICS)
    assert res2["num_timesteps"] > before and res2["num_timesteps"] >= 512
    assert res2["config"]["algo"] == "ppo"
    rows = _read_csv(os.path.join(run2, "eval_log.csv"))
    assert rows[: len(rows_before)] == rows_before and len(rows) > len(rows_before)
    steps = [int(r["timesteps"]) for r in rows]
    assert steps == sorted(steps) and steps[len(rows_before)] > before and steps[-1] == res2["num_timesteps"]
    assert sorted(os.listdir(os.path.join(run2, "tb"))) == tb_before  # the same TensorBoard run continues
    assert len(_read_csv(os.path.join(run2, "train_log.csv"))) == 2
    assert yaml.safe_load(open(os.path.join(run2, "hyperparams.yml")))[ENV_ID]["n_timesteps"] == 512
    # the resumed model started from the checkpoint's statistics: they keep accumulating
    assert _vecnorm(res2["model"]).obs_rms.count > _vecnorm(res["model"]).obs_rms.count
    # a run that already met its budget has nothing to train
    res3 = train.run(["--resume", "--out", run2, "--timesteps", "512", "--no-progress", "--no-plots", "--verbose", "0"] + ONE_DYNAMICS)
    assert res3["num_timesteps"] == res2["num_timesteps"]


def test_sac_run_save_load_resume(tmp_path):
    hp = _yaml(tmp_path, "sac.yml", SAC_HP)
    out = str(tmp_path / "sac")
    res = train.run(["--algo", "sac", "--hyperparams", hp, "--out", out, "--no-progress", "--no-plots", "--verbose", "0"] + ONE_DYNAMICS)
    model, vn = res["model"], _vecnorm(res["model"])
    assert res["num_timesteps"] == 160
    agent = agents.load(out)
    assert agent.algo == "sac" and agent.residual["base"] == "lqr"
    np.testing.assert_array_equal(agent.vecnormalize.obs_rms.mean, vn.obs_rms.mean)
    np.testing.assert_array_equal(agent.vecnormalize.obs_rms.var, vn.obs_rms.var)
    obs = _obs_batch(SMALL, n=20)
    base = agents.make_base("lqr", agents.make_env(ENV_ID, SMALL))
    np.testing.assert_array_equal(agent.predict(obs)[0], _expected_actions(model, vn, base, 0.1, obs).astype(np.float32))
    ck = agents.RunDirectory(out).latest_checkpoint()
    assert ck["replay_buffer"] and os.path.isfile(ck["replay_buffer"])
    res2 = train.run(["--resume", "--out", out, "--timesteps", "240", "--no-progress", "--no-plots", "--verbose", "0"] + ONE_DYNAMICS)
    assert res2["num_timesteps"] == 240 > res["num_timesteps"]
    assert res2["model"].replay_buffer.size() >= 160  # the buffer came back with the checkpoint
    steps = [int(r["timesteps"]) for r in _read_csv(os.path.join(out, "eval_log.csv"))]
    assert steps == sorted(steps) and steps[-1] == 240


def test_keyboard_interrupt_saves_a_checkpoint_then_resume(tmp_path):
    from stable_baselines3.common.callbacks import BaseCallback

    class Interrupt(BaseCallback):
        def _on_step(self):
            if self.num_timesteps >= 100:
                raise KeyboardInterrupt
            return True

    hp = _yaml(tmp_path, "ppo.yml", {**PPO_HP, "eval": {"every": 10_000, "episodes": 1, "seed": 7}})
    out = str(tmp_path / "int")
    with pytest.raises(KeyboardInterrupt):
        train.run(["--hyperparams", hp, "--out", out, "--no-progress", "--no-plots", "--verbose", "0"], callbacks=[Interrupt()])
    ck = agents.RunDirectory(out).latest_checkpoint()
    assert 100 <= ck["num_timesteps"] < 256
    assert agents.load(out).num_timesteps == ck["num_timesteps"]
    row = _read_csv(os.path.join(out, "train_log.csv"))[-1]
    assert row["interrupted"] == "True"
    res = train.run(["--resume", "--out", out, "--no-progress", "--no-plots", "--verbose", "0"] + ONE_DYNAMICS)
    assert res["num_timesteps"] >= 256


def test_missing_and_corrupt_files_give_clear_errors(ppo_run, tmp_path, capsys):
    import shutil

    _, out, _ = ppo_run
    run2 = str(tmp_path / "corrupt")
    shutil.copytree(out, run2)
    ck = agents.RunDirectory(run2).latest_checkpoint()
    with open(ck["model"], "r+b") as f:  # truncate the checkpoint zip
        f.truncate(os.path.getsize(ck["model"]) // 2)
    with pytest.raises(CorruptFileError, match=ck["model"]):
        train.run(["--resume", "--out", run2, "--timesteps", "1024", "--no-progress", "--verbose", "0"])
    with pytest.raises(CorruptFileError, match=ck["model"]):
        agents.load(ck["model"])
    with open(ck["vecnormalize"], "r+b") as f:
        f.truncate(10)
    with pytest.raises(CorruptFileError, match=ck["vecnormalize"]):
        agents.persistence.load_vecnormalize(ck["vecnormalize"])
    with open(os.path.join(run2, "model.zip"), "wb") as f:
        f.write(b"not a zip")
    with pytest.raises(CorruptFileError, match="model.zip"):
        agents.load(run2)
    missing = str(tmp_path / "nothing")
    os.makedirs(missing)
    with pytest.raises(MissingFileError, match="latest.json"):
        train.run(["--resume", "--out", missing, "--no-progress", "--verbose", "0"]) if os.path.exists(
            os.path.join(missing, "config.json")) else agents.RunDirectory(missing).latest_checkpoint()
    with pytest.raises(MissingFileError, match="config.json"):
        train.run(["--resume", "--out", missing, "--no-progress", "--verbose", "0"])
    with pytest.raises(MissingFileError, match="model.zip"):
        agents.load(missing)
    with pytest.raises(MissingFileError, match="nope.zip"):
        agents.load(str(tmp_path / "nope.zip"))
    os.unlink(os.path.join(run2, "checkpoints", "latest.json"))
    with pytest.raises(MissingFileError, match="latest.json"):
        train.run(["--resume", "--out", run2, "--no-progress", "--verbose", "0"])
    # a new run refuses to overwrite an existing one
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:
        train.run(["--out", out, "--no-progress", "--verbose", "0"])
    assert exc.value.code == 2 and "--resume" in capsys.readouterr().err


def test_residual_wrapper_applies_base_plus_scaled_action():
    import gymnasium as gym

    env = agents.ResidualWrapper(gym.make(ENV_ID, **SMALL), "tracking-lqr", scale=0.25)
    twin = gym.make(ENV_ID, **SMALL)  # the plain env, fed the expected applied action
    ref = agents.make_base("tracking-lqr", twin)
    assert env.action_space.shape == twin.action_space.shape
    assert float(env.action_space.low.min()) == -1.0 and float(env.action_space.high.max()) == 1.0
    obs, _ = env.reset(seed=0)
    tobs, _ = twin.reset(seed=0)
    n = env.action_space.shape[0]
    for k in range(30):
        a = np.zeros(n, np.float32) if k % 2 == 0 else np.ones(n, np.float32)
        b, _ = ref.predict(obs)
        expected = np.clip(b + 0.25 * a, -1.0, 1.0)
        obs, r, te, tr, info = env.step(a)
        np.testing.assert_array_equal(info["residual"]["base"], b)
        np.testing.assert_array_equal(info["residual"]["applied"], expected)
        if k % 2 == 0:
            np.testing.assert_array_equal(info["residual"]["applied"], b)  # a = 0: the base's own action
        tobs, tr_r, *_ = twin.step(expected)
        np.testing.assert_array_equal(obs, tobs)
        assert r == tr_r
    # per-actuator scale, and validation
    env2 = agents.ResidualWrapper(gym.make(ENV_ID, **SMALL), ref, scale=[0.1, 0.2, 0.3, 0.0, 0.0])
    np.testing.assert_allclose(env2.scale, [0.1, 0.2, 0.3, 0.0, 0.0])
    with pytest.raises(ValueError):
        agents.ResidualWrapper(gym.make(ENV_ID, **SMALL), ref, scale=[0.1, 0.2])
    with pytest.raises(ValueError):
        agents.make_base("pid", twin)


def test_sb3_tooling_by_id_only():
    """Standard SB3 tooling that knows only an id and a package to import."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    venv = make_vec_env("scole_gym:scole_gym/OrbitSlew-v0", n_envs=2, seed=0, env_kwargs=SMALL)
    obs = venv.reset()
    assert obs.shape == (2,) + venv.observation_space.shape
    obs, rew, done, info = venv.step(np.zeros((2,) + venv.action_space.shape, np.float32))
    assert rew.shape == (2,) and "pointing_error_deg" in info[0]
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=1, policy_kwargs={"net_arch": [8]}, seed=0)
    model.learn(32)
    assert model.num_timesteps == 32
    venv.close()


def test_shipped_hyperparameters_load_and_build():
    for env_id in ("scole_gym/OrbitSlew-v0", "scole_gym/LabSlew-v0"):
        for algo in ("ppo", "sac"):
            hp = agents.load_hyperparams(env_id, algo)
            assert hp["n_timesteps"] > 0 and hp["n_envs"] >= 1
            assert hp["residual"]["base"] in agents.BASES + (None,)
            assert hp["policy"] == "MlpPolicy" and "net_arch" in hp["policy_kwargs"]
            assert hp["normalize"] is False or set(hp["normalize"]) == {"norm_obs", "norm_reward", "clip_obs", "clip_reward"}
            kw = agents.hyperparams.sb3_kwargs(hp)
            assert "gamma" in kw and "learning_rate" in kw and "batch_size" in kw
    with pytest.raises(ValueError):
        agents.load_hyperparams("scole_gym/OrbitSlew-v0", "dqn")
    with pytest.raises(ValueError):
        agents.resolve_env_id("CartPole-v1")
    assert agents.resolve_env_id("orbit") == agents.resolve_env_id("OrbitSlew-v0") == "scole_gym/OrbitSlew-v0"


def test_pure_agent_has_no_base(tmp_path):
    hp = _yaml(tmp_path, "pure.yml", {**PPO_HP, "n_timesteps": 128, "residual": {"base": None}, "normalize": False,
                                      "eval": {"every": 10_000, "episodes": 1, "seed": 7}})
    out = str(tmp_path / "pure")
    res = train.run(["--hyperparams", hp, "--out", out, "--residual", "none", "--no-progress", "--no-plots", "--verbose", "0"]
                    + ONE_DYNAMICS)
    agent = agents.load(out)
    assert not agent.is_residual and agent.base is None and agent.vecnormalize is None
    obs = _obs_batch(SMALL, n=10)
    a, _ = res["model"].predict(asinh_observation(obs), deterministic=True)
    np.testing.assert_array_equal(agent.predict(obs)[0], np.clip(a, -1, 1).astype(np.float32))


def test_pure_agent_with_reduced_authority(tmp_path):
    """residual base None with scale < 1: the applied action is scale * a, in training and in
    agents.load's predict."""
    import gymnasium as gym

    hp = _yaml(tmp_path, "pure.yml", {**PPO_HP, "n_timesteps": 128, "residual": {"base": None, "scale": 0.05},
                                      "normalize": False, "eval": {"every": 10_000, "episodes": 1, "seed": 7}})
    out = str(tmp_path / "pure_scaled")
    res = train.run(["--hyperparams", hp, "--out", out, "--no-progress", "--no-plots", "--verbose", "0"] + ONE_DYNAMICS)
    agent = agents.load(out)
    assert not agent.is_residual
    obs = _obs_batch(SMALL, n=10)
    a, _ = res["model"].predict(asinh_observation(obs), deterministic=True)
    np.testing.assert_allclose(agent.predict(obs)[0], 0.05 * np.clip(a, -1, 1), rtol=1e-6)
    env = agents.make_env(ENV_ID, SMALL, {"base": None, "scale": 0.05})
    env.reset(seed=0)
    *_, info = env.step(np.ones(env.action_space.shape, np.float32))
    np.testing.assert_allclose(info["residual"]["applied"], 0.05)
    plain = agents.make_env(ENV_ID, SMALL, {"base": None, "scale": 1.0})  # (the policy's observation transform over the env)
    assert isinstance(plain, AsinhObservation) and not isinstance(plain.env, agents.ResidualWrapper)


def test_residual_over_time_optimal_and_baselines_on_their_own_options(tmp_path):
    """A residual over TimeOptimal needs reference="none"; the final comparison runs every
    baseline on the agent's env kwargs with the options it needs (tracking-lqr: bang-bang)."""
    from agents.report import compare

    kw = {**SMALL, "reference": "none"}
    env = agents.make_env(ENV_ID, kw, {"base": "time-optimal", "scale": 0.02}).env  # (under the observation transform)
    assert isinstance(env, agents.ResidualWrapper) and env.base.name == "time-optimal"
    with pytest.raises(ValueError, match="reference"):
        agents.make_env(ENV_ID, SMALL, {"base": "time-optimal", "scale": 0.02})  # the default bang-bang reference
    rows = compare([], ENV_ID, SMALL, episodes=1, seed=0, baselines=("tracking-lqr", "time-optimal"))
    assert [r[0] for r in rows] == ["tracking-lqr", "time-optimal"]
    assert all(res is not None for _, res, _ in rows), rows
    assert rows[0][1].env_kwargs["reference"] == "bang-bang" and rows[1][1].env_kwargs["reference"] == "none"
    assert rows[1][1].summary["settling_time_s"] < rows[0][1].summary["settling_time_s"]
    # a common option that contradicts what a baseline needs is an error, as in evaluate.py
    with pytest.raises(ValueError, match=r"'tracking-lqr' needs the env option reference='bang-bang'.*reference='none'"):
        compare([], ENV_ID, kw, episodes=1, seed=0, baselines=("tracking-lqr", "time-optimal"))


def test_no_baselines_evaluates_the_agent_only(tmp_path):
    """--no-baselines (what sweep.py passes): the final table holds the agent's rows alone, on
    each dynamics (the training one, whose rows sweep.py reports, first)."""
    hp = _yaml(tmp_path, "ppo.yml", {**PPO_HP, "n_timesteps": 128, "eval": {"every": 10_000, "episodes": 1, "seed": 7}})
    out = str(tmp_path / "agent_only")
    res = train.run(["--hyperparams", hp, "--out", out, "--no-progress", "--no-plots", "--no-baselines", "--verbose", "0",
                     "--final-episodes", "2"])
    names = [name for name, _, _ in res["rows"]]  # the final agent, and the best-evaluated one if it differs
    assert names[0] == "ppo + tracking-lqr" and all(n.startswith("ppo + tracking-lqr") for n in names), names
    assert math.isfinite(res["rows"][0][1].summary["return"])
    assert res["rows"][0][1].env_kwargs["dynamics"] == "perturbation"
    assert [(r["dynamics"], r["controller"]) for r in _read_csv(os.path.join(out, "evaluation.csv"))] == [
        (d, n) for d in ("perturbation", "nonlinear") for n in names]
    md = open(os.path.join(out, "evaluation.md")).read()
    assert "| lqr |" not in md and "Against its base" not in md and "no paired comparison" in md


def test_sigterm_saves_a_checkpoint(tmp_path):
    """`kill` (SIGTERM) of `python train.py` interrupts like Ctrl-C: checkpoint, model.zip, exit 130."""
    import signal
    import subprocess
    import sys
    import time

    hp = _yaml(tmp_path, "ppo.yml", {**PPO_HP, "n_timesteps": 10_000_000, "eval": {"every": 10_000_000, "episodes": 1, "seed": 7},
                                     "checkpoint_every": 128})
    out = tmp_path / "term"
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    proc = subprocess.Popen([sys.executable, os.path.join(root, "train.py"), "--hyperparams", hp, "--out", str(out),
                             "--no-progress", "--no-plots", "--verbose", "0"], cwd=root,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 120
        while not (out / "checkpoints" / "latest.json").exists():  # training has started
            assert proc.poll() is None and time.time() < deadline, proc.communicate()
            time.sleep(0.2)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert "interrupted at" in err
    assert (out / "model.zip").exists()
    ck = agents.RunDirectory(str(out)).latest_checkpoint()
    assert ck["num_timesteps"] >= 128 and agents.load(str(out)).num_timesteps == ck["num_timesteps"]
    assert _read_csv(str(out / "train_log.csv"))[-1]["interrupted"] == "True"


def test_evaluate_builds_a_residual_agents_base_for_the_evaluation_env(tmp_path):
    """A residual agent trained on the perturbation model and evaluated on the nonlinear one gets
    its base controller built for the nonlinear env (TimeOptimal: with the shooting correction)."""
    from scole_gym.evaluation import evaluate

    kw = {**SMALL, "reference": "none"}
    hp = _yaml(tmp_path, "to.yml", {**PPO_HP, "n_timesteps": 128, "env_kwargs": kw, "normalize": False,
                                    "residual": {"base": "time-optimal", "scale": 0.02},
                                    "eval": {"every": 10_000, "episodes": 1, "seed": 7}})
    out = str(tmp_path / "to")
    train.run(["--hyperparams", hp, "--out", out, "--no-progress", "--no-plots", "--no-baselines", "--verbose", "0"] + ONE_DYNAMICS)
    agent = agents.load(out)
    seen = []
    original = agent.for_env

    def spy(env):
        other = original(env)
        seen.append((env.unwrapped.task.opts.dynamics, other.base.correction))
        return other

    agent.for_env = spy
    res = evaluate(agent, ENV_ID, episodes=1, seed=0, env_kwargs={**kw, "dynamics": "nonlinear"})
    assert seen and seen[0][0] == "nonlinear" and seen[0][1] is not None  # the corrected base
    assert math.isfinite(res.summary["settling_time_s"])


def test_an_interrupt_during_a_save_comes_after_it(tmp_path):
    """Ctrl-C (or SIGTERM) while a checkpoint is written: the checkpoint completes and becomes the
    latest, then the KeyboardInterrupt comes (inside ``torch.save``'s writer it would come out as
    a RuntimeError of the zip writer, and the run would end without its interrupt path)."""
    import signal

    hp = agents.validate_hyperparams({**PPO_HP, "n_timesteps": 64, "residual": {"base": None}, "env_kwargs": SMALL}, "ppo")
    venv = agents.make_vec_env(ENV_ID, hp, seed=0)
    model = agents.make_agent("ppo", venv, hp, seed=0)
    run = agents.RunDirectory(str(tmp_path / "run"))
    run.write_run_files("ppo", ENV_ID, 0, hp)
    save = model.save

    def interrupted_save(f):
        os.kill(os.getpid(), signal.SIGINT)
        save(f)

    model.save = interrupted_save
    # Python's own Ctrl-C handler, whatever an earlier test of this worker process left: in the
    # full suite the interrupt did not come (SIGINT handled otherwise) where alone it did
    prev = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            run.save_checkpoint(model, _vecnorm(model))
        ck = run.latest_checkpoint()
        assert ck["num_timesteps"] == 0 and agents.load(ck["model"]).num_timesteps == 0
        with pytest.raises(KeyboardInterrupt):
            run.save_model(model)
        assert os.path.isfile(run.model_path)
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, prev)
    venv.close()


def test_a_log_keeps_the_columns_it_was_written_with(tmp_path):
    """A run's train_log.csv written before a column was added gets its later rows in its own
    columns (a resumed run from an earlier version), a new file all of them."""
    from agents.rundir import append_csv

    old = tmp_path / "old.csv"
    old.write_text("start_timesteps,end_timesteps,wall_s\n0,10,1.5\n")
    append_csv(str(old), ("start_timesteps", "end_timesteps", "wall_s", "cpu_s"), {"start_timesteps": 10,
               "end_timesteps": 20, "wall_s": 2.0, "cpu_s": 1.0})
    rows = _read_csv(str(old))
    assert list(rows[1]) == ["start_timesteps", "end_timesteps", "wall_s"] and rows[1]["end_timesteps"] == "20"
    new = tmp_path / "new.csv"
    append_csv(str(new), ("a", "b"), {"a": 1, "b": 2})
    assert _read_csv(str(new)) == [{"a": "1", "b": "2"}]

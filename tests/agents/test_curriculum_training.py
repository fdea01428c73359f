"""The curriculum in training (:class:`agents.callbacks.CurriculumCallback`, the ``curriculum``
key of a hyperparameter set): the same schedule as the env-side curriculum it replaced, a
resumed run that goes on with it, and the evaluation of a curriculum-trained agent at the
problem's 0.02 deg with nothing left out.

``curriculum_reference.json`` holds the runs of ``tests/agents/make_curriculum_reference.py``
made on main, where the curriculum was the env option ``env_kwargs["curriculum"]`` and each env
counted its own steps; here the callback drives the same schedule.  What is compared how:

* every copy's band and initial fraction at every step (``get_attr``), the infos' band and the
  dones are functions of step counts and of where episodes end: exactly;
* the fixed-action runs (no torch: numpy actions from a seeded generator) step the env's own
  float64 arithmetic, which is the same code on both trees: their rewards to 1e-12 relative,
  not bit for bit, as the batched path's products go through OpenBLAS, whose kernel (and
  summation order) is picked per CPU (~1e-16 per product over at most 20 steps of a stable
  episode: far below 1e-12, while a band off by one step of the schedule moves a reward by
  1e-3 or more);
* the PPO runs go through torch's float32 kernels (the policy's products, the gradients'
  reductions, Adam), which round differently on another CPU (~1e-7 relative per operation,
  grown through 3 updates): rewards and final parameters to 1e-4 relative (of each tensor's
  largest entry for the parameters, whose biases start at 0), three orders above that and far
  below what a changed band, rollout or update does; their bands exactly, given the same
  episode ends (a settle is a threshold test, off its edge by far more than 1e-4);
* the ARS run's candidates are near zero (zero policy, ``delta_std`` 1e-12), so its episodes
  end where the env's arithmetic says, whatever torch's rounding: the bands at every step and
  every iteration's start and the model's step count (the live copies' steps) exactly.
"""

import json
import math
import os

import numpy as np
import pytest
from stable_baselines3.common.callbacks import BaseCallback

from agents.callbacks import CurriculumCallback, copy_steps
from agents.factory import make_agent, make_vec_env
from agents.hyperparams import validate_hyperparams
from tests.agents.make_curriculum_reference import CASES, ENV_ID, KW, drive_fixed, run_ars, run_ppo

REFERENCE = os.path.join(os.path.dirname(__file__), "curriculum_reference.json")
RTOL_FLOAT64, RTOL_TORCH = 1e-12, 1e-4


def _reference(kind):
    with open(REFERENCE) as f:
        return json.load(f)[kind]


def _exactly(got, ref, keys):
    for key in keys:
        assert len(got[key]) == len(ref[key]), key
        for t, (a, b) in enumerate(zip(got[key], ref[key])):
            assert a == b, (key, t, a, b)


@pytest.mark.parametrize("name", list(CASES))
def test_fixed_actions_through_the_callback_fly_the_env_curriculum_s_bands(name):
    ref, got = _reference("fixed")[name], drive_fixed(name, old=False)
    _exactly(got, ref, ("attr", "bands", "dones"))
    np.testing.assert_allclose(got["rewards"], ref["rewards"], rtol=RTOL_FLOAT64, atol=0)
    n = CASES[name]["n_envs"]
    tols = {x for row in got["attr"] for x in row[:n]}
    assert len(tols) >= 4 and 0.02 in tols  # the band moved, to the problem's at the end
    assert 5 <= sum(map(sum, got["dones"])) < len(got["dones"]) * n  # episodes of many lengths


@pytest.mark.parametrize("name", list(CASES))
def test_ppo_with_the_callback_is_the_env_curriculum_s_run_to_float32_rounding(name):
    ref, got = _reference("ppo")[name], run_ppo(name, old=False)
    assert got["final_num_timesteps"] == ref["final_num_timesteps"]
    _exactly(got, ref, ("num_timesteps", "attr", "bands", "rollout_start"))
    np.testing.assert_allclose(got["rewards"], ref["rewards"], rtol=RTOL_TORCH, atol=0)
    assert len(got["params"]) == len(ref["params"])
    for a, b in zip(got["params"], ref["params"]):
        np.testing.assert_allclose(a, b, rtol=0, atol=RTOL_TORCH * np.max(np.abs(b)))


@pytest.mark.parametrize("chunked", [False, True], ids=["one-learn", "learn-per-iteration"])
def test_ars_with_the_callback_is_the_env_curriculum_s_schedule(chunked):
    """BatchedARS's ``num_timesteps`` counts the live copies only; the schedule follows each
    copy's own steps (every copy steps with the batch), as the env counted them, in one
    ``learn`` and in benchmarks/learnability.py's ``learn(1)`` an iteration."""
    ref, got = _reference("ars_chunked" if chunked else "ars"), run_ars(old=False, chunked=chunked)
    assert got["final_num_timesteps"] == ref["final_num_timesteps"]
    _exactly(got, ref, ("num_timesteps", "attr", "rollout_start"))
    steps = np.diff([0] + got["num_timesteps"])
    assert (steps < 8).any() and (steps == 8).any()  # some iterations' copies ended at different steps
    assert len({row[0] for row in got["rollout_start"]}) >= 10


def test_a_resumed_model_goes_on_with_its_copies_steps(tmp_path):
    """PPO and ARS, saved and loaded on a fresh env, begin where their copies' steps say:
    ``num_timesteps / n_envs`` for PPO, the saved ``copy_steps`` for ARS (not its
    ``num_timesteps / n_envs``: some of its episodes ended early)."""
    from stable_baselines3 import PPO

    from agents.ars import BatchedARS
    from tests.agents.make_curriculum_reference import ARS_CURRICULUM, ARS_HP, _ppo_hp, _recorder, hyperparams

    for algo, cls, hp, n in (("ppo", PPO, _ppo_hp("batched", old=False), 3 * 32 * 2),
                             ("ars", BatchedARS, hyperparams("ars", ARS_HP, ARS_CURRICULUM, old=False), 300)):
        model = make_agent(algo, make_vec_env(ENV_ID, hp, seed=1), hp, seed=1)
        model.learn(n, callback=CurriculumCallback(hp["curriculum"], model, randomize=KW["randomize"]))
        model.save(tmp_path / algo)
        s = copy_steps(model)
        if algo == "ars":
            assert s == model.copy_steps and s != model.num_timesteps / model.n_envs
        loaded = cls.load(tmp_path / algo, env=make_vec_env(ENV_ID, hp, seed=2))
        assert copy_steps(loaded) == s
        cb, rec = CurriculumCallback(hp["curriculum"], loaded, randomize=KW["randomize"]), _recorder()
        loaded.learn(1, callback=[cb, rec], reset_num_timesteps=False)
        assert rec.rec["rollout_start"][0] == [cb.band_after(s)[0]] * loaded.n_envs + [cb.band_after(s)[1]] * loaded.n_envs
        assert copy_steps(loaded) > s


def test_an_unprimed_callback_refuses_to_start():
    hp = validate_hyperparams({"n_timesteps": 1, "n_steps": 8, "batch_size": 8, "n_envs": 1, "env_kwargs": dict(KW)}, "ppo")
    model = make_agent("ppo", make_vec_env(ENV_ID, hp, seed=0), hp, seed=0)
    with pytest.raises(RuntimeError, match=r"prime\(model\)"):
        model.learn(8, callback=CurriculumCallback({"tolerance_deg": 1.0, "steps": 10}))


def test_the_callback_sets_the_band_of_the_next_resets_from_the_model_s_steps():
    """A reset with no step before it (learn's first, BatchedARS's at each iteration: at the
    training's start and after a rollout's end) begins its episode after s steps of its copy; a
    reset that a step makes (during a rollout), after s + 1 steps: the step that ends the episode."""
    cur = {"tolerance_deg": 2.0, "steps": 100}
    hp = validate_hyperparams({"n_timesteps": 1, "n_steps": 8, "batch_size": 8, "n_envs": 4, "vec_env": "batched",
                               "env_kwargs": dict(KW)}, "ppo")
    model = make_agent("ppo", make_vec_env(ENV_ID, hp, seed=0), hp, seed=0)
    model.num_timesteps = 4 * 30  # as a resumed model: 30 steps of each copy
    cb = CurriculumCallback(cur, model)
    venv = model.get_env()
    at = {s: [2.0 * 0.01 ** (s / 100)] * 4 for s in (30, 31, 40, 41)}
    venv.reset()
    assert venv.get_attr("tolerance_deg") == at[30]  # the first episodes: 30 steps
    cb.init_callback(model)
    for hook, s in ((lambda: cb.on_training_start({}, {}), 30), (cb.on_rollout_start, 31), (cb.on_step, 31),
                    (cb.on_rollout_end, 30)):
        hook()
        venv.reset()
        assert venv.get_attr("tolerance_deg") == at[s]
    model.copy_steps = 40  # a model that counts its copies' steps itself (BatchedARS) is read instead
    for hook, s in ((cb.on_step, 41), (cb.on_rollout_end, 40)):
        hook()
        venv.reset()
        assert venv.get_attr("tolerance_deg") == at[s]
    assert cb.band_after(250) == (0.02, 1.0)


# ---- through train.py: a resumed run, the final evaluation ------------------------------------------
class _FirstRollout(BaseCallback):
    """Every copy's band at the session's first rollout (ARS: its episodes, just reset)."""

    bands = None

    def _on_rollout_start(self):
        if self.bands is None:
            self.bands = self.training_env.get_attr("tolerance_deg")

    def _on_step(self):
        return True


def test_a_resumed_run_goes_on_with_the_schedule_and_the_evaluation_flies_the_problem(tmp_path):
    pytest.importorskip("sb3_contrib")
    import train
    import agents
    from scole_gym.evaluation import evaluate
    from tests.agents.test_train_ars import ARGS, ARS_HP, ITERATION, PROJECT, KW as ARS_KW, _file, _rows

    steps = 160  # per copy: the run's 2 x 160 steps over 4 copies are half of it
    cur = {"tolerance_deg": 1.0, "steps": steps}
    hp = {**ARS_HP, "env_kwargs": dict(ARS_KW)}
    out = str(tmp_path / "run")
    path = _file(tmp_path, hp, project={**PROJECT, "curriculum": cur})  # (the project's section: train.py's key)
    res = train.run(["--algo", "ars", "--hyperparams", path, "--out", out, "--seed", "1"] + ARGS)
    assert res["num_timesteps"] == 2 * ITERATION
    tol = res["model"].env.get_attr("tolerance_deg")[0]
    # the episodes of 40 steps: the last ones began at the 2 ITERATION / 4 steps of each copy, half the schedule
    assert tol == pytest.approx(1.0 * 0.02 ** ((2 * ITERATION / 4) / steps), rel=1e-12) == math.sqrt(0.02)
    assert res["hyperparams"]["curriculum"] == {**cur, "stages": None}
    agent = agents.load(out)
    assert "curriculum" not in agent.env_kwargs and "curriculum" not in agent.env_options
    ev = evaluate(agent, ENV_ID, episodes=1, seed=7, progress=False)
    assert ev.env_kwargs == agent.env_options | {"terminate_on_settle": False}  # nothing dropped: nothing to drop
    # the periodic evaluation (on the training kwargs as they are) saw the same episode, at 0.02 deg
    assert ev.summary["return"] == pytest.approx(float(_rows(f"{out}/eval_log.csv")[-1]["return"]), rel=1e-9)
    # a resumed run's fresh envs begin at the model's steps (its first iteration's episodes: after
    # 2 ITERATION / 4 steps of each copy, a reset before any step), and go on from there
    first = _FirstRollout()
    res2 = train.run(["--resume", "--out", out, "--timesteps", str(2 * ITERATION + 1)] + ARGS, callbacks=[first])
    assert res2["num_timesteps"] == 3 * ITERATION
    assert res["model"].copy_steps == 2 * ITERATION / 4  # (no episode ends early here: as num_timesteps / 4)
    assert first.bands == [pytest.approx(1.0 * 0.02 ** ((2 * ITERATION / 4) / steps), rel=1e-12)] * 4
    tol2 = res2["model"].env.get_attr("tolerance_deg")[0]
    assert tol2 == pytest.approx(1.0 * 0.02 ** ((3 * ITERATION / 4) / steps), rel=1e-12)
    assert 0.02 < tol2 < tol


def test_a_set_with_a_curriculum_in_env_kwargs_is_told_where_it_went():
    with pytest.raises(ValueError, match=r"env_kwargs.curriculum=.*'train.py' section"):
        validate_hyperparams({"n_timesteps": 1, "env_kwargs": {"curriculum": {"tolerance_deg": 1.0, "steps": 10}}}, "ppo")
    with pytest.raises(ValueError, match=r"curriculum\['initial'\]=0.5.*randomize\['initial'\] > 0"):
        validate_hyperparams({"n_timesteps": 1, "curriculum": {"initial": 0.5, "steps": 10}}, "ppo")
    hp = validate_hyperparams({"n_timesteps": 1, "curriculum": {"tolerance_deg": 1, "steps": 10}}, "ppo")
    assert hp["curriculum"] == {"tolerance_deg": 1.0, "steps": 10, "stages": None}
    assert "curriculum" not in validate_hyperparams({"n_timesteps": 1}, "ppo")  # none: left out


def test_the_file_layout_keeps_the_curriculum_in_the_project_section():
    from agents.hyperparams import PROJECT_SECTION, from_file_document, to_file_document

    hp = validate_hyperparams({"n_timesteps": 1, "curriculum": {"tolerance_deg": 2.0, "steps": 100}}, "ppo")
    doc = to_file_document(ENV_ID, hp)
    assert doc[PROJECT_SECTION]["curriculum"] == hp["curriculum"] and "curriculum" not in doc[ENV_ID]
    assert from_file_document(doc, ENV_ID, "ppo")["curriculum"] == hp["curriculum"]
    assert math.isclose(CurriculumCallback(hp["curriculum"]).band_after(50)[0], math.sqrt(2.0 * 0.02), rel_tol=1e-12)


class _Model:
    """A stand-in model for the callback: its env and step count."""

    def __init__(self, env, num_timesteps=0):
        self.env, self.num_timesteps, self.n_envs = env, num_timesteps, env.num_envs

    def get_env(self):
        return self.env


def _dummy(n=2, **kw):
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv

    return DummyVecEnv([lambda: gym.make(ENV_ID, **{**KW, **kw}) for _ in range(n)])


def test_a_new_env_gets_the_band_from_prime_and_from_the_training_s_start():
    """The band last set is the env's: after ``set_env`` (a new env) prime and the training's start set it again."""
    cb = CurriculumCallback({"tolerance_deg": 1.0, "steps": 100})
    first = _dummy()
    model = _Model(first)
    cb.prime(model)
    first.reset()
    assert first.get_attr("tolerance_deg") == [1.0, 1.0]
    model.env = second = _dummy()  # model.set_env(second)
    cb.prime(model)
    second.reset()
    assert second.get_attr("tolerance_deg") == [1.0, 1.0]
    model.env = third = _dummy()  # a new env after priming, before learn
    cb.init_callback(model)
    cb.on_training_start({}, {})
    third.reset()
    assert third.get_attr("tolerance_deg") == [1.0, 1.0]


def test_a_curriculum_with_initial_needs_no_randomize_argument_the_env_checks_the_fraction():
    cur = {"tolerance_deg": 1.0, "initial": 0.25, "steps": 100}
    env = _dummy(randomize={"initial": 1.0})
    CurriculumCallback(cur, _Model(env))  # (the env's randomize is read by the env: no randomize= needed)
    env.reset()
    assert env.get_attr("initial_fraction") == [0.25, 0.25]
    with pytest.raises(ValueError, match=r"initial_fraction=0.25 is not allowed; allowed: 1 only, without randomize\['initial'\] > 0"):
        CurriculumCallback(cur, _Model(_dummy(randomize={"initial": 0.0})))
    with pytest.raises(ValueError, match=r"curriculum\['initial'\]=0.25 is not allowed; allowed: only with randomize"):
        CurriculumCallback(cur, randomize={})  # (randomize given: checked against it)


def test_a_run_saved_with_the_env_option_curriculum_loads_with_it_moved_to_the_setting(tmp_path):
    """A run directory of before the move (``env_kwargs.curriculum`` in config.json and
    hyperparams.yml): agents.load's base / predict (no for_env) and an evaluation work, its
    resume configuration has the curriculum as the train.py section's setting, with a warning."""
    import shutil

    import yaml

    import agents
    from agents.rundir import RunDirectory
    from scole_gym.evaluation import evaluate

    src = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "docs", "results", "learned",
                       "runs", "ars_residual_s0")
    run = tmp_path / "run"
    shutil.copytree(src, run)
    cur = {"tolerance_deg": 0.2, "steps": 40000}
    cfg = json.loads((run / "config.json").read_text())
    cfg["env_kwargs"]["curriculum"] = cur
    (run / "config.json").write_text(json.dumps(cfg))
    doc = yaml.safe_load((run / "hyperparams.yml").read_text())
    doc[cfg["env_id"]]["env_kwargs"]["curriculum"] = cur
    (run / "hyperparams.yml").write_text(yaml.safe_dump(doc, sort_keys=False))
    with pytest.warns(UserWarning, match=r"env_kwargs.curriculum=.* is read as the 'train.py' section's curriculum"):
        agent = agents.load(str(run))
    assert "curriculum" not in agent.env_kwargs and agent.base is not None
    obs = np.zeros(agent.model.observation_space.shape, np.float32)
    assert agent.predict(obs)[0].shape == (5,)
    res = evaluate(agent, cfg["env_id"], episodes=1, seed=5000, progress=False)
    assert "curriculum" not in res.env_kwargs and len(res.episodes) == 1
    with pytest.warns(UserWarning, match="curriculum"):
        config = RunDirectory(str(run)).read_run_config(cfg["env_id"], cfg["algo"])
    assert config.curriculum == {**cur, "stages": None} and "curriculum" not in config.env_kwargs
    # an empty train.py section (``train.py:`` with nothing under it reads as None) takes the moved key too
    doc["train.py"] = None
    (run / "hyperparams.yml").write_text(yaml.safe_dump(doc, sort_keys=False))
    with pytest.warns(UserWarning, match="curriculum"):
        config = RunDirectory(str(run)).read_run_config(cfg["env_id"], cfg["algo"])
    assert config.curriculum == {**cur, "stages": None}


def test_the_callback_keeps_no_env_alive():
    """The band last set is remembered against a weak reference: an env the model no longer uses is
    freed with the callback alive (it had been held by the callback), and a new env at the same
    address, if one comes, still gets its band (the dead reference matches no env)."""
    import gc
    import weakref

    cb = CurriculumCallback({"tolerance_deg": 1.0, "steps": 100})
    first = _dummy()
    model = _Model(first)
    cb.prime(model)
    gone = weakref.ref(first)
    model.env = second = _dummy()
    del first
    gc.collect()
    assert gone() is None
    cb.prime(model)
    second.reset()
    assert second.get_attr("tolerance_deg") == [1.0, 1.0]

"""The curriculum in training (:class:`agents.callbacks.CurriculumCallback`, the ``curriculum``
key of a hyperparameter set): the same trajectory as the env-side curriculum it replaced, a
resumed run that goes on with the schedule, and the evaluation of a curriculum-trained agent at
the problem's 0.02 deg with nothing left out.

``curriculum_reference.json`` holds two tiny PPO runs (a ``DummyVecEnv`` of 2 under
``VecNormalize``, a continuous schedule of the band and the initial fraction; a
``BatchedVecEnv`` of 3, a staged one) made by :func:`_run` on main 3adac6f, where the curriculum
was the env option ``env_kwargs["curriculum"]`` and each env counted its own steps: every step's
rewards, every copy's band (``info["tolerance_deg"]``, ``get_attr``) and the SHA-256 of the final
policy parameters.  Here the callback drives the same schedule from ``model.num_timesteps``.
"""

import hashlib
import json
import math
import os

import numpy as np
import pytest
import torch
from stable_baselines3.common.callbacks import BaseCallback

from agents.callbacks import CurriculumCallback
from agents.factory import make_agent, make_vec_env
from agents.hyperparams import validate_hyperparams

ENV_ID = "scole_gym/OrbitSlew-v0"
KW = {"maneuver": "hold", "n_modes": 3, "max_time_s": 1.0, "randomize": {"initial": 1.0}}
CASES = {
    "dummy": dict(vec_env="dummy", n_envs=2, normalize=True, curriculum={"tolerance_deg": 1.0, "initial": 0.25, "steps": 80}),
    "batched": dict(vec_env="batched", n_envs=3, normalize=False,
                    curriculum={"tolerance_deg": 0.5, "initial": 0.5, "steps": 60, "stages": 3}),
}
REFERENCE = os.path.join(os.path.dirname(__file__), "curriculum_reference.json")


class _Record(BaseCallback):
    """Every step's rewards, its infos' band and every copy's band and fraction."""

    def __init__(self):
        super().__init__()
        self.rewards, self.bands, self.attr = [], [], []

    def _on_step(self):
        self.rewards.append([float(r) for r in self.locals["rewards"]])
        self.bands.append([float(i["tolerance_deg"]) if "tolerance_deg" in i else None for i in self.locals["infos"]])
        self.attr.append([float(t) for t in self.training_env.get_attr("tolerance_deg")]
                         + [float(f) for f in self.training_env.get_attr("initial_fraction")])
        return True


def _run(name):
    torch.set_num_threads(1)
    c = CASES[name]
    hp = validate_hyperparams({"n_timesteps": 1, "n_steps": 32, "batch_size": 32, "n_epochs": 1, "policy_kwargs": {"net_arch": [8]},
                               "n_envs": c["n_envs"], "vec_env": c["vec_env"], "normalize": c["normalize"], "env_kwargs": dict(KW),
                               "curriculum": c["curriculum"]}, "ppo")
    venv = make_vec_env(ENV_ID, hp, seed=5)
    model = make_agent("ppo", venv, hp, seed=5)
    rec = _Record()
    model.learn(32 * c["n_envs"] * 3, callback=[CurriculumCallback(hp["curriculum"], model, randomize=KW["randomize"]), rec])
    params = b"".join(p.detach().numpy().tobytes() for p in model.policy.parameters())
    return {"rewards": rec.rewards, "bands": rec.bands, "attr": rec.attr, "params_sha256": hashlib.sha256(params).hexdigest(),
            "num_timesteps": int(model.num_timesteps)}


@pytest.mark.parametrize("name", list(CASES))
def test_training_with_a_curriculum_is_the_env_curriculum_s_trajectory(name):
    with open(REFERENCE) as f:
        ref = json.load(f)[name]
    got = _run(name)
    assert got["num_timesteps"] == ref["num_timesteps"]
    for key in ("attr", "bands", "rewards"):  # bit for bit (JSON floats read back exactly)
        for t, (a, b) in enumerate(zip(got[key], ref[key])):
            assert a == b, (key, t, a, b)
        assert len(got[key]) == len(ref[key])
    assert got["params_sha256"] == ref["params_sha256"]
    tols = {x for row in got["attr"] for x in row[:CASES[name]["n_envs"]]}
    assert len(tols) >= 4 and 0.02 in tols  # the band moved (3 stages and the end), to the problem's at the end


def test_an_unprimed_callback_refuses_to_start():
    hp = validate_hyperparams({"n_timesteps": 1, "n_steps": 8, "batch_size": 8, "n_envs": 1, "env_kwargs": dict(KW)}, "ppo")
    model = make_agent("ppo", make_vec_env(ENV_ID, hp, seed=0), hp, seed=0)
    with pytest.raises(RuntimeError, match=r"prime\(model\)"):
        model.learn(8, callback=CurriculumCallback({"tolerance_deg": 1.0, "steps": 10}))


def test_the_callback_sets_the_band_of_the_next_resets_from_the_model_s_steps():
    """After the step that brings a copy to s steps, the band of a reset in the next step is
    that of s + 1 steps: a copy resets after its step, the one that ends the episode."""
    cur = {"tolerance_deg": 2.0, "steps": 100}
    hp = validate_hyperparams({"n_timesteps": 1, "n_steps": 8, "batch_size": 8, "n_envs": 4, "vec_env": "batched",
                               "env_kwargs": dict(KW)}, "ppo")
    model = make_agent("ppo", make_vec_env(ENV_ID, hp, seed=0), hp, seed=0)
    model.num_timesteps = 4 * 30  # as a resumed model: 30 steps of each copy
    cb = CurriculumCallback(cur, model)
    venv = model.get_env()
    venv.reset()
    assert venv.get_attr("tolerance_deg") == [2.0 * 0.01 ** 0.3] * 4  # the first episodes: 30 steps
    cb.init_callback(model)
    cb.on_training_start({}, {})
    venv.reset()
    assert venv.get_attr("tolerance_deg") == [2.0 * 0.01 ** 0.31] * 4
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
    # 2 ITERATION / 4 steps of each copy, + 1 as every reset after a step), and go on from there
    first = _FirstRollout()
    res2 = train.run(["--resume", "--out", out, "--timesteps", str(2 * ITERATION + 1)] + ARGS, callbacks=[first])
    assert res2["num_timesteps"] == 3 * ITERATION
    assert first.bands == [pytest.approx(1.0 * 0.02 ** ((2 * ITERATION / 4 + 1) / steps), rel=1e-12)] * 4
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

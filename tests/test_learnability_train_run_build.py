"""What :func:`agents.training.train_run` builds from each row's file (benchmarks/study/) is what the
row built at 0a4f338 (the record tests/data/learnability_rows.json, the machinery of
tests/learnability_capture.py and tests/test_learnability_rows.py): the same batched env,
normalization, model arguments, clone and curriculum, and a ``learn`` with train_run's callbacks.
The constructors are stand-ins; the capture ends at ``learn`` (nothing is trained, saved or
evaluated).  The intended differences, train_run's own ways, are written out by
:func:`through_train_run`; the study's evaluation (the record's ``evaluate``) is not train_run's
final table, which tests/test_learnability_train_run.py reads back from a run directory.  Every
row is built here: the six whose files stated what train_run did not do (``missing``) until its
settings for them (``behaviour_cloning``, ``ars_zero_time_weights``, ``eval_env_kwargs``, a budget of
0 steps) are built as recorded with the differences :func:`through_train_run` writes out."""

import json
import os
import sys

import pytest

from tests import learnability_capture as capture
from tests.test_learnability_rows import RECORD, _after_the_curriculum_move

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks"))

import learnability  # noqa: E402

#: the rows train_run builds: all of them (no file states anything missing)
ROWS = sorted(learnability.ROWS)
#: the run directory's TensorBoard folder in a model's arguments (its path is the test's)
TB = "<run>/tb"


class _Learned(Exception):
    """The capture's end: the model's ``learn`` was called (and recorded)."""


class _Built(capture._Recorder):
    """A stand-in constructor as :class:`tests.learnability_capture._Recorder`, whose object is
    ``make(calls, name, args, kwargs)``."""

    def __init__(self, calls, name, make, real=None):
        super().__init__(calls, name, real)
        self.make = make

    def __call__(self, *args, **kwargs):
        self.calls.append({"call": self.name, "args": capture.describe(list(args)), "kwargs": capture.describe(kwargs)})
        return self.make(self.calls, self.name, args, kwargs)


class _Env(capture._Dummy):
    """A stand-in env: the real env's ``task`` (what ``make_agent`` reads the observation's layout
    from) and, for a wrapper, the env it wraps (``venv``)."""


def _env(calls, name, args, kwargs):
    import gymnasium as gym

    env = _Env(calls, name)
    if name == "BatchedVecEnv":
        object.__setattr__(env, "task", gym.make(args[0], **args[2]).unwrapped.task)
    else:
        object.__setattr__(env, "venv", args[0])
    return env


class _Model(capture._Dummy):
    """A stand-in model: ``learn`` is recorded, then ends the capture (:class:`_Learned`)."""

    policy = None

    def get_env(self):  # (a run that trains nothing: its model's env before the saving)
        return None

    def learn(self, *args, callback=None, **kwargs):
        super().learn(*args, callback=callback, **kwargs)
        raise _Learned


def capture_train_run(name, monkeypatch, tmp_path):
    """The constructor calls of ``train_run`` on row ``name``'s file (seed 0, the budget 0 minutes
    as the record's), up to its ``learn``: a list of ``{call, args, kwargs}`` as
    :func:`tests.learnability_capture.capture_row` records them."""
    import stable_baselines3
    import stable_baselines3.common.vec_env as vec_env

    import agents.ars
    import agents.batched
    import agents.callbacks
    import agents.policies
    import agents.rundir
    import agents.shaping
    from agents.training import TrainOptions, train_run

    calls = []
    for obj, attr in ((agents.batched, "BatchedVecEnv"), (agents.shaping, "PotentialShaping"), (vec_env, "VecNormalize")):
        monkeypatch.setattr(obj, attr, _Built(calls, attr, _env))
    for obj, attr in ((stable_baselines3, "PPO"), (stable_baselines3, "SAC")):
        monkeypatch.setattr(obj, attr, _Built(calls, attr, lambda c, n, a, k: _Model(c, n)))
    monkeypatch.setattr(agents.ars, "BatchedARS", _Built(calls, "BatchedARS", lambda c, n, a, k: _Model(c, n), real=agents.ars.BatchedARS))
    monkeypatch.setattr(agents.callbacks, "CurriculumCallback", capture._Recorder(calls, "CurriculumCallback"))

    def clone(policy, teacher, env_id, env_kwargs, seed):
        calls.append({"call": "clone_controller", "args": capture.describe([teacher, env_id, env_kwargs]),
                      "kwargs": capture.describe({"seed": seed})})
        return [1.0] * 5

    monkeypatch.setattr(agents.policies, "clone_controller", clone)

    def behaviour_clone(policy, teacher, env_id, env_kwargs, transform, progress=False, **kwargs):
        # (progress: the fit's bar, no part of what is built; the record has no such argument)
        calls.append({"call": "behaviour_clone", "args": capture.describe([teacher, env_id, env_kwargs, transform]),
                      "kwargs": capture.describe(kwargs)})
        return 1.0, 0.5

    monkeypatch.setattr(agents.policies, "behaviour_clone", behaviour_clone)

    def saved(self, *args, **kwargs):  # (a run that trains nothing calls no learn: its capture ends at the saving)
        raise _Learned

    monkeypatch.setattr(agents.rundir.RunDirectory, "save_model", saved)
    row = learnability.ROWS[name]
    opts = TrainOptions(algo=row.algo, env=row.env_id, hyperparams=learnability.train_config(name, 0.0), seed=0, out=str(tmp_path / "run"),
                        baselines=False, plots=False, progress=False, verbose=0)
    with pytest.raises(_Learned):
        train_run(opts)
    tb = str(tmp_path / "run" / "tb")
    text = json.dumps(calls).replace(json.dumps(tb)[1:-1], TB)
    return json.loads(text.replace('"<_Env>"', '"<_Dummy>"').replace('"<_Model>"', '"<_Dummy>"'))  # (the record's stand-ins)


def _tag(value):
    return capture.describe(value)


def through_train_run(name, record):
    """What train_run builds of row ``name``, from what the row built at 0a4f338 (``record``, as
    :func:`tests.test_learnability_rows._after_the_curriculum_move` gives it; a new list).  The
    intended differences, train_run's own ways of building the same run:

    * the batched env gets the residual whole, ``base_kwargs`` ({}) included, as its fourth
      argument, and the neutral ``past_actions`` 0 and ``frame_stack`` 1
      (:func:`agents.factory.make_vec_env`);
    * ``VecNormalize`` gets the ``normalize`` setting's ``clip_obs`` and ``clip_reward`` (10, its
      own defaults);
    * the model gets the run directory's ``tensorboard_log`` and ``verbose`` 0, and a policy that
      reads the observation's layout (``LinearActorPolicy``, ``LinearMlpPolicy``) gets
      ``n_unscaled`` from the env (2 on ``roll20``: the time's, the policies' default);
    * the study's clone of LQR into the linear path (``behaviour_clone(teacher, env options,
      "asinh")``) is the ``clone`` setting's ``clone_controller(policy, teacher, env id, training
      env options, seed=10,000 + seed)``: the training env's options are the clone's with
      ``terminate_on_settle`` false, which the clone's rollouts set themselves;
    * ``learn`` is called once with train_run's arguments: the whole budget (PPO: rounded up to
      whole rollouts of ``n_envs x n_steps``; SAC: ``n_envs x train_freq``), its log name, a new
      count, no progress bar; its callbacks the curriculum's first (where there is one), the
      critic's warm-up where it has steps, then train_run's speed, checkpoints and evaluation
      and the wall-clock stop (the study's ``Stop``) last.  ARS, which the study trained in
      ``learn(1)`` calls (none at 0 minutes, so the record has none), gets the same one call;
    * the study's evaluation (``evaluate``) is not built: train_run's final table is its own (an
      evaluation env of its own, ``eval_env_kwargs``, changes nothing that is built);

    and the settings of the six rows the study's trainers alone did before them:

    * the study's MLP clone (``behaviour_clone(teacher, env options, "asinh")``, rows bc and bc-ppo)
      is the ``behaviour_cloning`` setting's ``agents.policies.behaviour_clone(policy, teacher, env
      id, training env options, transform, episodes=64, seed=10,000 + seed, epochs=300,
      batch_size=4096, learning_rate=0.001)``: the study's fit (its defaults, its 64 episodes from
      seed 10,000) on the training options, which differ from the clone's by
      ``terminate_on_settle`` false alone, which the rollouts set themselves;
    * ``ars_zero_time_weights`` (ars-moonshot-asinh-notime) sets ``zero_time_weights`` on the
      BatchedARS just after it is made (the study zeroed the policy's weights itself after each
      ``learn(1)``; none at 0 minutes);
    * the row that trains nothing (``nothing``: the record holds its evaluation alone) builds ARS's
      zero policy (:func:`_nothing_built`) and calls no ``learn``.
    """
    out = json.loads(json.dumps(record))
    if name == "nothing":
        return _nothing_built([c for c in out if c["call"] == "evaluate"][0])
    expected = []
    env = next(c for c in out if c["call"] == "BatchedVecEnv")
    for c in out:
        call = c["call"]
        if call == "BatchedVecEnv":
            kw = c["kwargs"]["dict"]
            residual = {"dict": {**kw.pop("residual")["dict"], "base_kwargs": {"dict": {}}}}
            c["args"]["list"].append(residual)
            kw.update(past_actions=_tag(0), frame_stack=_tag(1))
        elif call == "VecNormalize":
            c["kwargs"]["dict"].update(clip_obs=_tag(10.0), clip_reward=_tag(10.0))
        elif call in ("PPO", "SAC", "BatchedARS"):
            kw = c["kwargs"]["dict"]
            kw.update(tensorboard_log=_tag(TB), verbose=_tag(0))
            if c["args"]["list"][0] in ("<LinearActorPolicy>", "<LinearActorSACPolicy>", "<LinearMlpPolicy>"):
                kw["policy_kwargs"]["dict"].setdefault("n_unscaled", _tag(2))
            model = c
        elif call == "behaviour_clone":
            teacher, kw, transform = c["args"]["list"]
            assert transform == _tag("asinh")
            train_kw = env["args"]["list"][2]
            assert {**kw["dict"], "terminate_on_settle": _tag(False)} == train_kw["dict"]
            if model["args"]["list"][0] == "<LinearMlpPolicy>":
                c = {"call": "clone_controller", "args": {"list": [teacher, env["args"]["list"][0], train_kw]},
                     "kwargs": _tag({"seed": 10_000})}
            else:
                c = {"call": "behaviour_clone", "args": {"list": [teacher, env["args"]["list"][0], train_kw, transform]},
                     "kwargs": _tag({"episodes": 64, "seed": 10_000, "epochs": 300, "batch_size": 4096, "learning_rate": 0.001})}
        elif call.endswith(".learn"):
            c = _learn(model, c["callback"], c["args"]["list"][0]["int"], env)
        elif call == "evaluate":
            continue
        expected.append(c)
        if call == "BatchedARS" and name == "ars-moonshot-asinh-notime":
            expected.append({"call": "BatchedARS.zero_time_weights", "args": _tag([True]), "kwargs": {}})
    if model["call"] == "BatchedARS":  # (the record: no learn at 0 minutes)
        has_curriculum = any(c["call"] == "CurriculumCallback" for c in out)
        study_callbacks = {"class": "CallbackList", "callbacks": [{"class": "Stop"}] + has_curriculum * [{"class": "CurriculumCallback"}]}
        expected.append(_learn(model, study_callbacks, None, env))
    return expected


def _nothing_built(evaluation):
    """What train_run builds of the row that trains nothing, from the study's evaluation of its
    zero policy (``evaluation``, the record's call): the batched env of two copies (ARS's one
    candidate pair) on the evaluation's options less its dynamics, the zero policy's pure
    residual at the evaluated controller's authority and the default transform (the record's
    ``_t`` None: the env's own, asinh, observation then); BatchedARS's LinearPolicy at its zero
    start (``zero_policy``), one pair of candidates, one episode each; no ``learn``."""
    env_id, controller = evaluation["args"]
    held = controller["dict"]
    assert held["_t"] == {"None": None} and held["base_name"] == {"None": None}
    options = {k: v for k, v in evaluation["kwargs"]["dict"]["env_kwargs"]["dict"].items() if k != "dynamics"}
    residual = {"dict": {"base": {"None": None}, "base_kwargs": {"dict": {}}, "scale": held["scale"]}}
    env = {"call": "BatchedVecEnv", "args": {"list": [_tag(env_id), _tag(2), {"dict": options}, residual]},
           "kwargs": _tag({"observation_transform": "asinh", "past_actions": 0, "frame_stack": 1})}
    model = {"call": "BatchedARS", "args": {"list": [_tag("LinearPolicy"), "<_Dummy>"]},
             "kwargs": _tag({"device": "cpu", "n_delta": 1, "n_eval_episodes": 1, "seed": 0, "tensorboard_log": TB, "verbose": 0,
                             "zero_policy": True})}
    return [env, model]


def _learn(model, study_callback, n_timesteps, env):
    """train_run's ``learn`` call of the study's (its callbacks ``study_callback``, its budget
    ``n_timesteps``; None: the model's own) on ``model``'s recorded constructor call."""
    algo = model["call"]
    kw = model["kwargs"]["dict"]
    total = n_timesteps if n_timesteps is not None else 10**12
    if algo == "PPO":
        per = env["args"]["list"][1]["int"] * kw["n_steps"]["int"]
        total = -(-total // per) * per
    elif algo == "SAC":
        per = env["args"]["list"][1]["int"] * kw["train_freq"]["int"]
        total = -(-total // per) * per
    study = study_callback["callbacks"]
    assert study[-1:] == [{"class": "CurriculumCallback"}] or {"class": "CurriculumCallback"} not in study
    first = [c for c in study if c["class"] == "CurriculumCallback"]
    first += [c for c in study if c["class"] == "CriticWarmup" and c["steps"] != _tag(0)]
    assert [c["class"] for c in study if c["class"] not in ("CurriculumCallback", "CriticWarmup")] == ["Stop"]
    ours = [{"class": "SpeedCallback"}, {"class": "CheckpointCallback"}, {"class": "EvalCallback"}]
    name = "BatchedARS" if algo == "BatchedARS" else algo
    return {"call": f"{name}.learn", "args": {"list": []},
            "kwargs": _tag({"total_timesteps": total, "tb_log_name": "ARS" if algo == "BatchedARS" else algo, "reset_num_timesteps": True,
                            "progress_bar": False}),
            # (the wall-clock stop first: its clock starts before the evaluation at the start)
            "callback": {"class": "CallbackList", "callbacks": [{"class": "WallClockStop"}] + first + ours}}


def test_the_rows_built_here_are_every_row():
    assert len(ROWS) == 58 and set(ROWS) == set(RECORD)


@pytest.mark.parametrize("name", ROWS)
def test_train_run_builds_the_row_as_recorded(name, monkeypatch, tmp_path):
    got = capture_train_run(name, monkeypatch, tmp_path)
    assert got == through_train_run(name, _after_the_curriculum_move(name, RECORD[name]))

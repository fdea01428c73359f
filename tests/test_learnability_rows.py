"""benchmarks/learnability.py builds every row, from its file (benchmarks/study/), as it did
before its rows went through :class:`agents.config.RunConfig` and into files: the same batched env, normalization, shaping, model
arguments, behaviour cloning and evaluated controller (tests/learnability_capture.py; the
record tests/data/learnability_rows.json, made from the study at 0a4f338, its values tagged with
their types, the learn's budget and critic warm-up in it).  The record is kept as generated (its
``commit`` says what made it); the one intended difference since, the curriculum's move out of
the env (branch curric), is applied to the expectation by :func:`_after_the_curriculum_move`
for the rows of :data:`CURRICULUM_ROWS` alone, and the env's observing linear units (branch
obsunits) by :func:`_after_the_observation_units`.  Nothing is trained."""

import json
import os

import pytest

from tests import learnability_capture as capture

RECORD_PATH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "learnability_rows.json")
with open(RECORD_PATH) as _f:
    _DOC = json.load(_f)
RECORD = _DOC["rows"]
#: the code before the configuration type: the record must be made from it
SOURCE_COMMIT = "0a4f338"


def test_the_record_is_made_from_the_code_before_the_change():
    assert _DOC["commit"].startswith(SOURCE_COMMIT), _DOC["commit"]


def test_the_record_has_every_row():
    assert sorted(RECORD) == sorted(capture.learnability.ROWS)


#: the rows whose curriculum was an env option at 0a4f338 and is the row's ``curriculum`` setting
#: since the curriculum's move (benchmarks/learnability.py's ROW_SETTINGS["curriculum"])
CURRICULUM_ROWS = ("ars-curriculum", "ars-run-on-curriculum", "ppo-curriculum")


def _env_options(call):
    """The env options of a recorded BatchedVecEnv call (its third argument, a tagged dict)."""
    return call["args"]["list"][2]["dict"]


def _after_the_curriculum_move(row_name, record):
    """What row ``row_name`` builds since the curriculum's move, from its record at 0a4f338
    (a new list; the record is not changed).  For a row of :data:`CURRICULUM_ROWS` only:

    * the training env's options lose ``curriculum`` (the env holds no curriculum);
    * an ``agents.callbacks.CurriculumCallback(curriculum, model, randomize=...)`` is built after
      the model: the curriculum as ``agents.curriculum.check_curriculum`` gives it (the recorded
      one with ``stages`` None, its default), the env options' ``randomize``; for ARS after the
      BatchedARS and the settings made on it (its learn's callback: the study trains for
      ``minutes`` 0 here, so no learn is recorded), for PPO just before its learn, whose
      CallbackList gains it last.

    Every other row's expectation is its record unchanged."""
    if row_name not in CURRICULUM_ROWS:
        return record
    out = json.loads(json.dumps(record))
    (env,) = [c for c in out if c["call"] == "BatchedVecEnv"]
    options = _env_options(env)
    curriculum = options.pop("curriculum")["dict"]
    built = {"call": "CurriculumCallback", "args": {"list": [{"dict": {**curriculum, "stages": {"None": None}}}, "<_Dummy>"]},
             "kwargs": {"dict": {"randomize": options["randomize"]}}}
    calls = [c["call"] for c in out]
    if "BatchedARS" in calls:
        at = calls.index("BatchedARS") + 1
        while at < len(calls) and calls[at].startswith("BatchedARS."):
            at += 1
        assert "BatchedARS.learn" not in calls, row_name
    else:
        at = calls.index("PPO.learn")
        out[at]["callback"]["callbacks"].append({"class": "CurriculumCallback"})
    out.insert(at, built)
    return out


def test_the_curriculum_rows_are_those_whose_env_had_a_curriculum():
    had = sorted(name for name, calls in RECORD.items()
                 if any(c["call"] == "BatchedVecEnv" and "curriculum" in _env_options(c) for c in calls))
    assert had == sorted(CURRICULUM_ROWS)


def _after_the_observation_units(record):
    """What a row builds since the env observes linear units (branch obsunits), from its
    expectation before (a new list): the evaluated controller's transform ``_t`` of a row of
    ``transform: asinh``, None at 0a4f338 (the env's own observation was the asinh one), is the
    asinh transform's function (a partial, as the linear rows' was and is:
    :func:`test_the_evaluated_controller_transforms_the_linear_units`)."""
    out = json.loads(json.dumps(record))
    for call in out:
        if call["call"] == "evaluate":
            controller = call["args"][1]["dict"]
            if controller["_t"] == {"None": None}:
                controller["_t"] = "<partial>"
    return out


@pytest.mark.parametrize("name", sorted(RECORD))
def test_row_is_built_as_recorded(name, monkeypatch):
    want = _after_the_observation_units(_after_the_curriculum_move(name, RECORD[name]))
    assert capture.capture_row(name, monkeypatch) == want


@pytest.mark.parametrize("transform", ["asinh", "linear"])
def test_the_evaluated_controller_transforms_the_linear_units(transform):
    """The study's controller (``learnability._Policy``) observes the env's linear units through
    its row's transform: the asinh observation, or its round trip."""
    import numpy as np

    from scole_gym.wrappers import asinh_observation, asinh_round_trip

    seen = []
    policy = capture.learnability._Policy(lambda o: seen.append(o) or np.zeros(5, np.float32), 0.1, transform)
    obs = np.linspace(-50.0, 50.0, 16).astype(np.float32)
    policy.predict(obs)
    want = {"asinh": asinh_observation, "linear": asinh_round_trip}[transform](obs)
    np.testing.assert_array_equal(seen[0], want)


@pytest.mark.parametrize("transform", ["asinh", "linear"])
def test_the_evaluated_controller_leaves_an_observe_target_envs_target_as_it_is(transform):
    """On a maneuver distribution (``observe_target``: 5 trailing entries, the time's and the
    target's) the study's controller, built for the env (``for_env``), transforms the measured
    entries alone, as the env's transform wrapper does."""
    import gymnasium as gym
    import numpy as np

    import scole_gym  # noqa: F401
    from agents.wrappers import unscaled_entries, wrap_observation

    kw = {"maneuver": {"axis": "random", "angle_deg": [5, 30], "n": 2, "seed": 1}, "n_modes": 3}
    env = gym.make("scole_gym/OrbitSlew-v0", **kw)
    assert unscaled_entries(env) == 5
    wrapped = wrap_observation(gym.make("scole_gym/OrbitSlew-v0", **kw), transform)
    obs, _ = env.reset(seed=4)
    want, _ = wrapped.reset(seed=4)
    seen = []
    policy = capture.learnability._Policy(lambda o: seen.append(o) or np.zeros(5, np.float32), 1.0, transform).for_env(env)
    policy.predict(obs)
    np.testing.assert_array_equal(seen[0], want)

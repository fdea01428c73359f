"""The teacher's dataset (agents.teacher): its flights in the student's terms, its cache and its
resumption.  A small spec (3 modes, 0.5 s control interval, 2 maneuvers) keeps it fast."""

import os

import gymnasium as gym
import numpy as np
import pytest

import scole_gym  # noqa: F401
from agents import teacher as T
from scole_gym.envs.maneuvers import pair_of_info

SMALL = dict(n_maneuvers=2, episodes=2, n_modes=3, control_dt=0.5)


def test_the_time_optimal_flight_is_the_students_env_flown():
    spec = T.TeacherSpec(**SMALL)
    m = spec.maneuvers()[0]
    X, A, settle = T.fly_teacher(spec, m, "time-optimal", 1)
    env = T.fixed_env(spec, m, "none", {"randomize": {"initial": spec.initial}})
    obs, _ = env.reset(seed=1)
    assert X.shape == (env.unwrapped.max_episode_steps,) + env.observation_space.shape and A.shape[1] == 5
    pe = []
    for x, a in zip(X, A):  # the recorded actions, flown again, give the recorded observations (the student's: asinh)
        np.testing.assert_array_equal(T.student_observation(obs, env), x)
        obs, _, _, _, info = env.step(a)
        pe.append(info["pointing_error_deg"])
    assert settle == T.record_settling_time(pe, env.unwrapped.control_dt) < env.unwrapped.max_time_s


def test_a_tracking_lqr_flight_is_observed_as_the_student_observes():
    spec = T.TeacherSpec(**SMALL)
    m = spec.maneuvers()[1]
    student = T.fixed_env(spec, m, "none")
    obs, _ = student.reset(seed=0)
    task = student.unwrapped.task
    np.testing.assert_array_equal(T.observe_state(task, task), obs)  # the helper is the env's observation
    for _ in range(5):
        obs, *_ = student.step(np.full(5, 0.3, np.float32))
        np.testing.assert_array_equal(T.observe_state(task, task), obs)
    X, A, settle = T.fly_teacher(spec, m, "tracking-lqr", 0)
    np.testing.assert_array_equal(X[0], T.student_observation(student.reset(seed=0)[0], student))  # the same initial state
    assert np.all(np.abs(A) <= 1.0) and np.isfinite(settle)
    # the bang-bang reference's own command, over the limits, is the label while the slew runs
    own = T.fixed_env(spec, m, "bang-bang")
    own.reset(seed=0)
    _, _, _, _, info = own.step(np.zeros(5, np.float32))
    assert np.abs(A[0] - info["command"] / own.unwrapped.task.u_max).max() < 0.5


def test_the_student_observes_the_dataset_as_its_distribution_env_does():
    spec = T.TeacherSpec(**SMALL)
    data = T.load(spec, root=_root_for_module(), workers=1, progress=False)
    dist = gym.make("scole_gym/OrbitSlew-v0", **spec.env_kwargs(), terminate_on_settle=False)  # (fixed-length records)
    assert data.obs.shape[1:] == dist.observation_space.shape
    steps = dist.unwrapped.max_episode_steps
    checked = set()
    for seed in range(8):  # a nominal episode of the drawn maneuver starts where the teacher's did
        obs, info = dist.reset(seed=seed)
        j = data.maneuvers.index(pair_of_info(info["maneuver"]))
        if seed == 0 or j not in (0, 1):
            continue
        start = j * spec.episodes * steps
        np.testing.assert_array_equal(T.student_observation(obs, dist), data.obs[start])
        if data.teacher[j] == "time-optimal":  # its flight was the student's env flown: so is it here
            for i in range(20):
                obs, *_ = dist.step(data.act[start + i])
                np.testing.assert_allclose(T.student_observation(obs, dist), data.obs[start + i + 1], rtol=1e-5, atol=1e-6)
            checked.add(j)
    assert checked or "time-optimal" not in data.teacher


_ROOT = {}


def _root_for_module():
    import tempfile

    if "root" not in _ROOT:
        _ROOT["root"] = tempfile.mkdtemp(prefix="teacher-")
    return _ROOT["root"]


def test_the_cache_hits_misses_and_remakes_a_corrupt_file(tmp_path, monkeypatch):
    spec = T.TeacherSpec(**SMALL)
    root = str(tmp_path)
    out = T.build(spec, root, workers=1, progress=False)
    assert out == os.path.join(root, spec.key()) and sorted(os.listdir(out)) == ["m0000.npz", "m0001.npz", "spec.json"]
    first = T.load(spec, root, build_missing=False)
    steps = gym.make("scole_gym/OrbitSlew-v0", **spec.env_kwargs()).unwrapped.max_episode_steps
    assert len(first.obs) == len(first.act) == 2 * spec.episodes * steps
    assert first.teacher[0] in spec.teachers and first.settling_time_s.shape == (2, spec.episodes)
    # the teacher is the first to settle on the nominal episode
    with np.load(os.path.join(out, "m0000.npz")) as f:
        cands = {c.split(":")[0]: float(c.split(":")[1]) for c in f["candidates"].tolist()}
    assert first.teacher[0] == min(spec.teachers, key=lambda n: (cands[n], spec.teachers.index(n)))
    # a hit: nothing is flown again, and the data are the same
    made = []
    monkeypatch.setattr(T, "_one", lambda job: made.append(job[1]) or job[1])
    T.build(spec, root, workers=1, progress=False)
    assert made == []
    again = T.load(spec, root, build_missing=False)
    np.testing.assert_array_equal(again.obs, first.obs)
    np.testing.assert_array_equal(again.act, first.act)
    # a changed option is another dataset
    other = T.TeacherSpec(**{**SMALL, "episodes": 3})
    assert other.key() != spec.key() and T.directory(other, root) != out
    with pytest.raises(FileNotFoundError, match="python -m agents.teacher"):
        T.load(other, root, build_missing=False)
    # a corrupt file is made again, and only it
    monkeypatch.undo()
    with open(os.path.join(out, "m0001.npz"), "wb") as f:
        f.write(b"not a file of arrays")
    remade = []
    real = T._one
    monkeypatch.setattr(T, "_one", lambda job: remade.append(job[1]) or real(job))
    T.build(spec, root, workers=1, progress=False)
    assert remade == [1]
    np.testing.assert_array_equal(T.load(spec, root, build_missing=False).obs, first.obs)


@pytest.mark.parametrize("kwargs, match", [
    ({"dynamics": "linear"}, "dynamics='linear'"), ({"n_maneuvers": 0}, "n_maneuvers=0"),
    ({"teachers": ("lqg",)}, "teachers"), ({"initial": -1.0}, "initial=-1.0"), ({"config": "moon"}, "config='moon'"),
])
def test_bad_specs_name_the_value(kwargs, match):
    with pytest.raises(ValueError, match=match):
        T.TeacherSpec(**kwargs)

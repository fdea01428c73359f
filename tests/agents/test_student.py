"""The student (agents/student.py, train.py's ``student`` key): fitted to a tiny teacher dataset
(one maneuver of the orbit's distribution, 3 modes, a 0.5 s control interval) it flies that
maneuver near its teacher, loads with ``agents.load`` and flies a maneuver inside its
distribution (one outside it is a clear error), PPO's fine-tuning starts from its weights, and
bad options are refused by name."""

import math

import gymnasium as gym
import numpy as np
import pytest
import torch as th
import yaml

pytest.importorskip("stable_baselines3")

import agents
import train
from agents import teacher as T
from agents.hyperparams import validate_hyperparams
from agents.student import check_student, student_loss, teacher_spec
from baselines import make_baseline
from scole_gym.evaluation import evaluate

ENV_ID = "scole_gym/OrbitSlew-v0"
LIBRARY = {"axis": "random", "angle_deg": [5.0, 30.0], "n": 1, "seed": 29000}
KW = {"maneuver": LIBRARY, "n_modes": 3, "control_dt": 0.5, "reference": "none", "terminate_on_settle": False}
STUDENT = {"teacher": {"episodes": 2}, "base": "lqr", "epochs": 500, "batch_size": 256, "learning_rate": 1.0e-3,
           "dagger": {"rounds": 4, "maneuvers": 1, "epochs": 200}}
HP = {
    "policy": "LinearMlpPolicy",
    "policy_kwargs": {"net_arch": {"pi": [64, 64], "vf": [16]}, "log_std_init": -4.0, "saturate_linear": True},
    "n_timesteps": 0, "n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 2, "learning_rate": 1.0e-4, "gamma": 0.995,
    "normalize": {"norm_obs": False, "norm_reward": True}, "env_kwargs": KW, "vec_env": "batched",
    "eval": {"every": 10_000, "episodes": 1, "seed": 7},
}
ARGS = ["--no-progress", "--no-plots", "--no-baselines", "--verbose", "0", "--final-episodes", "1", "--final-dynamics", "perturbation"]


def _train(tmp, name, **change):
    hp = {**HP, "student": {**STUDENT, "root": str(tmp / "data")}, **change}
    path = tmp / f"{name}.yml"
    path.write_text(yaml.safe_dump({ENV_ID: hp}))
    out = str(tmp / name)
    train.run(["--hyperparams", str(path), "--out", out, "--seed", "0"] + ARGS)
    return out


@pytest.fixture(scope="module")
def clone(tmp_path_factory):
    """The clone alone (n_timesteps 0), its teacher's dataset made in the run."""
    tmp = tmp_path_factory.mktemp("student")
    return tmp, _train(tmp, "clone")


def _fly(ctl, spec, maneuver):
    env = T.fixed_env(spec, maneuver, "none")
    obs, _ = env.reset(seed=0)
    pe = []
    for _ in range(env.unwrapped.max_episode_steps):
        obs, _, terminated, truncated, info = env.step(ctl.predict(obs)[0])
        pe.append(info["pointing_error_deg"])
        if terminated or truncated:  # (diverged: the rest of the record is "infinitely far")
            break
    return np.array(pe + [math.inf] * (env.unwrapped.max_episode_steps - len(pe)))


def test_the_clone_flies_its_training_maneuver_near_its_teacher(clone):
    tmp, out = clone
    spec = teacher_spec(validate_hyperparams({**HP, "student": STUDENT}, "ppo")["student"], ENV_ID, KW)
    data = T.load(spec, root=str(tmp / "data"), build_missing=False)
    (m,) = data.maneuvers
    assert data.teacher == ["time-optimal"] and data.settling_time_s[0, 0] < 20.0
    student = _fly(agents.load(out), spec, m)
    env = T.fixed_env(spec, m, "none")
    env.reset(seed=0)
    alone = _fly(make_baseline("lqr", env), spec, m)  # its linear path alone: LQR, slow
    teacher = _fly(make_baseline("time-optimal", env), spec, m)
    t_teacher = T.record_settling_time(teacher, spec.control_dt)
    k = int(math.ceil(t_teacher / spec.control_dt))
    gap, gap_alone = (np.max(np.abs(pe[:k] - teacher[:k])) for pe in (student, alone))
    # the stated tolerance (measured on this tiny dataset, 2026-12-25: a gap of 2.40 deg where LQR
    # alone has 19.7 deg, 0.44 deg at the end; the 0.02 deg band is not reached, docs/training.md
    # "The student"): until the teacher settles the student's pointing error follows the teacher's
    # within 3 deg -- LQR alone, its linear path, does not (it slews slowly) -- and the student
    # ends within 0.75 deg of the target
    assert gap < 3.0 < gap_alone, (gap, gap_alone)
    assert student[-1] < 0.75, student[-1]


def test_the_student_loads_and_flies_a_maneuver_inside_its_distribution_only(clone):
    _, out = clone
    agent = agents.load(out)
    assert agent.model.policy.saturate_linear and agent.env_options["observe_target"] is True
    inside = ((0.0, 0.6, 0.8), 12.0)
    res = evaluate(agent, ENV_ID, episodes=1, seed=3, env_kwargs={"maneuver": inside, "n_modes": 3, "control_dt": 0.5},
                   progress=False)
    ep = res.episodes[0]
    assert ep["maneuver"] == inside and math.isfinite(ep["final_pointing_error_deg"])
    with pytest.raises(ValueError, match=r"which lies outside it"):
        evaluate(agent, ENV_ID, episodes=1, env_kwargs={"maneuver": ((0.0, 0.0, 1.0), 45.0), "n_modes": 3, "control_dt": 0.5},
                 progress=False)


def test_fine_tuning_starts_from_the_clones_weights(clone):
    tmp, out = clone
    tuned = _train(tmp, "tuned", n_timesteps=128, eval={"every": 10_000, "episodes": 1, "seed": 7})
    import csv

    with open(f"{tuned}/eval_log.csv") as f:
        rows = list(csv.DictReader(f))
    assert int(rows[0]["timesteps"]) == 0 and int(rows[-1]["timesteps"]) >= 128
    first = evaluate(agents.load(out), ENV_ID, episodes=1, seed=7, env_kwargs=KW, progress=False).summary
    assert float(rows[0]["return"]) == pytest.approx(first["return"], rel=1e-12)
    assert float(rows[0]["settling_time_s"]) == first["settling_time_s"] or math.isinf(first["settling_time_s"])
    a, b = agents.load(out).model.policy, agents.load(tuned).model.policy
    assert not th.equal(a.mlp_extractor.policy_net[0].weight, b.mlp_extractor.policy_net[0].weight)  # PPO moved it


def test_the_loss_asks_only_beyond_the_limit_where_the_teacher_is_saturated():
    target = th.tensor([[1.0, -1.0, 0.5]], dtype=th.float64)
    assert float(student_loss(th.tensor([[3.0, -2.0, 0.5]], dtype=th.float64), target)) == 0.0
    assert float(student_loss(th.tensor([[0.5, -1.0, 0.5]], dtype=th.float64), target)) == pytest.approx(0.25 / 3)
    assert float(student_loss(th.tensor([[1.0, -1.0, 0.7]], dtype=th.float64), target)) == pytest.approx(0.04 / 3)


@pytest.mark.parametrize(
    "change, match",
    [
        ({"epochs": -1}, r"student.epochs=-1 is not allowed"),
        ({"base": "pid"}, r"student.base='pid' is not allowed; allowed: 'lqr'"),
        ({"lr": 1.0}, r"unknown student key\(s\) \['lr'\]; allowed: \['teacher'"),
        ({"dagger": {"round": 2}}, r"unknown student.dagger key\(s\) \['round'\]"),
        ({"dagger": {"rounds": 1.5}}, r"student.dagger.rounds=1.5 is not allowed"),
        ({"teacher": {"n_modes": 4}}, r"student.teacher key\(s\) \['n_modes'\] are not allowed: the teacher's n_modes is env_kwargs.n_modes"),
        ({"teacher": {"teachers": ["pid"]}}, r"student.teacher: teachers=\('pid',\) is not allowed"),
        ({"learning_rate": 0}, r"student.learning_rate=0 is not allowed"),
    ],
)
def test_bad_student_options_are_named(change, match):
    with pytest.raises(ValueError, match=match):
        validate_hyperparams({**HP, "student": {**STUDENT, **change}}, "ppo")


@pytest.mark.parametrize(
    "change, match",
    [
        ({"policy": "MlpPolicy"}, r"student \(base 'lqr'\) needs algo ppo with policy: LinearMlpPolicy"),
        ({"clone": "lqr"}, r"student and clone='lqr' are not allowed together"),
        ({"normalize": {"norm_obs": True}}, r"student needs normalize.norm_obs: false"),
        ({"residual": {"base": "lqr", "scale": 0.1}}, r"student needs a pure policy at full authority"),
        ({"past_actions": 2, "policy": "MlpPolicy", "student": {**STUDENT, "base": None}},
         r"student and past_actions=2 are not allowed together; allowed: past_actions: 0"),
        ({"frame_stack": 3, "policy": "MlpPolicy", "student": {**STUDENT, "base": None}},
         r"student and frame_stack=3 are not allowed together; allowed: frame_stack: 1"),
        ({"n_timesteps": -1}, r"n_timesteps=-1 is not allowed"),
    ],
)
def test_a_student_refuses_what_it_cannot_fit(change, match):
    with pytest.raises(ValueError, match=match):
        validate_hyperparams({**HP, "student": STUDENT, **change}, "ppo")
    assert validate_hyperparams({**HP, "student": None, "n_timesteps": 1}, "ppo")["student"] is None
    with pytest.raises(ValueError, match=r"n_timesteps=0 is not allowed; allowed: an integer >= 1 \(0 only with a student"):
        validate_hyperparams({**HP, "student": None}, "ppo")


@pytest.mark.parametrize(
    "change, match",
    [
        ({"reference": "bang-bang"}, r"env_kwargs.reference='bang-bang' is not allowed; allowed: 'none'"),
        ({"maneuver": "roll20"}, r"env_kwargs.maneuver='roll20' is not allowed; allowed: a library of the distribution"),
        ({"observe_target": False}, r"env_kwargs sets \['observe_target'\], which the teacher's data does not follow"),
    ],
)
def test_a_student_env_that_its_teacher_cannot_make_is_a_user_error(change, match, tmp_path, capsys):
    hp = {**HP, "env_kwargs": {**KW, **change}, "student": {**STUDENT, "root": str(tmp_path / "data")}}
    path = tmp_path / "bad.yml"
    path.write_text(yaml.safe_dump({ENV_ID: hp}))
    with pytest.raises(SystemExit):
        train.run(["--hyperparams", str(path), "--out", str(tmp_path / "run")] + ARGS)
    assert __import__("re").search(match, capsys.readouterr().err)
    assert not (tmp_path / "run").exists() and not (tmp_path / "data").exists()  # nothing made


def test_the_shipped_file_is_a_student_of_the_default_teacher_dataset():
    """agents/hyperparams/student/OrbitSlew-v0_ppo.yml: a valid set whose teacher is the dataset
    its header's command makes (``python -m agents.teacher --maneuvers 64 --dynamics
    perturbation``: TeacherSpec's defaults)."""
    from agents.hyperparams import DEFAULT_HYPERPARAMS_DIR, load_hyperparams

    hp = load_hyperparams(ENV_ID, "ppo", f"{DEFAULT_HYPERPARAMS_DIR}/student/OrbitSlew-v0_ppo.yml")
    assert hp["student"]["base"] == "lqr" and hp["policy_kwargs"]["saturate_linear"] is True
    assert teacher_spec(hp["student"], ENV_ID, hp["env_kwargs"]) == T.TeacherSpec(n_maneuvers=64, dynamics="perturbation")

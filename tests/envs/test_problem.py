"""SlewProblem: the frozen nominal problem that the baselines and the bounds read."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import scole_gym  # noqa: F401  (registers the ids)
from scole_gym.envs.problem import SlewProblem, problem_of
from scole_gym.envs.reward import TOLERANCE_DEG

FAST = dict(n_modes=4, max_time_s=6.0)


def test_problem_of_an_env_its_task_and_itself():
    env = gym.make("scole_gym/OrbitSlew-v0", **FAST)
    problem = env.unwrapped.task.problem
    assert isinstance(problem, SlewProblem)
    assert problem_of(env) is problem and problem_of(env.unwrapped.task) is problem and problem_of(problem) is problem
    assert problem.max_steps == 120 and problem.dt == 0.05  # 6 s at the orbit's default 0.05 s
    with pytest.raises(ValueError, match="expected a scole_gym slew environment"):
        problem_of(object())


def test_problem_is_frozen():
    problem = problem_of(gym.make("scole_gym/LabSlew-v0", **FAST))
    with pytest.raises(dataclasses.FrozenInstanceError):
        problem.dt = 1.0
    with pytest.raises(ValueError, match="read-only"):
        problem.du_lo[0, 0] = 0.0
    changed = problem.replace(observation="sensors")
    assert changed.observation == "sensors" and problem.observation == "state"


@pytest.mark.parametrize("maneuver", ["roll20", "hold"])
def test_initial_state_is_the_reset_state(maneuver):
    env = gym.make("scole_gym/OrbitSlew-v0", maneuver=maneuver, **FAST)
    env.reset(seed=0)
    x0 = problem_of(env).initial_state()
    np.testing.assert_array_equal(x0, env.unwrapped.task.sim.deviation()[0])
    _, info = env.reset(seed=0)
    if maneuver == "roll20":
        assert not x0.any()
    else:  # the hold starts ringing: the LOS out of the tolerance
        assert info["pointing_error_deg"] > 2 * TOLERANCE_DEG


def test_initial_state_spread():
    env = gym.make("scole_gym/OrbitSlew-v0", randomize={"initial": 0.5}, **FAST)
    problem = problem_of(env)
    assert problem.initial_spread == 0.5
    assert not problem.initial_state().any()
    x = problem.initial_state(np.random.default_rng(1))
    assert np.all(np.abs(x) <= 0.5 * problem.state_scale) and np.all(x != 0.0)


def test_a_baseline_built_on_the_problem_equals_one_built_on_the_env():
    from baselines import LQR

    env = gym.make("scole_gym/OrbitSlew-v0", **FAST)
    np.testing.assert_array_equal(LQR(problem_of(env)).K, LQR.from_env(env).K)


def test_sensor_readings_read_the_problem_only():
    from scole_gym.envs.sensors import sensor_readings

    env = gym.make("scole_gym/OrbitSlew-v0", observation="sensors", **FAST)
    problem = problem_of(env)
    before = set(vars(env.unwrapped.task))
    x = np.zeros((2, problem.n_x))
    y = sensor_readings(problem, x, np.zeros((2, 3 + problem.nominal_model.dynamics.n_p)), np.array([0.0, 1.0]))
    assert y.shape == (2, 14)
    assert not y[:, :12].any()  # at rest on the nominal: no rate, no acceleration
    # the LOS reading of the nominal at t = 0 is the 20 deg roll still to go (small-angle components)
    assert np.linalg.norm(y[0, 12:]) > 0.1
    env.reset(seed=0)
    env.step(env.action_space.sample())
    assert set(vars(env.unwrapped.task)) == before  # the sensors keep no state in the task

"""Batched baselines: ``predict`` on an ``(n, obs)`` batch gives every row what it gets alone.

The batch goes through ``Baseline.commands`` (array operations); the reference is the same
controller called row by row (``command`` / ``predict`` on a 1-D observation).  The observations
come from a real closed-loop rollout of each controller, with a randomized initial state and
random action noise so that the states are not the nominal ones, through the slew and after it,
plus rows whose time entry lies before the start or past the end of the record.
"""

import gymnasium as gym
import numpy as np
import pytest

import scole_gym  # noqa: F401  (registers the ids)
from baselines import make_baseline

ORBIT = "scole_gym/OrbitSlew-v0"
LAB = "scole_gym/LabSlew-v0"


def _rollout(env_id, name, seed=1, **kwargs):
    """(controller, observations) of one episode of ``name`` with action noise in +-0.2."""
    env = gym.make(env_id, maneuver="roll20", n_modes=4, randomize={"initial": 2.0}, **kwargs)
    ctrl = make_baseline(name, env)
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    rows = [obs]
    while True:
        act = np.clip(ctrl.predict(obs)[0] + rng.uniform(-0.2, 0.2, env.action_space.shape), -1.0, 1.0)
        obs, _, terminated, truncated, _ = env.step(act.astype(np.float32))
        if terminated or truncated:
            break
        rows.append(obs)
    rows = np.array(rows)
    before, after = rows[5].copy(), rows[-5].copy()
    before[-2], after[-2] = -0.1, 1.5  # t < 0 and t beyond the record (and the controllers' horizons)
    return ctrl, np.vstack([rows, before, after])


def _check(ctrl, obs):
    rows = np.array([ctrl.predict(o)[0] for o in obs])
    batch, state = ctrl.predict(obs)
    assert state is None and batch.dtype == np.float32 and batch.shape == rows.shape
    np.testing.assert_array_equal(batch, rows)
    # the physical commands too, before the saturation and the float32 cast
    cmds = np.array([ctrl.command(o.astype(float)) for o in obs])
    np.testing.assert_array_equal(ctrl.commands(obs.astype(float)), cmds)
    # not a vacuous comparison: the commands vary from row to row
    assert np.unique(np.round(cmds / ctrl.u_max_act, 9), axis=0).shape[0] > len(obs) // 2
    return cmds


@pytest.mark.parametrize(
    "env_id, name, kwargs",
    [
        (ORBIT, "lqr", {"max_time_s": 16.0}),
        (ORBIT, "tracking-lqr", {"max_time_s": 16.0}),
        (ORBIT, "time-optimal", {"max_time_s": 8.0, "reference": "none"}),
        (LAB, "time-optimal", {"max_time_s": 4.0, "reference": "none"}),
    ],
)
def test_feedback_baselines_batch_equals_rows(env_id, name, kwargs):
    ctrl, obs = _rollout(env_id, name, **kwargs)
    k = ctrl.step_indices(obs)
    np.testing.assert_array_equal(k, [ctrl.step_index(o) for o in obs])
    if name == "time-optimal":  # both branches: the LP command and the post-slew regulator
        assert (k < ctrl.n_lp).sum() > 10 and (k >= ctrl.n_lp).sum() > 10
    if name == "tracking-lqr":  # the time-varying gains and the steady one beyond the horizon
        assert k.max() >= ctrl.n_steps and k.min() < 0
    _check(ctrl, obs)


@pytest.mark.parametrize("kwargs", [{"reference": "none"}, {"reference": "none", "observation": "sensors"}])
def test_bang_bang_batch_equals_rows(kwargs):
    ctrl, obs = _rollout(ORBIT, "bang-bang", max_time_s=16.0, **kwargs)
    cmds = _check(ctrl, obs)
    # independent: before the start the first interval's command, past the end the last (rest)
    np.testing.assert_array_equal(cmds[-2], ctrl.table[0])
    np.testing.assert_array_equal(cmds[-1], np.zeros(5))


def test_bang_bang_feedback_reference_is_zero_for_a_batch():
    env = gym.make(ORBIT, maneuver="roll20", n_modes=4)
    ctrl = make_baseline("bang-bang", env)
    obs = np.zeros((7, env.observation_space.shape[0]), dtype=np.float32)
    np.testing.assert_array_equal(ctrl.predict(obs)[0], np.zeros((7, 5), dtype=np.float32))


def test_bad_observation_rank():
    env = gym.make(ORBIT, maneuver="roll20", n_modes=4)
    ctrl = make_baseline("lqr", env)
    with pytest.raises(ValueError, match="1-D or a batch"):
        ctrl.predict(np.zeros((2, 3, env.observation_space.shape[0])))

"""The study's behaviour cloning (benchmarks/learnability.py ``_behaviour_clone``, the bc and
bc-ppo rows) regresses the policy on the observation it acts on in training: the row's
observation transform applied once to the env's own observation (linear units), for an asinh
row and a linear one.  The policy is a recorder of the regression's inputs; the rollouts are
real (:func:`agents.policies.controller_rollouts`)."""

import os
import sys

import gymnasium as gym
import numpy as np
import pytest
import torch

from agents.batched import BatchedVecEnv
from agents.wrappers import transform_observation, unscaled_entries

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks"))

import learnability  # noqa: E402

KW = {"maneuver": "roll20", "randomize": {"initial": 1.0}, "max_time_s": 2.0}
TEACHER = "tracking-lqr"


class _Recorder(torch.nn.Module):
    """A policy's parts that ``_behaviour_clone`` calls, recording what the regression is fed."""

    def __init__(self, n_obs, n_act):
        super().__init__()
        self.action_net = torch.nn.Linear(n_obs, n_act)
        self.pi_features_extractor = None
        self.mlp_extractor = self
        self.seen = []

    def extract_features(self, x, _extractor):
        self.seen.append(x.detach().numpy().copy())
        return x.float()

    def forward_actor(self, features):
        return features


def _env_observations(kw, episodes=64, seed=10_000):
    """The env's own observations (linear units) over the teacher's rollouts, as
    ``controller_rollouts`` runs them, the number of trailing unscaled entries and of actuators."""
    from baselines import make_baseline

    kw = {**kw, "terminate_on_settle": False}
    venv = BatchedVecEnv(learnability.ENV_ID, episodes, kw)
    venv.seed(seed)
    teacher = make_baseline(TEACHER, gym.make(learnability.ENV_ID, **kw))
    venv.reset()
    xs = []
    for _ in range(venv.task.max_steps):
        xs.append(venv.env_observation.copy())
        act, _ = teacher.predict(venv.env_observation)
        venv.step(act)
    n_unscaled, n_act = unscaled_entries(venv.venv), venv.action_space.shape[0]
    venv.close()
    return np.concatenate(xs), n_unscaled, n_act


def _rows(a):
    return a[np.lexsort(a.T[::-1])]


@pytest.mark.parametrize("transform", ["asinh", "linear"])
def test_behaviour_clone_regresses_on_the_transform_applied_once(transform):
    own, n_unscaled, n_act = _env_observations(KW)
    expected = transform_observation(transform, n_unscaled)(own)
    pol = _Recorder(own.shape[1], n_act)
    model = type("Model", (), {"policy": pol})()
    learnability._behaviour_clone(model, TEACHER, KW, transform, epochs=1)
    # (agents.policies.behaviour_clone: the loss on all the rollouts before and after the fit,
    # first and last, around the epoch's shuffled minibatches)
    before, *batches, after = pol.seen
    np.testing.assert_array_equal(before, expected.astype(before.dtype))
    np.testing.assert_array_equal(after, before)
    seen = np.concatenate(batches)
    assert seen.shape == expected.shape
    np.testing.assert_array_equal(_rows(seen), _rows(expected.astype(seen.dtype)))

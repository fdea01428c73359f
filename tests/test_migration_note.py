"""The users' migration note on the env's observing linear units (README, docs/scole.md,
docs/training.md) is there and holds: a model trained on the asinh observation (a shipped SB3
PPO) acts as ``agents.load`` flies it only through ``scole_gym.wrappers.AsinhObservation``, and
a raw ``model.predict`` on the linear units gives other actions, with no error;
``gym.make_vec(..., wrappers=[AsinhObservation])`` (a SyncVectorEnv) observes what
``AsinhVectorObservation`` gives on the native vector env."""

import os

import gymnasium as gym
import numpy as np
import pytest

import agents
import scole_gym  # noqa: F401  (registers the ids)
from scole_gym.wrappers import AsinhObservation, AsinhVectorObservation

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RUN = os.path.join(ROOT, "docs", "results", "learned", "runs", "ppo_pure_s0")
ID = "scole_gym/OrbitSlew-v0"


@pytest.mark.parametrize("doc", ["README.md", os.path.join("docs", "scole.md"), os.path.join("docs", "training.md")])
def test_the_docs_carry_the_migration_note(doc):
    with open(os.path.join(ROOT, doc)) as f:
        text = " ".join(f.read().split())
    i = text.find("Migrating")
    assert i >= 0, doc
    note = text[i:i + 1200]
    for words in ("AsinhObservation", "agents.load", "model.predict", "silently wrong", "AsinhVectorObservation",
                  "vector_entry_point", "wrappers=[AsinhObservation]", "SyncVectorEnv", "last in `env_wrapper`"):
        assert words in note, (doc, words)


def test_an_asinh_model_needs_the_wrapper():
    from stable_baselines3 import PPO

    model = PPO.load(os.path.join(RUN, "model.zip"), device="cpu")
    loaded = agents.load(RUN)
    kw = {"maneuver": "roll20", "randomize": {"initial": 1.0}}
    env = gym.make(ID, **kw)
    obs, _ = env.reset(seed=3)
    through = model.predict(AsinhObservation(gym.make(ID, **kw)).observation(obs), deterministic=True)[0]
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], through)
    raw = model.predict(obs, deterministic=True)[0]  # (no error)
    assert np.abs(raw - through).max() > 1e-3


def test_a_sync_vector_env_takes_the_single_envs_wrapper():
    sync = gym.make_vec(ID, num_envs=2, vectorization_mode="sync", wrappers=[AsinhObservation])
    native = AsinhVectorObservation(gym.make_vec(ID, num_envs=2, vectorization_mode="vector_entry_point"))
    a, _ = sync.reset(seed=5)
    b, _ = native.reset(seed=5)
    np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError):
        AsinhVectorObservation(gym.make_vec(ID, num_envs=2, vectorization_mode="sync"))

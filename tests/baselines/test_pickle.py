"""The baseline controllers pickle (users send them to worker processes and to Ray), and a
controller and its env, pickled mid-episode, go on exactly as the originals."""

import pickle

import numpy as np
import pytest

from baselines import BASELINES, ENV_OPTIONS, make_baseline
from scole_gym.envs import LabSlewEnv, OrbitSlewEnv

CASES = [("orbit", name, {}) for name in BASELINES] + [("lab", "lqg", {"dynamics": "nonlinear"})]


@pytest.mark.parametrize("config, name, kw", CASES, ids=[f"{c}-{n}{'-' + '-'.join(k.values()) if k else ''}" for c, n, k in CASES])
def test_controller_and_env_pickled_mid_episode_go_on_as_the_originals(config, name, kw):
    env = (OrbitSlewEnv if config == "orbit" else LabSlewEnv)(n_modes=3, **ENV_OPTIONS.get(name, {}), **kw)
    ctrl = make_baseline(name, env)
    obs, _ = env.reset(seed=2)
    ctrl.reset()
    for _ in range(5):
        obs, *_ = env.step(ctrl.predict(obs)[0])
    alone = pickle.loads(pickle.dumps(ctrl))  # a controller alone pickles too
    assert type(alone) is type(ctrl)
    env2, ctrl2 = pickle.loads(pickle.dumps((env, ctrl)))
    obs2 = obs.copy()
    for _ in range(10):
        a, a2 = ctrl.predict(obs)[0], ctrl2.predict(obs2)[0]
        np.testing.assert_array_equal(a, a2)
        (obs, r, *_), (obs2, r2, *_) = env.step(a), env2.step(a2)
        np.testing.assert_array_equal(obs, obs2)
        assert r == r2

"""The settings that the learnability study's rows brought to train_run (benchmarks/study/):
``shaping`` (potential-based shaping of the training reward, :class:`agents.shaping.PotentialShaping`
under the normalization) and ``ars_common_random_numbers`` (ARS's mirror candidates on the same
or independent initial states).  The factory builds them, bad values are refused by name; the
rows that use them are held to the record of 0a4f338 by tests/test_learnability_train_run_build.py."""

import numpy as np
import pytest

pytest.importorskip("sb3_contrib")

from stable_baselines3.common.vec_env import VecNormalize

from agents.config import RunConfig
from agents.factory import make_agent, make_vec_env
from agents.shaping import PotentialShaping, attitude_potential

from tests.tiny_config import ENV_ID, PPO_HP, SMALL

PURE = {**PPO_HP, "residual": {"base": None, "scale": 0.1}, "vec_env": "batched"}
ARS = {"policy": "LinearPolicy", "n_timesteps": 100, "n_delta": 2, "n_eval_episodes": 1, "env_kwargs": {**SMALL, "max_time_s": 2.0},
       "residual": {"base": None, "scale": 0.1}}


def test_shaping_puts_the_potential_under_the_normalization():
    venv = make_vec_env(ENV_ID, RunConfig.from_hyperparams({**PURE, "shaping": True}, "ppo"), seed=3)
    assert isinstance(venv, VecNormalize) and isinstance(venv.venv, PotentialShaping)
    assert venv.venv.gamma == PPO_HP["gamma"]
    plain = make_vec_env(ENV_ID, RunConfig.from_hyperparams(PURE, "ppo"), seed=3, normalize=False)
    shaped = make_vec_env(ENV_ID, RunConfig.from_hyperparams({**PURE, "shaping": True}, "ppo"), seed=3, normalize=False)
    obs0, obs1 = plain.reset(), shaped.reset()
    np.testing.assert_array_equal(obs0, obs1)
    act = np.full((2, 5), 0.05, dtype=np.float32)
    o, r0, *_ = plain.step(act)
    _, r1, *_ = shaped.step(act)
    # the same step, its reward plus gamma Phi(s') - Phi(s)
    np.testing.assert_allclose(r1, r0 + PPO_HP["gamma"] * attitude_potential(o) - attitude_potential(obs0), rtol=1e-6)
    assert not isinstance(make_vec_env(ENV_ID, RunConfig.from_hyperparams(PURE, "ppo"), seed=3), PotentialShaping)


def test_independent_mirror_draws_are_set_on_the_model():
    for flag, want in ((None, True), (True, True), (False, False)):
        hp = dict(ARS) if flag is None else {**ARS, "ars_common_random_numbers": flag}
        config = RunConfig.from_hyperparams(hp, "ars")
        model = make_agent("ars", make_vec_env(ENV_ID, config), config)
        assert model.common_random_numbers is want
        assert ("ars_common_random_numbers" in config.hyperparams()) == (flag is not None)


@pytest.mark.parametrize("algo,hp,match", [
    ("ppo", {**PURE, "shaping": 1}, r"shaping=1 is not allowed; allowed: true or false"),
    ("ppo", {**PURE, "shaping": True, "observation_transform": "linear"}, r"shaping=True is not allowed with observation_transform='linear'"),
    ("ppo", {**PURE, "shaping": True, "past_actions": 2}, r"shaping=True is not allowed with past_actions=2"),
    ("ars", {**ARS, "shaping": True}, r"shaping=True is not allowed for ARS"),
    ("ars", {**ARS, "ars_common_random_numbers": "no"}, r"ars_common_random_numbers='no' is not allowed; allowed: true or false"),
    ("ppo", {**PURE, "ars_common_random_numbers": False}, r"ars_common_random_numbers=False is not allowed for PPO"),
])
def test_bad_values_are_refused_by_name(algo, hp, match):
    with pytest.raises(ValueError, match=match):
        RunConfig.from_hyperparams(hp, algo)

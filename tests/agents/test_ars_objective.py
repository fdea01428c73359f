"""BatchedARS's ``objective="settling_time"``: a candidate's score is minus the mean settling time
of its episodes, as :func:`scole_gym.evaluation.settling_time` measures the record flown."""

import math

import numpy as np
import pytest
import torch as th

pytest.importorskip("sb3_contrib")

import agents
import scole_gym  # noqa: F401  (registers the ids)
from agents.factory import make_agent, make_env, make_vec_env
from agents.hyperparams import validate_hyperparams
from scole_gym.evaluation import settling_time

ENV_ID = "scole_gym/LabSlew-v0"
KW = {"maneuver": "roll20", "reference": "none", "n_modes": 4, "randomize": {"initial": 1.0},
      "terminate_on_settle": False, "max_time_s": 4.0}
HP = {"policy": "LinearPolicy", "n_timesteps": 1, "n_delta": 2, "n_top": 1, "n_eval_episodes": 2, "learning_rate": 0.02,
      "delta_std": 0.02, "zero_policy": True, "env_kwargs": KW, "residual": {"base": "time-optimal", "scale": 0.02},
      "observation_transform": "linear", "ars_objective": "settling_time"}


class _Seeds:
    """Stands in for BatchedARS's generator of initial states: these seeds, (n_delta, n_eval_episodes)."""

    def __init__(self, seeds):
        self.seeds = np.asarray(seeds)

    def integers(self, low, high, size=None):
        assert size == self.seeds.shape
        return self.seeds


def _single_settling_time(W, seed, scale, kw=KW):
    """The settling time of one episode of the single env under ``clip(base + scale clip(W obs))``."""
    env = make_env(ENV_ID, kw, {"base": "time-optimal", "scale": scale}, observation_transform="linear")
    obs, info = env.reset(seed=int(seed))
    errors, done, diverged = [info["pointing_error_deg"]], False, False
    while not done:
        obs, _, terminated, truncated, info = env.step(np.clip(W @ obs, -1.0, 1.0).astype(np.float32))
        errors.append(info["pointing_error_deg"])
        diverged |= bool(info["diverged"])
        done = terminated or truncated
    dt = env.unwrapped.task.dt
    return math.inf if diverged else settling_time(dt * np.arange(len(errors)), errors), diverged


def test_settling_time_objective_scores_what_the_evaluation_measures():
    hp = validate_hyperparams(HP, "ars")
    venv = make_vec_env(ENV_ID, hp, seed=0)
    model = make_agent("ars", venv, hp, seed=0)
    assert model.objective == "settling_time"
    seeds = [[11, 12], [13, 14]]
    model._episode_rng = _Seeds(seeds)
    model._setup_learn(1)
    from stable_baselines3.common.callbacks import CallbackList

    cb = CallbackList([])
    cb.init_callback(model)
    n_act, n_obs = model._n_act, model._n_obs
    rng = np.random.default_rng(0)
    # candidate 0 the base itself, 1 a large correction (it moves the settling times), 2 and 3 their mirrors
    W = np.zeros((4, n_act, n_obs))
    W[1] = rng.normal(0.0, 30.0, (n_act, n_obs))
    W[3] = -W[1]
    W[2] = 0.5 * W[1]
    scores = model.evaluate_candidates(th.as_tensor(W.reshape(4, -1), dtype=th.float32), cb, None).numpy()
    # +delta candidates c fly seeds[c], their mirrors c + n_delta the same
    expected = []
    for c in range(4):
        flown = [_single_settling_time(W[c].astype(np.float32), s, 0.02) for s in seeds[c % 2]]
        assert all(math.isfinite(t) for t, _ in flown) or c != 0
        worst = (venv.task.max_steps + 1) * venv.task.dt  # unsettled at the record's end; a divergence twice that
        times = [t if math.isfinite(t) else (2.0 * worst if div else worst) for t, div in flown]
        expected.append(-np.mean(times))
    np.testing.assert_allclose(scores, expected, rtol=0, atol=1e-5)
    assert len(set(np.round(scores, 6))) > 1  # the correction changes what is scored


def test_an_episode_unsettled_at_the_record_end_scores_the_record_plus_one_step():
    # 1 s records: no laboratory slew settles in them (TimeOptimal takes 2.2-3.3 s), so every
    # candidate scores minus the record's length plus one interval, the documented rule
    hp = validate_hyperparams({**HP, "env_kwargs": {**KW, "max_time_s": 1.0}}, "ars")
    venv = make_vec_env(ENV_ID, hp, seed=0)
    model = make_agent("ars", venv, hp, seed=0)
    model._episode_rng = _Seeds([[21, 22], [23, 24]])
    model._setup_learn(1)
    from stable_baselines3.common.callbacks import CallbackList

    cb = CallbackList([])
    cb.init_callback(model)
    W = np.zeros((4, model._n_act * model._n_obs))
    scores = model.evaluate_candidates(th.as_tensor(W, dtype=th.float32), cb, None).numpy()
    for s in (21, 22):  # the base alone is out of the band at the record's end
        t, diverged = _single_settling_time(np.zeros((model._n_act, model._n_obs), np.float32), s, 0.02, {**KW, "max_time_s": 1.0})
        assert math.isinf(t) and not diverged
    np.testing.assert_allclose(scores, -(venv.task.max_steps + 1) * venv.task.dt, rtol=0, atol=1e-6)


def test_ars_objective_is_checked():
    with pytest.raises(ValueError, match=r"ars_objective='settling_time' needs env_kwargs.terminate_on_settle: false"):
        validate_hyperparams({**HP, "env_kwargs": {k: v for k, v in KW.items() if k != "terminate_on_settle"}}, "ars")
    assert "ars_objective" not in validate_hyperparams({k: v for k, v in HP.items() if k != "ars_objective"}, "ars")
    with pytest.raises(ValueError, match=r"ars_objective='time' is not allowed; allowed: \['return', 'settling_time'\]"):
        validate_hyperparams({**HP, "ars_objective": "time"}, "ars")
    ppo = {"n_timesteps": 1, "env_kwargs": KW, "ars_objective": "settling_time"}
    with pytest.raises(ValueError, match=r"ars_objective='settling_time' is not allowed for PPO"):
        validate_hyperparams(ppo, "ppo")
    with pytest.raises(ValueError, match=r"objective='x' is not allowed"):
        agents.algo_class("ars")("LinearPolicy", "CartPole-v1", objective="x", _init_setup_model=False)


def test_an_ars_set_read_as_another_algorithm_is_refused_by_name():
    # train.py takes the algorithm from a file's name (else PPO): an ARS set in a file named
    # otherwise gets an error that names n_delta and --algo ars, not a failure deep in the factory
    with pytest.raises(ValueError, match=r"n_delta=2 is ARS's hyperparameter, not PPO's: pass --algo ars"):
        validate_hyperparams(HP, "ppo")

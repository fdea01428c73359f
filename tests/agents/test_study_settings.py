"""The settings that the learnability study's rows brought to train_run (benchmarks/study/):
``shaping`` (potential-based shaping of the training reward, :class:`agents.shaping.PotentialShaping`
under the normalization), ``ars_common_random_numbers`` (ARS's mirror candidates on the same
or independent initial states), ``behaviour_cloning`` (PPO's actor fitted to a classical
controller by regression first), ``ars_zero_time_weights`` (the time entries' weights zeroed after
each ARS update), ``eval_env_kwargs`` (the evaluations' own env options) and a budget of 0 steps
(ARS's zero policy, untrained).  The factory builds them, bad values are refused by name; the
rows that use them are held to the record of 0a4f338 by tests/test_learnability_train_run_build.py
and run by tests/test_learnability_train_run.py."""

import numpy as np
import pytest

pytest.importorskip("sb3_contrib")

from stable_baselines3.common.vec_env import VecNormalize

from agents.config import RunConfig
from agents.factory import make_agent, make_vec_env
from agents.shaping import PotentialShaping, attitude_potential

from tests.tiny_config import ENV_ID, PPO_HP, SMALL

PURE = {**PPO_HP, "residual": {"base": None, "scale": 0.1}, "vec_env": "batched"}
#: a pure PPO at full authority on the plain observation: what behaviour_cloning fits
CLONED = {**PPO_HP, "residual": {"base": None, "scale": 1.0}, "normalize": {"norm_obs": False, "norm_reward": True}}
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
    ("ppo", {**PURE, "eval_env_kwargs": {"n_modes": 3}}, r"unknown eval_env_kwargs key\(s\) \['n_modes'\]; allowed: \['max_time_s'"),
    ("ppo", {**PURE, "eval_env_kwargs": {"max_time_s": -5.0}}, r"eval_env_kwargs.max_time_s=-5.0 is not allowed; allowed: a record"),
    ("ppo", {**PURE, "eval_env_kwargs": [1]}, r"eval_env_kwargs must be a mapping of env options, got \[1\]"),
    ("ppo", {**CLONED, "behaviour_cloning": {"teacher": "pid"}}, r"behaviour_cloning.teacher='pid' is not allowed; allowed: one of"),
    ("ppo", {**CLONED, "behaviour_cloning": {"teacher": "lqr", "epochs": 0}}, r"behaviour_cloning.epochs=0 is not allowed"),
    ("ppo", {**CLONED, "behaviour_cloning": {"teacher": "lqr", "epoch": 3}}, r"unknown behaviour_cloning key\(s\) \['epoch'\]"),
    ("ppo", {**CLONED, "behaviour_cloning": {"teacher": "lqr"}, "residual": {"base": "lqr", "scale": 0.1}},
     r"behaviour_cloning.teacher='lqr' needs a pure policy at full authority"),
    ("ppo", {**CLONED, "behaviour_cloning": {"teacher": "lqr"}, "normalize": {"norm_obs": True}},
     r"behaviour_cloning.teacher='lqr' needs normalize.norm_obs false"),
    ("ppo", {**CLONED, "behaviour_cloning": {"teacher": "lqr"}, "past_actions": 2},
     r"behaviour_cloning.teacher='lqr' is not allowed with past_actions=2"),
    ("sac", {**CLONED, "behaviour_cloning": {"teacher": "lqr"}, "buffer_size": 100},
     r"behaviour_cloning.teacher='lqr' needs algo ppo"),
    ("ars", {**ARS, "ars_zero_time_weights": "yes"}, r"ars_zero_time_weights='yes' is not allowed; allowed: true or false"),
    ("ppo", {**PURE, "ars_zero_time_weights": True}, r"ars_zero_time_weights=True is not allowed for PPO"),
    ("ars", {**ARS, "ars_zero_time_weights": True, "past_actions": 1}, r"ars_zero_time_weights=True is not allowed with past_actions=1"),
    ("ppo", {**PURE, "n_timesteps": 0}, r"n_timesteps=0 is not allowed; allowed: .*or for ARS with zero_policy"),
    ("ars", {**ARS, "n_timesteps": 0, "zero_policy": False}, r"n_timesteps=0 is not allowed"),
])
def test_bad_values_are_refused_by_name(algo, hp, match):
    with pytest.raises(ValueError, match=match):
        RunConfig.from_hyperparams(hp, algo)


def test_behaviour_cloning_lowers_the_regression_loss_on_the_teacher_s_actions(capsys):
    """agents.policies.behaviour_clone (the ``behaviour_cloning`` setting's fit): on TrackingLQR's
    own rollouts the PPO actor's mean squared error to its actions falls, the fit's shuffles drawn
    from torch's global generator as the model's build left it, as in train_run (the same seed,
    the same fit, with its progress bar on or off; the generator forked, so that the test leaves
    the global state as it found it)."""
    import torch

    from agents.policies import behaviour_clone, controller_rollouts, regression_loss

    config = RunConfig.from_hyperparams({**CLONED, "behaviour_cloning": {"teacher": "tracking-lqr"}}, "ppo")
    fits, state = [], torch.random.get_rng_state()
    for progress in (False, True):
        with torch.random.fork_rng():
            model = make_agent("ppo", make_vec_env(ENV_ID, config, seed=0), config, seed=0)  # (SB3's set_random_seed(0))
            fits.append(behaviour_clone(model.policy, "tracking-lqr", ENV_ID, SMALL, episodes=2, epochs=20, batch_size=128,
                                        progress=progress))
    assert torch.equal(torch.random.get_rng_state(), state)
    (before, after), again = fits
    assert "behaviour cloning of tracking-lqr (epochs)" in capsys.readouterr().err  # (the bar of the second fit)
    xs, ys = controller_rollouts("tracking-lqr", ENV_ID, SMALL, 2, 10_000)
    assert after == regression_loss(model.policy, xs, ys) and again == (before, after)
    assert after < 0.5 * before, (before, after)


def test_train_run_clones_the_policy_before_training(tmp_path):
    """``behaviour_cloning`` in train_run: the saved policy (no step trained: the wall-clock budget
    0) is the fitted one, 10,000 + the seed the teacher's first episode; its config and
    hyperparams.yml keep the setting."""
    import yaml

    import agents
    from agents.policies import controller_rollouts, regression_loss
    from agents.training import TrainOptions, train_run

    bc = {"teacher": "tracking-lqr", "episodes": 2, "epochs": 20, "batch_size": 128}
    hp = {**CLONED, "behaviour_cloning": bc, "max_minutes": 0.0}
    res = train_run(TrainOptions(algo="ppo", hyperparams=hp, seed=1, out=str(tmp_path / "run"), final_episodes=1,
                                 final_dynamics=("perturbation",), baselines=False, plots=False, progress=False, verbose=0))
    assert res["run_config"].behaviour_cloning == {**bc, "learning_rate": 0.001}
    doc = yaml.safe_load(open(tmp_path / "run" / "hyperparams.yml"))
    assert doc["train.py"]["behaviour_cloning"]["teacher"] == "tracking-lqr"
    xs, ys = controller_rollouts("tracking-lqr", ENV_ID, {**SMALL}, 2, 10_001)
    config = RunConfig.from_hyperparams(CLONED, "ppo")
    fresh = make_agent("ppo", make_vec_env(ENV_ID, config, seed=1), config, seed=1)
    assert regression_loss(agents.load(str(tmp_path / "run")).model.policy, xs, ys) < 0.5 * regression_loss(fresh.policy, xs, ys)


@pytest.mark.parametrize("setting,env_kwargs,match", [
    ({"behaviour_cloning": {"teacher": "time-optimal"}}, SMALL,
     r"behaviour_cloning.teacher='time-optimal': the teacher time-optimal does not suit the training env .*reference='none'"),
    ({"behaviour_cloning": {"teacher": "lqg"}}, SMALL, r"behaviour_cloning.teacher='lqg': .*needs observation='sensors'"),
    ({"behaviour_cloning": {"teacher": "tracking-lqr"}}, {**SMALL, "reference": "none"},
     r"behaviour_cloning.teacher='tracking-lqr': .*needs the env created with reference='bang-bang'"),
    ({"clone": "time-optimal", "policy": "LinearMlpPolicy"}, SMALL, r"clone='time-optimal': the teacher time-optimal does not suit"),
])
def test_a_teacher_that_does_not_suit_the_env_is_a_user_error_before_the_run_directory(tmp_path, setting, env_kwargs, match):
    """A classical controller that starts the policy (``behaviour_cloning.teacher``, ``clone``)
    and cannot fly the training env: a user error naming the setting, the teacher and why, before
    the training env or the run directory exists."""
    from agents.training import TrainOptions, UserError, train_run

    hp = {**CLONED, **setting, "env_kwargs": env_kwargs}
    with pytest.raises(UserError, match=match):
        train_run(TrainOptions(algo="ppo", hyperparams=hp, out=str(tmp_path / "run"), baselines=False, plots=False, progress=False,
                               verbose=0))
    assert not (tmp_path / "run").exists()


def test_zero_time_weights_are_set_on_the_model_and_need_the_time_entries_last():
    config = RunConfig.from_hyperparams({**ARS, "ars_zero_time_weights": True}, "ars")
    assert make_agent("ars", make_vec_env(ENV_ID, config), config).zero_time_weights is True
    plain = RunConfig.from_hyperparams(ARS, "ars")
    assert make_agent("ars", make_vec_env(ENV_ID, plain), plain).zero_time_weights is False
    target = {**ARS, "ars_zero_time_weights": True, "env_kwargs": {**SMALL, "observe_target": True}}
    config = RunConfig.from_hyperparams(target, "ars")
    with pytest.raises(ValueError, match=r"ars_zero_time_weights=True needs the env's time entries last .* has 5"):
        make_agent("ars", make_vec_env(ENV_ID, config), config)


def test_a_bad_evaluation_env_option_is_a_user_error_before_the_run_directory(tmp_path):
    from agents.training import TrainOptions, UserError, train_run

    hp = {**PURE, "eval_env_kwargs": {"randomize": {"initial": -1.0}}}
    with pytest.raises(UserError, match=r"eval_env_kwargs \{\"randomize\": \{\"initial\": -1.0\}\} over the training's options"):
        train_run(TrainOptions(algo="ppo", hyperparams=hp, out=str(tmp_path / "run"), baselines=False, plots=False, progress=False,
                               verbose=0))
    assert not (tmp_path / "run").exists()


def test_the_evaluations_fly_the_evaluation_env_options(tmp_path):
    """``eval_env_kwargs``: a run trained on 2 s records (``max_time_s`` 2) and evaluated on 4 s
    ones: the final table's episode is 4 s long, the saved agent's interface the 4 s record
    (``agents.load``: it flies the final table's episode again), config.json keeps the setting."""
    import json

    import agents
    from agents.training import TrainOptions, train_run
    from scole_gym.evaluation import evaluate

    hp = {**PURE, "eval_env_kwargs": {"max_time_s": 4.0}, "n_timesteps": 128, "eval": {"every": 128, "episodes": 1, "seed": 7}}
    res = train_run(TrainOptions(algo="ppo", hyperparams={**hp, "env_kwargs": {**SMALL, "max_time_s": 2.0}}, seed=0,
                                 out=str(tmp_path / "run"), final_episodes=1, final_dynamics=("perturbation",), baselines=False,
                                 plots=False, progress=False, verbose=0))
    cfg = json.load(open(tmp_path / "run" / "config.json"))
    assert cfg["eval_env_kwargs"] == {"max_time_s": 4.0} and cfg["env_kwargs"]["max_time_s"] == 2.0
    agent = agents.load(str(tmp_path / "run"))
    assert agent.env_options["max_time_s"] == 4.0
    (block,) = res["final"]
    assert '"max_time_s": 4.0' in block["command"]
    (agent_row, *_) = block["rows"]
    episodes = agent_row[1].episodes
    assert [e["record_length_s"] for e in episodes] == [4.0]
    again = evaluate(agent, ENV_ID, episodes=1, seed=5000, env_kwargs={k: v for k, v in SMALL.items() if k != "max_time_s"},
                     progress=False).episodes[0]
    assert again["record_length_s"] == 4.0 and again["return"] == episodes[0]["return"]


def test_the_eval_env_kwargs_flag_merges_over_the_file_s():
    """``train.py --eval-env-kwargs JSON``: parsed (a malformed one is a user error naming the flag),
    merged over the set's ``eval_env_kwargs``, validated (a key that is no evaluation's refused by
    name) and unchangeable on ``--resume``."""
    import train
    from agents.training import UserError

    parser = train.build_parser()
    opts = train.options(parser.parse_args(["--eval-env-kwargs", '{"max_time_s": 4.0}']))
    assert opts.eval_env_kwargs == {"max_time_s": 4.0}
    with pytest.raises(UserError, match=r"--eval-env-kwargs is not valid JSON"):
        train.options(parser.parse_args(["--eval-env-kwargs", "{max_time_s: 4}"]))
    config = RunConfig.from_hyperparams({**PURE, "eval_env_kwargs": {"randomize": {"initial": 0.5}}}, "ppo")
    merged = config.with_overrides(**opts.overrides())
    assert merged.eval_env_kwargs == {"randomize": {"initial": 0.5}, "max_time_s": 4.0}
    with pytest.raises(ValueError, match=r"unknown eval_env_kwargs key\(s\) \['n_modes'\]"):
        config.with_overrides(eval_env_kwargs={"n_modes": 3})
    with pytest.raises(UserError, match=r"--eval-env-kwargs cannot change on --resume"):
        config.with_overrides(eval_env_kwargs={"max_time_s": 4.0}, resumed=True)
    assert config.with_overrides(eval_env_kwargs={"randomize": {"initial": 0.5}}, resumed=True) == config


def test_a_run_of_0_timesteps_has_no_checkpoint_and_says_so_on_resume(tmp_path, capsys):
    """``n_timesteps: 0`` (ARS's zero policy, the study's ``nothing``): the run saves model.zip and
    no checkpoint; ``train.py --resume --timesteps 100`` on it fails saying that a run of 0
    timesteps has no checkpoint (the run directory as it was)."""
    import train
    from agents.training import TrainOptions, train_run

    out = tmp_path / "run"
    hp = {**ARS, "n_timesteps": 0, "eval": {"every": 100, "episodes": 1, "seed": 7}}
    train_run(TrainOptions(algo="ars", hyperparams=hp, seed=0, out=str(out), final_episodes=1, final_dynamics=("perturbation",),
                           baselines=False, plots=False, progress=False, verbose=0))
    assert (out / "model.zip").is_file() and not any((out / "checkpoints").glob("*.zip"))
    before = sorted(p.name for p in out.iterdir())
    with pytest.raises(SystemExit) as exc:
        train.main(["--resume", "--out", str(out), "--timesteps", "100", "--no-progress", "--no-plots"])
    assert "no checkpoint to resume from" in str(exc.value.code)
    assert "a run of 0 timesteps has no checkpoint (it saves model.zip alone) and cannot be resumed" in str(exc.value.code)
    assert sorted(p.name for p in out.iterdir()) == before


def test_the_final_table_opens_on_the_evaluation_options_where_the_run_has_them(tmp_path):
    """The final table's text (evaluation.md) opens on the distribution the agent trained for
    without ``eval_env_kwargs``, and on the evaluation options over the training's with them (ARS's
    zero policy at 0 steps: the table alone)."""
    from agents.training import TrainOptions, train_run

    hp = {**ARS, "n_timesteps": 0, "eval": {"every": 100, "episodes": 1, "seed": 7}}
    texts = {}
    for name, extra in (("plain", {}), ("own", {"eval_env_kwargs": {"max_time_s": 3.0}})):
        train_run(TrainOptions(algo="ars", hyperparams={**hp, **extra}, seed=0, out=str(tmp_path / name), final_episodes=1,
                               final_dynamics=("perturbation",), baselines=False, plots=False, progress=False, verbose=0))
        texts[name] = (tmp_path / name / "evaluation.md").read_text().split("\n\n")[1]
    assert texts["plain"].startswith("Final evaluation on the distribution the agent trained for (trained on the perturbation")
    assert texts["own"].startswith('Final evaluation on the evaluation options {"max_time_s": 3.0} (eval_env_kwargs) over the '
                                   "training's (trained on the perturbation dynamics)")
    assert "the agent trained for" not in texts["own"]
    assert 'with the run\'s eval_env_kwargs {"max_time_s": 3.0} over them' in texts["own"]
    # (docs/training.md: the evaluation's max_time_s is the saved agent's record; another is refused)
    import agents
    from scole_gym.evaluation import evaluate

    agent = agents.load(str(tmp_path / "own"))
    assert agent.env_options["max_time_s"] == 3.0
    with pytest.raises(ValueError, match=r"needs the env option max_time_s=3.0, but env_kwargs sets max_time_s=2.0"):
        evaluate(agent, ENV_ID, episodes=1, seed=1, env_kwargs={**SMALL, "max_time_s": 2.0}, progress=False)


def test_the_evaluation_options_merge_key_by_key():
    """``eval_env_kwargs`` over ``env_kwargs`` (agents.rundir.evaluation_env_kwargs): shallow, an
    evaluation's ``randomize`` replacing the training's whole (docs/training.md)."""
    from agents.rundir import evaluation_env_kwargs

    cfg = {"env_kwargs": {**SMALL, "randomize": {"initial": 1.0, "actuator_bias": 0.1}},
           "eval_env_kwargs": {"randomize": {"initial": 0.5}, "max_time_s": None}}
    assert evaluation_env_kwargs(cfg) == {**SMALL, "randomize": {"initial": 0.5}, "max_time_s": None}
    assert evaluation_env_kwargs({"env_kwargs": SMALL}) == SMALL

"""A row of the learnability study through train_run (benchmarks/learnability.py's default path):
one PPO row and one ARS row trained from their files with the wall-clock stop (a replaced clock,
``agents.callbacks.clock``: PPO stops at its first step of 256 copies, ARS after its first
iteration), each writing a run directory whose files give the study's table row: its steps are
the run's, its numbers the final table's, which the saved agent flies again.  The six rows that
only the study's own trainers did before train_run's settings for them (the bc rows' MLP clone,
the zeroed time weights, the 30 s rows' evaluation on the full record, the row that trains
nothing) run so too, each with a check of what its setting does; the bc clone and the zeroed time
weights are the study's own trainer's, bit for bit, at seed 0."""

import json
import os
import sys

import pytest

pytest.importorskip("sb3_contrib")

import agents
import agents.callbacks
from scole_gym.evaluation import evaluate
from tests.clocks import StepClock

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks"))

import learnability  # noqa: E402


@pytest.mark.parametrize("name,steps", [("ppo-linear", 256), ("ars-linear", None)])
def test_a_row_runs_through_train_run_into_a_run_directory(name, steps, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(agents.callbacks, "clock", StepClock(60.0))
    argv = [name, "--minutes", "0.5", "--episodes", "1", "--dynamics", "perturbation", "--runs", str(tmp_path), "--no-progress"]
    assert learnability.main(argv) == 0
    out = learnability.run_directory(str(tmp_path), name, 0)
    cfg = json.load(open(os.path.join(out, "config.json")))
    assert cfg["max_minutes"] == 0.5 and cfg["algo"] == learnability.ROWS[name].algo
    (row,) = learnability.run_directory_rows(out)
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1]) == row
    assert row["row"] == name and row["eval_dynamics"] == "perturbation" and row["episodes"] == 1 and row["max_minutes"] == 0.5
    model = agents.load(out)
    if steps is not None:
        assert row["steps"] == steps
    else:  # one whole iteration of 128 copies, each until it settles or its record ends
        assert 128 <= row["steps"] <= 128 * 1060 and row["steps"] == model.model.num_timesteps
        assert model.model._n_updates == 1  # (stopped after its first iteration's update)
    # the table's numbers are the saved agent's on the final table's episode (seed 5000, the training options)
    kw = {k: v for k, v in cfg["env_kwargs"].items() if k not in ("reference", "observation")}
    s = evaluate(model, cfg["env_id"], episodes=1, seed=5000, env_kwargs={**kw, "dynamics": "perturbation"}, progress=False).summary
    assert row["return"] == pytest.approx(s["return"], rel=1e-12)
    assert row["final_pointing_error_deg"] == pytest.approx(s["final_pointing_error_deg"], rel=1e-12)
    assert row["settled_fraction"] == s["settled_fraction"]
    table = learnability.run_directories_table(str(tmp_path))
    assert table.splitlines()[2].startswith(f"| {name} | {learnability.ROWS[name].what} | 0 | {row['steps']:,} |")


def _run(name, tmp_path, monkeypatch, **settings):
    """Row ``name`` trained through ``benchmarks/learnability.py``'s default path (train_run, the
    replaced clock of 60 s a reading: PPO stops at its first step, ARS after its first iteration;
    ``settings``, dotted keys, over its file's), one final episode on the perturbation dynamics;
    returns the run directory, its table row and its config.json."""
    monkeypatch.setattr(agents.callbacks, "clock", StepClock(60.0))
    if settings:
        plain = learnability.train_config
        monkeypatch.setattr(learnability, "train_config", lambda *a, **k: plain(*a, **k).with_overrides(settings=settings, source="test"))
    argv = [name, "--minutes", "0.5", "--episodes", "1", "--dynamics", "perturbation", "--runs", str(tmp_path), "--no-progress"]
    assert learnability.main(argv) == 0
    out = learnability.run_directory(str(tmp_path), name, 0)
    (row,) = learnability.run_directory_rows(out)
    table = learnability.run_directories_table(str(tmp_path))
    assert row["row"] == name and row["episodes"] == 1
    assert table.splitlines()[2].startswith(f"| {name} | {learnability.ROWS[name].what} | 0 | {row['steps']:,} |")
    return out, row, json.load(open(os.path.join(out, "config.json")))


#: the teacher's episodes, the fit's epochs and batch of the bc rows' short runs (the files': 64, 300 and 4096)
SHORT_CLONE = {"behaviour_cloning.episodes": 2, "behaviour_cloning.epochs": 10, "behaviour_cloning.batch_size": 256}


@pytest.mark.parametrize("name", ["bc", "bc-ppo"])
def test_a_bc_row_runs_its_behaviour_cloning_through_train_run(name, tmp_path, monkeypatch):
    """The MLP rows cloned from TrackingLQR (the ``behaviour_cloning`` setting): the saved policy,
    cloned before PPO's first step (no update: the clock stops it there), fits the teacher's
    actions better than the same model unfitted (same seed)."""
    from agents.config import thawed
    from agents.factory import make_agent, make_vec_env
    from agents.policies import controller_rollouts, regression_loss

    out, row, cfg = _run(name, tmp_path, monkeypatch, **SHORT_CLONE)
    assert row["steps"] == 256 and cfg["algo"] == "ppo"
    config = learnability.train_config(name, 0.5).with_overrides(settings=SHORT_CLONE, source="test")
    xs, ys = controller_rollouts("tracking-lqr", learnability.ENV_ID, thawed(config.env_kwargs), 2, 10_000,
                                 observation_transform=config.observation_transform)
    fresh = make_agent("ppo", make_vec_env(learnability.ENV_ID, config.with_overrides(n_envs=1, source="test"), seed=0), config, seed=0)
    cloned, unfitted = regression_loss(agents.load(out).model.policy, xs, ys), regression_loss(fresh.policy, xs, ys)
    assert cloned < 0.75 * unfitted, (cloned, unfitted)  # (10 epochs of 2 episodes: 0.53 x measured)


def test_the_no_time_row_zeroes_the_time_weights_after_each_update(tmp_path, monkeypatch):
    """ars-moonshot-asinh-notime (``ars_zero_time_weights``): after ARS's first update from its zero
    start, the saved policy's and ARS's own weights on the two time entries are zero, the others
    those of the same run without the setting (the same candidates, returns and update), whose
    time weights the update moved."""
    import numpy as np

    name = "ars-moonshot-asinh-notime"
    out, row, cfg = _run(name, tmp_path / "notime", monkeypatch)
    model = agents.load(out).model
    plain_out, plain_row, _ = _run(name, tmp_path / "plain", monkeypatch, ars_zero_time_weights=False)
    plain = agents.load(plain_out).model
    assert model._n_updates == plain._n_updates == 1 and model.zero_time_weights and not plain.zero_time_weights
    policy = model.policy.action_net[0].weight.detach().numpy()
    own = model.weights.numpy().reshape(policy.shape)
    plain_w = plain.weights.numpy().reshape(policy.shape)
    assert np.all(policy[:, -2:] == 0.0) and np.all(own[:, -2:] == 0.0) and np.all(plain_w[:, -2:] != 0.0)
    np.testing.assert_array_equal(policy[:, :-2], plain_w[:, :-2])
    np.testing.assert_array_equal(own, policy)


@pytest.mark.parametrize("name", ["ars-horizon30", "ars-run-on-30"])
def test_a_30_s_row_is_evaluated_on_the_full_record(name, tmp_path, monkeypatch):
    """The rows trained on 30 s records (``max_time_s`` 30) and evaluated on the maneuver's full
    53 s (``eval_env_kwargs: {max_time_s: null}``): the iteration's episodes are at most 30 s
    long (600 steps of 0.05 s), the final table's episode is 53 s long (its numbers the saved
    agent's on the 53 s record, not on a 30 s one, and the study's own evaluation's of the policy)."""
    out, row, cfg = _run(name, tmp_path, monkeypatch)
    assert cfg["env_kwargs"]["max_time_s"] == 30.0 and cfg["eval_env_kwargs"] == {"max_time_s": None}
    assert 128 <= row["steps"] <= 128 * 600
    agent = agents.load(out)
    kw = {"maneuver": "roll20", "randomize": {"initial": 1.0}, "dynamics": "perturbation"}
    full = evaluate(agent, cfg["env_id"], episodes=1, seed=5000, env_kwargs=kw, progress=False)
    assert full.episodes[0]["record_length_s"] == 53.0 and full.episodes[0]["n_steps"] == 1060
    assert row["return"] == pytest.approx(full.summary["return"], rel=1e-12)
    # the study's own evaluation of the same policy (its controller on its eval_env_kwargs) on that episode
    model = agent.model
    study = learnability._controller(lambda o: model.predict(o, deterministic=True)[0], learnability.ROWS[name].config())
    env_kwargs = {**learnability.ROWS[name].study["eval_env_kwargs"], "dynamics": "perturbation"}
    theirs = evaluate(study, cfg["env_id"], episodes=1, seed=5000, env_kwargs=env_kwargs, progress=False)
    assert theirs.episodes[0]["record_length_s"] == 53.0 and theirs.summary["return"] == pytest.approx(row["return"], rel=1e-9)
    agent.config.pop("eval_env_kwargs")  # (the agent on its training's record length)
    short = evaluate(agent, cfg["env_id"], episodes=1, seed=5000, env_kwargs=kw, progress=False)
    assert short.episodes[0]["record_length_s"] == 30.0 and short.summary["return"] != full.summary["return"]


def test_the_row_that_trains_nothing_flies_the_zero_policy(tmp_path, monkeypatch):
    """``nothing`` (ARS's zero policy, ``n_timesteps`` 0): no step trained, no session logged (its
    table row says 0 steps, 0 s), and the saved agent acts 0: the final table's episode is the
    zero controller's."""
    import numpy as np

    out, row, cfg = _run("nothing", tmp_path, monkeypatch)
    assert row["steps"] == 0 and row["wall_s"] == 0 and not os.path.exists(os.path.join(out, "train_log.csv"))
    assert row["max_minutes"] is None and "max_minutes" not in cfg  # (no wall-clock budget given to a run of 0 steps)
    agent = agents.load(out)
    obs = np.random.default_rng(0).normal(size=(4, agent.model.observation_space.shape[0])).astype(np.float32)
    assert np.all(agent.predict(obs)[0] == 0.0)
    class Zero:
        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            return np.zeros(5, np.float32), state

    kw = {"maneuver": "roll20", "randomize": {"initial": 1.0}, "dynamics": "perturbation"}
    zero = evaluate(Zero(), cfg["env_id"], episodes=1, seed=5000, env_kwargs=kw, progress=False)
    assert row["return"] == pytest.approx(zero.summary["return"], rel=1e-12)
    assert row["final_pointing_error_deg"] == pytest.approx(zero.summary["final_pointing_error_deg"], rel=1e-12)


def _fake_run(runs, name, reward_weights):
    """A run directory of row ``name`` as train_run and the study write it (its files' columns
    only), trained with ``reward_weights`` in its env options."""
    out = learnability.run_directory(str(runs), name, 0)
    os.makedirs(out)
    kw = {"n_modes": 4} if reward_weights is None else {"n_modes": 4, "reward_weights": reward_weights}
    json.dump({"row": name, "seed": 0, "episodes": 2}, open(os.path.join(out, learnability.ROW_FILE), "w"))
    json.dump({"algo": "ars", "max_minutes": 1.0, "env_kwargs": kw}, open(os.path.join(out, "config.json"), "w"))
    open(os.path.join(out, "train_log.csv"), "w").write("end_timesteps,wall_s\n100,1.5\n")
    open(os.path.join(out, "evaluation.csv"), "w").write(
        "dynamics,settled_fraction,settling_time_s,settling_time_s_median,final_pointing_error_deg,return\n"
        "perturbation,1.0,5.0,5.0,0.01,-3.0\n")


def test_a_return_under_the_training_s_own_reward_weights_is_marked(tmp_path):
    """The final table flies the training's options: where a row trains with reward weights that its
    study evaluation does not have (ars-bonus10: a settle bonus of 10), the table marks its return and
    says why; a row trained and evaluated alike (ars-linear) is not marked."""
    _fake_run(tmp_path, "ars-bonus10", {"settle_bonus": 10.0})
    _fake_run(tmp_path, "ars-linear", None)
    (bonus,) = learnability.run_directory_rows(learnability.run_directory(str(tmp_path), "ars-bonus10", 0))
    (plain,) = learnability.run_directory_rows(learnability.run_directory(str(tmp_path), "ars-linear", 0))
    assert bonus["return_reward_weights"] == {"settle_bonus": 10.0} and plain["return_reward_weights"] is None
    lines = learnability.run_directories_table(str(tmp_path)).splitlines()
    assert lines[2].startswith("| ars-bonus10 |") and lines[2].endswith("| -3.00 (a) |")
    assert lines[3].startswith("| ars-linear |") and lines[3].endswith("| -3.00 |")
    assert lines[-1].startswith("(a) the return under the row's training reward weights")


def test_train_run_clones_bc_as_the_study_s_trainer_did(tmp_path, monkeypatch):
    """Row bc (``behaviour_cloning``): the policy train_run builds is the one the study's own trainer
    (``--study-trainers``: ``learnability._behaviour_clone`` after its PPO) cloned, bit for bit, at
    seed 0 (the fit cut to 3 epochs on both sides; the teacher's 64 episodes from seed 10,000;
    train_run's with its progress bar over the epochs, which draws nothing)."""
    import torch

    from agents.training import TrainOptions, build

    study_fit = learnability._behaviour_clone
    monkeypatch.setattr(learnability, "_behaviour_clone", lambda m, t, kw, tr, epochs=300: study_fit(m, t, kw, tr, epochs=3))
    seen = {}

    def learn_for(model, minutes, progress, curve, config):
        seen.update(model.policy.state_dict())
        raise _Stop

    monkeypatch.setattr(learnability, "_learn_for", learn_for)
    with pytest.raises(_Stop):
        learnability.run_row("bc", 0, 0.0, ["perturbation"], episodes=1, progress=False)
    config = learnability.train_config("bc", 0.0).with_overrides(settings={"behaviour_cloning.epochs": 3}, source="test")
    built = build(TrainOptions(algo="ppo", hyperparams=config, seed=0, out=str(tmp_path / "run"), progress=True, verbose=0))
    ours = built.model.policy.state_dict()
    assert sorted(ours) == sorted(seen) and all(torch.equal(ours[k], seen[k]) for k in ours)


class _Stop(Exception):
    """The study trainer's run cut where its model is built."""


def test_train_run_zeroes_the_time_weights_as_the_study_s_trainer_did(tmp_path, monkeypatch):
    """ars-moonshot-asinh-notime (``ars_zero_time_weights``): after one iteration, ARS's weights and
    its policy's are those of the study's own trainer (``--study-trainers``, which zeroed the
    policy's after its ``learn(1)``), bit for bit, at seed 0; their time weights zero."""
    import time

    import numpy as np
    import torch

    from agents.training import TrainOptions, build, train

    name = "ars-moonshot-asinh-notime"
    row = learnability.ROWS[name]
    monkeypatch.setattr(time, "time", StepClock(1.0))  # (readings 0, 1: one iteration; 2, 3: stop)
    predict, steps, _ = learnability._train_ars(row, row.config(), 0, 1.5 / 60, lambda steps, wall: None)
    monkeypatch.undo()
    study = predict.__closure__[0].cell_contents  # (the BatchedARS the study's predict flies)
    monkeypatch.setattr(agents.callbacks, "clock", StepClock(60.0))
    r = build(TrainOptions(algo="ars", hyperparams=learnability.train_config(name, 0.5), seed=0, out=str(tmp_path / "run"),
                           progress=False, verbose=0))
    train(r)
    assert study._n_updates == r.model._n_updates == 1 and steps == r.model.num_timesteps
    assert torch.equal(r.model.weights, study.weights)
    assert torch.equal(r.model.policy.action_net[0].weight, study.policy.action_net[0].weight)
    assert np.all(study.weights.numpy().reshape(5, -1)[:, -2:] == 0.0)
    r.venv.close()

"""A row of the learnability study through train_run (benchmarks/learnability.py's default path):
one PPO row and one ARS row trained from their files with the wall-clock stop (a replaced clock,
``agents.callbacks.clock``: PPO stops at its first step of 256 copies, ARS after its first
iteration), each writing a run directory whose files give the study's table row: its steps are
the run's, its numbers the final table's, which the saved agent flies again."""

import json
import os
import sys

import pytest

pytest.importorskip("sb3_contrib")

import agents
import agents.callbacks
from scole_gym.evaluation import evaluate

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks"))

import learnability  # noqa: E402


class StepClock:
    """A clock that advances ``step_s`` seconds at every reading."""

    def __init__(self, step_s):
        self.step_s, self.now = float(step_s), -float(step_s)

    def __call__(self):
        self.now += self.step_s
        return self.now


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


def test_a_row_train_run_cannot_do_is_refused_by_name(capsys):
    assert learnability.ROWS["bc-ppo"].study["missing"]
    with pytest.raises(SystemExit):
        learnability.main(["bc-ppo", "--no-progress"])
    err = capsys.readouterr().err
    assert "bc-ppo" in err and "by regression" in err and "--study-trainers" in err
    with pytest.raises(ValueError, match="train_run does not do"):
        learnability.run_row_train_run("bc-ppo", 0, 1.0, "unused")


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

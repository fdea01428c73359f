"""The training's wall-clock budget (``max_minutes``, :class:`agents.callbacks.WallClockStop`)
through :func:`agents.training.train_run`: a run whose budget is met stops long before its step
budget, records the budget in ``config.json`` and still writes its final evaluation; a bad value
is refused by name.  The time is a replaced clock (``agents.callbacks.clock``), not a sleep: each
reading advances it by a fixed step, so where the run stops is known in advance."""

import csv
import json

import pytest
import yaml

pytest.importorskip("stable_baselines3")
pytest.importorskip("sb3_contrib")

import agents.callbacks
from agents.config import RunConfig
from agents.training import TrainOptions, UserError, train_run

from tests.clocks import StepClock
from tests.tiny_config import ENV_ID, PPO_HP, SMALL

#: the tiny ARS of tests/agents/test_train_ars.py: 4 copies, 2 s records, so every iteration is 4 x 40 steps
ARS_KW = {**SMALL, "max_time_s": 2.0}
ITERATION = 4 * 40
ARS_HP = {"policy": "LinearPolicy", "n_timesteps": 100 * ITERATION, "n_delta": 2, "n_top": 1, "n_eval_episodes": 1,
          "learning_rate": 0.02, "delta_std": 0.02, "env_kwargs": ARS_KW, "residual": {"base": None, "scale": 0.1},
          "observation_transform": "linear", "eval": {"every": 10**9, "episodes": 1, "seed": 7}}
QUIET = {"progress": False, "plots": False, "baselines": False, "verbose": 0, "final_episodes": 1, "final_dynamics": "perturbation"}


def _run(tmp_path, hp, algo, monkeypatch, step_s, max_minutes):
    monkeypatch.setattr(agents.callbacks, "clock", StepClock(step_s))
    config = RunConfig.from_hyperparams({**hp, "max_minutes": max_minutes}, algo)
    return train_run(TrainOptions(algo=algo, hyperparams=config, out=str(tmp_path / "run"), **QUIET))


def _final_rows(res):
    with open(f"{res['out']}/evaluation.csv") as f:
        return list(csv.DictReader(f))


def test_ppo_stops_at_its_wall_clock_budget(tmp_path, monkeypatch):
    # 1 minute at 10 s a reading: the start's reading and five steps are under it, the sixth step's
    # reading (60 s) meets it, so the session ends after 6 vector steps of 2 copies
    hp = {**PPO_HP, "n_timesteps": 10**6, "eval": {"every": 10**9, "episodes": 1, "seed": 7}}
    res = _run(tmp_path, hp, "ppo", monkeypatch, 10.0, 1.0)
    assert res["stopped_by_clock"] is True
    assert res["num_timesteps"] == 6 * 2
    cfg = json.loads((tmp_path / "run" / "config.json").read_text())
    assert cfg["max_minutes"] == 1.0
    assert yaml.safe_load((tmp_path / "run" / "hyperparams.yml").read_text())["train.py"]["max_minutes"] == 1.0
    rows = _final_rows(res)
    assert [r["dynamics"] for r in rows] == ["perturbation"] and len(res["final"]) == 1


def test_ppo_without_the_budget_met_trains_its_steps(tmp_path, monkeypatch):
    res = _run(tmp_path, {**PPO_HP, "eval": {"every": 10**9, "episodes": 1, "seed": 7}}, "ppo", monkeypatch, 1e-6, 10.0)
    assert res["stopped_by_clock"] is False
    assert res["num_timesteps"] == PPO_HP["n_timesteps"]


def test_sac_stops_at_its_wall_clock_budget(tmp_path, monkeypatch):
    # as PPO: a reading a step, the sixth meets the minute; one copy, so 6 steps
    hp = {"policy": "MlpPolicy", "policy_kwargs": {"net_arch": [16, 16]}, "n_timesteps": 10**6, "n_envs": 1, "buffer_size": 1000,
          "learning_starts": 2, "batch_size": 4, "train_freq": 1, "gradient_steps": 1, "env_kwargs": SMALL,
          "residual": {"base": "tracking-lqr", "scale": 0.1}, "eval": {"every": 10**9, "episodes": 1, "seed": 7}}
    res = _run(tmp_path, hp, "sac", monkeypatch, 10.0, 1.0)
    assert res["stopped_by_clock"] is True and res["num_timesteps"] == 6
    assert res["model"]._n_updates >= 1  # (it trained past learning_starts before the budget ended it)
    assert len(_final_rows(res)) == 1


def test_ars_stops_between_iterations(tmp_path, monkeypatch):
    # readings at the start (0 s) and after each iteration (30, 60 s): the second iteration's meets
    # the minute, so ARS makes exactly 2 whole iterations (of 100 in its step budget)
    res = _run(tmp_path, ARS_HP, "ars", monkeypatch, 30.0, 1.0)
    assert res["stopped_by_clock"] is True
    assert res["num_timesteps"] == 2 * ITERATION
    assert res["model"]._n_updates == 2
    assert json.loads((tmp_path / "run" / "config.json").read_text())["max_minutes"] == 1.0
    assert len(_final_rows(res)) == 1


def test_a_zero_budget_trains_no_ars_iteration(tmp_path, monkeypatch):
    res = _run(tmp_path, ARS_HP, "ars", monkeypatch, 1.0, 0)
    assert res["stopped_by_clock"] is True
    assert res["num_timesteps"] == 0 and res["model"]._n_updates == 0
    assert len(_final_rows(res)) == 1  # the final evaluation still runs


def test_no_budget_is_no_setting():
    config = RunConfig.from_hyperparams(dict(PPO_HP), "ppo")
    assert config.max_minutes is None
    assert "max_minutes" not in config.hyperparams() and "max_minutes" not in config.to_document(ENV_ID)["train.py"]


@pytest.mark.parametrize("bad", [-1.0, float("inf"), float("nan"), "5", True, [1]])
def test_bad_budgets_are_refused_by_name(bad):
    with pytest.raises(ValueError, match=r"max_minutes=.* is not allowed; allowed: a finite number of minutes >= 0"):
        RunConfig.from_hyperparams({**PPO_HP, "max_minutes": bad}, "ppo")


def test_a_bad_budget_in_a_file_is_a_user_error(tmp_path):
    path = tmp_path / "OrbitSlew-v0_ppo.yml"
    hp = {k: v for k, v in PPO_HP.items() if k not in ("residual", "eval")}
    path.write_text(yaml.safe_dump({ENV_ID: hp, "train.py": {"max_minutes": -2}}))
    with pytest.raises(UserError, match=r"max_minutes=-2 is not allowed"):
        train_run(TrainOptions(hyperparams=str(path), out=str(tmp_path / "run"), **QUIET))


def test_train_py_takes_the_budget_as_a_flag(tmp_path, monkeypatch):
    import train

    monkeypatch.setattr(agents.callbacks, "clock", StepClock(30.0))
    path = tmp_path / "OrbitSlew-v0_ars.yml"
    hp = {k: v for k, v in ARS_HP.items() if k not in ("residual", "observation_transform", "eval")}
    path.write_text(yaml.safe_dump({ENV_ID: {**hp, "env_wrapper": [{"agents.residual.ResidualWrapper": {"base_controller": None,
                                                                                                         "scale": 0.1}}]},
                                    "train.py": {"observation_transform": "linear", "eval": ARS_HP["eval"]}}))
    res = train.run(["--hyperparams", str(path), "--out", str(tmp_path / "run"), "--max-minutes", "1", "--no-progress", "--no-plots",
                     "--no-baselines", "--verbose", "0", "--final-episodes", "1", "--final-dynamics", "perturbation"])
    assert res["num_timesteps"] == 2 * ITERATION
    assert json.loads((tmp_path / "run" / "config.json").read_text())["max_minutes"] == 1.0


def test_train_py_refuses_a_bad_budget_flag(tmp_path, capsys):
    import train

    with pytest.raises(SystemExit) as exc:
        train.run(["--algo", "ppo", "--max-minutes", "-1", "--out", str(tmp_path / "run"), "--no-progress"])
    assert exc.value.code == 2
    assert "max_minutes=-1.0 is not allowed" in capsys.readouterr().err


def test_the_evaluation_at_the_start_counts_against_the_budget(tmp_path, monkeypatch):
    """The clock starts before the start's evaluation (WallClockStop is the session's first
    callback): an evaluation at the start that takes the whole minute leaves PPO one step (the
    first step's reading meets the budget); had the clock started after it, PPO would train 6."""
    clk = StepClock(10.0)
    orig = agents.callbacks.EvalCallback.evaluate_now

    def slow_evaluation(self):
        clk.now += 60.0  # (the evaluation takes a minute of the replaced clock)
        return orig(self)

    monkeypatch.setattr(agents.callbacks.EvalCallback, "evaluate_now", slow_evaluation)
    monkeypatch.setattr(agents.callbacks, "clock", clk)
    hp = {**PPO_HP, "n_timesteps": 10**6, "eval": {"every": 10**9, "episodes": 1, "seed": 7}}
    config = RunConfig.from_hyperparams({**hp, "max_minutes": 1.0}, "ppo")
    res = train_run(TrainOptions(algo="ppo", hyperparams=config, out=str(tmp_path / "run"), **QUIET))
    assert res["stopped_by_clock"] is True
    assert res["num_timesteps"] == 1 * 2


def test_batched_ars_learn_is_sb3_contrib_s_loop_with_the_stop():
    """BatchedARS.learn is sb3-contrib's ARS.learn with one test added (``stop_requested``): the
    library's own loop run on the same model gives the same weights, step and update counts,
    callback events and log lines, over a session and its continuation (sb3-contrib is not pinned:
    this fails where its loop changes)."""
    import contextlib
    import io

    import numpy as np
    import torch
    from sb3_contrib import ARS
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import HumanOutputFormat, Logger

    from agents.factory import make_agent, make_vec_env

    hp = {**ARS_HP, "n_timesteps": 10**5, "learning_rate": "lin_0.02", "n_envs": 4}
    hp.pop("eval")

    class Events(BaseCallback):
        def __init__(self):
            super().__init__()
            self.events = []

        def _on_training_start(self):
            self.events.append(("start", self.model.num_timesteps))

        def _on_rollout_start(self):
            self.events.append(("rollout start", self.model.num_timesteps))

        def _on_rollout_end(self):
            self.events.append(("rollout end", self.model.num_timesteps))

        def _on_step(self):
            return True

        def _on_training_end(self):
            self.events.append(("end", self.model.num_timesteps))

    def run(library_loop):
        torch.manual_seed(0)
        model = make_agent("ars", make_vec_env(ENV_ID, hp, seed=0), hp, seed=0, verbose=1)
        events, out = Events(), io.StringIO()
        model.set_logger(Logger(None, [HumanOutputFormat(out)]))
        learn = (lambda *a, **k: ARS.learn(model, *a, **k)) if library_loop else model.learn
        with contextlib.redirect_stdout(out):
            learn(1000, callback=events, log_interval=2)
            learn(700, callback=events, reset_num_timesteps=False)
        log = [line for line in out.getvalue().splitlines() if "fps" not in line and "time_elapsed" not in line]
        return model.weights.detach().numpy().copy(), model.num_timesteps, model._n_updates, model.copy_steps, events.events, log

    ours, library = run(False), run(True)
    np.testing.assert_array_equal(ours[0], library[0])
    assert ours[1:] == library[1:]
    assert ours[2] >= 4 and len(ours[5]) > 10  # (several updates, and a log to compare)

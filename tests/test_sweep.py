"""``sweep.py``: seed and hyperparameter sweeps of train.py on Ray Tune.

A tiny sweep on a local Ray instance with 2 CPUs (2 trials of 256 steps on a small problem --
orbit roll20, 4 modes, 15 s records, 16-unit networks -- and 1 evaluation episode): both trials
finish, the table has both rows, the best is the argmax / argmin of the stated metric and its run
directory is copied; a failing trial (a negative learning rate, which torch's Adam rejects) is
recorded with its error while the other finishes; resuming runs no finished trial again (counted
by the attempts each trial records in its run directory, and the model files left untouched),
including after a real interruption (Ctrl-C of ``python sweep.py`` in a subprocess); the
description's validation; the message without Ray.

The in-process sweeps share one local Ray instance per pytest-xdist worker (a module fixture);
two workers each starting one is fine (independent local instances).  Nothing here checks that
the agents learn.
"""

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

import sweep
from agents import sweeps
from scole_gym.validation import UserError
from tests.tiny_config import ENV_ID, PPO_HP, SMALL

ROOT = Path(__file__).resolve().parents[1]

TINY_HP = {**PPO_HP, "eval": {"every": 10_000, "episodes": 1, "seed": 7}}


def _description(tmp_path, **changes):
    """A tiny sweep description (a dict) over a tiny hyperparameter file in ``tmp_path``."""
    hp_file = tmp_path / "tiny_ppo.yml"
    if not hp_file.exists():
        hp_file.write_text(yaml.safe_dump({ENV_ID: TINY_HP}))
    desc = {
        "algo": "ppo", "env": "orbit", "hyperparams_file": str(hp_file), "seeds": [0], "timesteps": 256,
        "eval": {"every": 10_000, "episodes": 1, "seed": 7}, "search": {"learning_rate": [1.0e-3, 5.0e-4]},
        "metric": "return", "plots": False, "final_episodes": 2,
    }
    desc.update(changes)
    return desc


def _write(tmp_path, desc, name="sweep.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(desc, sort_keys=False))
    return str(path)


def _read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _attempts(out, trial):
    with open(os.path.join(out, "runs", trial, sweeps.TRIAL_FILE)) as f:
        return json.load(f)["attempts"]


def _mtime(out, trial):
    return os.stat(os.path.join(out, "runs", trial, "model.zip")).st_mtime_ns


@pytest.fixture(scope="module")
def ray_local():
    ray = pytest.importorskip("ray")
    started = not ray.is_initialized()
    if started:
        sweeps.init_ray(num_cpus=2, verbose=0)
    yield ray
    if started:
        ray.shutdown()


# ---------------------------------------------------------------------------------------------
# the description (no Ray needed)
# ---------------------------------------------------------------------------------------------
def test_load_sweep_normalizes_the_description(tmp_path):
    desc = _description(
        tmp_path, seeds=[3, 4], env_kwargs={"n_modes": 6}, overrides={"n_envs": 1, "policy_kwargs.log_std_init": -2.0},
        search={"learning_rate": [1.0e-3, 3.0e-4], "clip_range": {"grid": [0.1, 0.2, 0.3]},
                "gae_lambda": {"type": "choice", "values": [0.9, 0.95]}, "ent_coef": {"type": "uniform", "low": 0, "high": 0.01},
                "max_grad_norm": {"type": "loguniform", "low": "1e-2", "high": 1}, "n_epochs": {"type": "randint", "low": 2, "high": 5},
                "residual.scale": [0.05, 0.1]},
        num_samples=2, metric="settling_time_s",
    )
    spec = sweeps.load_sweep(_write(tmp_path, desc))
    assert spec["env_id"] == ENV_ID and spec["algo"] == "ppo" and spec["mode"] == "min"
    assert spec["n_trials"] == 2 * (2 * 3 * 2) * 2
    hp = spec["hyperparams"]
    assert hp["env_kwargs"] == {**SMALL, "n_modes": 6} and hp["n_envs"] == 1 and hp["n_timesteps"] == 256
    assert hp["policy_kwargs"] == {"net_arch": {"pi": [16, 16], "vf": [16, 16]}, "log_std_init": -2.0}
    assert hp["eval"] == {"every": 10_000, "episodes": 1, "seed": 7} and hp["checkpoint_every"] == 10_000
    default = _description(tmp_path)
    del default["final_episodes"]
    assert spec["final_episodes"] == 2 and sweeps.load_sweep(default)["final_episodes"] is None  # (train.py's rule)
    s = spec["search"]
    assert s["learning_rate"] == {"type": "grid", "values": [1.0e-3, 3.0e-4]}
    assert s["clip_range"] == {"type": "grid", "values": [0.1, 0.2, 0.3]}
    assert s["max_grad_norm"] == {"type": "loguniform", "low": 0.01, "high": 1.0}  # "1e-2": YAML's string, read as a number
    assert s["n_epochs"] == {"type": "randint", "low": 2, "high": 5}
    assert sweeps.load_sweep(_description(tmp_path, metric="return"))["mode"] == "max"
    assert sweeps.load_sweep(_description(tmp_path, metric="return", mode="min"))["mode"] == "min"
    # the shipped example is valid, and the default hyperparameter file is the shipped one
    example = sweeps.load_sweep(str(ROOT / "sweeps" / "orbit_ppo_seeds.yaml"))
    assert example["n_trials"] == 6 and example["hyperparams_file"].endswith(os.path.join("hyperparams", "OrbitSlew-v0_ppo.yml"))


def test_the_documented_example_is_a_valid_description():
    text = (ROOT / "docs" / "training.md").read_text()
    block = text.split("### The sweep description", 1)[1].split("```yaml\n", 1)[1].split("```", 1)[0]
    desc = yaml.safe_load(block)
    assert set(desc) == set(sweeps.SWEEP_KEYS)
    desc.pop("hyperparams_file")  # a placeholder name
    spec = sweeps.load_sweep(desc)
    assert spec["n_trials"] == 3 * 2 * 2 * 2 and spec["search"]["n_epochs"]["type"] == "randint"


@pytest.mark.parametrize("changes, match", [
    ({"algorithm": "ppo"}, r"unknown key\(s\) \['algorithm'\]; allowed: \['algo'"),
    ({"algo": "dqn"}, r"algo='dqn' is not allowed; allowed: \['ppo', 'sac', 'ars'\]"),
    ({"env": "Pendulum-v1"}, r"env: env_id='Pendulum-v1' is not allowed"),
    ({"metric": "reward"}, r"metric='reward' is not allowed; allowed \(the evaluator's metrics\): \['settling_time_s'"),
    ({"mode": "best"}, r"mode='best' is not allowed; allowed: \['min', 'max'\]"),
    ({"seeds": []}, r"seeds=\[\] is not allowed; allowed: a non-empty list of integers"),
    ({"seeds": [0, 0]}, r"repeats a seed"),
    ({"timesteps": 0}, r"timesteps=0 is not allowed; allowed: an integer >= 1"),
    ({"final_episodes": 0}, r"final_episodes=0 is not allowed; allowed: an integer >= 1"),
    ({"search": {"learning_rate": 3e-4}}, r"search.learning_rate=0.0003 is not allowed; allowed: a list \(a grid\) or a mapping"),
    ({"search": {"learning_rate": {"type": "normal", "mean": 0}}}, r"type='normal' is not allowed; allowed: \['grid', 'choice'"),
    ({"search": {"learning_rate": {"type": "uniform", "low": 1}}}, r"type uniform needs \['low', 'high'\], missing \['high'\]"),
    ({"search": {"learning_rate": {"type": "uniform", "low": 1, "high": 2, "q": 1}}}, r"unknown key\(s\) \['q'\] for type uniform"),
    ({"search": {"learning_rate": {"type": "uniform", "low": 2, "high": 1}}}, r"low=2.0 must be below high=1.0"),
    ({"search": {"learning_rate": {"type": "loguniform", "low": 0, "high": 1}}}, r"low=0.0 is not allowed for loguniform; allowed: > 0"),
    ({"search": {"n_epochs": {"type": "randint", "low": 1.5, "high": 4}}}, r"n_epochs.low=1.5 is not allowed; allowed: an integer"),
    ({"search": {"learning_rate": {"type": "choice", "values": []}}}, r"values=\[\] is not allowed; allowed: a non-empty list"),
    ({"search": {"learningrate": [1e-3]}}, r"search key 'learningrate' is not a hyperparameter of this algorithm; allowed: \["),
    ({"search": {"n_timesteps": [100]}}, r"the budget is the sweep's 'timesteps'"),
    ({"search": {"eval.seed": [1, 2]}}, r"the evaluation is the sweep's 'eval'"),
    ({"search": {"residual.base": ["tracking-lqr", "pid"]}}, r"search.residual.base='pid'.*residual base='pid' is not allowed"),
    ({"overrides": {"buffer_size": 10}}, r"overrides key 'buffer_size' is not a hyperparameter"),  # a SAC argument
    ({"eval": {"episodes": 1, "every_steps": 5}}, r"eval: unknown key\(s\) \['every_steps'\]"),
    ({"hyperparams_file": "missing.yml"}, r"hyperparams_file: hyperparameter file not found"),
])
def test_bad_descriptions_name_the_key_and_what_is_allowed(tmp_path, changes, match):
    with pytest.raises(ValueError, match=match):
        sweeps.load_sweep(_description(tmp_path, **changes))


def test_every_agent_key_but_the_sweeps_own_may_be_overridden(tmp_path):
    # the keys train.py reads beside SB3's (agents.hyperparams.AGENT_KEYS), those a hand-kept list
    # had left out included, are overrides of a sweep; its own (the budget, eval, seed) are not
    over = {"observation_transform": "linear", "critic_warmup": 10, "vec_env": "batched", "save_replay_buffer": False}
    hp = sweeps.load_sweep(_description(tmp_path, overrides=over))["hyperparams"]
    assert {k: hp[k] for k in over} == over
    with pytest.raises(ValueError, match=r"the seeds are the sweep's 'seeds'"):
        sweeps.load_sweep(_description(tmp_path, overrides={"seed": 3}))


def test_missing_keys_and_command_line_errors(tmp_path, capsys):
    desc = _description(tmp_path)
    del desc["metric"], desc["seeds"]
    with pytest.raises(ValueError, match=r"missing required key\(s\) \['seeds', 'metric'\]"):
        sweeps.load_sweep(desc)
    bad = _write(tmp_path, _description(tmp_path, metric="reward"), "bad.yaml")
    with pytest.raises(SystemExit, match=r"^sweep.py: error: .*bad.yaml: metric='reward' is not allowed"):
        sweep.main([bad, "--out", str(tmp_path / "out")])
    (tmp_path / "broken.yaml").write_text("algo: [ppo\n")
    with pytest.raises(SystemExit, match=r"broken.yaml: not valid YAML"):
        sweep.main([str(tmp_path / "broken.yaml")])
    with pytest.raises(SystemExit, match="--retry-errored needs --resume"):
        sweep.main([bad, "--retry-errored"])
    with pytest.raises(SystemExit) as exc:
        sweep.main([str(ROOT / "sweeps" / "orbit_ppo_seeds.yaml"), "--help"])
    assert exc.value.code == 0 and "--address" in capsys.readouterr().out


def test_missing_ray_gives_the_install_command(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    monkeypatch.setitem(sys.modules, "ray.tune", None)
    with pytest.raises(SystemExit) as exc:
        sweep.main([_write(tmp_path, _description(tmp_path)), "--out", str(tmp_path / "out")])
    assert str(exc.value.code) == 'sweep.py: error: Ray is not installed; pip install -e ".[ray]"'
    # the library function raises the house's UserError, not SystemExit: sweep.py makes the exit
    with pytest.raises(UserError, match=r'^Ray is not installed; pip install -e "\.\[ray\]"$'):
        sweeps.run(_write(tmp_path, _description(tmp_path), "again.yaml"), out=str(tmp_path / "out2"), verbose=0)


def test_rank_rows_handles_infinite_settling_times_and_ties():
    rows = [
        {"trial": "a", "status": "ok", "settling_time_s": math.inf, "return": -1.0},
        {"trial": "b", "status": "ok", "settling_time_s": 12.0, "return": -3.0},
        {"trial": "c", "status": "error"},
        {"trial": "d", "status": "ok", "settling_time_s": math.nan, "return": 0.0},
        {"trial": "e", "status": "ok", "settling_time_s": 12.0, "return": -2.0},
        {"trial": "f", "status": "ok", "settling_time_s": math.inf, "return": -0.5},
    ]
    assert [r["trial"] for r in sweeps.rank_rows(rows, "settling_time_s", "min")] == ["e", "b", "f", "a", "d"]
    assert [r["trial"] for r in sweeps.rank_rows(rows, "return", "max")] == ["d", "f", "a", "e", "b"]
    assert [r["trial"] for r in sweeps.rank_rows(rows, "settling_time_s", "max")][:2] == ["f", "a"]


def _result(metrics, path, error=None):
    """A stand-in for Ray Tune's ``Result`` of one trial (what ``trial_row`` reads)."""
    from types import SimpleNamespace

    return SimpleNamespace(config={"seed": 0, "params": {"learning_rate": 1e-3}}, metrics=metrics, path=path, error=error)


def test_trial_row_takes_a_finished_trial_from_its_own_record(tmp_path):
    """A sweep restored from an experiment state saved between a trial's report and its end gives
    the trial's ``Result`` without ``done`` (or without any metrics): the row is that trial's,
    from Ray's metrics where they hold the sweep's metric, else from the last finished attempt of
    its ``sweep_trial.json``; a trial whose last attempt did not finish stays unfinished."""
    from agents.sweeps.results import finished_attempt, trial_row, write_json

    spec = {"search": {"learning_rate": [1e-3]}, "metric": "return"}
    metrics = {k: float(i) + 0.5 for i, k in enumerate(sweeps.SWEEP_METRICS)}
    metrics["settling_time_s"] = math.inf
    run = tmp_path / "abc"
    run.mkdir()
    record = {"trial_id": "abc", "seed": 0, "params": {}, "attempts": [
        {"status": "error", "wall_s": 1.25},
        {"status": "ok", "wall_s": 2.5, "metrics": metrics, "timesteps": 256},
    ]}
    write_json(str(run / sweeps.TRIAL_FILE), record)
    path = str(tmp_path / "trial_abc")
    reported = {**metrics, "timesteps": 256, "wall_s": 3.75, "trial_id": "abc", "run_dir": str(run)}
    for ray_metrics in ({**reported, "done": True}, {**reported, "done": False}, {}, {"trial_id": "abc"}):
        row = trial_row(_result(ray_metrics, path), spec, str(tmp_path))
        assert row["status"] == "ok" and row["trial"] == "abc" and row["run_dir"] == str(run), ray_metrics
        assert {k: row[k] for k in sweeps.SWEEP_METRICS} == metrics and row["timesteps"] == 256
        assert row["wall_s"] == pytest.approx(3.75) and row["attempts"] == 2 and row["learning_rate"] == 1e-3
    assert finished_attempt(record)["wall_s"] == pytest.approx(3.75)
    # a last attempt still running (an interruption), or one recorded without timesteps (a record
    # written before they were kept): unfinished, as Ray's result says
    for last in ({"status": "running"}, {"status": "ok", "wall_s": 2.5, "metrics": metrics}):
        write_json(str(run / sweeps.TRIAL_FILE), {**record, "attempts": [record["attempts"][0], last]})
        assert trial_row(_result({}, path), spec, str(tmp_path))["status"] == "unfinished", last
    # an error of Ray's result wins over the record
    row = trial_row(_result({}, path, error=RuntimeError("boom")), spec, str(tmp_path))
    assert row["status"] == "error" and "boom" in row["error"]


def test_param_space_maps_the_search_to_ray_domains(tmp_path):
    pytest.importorskip("ray")
    from ray import tune
    from ray.tune.search.sample import Categorical, Float, Integer

    spec = sweeps.load_sweep(_description(tmp_path, seeds=[1, 2], search={
        "learning_rate": [1e-3], "gamma": {"type": "choice", "values": [0.9, 0.99]},
        "ent_coef": {"type": "uniform", "low": 0, "high": 0.1}, "max_grad_norm": {"type": "loguniform", "low": 0.1, "high": 1},
        "n_epochs": {"type": "randint", "low": 1, "high": 3}}))
    space = sweeps.param_space(spec, runs_dir="/x")
    assert space["seed"] == tune.grid_search([1, 2]) and space["params"]["learning_rate"] == tune.grid_search([1e-3])
    p = space["params"]
    assert isinstance(p["gamma"], Categorical) and isinstance(p["ent_coef"], Float) and isinstance(p["n_epochs"], Integer)
    assert p["max_grad_norm"].lower == 0.1 and p["n_epochs"].upper == 3
    assert space["job"]["hyperparams"] == spec["hyperparams"] and space["job"]["runs_dir"] == "/x"


# ---------------------------------------------------------------------------------------------
# sweeps on a local Ray instance
# ---------------------------------------------------------------------------------------------
def test_two_trial_sweep_table_best_and_resume(ray_local, tmp_path):
    import agents

    path = _write(tmp_path, _description(tmp_path))
    out = str(tmp_path / "sweep")
    res = sweep.run(path, out=out, verbose=0)
    rows = res["rows"]
    assert res["complete"] and len(rows) == 2 and [r["status"] for r in rows] == ["ok", "ok"]
    assert sorted(r["learning_rate"] for r in rows) == [5.0e-4, 1.0e-3] and {r["seed"] for r in rows} == {0}
    table = _read_csv(os.path.join(out, "results.csv"))
    assert [t["trial"] for t in table] == [r["trial"] for r in rows]
    for col in ["trial", "status", "rank", "seed", "learning_rate", *sweeps.SWEEP_METRICS, "timesteps", "wall_s", "error"]:
        assert col in table[0], col
    assert all(int(t["timesteps"]) >= 256 and float(t["wall_s"]) > 0 and t["status"] == "ok" for t in table)
    # a settling time is a number or "inf" (an unsettled trial's inf is kept, not blanked)
    assert all(t[k] == "inf" or math.isfinite(float(t[k])) for t in table for k in ("settling_time_s", "env_settle_time_s"))
    # the best is the argmax of the metric (mode max: the default for return), by sources other
    # than the table: Ray Tune's own pick over the metrics the trials reported, and the final
    # evaluation each trial's run directory holds (evaluation.csv, the agent's row first)
    ray_best = res["results"].get_best_result("return", "max")
    assert res["best"]["trial"] == ray_best.metrics["trial_id"] and res["best"]["return"] == ray_best.metrics["return"]
    own = {r["trial"]: float(_read_csv(os.path.join(r["run_dir"], "evaluation.csv"))[0]["return"]) for r in rows}
    # each trial's final table flew the description's final_episodes (2), from the held-out seed 5000
    assert all("2 episode(s)" in Path(r["run_dir"], "evaluation.md").read_text() and "seeds 5000..5001" in
               Path(r["run_dir"], "evaluation.md").read_text() for r in rows)
    assert own[res["best"]["trial"]] == max(own.values()) and res["best"]["return"] == pytest.approx(own[res["best"]["trial"]])
    best = next(t for t in table if t["trial"] == res["best"]["trial"])
    assert best["rank"] == "1" and float(best["return"]) == pytest.approx(own[best["trial"]])
    md = Path(out, "results.md").read_text()
    assert all(f"| {r['trial']} | ok |" in md for r in rows) and "ranked by return (max)" in md
    info = json.loads(Path(out, "best", "best.json").read_text())
    assert info["trial"] == best["trial"] and info["value"] == pytest.approx(float(best["return"]))
    assert info["settings"] == {"learning_rate": float(best["learning_rate"])} and info["seed"] == 0
    agent = agents.load(os.path.join(out, "best"))
    assert agent.num_timesteps == int(best["timesteps"]) and agent.env_kwargs == SMALL
    assert yaml.safe_load(Path(out, "best", "hyperparams.yml").read_text())[ENV_ID]["learning_rate"] == float(best["learning_rate"])

    # resuming a finished sweep runs nothing again
    before = {r["trial"]: _mtime(out, r["trial"]) for r in rows}
    again = sweep.run(path, out=out, resume=True, verbose=0)
    assert [r["trial"] for r in again["rows"]] == [r["trial"] for r in rows]
    assert [r["return"] for r in again["rows"]] == [r["return"] for r in rows]
    for r in rows:
        assert len(_attempts(out, r["trial"])) == 1 and _mtime(out, r["trial"]) == before[r["trial"]]
        assert _attempts(out, r["trial"])[0]["timesteps"] == r["timesteps"]  # the record a restored row may need
    # a sweep directory needs --resume or --overwrite; a resume runs the same description.  The
    # library function raises the house's UserError (not SystemExit); sweep.py turns it into an exit
    with pytest.raises(UserError, match="already holds a sweep; pass --resume"):
        sweep.run(path, out=out, verbose=0)
    changed = _write(tmp_path, _description(tmp_path, timesteps=512), "changed.yaml")
    with pytest.raises(UserError, match=r"the sweep description changed .*\(hyperparams, timesteps\)"):
        sweep.run(changed, out=out, resume=True, verbose=0)
    with pytest.raises(SystemExit, match=r"^sweep.py: error: .*already holds a sweep; pass --resume"):
        sweep.main([path, "--out", out, "--verbose", "0"])


def test_failing_trial_is_recorded_and_the_other_finishes(ray_local, tmp_path):
    path = _write(tmp_path, _description(tmp_path, search={"learning_rate": [1.0e-3, -1.0e-3]}, metric="settling_time_s"))
    out = str(tmp_path / "sweep")
    res = sweep.run(path, out=out, verbose=0)
    by_lr = {r["learning_rate"]: r for r in res["rows"]}
    ok, bad = by_lr[1.0e-3], by_lr[-1.0e-3]
    assert res["complete"] and ok["status"] == "ok" and math.isfinite(ok["settling_time_s"])
    assert bad["status"] == "error" and "Invalid learning rate: -0.001" in bad["error"] and bad.get("rank") is None
    assert res["best"]["trial"] == ok["trial"]
    table = {t["trial"]: t for t in _read_csv(os.path.join(out, "results.csv"))}
    assert table[bad["trial"]]["status"] == "error" and "Invalid learning rate" in table[bad["trial"]]["error"]
    assert table[bad["trial"]]["settling_time_s"] == "" and table[ok["trial"]]["rank"] == "1"
    assert _attempts(out, bad["trial"])[0]["status"] == "error"

    # --retry-errored runs the failed trial again (from scratch: Ray gives it a new id), not the finished one
    mtime = _mtime(out, ok["trial"])
    again = sweep.run(path, out=out, resume=True, retry_errored=True, verbose=0)
    assert len(again["rows"]) == 2 and {r["status"] for r in again["rows"]} == {"ok", "error"}
    retried = next(r for r in again["rows"] if r["status"] == "error")
    assert retried["trial"] != bad["trial"] and "Invalid learning rate" in retried["error"]
    assert len(_attempts(out, ok["trial"])) == 1 and _mtime(out, ok["trial"]) == mtime


def test_uri_storage_sends_the_run_as_a_checkpoint(ray_local, tmp_path):
    """--storage as a URI (s3://... on a cluster; file:// here): the run directories travel as the
    trials' Ray checkpoints and the best one is fetched from the storage."""
    import agents

    store = tmp_path / "store"
    store.mkdir()
    path = _write(tmp_path, _description(tmp_path, search={}, seeds=[2]))
    out = str(tmp_path / "sweep")
    res = sweep.run(path, out=out, storage=f"file://{store}", verbose=0)
    assert res["complete"] and [r["status"] for r in res["rows"]] == ["ok"]
    assert res["experiment"] == f"file://{store}/sweep" and (store / "sweep" / "tuner.pkl").is_file()
    assert not os.path.exists(os.path.join(out, "runs"))
    assert agents.load(os.path.join(out, "best")).num_timesteps == res["rows"][0]["timesteps"]


def test_interrupted_sweep_resumes_without_redoing_finished_trials(ray_local, tmp_path):
    """Ctrl-C of ``python sweep.py`` while the second of two trials runs (one at a time), then
    ``--resume``: the finished trial is not run again, the interrupted one completes.  The first
    run is ``sweep.main`` with a training callback that holds the second trial at its training
    start (``tests/sweep_interrupt.py``): the interrupt comes when it is known to be running and
    unable to finish.  Both runs attach to the module's Ray instance with ``--address`` (as on a
    cluster: the repository travels as the job's working_dir)."""
    address = ray_local.get_runtime_context().gcs_address
    path = _write(tmp_path, _description(tmp_path, search={}, seeds=[0, 1], max_concurrent_trials=1))
    out = str(tmp_path / "sweep")
    gate = tmp_path / "gate"
    cmd = [path, "--out", out, "--address", address]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "tests.sweep_interrupt", str(gate), *cmd], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    # (waits for a condition, so a long limit costs nothing where the machine is quick: under a load
    # of 8-9 on 2 cores the first trial's training alone ran past 240 s)
    wait_s = 600
    deadline = time.monotonic() + wait_s
    try:
        while time.monotonic() < deadline and proc.poll() is None and not (gate / "held").exists():
            time.sleep(0.1)
        if not ((gate / "held").exists() and proc.poll() is None):
            proc.kill()  # (its second trial waits at the gate for good: reading its output would wait too)
            raise AssertionError(f"the second trial was not held within {wait_s} s: " + proc.communicate(timeout=60)[0])
        proc.send_signal(signal.SIGINT)
        log = proc.communicate(timeout=180)[0]
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, log
    first = {t["trial"]: t["status"] for t in _read_csv(os.path.join(out, "results.csv"))}
    done = [t for t, s in first.items() if s == "ok"]
    assert sorted(first.values()) == ["ok", "unfinished"], log
    mtime = _mtime(out, done[0])

    again = subprocess.run([sys.executable, str(ROOT / "sweep.py"), *cmd, "--resume"], check=False, cwd=ROOT, env=env,
                           capture_output=True, text=True, timeout=wait_s)
    assert again.returncode == 0, again.stdout + again.stderr
    table = {t["trial"]: t for t in _read_csv(os.path.join(out, "results.csv"))}
    assert set(table) == set(first) and {t["status"] for t in table.values()} == {"ok"}
    (todo,) = set(first) - set(done)
    assert len(_attempts(out, done[0])) == 1 and _mtime(out, done[0]) == mtime  # not run again
    assert len(_attempts(out, todo)) == 2  # started again (continuing its train.py run when it had a checkpoint)
    assert "resuming" in again.stdout

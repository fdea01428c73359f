"""train.py as a user meets it: argparse-style errors for bad input, the budget in whole rollouts,
a final evaluation that evaluate.py repeats, and a loaded agent evaluated on the bare env id."""

import csv
import importlib.util
import json
import math
import os
import subprocess
import sys

import pytest
import yaml

pytest.importorskip("stable_baselines3")

import agents
import train
from agents import training
from scole_gym.evaluation import evaluate

from tests.tiny_config import ENV_ID, PPO_HP, SMALL

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
#: the default agent's kind (a residual over TimeOptimal, reference "none"), tiny
TO_HP = {**PPO_HP, "n_timesteps": 128, "env_kwargs": {**SMALL, "reference": "none"}, "normalize": False,
         "residual": {"base": "time-optimal", "scale": 0.02}, "eval": {"every": 10_000, "episodes": 2, "seed": 7}}

#: the final table on the training dynamics only, for the tests whose subject is not the table
#: (its default, both dynamics, is tested on ``to_run`` and ``cond_run``)
ONE_DYNAMICS = ["--final-dynamics", "perturbation"]


def _yaml(tmp_path, name, hp):
    path = tmp_path / name
    path.write_text(yaml.safe_dump({ENV_ID: hp}))
    return str(path)


def _user_error(argv, capsys):
    """train.run expecting a user error: exit status 2 and a one-line argparse message."""
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:
        train.run(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: python train.py") and "Traceback" not in err
    assert err.rstrip().splitlines()[-1] == str(exc.value)  # the message, also for callers (sweep.py)
    return err.split("python train.py: error: ", 1)[1]


@pytest.mark.parametrize("argv, words", [
    (["--env-kwargs", '{"maneuver": "bogus"}'], ["maneuver", "'bogus'", "roll20"]),
    (["--env-kwargs", '{"n_modes": -1}'], ["n_modes", "-1", "[1, 40]"]),
    (["--env-kwargs", '{"no_such_option": 1}'], ["no_such_option"]),
    (["--env-kwargs", '{"maneuver": '], ["--env-kwargs", "JSON"]),
    (["--env-kwargs", "[1]"], ["--env-kwargs", "JSON object"]),
    (["--env-kwargs", '{"reference": "bang-bang"}'], ["TimeOptimal", "reference='none'"]),  # the default base needs "none"
    (["--env-kwargs", '{"curriculum": {"steps": 5}}'], ["env_kwargs.curriculum", "--env-kwargs", "--hyperparams FILE",
                                                       "train.py: section has curriculum"]),  # (the training's, no env option)
    (["--timesteps", "0"], ["--timesteps", ">= 1", "0"]),
    (["--timesteps", "12.5"], ["--timesteps", "whole number"]),
    (["--n-envs", "0"], ["--n-envs"]),
    (["--eval-episodes", "0"], ["--eval-episodes"]),
    (["--final-episodes", "0"], ["--final-episodes", ">= 1"]),
    (["--residual-scale", "-1"], ["--residual-scale", "[0, 2]"]),
    (["--env", "CartPole-v1"], ["--env", "CartPole-v1", "scole_gym/OrbitSlew-v0"]),
    (["--final-dynamics", "linear"], ["--final-dynamics='linear'", "perturbation", "nonlinear"]),
    (["--final-dynamics", "perturbation,perturbation"], ["--final-dynamics='perturbation,perturbation'", "nonlinear"]),
])
def test_bad_input_is_an_argparse_error_and_writes_nothing(argv, words, tmp_path, capsys):
    out = tmp_path / "run"
    hp = _yaml(tmp_path, "to.yml", TO_HP)  # the default agent's kind, small
    msg = _user_error(["--hyperparams", hp, "--out", str(out), "--no-progress", "--verbose", "0"] + argv, capsys)
    for w in words:
        assert w in msg, (w, msg)
    assert not out.exists()


def test_bad_hyperparameter_file_is_an_argparse_error(tmp_path, capsys):
    bad = _yaml(tmp_path, "bad.yml", {**PPO_HP, "no_such_ppo_argument": 1})
    msg = _user_error(["--hyperparams", bad, "--out", str(tmp_path / "r"), "--no-progress", "--verbose", "0"], capsys)
    assert "PPO" in msg and "no_such_ppo_argument" in msg
    msg = _user_error(["--hyperparams", str(tmp_path / "missing.yml"), "--out", str(tmp_path / "r"), "--verbose", "0"], capsys)
    assert "missing.yml" in msg


def test_the_script_prints_no_traceback():
    proc = subprocess.run([sys.executable, os.path.join(ROOT, "train.py"), "--timesteps", "0"], cwd=ROOT,
                          capture_output=True, text=True, timeout=120,
                          env=dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", "")))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == "python train.py: error: --timesteps=0 is not allowed; allowed: a whole number >= 1"


def test_budget_is_rounded_up_to_whole_rollouts_and_said_so(tmp_path, capsys):
    """PPO trains whole rollouts (here 2 envs x 64 steps = 128): a budget of 200 trains 256 steps,
    and the start message and the progress bar (SB3's, whose total is learn()'s
    total_timesteps) say 256, not 200."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Total(BaseCallback):
        def _on_training_start(self):
            self.total = self.locals["total_timesteps"] - self.model.num_timesteps  # the progress bar's total

        def _on_step(self):
            return True

    assert "rounded up" in train.build_parser().format_help()
    assert training.rollout_steps("ppo", PPO_HP) == 2 * 64
    hp = _yaml(tmp_path, "ppo.yml", {**PPO_HP, "eval": {"every": 10_000, "episodes": 1, "seed": 7}})
    cb = Total()
    capsys.readouterr()
    res = train.run(["--hyperparams", hp, "--out", str(tmp_path / "r"), "--timesteps", "200", "--no-progress", "--no-plots",
                     "--no-baselines"] + ONE_DYNAMICS, callbacks=[cb])
    assert res["num_timesteps"] == 256 and cb.total == 256
    printed = capsys.readouterr().out
    assert "budget 200 steps (200 to go, rounded up to 256 (whole rollouts of 128 steps))" in printed
    # resumed with a larger budget: the rest (512 - 256 = 256) is two whole rollouts, trained exactly
    cb2 = Total()
    res2 = train.run(["--resume", "--out", str(tmp_path / "r"), "--timesteps", "500", "--no-progress", "--no-plots",
                      "--no-baselines", "--verbose", "0"] + ONE_DYNAMICS, callbacks=[cb2])
    assert cb2.total == 256 and res2["num_timesteps"] == 512
    # the run's configuration is one RunConfig, the flags applied to it; hyperparams.yml holds it
    from agents.config import RunConfig

    cfg, cfg2 = res["run_config"], res2["run_config"]
    assert isinstance(cfg, RunConfig) and cfg.hyperparams() == res["hyperparams"] and cfg.n_timesteps == 200
    assert cfg2.n_timesteps == 500 and cfg2.eval.seed == 7 and cfg2 == cfg.with_overrides(timesteps=500, resumed=True)
    assert agents.RunDirectory(tmp_path / "r").read_run_config(ENV_ID, "ppo") == cfg2


@pytest.fixture(scope="module")
def to_run(tmp_path_factory):
    """A tiny run of the default agent's kind (residual over TimeOptimal on reference "none")."""
    tmp = tmp_path_factory.mktemp("to")
    hp = _yaml(tmp, "to.yml", TO_HP)
    out = str(tmp / "run")
    res = train.run(["--hyperparams", hp, "--out", out, "--seed", "1", "--no-progress", "--no-plots", "--verbose", "0",
                     "--final-episodes", "2"])
    return res, out


def test_evaluate_takes_a_loaded_agent_on_the_bare_id(to_run):
    """evaluate(agents.load(run), id): the agent brings its reference, modes and record length."""
    _, out = to_run
    agent = agents.load(out)
    bare = evaluate(agent, ENV_ID, episodes=1, seed=3, progress=False)
    from scole_gym.controller_options import required_env_options

    assert agent.env_options == required_env_options(agent) == {**SMALL, "reference": "none"}
    assert bare.env_kwargs["reference"] == "none" and bare.env_kwargs["n_modes"] == 4
    explicit = evaluate(agent, ENV_ID, episodes=1, seed=3, env_kwargs=agent.env_kwargs, progress=False)
    assert bare.summary["return"] == explicit.summary["return"]  # randomize off or on: same deterministic episode
    assert bare.episodes[0]["n_steps"] == round(15.0 / 0.05)  # the agent's 15 s record, not the default one
    # the evaluation's own conditions apply; an option the agent needs cannot be overridden
    nonlinear = evaluate(agent, ENV_ID, episodes=1, seed=3, env_kwargs={"dynamics": "nonlinear"}, progress=False)
    assert nonlinear.env_kwargs["dynamics"] == "nonlinear"
    with pytest.raises(ValueError, match=r"needs the env option reference='none', but env_kwargs sets reference='bang-bang'"):
        evaluate(agent, ENV_ID, episodes=1, env_kwargs={"reference": "bang-bang"}, progress=False)


def test_compare_raises_on_an_agent_conflict(to_run):
    from agents.report import compare

    _, out = to_run
    with pytest.raises(ValueError, match=r"n_modes=4.*n_modes=6"):
        compare([("agent", agents.load(out))], ENV_ID, {"n_modes": 6}, episodes=1, seed=0, baselines=())


def _load_evaluate_script():
    spec = importlib.util.spec_from_file_location("scole_evaluate_script_for_train", os.path.join(ROOT, "evaluate.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _commands(out):
    """The argv (less ``python evaluate.py``) of each dynamics' block of the final table, in its order."""
    import shlex

    md = open(os.path.join(out, "evaluation.md")).read()
    argvs = [shlex.split(part.split("`", 1)[0]) for part in md.split("The same as `")[1:]]
    assert all(argv[:2] == ["python", "evaluate.py"] for argv in argvs)
    return [argv[2:] for argv in argvs]


def test_final_table_is_what_evaluate_py_gives_on_the_run(to_run, tmp_path):
    """The final table states its seeds, options and, for each dynamics, the evaluate.py command;
    running that command gives the same agent and baseline rows.  One settling time, under one
    name, in each dynamics' table."""
    res, out = to_run
    md = open(os.path.join(out, "evaluation.md")).read()
    assert "seeds 5000..5001" in md and "terminate_on_settle=False" in md
    assert "env settle" not in md and md.count("settling time (s, mean)") == 2
    with open(os.path.join(out, "eval_log.csv")) as f:
        assert "env_settle_time_s" not in next(csv.reader(f))
    with open(os.path.join(out, "evaluation.csv")) as f:
        assert "env_settle_time_s" not in next(csv.reader(f))
    commands = _commands(out)
    assert len(commands) == len(res["final"]) == 2
    script = _load_evaluate_script()
    for argv, block in zip(commands, res["final"]):
        assert json.loads(_opt(argv, "--env-kwargs")) == {**SMALL, "dynamics": block["dynamics"]}
        assert _opt(argv, "--seed") == str(train.FINAL_SEED) and _opt(argv, "--episodes") == "2"
        runs = script.evaluate_controllers(
            script.resolve_env_id(_opt(argv, "--env")), script.resolve_controllers(_opt(argv, "--controllers")),
            json.loads(_opt(argv, "--env-kwargs")), int(_opt(argv, "--episodes")), int(_opt(argv, "--seed")), False)
        by_label = {r["label"]: r["result"] for r in runs}
        ours = {name: r for name, r, _ in block["rows"]}
        assert by_label[out].summary["settling_time_s"] == ours["ppo + time-optimal"].summary["settling_time_s"]
        assert by_label[out].summary["return"] == ours["ppo + time-optimal"].summary["return"], block["dynamics"]
        for name in ("bang-bang", "lqr", "tracking-lqr", "time-optimal"):
            assert by_label[name].summary["return"] == ours[name].summary["return"], (block["dynamics"], name)
            assert by_label[name].env_kwargs == ours[name].env_kwargs, (block["dynamics"], name)
        assert [ep["seed"] for ep in ours["ppo + time-optimal"].episodes] == [train.FINAL_SEED, train.FINAL_SEED + 1]


def test_final_table_scores_both_dynamics_with_the_base_and_a_verdict_on_each(to_run):
    """Trained on the perturbation model, the agent, its base and the baselines are scored on it
    and on the nonlinear plant (a block each, the training one first); each row, in evaluation.md
    and in evaluation.csv, names its dynamics; the paired verdict with the base is given per dynamics."""
    from scole_gym.reporting import paired_settling, paired_verdict

    res, out = to_run
    assert [(b["dynamics"], b["trained"]) for b in res["final"]] == [("perturbation", True), ("nonlinear", False)]
    assert res["rows"] is res["final"][0]["rows"] and res["paired"] is res["final"][0]["paired"]
    names = [n for n, _, _ in res["rows"]]
    assert names[names.index("time-optimal") - 1].startswith("ppo + time-optimal")  # the base beside the agent
    assert set(names) >= {"ppo + time-optimal", "time-optimal", "bang-bang", "lqr", "tracking-lqr"}
    for block in res["final"]:
        assert [n for n, _, _ in block["rows"]] == names
        for name, r, _ in block["rows"]:
            assert r.env_kwargs["dynamics"] == block["dynamics"], (block["dynamics"], name)
    (_, p, _), (_, nl, _) = res["final"][0]["rows"][0], res["final"][1]["rows"][0]
    import numpy as np

    assert not np.array_equal(p.episodes[0]["trace"]["pointing_error_deg"], nl.episodes[0]["trace"]["pointing_error_deg"])
    # evaluation.csv: the dynamics of every number
    with open(os.path.join(out, "evaluation.csv")) as f:
        table = list(csv.DictReader(f))
    assert [(r["dynamics"], r["controller"]) for r in table] == [(d, n) for d in ("perturbation", "nonlinear") for n in names]
    for row, (name, r, _) in zip(table, res["final"][0]["rows"] + res["final"][1]["rows"]):
        assert float(row["return"]) == r.summary["return"], (row["dynamics"], name)
    # evaluation.md: a block per dynamics, the dynamics in every row, the verdict on each
    md = open(os.path.join(out, "evaluation.md")).read()
    assert "both dynamics (perturbation (trained on), nonlinear)" in md
    p_at, nl_at, v_at = (md.index("### dynamics: perturbation (trained on)"), md.index("### dynamics: nonlinear"),
                         md.index("Against its base, episode by episode, per dynamics"))
    assert p_at < nl_at < v_at
    for name in names:
        assert f"| {name} | perturbation |" in md[p_at:nl_at] and f"| {name} | nonlinear |" in md[nl_at:v_at], name
    for block, label in zip(res["final"], ("perturbation (trained on)", "nonlinear")):
        by_name = {n: r for n, r, _ in block["rows"]}
        [(name, cmp, line)] = [pair for pair in block["paired"] if pair[0] == "ppo + time-optimal"]
        assert cmp == paired_settling(by_name[name].episodes, by_name["time-optimal"].episodes)
        assert line == paired_verdict(name, "time-optimal", cmp) and f"- {label}: {line}" in md[v_at:], label


def test_final_dynamics_restricts_the_final_table(to_run, tmp_path):
    """--final-dynamics nonlinear: one block, on the plant, and nothing of the perturbation model
    in evaluation.md, evaluation.csv or the plots (a resumed run with its budget met only reports)."""
    import shutil

    _, out = to_run
    run2 = str(tmp_path / "nl_only")
    shutil.copytree(out, run2)
    res = train.run(["--resume", "--out", run2, "--final-dynamics", "nonlinear", "--final-episodes", "1", "--no-baselines",
                     "--no-progress", "--verbose", "0"])
    assert [(b["dynamics"], b["trained"]) for b in res["final"]] == [("nonlinear", False)]
    assert all(r.env_kwargs["dynamics"] == "nonlinear" for _, r, _ in res["rows"])
    with open(os.path.join(run2, "evaluation.csv")) as f:
        assert {r["dynamics"] for r in csv.DictReader(f)} == {"nonlinear"}
    md = open(os.path.join(run2, "evaluation.md")).read()
    assert "the nonlinear dynamics only" in md and "### dynamics: perturbation" not in md and "| perturbation |" not in md
    assert os.path.isfile(os.path.join(run2, "pointing_error_nonlinear.png"))
    assert not os.path.exists(os.path.join(run2, "pointing_error_perturbation.png"))


#: the default agent's kind trained on conditions: randomized initial deviations (a condition of
#: the problem, which the final table must fly) and a curriculum (a training device, no env option:
#: the set's own key, which the final table has nothing to do with)
COND_KWARGS = {**SMALL, "reference": "none", "randomize": {"initial": 1.0}}
COND_HP = {**TO_HP, "env_kwargs": COND_KWARGS, "curriculum": {"tolerance_deg": 1.0, "steps": 1000}}


@pytest.fixture(scope="module")
def cond_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cond")
    out = str(tmp / "run")
    res = train.run(["--hyperparams", _yaml(tmp, "cond.yml", COND_HP), "--out", out, "--seed", "1", "--no-progress",
                     "--no-plots", "--verbose", "0", "--final-episodes", "4"])
    return res, out


def _command_argv(out):
    """The evaluate.py command of the first block (the training dynamics)."""
    return _commands(out)[0]


def _opt(argv, flag):
    return argv[argv.index(flag) + 1]


def test_final_table_flies_the_training_conditions_without_the_curriculum(cond_run):
    """The final table scores the agent on the distribution it trained on (randomize), not on
    one unrandomized episode; the curriculum (the training's) is no env option; the seeds are the held-out
    final ones; its base sits beside it."""
    res, out = cond_run
    names = [name for name, _, _ in res["rows"]]
    agent_rows = [n for n in names if n.startswith("ppo + time-optimal")]
    assert names[len(agent_rows)] == "time-optimal"  # the base, right after the agent's row(s)
    assert set(names) >= {"bang-bang", "lqr", "tracking-lqr", "time-optimal"}
    for name, r, _ in res["rows"]:
        assert r.env_kwargs["randomize"] == {"initial": 1.0}, name
        assert "curriculum" not in r.env_kwargs, name
        assert [ep["seed"] for ep in r.episodes] == [train.FINAL_SEED + i for i in range(4)], name
    agent, base = res["rows"][0][1], dict((n, r) for n, r, _ in res["rows"])["time-optimal"]
    first = [ep["trace"]["pointing_error_deg"][0] for ep in agent.episodes]
    assert len(set(first)) == 4  # randomized: four different initial states ...
    assert first == [ep["trace"]["pointing_error_deg"][0] for ep in base.episodes]  # ... the same for the base
    argv = _command_argv(out)
    kw = json.loads(_opt(argv, "--env-kwargs"))
    assert kw == {**{k: v for k, v in COND_KWARGS.items() if k != "reference"}, "dynamics": "perturbation"}
    assert _opt(argv, "--seed") == str(train.FINAL_SEED) and _opt(argv, "--episodes") == "4"
    md = open(os.path.join(out, "evaluation.md")).read()
    assert '"randomize": {"initial": 1.0}' in md and "curriculum" not in md and "seeds 5000..5003" in md
    assert res["hyperparams"]["curriculum"] == {"tolerance_deg": 1.0, "steps": 1000, "stages": None}


@pytest.mark.parametrize("block", [0, 1], ids=["perturbation", "nonlinear"])
def test_final_table_has_the_paired_difference_with_its_base_and_a_verdict(cond_run, block):
    """On each dynamics (block 0: the training one, perturbation; 1: nonlinear), the paired
    difference with the base over the randomized episodes and its verdict line."""
    import numpy as np

    from scole_gym.reporting import paired_settling, paired_verdict

    res, out = cond_run
    final = res["final"][block]
    assert final["dynamics"] == ("perturbation", "nonlinear")[block]
    rows = final["rows"]
    by_name = {n: r for n, r, _ in rows}
    ta = np.array([ep["settling_time_s"] for ep in rows[0][1].episodes])
    tb = np.array([ep["settling_time_s"] for ep in by_name["time-optimal"].episodes])
    ok = np.isfinite(ta) & np.isfinite(tb)
    assert ok.sum() >= 2  # the tiny agent is its base plus a small residual: it settles
    name, cmp, line = final["paired"][0]
    assert name == rows[0][0] and cmp["n"] == ok.sum() and cmp["episodes"] == 4
    d = ta[ok] - tb[ok]
    assert cmp["differences"] == pytest.approx(d.tolist())
    assert cmp["mean"] == pytest.approx(ta[ok].mean() - tb[ok].mean(), abs=1e-12)  # mean of differences = difference of means
    assert cmp["se"] == pytest.approx(np.std(d, ddof=1) / np.sqrt(ok.sum()), abs=1e-12)
    # the verdict is the rule's on these episodes: paired_settling's (which the constructed cases
    # of test_paired_lines_give_the_known_verdicts and tests/test_reporting.py pin)
    assert cmp == paired_settling(rows[0][1].episodes, by_name["time-optimal"].episodes)
    md = open(os.path.join(out, "evaluation.md")).read()
    label = final["dynamics"] + (" (trained on)" if final["trained"] else "")
    assert line == paired_verdict(name, "time-optimal", cmp) and f"- {label}: {line}" in md
    assert "paired difference" in line and "standard error" in line
    assert line.endswith(f": {cmp['verdict']} (rule: mean + 2 SE < 0 to win).")
    assert "mean + 2 SE < 0" in md


def _result(times, seed0=train.FINAL_SEED):
    """A stand-in for an evaluation result: its episodes' seeds and settling times."""
    import types

    return types.SimpleNamespace(episodes=[{"seed": seed0 + i, "settling_time_s": t} for i, t in enumerate(times)])


BASE_TIMES = [4.35, 4.40, 4.35, 4.40]
#: (agent's settling times against BASE_TIMES, the verdict they must get, the paired differences'
#: mean and standard error worked out by hand: agent minus base per episode, over those both
#: settle; SE = sample standard deviation / sqrt(n); the rule: a win if mean + 2 SE < 0 and no
#: episode only the base settles, a loss if mean - 2 SE > 0 or one is, else not distinguishable)
KNOWN_VERDICTS = [
    # d = (-0.25, -0.20, -0.25, -0.25): mean -0.2375, SE 0.0125; -0.2375 + 0.025 < 0
    ([4.10, 4.20, 4.10, 4.15], "it wins", -0.2375, 0.0125),
    # d = (0.25, 0.30, 0.25, 0.25): mean 0.2625, SE 0.0125; 0.2625 - 0.025 > 0
    ([4.60, 4.70, 4.60, 4.65], "it does not win", 0.2625, 0.0125),
    # d = (-0.35, 0.40, -0.25, 0.30): mean 0.025, squares about it 0.4325, SE sqrt(0.4325 / 3) / 2 = 0.19
    ([4.00, 4.80, 4.10, 4.70], "not distinguishable", 0.025, (0.4325 / 3) ** 0.5 / 2),
    # faster on the 3 both settle, d = (-0.25, -0.20, -0.25): mean -0.7 / 3, SE 1 / 60; but the
    # fourth the base settles is left unsettled
    ([4.10, 4.20, 4.10, float("inf")], "it does not win", -0.7 / 3, 1 / 60),
    # the factor 2 at both ends: d = (-0.2, 0, -0.2, 0), mean -0.1, SE 0.1 / sqrt(3) = 0.0577:
    # mean + 2 SE = +0.015 (a 1 SE rule would call it a win)
    ([4.15, 4.40, 4.15, 4.40], "not distinguishable", -0.1, 0.1 / 3**0.5),
    # d = (0.2, 0, 0.2, 0): mean - 2 SE = -0.015 (a 1 SE rule would call it a loss)
    ([4.55, 4.40, 4.55, 4.40], "not distinguishable", 0.1, 0.1 / 3**0.5),
    # d = (-0.18, -0.02, -0.18, -0.02): mean -0.1, SE 0.08 / sqrt(3) = 0.0462, mean + 2 SE = -0.0076
    # (a 3 SE rule would not call it a win)
    ([4.17, 4.38, 4.17, 4.38], "it wins", -0.1, 0.08 / 3**0.5),
]


def test_paired_lines_give_the_known_verdicts():
    """The final table's comparison (training.paired_lines) on constructed episodes: each agent row
    before the base gets the verdict, mean and standard error known for its settling times, the
    rows after the base none."""
    names = [f"agent {i}" for i in range(len(KNOWN_VERDICTS))]
    rows = ([(n, _result(t), None) for n, (t, *_) in zip(names, KNOWN_VERDICTS)]
            + [("time-optimal", _result(BASE_TIMES), None), ("bang-bang", _result([9.0] * 4), None)])
    pairs = training.paired_lines(rows, "time-optimal")
    assert [name for name, _, _ in pairs] == names
    for (name, cmp, line), (times, verdict, mean, se) in zip(pairs, KNOWN_VERDICTS):
        assert cmp["verdict"] == verdict, name
        assert cmp["mean"] == pytest.approx(mean, abs=1e-9) and cmp["se"] == pytest.approx(se, abs=1e-9), name
        assert cmp["n"] == sum(map(math.isfinite, times)) and cmp["agent_only_unsettled"] == 4 - cmp["n"], name
        assert line.startswith(f"{name} settles ") and line.endswith(f": {verdict} (rule: mean + 2 SE < 0 to win)."), line
    assert training.paired_lines(rows, None) == [] and training.paired_lines(rows[:-2], "time-optimal") == []


def test_the_stated_command_reproduces_the_final_table(cond_run, tmp_path, capsys):
    """`python evaluate.py` with the command stated above the table gives the same episodes, the
    same means and the same paired comparison."""
    res, out = cond_run
    script = _load_evaluate_script()
    capsys.readouterr()
    assert script.run(_command_argv(out) + ["--out", str(tmp_path), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    with open(tmp_path / "results.csv") as f:
        per_ep = list(csv.DictReader(f))
    ours = {("ppo + time-optimal" if n.startswith("ppo + time-optimal") and "best" not in n else n): r for n, r, _ in res["rows"]}
    labels = {r["controller"] for r in per_ep}
    assert labels == {out, "bang-bang", "lqr", "tracking-lqr", "time-optimal"} | ({os.path.join(out, "best")} & labels)
    for label in ("time-optimal", "bang-bang", "lqr", "tracking-lqr", out):
        mine = ours["ppo + time-optimal" if label == out else label]
        theirs = [r for r in per_ep if r["controller"] == label]
        assert [int(r["seed"]) for r in theirs] == [ep["seed"] for ep in mine.episodes], label
        assert [float(r["settling_time_s"]) for r in theirs] == [ep["settling_time_s"] for ep in mine.episodes], label
        assert [float(r["return"]) for r in theirs] == [ep["return"] for ep in mine.episodes], label
    from scole_gym.reporting import paired_verdict

    _, cmp, _ = res["paired"][0]
    line = paired_verdict(out, "time-optimal", cmp)  # the same line, under evaluate.py's label (the path)
    assert line in printed and line in (tmp_path / "results.md").read_text()


def test_final_episodes_default_to_enough_for_a_standard_error(to_run):
    """Without --final-episodes the final table flies FINAL_EPISODES (20) episodes, or the YAML's
    eval.episodes if more; --final-episodes sets it."""
    res, out = to_run
    s = training.TrainingRun(out, "ppo", ENV_ID, 1, res["hyperparams"], res["config"])  # (a flat set: made a RunConfig)
    assert train.FINAL_EPISODES >= 20 and training.final_evaluation_plan(s)["episodes"] == train.FINAL_EPISODES
    s.config = s.config.with_overrides(eval_episodes=30)
    assert training.final_evaluation_plan(s)["episodes"] == 30
    assert training.final_evaluation_plan(s, episodes=3)["episodes"] == 3
    assert "--final-episodes" in train.build_parser().format_help()


def test_final_dynamics_order_the_training_one_first(to_run):
    """The blocks: the training dynamics first (an agent trained on the plant is scored on it
    first), then the other; --final-dynamics parses names, comma lists and "both", and nothing else."""
    res, out = to_run
    s = training.TrainingRun(out, "ppo", ENV_ID, 1, res["run_config"], res["config"])
    blocks = training.final_evaluation_plan(s)["blocks"]
    assert [(b["dynamics"], b["trained"]) for b in blocks] == [("perturbation", True), ("nonlinear", False)]
    s.config = s.config.with_overrides(env_kwargs={"dynamics": "nonlinear"})
    plan = training.final_evaluation_plan(s)
    assert plan["training_dynamics"] == "nonlinear"
    assert [(b["dynamics"], b["trained"]) for b in plan["blocks"]] == [("nonlinear", True), ("perturbation", False)]
    assert [b["env_kwargs"]["dynamics"] for b in plan["blocks"]] == ["nonlinear", "perturbation"]
    assert '"dynamics": "perturbation"' in plan["blocks"][1]["command"]
    [only] = training.final_evaluation_plan(s, dynamics="perturbation")["blocks"]
    assert (only["dynamics"], only["trained"]) == ("perturbation", False)
    assert training.parse_final_dynamics("nonlinear, perturbation") == ("nonlinear", "perturbation")
    assert training.parse_final_dynamics("both") == training.parse_final_dynamics(["perturbation", "nonlinear"]) == train.FINAL_DYNAMICS
    for bad in ("", "linear", "perturbation,", [], ["nonlinear", "nonlinear"], 3):
        with pytest.raises(ValueError, match=r"--final-dynamics=.* is not allowed; allowed: one of perturbation, nonlinear"):
            training.parse_final_dynamics(bad)
    assert "--final-dynamics" in train.build_parser().format_help()

"""``python evaluate.py``: runs end to end, writes results.md / results.csv / the plots, and reports
user errors (exit status 2, a message naming what is wrong and what is allowed)."""

import csv
import importlib.util
import json
import math
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from baselines import BASELINES, BangBang
from scole_gym.comparison import plan
from tests.figures import check_png, record_saved_figures

ROOT = Path(__file__).resolve().parents[1]
SMALL = json.dumps({"n_modes": 4, "max_time_s": 20})


def _load_script():
    spec = importlib.util.spec_from_file_location("scole_evaluate_script", ROOT / "evaluate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


script = _load_script()


def _read_csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _user_error(argv, capsys):
    """Run the script expecting a user error; returns its message (stderr)."""
    with pytest.raises(SystemExit) as exc:
        script.run(argv)
    assert exc.value.code == 2
    return capsys.readouterr().err


@pytest.fixture(scope="module")
def orbit_run(tmp_path_factory):
    """The run's directory and what each of its figures plots (tests/figures.py)."""
    out = tmp_path_factory.mktemp("eval")
    argv = ["--env", "orbit", "--controllers", "bang-bang,lqr", "--episodes", "1", "--env-kwargs", SMALL,
            "--out", str(out), "--no-progress"]
    with pytest.MonkeyPatch.context() as mp:
        figures = record_saved_figures(mp)
        assert script.run(argv) == 0
    return out, figures


def test_writes_reports_and_plots(orbit_run, capsys):
    out, _ = orbit_run
    for name in ("results.md", "results.csv", "pointing_error.png", "elastic_energy.png", "commands.png"):
        assert (out / name).is_file(), name

    md = (out / "results.md").read_text()
    assert "scole_gym/OrbitSlew-v0" in md
    assert "rigid time-optimal" in md and "flexible time-optimal" in md and "shuttle moments only" in md
    # orbit roll20, all actuators, dt 0.05 (scole_gym/bounds): rigid 3.85 s, flexible 4.25 s,
    # shuttle-only bang-bang 13.00 s on the control grid
    assert "**3.850 s**" in md and "**4.250 s**" in md and "13.000 s" in md
    table = [line for line in md.splitlines() if line.startswith("| ")]
    assert table[0].startswith("| controller | settling time (s) | settling / flexible bound | settled fraction |")
    assert [row.split("|")[1].strip() for row in table[1:]] == ["bang-bang", "lqr"]

    rows = _read_csv(out / "results.csv")
    assert tuple(rows[0].keys()) == script.CSV_COLUMNS
    for col in ("settling_time_s", "settling_over_flexible_bound", "peak_pointing_error_after_slew_deg",
                "final_pointing_error_deg", "residual_elastic_energy_j", "control_effort", "peak_command_fraction",
                "return", "flexible_min_time_s"):
        assert col in rows[0]
    assert [(r["controller"], r["episode"], r["seed"]) for r in rows] == [("bang-bang", "0", "0"), ("lqr", "0", "0")]
    for r in rows:
        assert float(r["flexible_min_time_s"]) == pytest.approx(4.25)
        assert float(r["record_length_s"]) == pytest.approx(20.0)
        settle = float(r["settling_time_s"])
        ratio = float(r["settling_over_flexible_bound"])
        assert math.isfinite(settle) and ratio == pytest.approx(settle / 4.25)
        assert json.loads(r["env_kwargs"])["reference"] == "bang-bang"


def test_the_plots_show_each_controllers_first_episode(orbit_run):
    """The figures plot the episodes results.csv reports: per controller a line over the record
    (n_steps + 1 points from 0 to record_length_s) ending at its final pointing error and residual
    elastic energy, the commands peaking at its peak command fraction; the PNGs show them."""
    out, figures = orbit_run
    rows = {r["controller"]: r for r in _read_csv(out / "results.csv")}
    assert set(figures) == {"pointing_error.png", "elastic_energy.png", "commands.png"}
    [pointing], [energy], commands = figures["pointing_error.png"], figures["elastic_energy.png"], figures["commands.png"]
    assert list(pointing) == ["bang-bang", "lqr", "0.02 deg"] and list(energy) == ["bang-bang", "lqr"]
    np.testing.assert_array_equal(pointing["0.02 deg"][1], [0.02, 0.02])
    assert len(commands) == 5  # a panel per actuator: each controller's line and the limits +-1
    for name, r in rows.items():
        n, length = int(r["n_steps"]), float(r["record_length_s"])
        for x, _ in (pointing[name], energy[name], *(panel[name] for panel in commands)):
            assert len(x) == n + 1 and x[0] == 0.0 and x[-1] == pytest.approx(length), name
        assert pointing[name][1][-1] == max(float(r["final_pointing_error_deg"]), 1e-7), name
        assert energy[name][1][-1] == max(float(r["residual_elastic_energy_j"]), 1e-12), name
        assert max(np.abs(panel[name][1]).max() for panel in commands) == pytest.approx(float(r["peak_command_fraction"])), name
    assert not np.array_equal(pointing["bang-bang"][1], pointing["lqr"][1])
    for name, shape in (("pointing_error.png", (500, 900)), ("elastic_energy.png", (500, 900)), ("commands.png", (1000, 900))):
        check_png(out / name, shape)  # 9 x 5 (9 x 10) inches at 100 dpi, the two controllers' lines C0 and C1


def test_conflicting_env_kwargs(capsys):
    msg = _user_error(["--controllers", "lqr", "--env-kwargs", '{"reference": "none"}', "--no-progress"], capsys)
    assert "'lqr'" in msg and "reference='bang-bang'" in msg and "reference='none'" in msg


def test_bad_controller_name(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # so that "lqrr" is not a path either
    msg = _user_error(["--controllers", "bang-bang,lqrr", "--out", str(tmp_path), "--no-progress"], capsys)
    assert "'lqrr'" in msg and "neither a baseline" in msg
    for name in BASELINES:
        assert repr(name) in msg


def test_nonexistent_agent_path(capsys, tmp_path):
    path = str(tmp_path / "no_such_agent.zip")
    msg = _user_error(["--controllers", path, "--no-progress"], capsys)
    assert repr(path) in msg and "nor an existing agent path" in msg


def test_existing_path_without_the_agents_package(capsys, tmp_path, monkeypatch):
    """An agent path where ``agents`` cannot be imported (its dependencies missing): a user error
    naming the path and the reason, not a traceback."""
    path = tmp_path / "agent.zip"
    path.write_bytes(b"")
    monkeypatch.setitem(sys.modules, "agents", None)  # import agents -> ImportError
    msg = _user_error(["--controllers", str(path), "--no-progress"], capsys)
    assert repr(str(path)) in msg and "'agents' package cannot be imported" in msg and "agents.load" in msg


def test_agent_path_loaded_with_agents_load(capsys, tmp_path, monkeypatch):
    path = tmp_path / "agent.zip"
    path.write_bytes(b"")
    fake = types.ModuleType("agents")
    loaded = []

    def load(p):
        loaded.append(p)
        return BangBang.from_env  # a callable env -> controller, as evaluate() accepts

    fake.load = load
    monkeypatch.setitem(sys.modules, "agents", fake)
    out = tmp_path / "out"
    assert script.run(["--controllers", str(path), "--env-kwargs", SMALL,
                       "--out", str(out), "--no-progress"]) == 0
    assert loaded == [str(path)]
    rows = _read_csv(out / "results.csv")
    assert [r["controller"] for r in rows] == [str(path)]


def test_bad_env(capsys):
    msg = _user_error(["--env", "scole_gym/Nope-v0", "--controllers", "lqr", "--no-progress"], capsys)
    assert "'scole_gym/Nope-v0'" in msg and "scole_gym/OrbitSlew-v0" in msg and "scole_gym/LabSlew-v0" in msg


def test_bad_env_kwargs(capsys):
    msg = _user_error(["--env-kwargs", "{not json", "--no-progress"], capsys)
    assert "--env-kwargs" in msg and "JSON" in msg
    msg = _user_error(["--env-kwargs", "[1, 2]", "--no-progress"], capsys)
    assert "JSON object" in msg
    msg = _user_error(["--controllers", "lqr", "--env-kwargs", '{"n_modes": 0}', "--no-progress"], capsys)
    assert "n_modes" in msg and "not valid" in msg


def test_bad_episodes(capsys):
    msg = _user_error(["--episodes", "0", "--no-progress"], capsys)
    assert "--episodes" in msg


def test_agent_needs_only_its_interface_options():
    """A saved agent needs the options of its observation and action; the conditions it was
    trained under (dynamics, randomize, ...) give way to the evaluation's own."""
    from agents.inference import LoadedAgent

    model = types.SimpleNamespace(action_space=types.SimpleNamespace(shape=(5,)), num_timesteps=0)
    env_kwargs = {"reference": "none", "n_modes": 10, "dynamics": "perturbation", "randomize": {"initial": 1.0},
                  "terminate_on_settle": False}
    agent = LoadedAgent(model, {"algo": "ppo", "env_id": "scole_gym/OrbitSlew-v0", "env_kwargs": env_kwargs})
    assert agent.env_options == {"reference": "none", "n_modes": 10}
    [entry] = plan([("run", agent)], {"dynamics": "nonlinear"})
    assert entry.env_kwargs == {"dynamics": "nonlinear", "reference": "none", "n_modes": 10}
    with pytest.raises(ValueError, match="reference"):
        plan([("run", agent)], {"reference": "bang-bang"})
    # evaluate.py reports the conflict as a user error, before anything runs
    with pytest.raises(script.UserError, match=r"'run' needs the env option reference='none', but --env-kwargs sets"):
        script.evaluate_controllers("scole_gym/OrbitSlew-v0", [("run", "agent", agent)], {"reference": "bang-bang"}, 1, 0, False)


def test_a_baseline_needs_the_options_of_baselines_env_options():
    from baselines import ENV_OPTIONS

    controllers = script.resolve_controllers(",".join(BASELINES))
    assert [kind for _, kind, _ in controllers] == ["baseline"] * len(BASELINES)
    entries = plan([(label, obj) for label, _, obj in controllers], {"n_modes": 4})
    assert {e.label: e.env_kwargs for e in entries} == {n: {"n_modes": 4, **ENV_OPTIONS.get(n, {})} for n in BASELINES}
    assert entries[list(BASELINES).index("time-optimal")].env_kwargs["reference"] == "none"


def test_csv_metrics_hold_every_evaluator_metric_in_order():
    from scole_gym.evaluation import METRICS

    assert [m for m in script.CSV_METRICS if m in METRICS] == list(METRICS)
    assert script.CSV_METRICS[-1] == "n_steps" and len(set(script.CSV_METRICS)) == len(script.CSV_METRICS)


def test_a_distribution_compares_each_episode_with_its_own_maneuvers_bound(tmp_path, capsys):
    """On a maneuver distribution every episode's ratio is to the bound of the maneuver it flew
    (results.csv names it), not to the first episode's; the report gives the bounds' range."""
    import gymnasium as gym

    import scole_gym  # noqa: F401
    from scole_gym.bounds import lower_bounds
    from scole_gym.envs.maneuvers import pair_of_info

    dist = {"axis": "random", "angle_deg": [5, 30], "n": 2, "seed": 4}
    kw = {"n_modes": 2, "max_time_s": 20, "maneuver": dist}
    argv = ["--env", "orbit", "--controllers", "lqr", "--episodes", "4", "--env-kwargs", json.dumps(kw),
            "--out", str(tmp_path), "--no-progress"]
    assert script.run(argv) == 0
    rows = _read_csv(tmp_path / "results.csv")
    assert len({r["maneuver"] for r in rows}) == 2  # 4 episodes of a library of 2 (seeds 0..3)
    env = gym.make("scole_gym/OrbitSlew-v0", **{**kw, "reference": "bang-bang"})
    for r in rows:
        _, info = env.reset(seed=int(r["seed"]))
        assert script._maneuver_text(info["maneuver"]) == r["maneuver"]
        axis, angle = pair_of_info(info["maneuver"])
        own = lower_bounds(gym.make("scole_gym/OrbitSlew-v0", **{**kw, "maneuver": (axis, angle)}))
        assert float(r["flexible_min_time_s"]) == pytest.approx(own["flexible_min_time_s"])
        assert float(r["settling_over_flexible_bound"]) == pytest.approx(float(r["settling_time_s"]) / own["flexible_min_time_s"])
    flex = sorted({float(r["flexible_min_time_s"]) for r in rows})
    assert len(flex) == 2 and flex[0] < flex[1]  # two angles, two bounds
    md = (tmp_path / "results.md").read_text()
    assert "a maneuver distribution of 2 maneuvers" in md and f"{flex[0]:.3f} to {flex[1]:.3f} s" in md

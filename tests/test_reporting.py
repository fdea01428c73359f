"""``scole_gym.reporting``: the number formatting and tables every report uses, and
``scole_gym.controller_options``: the option policy of every evaluator."""

import csv
import math
import types

import numpy as np
import pytest

from scole_gym.controller_options import controller_env_kwargs, required_env_options
from scole_gym.reporting import format_number, markdown_table, write_csv


@pytest.mark.parametrize("value, fmt, expected", [
    (None, None, "n/a"),
    ("", None, "n/a"),
    (math.nan, None, "n/a"),
    (math.inf, None, "inf"),
    (-math.inf, "{:.2f}", "-inf"),
    (13.4, "{:.2f}", "13.40"),
    (3.0, None, "3"),
    (np.float32(0.25), None, "0.25"),
    (2.0 / 3.0, None, "0.6667"),
    (1.5e-4, None, "1.500e-04"),
    (123456.7, None, "1.235e+05"),
    (True, None, "True"),
    ("ok", None, "ok"),
])
def test_format_number(value, fmt, expected):
    assert format_number(value, fmt) == expected


def test_format_number_missing_cell():
    assert format_number(None, missing="") == "" and format_number("", missing="") == ""


def test_markdown_table_layout():
    text = markdown_table(["controller", "t (s)"], [["lqr", "13.40"]], title="T", numeric_from=1)
    assert text.splitlines() == ["**T**", "", "| controller | t (s) |", "|---|---:|", "| lqr | 13.40 |"]


def test_write_csv_round_trip(tmp_path):
    path = tmp_path / "t.csv"
    write_csv(path, ["a", "b"], [[1, "x"], [2.5, ""]])
    with open(path, newline="") as fh:
        assert list(csv.reader(fh)) == [["a", "b"], ["1", "x"], ["2.5", ""]]


def test_one_policy_for_conflicting_options():
    required = {"reference": "none"}
    # an option set otherwise is never replaced silently: the message names both values
    with pytest.raises(ValueError, match="'time-optimal' needs the env option reference='none'.*env_kwargs sets reference='bang-bang'"):
        controller_env_kwargs("time-optimal", {"reference": "bang-bang", "n_modes": 4}, required, source="env_kwargs")
    merged = controller_env_kwargs("time-optimal", {"n_modes": 4}, required)
    assert merged == {"reference": "none", "n_modes": 4}
    # a maneuver given as a tuple is the list it reads back as from a run's config.json
    axis_angle = {"maneuver": [[0, 0, 1], 10.0]}
    assert controller_env_kwargs("agent", {"maneuver": ((0, 0, 1), 10.0)}, axis_angle) == axis_angle
    assert controller_env_kwargs("lqr", None, {}) == {}


def test_a_controller_states_the_options_it_needs():
    """The evaluators read ``env_options`` off the controller: an object, a class, or the class
    behind a bound classmethod (``TimeOptimal.from_env``); anything else needs none."""
    from baselines import BASELINES, ENV_OPTIONS, LQG, BangBang, TimeOptimal

    assert required_env_options(TimeOptimal) == required_env_options(TimeOptimal.from_env) == {"reference": "none"}
    assert required_env_options(LQG.from_env) == {"observation": "sensors"}
    assert required_env_options(BangBang.from_env) == {}  # it runs on either reference
    assert required_env_options(lambda env: None) == {} and required_env_options(object()) == {}
    assert required_env_options(types.SimpleNamespace(env_options={"n_modes": 4})) == {"n_modes": 4}
    req = required_env_options(TimeOptimal)
    req["reference"] = "bang-bang"  # a copy
    assert TimeOptimal.env_options == {"reference": "none"}
    # baselines.ENV_OPTIONS: what each class declares, what it needs and what it is compared on
    assert ENV_OPTIONS == {n: {**c.compared_with, **c.env_options} for n, c in BASELINES.items()}
    assert ENV_OPTIONS["lqr"] == {"reference": "bang-bang"} and ENV_OPTIONS["input-shaped"] == {"reference": "none"}


def _eps(times, seed0=0):
    return [{"seed": seed0 + i, "settling_time_s": t} for i, t in enumerate(times)]


def test_paired_settling_pairs_finite_episodes_and_counts_the_unsettled():
    """The paired difference of settling times, agent minus base per episode: its mean equals the
    difference of the means over the episodes both settle, SE = std(ddof=1)/sqrt(n); an unsettled
    episode (inf, NaN) is counted, not averaged."""
    import numpy as np

    from scole_gym.reporting import paired_settling, paired_verdict

    a = [4.10, 4.20, math.inf, 4.05, 4.30, math.nan]
    b = [4.35, 4.40, 4.35, math.inf, 4.45, math.nan]
    cmp = paired_settling(_eps(a), _eps(b))
    d = np.array([4.10 - 4.35, 4.20 - 4.40, 4.30 - 4.45])
    assert cmp["n"] == 3 and cmp["episodes"] == 6
    assert cmp["mean"] == pytest.approx(np.mean([4.10, 4.20, 4.30]) - np.mean([4.35, 4.40, 4.45]))
    assert cmp["mean"] == pytest.approx(d.mean())
    assert cmp["se"] == pytest.approx(np.std(d, ddof=1) / np.sqrt(3))
    assert cmp["percent"] == pytest.approx(-100 * d.mean() / np.mean([4.35, 4.40, 4.45]))
    assert (cmp["agent_only_unsettled"], cmp["base_only_unsettled"], cmp["both_unsettled"]) == (1, 1, 1)
    assert cmp["verdict"] == "it does not win"  # faster where both settle, but it leaves one the base settles
    line = paired_verdict("agent", "base", cmp)
    assert "unsettled by agent only" in line and "over the 3 both settle" in line and line.endswith("it does not win (rule: mean + 2 SE < 0 to win).")


@pytest.mark.parametrize("agent, base, verdict", [
    ([4.1, 4.2, 4.1, 4.15], [4.35, 4.4, 4.35, 4.4], "it wins"),                    # consistently faster
    ([4.1, 4.2, 4.1, 4.15, math.inf], [4.35, 4.4, 4.35, 4.4, math.inf], "it wins"),  # unsettled by both: not counted
    ([4.6, 4.7, 4.6, 4.65], [4.35, 4.4, 4.35, 4.4], "it does not win"),            # consistently slower
    ([4.0, 4.8, 4.1, 4.7], [4.35, 4.4, 4.35, 4.4], "not distinguishable"),         # mean -0.0 +- noise
    ([4.35, 4.4, 4.35, 4.4], [4.35, 4.4, 4.35, 4.4], "not distinguishable"),       # identical: SE 0, mean 0
    ([4.1], [4.35], "not distinguishable"),                                         # one pair: no SE
    ([4.5, 4.6, 4.5, 4.6, 4.1], [4.35, 4.4, 4.35, 4.4, math.inf], "not distinguishable"),  # slower, but settles one more
])
def test_paired_verdict_rule(agent, base, verdict):
    from scole_gym.reporting import paired_settling

    cmp = paired_settling(_eps(agent), _eps(base))
    assert cmp["verdict"] == verdict, cmp


def test_paired_settling_refuses_different_episodes():
    from scole_gym.reporting import paired_settling

    with pytest.raises(ValueError, match="seeds"):
        paired_settling(_eps([4.0, 4.1]), _eps([4.0, 4.1], seed0=5))
    with pytest.raises(ValueError, match="number"):
        paired_settling(_eps([4.0, 4.1]), _eps([4.0]))

"""``scole_gym.reporting``: the number formatting, tables and option policy every report uses."""

import csv
import math

import numpy as np
import pytest

from scole_gym.evaluation import METRICS
from scole_gym.reporting import CSV_METRICS, controller_env_kwargs, format_number, markdown_table, write_csv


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


def test_csv_metrics_hold_every_evaluator_metric_in_order():
    assert [m for m in CSV_METRICS if m in METRICS] == list(METRICS)
    assert CSV_METRICS[-1] == "n_steps" and len(set(CSV_METRICS)) == len(CSV_METRICS)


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

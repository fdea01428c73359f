"""Final evaluation of a trained agent against the classical baselines, as a table and plots."""

from __future__ import annotations

import csv
import math
import os

from baselines import STANDARD
from scole_gym.reporting import format_number
from scole_gym.reporting import markdown_table as _table
from scole_gym.reporting import write_csv as _write_csv

from .config import EVAL_DEFAULTS

__all__ = ["BASELINE_NAMES", "COLUMNS", "compare", "markdown_table", "plot_learning_curve", "plot_pointing", "write_csv"]

#: the baselines the agent is compared with (:data:`baselines.STANDARD`), each on the common env
#: options with the options it needs (``baselines.ENV_OPTIONS``: tracking-lqr runs with
#: reference="bang-bang", time-optimal with reference="none"); one that still cannot be built is
#: reported as n/a
BASELINE_NAMES = STANDARD

#: (summary key, column header)
COLUMNS = (
    ("settling_time_s", "settling time (s, mean)"),
    ("settling_time_s_median", "settling time (s, median)"),
    ("settled_fraction", "settled fraction"),
    ("peak_pointing_error_after_slew_deg", "peak error after slew (deg)"),
    ("final_pointing_error_deg", "final error (deg)"),
    ("residual_elastic_energy_j", "final elastic energy (J)"),
    ("control_effort", "control effort (s)"),
    ("return", "return"),
    ("diverged_fraction", "diverged fraction"),
)


def compare(controllers, env_id, env_kwargs, episodes=EVAL_DEFAULTS["episodes"], seed=EVAL_DEFAULTS["seed"], baselines=BASELINE_NAMES,
            progress=False):
    """Evaluate each ``(name, controller)`` of ``controllers`` (the agents) and each baseline on
    the same seeds by the path ``evaluate.py`` takes (:func:`scole_gym.comparison.compare`):
    every controller on the common ``env_kwargs`` plus the options it needs (an agent: its
    ``env_options``, the interface options of its ``env_kwargs``; a baseline: ``baselines.ENV_OPTIONS``,
    e.g. the reference).  An option of ``env_kwargs`` that contradicts what a controller needs
    raises ``ValueError`` naming both values, before anything runs
    (:func:`scole_gym.controller_options.controller_env_kwargs`).  Returns a list of ``(name,
    EvaluationResult or None, note)``, agents first; a baseline that cannot be built for its
    options gets ``None`` and the reason."""
    from baselines import NamedBaseline
    from scole_gym.comparison import compare as compare_on_same_episodes

    entries = list(controllers) + [(b, NamedBaseline(b)) for b in baselines]
    return compare_on_same_episodes(entries, env_id, env_kwargs, episodes, seed, optional=tuple(baselines), progress=progress)


def _per_row(dynamics, rows):
    """The dynamics of each row: ``dynamics`` is None (no column), one name (every row) or one per row."""
    if dynamics is None or isinstance(dynamics, str):
        return [dynamics] * len(rows)
    dynamics = list(dynamics)
    if len(dynamics) != len(rows):
        raise ValueError(f"{len(dynamics)} dynamics for {len(rows)} rows")
    return dynamics


def markdown_table(rows, title=None, dynamics=None):
    """The table of ``rows`` (``[(name, EvaluationResult or None, note)]``); ``dynamics`` (the
    env option each row was flown on: one name, or one per row) adds a "dynamics" column."""
    dyn = _per_row(dynamics, rows)
    lead = (lambda d, name: [name, d]) if dynamics is not None else (lambda d, name: [name])
    cells = [lead(d, name) + [format_number(None if res is None else res.summary.get(k)) for k, _ in COLUMNS]
             for d, (name, res, _) in zip(dyn, rows)]
    notes = [f"* {name}{'' if d is None else f' ({d})'}: n/a ({note})" for d, (name, res, note) in zip(dyn, rows) if res is None]
    header = ["controller"] + (["dynamics"] if dynamics is not None else []) + [h for _, h in COLUMNS]
    table = _table(header, cells, title)
    return "\n".join([table] + ([""] + notes if notes else [])) + "\n"


def write_csv(rows, path, dynamics=None):
    """``rows`` as CSV (a column per summary key, and the note); ``dynamics`` (one name, or one
    per row) adds a first column "dynamics": the env option each row's numbers were flown on."""
    dyn = _per_row(dynamics, rows)
    lead = (lambda d, name: [d, name]) if dynamics is not None else (lambda d, name: [name])
    _write_csv(path, lead("dynamics", "controller") + [k for k, _ in COLUMNS] + ["note"],
               [lead(d, name) + ["" if res is None else res.summary.get(k) for k, _ in COLUMNS] + [note]
                for d, (name, res, note) in zip(dyn, rows)])


def plot_pointing(rows, path, tol=0.02, title=""):
    """Pointing error against time (log scale, the 0.02 deg line), first episode of each row, the
    agent's thicker (:func:`scole_gym.plots.plot_trace`, as ``evaluate.py`` draws it)."""
    from scole_gym.plots import plot_trace

    return plot_trace([(name, res) for name, res, _ in rows], path, "pointing_error_deg", "pointing error (deg)",
                      title=title or "pointing error (first evaluation episode)", tolerance_deg=tol,
                      emphasize_first=True, dpi=120)


def plot_learning_curve(eval_csv, path, reference=None):
    """Evaluation return and settling time against training steps, from ``eval_log.csv``;
    ``reference``: {name: EvaluationResult summary} drawn as horizontal lines."""
    from scole_gym.plots import pyplot

    plt = pyplot()
    if plt is None or not os.path.exists(eval_csv):
        return None
    with open(eval_csv) as f:
        data = list(csv.DictReader(f))
    if not data:
        return None
    steps = [int(float(r["timesteps"])) for r in data]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, key, label in ((axes[0], "return", "evaluation return"), (axes[1], "settling_time_s", "settling time (s)")):
        vals = [float(r[key]) for r in data]
        ax.plot(steps, vals, "o-", label="agent")
        for name, summ in (reference or {}).items():
            v = float(summ.get(key, math.nan))
            if math.isfinite(v):
                ax.axhline(v, ls="--", lw=1, label=name, color="C1" if name == "tracking-lqr" else None)
        ax.set_xlabel("environment steps")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path

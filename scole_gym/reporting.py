"""Tables, number formatting and evaluation options shared by ``evaluate.py``, ``agents.report``
and ``sweep.py``, so that every report writes numbers, Markdown and CSV the same way.

    from scole_gym.reporting import format_number, markdown_table, write_csv

    markdown_table(["controller", "settling time (s)"], [["lqr", format_number(13.4, "{:.2f}")]])
"""

from __future__ import annotations

import csv
import json
import math
import numbers

from .evaluation import METRICS

__all__ = [
    "AGENT_INTERFACE_OPTIONS",
    "CSV_METRICS",
    "TRAINING_ONLY_OPTIONS",
    "controller_env_kwargs",
    "format_number",
    "markdown_table",
    "required_env_options",
    "write_csv",
]

#: what ``evaluate.py`` adds after some of the evaluator's per-episode METRICS
_DERIVED = {"settling_time_s": ("settling_over_flexible_bound", "settled"), "env_settle_time_s": ("env_settled",)}
#: per-episode scalar columns of ``evaluate.py``'s results.csv: the evaluator's METRICS, each
#: followed by what is derived from it, then the number of steps
CSV_METRICS = tuple(c for m in METRICS for c in (m, *_DERIVED.get(m, ()))) + ("n_steps",)

#: the env options of a saved agent that define its observation and action (the others it was
#: trained with -- dynamics, randomize, terminate_on_settle, ... -- are evaluation conditions)
AGENT_INTERFACE_OPTIONS = ("maneuver", "reference", "observation", "actuators", "n_modes", "control_dt", "max_time_s")
#: the env options that are training devices: every evaluation drops them (it scores the problem itself)
TRAINING_ONLY_OPTIONS = ("curriculum",)


def format_number(value, fmt=None, missing="n/a"):
    """One table cell for ``value``.

    ``missing`` for None or ``""``; ``str(value)`` for anything that is not a number (a bool
    included); ``"inf"`` / ``"-inf"``; ``"n/a"`` for NaN; otherwise ``fmt.format(value)`` when
    ``fmt`` is given (``"{:.2f}"``), else a whole number as such (below 1e6), a magnitude below
    1e-3 or from 1e5 on in e-notation (``"1.234e-04"``), the rest with 4 significant digits.
    """
    if value is None or (isinstance(value, str) and value == ""):
        return missing
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return str(value)
    v = float(value)
    if math.isnan(v):
        return "n/a"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    if fmt is not None:
        return fmt.format(v)
    if v == int(v) and abs(v) < 1e6:
        return str(int(v))
    if abs(v) < 1e-3 or abs(v) >= 1e5:
        return f"{v:.3e}"
    return f"{v:.4g}"


def markdown_table(header, rows, title=None, numeric_from=None):
    """A Markdown table (no trailing newline) of ``header`` cells and ``rows`` of cells (strings).

    ``title``: a bold line and a blank line above the table.  ``numeric_from``: the columns from
    this index on are right-aligned (``---:``).
    """
    align = ["---:" if numeric_from is not None and i >= numeric_from else "---" for i in range(len(header))]
    lines = [f"**{title}**", ""] if title else []
    lines.append("| " + " | ".join(header) + " |")
    lines.append("|" + "|".join(align) + "|")
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def write_csv(path, header, rows):
    """Write ``header`` and ``rows`` (lists of values) to the CSV file ``path``."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)


def required_env_options(kind, controller):
    """The env options a controller needs: for ``kind="baseline"`` (``controller`` its name) its
    ``baselines.ENV_OPTIONS`` entry; for ``kind="agent"`` the options of its ``env_kwargs`` that
    define its observation and action (:data:`AGENT_INTERFACE_OPTIONS`)."""
    if kind == "baseline":
        from baselines import ENV_OPTIONS

        return dict(ENV_OPTIONS.get(controller, {}))
    if kind != "agent":
        raise ValueError(f"kind={kind!r} is not allowed; allowed: ['baseline', 'agent']")
    opts = getattr(controller, "env_kwargs", None)
    if not isinstance(opts, dict):
        return {}
    return {k: v for k, v in opts.items() if k in AGENT_INTERFACE_OPTIONS}


def controller_env_kwargs(label, env_kwargs, required, source="--env-kwargs"):
    """The env options controller ``label`` is evaluated on: ``env_kwargs`` with the options it
    needs (``required``) added.

    The one policy of every evaluator (:func:`scole_gym.evaluation.evaluate`, ``evaluate.py``,
    ``agents.report.compare``, ``train.py``'s final table) for a conflict: an option that
    ``env_kwargs`` (named ``source`` in the message) sets to another value than the controller
    needs raises ``ValueError`` naming the controller, the key and both values; nothing is
    replaced silently.
    """
    merged = dict(env_kwargs or {})
    for key, val in dict(required or {}).items():
        if key in merged and not _same_option(merged[key], val):
            raise ValueError(
                f"controller {label!r} needs the env option {key}={val!r}, but {source} sets {key}={merged[key]!r}; "
                f"drop {key!r} from {source} (each controller gets the options it needs) or evaluate {label!r} on its own"
            )
        merged[key] = val
    return merged


def _same_option(a, b):
    """Equal values, or equal once written as JSON (a maneuver tuple and the list it reads back as)."""
    if a == b:
        return True
    try:
        return json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)
    except TypeError:
        return False

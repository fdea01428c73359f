"""Tables, number formatting and the paired comparison shared by ``evaluate.py``, ``agents.report``,
``train.py`` and ``sweep.py``, so that every report writes numbers, Markdown and CSV the same way.
(The env options a controller is evaluated on: :mod:`scole_gym.controller_options`.)

    from scole_gym.reporting import format_number, markdown_table, write_csv

    markdown_table(["controller", "settling time (s)"], [["lqr", format_number(13.4, "{:.2f}")]])
"""

from __future__ import annotations

import csv
import math
import numbers

__all__ = ["PAIRED_RULE", "format_number", "markdown_table", "paired_settling", "paired_verdict", "write_csv"]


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


#: the rule of :func:`paired_settling`'s verdict, as the reports state it
PAIRED_RULE = (
    "paired difference d_i = agent - base of the settling time on the same seed; mean and standard error "
    "SE = std(d, ddof=1)/sqrt(n) over the n episodes both settle; it wins if mean + 2 SE < 0 and it settles every "
    "episode the base settles, it does not win if mean - 2 SE > 0 (and the base settles every episode it settles) "
    "or if it leaves an episode unsettled that the base settles, else the two are not distinguishable"
)


def paired_settling(agent_episodes, base_episodes):
    """The paired comparison of the settling times of two controllers flown on the same episodes
    (``EvaluationResult.episodes`` of each, same seeds in the same order).

    Per episode ``d_i = agent_i - base_i`` (seconds).  An episode that one or both leave
    unsettled (settling time inf or NaN) has no difference: it is counted, not averaged --
    ``agent_only_unsettled`` (the agent does not settle, the base does), ``base_only_unsettled``,
    ``both_unsettled``.  Over the ``n`` episodes both settle: ``mean`` of d (equal to the
    difference of the two mean settling times over those episodes), ``se`` =
    ``std(d, ddof=1) / sqrt(n)`` (NaN for n < 2), ``agent_mean`` / ``base_mean`` and ``percent``
    (``-100 mean / base_mean``: how much faster the agent is).  ``verdict`` (:data:`PAIRED_RULE`):
    ``"it wins"``, ``"it does not win"`` or ``"not distinguishable"``.
    """
    import numpy as np

    if len(agent_episodes) != len(base_episodes):
        raise ValueError(f"paired episodes differ in number: {len(agent_episodes)} and {len(base_episodes)}")
    for a, b in zip(agent_episodes, base_episodes):
        if a.get("seed") != b.get("seed"):
            raise ValueError(f"paired episodes have different seeds: {a.get('seed')} and {b.get('seed')}")
    ta = np.array([float(ep["settling_time_s"]) for ep in agent_episodes])
    tb = np.array([float(ep["settling_time_s"]) for ep in base_episodes])
    fa, fb = np.isfinite(ta), np.isfinite(tb)
    both = fa & fb
    d = ta[both] - tb[both]
    n = int(both.sum())
    mean = float(np.mean(d)) if n else math.nan
    se = float(np.std(d, ddof=1) / math.sqrt(n)) if n >= 2 else math.nan
    base_mean = float(np.mean(tb[both])) if n else math.nan
    agent_only, base_only = int(np.sum(~fa & fb)), int(np.sum(fa & ~fb))
    if agent_only == 0 and mean + 2 * se < 0:  # NaN compares False: too few episodes is no win
        verdict = "it wins"
    elif agent_only > 0 or (base_only == 0 and mean - 2 * se > 0):
        verdict = "it does not win"
    else:
        verdict = "not distinguishable"
    return {
        "episodes": len(agent_episodes), "n": n, "seeds": [ep.get("seed") for ep in agent_episodes],
        "differences": d.tolist(), "mean": mean, "se": se, "agent_mean": float(np.mean(ta[both])) if n else math.nan,
        "base_mean": base_mean, "percent": -100.0 * mean / base_mean if n and base_mean > 0 else math.nan,
        "agent_only_unsettled": agent_only, "base_only_unsettled": base_only, "both_unsettled": int(np.sum(~fa & ~fb)),
        "verdict": verdict,
    }


def paired_verdict(agent, base, cmp):
    """The one line of :func:`paired_settling`'s result ``cmp`` for controllers named ``agent``
    and ``base``: how much faster (or slower) it settles, the paired difference and its standard
    error, the unsettled episodes, the verdict."""
    seeds = cmp["seeds"]
    span = f"seed {seeds[0]}" if len(seeds) == 1 else f"seeds {seeds[0]}..{seeds[-1]}"
    if cmp["n"]:
        faster = "faster" if cmp["mean"] < 0 else "slower" if cmp["mean"] > 0 else "no faster"
        pct = format_number(abs(cmp["percent"]), "{:.1f}")
        how = (f"{agent} settles {format_number(abs(cmp['mean']), '{:.3f}')} s ({pct} %) {faster} than {base}"
               if cmp["mean"] != 0 else f"{agent} settles as fast as {base}")
    else:
        how = f"{agent} and {base} settle no episode in common"
    both = "" if cmp["n"] == cmp["episodes"] else f", over the {cmp['n']} both settle"
    unsettled = [f"{k} {w}" for k, w in ((cmp["agent_only_unsettled"], f"unsettled by {agent} only"),
                                         (cmp["base_only_unsettled"], f"unsettled by {base} only"),
                                         (cmp["both_unsettled"], "unsettled by both")) if k]
    return (f"{how} on the same {cmp['episodes']} episode(s) ({span}{both}): paired difference "
            f"({agent} - {base}) {format_number(cmp['mean'], '{:+.3f}')} s, standard error "
            f"{format_number(cmp['se'], '{:.3f}')} s" + (f" ({', '.join(unsettled)})" if unsettled else "")
            + f": {cmp['verdict']} (rule: mean + 2 SE < 0 to win).")

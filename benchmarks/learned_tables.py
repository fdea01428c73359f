"""The settling-time tables of docs/results.md from the evaluations' per-episode CSVs.

Each folder pair (``<name>`` or ``perturbation`` / ``nonlinear``) under ``docs/results/learned/``
holds a ``results.csv`` of ``python evaluate.py``; one table row per controller gives, for each
dynamics, the settled episodes, the mean settling time with its standard error (over the settled
ones when some do not settle), the largest final pointing error and, with ``--base``, the paired
difference of the settling time against the base (same seeds, both settled)::

    python benchmarks/learned_tables.py perturbation nonlinear
    python benchmarks/learned_tables.py residual_perturbation residual_nonlinear --base time-optimal
"""

from __future__ import annotations

import argparse
import csv
import math
import os

import numpy as np

LEARNED = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "docs", "results", "learned")


def _episodes(folder):
    """{controller: {seed: (settling_time_s, final_pointing_error_deg)}} of one evaluation folder."""
    out = {}
    with open(os.path.join(LEARNED, folder, "results.csv"), newline="") as f:
        for r in csv.DictReader(f):
            out.setdefault(r["controller"], {})[int(r["seed"])] = (float(r["settling_time_s"]), float(r["final_pointing_error_deg"]))
    return out


def _cell(eps, base=None):
    t = np.array([v[0] for v in eps.values()])
    fin = max(v[1] for v in eps.values())
    ok = np.isfinite(t)
    se = lambda x: float(x.std(ddof=1) / math.sqrt(len(x))) if len(x) > 1 else 0.0  # noqa: E731
    if ok.all():
        mean = f"{t.mean():.2f} +- {se(t):.2f}"
    elif ok.any():
        mean = f"inf ({t[ok].mean():.2f} over the settled)"
    else:
        mean = "inf"
    cell = f"{int(ok.sum())}/{len(t)}, {mean}, {fin:.3g}"
    if base is not None and base is not eps:
        seeds = [s for s in eps if s in base and math.isfinite(eps[s][0]) and math.isfinite(base[s][0])]
        if seeds:
            d = np.array([eps[s][0] - base[s][0] for s in seeds])
            ref = np.mean([base[s][0] for s in seeds])
            cell += f", {d.mean():+.3f} +- {se(d):.3f} s ({100 * d.mean() / ref:+.1f} %)"
    return cell


def table(folders, base=None):
    """The Markdown table of the evaluation ``folders`` (one column per folder)."""
    data = [_episodes(f) for f in folders]
    names = list(data[0])
    tail = ", vs base (paired)" if base else ""
    head = "| controller | " + " | ".join(f"{f}: settled, mean settling (s) +- s.e., final error max (deg){tail}" for f in folders) + " |"
    lines = [head, "|---|" + "---|" * len(folders)]
    for name in names:
        cells = [_cell(d[name], d.get(base)) if name in d else "" for d in data]
        label = name.rsplit("/", 1)[-1]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python benchmarks/learned_tables.py", description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+", help="evaluation folders under docs/results/learned/")
    ap.add_argument("--base", default=None, help="controller name for the paired difference (e.g. time-optimal)")
    args = ap.parse_args(argv)
    print(table(args.folders, args.base))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

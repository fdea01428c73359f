"""Learning curves of recorded training runs, on one figure.

    python benchmarks/learning_curves.py runs/learned/*/ --out docs/results/learned/learning_curves.png

Reads each run directory's ``eval_log.csv`` (the periodic evaluations of ``train.py``: return and
settling time against environment steps) and ``config.json`` (algorithm, residual base), and
draws one line per run, coloured by algorithm and kind (residual over a base / pure).  The
baselines of the first run's ``evaluation.csv`` that ``train.py`` scored on the same evaluation
episodes (tracking-lqr, time-optimal; on its first dynamics, the training one) are drawn as
horizontal lines.  Prints a one-line summary per run (steps, wall time of the training sessions, last and best evaluation).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys


def _read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _float(v):
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def load_run(path):
    """{"name", "label", "steps", "return", "settling", "wall_s"} of one run directory."""
    eval_csv = os.path.join(path, "eval_log.csv")
    if not os.path.exists(eval_csv):
        raise FileNotFoundError(f"{path} has no eval_log.csv (not a train.py run directory?)")
    with open(os.path.join(path, "config.json")) as f:
        cfg = json.load(f)
    rows = _read_csv(eval_csv)
    base = (cfg.get("residual") or {}).get("base")
    label = f"{cfg['algo'].upper()} " + (f"residual over {base}" if base else "pure")
    train_log = os.path.join(path, "train_log.csv")
    wall = sum(_float(r.get("wall_s")) for r in _read_csv(train_log)) if os.path.exists(train_log) else math.nan
    return {
        "name": os.path.basename(os.path.normpath(path)),
        "label": label,
        "steps": [int(_float(r["timesteps"])) for r in rows],
        "return": [_float(r["return"]) for r in rows],
        "settling": [_float(r["settling_time_s_median"]) for r in rows],
        "wall_s": wall,
        "title": f"{cfg['env_id'].split('/')[-1]} {(cfg.get('env_kwargs') or {}).get('maneuver', 'roll20')} "
                 f"({(cfg.get('env_kwargs') or {}).get('dynamics', 'perturbation')})",
    }


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python benchmarks/learning_curves.py", description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="train.py run directories")
    ap.add_argument("--out", default="learning_curves.png", help="figure file (default learning_curves.png)")
    args = ap.parse_args(argv)
    try:
        runs = [load_run(p) for p in args.runs]
    except (OSError, KeyError, ValueError) as exc:
        ap.error(str(exc))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = sorted({r["label"] for r in runs})
    colours = {lab: f"C{i}" for i, lab in enumerate(labels)}
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for r in runs:
        kw = {"color": colours[r["label"]], "marker": "o", "ms": 3, "lw": 1.2, "alpha": 0.85}
        axes[0].plot(r["steps"], r["return"], **kw)
        axes[1].plot(r["steps"], [s if math.isfinite(s) else float("nan") for s in r["settling"]], **kw)
    for lab in labels:
        axes[0].plot([], [], color=colours[lab], label=lab)
    ref_path = os.path.join(args.runs[0], "evaluation.csv")
    if os.path.exists(ref_path):
        table = _read_csv(ref_path)
        trained = table[0].get("dynamics") if table else None  # the first block: the training dynamics
        for row in table:
            if row.get("dynamics") == trained and row["controller"] in ("tracking-lqr", "time-optimal") and row.get("return"):
                ls = "--" if row["controller"] == "tracking-lqr" else ":"
                axes[0].axhline(_float(row["return"]), color="k", ls=ls, lw=1, label=row["controller"])
                axes[1].axhline(_float(row["settling_time_s_median"]), color="k", ls=ls, lw=1, label=row["controller"])
    axes[0].set_ylabel("evaluation return (mean of the episodes)")
    finite = [abs(v) for r in runs for v in r["return"] if math.isfinite(v) and v != 0]
    if finite and max(finite) / min(finite) > 10:  # returns over more than a decade: symlog
        axes[0].set_yscale("symlog", linthresh=0.1)
    axes[1].set_ylabel("settling time, median (s); gaps: never settles")
    for ax in axes:
        ax.set_xlabel("environment steps")
        ax.grid(True, alpha=0.3)
    for ax in axes:
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.suptitle(f"{runs[0]['title']}: periodic evaluations during training")
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    fig.savefig(args.out, dpi=120)
    plt.close(fig)
    for r in runs:
        best = max(range(len(r["return"])), key=lambda i: r["return"][i])
        print(f"{r['name']:24s} {r['label']:34s} steps {r['steps'][-1]:>8d}  wall {r['wall_s']:7.0f} s  "
              f"last return {r['return'][-1]:8.4f} settling {r['settling'][-1]:6.2f} s  "
              f"best return {r['return'][best]:8.4f} at {r['steps'][best]} steps")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

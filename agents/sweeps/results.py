"""A sweep's results: one row per trial (from Ray Tune's ``Result`` and the trial's own record),
the ranking, ``results.csv`` / ``results.md`` and ``best/`` (the best trial's run directory)."""

from __future__ import annotations

import json
import math
import os
import shutil
import sys

from scole_gym.reporting import format_number, markdown_table, write_csv

from agents.persistence import write_text
from agents.rundir import RunDirectory

from .description import SWEEP_METRICS

__all__ = ["STATE_FILE", "TRIAL_FILE", "attempts_wall_s", "columns", "copy_best", "error_message", "finished_attempt", "rank_rows", "read_json", "remove_best", "trial_error",
           "trial_row", "write_json", "write_tables"]

#: a trial's record of its attempts, in its run directory
TRIAL_FILE = "sweep_trial.json"
#: the sweep's own record in its ``--out``: the description and where Ray keeps the experiment
STATE_FILE = "sweep.json"
#: the tables of the sweep's ``--out``
RESULTS_CSV, RESULTS_MD = "results.csv", "results.md"
#: the best trial's run directory, copied into the sweep's ``--out``, and the sweep's record there
BEST_DIR, BEST_RECORD = "best", "best.json"


def write_json(path, doc):
    """Write ``doc`` as JSON to ``path``, atomically."""
    write_text(path, json.dumps(doc, indent=2, default=str) + "\n")


def read_json(path):
    """The JSON document at ``path``, or None where there is none (or it is unreadable)."""
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def error_message(err):
    """``Type: message`` of the exception a trial raised (Ray wraps it)."""
    if err is None:
        return ""
    seen = 0
    while getattr(err, "cause", None) is not None and seen < 5:
        err = err.cause
        seen += 1
    text = str(err).strip()
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if len(lines) > 1 and "Traceback" in text:  # a formatted traceback: its last line is the error
        return lines[-1].strip()
    return f"{type(err).__name__}: {lines[0] if lines else text}"


def trial_error(trial):
    """The error of a failed Ray trial, from the files Ray has just written for it."""
    try:
        import ray.cloudpickle as pickle

        path = trial.pickled_error_file
        if path and os.path.exists(path):
            with open(path, "rb") as f:
                return error_message(pickle.load(f))
        path = trial.error_file
        if path and os.path.exists(path):
            with open(path) as f:
                lines = [ln.strip() for ln in f if ln.strip()]
            return lines[-1] if lines else ""
    except Exception as exc:  # noqa: BLE001 (a progress line is not worth failing the sweep)
        return f"see Ray's error.txt of the trial ({exc!r})"
    return "see Ray's error.txt of the trial"


def fmt(v):
    """A table cell: a number as the reports print it, None as empty."""
    return format_number(v, missing="")


def rank_rows(rows, metric, mode):
    """The rows with ``status == "ok"`` and a value of ``metric``, best first: by ``metric`` in
    ``mode`` (``inf`` after every finite value for ``min``; NaN last), ties to the higher
    ``return``, then to the earlier row."""
    def key(item):
        i, row = item
        v = float(row[metric])
        ret = row.get("return")
        ret = float(ret) if ret not in (None, "") and not math.isnan(float(ret)) else -math.inf
        return (math.isnan(v), v if mode == "min" else -v, -ret, i)

    ok = [(i, r) for i, r in enumerate(rows) if r.get("status") == "ok" and r.get(metric) not in (None, "")]
    return [r for _, r in sorted(ok, key=key)]


def attempts_wall_s(attempts):
    """The wall time (s) of a trial's recorded attempts, summed (an attempt without one: 0)."""
    return sum(float(a.get("wall_s") or 0.0) for a in attempts)


def finished_attempt(record):
    """The metrics, timesteps and wall time (of all attempts) of a trial whose last attempt in
    its ``sweep_trial.json`` record finished ("ok", with its metrics), else None."""
    attempts = record.get("attempts") or []
    last = attempts[-1] if attempts else {}
    if last.get("status") != "ok" or not isinstance(last.get("metrics"), dict) or "timesteps" not in last:
        return None
    return {**last["metrics"], "timesteps": last["timesteps"], "wall_s": attempts_wall_s(attempts)}


def trial_row(result, spec, runs_dir):
    """The row of one trial: its seed and settings, status, metrics (a finished trial's), wall
    time, attempts and run directory, from Ray's ``Result`` and the trial's ``sweep_trial.json``.

    A trial reports once, when it has finished, so its metrics are those of Ray's result where
    they hold the sweep's metric.  Where they do not, and the trial's own record says that its
    last attempt finished, the row takes that attempt's metrics: Ray's experiment state can be
    saved between a trial's report and its end, and a sweep restored from it (``--resume``)
    then gives the trial's result without them."""
    cfg = result.config or {}
    m = dict(result.metrics or {})
    path = str(result.path or "")
    base = os.path.basename(path.rstrip("/"))
    trial_id = m.get("trial_id") or base.removeprefix("trial_")
    row = {"trial": trial_id, "seed": cfg.get("seed")}
    params = cfg.get("params") or {}
    for key in spec["search"]:
        row[key] = params.get(key)
    run_dir = m.get("run_dir") or (os.path.join(runs_dir, trial_id) if runs_dir else None)
    record = (read_json(os.path.join(run_dir, TRIAL_FILE)) if run_dir else None) or {}
    last = (record.get("attempts") or [{}])[-1]
    if result.error is not None:
        row.update({"status": "error", "error": error_message(result.error), "wall_s": last.get("wall_s")})
    elif (done := m if spec["metric"] in m else finished_attempt(record)) is not None:
        row.update({"status": "ok", "error": ""})
        row.update({k: done.get(k) for k in (*SWEEP_METRICS, "timesteps", "wall_s")})
    else:
        row.update({"status": "unfinished", "error": ""})
    row["attempts"] = len(record.get("attempts") or []) or None
    row["run_dir"] = run_dir or ""
    return row


def columns(spec):
    """The columns of the results table."""
    return (["trial", "status", "rank", "seed"] + list(spec["search"]) + list(SWEEP_METRICS)
            + ["timesteps", "wall_s", "attempts", "error"])


def write_tables(rows, spec, out, title):
    """``results.csv`` and ``results.md`` (titled ``title``) of the rows; returns the markdown."""
    cols = columns(spec)
    write_csv(os.path.join(out, RESULTS_CSV), cols, [["" if r.get(c) is None else r.get(c) for c in cols] for r in rows])
    cells = []
    for r in rows:
        row = []
        for c in cols:
            v = r.get(c)
            if c == "error" and v:
                v = str(v).replace("|", "/")[:160]
            row.append(fmt(v) if c not in ("trial", "status", "error") else str(v or ""))
        cells.append(row)
    table = markdown_table(cols, cells, title) + "\n"
    with open(os.path.join(out, RESULTS_MD), "w") as f:
        f.write(table)
    return table


def remove_best(out):
    """Remove the sweep's ``best/`` (no trial succeeded)."""
    shutil.rmtree(os.path.join(out, BEST_DIR), ignore_errors=True)


def copy_best(best, result, spec, out):
    """Copy the best trial's run directory (or, from remote storage, its Ray checkpoint) to
    ``out/best`` and write ``best.json`` there (the trial, its metric, settings and the
    ``train.py`` command that repeats it); returns the directory, or None when it is not here."""
    dest = os.path.join(out, BEST_DIR)
    remove_best(out)
    src = best.get("run_dir")
    if src and os.path.isdir(src):
        shutil.copytree(src, dest)
    elif result is not None and result.checkpoint is not None:
        result.checkpoint.to_directory(dest)
    else:
        print(f"sweep.py: warning: the best trial's run directory {src} is not on this machine; with a cluster of "
              "several machines --storage must be shared by all of them (README, 'Scaling out with Ray')", file=sys.stderr)
        return None
    settings = {k: best.get(k) for k in spec["search"]}
    hp_file = RunDirectory(dest).hyperparams_path  # the run's own, in the layout --hyperparams reads
    cmd = (f"python train.py --algo {spec['algo']} --env {spec['env_id']} --hyperparams {hp_file} --seed {best['seed']} "
           f"--timesteps {spec['timesteps']} --out runs/{best['trial']}")
    write_json(os.path.join(dest, BEST_RECORD), {
        "trial": best["trial"], "metric": spec["metric"], "mode": spec["mode"], "value": best[spec["metric"]],
        "seed": best["seed"], "settings": settings, "metrics": {k: best.get(k) for k in SWEEP_METRICS},
        "timesteps": best.get("timesteps"), "run_dir": src, "hyperparams": os.path.basename(hp_file), "train_command": cmd,
    })
    return dest

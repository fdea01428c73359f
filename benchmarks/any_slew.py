"""One learned policy for every slew, beside TrackingLQR and TimeOptimal planned for each maneuver.

    python benchmarks/any_slew.py RUN [RUN ...] [--grid docs/results/maneuver_grid/results.csv]
        [--maneuvers 100] [--first 50] [--dynamics perturbation,nonlinear] [--out docs/results/any_slew]

Each RUN is a saved agent (``agents.load``) trained on an orbit maneuver distribution (any axis,
5-30 deg).  It is flown, with no re-planning, on the maneuvers of the grid that
``benchmarks/maneuver_grid.py`` measured for the classical controllers (library seed 9001, which
no test uses: a fixed maneuver inside the distribution, ``env_kwargs={"maneuver": (axis,
angle)}``, one deterministic episode from the nominal initial state, seed 0, fixed-length
records), on both dynamics: the first ``--first`` maneuvers of the grid's library of
``--maneuvers`` (its draws are independent, so its first 50 are a sample of 50).  The classical
rows are read from that grid's ``results.csv`` (TimeOptimal with reference "none", TrackingLQR
with the bang-bang reference, each built for the maneuver).  The learned flights come first and
are appended to ``flights.csv`` in ``--out`` as they come (a rerun skips those there, so the
flights can run while the grid is still being measured); then each is joined with its grid row, and a maneuver missing from the grid is an
error naming the command that measures it.  Writes ``results.csv`` (one row per run, maneuver
and dynamics, with the classical columns) and ``results.md`` (settled fraction, mean settling
time, the paired difference to TrackingLQR, the ratio to TimeOptimal) to ``--out``.  A benchmark
script, not a test.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np

GRID_COMMAND = ("python benchmarks/maneuver_grid.py --configs orbit --maneuvers {n} --seed 9001 --n-modes 10 "
                "--out docs/results/maneuver_grid")


FLIGHT_FIELDS = ["run", "dynamics", "axis", "angle_deg", "learned_s", "learned_final_error_deg", "learned_diverged", "fly_s"]


def _axis_text(axis):
    return " ".join(f"{a:.4f}" for a in axis)


def read_grid(path):
    """The grid's orbit rows by (dynamics, axis text, angle to 1e-9 deg)."""
    if not os.path.exists(path):
        raise SystemExit(f"--grid {path} does not exist; measure it with: {GRID_COMMAND.format(n=100)}")
    out = {}
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            if r["config"] == "orbit":
                out[(r["dynamics"], r["axis"], f"{float(r['angle_deg']):.9f}")] = r
    return out


def fly(agent, maneuver, dynamics):
    """One episode of ``agent`` on the fixed maneuver ``(axis, angle_deg)``: its metrics."""
    from scole_gym.evaluation import evaluate

    kw = {"maneuver": maneuver, "dynamics": dynamics, "n_modes": 10}
    return evaluate(agent, "orbit", env_kwargs=kw, progress=False).episodes[0]


def summarize(rows, run, dynamics):
    sel = [r for r in rows if r["run"] == run and r["dynamics"] == dynamics]
    ts = np.array([r["learned_s"] for r in sel])
    tl = np.array([r["tracking_lqr_s"] for r in sel])
    to = np.array([r["time_optimal_s"] for r in sel])
    ok = np.isfinite(ts)
    both = ok & np.isfinite(tl) & np.isfinite(to)
    diff = ts[both] - tl[both]
    se = diff.std(ddof=1) / math.sqrt(diff.size) if diff.size > 1 else math.nan
    ratio = ts[both] / to[both]
    if not both.any():  # (a run that settles none: no paired columns)
        return (f"| {run} | {dynamics} | {len(sel)} | {ok.mean():.0%} | {np.mean(ts[ok]) if ok.any() else math.inf:.2f} | "
                "- | - | - | - | - |")
    return (f"| {run} | {dynamics} | {len(sel)} | {ok.mean():.0%} | {np.mean(ts[ok]) if ok.any() else math.inf:.2f} | "
            f"{np.mean(tl[both]):.2f} | {np.mean(to[both]):.2f} | {diff.mean():+.2f} +- {se:.2f} | "
            f"{np.mean(diff < 0):.0%} | {ratio.mean():.3f} / {np.quantile(ratio, 0.95):.3f} / {ratio.max():.3f} |")


def _flight_key(run, dynamics, maneuver):
    return (run, dynamics, _axis_text(maneuver[0]), f"{float(maneuver[1]):.9f}")


def fly_all(runs, sample, dynamics, flights_path, progress=True):
    """Fly every run on every maneuver of ``sample`` and dynamics, appending each flight to
    ``flights_path`` as it comes and skipping those already there; returns all flights by
    (run, dynamics, axis text, angle text)."""
    import agents

    flights = {}
    if os.path.exists(flights_path):
        with open(flights_path, newline="") as f:
            for r in csv.DictReader(f):
                flights[(r["run"], r["dynamics"], r["axis"], f"{float(r['angle_deg']):.9f}")] = r
    try:
        from tqdm.auto import tqdm
    except ImportError:
        tqdm = None
    with open(flights_path, "a", newline="") as f:
        w = csv.DictWriter(f, FLIGHT_FIELDS)
        if not flights:
            w.writeheader()
        for run in runs:
            todo = [(m, d) for m in sample for d in dynamics if _flight_key(run, d, m) not in flights]
            if not todo:
                continue
            agent = agents.load(run)
            it = todo if (tqdm is None or not progress) else tqdm(todo, desc=os.path.basename(os.path.normpath(run)))
            for m, d in it:
                t0 = time.perf_counter()
                ep = fly(agent, m, d)
                r = {"run": run, "dynamics": d, "axis": _axis_text(m[0]), "angle_deg": m[1],
                     "learned_s": float(ep["settling_time_s"]), "learned_final_error_deg": float(ep["final_pointing_error_deg"]),
                     "learned_diverged": bool(ep["diverged"]), "fly_s": time.perf_counter() - t0}
                w.writerow(r)
                f.flush()
                flights[_flight_key(run, d, m)] = r
    return flights


def join(runs, sample, dynamics, flights, grid, args, flights_path):
    """One row per run, maneuver and dynamics: the learned flight beside the grid's classical
    controllers; a maneuver missing from the grid is an error naming the command that measures it."""
    rows = []
    for run in runs:
        for m in sample:
            for d in dynamics:
                key = _flight_key(run, d, m)[1:]
                if key not in grid:
                    raise SystemExit(f"--grid {args.grid} has no row for {d} {key[1]} {m[1]:.3f} deg; measure it with: "
                                     + GRID_COMMAND.format(n=args.maneuvers) + f" (the flights are kept in {flights_path})")
                fl, g = flights[(run, *key)], grid[key]
                rows.append({
                    "run": run, "dynamics": d, "axis": key[1], "angle_deg": float(m[1]),
                    "learned_s": float(fl["learned_s"]), "learned_final_error_deg": float(fl["learned_final_error_deg"]),
                    "learned_diverged": str(fl["learned_diverged"]) == "True", "tracking_lqr_s": float(g["tracking_lqr_s"]),
                    "time_optimal_s": float(g["time_optimal_s"]), "flexible_bound_s": float(g["flexible_bound_s"]),
                })
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="saved agents (run directories or model .zip files)")
    ap.add_argument("--grid", default="docs/results/maneuver_grid/results.csv")
    ap.add_argument("--maneuvers", type=int, default=100, help="the grid library's size (its first N are its whole draw)")
    ap.add_argument("--first", type=int, default=50, help="fly the first N maneuvers of that library (default 50)")
    ap.add_argument("--dynamics", default="perturbation,nonlinear")
    ap.add_argument("--out", default="docs/results/any_slew")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    if args.maneuvers < 1:
        ap.error(f"--maneuvers must be >= 1, got {args.maneuvers}")
    if not 1 <= args.first <= args.maneuvers:
        ap.error(f"--first must be in [1, --maneuvers={args.maneuvers}], got {args.first}")
    dynamics = args.dynamics.split(",")
    for d in dynamics:
        if d not in ("perturbation", "nonlinear"):
            ap.error(f"--dynamics {d!r} is not allowed; allowed: perturbation, nonlinear")
    import torch

    torch.set_num_threads(1)
    import scole_gym  # noqa: F401
    from scole_gym.envs.maneuvers import maneuver_set

    lib = maneuver_set({"axis": "random", "angle_deg": [5.0, 30.0], "n": args.maneuvers, "seed": 9001})
    sample = lib.maneuvers[: args.first]
    os.makedirs(args.out, exist_ok=True)
    flights_path = os.path.join(args.out, "flights.csv")
    flights = fly_all(args.runs, sample, dynamics, flights_path, progress=not args.no_progress)
    rows = join(args.runs, sample, dynamics, flights, read_grid(args.grid), args, flights_path)
    with open(os.path.join(args.out, "results.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    cmd = ("python benchmarks/any_slew.py " + " ".join(args.runs)
           + f" --grid {args.grid} --maneuvers {args.maneuvers} --first {args.first} --dynamics {args.dynamics} --out {args.out}")
    head = ("| run | dynamics | maneuvers | settled | mean settling s | TrackingLQR mean s | TimeOptimal mean s | "
            "paired learned - TrackingLQR s (+- se) | faster than TrackingLQR | learned / TimeOptimal (mean / q95 / max) |\n"
            "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    lines = [summarize(rows, run, d) for run in args.runs for d in dynamics]
    text = (f"One policy for every slew on {args.first} orbit maneuvers of the distribution (any axis, 5-30 deg, "
            f"the first {args.first} of the library of {args.maneuvers} of seed 9001), beside TrackingLQR and TimeOptimal "
            f"built for each maneuver (`{cmd}`; the means of TrackingLQR, TimeOptimal and the paired columns are over "
            "the maneuvers all three settle):\n\n"
            + head + "\n" + "\n".join(lines) + "\n")
    with open(os.path.join(args.out, "results.md"), "w") as f:
        f.write(text)
    print(text)
    return rows


if __name__ == "__main__":
    main()

"""TimeOptimal and TrackingLQR on random maneuvers of the distributions: the ratio to the flexible bound.

    python benchmarks/maneuver_grid.py [--configs orbit,lab] [--dynamics perturbation,nonlinear]
        [--maneuvers 100] [--seed 9001] [--n-modes 10] [--workers 2] [--out docs/results/maneuver_grid]

For each configuration the maneuvers are drawn from the distribution the issue names (orbit: any
axis, 5-30 deg; laboratory: any axis, 5-20 deg) with a library seed that no test uses (9001), the
first ``--maneuvers`` of it; for each maneuver and dynamics: the flexible and rigid bounds
(``scole_gym.bounds.lower_bounds``, the perturbation model), TimeOptimal's settling time on a
fixed-length record (``scole_gym.evaluation.evaluate``, reference "none") and its planning time,
and TrackingLQR's (reference "bang-bang"). Maneuvers run in parallel worker processes. Writes
``results.csv`` (one row per maneuver and dynamics) and ``results.md`` (the ratio's quantiles,
the fraction within 1.15 (perturbation) / 1.3 (nonlinear) of the bound, the worst cases,
TrackingLQR's settled fraction) to ``--out``.  A benchmark script, not a test.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import time

import numpy as np

ANGLES = {"orbit": [5.0, 30.0], "lab": [5.0, 20.0]}
WITHIN = {"perturbation": 1.15, "nonlinear": 1.3}


def one(args):
    config, maneuver, dynamics, n_modes = args
    import gymnasium as gym

    import scole_gym  # noqa: F401
    from baselines import TimeOptimal, TrackingLQR
    from scole_gym import bounds
    from scole_gym.evaluation import evaluate

    env_id = {"orbit": "scole_gym/OrbitSlew-v0", "lab": "scole_gym/LabSlew-v0"}[config]
    kw = {"maneuver": maneuver, "dynamics": dynamics, "n_modes": n_modes, "reference": "none"}
    b = bounds.lower_bounds(gym.make(env_id, **kw))
    t0 = time.perf_counter()
    to = evaluate(TimeOptimal.from_env, config, env_kwargs=kw, progress=False).episodes[0]
    plan_s = time.perf_counter() - t0
    tl = evaluate(TrackingLQR.from_env, config, env_kwargs={**kw, "reference": "bang-bang"}, progress=False).episodes[0]
    axis, angle = maneuver
    return {
        "config": config, "dynamics": dynamics, "n_modes": n_modes, "axis": _axis_text(axis), "angle_deg": angle,
        "flexible_bound_s": b["flexible_min_time_s"], "rigid_bound_s": b["rigid_min_time_s"],
        "time_optimal_s": to["settling_time_s"], "time_optimal_diverged": to["diverged"], "plan_and_fly_s": plan_s,
        "tracking_lqr_s": tl["settling_time_s"], "ratio": to["settling_time_s"] / b["flexible_min_time_s"],
    }


FIELDS = ["config", "dynamics", "n_modes", "axis", "angle_deg", "flexible_bound_s", "rigid_bound_s", "time_optimal_s",
          "time_optimal_diverged", "plan_and_fly_s", "tracking_lqr_s", "ratio"]
_FLOATS = {"angle_deg", "flexible_bound_s", "rigid_bound_s", "time_optimal_s", "plan_and_fly_s", "tracking_lqr_s", "ratio"}


def _axis_text(axis):
    return " ".join(f"{a:.4f}" for a in axis)


def _key(row):
    return (row["config"], row["dynamics"], int(row["n_modes"]), row["axis"], f"{float(row['angle_deg']):.9f}")


def _key_of_job(job):
    config, (axis, angle), dynamics, n_modes = job
    return (config, dynamics, int(n_modes), _axis_text(axis), f"{float(angle):.9f}")


def _read_rows(path):
    """The rows of an earlier (possibly interrupted) run of the same --out, with numbers as numbers."""
    if not os.path.exists(path):
        return []
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for k in _FLOATS:
            r[k] = float(r[k])
        r["time_optimal_diverged"] = r["time_optimal_diverged"] == "True"
    return rows


def summarize(rows, config, dynamics):
    sel = [r for r in rows if r["config"] == config and r["dynamics"] == dynamics]
    if not sel:
        return None
    ratio = np.array([r["ratio"] for r in sel], dtype=float)
    fin = np.isfinite(ratio)
    q = np.quantile(np.where(fin, ratio, np.inf), [0.0, 0.5, 0.9, 0.95, 1.0])
    within = float(np.mean(ratio <= WITHIN[dynamics]))
    tl = np.array([r["tracking_lqr_s"] for r in sel], dtype=float)
    plan = np.array([r["plan_and_fly_s"] for r in sel])
    worst = sorted(sel, key=lambda r: -r["ratio"] if math.isfinite(r["ratio"]) else -math.inf)[:3]
    lines = [
        f"| {config} | {dynamics} | {len(sel)} | " + " | ".join(f"{v:.3f}" for v in q)
        + f" | {within:.0%} (<= {WITHIN[dynamics]}) | {np.mean(np.isfinite(tl)):.0%} | {np.median(plan):.1f} / {plan.max():.1f} |",
    ]
    worst_txt = "; ".join(f"({r['axis']}) {r['angle_deg']:.1f} deg: {r['time_optimal_s']:.2f} s / {r['flexible_bound_s']:.2f} s"
                          for r in worst)
    return lines, f"* {config}, {dynamics}, worst: {worst_txt}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", default="orbit,lab")
    ap.add_argument("--dynamics", default="perturbation,nonlinear")
    ap.add_argument("--maneuvers", type=int, default=100)
    ap.add_argument("--seed", type=int, default=9001)
    ap.add_argument("--n-modes", type=int, default=10)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", default="docs/results/maneuver_grid")
    args = ap.parse_args(argv)
    from scole_gym.envs.maneuvers import maneuver_set

    jobs = []
    for config in args.configs.split(","):
        lib = maneuver_set({"axis": "random", "angle_deg": ANGLES[config], "n": args.maneuvers, "seed": args.seed})
        for dyn in args.dynamics.split(","):
            jobs += [(config, m, dyn, args.n_modes) for m in lib.maneuvers]
    # rows are appended to results.csv as they come, and a rerun with the same --out skips the
    # (config, dynamics, axis, angle) already there: an interrupted run loses nothing
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "results.csv")
    rows = _read_rows(path)
    done = {_key(r) for r in rows}
    todo = [j for j in jobs if _key_of_job(j) not in done]
    try:
        from tqdm.auto import tqdm
    except ImportError:  # no bar
        tqdm = None
    import multiprocessing as mp

    if todo:
        with mp.get_context("spawn").Pool(args.workers) as pool, open(path, "a", newline="") as f:
            w = csv.DictWriter(f, FIELDS)
            if not rows:
                w.writeheader()
            it = pool.imap_unordered(one, todo)
            for r in (tqdm(it, total=len(todo), desc="maneuvers") if tqdm else it):
                w.writerow(r)
                f.flush()
                rows.append(r)
    wanted = {_key_of_job(j) for j in jobs}
    rows = [r for r in rows if _key(r) in wanted]
    with open(path, "w", newline="") as f:  # sorted, once complete
        w = csv.DictWriter(f, FIELDS)
        w.writeheader()
        w.writerows(sorted(rows, key=lambda r: (r["config"], r["dynamics"], r["axis"], r["angle_deg"])))
    head = ("| config | dynamics | maneuvers | ratio min | median | q90 | q95 | max | TimeOptimal within | "
            "TrackingLQR settled | plan + flight s (median / max) |\n|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    table, worst = [], []
    for config in args.configs.split(","):
        for dyn in args.dynamics.split(","):
            out = summarize(rows, config, dyn)
            if out:
                table += out[0]
                worst.append(out[1])
    cmd = (f"python benchmarks/maneuver_grid.py --configs {args.configs} --dynamics {args.dynamics} --maneuvers {args.maneuvers} "
           f"--seed {args.seed} --n-modes {args.n_modes} --workers {args.workers} --out {args.out}")
    text = (f"TimeOptimal's settling time over the flexible bound on random maneuvers (`{cmd}`; orbit 5-30 deg, "
            f"laboratory 5-20 deg, any axis, library seed {args.seed}):\n\n{head}\n" + "\n".join(table) + "\n\n" + "\n".join(worst) + "\n")
    with open(os.path.join(args.out, "results.md"), "w") as f:
        f.write(text)
    print(text)


if __name__ == "__main__":
    main()

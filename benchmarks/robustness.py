"""Every controller on a structure known only roughly: the robustness table.

    python benchmarks/robustness.py [--controllers bang-bang,lqr,tracking-lqr,time-optimal,lqg,input-shaped,RUN,...]
        [--configs orbit,lab] [--levels 0.05,0.1,0.2] [--dynamics perturbation,nonlinear]
        [--maneuver roll20] [--episodes 20] [--seed 940000] [--workers 2] [--out docs/results/robustness]

Each controller -- a baseline by name, built by ``from_env`` from the nominal model, or a saved
agent (a run directory, ``agents.load``; its own configuration) -- flies ``--episodes`` episodes
(seeds ``--seed`` on, fixed-length records, the initial state randomized as the shipped agents'
evaluations are: ``randomize["initial"] = 1``) at each structural uncertainty level L of
``--levels``: ``randomize={"stiffness": L, "mass": L, "damping": 0.5, "n_variants": 8}`` (8
structures whose stiffnesses and masses are the nominal's times 1 + L uniform(-1, 1), each factor
drawn on its own, the damping ratio +-50 %; each episode flies one of them or the nominal), and
L = 0 the nominal structure alone.  The controller knows only the nominal model.

``--maneuver`` is ``roll20`` or ``distribution`` (the env's own maneuver distribution: any axis,
5-30 deg; a baseline is then built for each episode's maneuver).

Each cell (controller, configuration, level, dynamics) is appended to ``cells.csv`` in
``--out`` as it finishes, and a rerun skips the cells already there (an interrupted run loses at
most the cells in flight); the levels of a controller, configuration and dynamics run in one
process (a baseline is built once per maneuver for all of them: TimeOptimal plans each maneuver
once), in ``--workers`` processes with a progress bar.  Writes
``results.csv`` (one row per cell: settled fraction, mean settling time of the settled episodes,
worst final error, diverged fraction) and ``results.md`` (the table, per configuration and
dynamics, with the command); ``--no-run`` writes them from the cells measured so far.  A benchmark script, not a test.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np

IDS = {"orbit": "scole_gym/OrbitSlew-v0", "lab": "scole_gym/LabSlew-v0"}
DISTRIBUTION = {"axis": "random", "angle_deg": [5.0, 30.0]}
FIELDS = ["controller", "config", "maneuver", "level", "dynamics", "episodes", "settled_fraction", "mean_settling_s",
          "worst_final_error_deg", "diverged_fraction", "settling_times_s", "wall_s"]


def randomize(level):
    """The env's ``randomize`` at uncertainty ``level`` (the initial state randomized at every level)."""
    if level == 0:
        return {"initial": 1.0}
    return {"initial": 1.0, "stiffness": level, "mass": level, "damping": 0.5, "n_variants": 8}


def run_config(controller):
    """``"orbit"``/``"lab"`` of a saved agent's run directory (its ``config.json``), None for a baseline name."""
    path = os.path.join(controller, "config.json")
    if not os.path.isfile(path):
        return None
    with open(path) as f:
        env_id = json.load(f)["env_id"]
    return "lab" if "LabSlew" in env_id else "orbit"


class _PlannedOnce:
    """A baseline by name (``NamedBaseline``) built once per maneuver for every level of a cell:
    the controller knows only the nominal model, which no level changes, so TimeOptimal's plan
    of a maneuver serves them all (its ``reset`` starts each episode afresh)."""

    def __init__(self, name):
        from baselines import NamedBaseline

        self.named = NamedBaseline(name)
        self.env_options = self.named.env_options
        self.built = {}

    def __call__(self, env):
        man = env.unwrapped.task.problem.maneuver
        key = (tuple(np.round(np.asarray(man.axis, float), 12)), round(float(man.angle), 12))
        if key not in self.built:
            self.built[key] = self.named(env)
        return self.built[key]


def cell(args):
    """The cells of one controller, configuration, maneuver and dynamics at each of its levels:
    their rows of ``FIELDS``."""
    controller, config, maneuver, levels, dynamics, episodes, seed = args
    import torch

    torch.set_num_threads(1)
    from baselines import BASELINES
    from scole_gym.evaluation import evaluate

    ctrl = _PlannedOnce(controller) if controller in BASELINES else _load(controller)
    rows = []
    for level in levels:
        t0 = time.perf_counter()
        kw = {"maneuver": DISTRIBUTION if maneuver == "distribution" else maneuver, "dynamics": dynamics,
              "randomize": randomize(level)}
        res = evaluate(ctrl, IDS[config], episodes=episodes, seed=seed, env_kwargs=kw, progress=False)
        rows.append({"controller": controller, "config": config, "maneuver": maneuver, "level": level, "dynamics": dynamics,
                     "episodes": episodes, **summary(res.episodes), "wall_s": time.perf_counter() - t0})
    return rows


def summary(episodes):
    """A cell's figures of its evaluated episodes: the settled fraction, the mean settling time of
    the settled ones (inf where none), the worst final error, the diverged fraction and every
    settling time (a string)."""
    st = np.array([ep["settling_time_s"] for ep in episodes], dtype=float)
    ok = np.isfinite(st)
    return {
        "settled_fraction": float(ok.mean()), "mean_settling_s": float(st[ok].mean()) if ok.any() else math.inf,
        "worst_final_error_deg": float(max(ep["final_pointing_error_deg"] for ep in episodes)),
        "diverged_fraction": float(np.mean([ep["diverged"] for ep in episodes])),
        "settling_times_s": " ".join(f"{t:.2f}" for t in st),
    }


def run_cells(path, fields, key, done, pending, cell, workers=1, progress=True, desc="cells", n_rows=len):
    """Run the jobs ``pending`` (each ``cell(job)`` returns its rows of ``fields``), appending each
    job's rows to the CSV ``path`` as it finishes (its header first where ``done``, the rows read
    from it, is empty) and to ``done`` under ``key(row)``; in ``workers`` spawned processes (the
    jobs already sorted as they should start), with a progress bar of ``n_rows(job)`` rows a job."""
    try:
        from tqdm.auto import tqdm
    except ImportError:
        tqdm = None
    bar = None if (tqdm is None or not progress) else tqdm(total=sum(n_rows(t) for t in pending), desc=desc, unit="cell")
    with open(path, "a", newline="") as f:
        w = csv.DictWriter(f, fields)
        if not done:
            w.writeheader()

        def keep(rows):
            for row in rows:
                w.writerow(row)
                done[key(row)] = row
            f.flush()
            if bar is not None:
                bar.update(len(rows))

        if workers > 1 and len(pending) > 1:
            import concurrent.futures as cf
            import multiprocessing as mp

            with cf.ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as pool:
                for fut in cf.as_completed([pool.submit(cell, t) for t in pending]):
                    keep(fut.result())
        else:
            for t in pending:
                keep(cell(t))
    if bar is not None:
        bar.close()


def write_results(out, fields, rows, text):
    """``results.csv`` (the rows of ``fields``) and ``results.md`` (``text``) in ``out``."""
    with open(os.path.join(out, "results.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fields)
        w.writeheader()
        w.writerows(rows)
    with open(os.path.join(out, "results.md"), "w") as f:
        f.write(text)


def _load(path):
    import agents

    return agents.load(path)


def _key(row):
    return (row["controller"], row["config"], row["maneuver"], f"{float(row['level']):g}", row["dynamics"])


def read_cells(path):
    if not os.path.exists(path):
        return {}
    with open(path, newline="") as f:
        return {_key(r): r for r in csv.DictReader(f)}


def table(rows, cmd):
    """The Markdown table of the cells, one block per configuration and maneuver."""
    out = [f"Made by `{cmd}`.", "",
           "Each entry: settled fraction / mean settling time of the settled episodes (s) / worst final error (deg); "
           "'div' counts the diverged episodes. Level 0 is the nominal structure; level L: stiffness and mass "
           "x (1 + L U(-1, 1)), damping +-50 %, 8 variants and the nominal.", ""]
    for config in sorted({r["config"] for r in rows}):
        for maneuver in sorted({r["maneuver"] for r in rows if r["config"] == config}):
            sel = [r for r in rows if r["config"] == config and r["maneuver"] == maneuver]
            levels = sorted({float(r["level"]) for r in sel})
            dyns = [d for d in ("perturbation", "nonlinear") if any(r["dynamics"] == d for r in sel)]
            cols = [(d, lv) for d in dyns for lv in levels]
            out.append(f"### {config}, {maneuver}")
            out.append("")
            out.append("| controller | " + " | ".join(f"{d}, " + (f"+-{lv:.0%}" if lv else "nominal") for d, lv in cols) + " |")
            out.append("|---|" + "---:|" * len(cols))
            ctrls = list(dict.fromkeys(r["controller"] for r in sel))
            for c in ctrls:
                cells = []
                for d, lv in cols:
                    r = next((r for r in sel if r["controller"] == c and r["dynamics"] == d and float(r["level"]) == lv), None)
                    if r is None:
                        cells.append("")
                        continue
                    fr, ms, fe = float(r["settled_fraction"]), float(r["mean_settling_s"]), float(r["worst_final_error_deg"])
                    n = int(r["episodes"])
                    div = round(float(r["diverged_fraction"]) * n)
                    text = f"{round(fr * n)}/{n} / {ms:.2f} / {fe:.3g}" if math.isfinite(ms) else f"0/{n} / - / {fe:.3g}"
                    cells.append(text + (f" ({div} div)" if div else ""))
                out.append(f"| {os.path.basename(os.path.normpath(c))} | " + " | ".join(cells) + " |")
            out.append("")
    return "\n".join(out) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controllers", default="bang-bang,lqr,tracking-lqr,time-optimal,lqg,input-shaped")
    ap.add_argument("--configs", default="orbit,lab", help="the configurations the baselines fly (an agent flies its own)")
    ap.add_argument("--levels", default="0.05,0.1,0.2")
    ap.add_argument("--dynamics", default="perturbation,nonlinear")
    ap.add_argument("--maneuver", default="roll20", choices=["roll20", "distribution"])
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=940000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="docs/results/robustness")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--no-run", action="store_true",
                    help="run no cell: write the tables from the cells already in --out (a missing one is left blank)")
    args = ap.parse_args(argv)
    from scole_gym.validation import check_choice, check_int, parse_number

    check_int("--episodes", args.episodes, 1)
    check_int("--workers", args.workers, 1)
    levels = [parse_number("--levels", v) for v in args.levels.split(",")]
    for lv in levels:
        if not 0.0 <= lv < 1.0:
            ap.error(f"--levels {lv!r} is not allowed; allowed: numbers in [0, 1)")
    dynamics = args.dynamics.split(",")
    for d in dynamics:
        check_choice("--dynamics", d, ("perturbation", "nonlinear"))
    configs = args.configs.split(",")
    for c in configs:
        check_choice("--configs", c, tuple(IDS))
    from baselines import BASELINES

    todo = []  # (controller, config, maneuver, level, dynamics): one row each
    for c in args.controllers.split(","):
        own = run_config(c)
        if own is None and c not in BASELINES:
            ap.error(f"--controllers {c!r} is neither a baseline ({', '.join(BASELINES)}) nor a run directory with a config.json")
        for config in ([own] if own else configs):
            for d in dynamics:
                for lv in levels:
                    todo.append((c, config, args.maneuver, lv, d))
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "cells.csv")
    done = read_cells(path)
    # the rows to make, one job per controller, configuration and dynamics (its levels share its plans)
    jobs = {}
    for c, config, man, lv, d in todo:
        if (c, config, man, f"{lv:g}", d) not in done:
            jobs.setdefault((c, config, man, d), []).append(lv)
    pending = [] if args.no_run else [(c, config, man, lvs, d, args.episodes, args.seed) for (c, config, man, d), lvs in jobs.items()]
    if args.workers > 1:  # the slow cells (nonlinear, TimeOptimal's plans) first, so that the pool ends together
        pending.sort(key=lambda t: (t[4] != "nonlinear", t[0] != "time-optimal"))
    run_cells(path, FIELDS, _key, done, pending, cell, args.workers, not args.no_progress, "robustness cells",
              lambda t: len(t[3]))
    rows = [done[k] for k in ((c, config, man, f"{lv:g}", d) for c, config, man, lv, d in todo) if k in done]
    missing = len(todo) - len(rows)
    cmd = (f"python benchmarks/robustness.py --controllers {args.controllers} --configs {args.configs} --levels {args.levels} "
           f"--dynamics {args.dynamics} --maneuver {args.maneuver} --episodes {args.episodes} --seed {args.seed} --out {args.out}")
    text = table(rows, cmd)
    if missing:
        text += f"\n{missing} of the {len(todo)} cells are not measured yet (blank above): the same command runs them.\n"
    write_results(args.out, FIELDS, rows, text)
    print(text)
    return rows


if __name__ == "__main__":
    main()

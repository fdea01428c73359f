"""Every controller per challenge tier: the table of issue 30.

    python benchmarks/challenge_tiers.py [--controllers bang-bang,lqr,tracking-lqr,time-optimal,lqg,input-shaped,RUN,...]
        [--configs orbit,lab] [--tiers ideal,easy,medium,hard] [--dynamics perturbation,nonlinear]
        [--maneuver roll20] [--episodes 20] [--seed 950000] [--workers 2] [--out docs/results/challenge_tiers]

Each controller -- a baseline by name, built by ``from_env`` (it knows the nominal model and no
challenge), or a saved agent (a run directory, ``agents.load``; its own configuration) -- flies
``--episodes`` episodes (seeds ``--seed`` on, fixed-length records, the initial state randomized
as the shipped agents' evaluations are: ``randomize={"initial": 1}``) with the env option
``challenge`` set to each tier of ``--tiers`` (:data:`scole_gym.envs.challenge.TIERS`), and
``ideal``: the problem without a challenge but with the structural-load cost
(``challenge={"loads": True}``), the reference of each row.  LQG observes the sensors (its
``env_options``) and meets a tier's sensing challenges; the others observe the state, so a
tier's sensing entries do not apply to them (the env drops them: the state observation is an
ideal estimator's).

``--maneuver`` is ``roll20`` or ``distribution`` (any axis, 5-30 deg; a baseline is then built
for each episode's maneuver, once for all the tiers: the tiers do not change the model it is
designed on, so TimeOptimal plans each maneuver once).

Each cell (controller, configuration, maneuver, tier, dynamics) is appended to ``cells.csv`` in
``--out`` as it finishes, and a rerun skips the cells already there (an interrupted run loses at
most the cells in flight); the tiers of a controller, configuration and dynamics run in one
process, in ``--workers`` processes with a progress bar.  Writes ``results.csv`` (one row per
cell: settled fraction, mean settling time of the settled episodes, mean and worst final error,
mean total cost, diverged fraction) and ``results.md`` (the table per configuration, maneuver
and dynamics, with the command); ``--no-run`` writes them from the cells measured so far.  A
benchmark script, not a test.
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

from robustness import (DISTRIBUTION, IDS, _load, _PlannedOnce, run_cells, run_config, summary,  # noqa: E402
                        write_results)  # (the same controllers, maneuvers, cells and files)

FIELDS = ["controller", "config", "maneuver", "tier", "dynamics", "episodes", "settled_fraction", "mean_settling_s",
          "mean_final_error_deg", "worst_final_error_deg", "mean_total_cost", "diverged_fraction", "settling_times_s",
          "wall_s"]
#: the column without a challenge, but with the cost
IDEAL = {"loads": True}


def challenge(tier):
    """The env's ``challenge`` of a tier name (``"ideal"``: the cost alone)."""
    return dict(IDEAL) if tier == "ideal" else tier


def cell(args):
    """The cells of one controller, configuration, maneuver and dynamics at each of its tiers:
    their rows of ``FIELDS``."""
    controller, config, maneuver, tiers, dynamics, episodes, seed = args
    import torch

    torch.set_num_threads(1)
    from baselines import BASELINES
    from scole_gym.evaluation import evaluate

    ctrl = _PlannedOnce(controller) if controller in BASELINES else _load(controller)
    rows = []
    for tier in tiers:
        t0 = time.perf_counter()
        kw = {"maneuver": DISTRIBUTION if maneuver == "distribution" else maneuver, "dynamics": dynamics,
              "randomize": {"initial": 1.0}, "challenge": challenge(tier)}
        res = evaluate(ctrl, IDS[config], episodes=episodes, seed=seed, env_kwargs=kw, progress=False)
        rows.append({
            "controller": controller, "config": config, "maneuver": maneuver, "tier": tier, "dynamics": dynamics,
            "episodes": episodes, **summary(res.episodes),
            "mean_final_error_deg": float(np.mean([ep["final_pointing_error_deg"] for ep in res.episodes])),
            "mean_total_cost": float(np.mean([ep["total_cost"] for ep in res.episodes])), "wall_s": time.perf_counter() - t0,
        })
    return rows


def _key(row):
    return (row["controller"], row["config"], row["maneuver"], row["tier"], row["dynamics"])


def read_cells(path):
    if not os.path.exists(path):
        return {}
    with open(path, newline="") as f:
        return {_key(r): r for r in csv.DictReader(f)}


def _entry(r):
    n = int(r["episodes"])
    fr, ms = float(r["settled_fraction"]), float(r["mean_settling_s"])
    fe, cost = float(r["mean_final_error_deg"]), float(r["mean_total_cost"])
    div = round(float(r["diverged_fraction"]) * n)
    text = f"{round(fr * n)}/{n} / " + (f"{ms:.2f}" if math.isfinite(ms) else "-") + f" / {fe:.3g} / {cost:.0f}"
    return text + (f" ({div} div)" if div else "")


def table(rows, cmd):
    """The Markdown table of the cells, one block per configuration, maneuver and dynamics."""
    out = [f"Made by `{cmd}`.", "",
           "Each entry: settled episodes / mean settling time of the settled ones (s) / mean final pointing error (deg) / "
           "mean total cost (the steps with a structural load over its limit, summed over the limits); 'div' counts the "
           "diverged episodes. `ideal`: no challenge, the cost alone. LQG observes the sensors and meets the tiers' "
           "sensing challenges; the others observe the state (the tiers' sensing entries do not apply to them).", ""]
    for config in sorted({r["config"] for r in rows}):
        for maneuver in sorted({r["maneuver"] for r in rows if r["config"] == config}):
            for dyn in ("perturbation", "nonlinear"):
                sel = [r for r in rows if r["config"] == config and r["maneuver"] == maneuver and r["dynamics"] == dyn]
                if not sel:
                    continue
                tiers = list(dict.fromkeys(r["tier"] for r in sel))
                out += [f"### {config}, {maneuver}, {dyn} dynamics", "",
                        "| controller | " + " | ".join(tiers) + " |", "|---|" + "---:|" * len(tiers)]
                for c in dict.fromkeys(r["controller"] for r in sel):
                    cells = []
                    for t in tiers:
                        r = next((r for r in sel if r["controller"] == c and r["tier"] == t), None)
                        cells.append("" if r is None else _entry(r))
                    out.append(f"| {os.path.basename(os.path.normpath(c))} | " + " | ".join(cells) + " |")
                out.append("")
    return "\n".join(out) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controllers", default="bang-bang,lqr,tracking-lqr,time-optimal,lqg,input-shaped")
    ap.add_argument("--configs", default="orbit,lab", help="the configurations the baselines fly (an agent flies its own)")
    ap.add_argument("--tiers", default="ideal,easy,medium,hard")
    ap.add_argument("--dynamics", default="perturbation,nonlinear")
    ap.add_argument("--maneuver", default="roll20", choices=["roll20", "distribution"])
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=950000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="docs/results/challenge_tiers")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--no-run", action="store_true",
                    help="run no cell: write the tables from the cells already in --out (a missing one is left blank)")
    args = ap.parse_args(argv)
    from scole_gym.envs.challenge import TIERS
    from scole_gym.validation import check_choice, check_int

    check_int("--episodes", args.episodes, 1)
    check_int("--workers", args.workers, 1)
    tiers = args.tiers.split(",")
    for t in tiers:
        check_choice("--tiers", t, ("ideal", *TIERS))
    dynamics = args.dynamics.split(",")
    for d in dynamics:
        check_choice("--dynamics", d, ("perturbation", "nonlinear"))
    configs = args.configs.split(",")
    for c in configs:
        check_choice("--configs", c, tuple(IDS))
    from baselines import BASELINES

    todo = []  # (controller, config, maneuver, tier, dynamics): one row each
    for c in args.controllers.split(","):
        own = run_config(c)
        if own is None and c not in BASELINES:
            ap.error(f"--controllers {c!r} is neither a baseline ({', '.join(BASELINES)}) nor a run directory with a config.json")
        for config in ([own] if own else configs):
            for d in dynamics:
                for t in tiers:
                    todo.append((c, config, args.maneuver, t, d))
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "cells.csv")
    done = read_cells(path)
    jobs = {}  # one job per controller, configuration and dynamics: its tiers share its plans
    for c, config, man, t, d in todo:
        if (c, config, man, t, d) not in done:
            jobs.setdefault((c, config, man, d), []).append(t)
    pending = [] if args.no_run else [(c, config, man, ts, d, args.episodes, args.seed) for (c, config, man, d), ts in jobs.items()]
    if args.workers > 1:  # the slow cells (nonlinear, TimeOptimal's plans) first, so that the pool ends together
        pending.sort(key=lambda t: (t[4] != "nonlinear", t[0] != "time-optimal"))
    run_cells(path, FIELDS, _key, done, pending, cell, args.workers, not args.no_progress, "tier cells", lambda t: len(t[3]))
    rows = [done[k] for k in todo if k in done]
    missing = len(todo) - len(rows)
    cmd = (f"python benchmarks/challenge_tiers.py --controllers {args.controllers} --configs {args.configs} "
           f"--tiers {args.tiers} --dynamics {args.dynamics} --maneuver {args.maneuver} --episodes {args.episodes} "
           f"--seed {args.seed} --out {args.out}")
    text = table(rows, cmd)
    if missing:
        text += f"\n{missing} of the {len(todo)} cells are not measured yet (blank above): the same command runs them.\n"
    write_results(args.out, FIELDS, rows, text)
    print(text)
    return rows


if __name__ == "__main__":
    main()

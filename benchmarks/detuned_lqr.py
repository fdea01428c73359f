"""LQR at other input weights on a challenge tier: is the tier's rule a fact of the plant, or of
the baselines' default tuning?

    python benchmarks/detuned_lqr.py [--configs orbit,lab] [--dynamics perturbation,nonlinear]
        [--r 1,1000,100000,300000,1000000] [--challenge hard] [--episodes 20] [--seed 5000]
        [--out docs/results/challenge_tiers/detuned_lqr]

Each cell (configuration, dynamics, input weight r) flies LQR built by ``LQR.from_env(env, r=r)``
(the nominal model, on the env's bang-bang reference; r in actuator limits, the default 1) on
``--episodes`` episodes of ``roll20`` with ``randomize={"initial": 1.0}`` and the tier
(``challenge``), seeds ``--seed`` on: with the default seed 5000 the held-out episodes the shipped
runs' evaluations fly, so each row stands beside them.  Writes ``episodes.csv`` (one row per
episode), ``results.csv`` (one per cell: settled fraction, mean settling time of the settled
episodes, mean and worst final error, diverged episodes) and ``results.md`` (the table and the
command).  A benchmark script, not a test.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

EPISODE_COLUMNS = ("config", "dynamics", "r", "seed", "settled", "settling_time_s", "final_pointing_error_deg", "diverged")
CELL_COLUMNS = ("config", "dynamics", "r", "episodes", "settled", "mean_settling_s", "final_error_mean_deg", "final_error_max_deg",
                "diverged")


def _floats(text, name):
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise SystemExit(f"detuned_lqr.py: error: {name}={text!r} is not allowed; allowed: comma-separated numbers")
    if not values or any(not (math.isfinite(v) and v > 0) for v in values):
        raise SystemExit(f"detuned_lqr.py: error: {name}={text!r} is not allowed; allowed: positive finite numbers")
    return values


def _names(text, allowed, name):
    values = [v.strip() for v in text.split(",") if v.strip()]
    bad = [v for v in values if v not in allowed]
    if not values or bad:
        raise SystemExit(f"detuned_lqr.py: error: {name}={text!r} is not allowed; allowed: {list(allowed)}")
    return values


def fly_cell(config, dynamics, r, challenge, episodes, seed):
    """The episodes (a list of dicts, :data:`EPISODE_COLUMNS`) of LQR with input weight ``r``."""
    from baselines.lqr import LQR
    from scole_gym.evaluation import evaluate

    kw = {"maneuver": "roll20", "randomize": {"initial": 1.0}, "challenge": challenge, "dynamics": dynamics}
    res = evaluate(lambda env: LQR.from_env(env, r=r), config, episodes=episodes, seed=seed, env_kwargs=kw, progress=False)
    return [{"config": config, "dynamics": dynamics, "r": r, "seed": seed + i, "settled": bool(e["settled"]),
             "settling_time_s": e["settling_time_s"], "final_pointing_error_deg": e["final_pointing_error_deg"],
             "diverged": bool(e["diverged"])} for i, e in enumerate(res.episodes)]


def summarize(rows):
    """One cell's summary (a dict, :data:`CELL_COLUMNS`) of its episodes."""
    settled = [r["settling_time_s"] for r in rows if r["settled"]]
    errors = [r["final_pointing_error_deg"] for r in rows]
    first = rows[0]
    return {"config": first["config"], "dynamics": first["dynamics"], "r": first["r"], "episodes": len(rows),
            "settled": len(settled), "mean_settling_s": sum(settled) / len(settled) if settled else math.inf,
            "final_error_mean_deg": sum(errors) / len(errors), "final_error_max_deg": max(errors),
            "diverged": sum(r["diverged"] for r in rows)}


def _write_csv(path, columns, rows):
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns)
        w.writeheader()
        w.writerows(rows)


def _markdown(cells, command, challenge):
    lines = [f"Made by `{command}`.", "",
             f"LQR (the nominal model's design, on the bang-bang reference) at input weight r on the `{challenge}` tier, "
             "roll20, 20 held-out episodes (the seeds of the shipped runs' evaluations), the tier's randomized structure and "
             "drift. r = 1 is the baseline's default.", "",
             "| configuration | dynamics | r | settled | mean settling of the settled (s) | final error mean / max (deg) | diverged |",
             "|---|---|---:|---:|---:|---|---:|"]
    for c in cells:
        t = "-" if math.isinf(c["mean_settling_s"]) else f"{c['mean_settling_s']:.2f}"
        lines.append(f"| {c['config']} | {c['dynamics']} | {c['r']:g} | {c['settled']}/{c['episodes']} | {t} | "
                     f"{c['final_error_mean_deg']:.3g} / {c['final_error_max_deg']:.3g} | {c['diverged']} |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--configs", default="orbit,lab")
    ap.add_argument("--dynamics", default="perturbation,nonlinear")
    ap.add_argument("--r", default="1,1000,100000,300000,1000000")
    ap.add_argument("--challenge", default="hard")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=5000)
    ap.add_argument("--out", default=os.path.join("docs", "results", "challenge_tiers", "detuned_lqr"))
    args = ap.parse_args(argv)
    configs = _names(args.configs, ("orbit", "lab"), "--configs")
    dynamics = _names(args.dynamics, ("perturbation", "nonlinear"), "--dynamics")
    weights = _floats(args.r, "--r")
    if args.episodes < 1:
        raise SystemExit(f"detuned_lqr.py: error: --episodes={args.episodes} is not allowed; allowed: an integer >= 1")
    from scole_gym.envs.challenge_spec import TIERS

    if args.challenge not in TIERS:
        raise SystemExit(f"detuned_lqr.py: error: --challenge={args.challenge!r} is not allowed; allowed: {list(TIERS)}")
    try:
        from tqdm import tqdm
    except ImportError:  # (a progress bar where tqdm is installed)
        def tqdm(it, **_):
            return it
    os.makedirs(args.out, exist_ok=True)
    todo = [(c, d, r) for c in configs for d in dynamics for r in weights]
    episodes, cells = [], []
    for c, d, r in tqdm(todo, desc="detuned LQR cells", unit="cell"):
        t0 = time.perf_counter()
        rows = fly_cell(c, d, r, args.challenge, args.episodes, args.seed)
        episodes += rows
        cells.append(summarize(rows))
        print(f"[detuned_lqr] {c} {d} r={r:g}: {cells[-1]['settled']}/{args.episodes} settled "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)
    _write_csv(os.path.join(args.out, "episodes.csv"), EPISODE_COLUMNS, episodes)
    _write_csv(os.path.join(args.out, "results.csv"), CELL_COLUMNS, cells)
    command = "python benchmarks/detuned_lqr.py " + " ".join(argv if argv is not None else sys.argv[1:])
    with open(os.path.join(args.out, "results.md"), "w") as f:
        f.write(_markdown(cells, command.strip(), args.challenge))
    return cells


if __name__ == "__main__":
    main()

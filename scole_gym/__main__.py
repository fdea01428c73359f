"""``python -m scole_gym``: fly the open-loop bang-bang slew on both dynamics and plot it.

    python -m scole_gym [--env orbit|lab] [--maneuver roll20|pitch90|hold] [--n-modes 10] [--out runs/demo]

Prints the pointing error, settling and elastic energy of the rigid-body bang-bang slew (zero
feedback on top of the zero-order command) on the perturbation and the nonlinear dynamics, and
writes ``bang_bang.png`` (pointing error on a log scale with the 0.02 degree line, elastic energy,
commands against their limits) and ``bang_bang.csv`` to ``--out``.
"""

from __future__ import annotations

import argparse
import csv
import os

import numpy as np

from .envs import LabSlewEnv, OrbitSlewEnv
from .envs.task import TOLERANCE_DEG
from .evaluation import settling_time


def fly(env_cls, dynamics, maneuver, n_modes, progress=True):
    env = env_cls(maneuver=maneuver, dynamics=dynamics, n_modes=n_modes, terminate_on_settle=False)
    obs, info = env.reset(seed=0)
    rec = {"time_s": [0.0], "pointing_error_deg": [info["pointing_error_deg"]], "elastic_energy_j": [0.0], "command": [info["command"]]}
    steps = env.task.max_steps
    bar = None
    if progress:
        try:
            from tqdm import tqdm

            bar = tqdm(total=steps, desc=f"{dynamics:>12s}", leave=False)
        except ImportError:
            bar = None
    a = np.zeros(env.action_space.shape, np.float32)
    for _ in range(steps):
        obs, r, te, tr, info = env.step(a)
        for key in ("time_s", "pointing_error_deg", "elastic_energy_j", "command"):
            rec[key].append(info[key])
        if bar is not None:
            bar.update()
        if te or tr:
            break
    if bar is not None:
        bar.close()
    rec = {k: np.asarray(v) for k, v in rec.items()}
    rec["u_max"] = env.model.u_max
    rec["slew_s"] = env.task.maneuver.duration
    return rec


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m scole_gym", description=__doc__.splitlines()[0])
    ap.add_argument("--env", choices=["orbit", "lab"], default="orbit")
    ap.add_argument("--maneuver", default="roll20", choices=["roll20", "pitch90", "hold"])
    ap.add_argument("--n-modes", type=int, default=10)
    ap.add_argument("--out", default=os.path.join("runs", "demo"))
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    env_cls = OrbitSlewEnv if args.env == "orbit" else LabSlewEnv
    recs = {d: fly(env_cls, d, args.maneuver, args.n_modes, not args.no_progress) for d in ("perturbation", "nonlinear")}
    slew = recs["perturbation"]["slew_s"]
    print(f"open-loop bang-bang {args.maneuver}, {args.env}, {args.n_modes} modes; rigid-body slew time {slew:.3f} s")
    print("| dynamics | settling time (s) | residual pointing error after the slew, max (deg) | final error (deg) | peak elastic energy (J) | final elastic energy (J) |")
    print("|---|---|---|---|---|---|")
    for d, r in recs.items():
        after = r["time_s"] > slew
        print(
            f"| {d} | {settling_time(r['time_s'], r['pointing_error_deg']):.2f} | "
            f"{r['pointing_error_deg'][after].max():.4f} | {r['pointing_error_deg'][-1]:.4f} | "
            f"{r['elastic_energy_j'].max():.4g} | {r['elastic_energy_j'][-1]:.4g} |"
        )
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "bang_bang.csv"), "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["dynamics", "time_s", "pointing_error_deg", "elastic_energy_j", "Mx", "My", "Mz", "Fx", "Fy"])
        for d, r in recs.items():
            for i in range(len(r["time_s"])):
                w.writerow([d, r["time_s"][i], r["pointing_error_deg"][i], r["elastic_energy_j"][i], *r["command"][i]])
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed (pip install -e '.[plot]'): no plot written")
        return 0
    fig, ax = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
    for d, r in recs.items():
        ax[0].semilogy(r["time_s"], np.maximum(r["pointing_error_deg"], 1e-6), label=d)
        ax[1].semilogy(r["time_s"], np.maximum(r["elastic_energy_j"], 1e-9), label=d)
    ax[0].axhline(TOLERANCE_DEG, color="k", ls="--", lw=1, label="0.02 deg")
    ax[0].set_ylabel("pointing error (deg)")
    ax[1].set_ylabel("elastic energy (J)")
    r = recs["perturbation"]
    names = ["Mx", "My", "Mz", "Fx", "Fy"]
    for i in range(5):
        ax[2].plot(r["time_s"], r["command"][:, i] / r["u_max"][i], label=names[i])
    ax[2].axhline(1, color="k", lw=0.5)
    ax[2].axhline(-1, color="k", lw=0.5)
    ax[2].set_ylabel("command / limit")
    ax[2].set_xlabel("time (s)")
    for a_ in ax:
        a_.legend(loc="upper right", fontsize=8)
        a_.axvline(slew, color="gray", lw=0.5)
    fig.suptitle(f"SCOLE {args.env}: open-loop bang-bang {args.maneuver}")
    fig.tight_layout()
    path = os.path.join(args.out, "bang_bang.png")
    fig.savefig(path, dpi=100)
    print(f"wrote {path} and bang_bang.csv")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

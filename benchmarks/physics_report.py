"""Physics-core report: frequencies and their convergence, the open-loop roll20 response on both
models, and the cost of one perturbation step and one nonlinear step.

    python benchmarks/physics_report.py [--config orbit|lab] [--n-modes 10]

A benchmark script, not a test.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

import scole_gym
from scole_gym.physics.model import _full_mass_model, free_free_modes
from scole_gym.physics.parameters import LabParameters, OrbitParameters
from scole_gym.physics.rotation import dcm


def convergence_table(config):
    cls = OrbitParameters if config == "orbit" else LabParameters
    print(f"\nfree-free frequencies (Hz), {config}, by number of mast elements")
    print("| elements | " + " | ".join(f"mode {i + 1}" for i in range(6)) + " |")
    print("|---" * 7 + "|")
    for ne in (2, 4, 8, 16, 32, 64):
        w, _ = free_free_modes(_full_mass_model(cls(n_elements=ne)), 6)
        print(f"| {ne} | " + " | ".join(f"{f:.6f}" for f in w / (2 * math.pi)) + " |")


def open_loop(config, n_modes, dt, t_end_factor=3.0, n_substeps=2):
    m = scole_gym.make_model(config, n_modes=n_modes)
    dyn, man = m.dynamics, m.maneuver("roll20")
    u0 = m.reference_command(man)
    tgt = m.target_los(man)
    t_end = t_end_factor * man.duration
    t0 = time.perf_counter()
    pm = m.perturbation(man, dt, t_end)
    build = time.perf_counter() - t0
    integ = dyn.integrator(dt, n_substeps, man.breakpoints)
    x, xp = dyn.rest_state(), np.zeros(pm.n_x)
    n_p = dyn.n_p
    rec = []
    for k in range(pm.n_steps):
        x = integ.step(k * dt, x, u0)
        xp = pm.step(k, xp, np.zeros(5))
        C, zeta, w = pm.configuration((k + 1) * dt, xp)
        rec.append((
            m.pointing_error_deg(dcm(x[:4]), x[4 : 4 + n_p], tgt), m.pointing_error_deg(C, zeta, tgt),
            m.elastic_energy(x[4 : 4 + n_p], x[7 + n_p :]), m.elastic_energy(zeta, w[3:]),
        ))
    pe_nl, pe_p, e_nl, e_p = np.array(rec).T
    t = dt * np.arange(1, pm.n_steps + 1)
    after = t > man.duration
    print(f"\nopen-loop bang-bang roll20, {config}, {n_modes} modes, dt={dt}s, record {t_end:.1f}s "
          f"(slew {man.duration:.3f}s, perturbation model built in {build:.2f}s)")
    print("| quantity | nonlinear | perturbation | difference |")
    print("|---|---|---|---|")
    for name, a, b in (
        ("peak elastic energy (J)", e_nl.max(), e_p.max()),
        ("residual pointing error after the slew, max (deg)", pe_nl[after].max(), pe_p[after].max()),
        ("final pointing error (deg)", pe_nl[-1], pe_p[-1]),
        ("final elastic energy (J)", e_nl[-1], e_p[-1]),
    ):
        print(f"| {name} | {a:.6g} | {b:.6g} | {a - b:+.3g} ({(a - b) / a:+.2%}) |")
    print(f"| max abs pointing-error difference over the record (deg) | | | {np.abs(pe_nl - pe_p).max():.3g} |")


def step_costs(config, n_modes, dt, repeats=2000):
    m = scole_gym.make_model(config, n_modes=n_modes)
    dyn, man = m.dynamics, m.maneuver("roll20")
    pm = m.perturbation(man, dt, man.duration + 1)
    x = np.zeros(pm.n_x)
    du = np.zeros(5)
    t0 = time.perf_counter()
    for k in range(repeats):
        x = pm.step(k % pm.n_steps, x, du)
    pert_us = (time.perf_counter() - t0) / repeats * 1e6
    u0 = m.reference_command(man)
    out = {}
    for ns in (1, 2):
        integ = dyn.integrator(dt, ns, man.breakpoints)
        xn = dyn.rest_state()
        n = max(50, repeats // 10)
        t0 = time.perf_counter()
        for k in range(n):
            xn = integ.step(k * dt, xn, u0)
        out[ns] = (time.perf_counter() - t0) / n * 1e6
    t0 = time.perf_counter()
    for _ in range(repeats // 4):
        dyn.rhs(0.0, xn, du)
    rhs_us = (time.perf_counter() - t0) / (repeats // 4) * 1e6
    print(f"\nstep cost, {config}, {n_modes} modes, dt={dt}s: perturbation step {pert_us:.2f} us; "
          f"nonlinear step {out[1]:.0f} us (1 Lawson substep), {out[2]:.0f} us (2 substeps); one RHS {rhs_us:.0f} us")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", choices=["orbit", "lab", "both"], default="both")
    ap.add_argument("--n-modes", type=int, default=10)
    args = ap.parse_args()
    configs = ["orbit", "lab"] if args.config == "both" else [args.config]
    for cfg in configs:
        dt = 0.05 if cfg == "orbit" else 0.02
        m = scole_gym.make_model(cfg, n_modes=args.n_modes)
        print(f"\n## {cfg}\n\nfrequencies_hz (first 10): " + ", ".join(f"{f:.4f}" for f in m.frequencies_hz[:10]))
        convergence_table(cfg)
        open_loop(cfg, args.n_modes, dt)
        step_costs(cfg, args.n_modes, dt)


if __name__ == "__main__":
    main()

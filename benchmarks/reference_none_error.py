"""How far from its reference the perturbation model stays accurate (``reference="none"``).

With ``reference="none"`` the agent's action is the whole command and the perturbation model is
still linearized about the bang-bang trajectory of the maneuver. This script flies the same
open-loop commands on the perturbation and the nonlinear dynamics and compares the pointing
error: (a) the bang-bang command itself (on the reference), (b) the bang-bang slew of a slower
maneuver (authority 0.8 and 0.5: the structure leaves the reference by up to several degrees),
(c) the bang-bang plus reflector forces at 30 % of their limit pushing along the slew for the
first half and braking for the second (the structure runs ahead of the reference and overshoots).

    python benchmarks/reference_none_error.py [--config orbit]
"""

from __future__ import annotations

import argparse

import numpy as np

from scole_gym.envs import LabSlewEnv, OrbitSlewEnv


def fly(env_cls, dynamics, commands, **kw):
    env = env_cls(reference="none", dynamics=dynamics, terminate_on_settle=False, **kw)
    env.reset(seed=0)
    u_max = env.model.u_max
    pe = []
    for u in commands:
        obs, r, te, tr, info = env.step((u / u_max).astype(np.float32))
        pe.append(info["pointing_error_deg"])
        if te or tr:
            break
    return np.array(pe)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", choices=["orbit", "lab"], default="orbit")
    ap.add_argument("--n-modes", type=int, default=10)
    args = ap.parse_args()
    env_cls = OrbitSlewEnv if args.config == "orbit" else LabSlewEnv
    probe = env_cls(n_modes=args.n_modes)
    model, dt, T = probe.model, probe.control_dt, probe.max_time_s
    t = dt * np.arange(int(round(T / dt)))
    cases = {}
    ref = model.maneuver("roll20")
    cases["(a) bang-bang (the reference)"] = model.reference_command(ref)(t + dt / 2)
    for auth in (0.8, 0.5):
        man = model.maneuver("roll20", authority=auth)
        cases[f"(b) slower bang-bang, authority {auth}"] = model.reference_command(man)(t + dt / 2)
    assisted = model.reference_command(ref)(t + dt / 2)
    # a body-y force at the reflector (below the shuttle, along -z) gives a moment about +x
    push = 0.3 * model.u_max[4] * np.sign(model.dynamics.los_base[2]) * -1.0
    assisted[t < ref.duration / 2, 4] += push
    assisted[(t >= ref.duration / 2) & (t < ref.duration), 4] -= push
    cases["(c) bang-bang + reflector push/brake at 30 %"] = np.clip(assisted, -model.u_max, model.u_max)
    print(f"config={args.config}, n_modes={args.n_modes}, dt={dt}s, record {T:.0f}s")
    print("| open-loop command | max pointing error, nonlinear (deg) | max abs difference, perturbation - nonlinear (deg) | final error nl / pert (deg) |")
    print("|---|---|---|---|")
    for name, cmd in cases.items():
        pe_p = fly(env_cls, "perturbation", cmd, n_modes=args.n_modes)
        pe_n = fly(env_cls, "nonlinear", cmd, n_modes=args.n_modes)
        n = min(len(pe_p), len(pe_n))
        diff = np.abs(pe_p[:n] - pe_n[:n])
        print(f"| {name} | {pe_n.max():.3f} | {diff.max():.4f} | {pe_n[n - 1]:.4f} / {pe_p[n - 1]:.4f} |")


if __name__ == "__main__":
    main()

"""How far the flexible bound's LP command misses when flown open loop on the nonlinear equations.

    python benchmarks/bounds_linearization.py [N_MODES]

Orbit roll20, dt 0.05 s (4 modes by default): the rigid bounds, then for both linearizations of
the flexible bound and the shuttle moments or all actuators, the bound and the pointing error of
its command on the nonlinear equations at the end of the command and in 10 s of coasting
(``scole_gym.bounds.open_loop_error``).  A benchmark script: its figures are in
``docs/results/README.md``.
"""

from __future__ import annotations

import sys

from scole_gym import bounds, make_model

DT = 0.05


def main():
    m = make_model("orbit", n_modes=int(sys.argv[1]) if len(sys.argv) > 1 else 4)
    print(f"orbit roll20, dt {DT}, n_modes {m.n_modes}")
    print("rigid, shuttle (bang-bang):", bounds.rigid_min_time(m, "roll20", "shuttle"))
    print("rigid, all (LP):", bounds.rigid_min_time(m, "roll20", "both", dt=DT))
    for lin in bounds.LINEARIZATIONS:
        for act in ("shuttle", "both"):
            r = bounds.flexible_min_time(m, "roll20", act, DT, linearization=lin, return_command=True)
            e = bounds.open_loop_error(m, "roll20", r)
            print(f"flexible {lin:6s} {act:7s}: {r['min_time_s']:.2f} s ({r['n_steps']}), open loop on the nonlinear "
                  f"equations: {e['pointing_error_end_deg']:.4f} deg at the end, {e['max_pointing_error_coast_deg']:.4f} deg "
                  "peak in 10 s of coast")


if __name__ == "__main__":
    main()

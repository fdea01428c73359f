"""The linearization error of a bound's command: :func:`open_loop_error` flies the LP command of
a :func:`~scole_gym.bounds.flexible.flexible_min_time` result on the *nonlinear* equations
(``python benchmarks/bounds_linearization.py``; the numbers in ``docs/results/README.md``).
"""

from __future__ import annotations

import math

import numpy as np

from ..physics.rotation import rotvec_from_dcm
from .spec import resolve_maneuver, steps

__all__ = ["open_loop_error"]


def open_loop_error(model, maneuver_spec, result, coast_s=10.0, n_substeps=2):
    """Fly the LP command of a :func:`flexible_min_time` result (``return_command=True``) open
    loop on the *nonlinear* equations, from the same initial state, then coast (zero command)
    for ``coast_s``; returns the pointing error at the end of the command, the largest one during
    the coast, and the attitude-error and rate norms at the end of the command.

    This is the linearization error of the bound: on its own linear model the command ends
    exactly at rest at the target (``result["residual"]``).
    """
    from ..physics.rotation import dcm

    if "command" not in result:
        raise ValueError("open_loop_error needs a flexible_min_time result with return_command=True")
    man = resolve_maneuver(model, maneuver_spec)
    dyn = model.dynamics
    dt = float(result["dt"])
    u = result["command"]
    n_p = dyn.n_p
    x0 = result["states"][0] if result["linearization"] == "slew" else None
    X = dyn.rest_state()
    if x0 is not None and np.any(x0):
        phi = x0[:3]  # C = exp(-skew(phi)) C0(0), C0(0) = I: body-to-inertial exp(skew(phi))
        th = float(np.linalg.norm(phi))
        X[:4] = [math.cos(th / 2), *(math.sin(th / 2) * phi / th if th > 0 else np.zeros(3))]
        X[4 : 4 + n_p] = x0[3 : 3 + n_p]
        X[4 + n_p :] = x0[3 + n_p :]
        X[4 + n_p : 7 + n_p] += man.omega(0.0)
    integ = dyn.integrator(dt, n_substeps)
    tgt = model.target_los(man)
    C_T = man.dcm(man.duration)

    def measure(X):
        q, z, w = dyn.split(X)
        C = dcm(q)
        return float(model.pointing_error_deg(C, z, tgt)), C, z, w

    for k in range(len(u)):
        X = integ.step(k * dt, X, u[k])
    pe_end, C, z, w = measure(X)
    att = float(np.linalg.norm(rotvec_from_dcm(C @ C_T.T)))
    rate = float(np.linalg.norm(w[:3]))
    peak = pe_end
    zero = np.zeros(5)
    for k in range(len(u), len(u) + steps(coast_s, dt)):
        X = integ.step(k * dt, X, zero)
        peak = max(peak, measure(X)[0])
    return {
        "pointing_error_end_deg": pe_end,
        "max_pointing_error_coast_deg": peak,
        "attitude_error_end_deg": math.degrees(att),
        "rate_end_deg_s": math.degrees(rate),
        "elastic_energy_end_j": float(model.elastic_energy(z, w[3:])),
    }

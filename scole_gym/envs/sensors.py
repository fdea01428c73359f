"""Sensor model for ``observation="sensors"``: rate gyros, accelerometers and a LOS sensor.

Readings are the first-order deviations from their values along the nominal maneuver (which the
controller knows), in nominal body axes:

* rate gyro on the shuttle (3): ``domega``;
* rate gyro on the reflector (3): ``domega + Psi_tip eta_dot`` (the tip rotation rate);
* accelerometer on the shuttle at the mast root (3): in orbit ``(S0 x domega' - P eta'')/m`` (the
  root moves as the structure vibrates about its c.m.); in the laboratory
  ``A_B + domega' x r_O`` (B's acceleration on the cable and the rotation about B);
* accelerometer at the reflector c.m. (3): the root's plus ``domega' x r_R + Phi_R eta''``;
* LOS sensor (2): body x and y components of ``los_hat - target_hat`` (radians, small angles).

Noise (white, Gaussian, from each environment's own generator) is added by the task.
"""

from __future__ import annotations

import numpy as np

from ..physics.rotation import cross, rotvec_to_dcm


def sensor_readings(problem, x, wdot, t, model=None, tgt_b=None):
    """The 14 noise-free readings (n_envs, 14) of perturbation-coordinate states ``x`` (n_envs,
    n_x) with accelerations ``wdot`` (n_envs, 3 + n_p: d domega / dt, then the elastic
    coordinates' second derivatives) at times ``t`` (s), for a
    :class:`~scole_gym.envs.problem.SlewProblem` (its target table) on the structure ``model``
    that flies (its geometry and mode shapes: a structural variant's; default the problem's
    nominal model).  ``tgt_b`` (n_envs, 3): each copy's target LOS in nominal body axes at its
    step, where the copies fly maneuvers of their own (rows of the task's ``tables.tgt_body``);
    default the problem's, at the steps of ``t``."""
    model = problem.nominal_model if model is None else model
    dyn = model.dynamics
    n, n_p = model.n_modes, dyn.n_p
    tip_psi = model.full_mass_model.tip_psi @ model.mode_shapes  # the tip rotation per modal coordinate
    dom = x[:, 3 + n_p : 6 + n_p]
    etad = x[:, 6 + n_p : 6 + n_p + n]
    domd = wdot[:, :3]
    etadd = wdot[:, 3 : 3 + n]
    gyro_s = dom
    gyro_r = dom + etad @ tip_psi.T
    if model.config == "orbit":
        a_root = (cross(np.broadcast_to(dyn.S0, domd.shape), domd) - etadd @ dyn.P.T) / dyn.m
        r_R = dyn.los_base
    else:
        ecdd = wdot[:, 3 + n :]
        A_B = ecdd @ dyn.cable_tip.T  # inertial axes; to first order the same in body axes at rest
        r_O = -model.joint_position
        a_root = A_B + cross(domd, np.broadcast_to(r_O, domd.shape))
        r_R = dyn.los_base - model.joint_position
    a_refl = a_root + cross(domd, np.broadcast_to(r_R, domd.shape)) + etadd @ dyn.refl_phi.T
    r = dyn.los_base + x[:, 3 : 3 + n] @ dyn.los_phi.T
    v = (np.swapaxes(rotvec_to_dcm(x[:, :3]), -1, -2) @ r[..., None])[..., 0]
    v = v / np.linalg.norm(v, axis=-1, keepdims=True)
    if tgt_b is None:  # the target: an inertial direction, the nominal's whatever the structure
        k = np.clip(np.rint(np.asarray(t, float) / problem.dt).astype(int), 0, problem.max_steps)
        tgt_b = problem.tgt_body[k]
    los = (v - tgt_b)[:, :2]
    return np.concatenate([gyro_s, gyro_r, a_root, a_refl, los], axis=1)

"""The flexible time-optimal slew (the LP of :func:`scole_gym.bounds.flexible_min_time`) with LQR
feedback on the deviation from its predicted trajectory.

Zero order: the open-loop command of the flexible time-optimal LP for the env's actuators and
control interval, on the env's own discretized perturbation model (linearized about the bang-bang
slew, command not applied: ``model.perturbation(maneuver, dt, max_time_s + dt,
feedforward=False)``, from the model's cache), computed with a margin: the LP may use only
``margin`` (default 95 %) of each limit, so that the feedback keeps 5 % of the authority during the
slew.  The bound itself (``scole_gym.bounds``) uses 100 %, so this slew takes a little longer than
the bound (orbit roll20, all actuators, dt 0.05: 4.35 s against 4.25 s).

First order: ``u = u_lp[k] - K (x - x_lp[k])`` while the LP command runs (k < N), with x and
x_lp in the LP model's coordinates (the perturbation state about the bang-bang nominal), and
``u = -K x_target`` afterwards, x_target the state relative to rest at the target (the
observation's own coordinates).  K is the discrete infinite-horizon LQR
(``scipy.linalg.solve_discrete_are``) of the model at rest at the target (the first control
interval after the bang-bang maneuver), with

    Q = diag(q / state_scale^2),  R = diag(r / u_max^2)

(defaults q = 1, r = 1: one unit of cost per observation scale -- the 0.02 deg tolerance or the
modal amplitude, rate or energy that produces it -- and per actuator limit).  The Riccati
equation is solved in those scaled coordinates.

On ``dynamics="perturbation"`` the plant is the LP's own model, so the feedback sees only the
float32 rounding of the observation and the slew arrives at rest at the target at N dt.  On
``dynamics="nonlinear"`` the open-loop command misses by a fraction of a degree (the linearization
error of a fast 20 deg slew) and the feedback removes it.

Requirements: ``reference="none"`` (the action is the whole command) and ``observation="state"``.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

from scole_gym.bounds import flexible_min_time, nominal_initial_state
from scole_gym.physics.rotation import relative_rotvec_one

from .bang_bang import Baseline

__all__ = ["TimeOptimal"]

class TimeOptimal(Baseline):
    """Flexible time-optimal open-loop slew plus LQR tracking (see the module docstring).

    Args (of :meth:`from_env`):
        margin: fraction of each actuator limit the LP command may use (0 < margin <= 1).
        q: state weight(s) in observation-scale units: scalar or (n_x,) array.
        r: input weight(s) in actuator-limit units: scalar or one per env actuator.

    Attributes: ``bound`` (the LP result at this margin: ``min_time_s``, ``n_steps``, ...),
    ``n_lp`` (its N), ``u_lp`` (N, n_act), ``x_lp`` (N + 1, n_x), ``K`` (n_act, n_x, physical
    units), ``A``, ``B`` (the LQR design model), ``closed_loop_spectral_radius``.
    """

    name = "time-optimal"

    def __init__(self, task, margin=0.95, q=1.0, r=1.0):
        self.require(task, "TimeOptimal", reference="none", observation="state", why=" (its action is the whole command)")
        super().__init__(task)
        model = task.nominal_model
        self.maneuver = task.maneuver
        self.n_p = model.dynamics.n_p
        horizon = self.max_time_s + self.dt
        self.bound = flexible_min_time(
            model, self.maneuver, tuple(int(i) for i in self.act_idx), self.dt, margin=margin,
            x0=nominal_initial_state(task), horizon=horizon, return_command=True,
        )
        if self.bound["n_steps"] is None:
            raise ValueError(
                f"no command within {margin:.0%} of the limits of actuators={task.opts.actuators!r} brings the "
                f"structure to rest at the target within {horizon:.1f} s"
            )
        self.n_lp = int(self.bound["n_steps"])
        self.u_lp = self.bound["command"][:, self.act_idx]
        self.x_lp = self.bound["states"]
        self._C_T = self.maneuver.dcm(self.maneuver.duration)
        # nominal attitude and rate along the LP horizon (for the coordinate change)
        t = self.dt * np.arange(self.n_lp + 1)
        self._C0 = self.maneuver.dcm(t)
        self._om0 = np.asarray(self.maneuver.omega(t)).reshape(len(t), 3)
        # C_T C0[k]' per step, as nested lists for the scalar log map (relative_rotvec_one)
        self._rel_list = (self._C_T[None] @ np.swapaxes(self._C0, -1, -2)).tolist()
        # LQR at rest at the target: the first interval after the bang-bang maneuver
        pm = model.perturbation(self.maneuver, self.dt, horizon, feedforward=False)
        k = min(math.ceil(self.maneuver_duration / self.dt - 1e-9), pm.n_steps - 1)
        self.design_step = k
        self.A = pm.Phi[k]
        self.B = pm.Gamma[k][:, self.act_idx]
        sx, su = self.state_scale, self.u_max_act
        qw = np.broadcast_to(np.asarray(q, float), (self.n_x,))
        rw = np.broadcast_to(np.asarray(r, float), (len(su),))
        if not (np.all(np.isfinite(qw)) and np.all(qw >= 0) and np.all(np.isfinite(rw)) and np.all(rw > 0)):
            raise ValueError(f"q must be >= 0 and r > 0 (finite), got q={q!r}, r={r!r}")
        Az = self.A * sx[None, :] / sx[:, None]
        Bz = self.B * su[None, :] / sx[:, None]
        Qz, Rz = np.diag(qw), np.diag(rw)
        Pz = sla.solve_discrete_are(Az, Bz, Qz, Rz)
        Pz = 0.5 * (Pz + Pz.T)
        Kz = np.linalg.solve(Rz + Bz.T @ Pz @ Bz, Bz.T @ Pz @ Az)
        self.K = su[:, None] * Kz / sx[None, :]
        self.Q = np.diag(qw / sx**2)
        self.R = np.diag(rw / su**2)

    def reset(self):
        """Nothing to reset: the step index is read from the observation's time entry."""

    @property
    def closed_loop_spectral_radius(self):
        return float(np.max(np.abs(np.linalg.eigvals(self.A - self.B @ self.K))))

    # ---- observation decoding (the observation's attitude and rates are relative to the target)
    def to_model_coordinates(self, x_target, k):
        """The perturbation state about the bang-bang nominal at step k (the LP's coordinates)
        of a state relative to the target (the observation's), as the env converts it."""
        n_p = self.n_p
        x = np.array(x_target, dtype=float)
        # -rotvec_from_dcm(rotvec_to_dcm(x[:3]) @ C_T @ C0[k]'), in scalars
        e0, e1, e2 = relative_rotvec_one(x[:3].tolist(), self._rel_list[k])
        x[0], x[1], x[2] = -e0, -e1, -e2
        x[3 + n_p : 6 + n_p] -= self._om0[k]
        return x

    # ---- control ----------------------------------------------------------------------------
    def command(self, obs):
        """The whole command on the env's actuators (physical units) for one observation."""
        x_tgt = self.decode_state(obs)
        k = max(self.step_index(obs), 0)
        if k < self.n_lp:
            e = self.to_model_coordinates(x_tgt, k) - self.x_lp[k]
            return self.u_lp[k] - self.K @ e
        return -self.K @ x_tgt

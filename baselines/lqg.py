"""LQG: the LQR gains of :mod:`baselines.lqr` on a Kalman filter of the env's sensors.

For ``observation="sensors"`` (the 14 readings of :mod:`scole_gym.envs.sensors`).  Everything is
built from the env's *nominal* model and its own discretization (the object the perturbation env
steps).  The filter is a time-varying Kalman filter run online, predicting with the feedback
actually applied (decoded and saturated as the env does) and evaluating the LOS sensor exactly
(an EKF in those two rows); ``gain="tracking"`` (default for ``reference="bang-bang"``) uses
:class:`~baselines.lqr.TrackingLQR`, ``gain="lqr"`` the steady-state :class:`~baselines.lqr.LQR`
(the only choice for ``reference="none"``).  Process noise: :data:`DEFAULT_PROCESS_NOISE`.

The measurement model, the noise, the initial estimate and the gains in detail:
``docs/baselines.md``; measured settling times: ``docs/results/README.md``.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

from scole_gym.envs.problem import problem_of
from scole_gym.physics.rotation import rotvec_from_dcm, rotvec_to_dcm, skew
from scole_gym.wrappers import asinh_round_trip64

from .bang_bang import Baseline
from .lqr import LQR, TrackingLQR

__all__ = ["DEFAULT_PROCESS_NOISE", "LQG"]

#: process noise, 1 sigma per control interval: ``input`` in units of each actuator limit
#: (through Gamma[k]), ``state`` in units of the observation's state scales
DEFAULT_PROCESS_NOISE = {"input": 1e-3, "state": 1e-5}
_SENSOR_KINDS = ("gyro",) * 6 + ("accel",) * 6 + ("los",) * 2
_N_Y = 14


def _left_jacobian(phi):
    """J_l(phi): d/dphi [exp(skew phi) r] = -skew(exp(skew phi) r) J_l(phi)."""
    th2 = float(phi @ phi)
    K = skew(phi)
    if th2 < 1e-10:
        a, b = 0.5 - th2 / 24.0, 1.0 / 6.0 - th2 / 120.0
    else:
        th = math.sqrt(th2)
        a, b = (1.0 - math.cos(th)) / th2, (th - math.sin(th)) / (th2 * th)
    return np.eye(3) + a * K + b * (K @ K)


class LQG(Baseline):
    """Kalman filter on the sensors + LQR / tracking-LQR gains (see the module docstring).

    Args (of :meth:`from_env`):

    * gain: ``"tracking"`` or ``"lqr"``; default ``"tracking"`` for ``reference="bang-bang"``,
      ``"lqr"`` for ``reference="none"`` (which allows only ``"lqr"``).
    * q, r: the LQR weights (see :mod:`baselines.lqr`).
    * process_noise: dict with keys of :data:`DEFAULT_PROCESS_NOISE` (missing -> default).

    Attributes: ``controller`` (the :class:`LQR` / :class:`TrackingLQR` design), ``pm`` (the
    discretized model), ``x_hat`` and ``P`` (estimate and its covariance, physical units),
    ``sigma`` (the 14 sensor 1-sigma values), ``S_acc`` (the 6 x (3 + n_p) accelerometer map).
    """

    name = "lqg"
    env_options = {"observation": "sensors"}
    GAINS = ("tracking", "lqr")

    def __init__(self, task, gain=None, q=None, r=None, process_noise=None):
        super().__init__(task)
        problem = problem_of(task)
        Baseline.require(problem, "LQG (it filters the sensor readings)", **self.env_options)
        if gain is None:
            gain = "tracking" if problem.feedforward else "lqr"
        if gain not in self.GAINS:
            raise ValueError(f"gain={gain!r} is not allowed; allowed: {list(self.GAINS)}")
        if gain == "tracking" and not problem.feedforward:
            raise ValueError("gain='tracking' needs reference='bang-bang'; with reference='none' use gain='lqr'")
        noise = dict(DEFAULT_PROCESS_NOISE)
        if process_noise is not None:
            if not isinstance(process_noise, dict):
                raise ValueError(f"process_noise must be a dict with keys {list(DEFAULT_PROCESS_NOISE)}, got {process_noise!r}")
            for key, val in process_noise.items():
                if key not in DEFAULT_PROCESS_NOISE:
                    raise ValueError(f"process_noise key {key!r} is not allowed; allowed: {list(DEFAULT_PROCESS_NOISE)}")
                if isinstance(val, bool) or not isinstance(val, (int, float)) or not (math.isfinite(val) and val >= 0):
                    raise ValueError(f"process_noise[{key!r}]={val!r} is not allowed; allowed: a finite number >= 0")
                noise[key] = float(val)
        self.gain = gain
        self.process_noise = noise
        view = problem.replace(observation="state")  # the problem as a full-state controller sees it
        self.controller = TrackingLQR(view, q=q, r=r) if gain == "tracking" else LQR(view, q=q, r=r)
        self.pm = pm = self.controller.pm
        model = problem.nominal_model
        dyn = model.dynamics
        self.config = model.config
        self.n, self.n_p = model.n_modes, dyn.n_p
        self.maneuver = problem.maneuver
        self.du_lo = np.asarray(problem.du_lo, float).copy()
        self.du_hi = np.asarray(problem.du_hi, float).copy()
        self.sensor_scale = np.asarray(problem.sensor_scale, float).copy()
        sig = problem.sensor_noise
        self.sigma = np.array([sig[kind] for kind in _SENSOR_KINDS], dtype=float)
        self._sig_floor2 = (1e-6 * self.sensor_scale) ** 2
        self._build_measurement_model(problem, model, dyn)
        self._build_filter_model(pm)
        # prior
        self.x0 = problem.initial_state()
        s = float(problem.initial_spread)
        self._Pz0 = np.diag(np.full(self.n_x, s * s / 3.0 + 1e-6))
        # target-relative conversion (reference "none")
        self._C_T = problem.maneuver.dcm(problem.maneuver.duration + 1.0)
        self.reset()

    # ---- the measurement model ------------------------------------------------------------
    def _build_measurement_model(self, problem, model, dyn):
        n, n_p, n_x = self.n, self.n_p, self.n_x
        tip_psi = model.full_mass_model.tip_psi @ model.mode_shapes  # (3, n)
        # gyros
        Hg = np.zeros((6, n_x))
        Hg[0:3, 3 + n_p : 6 + n_p] = np.eye(3)
        Hg[3:6, 3 + n_p : 6 + n_p] = np.eye(3)
        Hg[3:6, 6 + n_p : 6 + n_p + n] = tip_psi
        self.H_gyro = Hg
        # accelerometers: S @ w' with w' = [domega', zeta'']
        S = np.zeros((6, 3 + n_p))
        if model.config == "orbit":
            S[0:3, 0:3] = skew(dyn.S0) / dyn.m
            S[0:3, 3 : 3 + n] = -dyn.P / dyn.m
            r_R = dyn.los_base
        else:
            r_O = -model.joint_position
            S[0:3, 0:3] = -skew(r_O)
            S[0:3, 3 + n :] = dyn.cable_tip
            r_R = dyn.los_base - model.joint_position
        S[3:6] = S[0:3]
        S[3:6, 0:3] += -skew(r_R)
        S[3:6, 3 : 3 + n] += dyn.refl_phi
        self.S_acc = S
        A, B, d = self.pm.grid_coefficients()
        rows = slice(3 + n_p, None)
        self.H_acc = np.einsum("ij,kjl->kil", S, A[:, rows])  # (n_grid, 6, n_x)
        self.D_acc = np.einsum("ij,kjl->kil", S, B[:, rows])  # (n_grid, 6, 5)
        o_acc = d[:, rows] @ S.T
        n_grid = A.shape[0]
        self.o_acc = o_acc
        self.n_grid = n_grid
        # LOS sensor
        self.los_base = np.asarray(dyn.los_base, float)
        self.los_phi = np.asarray(dyn.los_phi, float)
        L = float(np.linalg.norm(self.los_base))
        self._r_hat = self.los_base / L
        # the target LOS in nominal body axes at t_k, k = 0..max_steps (the env's own table)
        self.tgt_body = np.asarray(problem.tgt_body, float).copy()

    def _tgt(self, k):
        return self.tgt_body[min(k, len(self.tgt_body) - 1)]

    def los(self, x, k):
        """The LOS sensor's noise-free reading for state x at step k (exact) and its Jacobian."""
        n = self.n
        phi = x[:3]
        r = self.los_base + self.los_phi @ x[3 : 3 + n]
        nr = float(np.linalg.norm(r))
        R = rotvec_to_dcm(phi).T  # exp(skew phi)
        v = R @ r / nr
        y = (v - self._tgt(k))[:2]
        J = np.zeros((2, self.n_x))
        J[:, 0:3] = (-skew(v) @ _left_jacobian(phi))[:2]
        rh = r / nr
        J[:, 3 : 3 + n] = (R @ ((np.eye(3) - np.outer(rh, rh)) @ self.los_phi) / nr)[:2]
        return y, J

    def measurement_model(self, k):
        """(H, D, o): the readings at step k are ``H x_k + D du_{k-1} + o`` to first order about
        the nominal (H 14 x n_x, D 14 x 5 on the five commands, o the 14 readings at x = 0)."""
        kg = min(int(k), self.n_grid - 1)
        H = np.zeros((_N_Y, self.n_x))
        D = np.zeros((_N_Y, 5))
        o = np.zeros(_N_Y)
        H[0:6] = self.H_gyro
        H[6:12] = self.H_acc[kg]
        D[6:12] = self.D_acc[kg]
        o[6:12] = self.o_acc[kg]
        y_los, J_los = self.los(np.zeros(self.n_x), k)
        H[12:14] = J_los
        o[12:14] = y_los
        return H, D, o

    # ---- the filter model -----------------------------------------------------------------
    def _build_filter_model(self, pm):
        sx = self.state_scale
        self._Phi_z = pm.Phi * sx[None, None, :] / sx[None, :, None]
        G_z = pm.Gamma * self.u_max[None, None, :] / sx[None, :, None]  # disturbance on all 5 channels
        qi, qs = self.process_noise["input"], self.process_noise["state"]
        self._Qz = qi**2 * np.einsum("kij,klj->kil", G_z, G_z) + qs**2 * np.eye(self.n_x)[None]

    def reset(self):
        """Estimate := the known initial state, covariance from ``randomize['initial']``."""
        self.x_hat = self.x0.copy()
        self._Pz = self._Pz0.copy()
        self._k = None
        self._last_du = np.zeros(5)

    @property
    def P(self):
        sx = self.state_scale
        return self._Pz * np.outer(sx, sx)

    def decode_sensors(self, obs):
        """The 14 readings (physical units) of a ``observation="sensors"`` observation (linear
        units): its entries times the sensor scales, each as
        :func:`scole_gym.wrappers.asinh_round_trip64` gives it (see ``Baseline.decode_state``)."""
        return asinh_round_trip64(obs, _N_Y) * self.sensor_scale

    def _time_update(self, j, du):
        jj = self.pm.step_index(j)
        pm = self.pm
        self.x_hat = pm.Phi[jj] @ self.x_hat + pm.Gamma[jj] @ du + pm.c[jj]
        F = self._Phi_z[jj]
        Pz = F @ self._Pz @ F.T + self._Qz[jj]
        self._Pz = 0.5 * (Pz + Pz.T)

    def _measurement_update(self, y, k):
        kg = min(int(k), self.n_grid - 1)
        du = self._last_du
        x = self.x_hat
        y_pred = np.empty(_N_Y)
        H = np.empty((_N_Y, self.n_x))
        H[0:6] = self.H_gyro
        H[6:12] = self.H_acc[kg]
        y_pred[0:12] = H[0:12] @ x
        y_pred[6:12] += self.D_acc[kg] @ du + self.o_acc[kg]
        y_pred[12:14], H[12:14] = self.los(x, k)
        sig = np.sqrt(self.sigma**2 + self._sig_floor2 + (6e-7 * y) ** 2)
        sx = self.state_scale
        Hz = H * sx[None, :] / sig[:, None]
        nu = (y - y_pred) / sig
        Pz = self._Pz
        PHt = Pz @ Hz.T
        Sm = Hz @ PHt + np.eye(_N_Y)
        Kz = sla.cho_solve(sla.cho_factor(0.5 * (Sm + Sm.T)), PHt.T).T
        self.x_hat = x + sx * (Kz @ nu)
        IKH = np.eye(self.n_x) - Kz @ Hz
        Pz = IKH @ Pz @ IKH.T + Kz @ Kz.T
        self._Pz = 0.5 * (Pz + Pz.T)

    def filter(self, obs):
        """Advance the estimate to the observation's step and update with its readings."""
        k = max(self.step_index(obs), 0)
        if self._k is None or k < self._k:
            self.reset()
            for j in range(k):  # joined late: open-loop prediction from the prior
                self._time_update(j, np.zeros(5))
        else:
            for j in range(self._k, k):
                self._time_update(j, self._last_du if j == self._k else np.zeros(5))
        self._k = k
        self._measurement_update(self.decode_sensors(obs), k)
        return k

    # ---- control --------------------------------------------------------------------------
    def to_target_coordinates(self, x, k):
        """A deviation from the bang-bang nominal at step k -> the state relative to rest at the
        target (the env's ``observation="state"`` coordinates for ``reference="none"``)."""
        n_p = self.n_p
        z = np.array(x, dtype=float)
        t = k * self.dt
        C = rotvec_to_dcm(z[:3]) @ self.maneuver.dcm(t)
        z[:3] = -rotvec_from_dcm(C @ self._C_T.T)
        z[3 + n_p : 6 + n_p] += np.asarray(self.maneuver.omega(t)).reshape(3)
        return z

    def command(self, obs):
        k = self.filter(obs)
        x = self.x_hat if self.feedforward else self.to_target_coordinates(self.x_hat, k)
        return self.controller.feedback(x, k)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = self.check_observation(observation)
        if obs.ndim == 2 and obs.shape[0] != 1:
            raise ValueError(f"LQG filters one environment: observation must be 1-D or (1, d), got shape {obs.shape}")
        o = obs.reshape(-1)
        if episode_start is not None and bool(np.asarray(episode_start).reshape(-1)[0]):
            self.reset()
        u = self.command(o)
        act = np.clip(u / self.u_max_act, -1.0, 1.0).astype(np.float32)
        # the feedback the env will apply (its scaling and saturation), for the next prediction
        kb = min(self._k, len(self.du_lo) - 1)
        du = np.zeros(5)
        du[self.act_idx] = act.astype(np.float64) * self.u_max_act
        self._last_du = np.clip(du, self.du_lo[kb], self.du_hi[kb])
        return (act if obs.ndim == 1 else act[None, :]), state

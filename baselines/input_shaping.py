"""Input-shaped bang-bang slew (ZV / ZVD shapers) with LQR feedback on the shaped reference.

The rigid-body bang-bang slew convolved with an impulse sequence (a "shaper", Singer and Seering
1990) that cancels the residual vibration of the dominant flexible modes, plus the
:class:`baselines.lqr.LQR` gain on the deviation from the shaped trajectory.
:func:`zv_shaper`, :func:`zvd_shaper`, :func:`convolve_shapers` and :func:`residual_vibration` are
the shaper algebra.  The shaper formulas, the mode selection and the terminal correction:
``docs/baselines.md``; measured settling times: ``docs/results/README.md``.

Requirements: ``reference="none"``, ``observation="state"``, actuators including the shuttle
moments.
"""

from __future__ import annotations

import math

import numpy as np

from scole_gym.envs.problem import problem_of
from scole_gym.physics.rotation import (
    quat_from_axis_angle,
    rotation_matrix,
    rotvec_from_dcm,
    rotvec_to_dcm,
)

from .bang_bang import Baseline, _interval_means
from .lqr import LQR

__all__ = [
    "SHAPERS",
    "InputShaped",
    "convolve_shapers",
    "make_shaper",
    "residual_vibration",
    "zv_shaper",
    "zvd_shaper",
]

SHAPERS = ("zv", "zvd")


def _check_mode(freq_hz, zeta):
    if isinstance(freq_hz, bool) or not (np.isscalar(freq_hz) and math.isfinite(freq_hz) and freq_hz > 0):
        raise ValueError(f"freq_hz={freq_hz!r} is not allowed; allowed: a finite number > 0")
    if isinstance(zeta, bool) or not (np.isscalar(zeta) and math.isfinite(zeta) and 0 <= zeta < 1):
        raise ValueError(f"zeta={zeta!r} is not allowed; allowed: a damping ratio in [0, 1)")
    w = 2 * math.pi * float(freq_hz)
    wd = w * math.sqrt(1.0 - zeta * zeta)
    K = math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta * zeta))
    return math.pi / wd, K


def zv_shaper(freq_hz, zeta=0.0):
    """ZV shaper (amplitudes, times) for a mode of ``freq_hz`` (Hz) and damping ratio ``zeta``."""
    tau, K = _check_mode(freq_hz, zeta)
    return np.array([1.0, K]) / (1.0 + K), np.array([0.0, tau])


def zvd_shaper(freq_hz, zeta=0.0):
    """ZVD shaper (amplitudes, times): zero vibration and zero derivative at ``freq_hz``."""
    tau, K = _check_mode(freq_hz, zeta)
    return np.array([1.0, 2.0 * K, K * K]) / (1.0 + K) ** 2, np.array([0.0, tau, 2.0 * tau])


def make_shaper(kind, freq_hz, zeta=0.0):
    if kind not in SHAPERS:
        raise ValueError(f"shaper={kind!r} is not allowed; allowed: {list(SHAPERS)}")
    return (zv_shaper if kind == "zv" else zvd_shaper)(freq_hz, zeta)


def convolve_shapers(*shapers):
    """The convolution of (amplitudes, times) impulse sequences (times sorted, coincident merged)."""
    amps, times = np.array([1.0]), np.array([0.0])
    for a, t in shapers:
        amps = np.outer(amps, np.asarray(a, float)).ravel()
        times = np.add.outer(times, np.asarray(t, float)).ravel()
    order = np.argsort(times, kind="stable")
    amps, times = amps[order], times[order]
    keep_t, keep_a = [times[0]], [amps[0]]
    for a, t in zip(amps[1:], times[1:]):
        if abs(t - keep_t[-1]) < 1e-12:
            keep_a[-1] += a
        else:
            keep_t.append(t)
            keep_a.append(a)
    return np.array(keep_a), np.array(keep_t)


def residual_vibration(amplitudes, times, freq_hz, zeta=0.0):
    """Residual vibration of a mode after the last impulse, relative to one unit impulse at t = 0:
    ``exp(-zeta w t_N) |sum_i A_i exp(zeta w t_i) exp(1j w_d t_i)|`` (0 = cancelled)."""
    a = np.asarray(amplitudes, float)
    t = np.asarray(times, float)
    w = 2 * math.pi * np.asarray(freq_hz, float)[..., None]
    wd = w * math.sqrt(1.0 - zeta * zeta)
    s = np.sum(a * np.exp(zeta * w * t) * np.exp(1j * wd * t), axis=-1)
    return np.exp(-zeta * w[..., 0] * t.max()) * np.abs(s)


class InputShaped(Baseline):
    """Shaped bang-bang slew plus LQR on the deviation from it (``docs/baselines.md``).

    Args (of :meth:`from_env`):

    * shaper: ``"zvd"`` (default) or ``"zv"``.
    * modes: indices (0-based) of the retained modes to shape; None: automatic selection.
    * max_modes, threshold: the automatic selection (the modes with pointing participation
      >= threshold x the largest, at most max_modes).
    * authority: fraction of the shuttle moment limits the shaped command uses (0 < a <= 1).
    * feedback: False for the open-loop shaped slew.
    * terminal_correction: add the least-squares rigid-state terminal correction.
    * q, r: the LQR weights (see :class:`baselines.lqr.LQR`).

    Attributes: ``modes``, ``frequencies_hz``, ``participation`` (rad), ``amplitudes``, ``times``,
    ``duration`` (s), ``n_shaped`` (N_s), ``u_s`` (N_s, n_act), ``x_s`` (N_s + 1, n_x), ``u_rigid``
    and ``correction`` (N_s, 5), ``lqr`` (the :class:`LQR` design), ``K``.
    """

    name = "input-shaped"
    env_options = {"reference": "none"}

    def __init__(self, task, shaper="zvd", modes=None, max_modes=2, threshold=0.2, authority=0.95,
                 feedback=True, terminal_correction=True, q=None, r=None):
        super().__init__(task)
        problem = problem_of(task)
        self.require(problem, "InputShaped", **self.env_options, observation="state", why=" (its action is the whole shaped command)")
        self._check_options(problem, shaper, authority, max_modes, threshold)
        model = problem.nominal_model
        dyn = model.dynamics
        self.shaper = shaper
        self.feedback_on = bool(feedback)
        self.maneuver = problem.maneuver
        self.n_p = dyn.n_p
        n = model.n_modes
        self.lqr = LQR(problem, q=q, r=r)
        self.K = self.lqr.K
        self.pm = pm = self.lqr.pm  # feedforward=False: the env's own model
        self.participation = self._participation(model, pm)
        self.modes = modes = self._select_modes(modes, max_modes, threshold, n)
        self.frequencies_hz = np.asarray(model.modal_frequencies_hz, float)[modes]
        self.damping_ratio = float(model.params.damping_ratio)
        self.amplitudes, self.times = convolve_shapers(
            *[make_shaper(shaper, f, self.damping_ratio) for f in self.frequencies_hz]
        )
        # the shaped rigid slew and its command on the control grid
        self.base = model.maneuver((self.maneuver.axis, math.degrees(self.maneuver.angle)), authority=float(authority))
        T = self.base.duration
        self.duration = T + float(self.times[-1]) if T > 0 else 0.0
        self.n_shaped = min(math.ceil(self.duration / self.dt - 1e-9), self.max_steps)
        self.x0 = problem.initial_state()
        if self.n_shaped > 0:
            bps = sorted({float(ti + b) for ti in self.times for b in self.base.breakpoints})
            table = _interval_means(self._command_fn(model, dyn), self.dt, self.n_shaped, bps)
        else:
            table = np.zeros((0, 5))
        self.u_rigid = table.copy()
        self.correction = np.zeros_like(table)
        if self.n_shaped > 0 and terminal_correction:
            table = self._terminal_correction(pm, table)
        self.u_s_full = table
        self.u_s = table[:, self.act_idx]
        self.x_s = self._simulate(pm, table)
        self._C_T = self.maneuver.dcm(self.maneuver.duration + 1.0)

    def _check_options(self, problem, shaper, authority, max_modes, threshold):
        """Check the options of :meth:`__init__` that need no design (and the shuttle moments)."""
        if shaper not in SHAPERS:
            raise ValueError(f"shaper={shaper!r} is not allowed; allowed: {list(SHAPERS)}")
        if not {0, 1, 2} <= set(self.act_idx.tolist()):
            raise ValueError(f"InputShaped needs the shuttle moments; actuators={problem.actuators!r}")
        if isinstance(authority, bool) or not (np.isscalar(authority) and 0.0 < authority <= 1.0):
            raise ValueError(f"authority={authority!r} is not allowed; allowed: a number in (0, 1]")
        if isinstance(max_modes, bool) or not isinstance(max_modes, (int, np.integer)) or max_modes < 1:
            raise ValueError(f"max_modes={max_modes!r} is not allowed; allowed: an integer >= 1")
        if isinstance(threshold, bool) or not (np.isscalar(threshold) and 0.0 <= threshold <= 1.0):
            raise ValueError(f"threshold={threshold!r} is not allowed; allowed: a number in [0, 1]")

    def _select_modes(self, modes, max_modes, threshold, n):
        """The shaped modes (indices of the ``n`` retained ones): ``modes`` checked, or where None
        those with participation >= ``threshold`` x the largest, at most ``max_modes``."""
        if modes is None:
            order = np.argsort(-self.participation, kind="stable")
            pmax = float(self.participation[order[0]])
            return [int(j) for j in order[:max_modes] if self.participation[j] >= threshold * pmax]
        try:
            modes = [int(j) for j in np.atleast_1d(modes)]
        except (TypeError, ValueError):
            raise ValueError(f"modes={modes!r} is not allowed; allowed: None or indices in [0, {n - 1}]") from None
        if not modes or any(j < 0 or j >= n for j in modes) or len(set(modes)) != len(modes):
            raise ValueError(f"modes={modes!r} is not allowed; allowed: None or distinct indices in [0, {n - 1}]")
        return modes

    # ---- design pieces --------------------------------------------------------------------
    def _simulate(self, pm, table):
        xs = np.empty((len(table) + 1, self.n_x))
        xs[0] = self.x0
        for k in range(len(table)):
            xs[k + 1] = pm.step(k, xs[k], table[k])
        return xs

    def _terminal_correction(self, pm, table):
        """Add the least-squares (in units of the limits) shuttle-moment correction over the
        shaped slew that brings the rigid states of the predicted trajectory exactly to rest at
        the target at N_s (the first-order model drops the (theta_s' - theta_0')^2 gyroscopic
        and similar second-order terms of the shaped slew's deviation from the bang-bang
        nominal, so the exact rigid command alone ends ~0.1 deg off there on orbit roll20)."""
        N, n_p = len(table), self.n_p
        rows = np.r_[0:3, 3 + n_p : 6 + n_p]
        cols = np.array([0, 1, 2])
        x_N = self._simulate(pm, table)[-1]
        su = self.u_max[cols]
        G = np.empty((N, 6, 3))
        S = np.eye(self.n_x)[rows]  # d x_N[rows] / d x_{k+1}
        for k in range(N - 1, -1, -1):
            kk = pm.step_index(k)
            G[k] = S @ pm.Gamma[kk][:, cols] * su[None, :]
            S = S @ pm.Phi[kk]
        Gm = np.transpose(G, (1, 0, 2)).reshape(6, 3 * N)
        v = Gm.T @ np.linalg.solve(Gm @ Gm.T, -x_N[rows])
        out = table.copy()
        out[:, cols] += v.reshape(N, 3) * su[None, :]
        self.correction = out - table
        return np.clip(out, -self.u_max, self.u_max)

    def _participation(self, model, pm):
        """p_j: LOS deflection (rad) that the maneuver's peak modal forcing holds statically."""
        n, n_p = model.n_modes, pm.n_p
        A, B, d = pm.grid_coefficients()
        t = self.dt * np.arange(A.shape[0])
        u0 = model.reference_command(self.maneuver)(t)
        f = d + np.einsum("kij,kj->ki", B, u0)  # forcing with the zero-order command applied
        fmax = np.abs(f[:, 6 + n_p : 6 + n_p + n]).max(axis=0)
        dyn = model.dynamics
        r = np.asarray(dyn.los_base, float)
        L = float(np.linalg.norm(r))
        rh = r / L
        sens = np.linalg.norm((np.eye(3) - np.outer(rh, rh)) @ dyn.los_phi, axis=0) / L
        return sens * fmax / np.asarray(model.modal_frequencies_rad, float) ** 2

    def shaped_profile(self, t):
        """(theta_s, theta_s', theta_s'') of the shaped slew at times t."""
        t = np.asarray(t, float)
        th = np.zeros_like(t)
        thd = np.zeros_like(t)
        thdd = np.zeros_like(t)
        for a, ti in zip(self.amplitudes, self.times):
            th = th + a * self.base.theta(t - ti)
            thd = thd + a * self.base.theta_dot(t - ti)
            thdd = thdd + a * self.base.theta_ddot(t - ti)
        return th, thd, thdd

    def _command_fn(self, model, dyn):
        e = np.asarray(self.base.axis, float)
        J = dyn.rigid_inertia
        Je = J @ e
        gyro = np.cross(e, Je)
        grav = dyn.rigid_gravity_torque if model.config == "lab" else None

        def u(t):
            th, thd, thdd = self.shaped_profile(t)
            M = thdd[..., None] * Je + (thd**2)[..., None] * gyro
            if grav is not None:
                C = np.swapaxes(rotation_matrix(quat_from_axis_angle(e, th)), -1, -2)
                M = M - grav(C)
            return np.concatenate([M, np.zeros(M.shape[:-1] + (2,))], axis=-1)

        return u

    # ---- control --------------------------------------------------------------------------
    def to_model_coordinates(self, x_target, k):
        """The perturbation state about the bang-bang nominal at step k of a target-relative state."""
        n_p = self.n_p
        x = np.array(x_target, dtype=float)
        t = k * self.dt
        C = rotvec_to_dcm(x[:3]) @ self._C_T
        x[:3] = -rotvec_from_dcm(C @ self.maneuver.dcm(t).T)
        x[3 + n_p : 6 + n_p] -= np.asarray(self.maneuver.omega(t)).reshape(3)
        return x

    def command(self, obs):
        k = max(self.step_index(obs), 0)
        if not self.feedback_on:
            return self.u_s[k] if k < self.n_shaped else np.zeros(len(self.act_idx))
        x_tgt = self.decode_state(obs)
        if k < self.n_shaped:
            e = self.to_model_coordinates(x_tgt, k) - self.x_s[k]
            return self.u_s[k] - self.K @ e
        # after the slew: the LQR about its pointing equilibrium (x* ~ 0 in orbit; in the
        # laboratory it holds the tilted article's weight and re-points the sagging LOS)
        return self.lqr.u_star - self.K @ (x_tgt - self.lqr.x_star)

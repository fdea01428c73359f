"""The perturbation model of Meirovitch, Quinn and Norris (1984, Eq. 34) and its zero-order-hold discretization.

Motion = a known rigid-body maneuver (zero order: attitude C0(t), rate omega0(t), the command
u0(t), q = 0) + small deviations (first order), with the state
``x = [dphi (3), zeta (n_p), domega (3), zeta_dot (n_p)]`` (``C = exp(-skew(dphi)) C0(t)``) and the
linear time-varying equations ``x' = A(t) x + B(t) du + d(t)`` (``du`` the feedback added to u0).
A, B and d are the exact first derivatives of :mod:`scole_gym.physics.nonlinear` along the
nominal (complex-step differentiation).  Each control interval is propagated with a fourth-order
Magnus integrator into ``x[k+1] = Phi[k] x[k] + Gamma[k] du[k] + c[k]``, computed once per (model,
maneuver, dt, horizon) and cached, so a step is one matrix-vector product.  The derivation and
the discretization in detail: ``docs/physics.md``.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

from .rotation import skew

__all__ = ["PerturbationModel"]

_CS_STEP = 1e-30
_GL = np.array([0.5 - math.sqrt(3) / 6, 0.5 + math.sqrt(3) / 6])


class PerturbationModel:
    """First-order model about ``maneuver``, discretized with step ``dt`` up to ``horizon`` s.

    Args:
        dynamics: an :class:`~scole_gym.physics.nonlinear.NonlinearDynamics`.
        maneuver: the zero-order :class:`~scole_gym.physics.maneuver.Maneuver`.
        reference_command: ``u0(t) -> (..., 5)``, the zero-order input.
        dt: control interval (s).
        horizon: the discretization covers [0, horizon]; beyond it the last interval is reused
            (after the maneuver the model is time-invariant but for the slow gravity gradient).
        feedforward: True (default): u0(t) is applied and ``du`` is the feedback on top of it;
            False: u0 is *not* applied, so ``du`` is the whole command (``reference="none"``).
        n_substeps: Magnus substeps per control interval (per piece between breakpoints; default
            the dynamics' ``default_magnus_substeps``: 2 in orbit, 4 in the laboratory, whose stiff
            cable modes are coupled to the rotation).
        window: None (default: every interval), or ``(k0, k1)``: the maps of the intervals
            ``k0 <= k < k1`` alone (``k1`` None: to ``n_steps``), ``Phi[k - k0]`` that of interval
            k (``first_step`` = k0); for a structure flown over part of the record only (a
            stiffness drift's chain, :mod:`scole_gym.envs.randomizer`).
    """

    def __init__(
        self, dynamics, maneuver, reference_command, dt, horizon, n_substeps=None, feedforward=True, discretize=True,
        window=None,
    ):
        self.dyn = dynamics
        self.maneuver = maneuver
        self.reference_command = reference_command
        self.feedforward = bool(feedforward)
        self.dt = float(dt)
        self.horizon = float(horizon)
        #: ``n_substeps`` as given (None: the dynamics' default), the key of
        #: :meth:`SCOLEModel.perturbation <scole_gym.physics.model.SCOLEModel.perturbation>`'s store
        self.n_substeps_given = n_substeps
        if n_substeps is None:
            n_substeps = getattr(dynamics, "default_magnus_substeps", 2)
        if not (isinstance(n_substeps, (int, np.integer)) and 1 <= n_substeps <= 64):
            raise ValueError(f"n_substeps must be an integer in [1, 64], got {n_substeps!r}")
        self.n_substeps = int(n_substeps)
        n_p = dynamics.n_p
        self.n_p = n_p
        self.n_x = 6 + 2 * n_p
        self.n_u = dynamics.n_u
        self.n_steps = max(1, int(math.ceil(self.horizon / self.dt - 1e-9)))
        k0, k1 = (0, None) if window is None else window
        k1 = self.n_steps if k1 is None else k1
        if not (isinstance(k0, (int, np.integer)) and isinstance(k1, (int, np.integer)) and 0 <= k0 < k1 <= self.n_steps):
            raise ValueError(f"window={window!r} is not allowed; allowed: None or (k0, k1), integers with "
                             f"0 <= k0 < k1 <= n_steps = {self.n_steps} (k1 None: n_steps)")
        #: the first interval the maps cover (``Phi[k - first_step]``; 0 without a window), and the
        #: first they do not
        self.first_step, self.end_step = int(k0), int(k1)
        if discretize:  # discretize=False: only the continuous-time coefficients are wanted
            self.Phi, self.Gamma, self.c = self._discretize()

    # ---- layout helpers ---------------------------------------------------------------
    @property
    def slices(self):
        n_p = self.n_p
        return {
            "dphi": slice(0, 3),
            "zeta": slice(3, 3 + n_p),
            "domega": slice(3 + n_p, 6 + n_p),
            "zeta_dot": slice(6 + n_p, 6 + 2 * n_p),
        }

    # ---- continuous-time coefficients ------------------------------------------------
    def coefficients(self, t, chunk=128):
        """A(t) (T, n_x, n_x), B(t) (T, n_x, n_u), d(t) (T, n_x) for an array of times.

        After the maneuver (t >= duration) the nominal is at rest and the equations depend on time
        only through the orbit direction o(t), quadratically (gravity gradient), so that
        A(t) = A0 + Ac cos(2 n t) + As sin(2 n t) exactly (likewise B, d); in the laboratory they are
        constant.  Those times are filled from three (or one) evaluations instead of one each.
        """
        t = np.atleast_1d(np.asarray(t, float))
        T_man = self.maneuver.duration
        post = t >= T_man
        A = np.empty((len(t), self.n_x, self.n_x))
        B = np.empty((len(t), self.n_x, self.n_u))
        d = np.empty((len(t), self.n_x))
        pre = np.flatnonzero(~post)
        for i in range(0, len(pre), chunk):
            idx = pre[i : i + chunk]
            A[idx], B[idx], d[idx] = self._coefficients(t[idx])
        if post.any():
            rate = getattr(self.dyn, "harmonic_rate", None)
            if rate is None:
                A0, B0, d0 = self._coefficients(np.array([T_man]))
                A[post], B[post], d[post] = A0[0], B0[0], d0[0]
            else:
                phases = np.array([0.0, 2 * np.pi / 3, 4 * np.pi / 3])
                tb = T_man + phases / rate
                Ab, Bb, db = self._coefficients(tb)
                basis = np.stack([np.ones(3), np.cos(rate * tb), np.sin(rate * tb)], axis=1)
                coef = np.linalg.inv(basis)  # rows: a0, ac, as from the three samples
                tp = t[post]
                w = np.stack([np.ones_like(tp), np.cos(rate * tp), np.sin(rate * tp)], axis=1) @ coef
                A[post] = np.einsum("tj,jab->tab", w, Ab)
                B[post] = np.einsum("tj,jab->tab", w, Bb)
                d[post] = w @ db
        return A, B, d

    def _coefficients(self, t):
        dyn, man = self.dyn, self.maneuver
        n_p, n_x, n_u = self.n_p, self.n_x, self.n_u
        T = len(t)
        C0 = man.dcm(t)
        om0 = man.omega(t)
        omd0 = man.omega_dot(t)
        u0 = self.reference_command(t)
        ncol = n_x + n_u
        pert = np.zeros((T, ncol, ncol), dtype=complex)
        pert[:, np.arange(ncol), np.arange(ncol)] = 1j * _CS_STEP
        dphi = pert[..., 0:3]
        zeta = pert[..., 3 : 3 + n_p]
        w = pert[..., 3 + n_p : n_x].copy()
        w[..., :3] += om0[:, None, :]
        du = pert[..., n_x:]
        C = (np.eye(3) - skew(dphi)) @ C0[:, None]
        acc = dyn.accelerations(C, zeta, w, u0[:, None, :] + du, t[:, None])
        jac = np.swapaxes(acc.imag / _CS_STEP, -1, -2)  # (T, 3+n_p, ncol)
        A = np.zeros((T, n_x, n_x))
        A[:, 0:3, 0:3] = -skew(om0)
        A[:, 0:3, 3 + n_p : 6 + n_p] = np.eye(3)
        A[:, 3 : 3 + n_p, 6 + n_p :] = np.eye(n_p)
        A[:, 3 + n_p :, :] = jac[..., :n_x]
        B = np.zeros((T, n_x, n_u))
        B[:, 3 + n_p :, :] = jac[..., n_x:]
        d = np.zeros((T, n_x))
        d[:, 3 + n_p :] = acc[:, 0].real
        d[:, 3 + n_p : 6 + n_p] -= omd0
        if not self.feedforward:  # u0 not applied: remove its (linear) effect from the forcing
            d -= (B @ u0[:, :, None])[..., 0]
        return A, B, d

    def rhs(self, t, x, du):
        """x' = A(t) x + B(t) du + d(t) (for reference integration with solve_ivp)."""
        A, B, d = self.coefficients([t])
        return A[0] @ x + B[0] @ du + d[0]

    # ---- discretization --------------------------------------------------------------
    def _substeps(self, k0, k1):
        """(interval index less k0, start, length) of every Magnus substep of the intervals k0..k1 - 1."""
        bps = self.maneuver.breakpoints
        rows = []
        for k in range(k0, k1):
            a, b = k * self.dt, (k + 1) * self.dt
            cuts = [a] + [p for p in bps if a + 1e-12 < p < b - 1e-12] + [b]
            for lo, hi in zip(cuts[:-1], cuts[1:]):
                h = (hi - lo) / self.n_substeps
                rows.extend((k - k0, lo + j * h, h) for j in range(self.n_substeps))
        return rows

    def _discretize(self):
        n_x, n_u = self.n_x, self.n_u
        N = n_x + n_u + 1
        T_man = self.maneuver.duration
        k_post = int(math.ceil(T_man / self.dt - 1e-9))  # first interval entirely after the slew
        k0, k1 = self.first_step, self.end_step
        if getattr(self.dyn, "harmonic_rate", None) is None and k_post < self.n_steps:
            # at rest after the slew an autonomous model is time-invariant: one exponential
            A, B, d = self._coefficients(np.array([max(T_man, k_post * self.dt)]))
            Aug = np.zeros((N, N))
            Aug[:n_x, :n_x], Aug[:n_x, n_x : n_x + n_u], Aug[:n_x, -1] = A[0], B[0], d[0]
            post = sla.expm(Aug * self.dt)
            kg = min(max(k_post, k0), k1)  # the window's intervals before it: [k0, kg)
            if kg > k0:
                Phi, Gamma, c = self._discretize_general(N, k0, kg)
            else:
                Phi, Gamma, c = np.empty((0, n_x, n_x)), np.empty((0, n_x, n_u)), np.empty((0, n_x))
            reps = k1 - kg
            return (
                np.concatenate([Phi, np.broadcast_to(post[:n_x, :n_x], (reps, n_x, n_x))]),
                np.concatenate([Gamma, np.broadcast_to(post[:n_x, n_x : n_x + n_u], (reps, n_x, n_u))]),
                np.concatenate([c, np.broadcast_to(post[:n_x, -1], (reps, n_x))]),
            )
        return self._discretize_general(N, k0, k1)

    def _discretize_general(self, N, k0, k1):
        """The maps of the intervals k0..k1 - 1 (one Magnus exponential per substep)."""
        n_x, n_u = self.n_x, self.n_u
        rows = self._substeps(k0, k1)
        k_idx = np.array([r[0] for r in rows])
        starts = np.array([r[1] for r in rows])
        hs = np.array([r[2] for r in rows])
        times = (starts[:, None] + hs[:, None] * _GL[None, :]).ravel()
        A, B, d = self.coefficients(times)
        Aug = np.zeros((len(times), N, N))
        Aug[:, :n_x, :n_x] = A
        Aug[:, :n_x, n_x : n_x + n_u] = B
        Aug[:, :n_x, -1] = d
        Aug = Aug.reshape(len(rows), 2, N, N)
        A1, A2 = Aug[:, 0], Aug[:, 1]
        h = hs[:, None, None]
        omega = 0.5 * h * (A1 + A2) + (math.sqrt(3) / 12) * h**2 * (A2 @ A1 - A1 @ A2)
        expo = sla.expm(omega)
        Phi_aug = np.broadcast_to(np.eye(N), (k1 - k0, N, N)).copy()
        for s in range(len(rows)):
            k = k_idx[s]
            Phi_aug[k] = expo[s] @ Phi_aug[k]
        return (
            Phi_aug[:, :n_x, :n_x].copy(),
            Phi_aug[:, :n_x, n_x : n_x + n_u].copy(),
            Phi_aug[:, :n_x, -1].copy(),
        )

    def grid_coefficients(self, keep=True):
        """A, B, d at the control instants t_k = k dt, k = 0..n_steps (for sensor models; kept
        for the next call, or with ``keep=False`` made without keeping them where they are not
        kept yet: for a caller that keeps what it makes of them)."""
        if "_grid" in self.__dict__:
            return self._grid
        grid = self.coefficients(self.dt * np.arange(self.n_steps + 1))
        if keep:
            self._grid = grid
        return grid

    def step_index(self, k):
        """The index of interval k's maps (the last one's beyond them; a window's first before it)."""
        k0 = self.__dict__.get("first_step", 0)
        if k0 == 0 and self.__dict__.get("end_step", self.n_steps) == self.n_steps:
            return min(int(k), self.n_steps - 1)
        return min(max(int(k) - k0, 0), self.end_step - k0 - 1)

    def step(self, k, x, du):
        """x[k+1] from x[k] and the feedback du[k] (batched x and du are allowed)."""
        k = self.step_index(k)
        return x @ self.Phi[k].T + du @ self.Gamma[k].T + self.c[k]

    # ---- configuration of a perturbation state ---------------------------------------
    def configuration(self, t, x):
        """(C, zeta, w) of the full structure for a perturbation state at time t."""
        from .rotation import rotvec_to_dcm

        s = self.slices
        C = rotvec_to_dcm(x[..., s["dphi"]]) @ self.maneuver.dcm(t)
        zeta = x[..., s["zeta"]]
        w = np.concatenate([x[..., s["domega"]] + self.maneuver.omega(t), x[..., s["zeta_dot"]]], axis=-1)
        return C, zeta, w

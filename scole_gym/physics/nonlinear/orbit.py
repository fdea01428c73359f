"""The SCOLE structure in a circular orbit (:class:`OrbitDynamics`): Eq. (18) of Meirovitch,
Quinn and Norris (1984), with the gravity gradient; its fitted equations (one state or a
batch).  The state, inputs and models: :mod:`scole_gym.physics.nonlinear`.
"""

from __future__ import annotations

import numpy as np

from ..rotation import cross, dcm, skew
from .base import _EYE3, _UPPER3, NonlinearDynamics, _cols, _mv, _outer, _quat_rate, _sincos, _solve_sym3, _spd_solve, _stack, _vm

__all__ = ["OrbitDynamics"]


class OrbitDynamics(NonlinearDynamics):
    """Meirovitch, Quinn and Norris (1984), Eq. 18: the SCOLE structure in a circular orbit (see
    :mod:`scole_gym.physics.nonlinear`)."""

    def __init__(self, mass_model, n_modes, frequencies_rad, damping_ratio, u_max, orbit_rate, gravity_gradient=True):
        super().__init__(mass_model, n_modes, frequencies_rad, damping_ratio, u_max)
        self.orbit_rate = float(orbit_rate)
        self.gravity_gradient = bool(gravity_gradient)
        # the feed is the body origin (mast root = shuttle c.m.)
        self.los_base = self.refl_pos.copy()
        self.los_phi = self.refl_phi.copy()
        self._modal_block = self._Mr_qq
        #: one state's mass matrix at q = 0 (its constant modal block; the rest is written at each stage)
        self._M_one = self.mass_matrix(np.zeros(self.n))
        self._fit()

    @property
    def n_p(self):
        return self.n

    default_magnus_substeps = 2

    @property
    def harmonic_rate(self):
        """At a fixed attitude the equations depend on t as cos/sin(2 n t) (gravity gradient)."""
        return 2.0 * self.orbit_rate if self.gravity_gradient else None

    def orbit_direction_inertial(self, t):
        """Unit vector from the Earth's centre to the spacecraft, inertial axes."""
        nt = self.orbit_rate * np.asarray(t, float)
        return np.stack([np.sin(nt), np.zeros_like(nt), np.cos(nt)], axis=-1)

    def mass_matrix(self, zeta):
        q = zeta
        S = self.S0 + q @ self.P.T
        S_, J, H, *_ = self._structure_terms(q, np.zeros_like(q), np.zeros(q.shape[:-1] + (3,)))
        m = self.m
        sk = skew(S)
        Jc = J + sk @ sk / m
        Hr = H - sk @ self.P / m
        Mr = self.Mqq - self.P.T @ self.P / m
        top = np.concatenate([Jc, Hr], axis=-1)
        bot = np.concatenate([np.swapaxes(Hr, -1, -2), np.broadcast_to(Mr, Hr.shape[:-2] + Mr.shape)], axis=-1)
        return np.concatenate([top, bot], axis=-2)

    def accelerations(self, C, zeta, w, u, t):
        om, qd = w[..., :3], w[..., 3:]
        o = (C @ self.orbit_direction_inertial(t)[..., None])[..., 0] if self.gravity_gradient else None
        rhs, Jc, Hr = self._reference_terms(zeta, om, qd, u, o)
        Mr = np.broadcast_to(self._Mr_qq, Hr.shape[:-2] + self._Mr_qq.shape)
        Mfull = np.concatenate(
            [np.concatenate([Jc, Hr], axis=-1), np.concatenate([np.swapaxes(Hr, -1, -2), Mr], axis=-1)], axis=-2
        )
        return np.linalg.solve(Mfull, rhs[..., None])[..., 0]

    # ---- the fitted equations (see NonlinearDynamics) -----------------------------------------
    def _reference_terms(self, q, om, qd, u, o):
        """Batched f = [f_om, f_q] of M wdot = f, and Jc, Hr, for o the orbit direction (body axes).

        The equations up to the solve: :meth:`accelerations` solves with them, and the fitted
        equations (:meth:`parts`) are fitted to them (a test compares the two).
        """
        m, P = self.m, self.P
        S, J, H, Wq, Pqd, b_om, b_q = self._structure_terms(q, qd, om)
        v = (cross(S, om) - Pqd) / m
        om_x_v = cross(om, v)
        b_v = m * om_x_v + cross(om, cross(om, S)) + 2.0 * cross(om, Pqd)
        b_om = b_om + cross(S, om_x_v)
        b_q = b_q + om_x_v @ P
        Mc, F = u[..., :3], np.concatenate([u[..., 3:5], np.zeros_like(u[..., :1])], axis=-1)
        r_R = self.refl_pos + q @ self.refl_phi.T
        f_om = Mc + cross(r_R - S / m, F) - b_om + cross(S, b_v) / m
        f_q = F @ (self.refl_phi - P / m) - q @ self.K_eta.T - qd @ self.D_eta.T - b_q + b_v @ P / m
        sk = skew(S)
        Jc = J + sk @ sk / m
        if self.gravity_gradient:
            n2 = self.orbit_rate**2
            f_om = f_om + 3.0 * n2 * cross(o, (Jc @ o[..., None])[..., 0])
            X = 3.0 * o[..., :, None] * o[..., None, :] - _EYE3
            f_q = f_q + n2 * (self._phiT_X_r(X, Wq) - ((X @ S[..., None])[..., 0] @ P) / m)
        Hr = H - sk @ P / m
        return np.concatenate([f_om, f_q], axis=-1), Jc, Hr

    def _inertia_terms(self, Jc, om, o):
        """The second-order part of f_om: -om x (Jc om) + 3 n^2 o x (Jc o) (batched)."""
        out = -cross(om, (Jc @ om[..., None])[..., 0])
        if self.gravity_gradient:
            out = out + 3.0 * self.orbit_rate**2 * cross(o, (Jc @ o[..., None])[..., 0])
        return out

    def _fit(self):
        """Fit the coefficients of :meth:`parts` (see NonlinearDynamics) to :meth:`_reference_terms`."""
        n, grav = self.n, self.gravity_gradient
        z3 = np.zeros((1, 3))
        # feature points: 0; om = e_a, e_a + e_b; o = e_a, e_a + e_b; u = e_k; qd = e_l; om = e_a with qd = e_l
        e3, e5, en = np.eye(3), np.eye(5), np.eye(n)
        pair = e3[[0, 0, 1]] + e3[[1, 2, 2]]
        om_pts = [z3, e3, pair] + [np.zeros((6 if grav else 0, 3))] + [np.zeros((5 + n, 3)), np.repeat(e3, n, axis=0)]
        o_pts = [z3, np.zeros((6, 3))] + ([e3, pair] if grav else []) + [np.zeros((5 + 4 * n, 3))]
        om, o = np.concatenate(om_pts), np.concatenate(o_pts)
        n_s = len(om)
        u = np.zeros((n_s, 5))
        u[n_s - 5 - 4 * n : n_s - 4 * n] = e5
        qd = np.zeros((n_s, n))
        qd[n_s - 4 * n : n_s - 3 * n] = en
        qd[n_s - 3 * n :] = np.tile(en, (3, 1))
        py = [np.ones((n_s, 1)), self._sym3(om)] + ([self._sym3(o)] if grav else [])
        arr = [u, qd, (om[:, :, None] * qd[:, None, :]).reshape(n_s, 3 * n)]
        sigma = np.concatenate(py + arr, axis=1)
        n_py = sum(f.shape[1] for f in py)

        def f_lin(Q):
            nq = len(Q)
            b = lambda v: np.repeat(v, nq, axis=0)  # noqa: E731
            qq = np.tile(Q, (n_s, 1))
            f, Jc, _ = self._reference_terms(qq, b(om), b(qd), b(u), b(o))
            f[:, :3] -= self._inertia_terms(Jc, b(om), b(o))
            return f.reshape(n_s, nq, -1)

        self._fit_rhs(f_lin, sigma, n_py, 3, [0, 1, 2])
        self._f3n2 = 3.0 * self.orbit_rate**2

    def parts(self, t, p, z, u):
        n = self.n
        lead = z.shape[:-1]
        q, om, qd = z[..., :n], z[..., n : n + 3], z[..., n + 3 :]
        a, Y, JS = self._fitted_mass(q)  # JS = [Jc, S] (upper triangles), Y[..., 12:K] = Hr Mr^-1
        qw, qx, qy, qz = _cols(p)
        wx, wy, wz = _cols(om)
        j00, j01, j02, j11, j12, j22, *S = _cols(JS)
        p0, p1, p2 = j00 * wx + j01 * wy + j02 * wz, j01 * wx + j11 * wy + j12 * wz, j02 * wx + j12 * wy + j22 * wz
        c0, c1, c2 = wz * p1 - wy * p2, wx * p2 - wz * p0, wy * p0 - wx * p1  # -om x (Jc om)
        scalars = [wx * wx, wx * wy, wx * wz, wy * wy, wy * wz, wz * wz]
        if self.gravity_gradient:  # o = C [sin nt, 0, cos nt], and + 3 n^2 o x (Jc o)
            sn, cs = _sincos(self.orbit_rate * t)
            ox = sn * (1 - 2 * (qy * qy + qz * qz)) + cs * (2 * (qx * qz - qw * qy))
            oy = sn * (2 * (qx * qy - qw * qz)) + cs * (2 * (qy * qz + qw * qx))
            oz = sn * (2 * (qx * qz + qw * qy)) + cs * (1 - 2 * (qx * qx + qy * qy))
            P0, P1, P2 = j00 * ox + j01 * oy + j02 * oz, j01 * ox + j11 * oy + j12 * oz, j02 * ox + j12 * oy + j22 * oz
            k = self._f3n2
            c0, c1, c2 = c0 + k * (oy * P2 - oz * P1), c1 + k * (oz * P0 - ox * P2), c2 + k * (ox * P1 - oy * P0)
            scalars += [ox * ox, ox * oy, ox * oz, oy * oy, oy * oz, oz * oz]
        scalars += [c0, c1, c2]
        s = self._features(lead, scalars, u, qd, _outer(om, qd))
        f = self._fitted_f(s, a)
        d = _quat_rate((qw, qx, qy, qz), (wx, wy, wz))
        if not lead:  # one state: the Cholesky factors of M = [[Jc, Hr], [Hr', Mr]] (one LAPACK call)
            M = self._M_one.copy()
            M[:3, :3] = ((j00, j01, j02), (j01, j11, j12), (j02, j12, j22))
            M[:3, 3:] = Y[12 + 3 * n : 12 + 6 * n].reshape(3, n)  # Hr
            w = _spd_solve(M, f)
            return (d, w) if w is not None else (d, self._wdot_as_batch_of_one(t, p, z, u))
        # a batch: with M's Schur complement S = Jc - Hr Mr^-1 Hr' and HM = Hr Mr^-1 (fitted in
        # q; Mr is constant), a 3 x 3 solve
        HM = Y[..., 12 : 12 + 3 * n].reshape(lead + (3, n))
        f2 = f[..., 3:]
        acc = _stack(_solve_sym3(S, _cols(f[..., :3] - _mv(HM, f2))))
        return d, np.concatenate((acc, f2 @ self._modal_inverse() - _vm(acc, HM)), axis=-1)

    def _mass_terms(self, Q):
        """[Jc, S = Jc - Hr Mr^-1 Hr' (upper triangles), Hr Mr^-1, Hr] (see :meth:`NonlinearDynamics._mass_terms`)."""
        zb = np.zeros((len(Q), 3))
        _, Jc, Hr = self._reference_terms(Q, zb, np.zeros_like(Q), np.zeros((len(Q), 5)), zb)
        HM = Hr @ self._modal_inverse()
        S = Jc - HM @ np.swapaxes(Hr, 1, 2)
        return np.concatenate([Jc.reshape(-1, 9)[:, _UPPER3], S.reshape(-1, 9)[:, _UPPER3], HM.reshape(-1, 3 * self.n),
                               Hr.reshape(-1, 3 * self.n)], 1)

    def energy(self, x):
        """Total mechanical energy (kinetic about the c.m. + strain), gravity gradient excluded (J)."""
        quat, zeta, w = self.split(x)
        M = self.mass_matrix(zeta)
        return 0.5 * np.einsum("...i,...ij,...j->...", w, M, w) + 0.5 * np.einsum(
            "...i,ij,...j->...", zeta, self.K_eta, zeta
        )

    def angular_momentum_inertial(self, x):
        """Angular momentum about the system c.m., inertial axes (N m s)."""
        quat, zeta, w = self.split(x)
        M = self.mass_matrix(zeta)
        h_body = (M[..., :3, :] @ w[..., None])[..., 0]
        return (np.swapaxes(dcm(quat), -1, -2) @ h_body[..., None])[..., 0]

    def _linear_matrices(self):
        M0 = self.mass_matrix(np.zeros(self.n))
        Kz = np.zeros((3 + self.n, self.n))
        Kz[3:] = self.K_eta
        Dw = np.zeros((3 + self.n, 3 + self.n))
        Dw[3:, 3:] = self.D_eta
        return M0, Kz, Dw

    # ---- zero order (rigid body) ------------------------------------------------------
    @property
    def rigid_inertia(self):
        """Inertia of the undeformed structure about its c.m. (the zero-order maneuver's)."""
        sk = skew(self.S0)
        return self.J0 + sk @ sk / self.m

    def rigid_gravity_torque(self, C):
        return np.zeros(np.shape(C)[:-2] + (3,))

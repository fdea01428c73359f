"""The SCOLE structure in a circular orbit (:class:`OrbitDynamics`): Eq. (18) of Meirovitch,
Quinn and Norris (1984), with the gravity gradient; its single-state fast path and batched
equations.  The state, inputs and models: :mod:`scole_gym.physics.nonlinear`.
"""

from __future__ import annotations

import math

import numpy as np

from ..rotation import cross, dcm, skew
from .base import _EYE3, _ORBIT_COLS, _R1, _R2, _SYM6_I, _SYM6_J, _SYM9, _UPPER3, NonlinearDynamics, _solve3, _spd_solve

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
        self._M_buffer = np.zeros((3 + self.n, 3 + self.n))
        self._M_buffer[3:, 3:] = self._Mr_qq
        self._fast_setup()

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
        if zeta.ndim == 1 and not np.iscomplexobj(zeta) and not np.iscomplexobj(w) and not np.iscomplexobj(C):
            return self._accelerations_single(C, zeta, w, u, t)
        om, qd = w[..., :3], w[..., 3:]
        o = (C @ self.orbit_direction_inertial(t)[..., None])[..., 0] if self.gravity_gradient else None
        rhs, Jc, Hr = self._fast_reference(zeta, om, qd, u, o)
        Mr = np.broadcast_to(self._Mr_qq, Hr.shape[:-2] + self._Mr_qq.shape)
        Mfull = np.concatenate(
            [np.concatenate([Jc, Hr], axis=-1), np.concatenate([np.swapaxes(Hr, -1, -2), Mr], axis=-1)], axis=-2
        )
        return np.linalg.solve(Mfull, rhs[..., None])[..., 0]

    # ---- single-state fast path (see NonlinearDynamics) -------------------------------------
    def _fast_reference(self, q, om, qd, u, o):
        """Batched f = [f_om, f_q] of M wdot = f, and Jc, Hr, for o the orbit direction (body axes).

        The equations up to the solve: :meth:`accelerations` solves with them, and the fast
        single-state path is fitted to them (a test compares the two paths).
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

    def _fast_inertia_terms(self, Jc, om, o):
        """The second-order part of f_om: -om x (Jc om) + 3 n^2 o x (Jc o) (batched)."""
        out = -cross(om, (Jc @ om[..., None])[..., 0])
        if self.gravity_gradient:
            out = out + 3.0 * self.orbit_rate**2 * cross(o, (Jc @ o[..., None])[..., 0])
        return out

    def _fast_setup(self):
        """Fit the single-state coefficients (see NonlinearDynamics) to :meth:`_fast_reference`."""
        n, grav = self.n, self.gravity_gradient
        z3 = np.zeros((1, 3))

        def mass(Q):
            zb = np.zeros((len(Q), 3))
            _, Jc, Hr = self._fast_reference(Q, zb, np.zeros_like(Q), np.zeros((len(Q), 5)), zb)
            return np.concatenate([Jc.reshape(-1, 9), Hr.reshape(-1, 3 * n)], axis=1)

        self._fit_mass(mass, 9)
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
            f, Jc, _ = self._fast_reference(qq, b(om), b(qd), b(u), b(o))
            f[:, :3] -= self._fast_inertia_terms(Jc, b(om), b(o))
            return f.reshape(n_s, nq, -1)

        self._fit_rhs(f_lin, sigma, n_py, 3, [0, 1, 2])
        self._f3n2 = 3.0 * self.orbit_rate**2
        self._bind_fast_views()

    def _bind_fast_views(self):
        n, s = self.n, self._fs[self._fn_py :]
        self._fs_u, self._fs_qd = s[:5], s[5 : 5 + n]
        self._fs_omqd = s[5 + n :].reshape(3, n)

    def _fast_core(self, q, w, om, u, o):
        """wdot for one state; om = w[:3] and o (the orbit direction, or None) as Python floats."""
        n = self.n
        a = self._fa
        a[1:] = q
        Y = self._fGm @ a  # [Jc constant + linear (9), Hr (3n), Jc quadratic (9, n) @ q]
        Jc = Y[:9] + Y[self._fK :].reshape(9, n) @ q
        j00, j01, j02, j10, j11, j12, j20, j21, j22 = Jc.tolist()
        wx, wy, wz = om
        p0 = j00 * wx + j01 * wy + j02 * wz
        p1 = j10 * wx + j11 * wy + j12 * wz
        p2 = j20 * wx + j21 * wy + j22 * wz
        c0, c1, c2 = wz * p1 - wy * p2, wx * p2 - wz * p0, wy * p0 - wx * p1
        s = self._fs
        if o is None:
            s[: self._fn_py] = (1.0, wx * wx, wx * wy, wx * wz, wy * wy, wy * wz, wz * wz, c0, c1, c2)
        else:
            ox, oy, oz = o
            k = self._f3n2
            p0 = j00 * ox + j01 * oy + j02 * oz
            p1 = j10 * ox + j11 * oy + j12 * oz
            p2 = j20 * ox + j21 * oy + j22 * oz
            c0 += k * (oy * p2 - oz * p1)
            c1 += k * (oz * p0 - ox * p2)
            c2 += k * (ox * p1 - oy * p0)
            s[: self._fn_py] = (
                1.0, wx * wx, wx * wy, wx * wz, wy * wy, wy * wz, wz * wz,
                ox * ox, ox * oy, ox * oz, oy * oy, oy * oz, oz * oz, c0, c1, c2,
            )
        self._fs_u[:] = u
        qd = w[3:]
        self._fs_qd[:] = qd
        np.multiply(w[:3, None], qd, out=self._fs_omqd)
        f = self._fast_f()
        M = self._M_buffer
        M[:3, :3] = Jc.reshape(3, 3)
        M[:3, 3:] = Y[9 : self._fK].reshape(3, n)
        return _spd_solve(M, f)

    def fast_parts(self, t, p, z, u):
        n = self.n
        om = z[n : n + 3].tolist()
        qw, qx, qy, qz = p
        o = None
        if self.gravity_gradient:
            nt = self.orbit_rate * t
            s, c = math.sin(nt), math.cos(nt)
            o = (
                s * (1 - 2 * (qy * qy + qz * qz)) + c * (2 * (qx * qz - qw * qy)),
                s * (2 * (qx * qy - qw * qz)) + c * (2 * (qy * qz + qw * qx)),
                s * (2 * (qx * qz + qw * qy)) + c * (1 - 2 * (qx * qx + qy * qy)),
            )
        return self._fast_qdot(p, om), self._fast_core(z[:n], z[n:], om, u, o)

    def _accelerations_single(self, C, q, w, u, t):
        o = None
        if self.gravity_gradient:
            nt = self.orbit_rate * t
            o = (C @ np.array([math.sin(nt), 0.0, math.cos(nt)])).tolist()
        return self._fast_core(q, w, w[:3].tolist(), u, o)

    def batch_parts(self, t, p, z, u):
        n = self.n
        B = len(z)
        q, om, qd = z[:, :n], z[:, n : n + 3], z[:, n + 3 :]
        a, Y, JS, K = self._batch_mass(q)  # JS = [Jc, S] (upper triangles), Y[:, 12:K] = Hr
        Jc = JS[:, _SYM9].reshape(B, 3, 3)
        s = np.empty((B, self._fs.size))
        s[:, 0] = 1.0
        if self.gravity_gradient:
            nt = self.orbit_rate * np.asarray(t, float)
            Cc = self._batch_dcm(p, _ORBIT_COLS)  # C's first and last columns
            v = np.empty((B, 6))
            v[:, :3] = om
            v[:, 3:] = np.sin(nt)[:, None] * Cc[:, :3] + np.cos(nt)[:, None] * Cc[:, 3:]  # o = C [sin nt, 0, cos nt]
            s[:, 1:13] = v[:, _SYM6_I] * v[:, _SYM6_J]  # sym3(om), sym3(o)
            V = v.reshape(B, 2, 3)
            PV = np.swapaxes(Jc @ np.swapaxes(V, 1, 2), 1, 2)  # [Jc om, Jc o]
            X = PV[:, :, _R1] * V[:, :, _R2] - PV[:, :, _R2] * V[:, :, _R1]  # [Jc om x om, Jc o x o]
            c = X[:, 0] - self._f3n2 * X[:, 1]  # -om x (Jc om) + 3 n^2 o x (Jc o)
            i = 13
        else:
            s[:, 1:7] = om[:, _SYM6_I[:6]] * om[:, _SYM6_J[:6]]
            pJ = np.einsum("bij,bj->bi", Jc, om)
            c = pJ[:, _R1] * om[:, _R2] - pJ[:, _R2] * om[:, _R1]
            i = 7
        s[:, i : i + 3] = c
        s[:, i + 3 : i + 8] = u
        s[:, i + 8 : i + 8 + n] = qd
        s[:, i + 8 + n :] = (om[:, :, None] * qd[:, None, :]).reshape(B, 3 * n)
        f = self._batch_f(s, a)
        # M = [[Jc, Hr], [Hr', Mr]] with Mr constant: its Schur complement S = Jc - Hr Mr^-1 Hr'
        # (fitted, quadratic in q), a 3 x 3 solve
        Mi = self._modal_inverse()
        Hr = Y[:, 12:K].reshape(B, 3, n)
        f2 = f[:, 3:]
        w = np.empty((B, 3 + n))
        w[:, :3] = _solve3(JS[:, 6 + _SYM9].reshape(B, 3, 3), f[:, :3] - np.einsum("bin,bn->bi", Hr, f2 @ Mi))
        w[:, 3:] = (f2 - np.einsum("bin,bi->bn", Hr, w[:, :3])) @ Mi
        return self._batch_qdot(p, om), w

    def _batch_mass_terms(self, Q):
        """[Jc, S = Jc - Hr Mr^-1 Hr' (upper triangles), Hr] (see :meth:`NonlinearDynamics._batch_mass_terms`)."""
        zb = np.zeros((len(Q), 3))
        _, Jc, Hr = self._fast_reference(Q, zb, np.zeros_like(Q), np.zeros((len(Q), 5)), zb)
        S = Jc - Hr @ self._modal_inverse() @ np.swapaxes(Hr, 1, 2)
        return np.concatenate([Jc.reshape(-1, 9)[:, _UPPER3], S.reshape(-1, 9)[:, _UPPER3], Hr.reshape(-1, 3 * self.n)], 1)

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

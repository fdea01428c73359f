"""The SCOLE laboratory article hanging from a cable (:class:`LabDynamics`): Eq. (33) of
Meirovitch, Quinn and Norris (1984), with gravity, the cable's coordinates and the joint's
friction; its fitted equations (one state or a batch), and the static deflection under the
article's weight.  The state, inputs and models: :mod:`scole_gym.physics.nonlinear`.
"""

from __future__ import annotations

import numpy as np

from ..rotation import cross, dcm, skew
from .base import _EYE3, _SYM9, _UPPER3, NonlinearDynamics, _cols, _inv3, _mv, _outer, _quat_rate, _solve3, _spd_solve, _sqrt, _stack, _vm

__all__ = ["LabDynamics"]


class LabDynamics(NonlinearDynamics):
    """Meirovitch, Quinn and Norris (1984), Eq. 33: the laboratory article hanging from a cable
    (see :mod:`scole_gym.physics.nonlinear`)."""

    def __init__(
        self,
        mass_model,
        n_modes,
        frequencies_rad,
        damping_ratio,
        u_max,
        *,
        static_force,
        los_base,
        los_phi,
        gravity,
        cable_mass,
        cable_stiffness,
        cable_damping,
        cable_tip,
        friction_viscous,
        friction_coulomb,
        friction_smoothing_rate,
    ):
        super().__init__(mass_model, n_modes, frequencies_rad, damping_ratio, u_max)
        self.static_force = np.asarray(static_force, float)  # -Phi_m' K q_s
        self.los_base = np.asarray(los_base, float)
        self.los_phi = np.asarray(los_phi, float)
        self.g_inertial = np.array([0.0, 0.0, -float(gravity)])
        self.cable_mass = np.asarray(cable_mass, float)  # M_C of the report's Eq. 27a, structure mass at the end included
        self.cable_stiffness = np.asarray(cable_stiffness, float)
        self.cable_damping = np.asarray(cable_damping, float)
        self.cable_tip = np.asarray(cable_tip, float)  # (3, n_c): displacement of B, inertial axes
        self.n_c = self.cable_tip.shape[1]
        self.friction_viscous = float(friction_viscous)
        self.friction_coulomb = float(friction_coulomb)
        self.friction_smoothing_rate = float(friction_smoothing_rate)
        self._modal_block = self.Mqq
        self._fit()

    @property
    def n_p(self):
        return self.n + self.n_c

    harmonic_rate = None  # autonomous: no explicit time dependence
    default_magnus_substeps = 4
    #: the longest Lawson-RK4 substep (s), 4 per 0.02 s control interval: with 2, the RK4 part
    #: (h w ~ 6-11 in the 94-180 Hz modes) leaves a sustained numerical vibration of ~5e-3 J in
    #: them after a slew (4 E_ref); with 4 it is ~1e-5 J (docs/settling.md)
    max_lawson_substep_s = 0.005

    def _blocks(self, C, zeta):
        n = self.n
        q, ec = zeta[..., :n], zeta[..., n:]
        S = self.S0 + q @ self.P.T
        Psi_b = C @ self.cable_tip  # (...,3,n_c)
        return q, ec, S, Psi_b

    def _mass(self, J, H, S, Psi_b):
        batch = J.shape[:-2]
        skS = skew(S)
        A = skS @ Psi_b  # (...,3,n_c)
        Bq = self.P.T @ Psi_b  # (...,n,n_c)
        Mq = np.broadcast_to(self.Mqq, batch + self.Mqq.shape)
        Mc = np.broadcast_to(self.cable_mass, batch + self.cable_mass.shape)
        sw = lambda a: np.swapaxes(a, -1, -2)  # noqa: E731
        return np.concatenate(
            [
                np.concatenate([J, H, A], axis=-1),
                np.concatenate([sw(H), Mq, Bq], axis=-1),
                np.concatenate([sw(A), sw(Bq), Mc], axis=-1),
            ],
            axis=-2,
        )

    def mass_matrix(self, C, zeta):
        q, ec, S, Psi_b = self._blocks(C, zeta)
        _, J, H, *_ = self._structure_terms(q, np.zeros_like(q), np.zeros(q.shape[:-1] + (3,)))
        return self._mass(J, H, S, Psi_b)

    def friction_moment(self, om):
        mag = np.sqrt((om * om).sum(-1, keepdims=True) + self.friction_smoothing_rate**2)
        return -self.friction_viscous * om - self.friction_coulomb * om / mag

    def accelerations(self, C, zeta, w, u, t):
        om = w[..., :3]
        g_b = C @ self.g_inertial
        f, J, H, S = self._reference_terms(zeta, om, w[..., 3:], u, g_b, self.friction_moment(om))
        Psi_b = C @ self.cable_tip
        # f_c = Psi_b' g3 + f_cl (the cable rows see the structure's force through B)
        f_c = (np.swapaxes(Psi_b, -1, -2) @ f[..., :3, None])[..., 0] + f[..., 3 + 3 + self.n :]
        rhs = np.concatenate([f[..., 3 : 6 + self.n], f_c], axis=-1)
        M = self._mass(J, H, S, Psi_b)
        return np.linalg.solve(M, rhs[..., None])[..., 0]

    # ---- the fitted equations (see NonlinearDynamics) -----------------------------------------
    def _reference_terms(self, zeta, om, w3, u, g_b, fom):
        """Batched f = [g3, f_om, f_q, f_cl] and J, H, S, with f_c = Psi_b' g3 + f_cl.

        The equations up to the solve (:meth:`accelerations` solves with them; the fitted
        equations, :meth:`parts`, are fitted to them), with the weight g_b (body axes) and the friction
        moment fom as inputs; ``w3`` = w[3:].
        """
        n = self.n
        q, ec = zeta[..., :n], zeta[..., n:]
        qd, ecd = w3[..., :n], w3[..., n:]
        S, J, H, Wq, Pqd, b_om, b_q = self._structure_terms(q, qd, om)
        Mc, F = u[..., :3], np.concatenate([u[..., 3:5], np.zeros_like(u[..., :1])], axis=-1)
        r_R = self.refl_pos + q @ self.refl_phi.T
        f_om = Mc + cross(r_R, F) + cross(S, g_b) + fom - b_om
        f_q = F @ self.refl_phi + g_b @ self.P + self.static_force - q @ self.K_eta.T - qd @ self.D_eta.T - b_q
        g3 = F - (cross(om, cross(om, S)) + 2.0 * cross(om, Pqd))
        f_cl = -ec @ self.cable_stiffness.T - ecd @ self.cable_damping.T
        return np.concatenate([g3, f_om, f_q, f_cl], axis=-1), J, H, S

    def _fit(self):
        """Fit the coefficients of :meth:`parts` (see NonlinearDynamics) to :meth:`_reference_terms`."""
        n, n_c = self.n, self.n_c
        n_p = n + n_c
        # feature points: 0; om = e_a, e_a + e_b; g_b = e_a; fom = e_a; u = e_k; qd = e_l;
        # om = e_a with qd = e_l; ec = e_c; ecd = e_c
        e3 = np.eye(3)
        pair = e3[[0, 0, 1]] + e3[[1, 2, 2]]
        n_s = 1 + 6 + 3 + 3 + 5 + n + 3 * n + 2 * n_c
        om, gb, fom = np.zeros((n_s, 3)), np.zeros((n_s, 3)), np.zeros((n_s, 3))
        u, zeta, w3 = np.zeros((n_s, 5)), np.zeros((n_s, n_p)), np.zeros((n_s, n_p))
        i = 1
        om[i : i + 3] = e3
        om[i + 3 : i + 6] = pair
        i += 6
        gb[i : i + 3] = e3
        i += 3
        fom[i : i + 3] = e3
        i += 3
        u[i : i + 5] = np.eye(5)
        i += 5
        w3[i : i + n, :n] = np.eye(n)
        i += n
        om[i : i + 3 * n] = np.repeat(e3, n, axis=0)
        w3[i : i + 3 * n, :n] = np.tile(np.eye(n), (3, 1))
        i += 3 * n
        zeta[i : i + n_c, n:] = np.eye(n_c)
        i += n_c
        w3[i : i + n_c, n:] = np.eye(n_c)
        qd = w3[:, :n]
        py = [np.ones((n_s, 1)), self._sym3(om), gb, fom]
        arr = [u, qd, (om[:, :, None] * qd[:, None, :]).reshape(n_s, 3 * n), zeta[:, n:], w3[:, n:]]
        sigma = np.concatenate(py + arr, axis=1)

        def f_lin(Q):
            nq = len(Q)
            b = lambda v: np.repeat(v, nq, axis=0)  # noqa: E731
            zz = b(zeta)
            zz[:, :n] = np.tile(Q, (n_s, 1))
            f, J, _, _ = self._reference_terms(zz, b(om), b(w3), b(u), b(gb), b(fom))
            f[:, 3:6] += cross(b(om), (J @ b(om)[..., None])[..., 0])
            return f.reshape(n_s, nq, -1)

        self._fit_rhs(f_lin, sigma, 13, 6, [3, 4, 5])
        self._fgz = float(self.g_inertial[2])  # g_inertial = [0, 0, -gravity]
        self._fws2 = self.friction_smoothing_rate**2

    def parts(self, t, p, z, u):
        n, n_p = self.n, self.n_p
        lead = z.shape[:-1]
        q, om, qd = z[..., :n], z[..., n_p : n_p + 3], z[..., n_p + 3 : n_p + 3 + n]
        a, Y, JS = self._fitted_mass(q)  # JS = [J, Sa] (upper triangles), Y[..., 12:K] = [E, H Mqq^-1]
        qw, qx, qy, qz = _cols(p)
        wx, wy, wz = _cols(om)
        j00, j01, j02, j11, j12, j22 = _cols(JS[..., :6])
        p0, p1, p2 = j00 * wx + j01 * wy + j02 * wz, j01 * wx + j11 * wy + j12 * wz, j02 * wx + j12 * wy + j22 * wz
        c02, c12, c22 = 2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)
        C = _stack((1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy + qw * qz), c02, 2 * (qx * qy - qw * qz),
                    1 - 2 * (qx * qx + qz * qz), c12, 2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), c22))
        C = C.reshape(lead + (3, 3))
        g = self._fgz
        mag = _sqrt(wx * wx + wy * wy + wz * wz + self._fws2)
        cv, cc = self.friction_viscous, self.friction_coulomb
        # 1, om om', the weight g_b = C g, the friction moment, -om x (J om); u, qd, om qd', the cable's
        scalars = (wx * wx, wx * wy, wx * wz, wy * wy, wy * wz, wz * wz, g * c02, g * c12, g * c22,
                   -cv * wx - cc * wx / mag, -cv * wy - cc * wy / mag, -cv * wz - cc * wz / mag,
                   wz * p1 - wy * p2, wx * p2 - wz * p0, wy * p0 - wx * p1)
        s = self._features(lead, scalars, u, qd, _outer(om, qd), z[..., n:n_p], z[..., n_p + 3 + n :])
        d = _quat_rate((qw, qx, qy, qz), (wx, wy, wz))
        f = self._fitted_f(s, a)  # [g3, f_om, f_q, f_cl]
        if lead:
            return d, self._solve(C, JS[..., 6:], Y, f)
        w = self._solve_one(C, (j00, j01, j02, j11, j12, j22), Y, f)
        return (d, w) if w is not None else (d, self._wdot_as_batch_of_one(t, p, z, u))

    def _solve_one(self, C, J, Y, f):
        """:meth:`_solve` for one state, by the Cholesky factors of the whole mass matrix (one
        LAPACK call; the elimination's 3 x 3 products would cost more calls), ``J`` its upper
        triangle (6 floats); ``f`` is modified; None where the factorization fails."""
        n = self.n
        M, skP = self._cable_constants()["one"]
        M, skP = M.copy(), skP.copy()
        Psi_b = C @ self.cable_tip
        f[6 + n :] += f[:3] @ Psi_b  # f_c = Psi' g3 + f_cl
        j00, j01, j02, j11, j12, j22 = J
        M[:3, :3] = ((j00, j01, j02), (j01, j11, j12), (j02, j12, j22))
        M[:3, 3 : 3 + n] = Y[21 + 3 * n : 21 + 6 * n].reshape(3, n)  # H
        S0, S1, S2 = Y[21 + 6 * n : 24 + 6 * n].tolist()
        skP[:3] = ((0.0, -S2, S1), (S2, 0.0, -S0), (-S1, S0, 0.0))  # [skew(S); P']
        M[: 3 + n, 3 + n :] = skP @ Psi_b
        return _spd_solve(M, f[3:])

    def _solve(self, C, Sa, Y, f):
        """wdot of M wdot = f (``f`` = [g3, f_om, f_q, f_cl], see :meth:`_reference_terms`) at the
        attitude C, with ``Sa`` (the upper triangle of J - H Mqq^-1 H') and ``Y`` of
        :meth:`_fitted_mass`.

        M = [[J, H, A], [H', Mqq, Bq], [A', Bq', Mc]] with Mqq and Mc constant and the cable
        coupling [A; Bq] = [skew(S); P'] C T of rank 3: with psi = C T c (the cable tip's
        acceleration, 3), the modal and cable accelerations are eliminated, leaving (a, psi)."""
        n, n_p = self.n, self.n_p
        lead = f.shape[:-1]
        K = self._cable_constants()
        T = self.cable_tip
        Ct = C.swapaxes(-1, -2)
        r2 = f[..., 6 : 6 + n]
        r3 = f[..., 6 + n :] + _mv(Ct, f[..., :3]) @ T  # f_c = Psi' g3 + f_cl
        E = Y[..., 12:21].reshape(lead + (3, 3))  # skew(S) - H Mqq^-1 P'
        HM = Y[..., 21 : 21 + 3 * n].reshape(lead + (3, n))  # H Mqq^-1
        y2 = r2 @ K["Mi"]
        Py2 = y2 @ self.P.T
        Qc = C @ K["Q"] @ Ct  # C T Mc^-1 T' C'
        alpha = f[..., 3:6] - _mv(HM, r2)
        beta = _mv(C, r3 @ K["TMcT"]) - _mv(Qc, Py2)
        Ninv = _inv3(_EYE3 - Qc @ K["W"])  # N = I - Qc W
        X = Ninv @ Qc
        Et = E.swapaxes(-1, -2)
        Nb = _mv(Ninv, beta)
        w = np.empty(lead + (3 + n_p,))
        acc = w[..., :3]
        acc[...] = _solve3(Sa[..., _SYM9].reshape(lead + (3, 3)) - E @ X @ Et, alpha - _mv(E, Nb))
        Eta = _mv(Et, acc)
        psi = Nb - _mv(X, Eta)
        w[..., 3 : 3 + n] = y2 - _vm(acc, HM) - psi @ K["MiPT"].T
        v3 = Eta - psi @ K["W"] + Py2
        w[..., 3 + n :] = (r3 - _mv(Ct, v3) @ T) @ K["Mci"]
        return w

    def _mass_terms(self, Q):
        """[J, Sa = J - H Mqq^-1 H' (upper triangles), E = skew(S) - H Mqq^-1 P', H Mqq^-1, H, S]
        (see :meth:`NonlinearDynamics._mass_terms`)."""
        B, n, n_c = len(Q), self.n, self.n_c
        z = lambda k: np.zeros((B, k))  # noqa: E731
        _, J, H, S = self._reference_terms(np.concatenate([Q, z(n_c)], 1), z(3), z(n + n_c), z(5), z(3), z(3))
        HM = H @ self._modal_inverse()
        Sa = J - HM @ np.swapaxes(H, 1, 2)
        E = skew(S) - HM @ self.P.T
        return np.concatenate([J.reshape(-1, 9)[:, _UPPER3], Sa.reshape(-1, 9)[:, _UPPER3], E.reshape(-1, 9),
                               HM.reshape(-1, 3 * n), H.reshape(-1, 3 * n), S], 1)

    def _cable_constants(self):
        """The constant matrices of :meth:`_solve`'s elimination and :meth:`_solve_one`'s
        templates (made once, on first use)."""
        K = self.__dict__.get("_batch_K")
        if K is None:
            Mi = self._modal_inverse()
            Mci = np.linalg.inv(self.cable_mass)
            Mci = 0.5 * (Mci + Mci.T)
            T = self.cable_tip
            K = self._batch_K = {
                "Mi": Mi, "Mci": Mci, "W": self.P @ Mi @ self.P.T, "Q": T @ Mci @ T.T,
                "TMcT": np.ascontiguousarray((T @ Mci).T), "MiPT": Mi @ self.P.T,
                "one": (self.mass_matrix(np.eye(3), np.zeros(self.n_p)), np.concatenate([np.zeros((3, 3)), self.P.T])),
            }
        return K

    def energy(self, x):
        """Kinetic + strain + cable + gravitational potential energy (J, up to a constant)."""
        quat, zeta, w = self.split(x)
        C = dcm(quat)
        M = self.mass_matrix(C, zeta)
        q, ec, S, _ = self._blocks(C, zeta)
        g_b = C @ self.g_inertial
        return (
            0.5 * np.einsum("...i,...ij,...j->...", w, M, w)
            - (S * g_b).sum(-1)
            - q @ self.static_force
            + 0.5 * np.einsum("...i,ij,...j->...", q, self.K_eta, q)
            + 0.5 * np.einsum("...i,ij,...j->...", ec, self.cable_stiffness, ec)
        )

    def _linear_matrices(self):
        M0 = self.mass_matrix(np.eye(3), np.zeros(self.n_p))
        n, n_p = self.n, self.n_p
        Kz = np.zeros((3 + n_p, n_p))
        Kz[3 : 3 + n, :n] = self.K_eta
        Kz[3 + n :, n:] = self.cable_stiffness
        Dw = np.zeros((3 + n_p, 3 + n_p))
        Dw[3 : 3 + n, 3 : 3 + n] = self.D_eta
        Dw[3 + n :, 3 + n :] = self.cable_damping
        return M0, Kz, Dw

    @property
    def rigid_inertia(self):
        """Inertia of the (statically deflected) structure about the ball joint B."""
        return self.J0

    def static_deflection(self, C):
        """eta_s(C) = W^-2 (P' C g + f_s): the elastic coordinates at which the structure rests,
        held at attitude C under its weight (no command, no rates).

        At rest the modal equations reduce to ``K eta = P' g_b + f_s`` (the weight's modal force
        at the attitude, g_b = C g, plus the modal force ``static_force`` of the deflection that
        the modes are measured from, upright), exactly: the weight's modal force does not depend
        on eta, and the cable then hangs straight (eta_c = 0) with the shuttle moment holding
        the weight's moment about B.  eta_s(I) = 0: the modes are measured from the upright
        static deflection.
        """
        g_b = np.asarray(C, dtype=float) @ self.g_inertial
        return (g_b @ self.P + self.static_force) / self.omega_modes**2

    @property
    def static_deflection_map(self):
        """(n, 4): ``static_deflection_map @ [1, g_b]`` = eta_s for the body-axes weight per
        unit mass g_b (:meth:`static_deflection`, affine in g_b)."""
        w2 = self.omega_modes**2
        return np.concatenate([(self.static_force / w2)[:, None], self.P.T / w2[:, None]], axis=1)

    def rigid_gravity_torque(self, C):
        """Moment of the weight about B for the rigid structure at attitude C (body axes)."""
        g_b = np.asarray(C) @ self.g_inertial
        return cross(np.broadcast_to(self.S0, g_b.shape), g_b)

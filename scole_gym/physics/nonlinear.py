"""Hybrid nonlinear equations of motion: seed Eq. (18) (orbit) and Eq. (33) (laboratory).

Both are Lagrange's equations in quasi-coordinates (``shared/SCOLE.md`` section 4) for the
discretized, modally reduced structure, written with a singularity-free attitude (a quaternion)
instead of the seed's Euler angles.  They are obtained here by Kane's method on the mass points and
rotary inertias of :class:`~scole_gym.physics.structure.MassModel`, which is equivalent to
Lagrange's equations for the same kinetic energy and keeps the mass matrix M(q) *whole* (no
second-order terms in q are dropped from it), so that energy and angular momentum are conserved to
integration accuracy.  The Coriolis and centrifugal terms coupling the maneuver rate to q -- the
ones the seed argues must be kept in a minimum-time maneuver -- are all present.

State ``x = [quat (4), zeta (n_p), w (3 + n_p)]`` with generalized coordinates ``zeta`` and
generalized speeds ``w = [omega (body), zeta_dot]``:

* orbit: ``zeta = eta``, the n elastic modal coordinates;
* laboratory: ``zeta = [eta, eta_c]``, elastic modes and the cable's admissible-function
  coordinates (the seed's eta, Eq. 26) in the two lateral inertial directions.

Orbit: the orbital translation of the centre of mass is left out of the attitude problem (an
assumption of SCOLE.md section 3): the equations are written in the frame that translates with the
system c.m. (exact for the relative motion: the c.m. acceleration enters as a uniform inertial
force), so the velocity of the body origin O is ``v = (S x omega - P qdot)/m`` and the mass matrix
is the Schur complement of the translational block.  Gravity gradient acts on the rigid body and on
q (torque ``3 n^2 o x J o`` and force ``n^2 int Phi' (3 o o' - I) r dm``, o the unit vector from the
Earth's centre in body axes; circular orbit of rate n, o(0) = +z body so the mast points at the Earth,
the orbit velocity along inertial +x).

Laboratory: the equations are written about the ball joint B (the seed's Eq. 19-33 with e = O - B),
the cable's lower end moving with it; gravity is uniform, the cable a string whose stiffness is its
tension (``1/2 int T(s) w'(s)^2 ds``, T the weight hanging below s); ball-joint friction is an
external moment ``-c_v w - M_c w / sqrt(|w|^2 + w_s^2)`` (viscous plus smoothed Coulomb; the cable
end's own small rotation is neglected in the relative rate).

Inputs ``u = [Mx, My, Mz, Fx, Fy]``: shuttle moments (N m) and reflector forces (N) at the
reflector c.m., all in body axes.

Every function here is written for batched arrays (a leading axis) and is analytic, so that
complex-step differentiation gives its exact Jacobian (used by the perturbation model).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla
from scipy.linalg import lapack as _lapack

from .rotation import cross, dcm, quat_derivative, skew

__all__ = ["NonlinearDynamics", "OrbitDynamics", "LabDynamics"]

_EYE3 = np.eye(3)


def _sk(v):
    """Skew matrix of one 3-vector (np.cross on single vectors costs ~30 us in numpy 2)."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _spd_solve(M, rhs):
    """Solve with the symmetric positive-definite mass matrix (Cholesky, LAPACK dposv)."""
    _, x, info = _lapack.dposv(M, rhs)
    if info != 0:
        raise np.linalg.LinAlgError(f"mass matrix is not positive definite (dposv info={info})")
    return x


def _tr(a):
    return a[..., 0, 0] + a[..., 1, 1] + a[..., 2, 2]


class NonlinearDynamics:
    """Common machinery: tensors of the reduced structure, the state layout, integration."""

    n_u = 5

    def __init__(self, mass_model, n_modes, frequencies_rad, damping_ratio, u_max):
        mm = mass_model
        self.n = n_modes
        self.m = mm.total_mass
        self.S0 = mm.first_moment
        self.J0 = mm.inertia
        self.P = mm.P
        self.H0 = mm.H0
        self.H_rot = mm.H_rot
        self.Mqq = mm.mass_matrix_qq
        W = mm.W
        self.E = mm.E
        self._W = W
        # G_c[i, l] = -2 sum_ab eps_abc W[a,i,b,l]:  Coriolis 2 int Phi' skew(w) Phi dm = sum_c w_c G_c
        eps = np.zeros((3, 3, 3))
        for a, b, c in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
            eps[a, b, c], eps[b, a, c] = 1.0, -1.0
        self._Gc = -2.0 * np.einsum("abc,aibl->cil", eps, W)
        self.refl_phi = mm.reflector_phi
        self.refl_pos = mm.reflector_position
        # flattened forms for the single-state fast path (one matrix product per tensor)
        n = n_modes
        self._Wr = W.transpose(1, 0, 2, 3).reshape(n, 9 * n)  # q @ Wr -> Wq (3,3,n)
        self._Er = self.E.reshape(n, 9)
        H1t = np.einsum("abc,bicl->ial", eps, W)  # H1 = sum_i q_i H1t[i]
        self._H1r = H1t.reshape(n, 3 * n)
        Jl = np.empty((n, 3, 3))
        for i in range(n):
            Jl[i] = 2.0 * np.trace(self.E[i]) * np.eye(3) - (self.E[i] + self.E[i].T)
        self._Jlr = Jl.reshape(n, 9)
        self._Gcr = self._Gc.reshape(3, n * n)
        self._Mr_qq = self.Mqq - self.P.T @ self.P / self.m
        self.omega_modes = np.asarray(frequencies_rad, float)
        self.K_eta = np.diag(self.omega_modes**2)
        self.D_eta = np.diag(2.0 * damping_ratio * self.omega_modes)
        self.u_max = np.asarray(u_max, float)

    # ---- layout ---------------------------------------------------------------------------
    @property
    def n_p(self) -> int:
        """Number of generalized coordinates zeta."""
        raise NotImplementedError

    @property
    def n_x(self) -> int:
        return 4 + self.n_p + 3 + self.n_p

    def split(self, x):
        n_p = self.n_p
        return x[..., :4], x[..., 4 : 4 + n_p], x[..., 4 + n_p :]

    def rest_state(self, quat=None):
        x = np.zeros(self.n_x)
        x[0] = 1.0
        if quat is not None:
            x[:4] = quat
        return x

    # ---- kinematic pieces shared by both configurations -----------------------------------
    def _structure_terms(self, q, qd, om):
        """M(q) blocks and the inertial bias terms of the mass points, batched.

        Returns S, J, H, Ntr terms etc. for positions about the tensors' origin.
        """
        W, E = self._W, self.E
        S = self.S0 + q @ self.P.T
        Wq = np.einsum("bicl,...i->...bcl", W, q)  # sum_i q_i W[b,i,c,l]
        Eq = np.einsum("iab,...i->...ab", E, q)
        Q2 = Wq @ q[..., None, :, None]
        Q2 = Q2[..., 0]  # (...,3,3): sum m (Phi q)(Phi q)'
        J = (
            self.J0
            + (2.0 * _tr(Eq))[..., None, None] * _EYE3
            - (Eq + np.swapaxes(Eq, -1, -2))
            + _tr(Q2)[..., None, None] * _EYE3
            - Q2
        )
        H1 = np.stack(
            [Wq[..., 1, 2, :] - Wq[..., 2, 1, :], Wq[..., 2, 0, :] - Wq[..., 0, 2, :], Wq[..., 0, 1, :] - Wq[..., 1, 0, :]],
            axis=-2,
        )
        H = self.H0 + H1
        # N = sum m (Phi qd) r' : bias of the rotational Coriolis term
        Eqd = np.einsum("iab,...i->...ab", E, qd)
        Nq = np.swapaxes((Wq @ qd[..., None, :, None])[..., 0], -1, -2)
        N = Eqd + Nq
        Pqd = qd @ self.P.T
        b_om_inert = (
            cross(om, (J @ om[..., None])[..., 0])
            + 2.0 * (om * _tr(N)[..., None] - (N @ om[..., None])[..., 0])
            + cross(om, qd @ self.H_rot.T)
        )
        X = om[..., :, None] * om[..., None, :] - (om * om).sum(-1)[..., None, None] * _EYE3
        b_q_inert = self._phiT_X_r(X, Wq) + np.einsum("...c,cil,...l->...i", om, self._Gc, qd)
        return S, J, H, Wq, Pqd, b_om_inert, b_q_inert

    def _single_terms(self, q, qd, om):
        """Unbatched version of :meth:`_structure_terms` (fast path for one state)."""
        n = self.n
        Om = np.array([[0.0, -om[2], om[1]], [om[2], 0.0, -om[0]], [-om[1], om[0], 0.0]])
        S = self.S0 + self.P @ q
        Wq = (q @ self._Wr).reshape(9, n)
        Q2 = (Wq @ q).reshape(3, 3)
        J = self.J0 + (q @ self._Jlr).reshape(3, 3) + (Q2[0, 0] + Q2[1, 1] + Q2[2, 2]) * _EYE3 - Q2
        H = self.H0 + (q @ self._H1r).reshape(3, n)
        N = (qd @ self._Er).reshape(3, 3) + (Wq @ qd).reshape(3, 3).T
        Pqd = self.P @ qd
        b_om = Om @ (J @ om + self.H_rot @ qd) + 2.0 * (om * (N[0, 0] + N[1, 1] + N[2, 2]) - N @ om)
        X = Om @ Om
        b_q = self._Er @ X.ravel() + X.T.ravel() @ Wq + (om @ self._Gcr).reshape(n, n) @ qd
        return Om, S, J, H, Wq, Pqd, b_om, b_q

    def _phiT_X_r(self, X, Wq):
        """sum_j m_j Phi_j' X r_j for a (batched) 3x3 X, with r_j = a_j + Phi_j q."""
        return np.einsum("iab,...ab->...i", self.E, X) + np.einsum("...ab,...bai->...i", X, Wq)

    # ---- public API ------------------------------------------------------------------------
    def accelerations(self, C, zeta, w, u, t):
        raise NotImplementedError

    def rhs(self, t, x, u):
        """dx/dt of the full nonlinear state (batched over leading axes)."""
        if x.ndim == 1 and not np.iscomplexobj(x):
            return self._rhs_single(t, x, u)
        quat, zeta, w = self.split(x)
        C = dcm(quat)
        wdot = self.accelerations(C, zeta, w, u, t)
        return np.concatenate([quat_derivative(quat, w[..., :3]), w[..., 3:], wdot], axis=-1)

    def _rhs_single(self, t, x, u):
        n_p = self.n_p
        qw, qx, qy, qz = x[0], x[1], x[2], x[3]
        C = np.array(
            [
                [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy + qw * qz), 2 * (qx * qz - qw * qy)],
                [2 * (qx * qy - qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz + qw * qx)],
                [2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx * qx + qy * qy)],
            ]
        )
        w = x[4 + n_p :]
        wx, wy, wz = w[0], w[1], w[2]
        out = np.empty_like(x)
        out[0] = 0.5 * (-qx * wx - qy * wy - qz * wz)
        out[1] = 0.5 * (qw * wx + qy * wz - qz * wy)
        out[2] = 0.5 * (qw * wy - qx * wz + qz * wx)
        out[3] = 0.5 * (qw * wz + qx * wy - qy * wx)
        out[4 : 4 + n_p] = w[3:]
        out[4 + n_p :] = self._accelerations_single(C, x[4 : 4 + n_p], w, u, t)
        return out

    def elastic_coordinates(self, zeta):
        return zeta[..., : self.n]

    def elastic_energy(self, eta, eta_dot):
        """Kinetic plus strain energy of the elastic motion (J): sum 1/2 (eta_dot^2 + w^2 eta^2)."""
        return 0.5 * np.sum(eta_dot**2 + (self.omega_modes**2) * eta**2, axis=-1)

    def los_body(self, eta):
        """Vector from the feed (mast root) to the reflector c.m., body axes (m)."""
        return self.los_base + eta @ self.los_phi.T

    # ---- integration -------------------------------------------------------------------
    def _linear_part(self):
        """Constant linear part L of the (zeta, w) dynamics for the Lawson integrator."""
        n_p = self.n_p
        M0, Kz, Dw = self._linear_matrices()
        L = np.zeros((2 * n_p + 3, 2 * n_p + 3))
        L[:n_p, n_p + 3 :] = np.eye(n_p)
        L[n_p:, :n_p] = -np.linalg.solve(M0, Kz)
        L[n_p:, n_p:] = -np.linalg.solve(M0, Dw)
        return L

    def integrator(self, dt, n_substeps=1, breakpoints=()):
        """A :class:`LawsonRK4` stepping over control intervals of ``dt``."""
        return LawsonRK4(self, dt, n_substeps, breakpoints)


class LawsonRK4:
    """Integrating-factor (Lawson) RK4 for x' = L x + N(x, t).

    The stiff, constant linear part L (elastic and cable stiffness and damping at rest) is
    integrated exactly through exp(L h); RK4 is applied to the slow remainder (gyroscopic,
    centrifugal, gravity and attitude terms), so the step is not limited by the highest retained
    mode.  Substeps never straddle a ``breakpoint`` (a jump of a continuous reference command,
    such as the bang-bang switch), which keeps the scheme fourth order.  The quaternion is
    renormalized after each step.
    """

    def __init__(self, dyn, dt, n_substeps=1, breakpoints=()):
        self.dyn = dyn
        self.dt = float(dt)
        self.n_substeps = int(n_substeps)
        self.breakpoints = np.sort(np.asarray(breakpoints, float))
        self._L = dyn._linear_part()
        self._expm_cache = {}

    def _exps(self, h):
        key = round(h, 15)
        if key not in self._expm_cache:
            if len(self._expm_cache) > 64:
                self._expm_cache.clear()
            E_half = sla.expm(self._L * (h / 2))
            self._expm_cache[key] = (E_half.T.copy(), (E_half @ E_half).T.copy())
        return self._expm_cache[key]

    def _N(self, t, x, u):
        f = self.dyn.rhs(t, x, u)
        f[..., 4:] -= x[..., 4:] @ self._L.T
        return f

    def _substep(self, t, x, h, ufun):
        EhT, EfT = self._exps(h)

        def ap(ET, y):
            out = y.copy()
            out[..., 4:] = y[..., 4:] @ ET
            return out

        k1 = self._N(t, x, ufun(t))
        k2 = self._N(t + h / 2, ap(EhT, x + 0.5 * h * k1), ufun(t + h / 2))
        k3 = self._N(t + h / 2, ap(EhT, x) + 0.5 * h * k2, ufun(t + h / 2))
        k4 = self._N(t + h, ap(EfT, x) + h * ap(EhT, k3), ufun(t + h))
        x = ap(EfT, x) + (h / 6) * (ap(EfT, k1) + 2 * ap(EhT, k2 + k3) + k4)
        x[..., :4] /= np.sqrt(np.sum(x[..., :4] ** 2, axis=-1, keepdims=True))
        return x

    def step(self, t, x, u):
        """Advance x (batched allowed) from t over dt with u held constant (zero-order hold).

        ``u`` may also be a callable ``u(t)`` (a continuous reference command plus a held
        feedback); it is evaluated at the RK stages, just inside each piece between breakpoints.
        """
        t = float(t)
        if callable(u):
            ufun = u
        else:
            ufun = lambda _t: u  # noqa: E731
        a, b = t, t + self.dt
        bp = self.breakpoints
        inside = bp[(bp > a + 1e-12) & (bp < b - 1e-12)] if bp.size else bp
        cuts = [a, *inside.tolist(), b]
        for lo, hi in zip(cuts[:-1], cuts[1:]):
            h = (hi - lo) / self.n_substeps
            eps = 1e-12 * max(1.0, abs(hi))
            # evaluate a piecewise command on the piece's own side of a breakpoint
            pf = (lambda _t, lo=lo, hi=hi, eps=eps: ufun(min(max(_t, lo + eps), hi - eps))) if callable(u) else ufun
            for j in range(self.n_substeps):
                x = self._substep(lo + j * h, x, h, pf)
        return x


class OrbitDynamics(NonlinearDynamics):
    """Seed Eq. (18): the SCOLE structure in a circular orbit (see the module docstring)."""

    def __init__(self, mass_model, n_modes, frequencies_rad, damping_ratio, u_max, orbit_rate, gravity_gradient=True):
        super().__init__(mass_model, n_modes, frequencies_rad, damping_ratio, u_max)
        self.orbit_rate = float(orbit_rate)
        self.gravity_gradient = bool(gravity_gradient)
        # the feed is the body origin (mast root = shuttle c.m.)
        self.los_base = self.refl_pos.copy()
        self.los_phi = self.refl_phi.copy()
        self._M_buffer = np.zeros((3 + self.n, 3 + self.n))
        self._M_buffer[3:, 3:] = self._Mr_qq
        self._f_buffer = np.zeros(3 + self.n)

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
        q, om, qd = zeta, w[..., :3], w[..., 3:]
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
            o = (C @ self.orbit_direction_inertial(t)[..., None])[..., 0]
            f_om = f_om + 3.0 * n2 * cross(o, (Jc @ o[..., None])[..., 0])
            X = 3.0 * o[..., :, None] * o[..., None, :] - _EYE3
            f_q = f_q + n2 * (self._phiT_X_r(X, Wq) - ((X @ S[..., None])[..., 0] @ P) / m)
        Hr = H - sk @ P / m
        Mr = self.Mqq - P.T @ P / m
        Mfull = np.concatenate(
            [
                np.concatenate([Jc, Hr], axis=-1),
                np.concatenate([np.swapaxes(Hr, -1, -2), np.broadcast_to(Mr, Hr.shape[:-2] + Mr.shape)], axis=-1),
            ],
            axis=-2,
        )
        rhs = np.concatenate([f_om, f_q], axis=-1)
        return np.linalg.solve(Mfull, rhs[..., None])[..., 0]

    def _accelerations_single(self, C, q, w, u, t):
        om, qd = w[:3], w[3:]
        m, P = self.m, self.P
        Om, S, J, H, Wq, Pqd, b_om, b_q = self._single_terms(q, qd, om)
        sk = _sk(S)
        v = (sk @ om - Pqd) / m
        om_x_v = Om @ v
        b_v = m * om_x_v + Om @ (Om @ S) + 2.0 * (Om @ Pqd)
        b_om = b_om + sk @ om_x_v
        b_q = b_q + om_x_v @ P
        F = np.array([u[3], u[4], 0.0])
        r_R = self.refl_pos + self.refl_phi @ q
        f_om = u[:3] + _sk(r_R - S / m) @ F - b_om + (sk @ b_v) / m
        f_q = (F @ (self.refl_phi - P / m)) - self.omega_modes**2 * q - self.D_eta @ qd - b_q + (b_v @ P) / m
        Jc = J + (sk @ sk) / m
        if self.gravity_gradient:
            n2 = self.orbit_rate**2
            nt = self.orbit_rate * t
            o = C @ np.array([np.sin(nt), 0.0, np.cos(nt)])
            f_om = f_om + 3.0 * n2 * (_sk(o) @ (Jc @ o))
            X = 3.0 * np.outer(o, o) - _EYE3
            f_q = f_q + n2 * (self._Er @ X.ravel() + X.T.ravel() @ Wq - ((X @ S) @ P) / m)
        Hr = H - (sk @ P) / m
        M = self._M_buffer
        M[:3, :3] = Jc
        M[:3, 3:] = Hr
        M[3:, :3] = Hr.T
        rhs = self._f_buffer
        rhs[:3] = f_om
        rhs[3:] = f_q
        return _spd_solve(M, rhs)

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


class LabDynamics(NonlinearDynamics):
    """Seed Eq. (33): the laboratory article hanging from a cable (see the module docstring)."""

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
        self.cable_mass = np.asarray(cable_mass, float)  # M_C of seed Eq. 27a, structure mass at the end included
        self.cable_stiffness = np.asarray(cable_stiffness, float)
        self.cable_damping = np.asarray(cable_damping, float)
        self.cable_tip = np.asarray(cable_tip, float)  # (3, n_c): displacement of B, inertial axes
        self.n_c = self.cable_tip.shape[1]
        self.friction_viscous = float(friction_viscous)
        self.friction_coulomb = float(friction_coulomb)
        self.friction_smoothing_rate = float(friction_smoothing_rate)
        n = self.n
        self._M_buffer = np.zeros((3 + self.n_p, 3 + self.n_p))
        self._M_buffer[3 : 3 + n, 3 : 3 + n] = self.Mqq
        self._M_buffer[3 + n :, 3 + n :] = self.cable_mass
        self._f_buffer = np.zeros(3 + self.n_p)

    @property
    def n_p(self):
        return self.n + self.n_c

    harmonic_rate = None  # autonomous: no explicit time dependence
    default_magnus_substeps = 4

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
        if zeta.ndim == 1 and not np.iscomplexobj(zeta) and not np.iscomplexobj(w) and not np.iscomplexobj(C):
            return self._accelerations_single(C, zeta, w, u, t)
        n = self.n
        q, ec, S, Psi_b = self._blocks(C, zeta)
        om, qd, ecd = w[..., :3], w[..., 3 : 3 + n], w[..., 3 + n :]
        S_, J, H, Wq, Pqd, b_om, b_q = self._structure_terms(q, qd, om)
        b_c = (np.swapaxes(Psi_b, -1, -2) @ (cross(om, cross(om, S)) + 2.0 * cross(om, Pqd))[..., None])[..., 0]
        g_b = (C @ self.g_inertial)
        Mc, F = u[..., :3], np.concatenate([u[..., 3:5], np.zeros_like(u[..., :1])], axis=-1)
        r_R = self.refl_pos + q @ self.refl_phi.T
        f_om = Mc + cross(r_R, F) + cross(S, g_b) + self.friction_moment(om) - b_om
        f_q = F @ self.refl_phi + g_b @ self.P + self.static_force - q @ self.K_eta.T - qd @ self.D_eta.T - b_q
        f_c = (
            (np.swapaxes(Psi_b, -1, -2) @ F[..., None])[..., 0]
            - ec @ self.cable_stiffness.T
            - ecd @ self.cable_damping.T
            - b_c
        )
        M = self._mass(J, H, S, Psi_b)
        rhs = np.concatenate([f_om, f_q, f_c], axis=-1)
        return np.linalg.solve(M, rhs[..., None])[..., 0]

    def _accelerations_single(self, C, zeta, w, u, t):
        n = self.n
        q, ec = zeta[:n], zeta[n:]
        om, qd, ecd = w[:3], w[3 : 3 + n], w[3 + n :]
        Om, S, J, H, Wq, Pqd, b_om, b_q = self._single_terms(q, qd, om)
        Psi_b = C @ self.cable_tip
        b_c = (Om @ (Om @ S) + 2.0 * (Om @ Pqd)) @ Psi_b
        g_b = C @ self.g_inertial
        F = np.array([u[3], u[4], 0.0])
        r_R = self.refl_pos + self.refl_phi @ q
        mag = np.sqrt(om @ om + self.friction_smoothing_rate**2)
        sk = _sk(S)
        f_om = u[:3] + _sk(r_R) @ F + sk @ g_b - (self.friction_viscous + self.friction_coulomb / mag) * om - b_om
        f_q = F @ self.refl_phi + g_b @ self.P + self.static_force - self.omega_modes**2 * q - self.D_eta @ qd - b_q
        f_c = F @ Psi_b - self.cable_stiffness @ ec - self.cable_damping @ ecd - b_c
        A = sk @ Psi_b
        Bq = self.P.T @ Psi_b
        M = self._M_buffer
        M[:3, :3] = J
        M[:3, 3 : 3 + n] = H
        M[3 : 3 + n, :3] = H.T
        M[:3, 3 + n :] = A
        M[3 + n :, :3] = A.T
        M[3 : 3 + n, 3 + n :] = Bq
        M[3 + n :, 3 : 3 + n] = Bq.T
        rhs = self._f_buffer
        rhs[:3] = f_om
        rhs[3 : 3 + n] = f_q
        rhs[3 + n :] = f_c
        return _spd_solve(M, rhs)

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

    def rigid_gravity_torque(self, C):
        """Moment of the weight about B for the rigid structure at attitude C (body axes)."""
        g_b = np.asarray(C) @ self.g_inertial
        return cross(np.broadcast_to(self.S0, g_b.shape), g_b)

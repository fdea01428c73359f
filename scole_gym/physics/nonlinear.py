"""Hybrid nonlinear equations of motion: Eq. (18) (orbit) and Eq. (33) (laboratory) of
Meirovitch, Quinn and Norris (1984).

Both are Lagrange's equations in quasi-coordinates (``docs/scole.md`` section 3) for the
discretized, modally reduced structure, with a quaternion attitude, obtained by Kane's method on
the mass points and rotary inertias of :class:`~scole_gym.physics.structure.MassModel`; the mass
matrix M(q) is kept whole, so energy and angular momentum are conserved to integration accuracy.

State ``x = [quat (4), zeta (n_p), w (3 + n_p)]``, ``w = [omega (body), zeta_dot]``; orbit
``zeta = eta`` (the elastic modal coordinates), laboratory ``zeta = [eta, eta_c]`` (plus the cable's
coordinates).  Inputs ``u = [Mx, My, Mz, Fx, Fy]``: shuttle moments (N m) and reflector forces (N)
at the reflector c.m., all in body axes.  Every function is batched (a leading axis) and analytic,
so complex-step differentiation gives its exact Jacobian.  The frames, gravity, cable and friction
models: ``docs/physics.md``.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla
from scipy.linalg import lapack as _lapack

from ..pickling import RebindsViews
from ..validation import check_positive
from .rotation import cross, dcm, quat_derivative, skew

__all__ = ["NonlinearDynamics", "OrbitDynamics", "LabDynamics", "LawsonRK4", "BatchedLawsonRK4"]

_EYE3 = np.eye(3)


def _spd_solve(M, rhs):
    """Solve with the symmetric positive-definite mass matrix (Cholesky, LAPACK dposv)."""
    _, x, info = _lapack.dposv(M, rhs)
    if info != 0:
        raise np.linalg.LinAlgError(f"mass matrix is not positive definite (dposv info={info})")
    return x


def _tr(a):
    return a[..., 0, 0] + a[..., 1, 1] + a[..., 2, 2]


_R1, _R2 = np.array([1, 2, 0]), np.array([2, 0, 1])
# the 10 products p_i p_j (i <= j) of a quaternion [w, x, y, z], and the entries of C (the
# inertial-to-body rotation, row-major) as 1 on the diagonal plus a combination of them
_QI, _QJ = np.triu_indices(4)
_QPAIR = {(int(i), int(j)): k for k, (i, j) in enumerate(zip(_QI, _QJ))}


def _dcm_map():
    M = np.zeros((10, 9))
    w, x, y, z = 0, 1, 2, 3
    rows = [  # C[r] = sum coef * p_i p_j (plus 1 on the diagonal)
        {(y, y): -2, (z, z): -2}, {(x, y): 2, (w, z): 2}, {(x, z): 2, (w, y): -2},
        {(x, y): 2, (w, z): -2}, {(x, x): -2, (z, z): -2}, {(y, z): 2, (w, x): 2},
        {(x, z): 2, (w, y): 2}, {(y, z): 2, (w, x): -2}, {(x, x): -2, (y, y): -2},
    ]
    for r, terms in enumerate(rows):
        for (i, j), c in terms.items():
            M[_QPAIR[(min(i, j), max(i, j))], r] = c
    return M


_DCM_MAP = _dcm_map()
_DCM_ONE = np.array([1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0])
# dq/dt = 1/2 q (x) [0, om]: (q_i om_a) (12,) -> qdot (4,)
_QDOT_MAP = np.zeros((12, 4))
for (_r, _i, _a, _c) in ((0, 1, 0, -1), (0, 2, 1, -1), (0, 3, 2, -1), (1, 0, 0, 1), (1, 2, 2, 1), (1, 3, 1, -1),
                         (2, 0, 1, 1), (2, 1, 2, -1), (2, 3, 0, 1), (3, 0, 2, 1), (3, 1, 1, 1), (3, 2, 0, -1)):
    _QDOT_MAP[3 * _i + _a, _r] = 0.5 * _c
del _r, _i, _a, _c


_ORBIT_COLS = np.array([0, 3, 6, 2, 5, 8])  # C[:, 0] and C[:, 2] of the row-major C
_UPPER3 = np.array([0, 1, 2, 4, 5, 8])  # the upper triangle of a row-major 3 x 3
_SYM9 = np.array([0, 1, 2, 1, 3, 4, 2, 4, 5])  # the row-major 3 x 3 of its upper triangle
_SYM6_I = np.array([0, 0, 0, 1, 1, 2, 3, 3, 3, 4, 4, 5])
_SYM6_J = np.array([0, 1, 2, 1, 2, 2, 3, 4, 5, 4, 5, 5])


def _adjugate3(M):
    """The adjugate (B, 3, 3) and determinant (B,) of 3 x 3 matrices M (B, 3, 3): M^-1 = adj / det."""
    r1, r2 = M[:, _R1], M[:, _R2]  # rows i+1, i+2 for each row i
    cof = r1[:, :, _R1] * r2[:, :, _R2] - r1[:, :, _R2] * r2[:, :, _R1]  # cof[i] = row_{i+1} x row_{i+2}
    det = np.einsum("bj,bj->b", M[:, 0], cof[:, 0])
    return np.swapaxes(cof, 1, 2), det


def _solve3(S, r):
    """x (B, 3) of S x = r for 3 x 3 matrices S (B, 3, 3), by the adjugate."""
    adj, det = _adjugate3(S)
    return np.einsum("bij,bj->bi", adj, r) / det[:, None]


class NonlinearDynamics(RebindsViews):
    """Common machinery: tensors of the reduced structure, the state layout, integration."""

    n_u = 5
    #: the environments' longest Lawson-RK4 substep (s): 2 substeps per 0.05 s control interval
    max_lawson_substep_s = 0.025

    def lawson_substeps(self, dt):
        """The Lawson-RK4 substeps the environments take per control interval of ``dt`` (s): the
        fewest that keep each within :attr:`max_lawson_substep_s`, so that the integration error
        does not grow with the control interval (2 at the orbit's 0.05 s, 20 at 0.5 s)."""
        dt = check_positive("dt", dt)
        return max(1, math.ceil(dt / self.max_lawson_substep_s - 1e-9))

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
        d, wdot = self._fast_parts(t, x[:4].tolist(), x[4:], u)
        out = np.empty_like(x)
        out[:4] = d
        out[4 : 4 + n_p] = x[7 + n_p :]
        out[4 + n_p :] = wdot
        return out

    # ---- single-state fast path -------------------------------------------------------------
    #
    # For one real state the equations are evaluated from coefficients fitted once (in
    # ``_fast_setup``) to the batched formulas above; being polynomials, the fit is exact to
    # rounding.  With a = [1, q]:
    #
    # * the rotational inertia (Jc in orbit, J in the laboratory) is the only part of M(zeta)
    #   and of the right-hand side f (of M wdot = f) that is of second order in q; it is
    #   evaluated as c0 + L q + (A q) q and enters f through -om x (J om) (+ 3 n^2 o x (Jc o));
    # * the rest of f is bilinear, f = sum_kj G[k, r, j] sigma_k a_j, in a and a feature
    #   vector sigma of the other variables (om om', o o', u, zeta_dot, om zeta_dot', ...),
    #   evaluated as one vector-matrix product (sigma @ G) followed by one with a.
    #
    # Only the upper triangle of the mass-matrix buffer is kept current (dposv reads that one).

    @staticmethod
    def _fit_in_q(fun, n):
        """(c0, lin, quad) of a function at most quadratic in q: fun(Q (B, n)) -> (B, K)."""
        eye = np.eye(n)
        iu, ju = np.triu_indices(n, 1)
        F = fun(np.concatenate([np.zeros((1, n)), eye, -eye, eye[iu] + eye[ju]]))
        f0, fp, fm = F[0], F[1 : 1 + n], F[1 + n : 1 + 2 * n]
        quad = np.zeros((n, n, F.shape[1]))
        quad[np.arange(n), np.arange(n)] = 0.5 * (fp + fm) - f0
        off = 0.5 * (F[1 + 2 * n :] - fp[iu] - fp[ju] + f0)
        quad[iu, ju] = off
        quad[ju, iu] = off
        return f0, 0.5 * (fp - fm), quad

    def _fit_mass(self, fun, n_quad):
        """Fit fun(Q) -> (B, K), whose first n_quad outputs may be quadratic in q, the rest linear.

        ``self._fGm @ a`` is then [constant + linear part (K), quadratic part (n_quad, n) @ q].
        """
        n = self.n
        c0, lin, quad = self._fit_in_q(fun, n)
        Gq = np.zeros((n_quad, n, n + 1))
        Gq[:, :, 1:] = quad[:, :, :n_quad].transpose(2, 0, 1)
        self._fK = len(c0)
        lin_part = np.concatenate([c0[:, None], lin.T], axis=1)
        self._fGm = np.ascontiguousarray(np.concatenate([lin_part, Gq.reshape(-1, n + 1)]))

    @staticmethod
    def _sym3(v):
        """[v0 v0, v0 v1, v0 v2, v1 v1, v1 v2, v2 v2] (batched)."""
        v0, v1, v2 = v[..., 0], v[..., 1], v[..., 2]
        return np.stack([v0 * v0, v0 * v1, v0 * v2, v1 * v1, v1 * v2, v2 * v2], axis=-1)

    def _fit_rhs(self, f_lin, sigma, n_py, n_a, quad_rows):
        """Fit the bilinear part of f.

        ``f_lin(Q)`` -> (n_s, n+1, R): f less its second-order (inertia) terms at the n_s feature
        points and at q in Q = [0, e_1, ..., e_n]; ``sigma`` (n_s, n_s): the feature vectors at the
        points, the first ``n_py`` of them the ones built from Python floats (paired with a for
        every row), the others array features, paired with a for the first ``n_a`` rows of f and
        with 1 for the rest.  ``quad_rows``: the rows of f receiving the three inertia terms,
        which are appended to the Python features.
        """
        n = self.n
        F = f_lin(np.concatenate([np.zeros((1, n)), np.eye(n)]))
        F[:, 1:] -= F[:, :1]
        n_s, _, R = F.shape
        T = np.linalg.solve(sigma, F.reshape(n_s, -1)).reshape(n_s, n + 1, R).transpose(0, 2, 1)
        T[n_py:, n_a:, 1:] = 0.0  # structurally zero (exactly so in exact arithmetic)
        Tq = np.zeros((3, R, n + 1))
        Tq[np.arange(3), quad_rows, 0] = 1.0
        G = np.concatenate([T[:n_py], Tq, T[n_py:]])
        self._fR, self._fn_py, self._fn_a = R, n_py + 3, n_a
        # one product with all of sigma, or (for many modes, where most of that matrix would be
        # the zeros above) one with the Python features and one with the array features
        self._fsplit = (n_s - n_py) * (R - n_a) * n > 40000
        if self._fsplit:
            self._fG = np.ascontiguousarray(G[: n_py + 3].reshape(n_py + 3, -1))
            A = G[n_py + 3 :]
            self._fG1 = np.ascontiguousarray(np.concatenate([A[:, :n_a].reshape(len(A), -1), A[:, n_a:, 0]], axis=1))
        else:
            self._fG = np.ascontiguousarray(G.reshape(n_s + 3, -1))
        self._fa = np.ones(n + 1)
        self._fs = np.zeros(n_s + 3)

    def _fast_f(self):
        """f (R,) from the feature vector self._fs and a = self._fa."""
        s, a, n1 = self._fs, self._fa, self.n + 1
        if not self._fsplit:
            return (s @ self._fG).reshape(self._fR, n1) @ a
        n_py, n_a = self._fn_py, self._fn_a
        f = (s[:n_py] @ self._fG).reshape(self._fR, n1) @ a
        z = s[n_py:] @ self._fG1
        f[:n_a] += z[: n_a * n1].reshape(n_a, n1) @ a
        f[n_a:] += z[n_a * n1 :]
        return f

    @staticmethod
    def _fast_qdot(p, om):
        qw, qx, qy, qz = p
        wx, wy, wz = om
        return (
            0.5 * (-qx * wx - qy * wy - qz * wz),
            0.5 * (qw * wx + qy * wz - qz * wy),
            0.5 * (qw * wy - qx * wz + qz * wx),
            0.5 * (qw * wz + qx * wy - qy * wx),
        )

    def _fast_parts(self, t, p, z, u):
        """(quaternion rate (4 floats), wdot) for quaternion p (4 floats) and z = x[4:]."""
        raise NotImplementedError

    # ---- many-state path: the fitted equations of the fast path, batched ----------------------
    def batch_parts(self, t, p, z, u):
        """(quaternion rate (B, 4), wdot (B, 3 + n_p)) of B states at once: the single-state fast
        path's fitted equations (:meth:`_fast_parts`) over a leading batch axis.

        ``t`` (B,) the times (s), ``p`` (B, 4) the quaternions, ``z`` (B, 2 n_p + 3) the rest of
        each state (``x[:, 4:]``), ``u`` (B, 5) the inputs.  The mass matrix is solved by
        eliminating the modal accelerations (its modal block is constant) and, in the laboratory,
        the cable's, with the Schur complements fitted in q beside the inertia
        (:meth:`_batch_mass`): a 3 x 3 solve per state.  Equal to :meth:`rhs` to rounding (a
        test compares them); what :class:`BatchedLawsonRK4` evaluates at its stages.
        """
        raise NotImplementedError

    def _batch_mass(self, q):
        """(a = [1, q] (B, n + 1), Y = a @ G' (B, K + 12 n), the first 12 outputs (B, 12), K) of
        :meth:`_batch_mass_terms` fitted in q as the fast path fits its mass matrix
        (:meth:`_fit_mass`): Y holds the K outputs' constant and linear parts and the
        coefficients (12, n) of the first 12's quadratic parts (the fit made once, on first use)."""
        B, n = q.shape
        fit = self.__dict__.get("_batch_M")
        if fit is None:
            c0, lin, quad = self._fit_in_q(self._batch_mass_terms, n)
            Gq = np.zeros((12, n, n + 1))
            Gq[:, :, 1:] = quad[:, :, :12].transpose(2, 0, 1)
            G = np.concatenate([np.concatenate([c0[:, None], lin.T], axis=1), Gq.reshape(-1, n + 1)])
            fit = self._batch_M = (np.ascontiguousarray(G.T), len(c0))
        GmT, K = fit
        a = np.empty((B, n + 1))
        a[:, 0] = 1.0
        a[:, 1:] = q
        Y = a @ GmT
        return a, Y, Y[:, :12] + (Y[:, K:].reshape(B, 12, n) @ q[:, :, None])[:, :, 0], K

    def _batch_mass_terms(self, Q):
        """The mass matrix's terms :meth:`batch_parts` reads, (B, K) at modal coordinates Q (B,
        n): the upper triangles of the rotational inertia and of its Schur complement (the
        first 12, quadratic in q), then terms linear in q."""
        raise NotImplementedError

    def _batch_f(self, s, a):
        """f (B, R) from the feature vectors s (B, n_s + 3) and a = [1, q] (B, n + 1): :meth:`_fast_f` batched.

        f = s G[:, :, 0] + (the q-dependent part), the latter formed only for the features and
        rows whose coefficients of q are not all exactly zero (:meth:`_batch_coefficients`)."""
        W0, blocks = self._batch_coefficients()
        f = s @ W0
        B, n = len(s), self.n
        q = a[:, 1:, None]
        for k, r, Wq in blocks:
            g = ((s[:, k] @ Wq).reshape(B, -1, n) @ q)[:, :, 0]
            if isinstance(r, slice):
                f[:, r] += g
            else:
                f[:, r] = f[:, r] + g
        return f

    def _batch_coefficients(self):
        """(G[:, :, 0] (K, R), [(features, rows, their coefficients of q (|features|, |rows| n))])
        of the fitted f = sum_kj G[k, r, j] sigma_k a_j, for the Python and the array features
        apart; made once (the exact zeros of the fit left out: nothing is rounded away)."""
        out = self.__dict__.get("_batch_G")
        if out is not None:
            return out
        R, n1, n_py, n_a = self._fR, self.n + 1, self._fn_py, self._fn_a
        if self._fsplit:  # the whole G from its split form
            A1 = self._fG1
            K = n_py + len(A1)
            G = np.zeros((K, R, n1))
            G[:n_py] = self._fG.reshape(n_py, R, n1)
            G[n_py:, :n_a] = A1[:, : n_a * n1].reshape(-1, n_a, n1)
            G[n_py:, n_a:, 0] = A1[:, n_a * n1 :]
        else:
            G = self._fG.reshape(len(self._fG), R, n1)

        def index(ix):  # a slice where the indices are a range (no gather)
            if ix.size and np.array_equal(ix, np.arange(ix[0], ix[-1] + 1)):
                return slice(int(ix[0]), int(ix[-1]) + 1)
            return ix

        Q = G[:, :, 1:] != 0.0
        blocks = []
        for lo, hi in ((0, n_py), (n_py, len(G))):
            k = lo + np.flatnonzero(Q[lo:hi].any(axis=(1, 2)))
            r = np.flatnonzero(Q[lo:hi].any(axis=(0, 2)))
            if k.size:
                Wq = np.ascontiguousarray(G[k][:, r, 1:].reshape(k.size, -1))
                blocks.append((index(k), index(r), Wq))
        out = self._batch_G = (np.ascontiguousarray(G[:, :, 0]), blocks)
        return out

    @staticmethod
    def _batch_qdot(p, om):
        """The quaternion rate (B, 4) of quaternions p (B, 4) at body rates om (B, 3) (:meth:`_fast_qdot`)."""
        return (p[:, :, None] * om[:, None, :]).reshape(len(p), 12) @ _QDOT_MAP

    @staticmethod
    def _batch_dcm(p, cols=slice(None)):
        """The inertial-to-body rotations C of quaternions p (B, 4), row-major (B, 9) (the
        entries ``cols`` of them)."""
        return (p[:, _QI] * p[:, _QJ]) @ _DCM_MAP[:, cols] + _DCM_ONE[cols]

    def _modal_inverse(self):
        """The inverse of the constant modal block of the mass matrix (made once, on first use)."""
        Mi = self.__dict__.get("_batch_Mi")
        if Mi is None:
            Mi = np.linalg.inv(self._M_buffer[3 : 3 + self.n, 3 : 3 + self.n])
            Mi = self._batch_Mi = 0.5 * (Mi + Mi.T)
        return Mi

    def _bind_fast_views(self):
        """Make the views of the feature vector ``_fs`` that the fast path writes into."""

    #: views of ``_fs``: a copy or a pickle drops them and makes them again on the copy's ``_fs``
    #: (numpy's copies do not keep one array a view of another)
    _VIEWS = ("_fs_u", "_fs_qd", "_fs_omqd", "_fs_ec", "_fs_ecd")

    def _rebind_views(self):
        if "_fs" in self.__dict__:
            self._bind_fast_views()

    def elastic_coordinates(self, zeta):
        return zeta[..., : self.n]

    def elastic_energy(self, eta, eta_dot):
        """Kinetic plus strain energy of the elastic motion (J): sum 1/2 (eta_dot^2 + w^2 eta^2)."""
        return 0.5 * np.sum(eta_dot**2 + (self.omega_modes**2) * eta**2, axis=-1)

    #: ``static_deflection_map @ [1, g_b]`` is the static deflection eta_s (see
    #: :meth:`static_deflection`) for the weight per unit mass g_b in body axes; None where no
    #: uniform gravity acts on the structure (in orbit)
    static_deflection_map = None

    def static_deflection(self, C):
        """eta_s(C): the elastic coordinates at which the structure rests, held at attitude C
        (the inertial-to-body rotation, batched (..., 3, 3)), under gravity alone (no command, no rates).

        In orbit there is no uniform gravity, and the modes are those of the free-free structure:
        eta_s = 0 (the gravity gradient's own static deflection is of order n^2 / w^2 and is not
        subtracted; docs/physics.md gives its size).
        """
        return np.zeros(np.shape(C)[:-2] + (self.n,))

    def vibration_energy(self, C, eta, eta_dot):
        """Kinetic plus strain energy of the vibration about the static equilibrium at attitude C
        (J): :meth:`elastic_energy` of ``(eta - static_deflection(C), eta_dot)``.  The measure of
        the environments' settling test and reward; it is the elastic energy in orbit."""
        return self.elastic_energy(eta - self.static_deflection(C), eta_dot)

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
        # per instance and cleared when full, by hand: the integrator is copied and pickled with
        # its simulator (its env's), which a per-instance functools.lru_cache wrapper is not
        self._expm_cache = {}
        # single-state fast path: N's zeta rows vanish (L's top rows are [0, I]), so only the
        # w rows of N are formed, N_w = wdot - L_w x[4:]
        self._n_p = dyn.n_p
        self._LwT = np.ascontiguousarray(self._L[dyn.n_p :].T)
        self._fast_cache = {}

    def _exps(self, h):
        key = round(h, 15)
        if key not in self._expm_cache:
            if len(self._expm_cache) > 64:
                self._expm_cache.clear()
            E_half = sla.expm(self._L * (h / 2))
            self._expm_cache[key] = (E_half.T.copy(), (E_half @ E_half).T.copy())
        return self._expm_cache[key]

    def _fast_exps(self, h):
        """(x[4:] -> [E_h x, E_f x, L_w x], N_w -> [E_h N, E_f N] (rows of the w part), E_h's w rows)."""
        key = round(h, 15)
        if key not in self._fast_cache:
            if len(self._fast_cache) > 64:
                self._fast_cache.clear()
            EhT, EfT = self._exps(h)
            n_p = self._n_p
            self._fast_cache[key] = (
                np.ascontiguousarray(np.concatenate([EhT, EfT, self._LwT], axis=1)),
                np.ascontiguousarray(np.concatenate([EhT[n_p:], EfT[n_p:]], axis=1)),
                np.ascontiguousarray(EhT[n_p:]),
            )
        return self._fast_cache[key]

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

    def _fast_substep(self, t, p, z, h, ufun):
        """:meth:`_substep` for one state: quaternion p (4 floats), z = x[4:] (not modified)."""
        EzT, EkT, EhwT = self._fast_exps(h)
        parts = self.dyn._fast_parts
        LwT = self._LwT
        n_p, m = self._n_p, z.size
        h2, h6 = 0.5 * h, h / 6
        t2, t4 = t + h / 2, t + h
        p0, p1, p2, p3 = p
        y = z @ EzT
        Ez, Efz = y[:m], y[m : 2 * m]
        d, f = parts(t, p, z, ufun(t))
        k1 = f - y[2 * m :]
        e1 = k1 @ EkT  # [E_h k1, E_f k1]
        d1 = d
        z2 = Ez + h2 * e1[:m]
        d, f = parts(t2, (p0 + h2 * d[0], p1 + h2 * d[1], p2 + h2 * d[2], p3 + h2 * d[3]), z2, ufun(t2))
        k2 = f - z2 @ LwT
        d2 = d
        z3 = Ez.copy()
        z3[n_p:] += h2 * k2
        d, f = parts(t2, (p0 + h2 * d[0], p1 + h2 * d[1], p2 + h2 * d[2], p3 + h2 * d[3]), z3, ufun(t2))
        k3 = f - z3 @ LwT
        d3 = d
        z4 = Efz + (h * k3) @ EhwT
        d, f = parts(t4, (p0 + h * d[0], p1 + h * d[1], p2 + h * d[2], p3 + h * d[3]), z4, ufun(t4))
        k4 = f - z4 @ LwT
        acc = e1[m:] + (2.0 * (k2 + k3)) @ EhwT
        acc[n_p:] += k4
        zn = Efz + h6 * acc
        pn = [pi + h6 * (a + 2 * (b + c) + e) for pi, a, b, c, e in zip(p, d1, d2, d3, d)]
        r = math.sqrt(pn[0] * pn[0] + pn[1] * pn[1] + pn[2] * pn[2] + pn[3] * pn[3])
        return [pi / r for pi in pn], zn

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
        fast = (
            isinstance(x, np.ndarray) and x.ndim == 1 and x.dtype == np.float64 and hasattr(self.dyn, "_fast_parts")
        )
        a, b = t, t + self.dt
        bp = self.breakpoints
        inside = bp[(bp > a + 1e-12) & (bp < b - 1e-12)] if bp.size else bp
        cuts = [a, *inside.tolist(), b]
        if fast:
            p, z = x[:4].tolist(), x[4:]
        for lo, hi in zip(cuts[:-1], cuts[1:]):
            h = (hi - lo) / self.n_substeps
            eps = 1e-12 * max(1.0, abs(hi))
            # evaluate a piecewise command on the piece's own side of a breakpoint
            pf = (lambda _t, lo=lo, hi=hi, eps=eps: ufun(min(max(_t, lo + eps), hi - eps))) if callable(u) else ufun
            if not fast:
                for j in range(self.n_substeps):
                    x = self._substep(lo + j * h, x, h, pf)
                continue
            if callable(u):
                pf = _last_value_cache(pf)
            for j in range(self.n_substeps):
                p, z = self._fast_substep(lo + j * h, p, z, h, pf)
        if fast:
            x = np.empty_like(x)
            x[:4] = p
            x[4:] = z
        return x


class BatchedLawsonRK4:
    """:class:`LawsonRK4` over a batch of copies in one call, each copy with its own time,
    command and structure.

    ``integrators``: one :class:`LawsonRK4` per structure (the same ``dt``, substep count and
    state layout; their exponentials are shared with them).  :meth:`step` advances every copy
    over one control interval from its own time ``t[i]``, copy i on structure ``s_idx[i]``,
    with the stages evaluated by :meth:`NonlinearDynamics.batch_parts` (one product per
    structure on its copies).  A copy's interval is cut at its own command's breakpoints as
    :meth:`LawsonRK4.step` cuts it: each piece takes ``n_substeps`` equal substeps, and the
    command is evaluated just inside the piece.  The copies with no breakpoint in their
    interval (nearly all) step together, a structure at a time, in chunks of :attr:`chunk`;
    the pieces of the others step in groups of equal length, each group one batched call.
    Every copy gets the substeps, stage times and exponentials its own :meth:`LawsonRK4.step`
    would use: it agrees with that to rounding.
    """

    #: the most copies stepped in one go: a larger batch steps in pieces of this many, whose
    #: working arrays stay in the core's cache (at 1,024 copies in one go, the stages ran at
    #: half the speed per copy of 512)
    chunk = 512

    def __init__(self, integrators):
        self.integs = list(integrators)
        ig = self.integs[0]
        self.dt, self.n_substeps, self._n_p = ig.dt, ig.n_substeps, ig._n_p
        for other in self.integs[1:]:
            if (other.dt, other.n_substeps, other._n_p) != (self.dt, self.n_substeps, self._n_p):
                raise ValueError("the structures' integrators differ in dt, substeps or state layout")
        self.dyns = [ig.dyn for ig in self.integs]
        # per structure and cleared when full, by hand: dropped from the pickle (__getstate__)
        self._exps_cache = [{} for _ in self.integs]

    #: the most substep lengths whose exponentials are kept per structure (a library's pieces
    #: cut at its maneuvers' breakpoints have a few lengths each)
    max_cached_lengths = 512

    def __getstate__(self):  # a copy makes its exponentials again, on first use
        state = self.__dict__.copy()
        state["_exps_cache"] = [{} for _ in self.integs]
        return state

    def _exps(self, s, h):
        """Structure s's :meth:`LawsonRK4._fast_exps` for substeps of h (the same matrices),
        kept here for every maneuver's piece lengths."""
        cache = self._exps_cache[s]
        key = round(h, 15)
        out = cache.get(key)
        if out is None:
            if len(cache) >= self.max_cached_lengths:
                cache.clear()
            out = cache[key] = self.integs[s]._fast_exps(h)
        return out

    def step(self, t, x, u, s_idx=None, breakpoints=None):
        """Advance the states x (B, n_x) from the times t (B,) over ``dt``; returns the new states.

        ``u``: (B, 5) held over the interval, or a callable ``u(tt, rows)`` -> (len(rows), k, 5),
        the command of the copies ``rows`` (an index array or a slice; None: every copy) at their
        times ``tt`` (len(rows), k) (all the stages of a piece in one call); ``s_idx`` (B,): each
        copy's structure (None: every copy on the first);
        ``breakpoints`` (B, n_b): each copy's breakpoints (times where its command jumps),
        padded with inf (None: none).
        """
        t = np.asarray(t, float)
        B = len(x)
        a = t
        b = t + self.dt
        ufun = u if callable(u) else None
        held = None if ufun is not None else np.asarray(u, float)
        P, Z = x[:, :4].copy(), x[:, 4:].copy()

        def pieces(rows, lo, hi):
            hu = None if held is None else (held if rows is None else held[rows],) * 3
            self._pieces(rows, lo, hi, P, Z, ufun, s_idx, hu)

        cut = None
        if breakpoints is not None:
            bp = np.asarray(breakpoints, float)
            inside = (bp > a[:, None] + 1e-12) & (bp < b[:, None] - 1e-12)
            if inside.any():
                cut = np.flatnonzero(inside.any(axis=1))
        mixed = s_idx is not None and len(self.integs) > 1 and not bool((s_idx == s_idx[0]).all())
        if cut is None and not mixed:
            if B <= self.chunk:
                pieces(None, a, b)
            else:
                for c0 in range(0, B, self.chunk):
                    rows = slice(c0, min(B, c0 + self.chunk))
                    pieces(rows, a[rows], b[rows])
        else:  # the copies with no breakpoint inside, a structure at a time
            plain = np.arange(B) if cut is None else np.setdiff1d(np.arange(B), cut)
            sets = [plain] if not mixed else [plain[s_idx[plain] == j] for j in range(len(self.integs))]
            for rows_s in sets:
                for c0 in range(0, rows_s.size, self.chunk):
                    rows = rows_s[c0 : c0 + self.chunk]
                    pieces(rows, a[rows], b[rows])
        if cut is not None:
            # the other copies' pieces, in order: [a, bp_1, ..., b]
            cuts = {int(i): [a[i], *bp[i][inside[i]].tolist(), b[i]] for i in cut}
            for r in range(max(len(c) for c in cuts.values()) - 1):
                rows = np.array([i for i, c in cuts.items() if len(c) > r + 1])
                lo = np.array([cuts[i][r] for i in rows])
                hi = np.array([cuts[i][r + 1] for i in rows])
                key = np.round((hi - lo) / self.n_substeps, 15)
                for h in np.unique(key):
                    sel = key == h
                    pieces(rows[sel], lo[sel], hi[sel])
        out = np.empty_like(x)
        out[:, :4] = P
        out[:, 4:] = Z
        return out

    def _pieces(self, rows, lo, hi, P, Z, ufun, s_idx, held=None):
        """``n_substeps`` substeps over [lo, hi] (per copy) of the copies ``rows`` (None: all; a
        slice or an index array) of P and Z (updated in place), their pieces of one length (one
        set of exponentials); ``ufun`` the command's function, or None and ``held`` the held
        commands (u, u, u) of these copies."""
        p, z = (P, Z) if rows is None else (P[rows], Z[rows])
        s = s_idx if (s_idx is None or rows is None) else s_idx[rows]
        groups = None
        if s is not None and len(self.integs) > 1:
            s0 = int(s[0])
            if not bool((s == s0).all()):
                groups = [(int(j), np.flatnonzero(s == j)) for j in np.unique(s)]
            else:
                groups = s0
        ns = self.n_substeps
        h = ((hi - lo) / ns)[:, None]
        # every stage's time of the piece's substeps, (copies, substep, [t, t + h/2, t + h]), and
        # the command there in one call, evaluated just inside the piece (its own side of a breakpoint)
        tj = lo[:, None] + np.arange(ns) * h
        times = np.stack([tj, tj + 0.5 * h, tj + h], axis=2)
        if ufun is None:
            U = None
        else:
            eps = (1e-12 * np.maximum(1.0, np.abs(hi)))[:, None]
            inside = np.minimum(np.maximum(times.reshape(len(lo), 3 * ns), (lo[:, None] + eps)), hi[:, None] - eps)
            U = ufun(inside, rows).reshape(len(lo), ns, 3, 5)
        for j in range(ns):
            uj = held if U is None else (U[:, j, 0], U[:, j, 1], U[:, j, 2])
            p, z = self._substep(times[:, j], p, z, h, float(h[0, 0]), uj, groups)
        if rows is None:
            P[...] = p
            Z[...] = z
        else:
            P[rows] = p
            Z[rows] = z

    def _substep(self, times, p, z, h, h0, commands, groups):
        """:meth:`LawsonRK4._fast_substep` for a batch: ``times`` (B, 3) the stage times [t, t +
        h/2, t + h], p (B, 4), z (B, m), h (B, 1) the copies' substeps (of one length h0, which
        picks the exponentials), ``commands`` the inputs (B, 5) at the three times."""
        n_p = self._n_p
        m = z.shape[1]
        if groups is None or isinstance(groups, int):
            k = 0 if groups is None else groups
            EzT, EkT, EhwT = self._exps(k, h0)
            LwT = self.integs[k]._LwT
            dyn = self.dyns[k]
            mul = lambda A, which: A @ which  # noqa: E731
            parts = dyn.batch_parts
        else:
            mats = [(self._exps(s, h0), self.integs[s]._LwT) for s, _ in groups]

            def mul(A, which):
                out = None
                for (s, idx), (E, LwT_s) in zip(groups, mats):
                    M = LwT_s if which is None else E[which]
                    r = A[idx] @ M
                    if out is None:
                        out = np.empty((len(A), r.shape[1]))
                    out[idx] = r
                return out

            def parts(tt, pp, zz, uu):
                d, f = np.empty_like(pp), np.empty((len(zz), m - n_p))
                for s, idx in groups:
                    d[idx], f[idx] = self.dyns[s].batch_parts(tt[idx], pp[idx], zz[idx], uu[idx])
                return d, f

            EzT, EkT, EhwT, LwT = 0, 1, 2, None
        h2, h6 = 0.5 * h, h / 6
        t, t2, t4 = times[:, 0], times[:, 1], times[:, 2]
        u1, u2, u4 = commands
        y = mul(z, EzT)
        Ez, Efz = y[:, :m], y[:, m : 2 * m]
        d1, f = parts(t, p, z, u1)
        k1 = f - y[:, 2 * m :]
        e1 = mul(k1, EkT)  # [E_h k1, E_f k1]
        z2 = Ez + h2 * e1[:, :m]
        d2, f = parts(t2, p + h2 * d1, z2, u2)
        k2 = f - mul(z2, LwT)
        z3 = Ez.copy()
        z3[:, n_p:] += h2 * k2
        d3, f = parts(t2, p + h2 * d2, z3, u2)
        k3 = f - mul(z3, LwT)
        z4 = Efz + mul(h * k3, EhwT)
        d4, f = parts(t4, p + h * d3, z4, u4)
        k4 = f - mul(z4, LwT)
        acc = e1[:, m:] + mul(2.0 * (k2 + k3), EhwT)
        acc[:, n_p:] += k4
        zn = Efz + h6 * acc
        pn = p + h6 * (d1 + 2 * (d2 + d3) + d4)
        pn /= np.sqrt((pn * pn).sum(axis=1, keepdims=True))
        return pn, zn


def _last_value_cache(fun):
    """fun, re-using its last value when called again at the same time (two RK stages share
    t + h/2, and a substep's last stage time is usually the next one's first)."""
    last_t, last_v = None, None

    def cached(t):
        nonlocal last_t, last_v
        if t != last_t:
            last_t, last_v = t, fun(t)
        return last_v

    return cached


class OrbitDynamics(NonlinearDynamics):
    """Meirovitch, Quinn and Norris (1984), Eq. 18: the SCOLE structure in a circular orbit (see the module docstring)."""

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

    def _fast_parts(self, t, p, z, u):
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


class LabDynamics(NonlinearDynamics):
    """Meirovitch, Quinn and Norris (1984), Eq. 33: the laboratory article hanging from a cable (see the module docstring)."""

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
        n = self.n
        self._M_buffer = np.zeros((3 + self.n_p, 3 + self.n_p))
        self._M_buffer[3 : 3 + n, 3 : 3 + n] = self.Mqq
        self._M_buffer[3 + n :, 3 + n :] = self.cable_mass
        self._fast_setup()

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
        if zeta.ndim == 1 and not np.iscomplexobj(zeta) and not np.iscomplexobj(w) and not np.iscomplexobj(C):
            return self._accelerations_single(C, zeta, w, u, t)
        om = w[..., :3]
        g_b = C @ self.g_inertial
        f, J, H, S = self._fast_reference(zeta, om, w[..., 3:], u, g_b, self.friction_moment(om))
        Psi_b = C @ self.cable_tip
        # f_c = Psi_b' g3 + f_cl (the cable rows see the structure's force through B)
        f_c = (np.swapaxes(Psi_b, -1, -2) @ f[..., :3, None])[..., 0] + f[..., 3 + 3 + self.n :]
        rhs = np.concatenate([f[..., 3 : 6 + self.n], f_c], axis=-1)
        M = self._mass(J, H, S, Psi_b)
        return np.linalg.solve(M, rhs[..., None])[..., 0]

    # ---- single-state fast path (see NonlinearDynamics) -------------------------------------
    def _fast_reference(self, zeta, om, w3, u, g_b, fom):
        """Batched f = [g3, f_om, f_q, f_cl] and J, H, S, with f_c = Psi_b' g3 + f_cl.

        The equations up to the solve (:meth:`accelerations` solves with them; the fast
        single-state path is fitted to them), with the weight g_b (body axes) and the friction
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

    def _fast_setup(self):
        """Fit the single-state coefficients (see NonlinearDynamics) to :meth:`_fast_reference`."""
        n, n_c = self.n, self.n_c
        n_p = n + n_c

        def mass(Q):
            B = len(Q)
            z = lambda k: np.zeros((B, k))  # noqa: E731
            _, J, H, S = self._fast_reference(np.concatenate([Q, z(n_c)], 1), z(3), z(n_p), z(5), z(3), z(3))
            return np.concatenate([J.reshape(-1, 9), H.reshape(-1, 3 * n), S], axis=1)

        self._fit_mass(mass, 9)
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
            f, J, _, _ = self._fast_reference(zz, b(om), b(w3), b(u), b(gb), b(fom))
            f[:, 3:6] += cross(b(om), (J @ b(om)[..., None])[..., 0])
            return f.reshape(n_s, nq, -1)

        self._fit_rhs(f_lin, sigma, 13, 6, [3, 4, 5])
        self._bind_fast_views()
        self._fskP = np.zeros((3 + n, 3))
        self._fskP[3:] = self.P.T
        self._fgz = float(self.g_inertial[2])  # g_inertial = [0, 0, -gravity]
        self._fws2 = self.friction_smoothing_rate**2

    def _bind_fast_views(self):
        n, n_c, s = self.n, self.n_c, self._fs[self._fn_py :]
        self._fs_u, self._fs_qd = s[:5], s[5 : 5 + n]
        self._fs_omqd = s[5 + n : 5 + 4 * n].reshape(3, n)
        self._fs_ec, self._fs_ecd = s[5 + 4 * n : 5 + 4 * n + n_c], s[5 + 4 * n + n_c :]

    def _fast_core(self, zeta, w, om, u, C, gb):
        """wdot for one state; om = w[:3] and gb = C g (body axes) as Python floats."""
        n = self.n
        q = zeta[:n]
        a = self._fa
        a[1:] = q
        Y = self._fGm @ a  # [J constant + linear (9), H (3n), S (3), J quadratic (9, n) @ q]
        J = Y[:9] + Y[self._fK :].reshape(9, n) @ q
        j00, j01, j02, j10, j11, j12, j20, j21, j22 = J.tolist()
        wx, wy, wz = om
        p0 = j00 * wx + j01 * wy + j02 * wz
        p1 = j10 * wx + j11 * wy + j12 * wz
        p2 = j20 * wx + j21 * wy + j22 * wz
        mag = math.sqrt(wx * wx + wy * wy + wz * wz + self._fws2)
        cv, cc = self.friction_viscous, self.friction_coulomb
        s = self._fs
        s[: self._fn_py] = (
            1.0, wx * wx, wx * wy, wx * wz, wy * wy, wy * wz, wz * wz, gb[0], gb[1], gb[2],
            -cv * wx - cc * wx / mag, -cv * wy - cc * wy / mag, -cv * wz - cc * wz / mag,
            wz * p1 - wy * p2, wx * p2 - wz * p0, wy * p0 - wx * p1,
        )
        w3 = w[3:]
        self._fs_u[:] = u
        qd = w3[:n]
        self._fs_qd[:] = qd
        np.multiply(w[:3, None], qd, out=self._fs_omqd)
        self._fs_ec[:] = zeta[n:]
        self._fs_ecd[:] = w3[n:]
        f = self._fast_f()  # [g3, f_om, f_q, f_cl]
        Psi_b = C @ self.cable_tip
        f[6 + n :] += f[:3] @ Psi_b
        S0, S1, S2 = Y[9 + 3 * n : self._fK].tolist()
        skP = self._fskP
        skP[:3] = ((0.0, -S2, S1), (S2, 0.0, -S0), (-S1, S0, 0.0))
        M = self._M_buffer
        M[:3, :3] = J.reshape(3, 3)
        M[:3, 3 : 3 + n] = Y[9 : 9 + 3 * n].reshape(3, n)
        M[: 3 + n, 3 + n :] = skP @ Psi_b
        return _spd_solve(M, f[3:])

    def _fast_parts(self, t, p, z, u):
        n_p = self.n_p
        om = z[n_p : n_p + 3].tolist()
        qw, qx, qy, qz = p
        c02, c12, c22 = 2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)
        C = np.array(
            [
                [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy + qw * qz), c02],
                [2 * (qx * qy - qw * qz), 1 - 2 * (qx * qx + qz * qz), c12],
                [2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), c22],
            ]
        )
        g = self._fgz
        return self._fast_qdot(p, om), self._fast_core(z[:n_p], z[n_p:], om, u, C, (g * c02, g * c12, g * c22))

    def _accelerations_single(self, C, zeta, w, u, t):
        C = np.asarray(C, dtype=float)
        return self._fast_core(zeta, w, w[:3].tolist(), u, C, (C @ self.g_inertial).tolist())

    def batch_parts(self, t, p, z, u):
        n, n_c, n_p = self.n, self.n_c, self.n_p
        B = len(z)
        q, om, qd = z[:, :n], z[:, n_p : n_p + 3], z[:, n_p + 3 : n_p + 3 + n]
        a, Y, JS, KY = self._batch_mass(q)  # JS = [J, Sa] (upper triangles), Y[:, 12:KY] = [E, H Mqq^-1]
        J = JS[:, _SYM9].reshape(B, 3, 3)
        C = self._batch_dcm(p).reshape(B, 3, 3)
        s = np.empty((B, self._fs.size))
        s[:, 0] = 1.0
        s[:, 1:7] = om[:, _SYM6_I[:6]] * om[:, _SYM6_J[:6]]
        s[:, 7:10] = self._fgz * C[:, :, 2]  # the weight per unit mass, body axes
        mag = np.sqrt(np.einsum("bi,bi->b", om, om) + self._fws2)[:, None]
        s[:, 10:13] = om * (-self.friction_viscous - self.friction_coulomb / mag)
        pJ = np.einsum("bij,bj->bi", J, om)
        s[:, 13:16] = pJ[:, _R1] * om[:, _R2] - pJ[:, _R2] * om[:, _R1]  # -om x (J om)
        s[:, 16:21] = u
        s[:, 21 : 21 + n] = qd
        s[:, 21 + n : 21 + 4 * n] = (om[:, :, None] * qd[:, None, :]).reshape(B, 3 * n)
        s[:, 21 + 4 * n : 21 + 4 * n + n_c] = z[:, n:n_p]
        s[:, 21 + 4 * n + n_c :] = z[:, n_p + 3 + n :]
        f = self._batch_f(s, a)  # [g3, f_om, f_q, f_cl]
        K = self._batch_cable_constants()
        Ct = np.swapaxes(C, 1, 2)
        # M = [[J, H, A], [H', Mqq, Bq], [A', Bq', Mc]] with Mqq and Mc constant and the cable
        # coupling [A; Bq] = [skew(S); P'] C T of rank 3: with psi = C T c (the cable tip's
        # acceleration, 3), the modal and cable accelerations are eliminated, leaving (a, psi)
        r2 = f[:, 6 : 6 + n]
        r3 = f[:, 6 + n :] + ((Ct @ f[:, :3, None])[:, :, 0] @ self.cable_tip)  # f_c = Psi' g3 + f_cl
        E = Y[:, 12:21].reshape(B, 3, 3)  # skew(S) - H Mqq^-1 P'
        HM = Y[:, 21:KY].reshape(B, 3, n)  # H Mqq^-1
        y2 = r2 @ K["Mi"]
        Py2 = y2 @ self.P.T
        Qc = C @ K["Q"] @ Ct  # C T Mc^-1 T' C'
        alpha = f[:, 3:6] - np.einsum("bin,bn->bi", HM, r2)
        beta = (C @ (r3 @ K["TMcT"])[:, :, None])[:, :, 0] - (Qc @ Py2[:, :, None])[:, :, 0]
        Nadj, Ndet = _adjugate3(_EYE3 - Qc @ K["W"])  # N = I - Qc W
        Ninv = Nadj / Ndet[:, None, None]
        X = Ninv @ Qc
        Et = np.swapaxes(E, 1, 2)
        Nb = (Ninv @ beta[:, :, None])[:, :, 0]
        w = np.empty((B, 3 + n_p))
        acc = w[:, :3]
        acc[...] = _solve3(JS[:, 6 + _SYM9].reshape(B, 3, 3) - E @ X @ Et, alpha - (E @ Nb[:, :, None])[:, :, 0])
        Eta = (Et @ acc[:, :, None])[:, :, 0]
        psi = Nb - (X @ Eta[:, :, None])[:, :, 0]
        w[:, 3 : 3 + n] = y2 - np.einsum("bin,bi->bn", HM, acc) - psi @ K["MiPT"].T
        v3 = Eta - psi @ K["W"] + Py2
        w[:, 3 + n :] = (r3 - (Ct @ v3[:, :, None])[:, :, 0] @ self.cable_tip) @ K["Mci"]
        return self._batch_qdot(p, om), w

    def _batch_mass_terms(self, Q):
        """[J, Sa = J - H Mqq^-1 H' (upper triangles), E = skew(S) - H Mqq^-1 P', H Mqq^-1] (see
        :meth:`NonlinearDynamics._batch_mass_terms`)."""
        B, n, n_c = len(Q), self.n, self.n_c
        z = lambda k: np.zeros((B, k))  # noqa: E731
        _, J, H, S = self._fast_reference(np.concatenate([Q, z(n_c)], 1), z(3), z(n + n_c), z(5), z(3), z(3))
        HM = H @ self._modal_inverse()
        Sa = J - HM @ np.swapaxes(H, 1, 2)
        E = skew(S) - HM @ self.P.T
        return np.concatenate([J.reshape(-1, 9)[:, _UPPER3], Sa.reshape(-1, 9)[:, _UPPER3], E.reshape(-1, 9),
                               HM.reshape(-1, 3 * n)], 1)

    def _batch_cable_constants(self):
        """The constant matrices of :meth:`batch_parts`'s elimination (made once, on first use)."""
        K = self.__dict__.get("_batch_K")
        if K is None:
            Mi = self._modal_inverse()
            Mci = np.linalg.inv(self.cable_mass)
            Mci = 0.5 * (Mci + Mci.T)
            T = self.cable_tip
            K = self._batch_K = {
                "Mi": Mi, "Mci": Mci, "W": self.P @ Mi @ self.P.T, "Q": T @ Mci @ T.T,
                "TMcT": np.ascontiguousarray((T @ Mci).T), "MiPT": Mi @ self.P.T,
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

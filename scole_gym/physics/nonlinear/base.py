"""The machinery common to the orbit's and the laboratory's equations
(:class:`NonlinearDynamics`): the tensors of the reduced structure and the state layout, the
inertial terms of the mass points, the single-state fast path's fit and its batched form, the
energies, and the linear part that the Lawson integrator takes exactly; with the index tables
and the small solves (3 x 3 adjugates, the mass matrix's Cholesky solve) that the two
configurations share.  The state, the inputs and the models: :mod:`scole_gym.physics.nonlinear`.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import lapack as _lapack

from ...pickling import RebindsViews
from ...validation import check_positive
from ..rotation import cross, dcm, quat_derivative
from .lawson import LawsonRK4

__all__ = ["NonlinearDynamics"]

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
        d, wdot = self.fast_parts(t, x[:4].tolist(), x[4:], u)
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

    def fast_parts(self, t, p, z, u):
        """The single-state fast path's right-hand side: (quaternion rate (4 floats), wdot) at
        time ``t`` for quaternion ``p`` (4 floats), ``z = x[4:]`` and input ``u`` (the
        integrator's :meth:`LawsonRK4.step <scole_gym.physics.nonlinear.lawson.LawsonRK4.step>`)."""
        raise NotImplementedError

    # ---- many-state path: the fitted equations of the fast path, batched ----------------------
    def batch_parts(self, t, p, z, u):
        """(quaternion rate (B, 4), wdot (B, 3 + n_p)) of B states at once: the single-state fast
        path's fitted equations (:meth:`fast_parts`) over a leading batch axis.

        ``t`` (B,) the times (s), ``p`` (B, 4) the quaternions, ``z`` (B, 2 n_p + 3) the rest of
        each state (``x[:, 4:]``), ``u`` (B, 5) the inputs.  The mass matrix is solved by
        eliminating the modal accelerations (its modal block is constant) and, in the laboratory,
        the cable's, with the Schur complements fitted in q beside the inertia
        (:meth:`_batch_mass`): a 3 x 3 solve per state.  Equal to :meth:`rhs` to rounding (a
        test compares them); what :class:`~scole_gym.physics.nonlinear.BatchedLawsonRK4` evaluates at its stages.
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
    def linear_part(self):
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


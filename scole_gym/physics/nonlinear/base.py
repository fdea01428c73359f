"""The machinery common to the orbit's and the laboratory's equations
(:class:`NonlinearDynamics`): the tensors of the reduced structure and the state layout, the
inertial terms of the mass points, the fit of the equations that one state and a batch are
stepped through (:meth:`NonlinearDynamics.parts`), the energies, and the linear part that the
Lawson integrator takes exactly; with the index tables and the small solves (3 x 3 adjugates)
and scalar helpers that the two configurations share.  The state, the inputs and the models: :mod:`scole_gym.physics.nonlinear`.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import lapack as _lapack

from ...validation import check_positive
from ..rotation import cross, dcm, quat_derivative
from .lawson import LawsonRK4

__all__ = ["NonlinearDynamics"]

_EYE3 = np.eye(3)


def _tr(a):
    return a[..., 0, 0] + a[..., 1, 1] + a[..., 2, 2]


_R1, _R2 = np.array([1, 2, 0]), np.array([2, 0, 1])
_UPPER3 = np.array([0, 1, 2, 4, 5, 8])  # the upper triangle of a row-major 3 x 3
_SYM9 = np.array([0, 1, 2, 1, 3, 4, 2, 4, 5])  # the row-major 3 x 3 of its upper triangle


def _adjugate3(M):
    """The adjugate (..., 3, 3) and determinant (...) of 3 x 3 matrices M (..., 3, 3): M^-1 = adj / det."""
    r1, r2 = M[..., _R1, :], M[..., _R2, :]  # rows i+1, i+2 for each row i
    cof = r1[..., _R1] * r2[..., _R2] - r1[..., _R2] * r2[..., _R1]  # cof[i] = row_{i+1} x row_{i+2}
    det = (M[..., 0, :] * cof[..., 0, :]).sum(axis=-1)
    return cof.swapaxes(-1, -2), det


def _spd_solve(M, rhs):
    """x of M x = rhs for one symmetric positive-definite M (its upper triangle read: LAPACK
    dposv), or None where the factorization fails (M not positive definite in floating point:
    a state far outside the fit, such as a diverging one; the caller then solves it as a batch
    of one, by the elimination)."""
    _, x, info = _lapack.dposv(M, rhs)
    return x if info == 0 else None


def _solve3(S, r):
    """x (..., 3) of S x = r for 3 x 3 matrices S (..., 3, 3), by the adjugate."""
    adj, det = _adjugate3(S)
    return _mv(adj, r) / det[..., None]


def _inv3(M):
    """The inverses (..., 3, 3) of 3 x 3 matrices M (..., 3, 3), by the adjugate."""
    adj, det = _adjugate3(M)
    return adj / det[..., None, None]


class NonlinearDynamics:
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
        d, wdot = self.parts(t, x[:4], x[4:], u)
        out = np.empty_like(x)
        out[:4] = d
        out[4 : 4 + n_p] = x[7 + n_p :]
        out[4 + n_p :] = wdot
        return out

    # ---- the fitted equations: one definition for one state and for a batch -------------------
    #
    # The equations are evaluated from coefficients fitted once (in ``_fit``) to the reference
    # formulas (``_reference_terms``); being polynomials, the fit is exact to rounding.  With
    # a = [1, q]:
    #
    # * the rotational inertia (Jc in orbit, J in the laboratory) and the Schur complements of
    #   the mass matrix are of second order in q (:meth:`_fitted_mass`); the inertia enters f
    #   (of M wdot = f) through -om x (J om) (+ 3 n^2 o x (Jc o));
    # * the rest of f is bilinear, f = sum_kj G[k, r, j] sigma_k a_j, in a and a feature vector
    #   sigma of the other variables (om om', o o', u, zeta_dot, om zeta_dot', ...)
    #   (:meth:`_fitted_f`).
    #
    # :meth:`parts` takes one state (1-d arrays, its small vector algebra in Python floats) or a
    # batch (a leading axis, the same algebra on columns): the same operations either way.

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

    @staticmethod
    def _sym3(v):
        """[v0 v0, v0 v1, v0 v2, v1 v1, v1 v2, v2 v2] (batched)."""
        v0, v1, v2 = v[..., 0], v[..., 1], v[..., 2]
        return np.stack([v0 * v0, v0 * v1, v0 * v2, v1 * v1, v1 * v2, v2 * v2], axis=-1)

    def _fit_rhs(self, f_lin, sigma, n_py, n_a, quad_rows):
        """Fit the bilinear part of f.

        ``f_lin(Q)`` -> (n_s, n+1, R): f less its second-order (inertia) terms at the n_s feature
        points and at q in Q = [0, e_1, ..., e_n]; ``sigma`` (n_s, n_s): the feature vectors at the
        points, the first ``n_py`` of them the ones built from scalars (paired with a for every
        row), the others array features, paired with a for the first ``n_a`` rows of f and with
        1 for the rest.  ``quad_rows``: the rows of f receiving the three inertia terms, which
        are appended to the scalar features.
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
        self._f_coefficients = _coefficients(G, n_py + 3)
        # one state's f in two products with the whole of G, where that is small (for many
        # modes most of it is the zeros that the blocks of _f_coefficients leave out)
        self._f_dense = np.ascontiguousarray(G.reshape(len(G), -1)) if G.size <= 200_000 else None

    def _wdot_as_batch_of_one(self, t, p, z, u):
        """wdot of one state by the batch's solve (:meth:`parts` on a batch of one): where one
        state's Cholesky factorization fails (a state far outside the fit)."""
        return self.parts(np.array([float(t)]), np.asarray(p, dtype=float)[None], np.asarray(z)[None], np.asarray(u)[None])[1][0]

    def parts(self, t, p, z, u):
        """The fitted equations: (quaternion rate, wdot) at time ``t`` of quaternion ``p``, the
        rest of the state ``z = x[4:]`` and the input ``u``.

        One state: ``t`` a float, ``p`` (4,) (or a list of 4 floats), ``z`` (2 n_p + 3,), ``u``
        (5,), and it returns (4 floats, an array (3 + n_p,)); or a batch: ``t`` (B,), ``p`` (B, 4),
        ``z`` (B, 2 n_p + 3), ``u`` (B, 5), and it returns arrays (B, 4) and (B, 3 + n_p).  A batch's
        mass matrix is solved by eliminating the modal accelerations (its modal block is
        constant) and, in the laboratory, the cable's, with the Schur complements fitted in q
        beside the inertia (:meth:`_fitted_mass`): a 3 x 3 solve per state; one state's by the
        Cholesky factors of the whole matrix (one LAPACK call), or, where they fail (a state far
        outside the fit), as a batch of one.  Equal to :meth:`rhs`'s formulas to rounding (a test compares them); what
        :class:`~scole_gym.physics.nonlinear.LawsonRK4` (one state) and
        :class:`~scole_gym.physics.nonlinear.BatchedLawsonRK4` (a batch) evaluate at their stages.
        """
        raise NotImplementedError

    def _fitted_mass(self, q):
        """(a = [1, q], Y = a @ G', the first 12 outputs) of :meth:`_mass_terms` fitted in q
        (q (n,) or (B, n)): Y holds the outputs' constant and linear parts (its first K) and the
        coefficients (12, n) of the first 12's quadratic parts (the fit made once, on first use)."""
        n = q.shape[-1]
        fit = self.__dict__.get("_mass_fit")
        if fit is None:
            c0, lin, quad = self._fit_in_q(self._mass_terms, n)
            Gq = np.zeros((12, n, n + 1))
            Gq[:, :, 1:] = quad[:, :, :12].transpose(2, 0, 1)
            G = np.concatenate([np.concatenate([c0[:, None], lin.T], axis=1), Gq.reshape(-1, n + 1)])
            fit = self._mass_fit = (np.ascontiguousarray(G.T), len(c0))
        GmT, K = fit
        a = np.empty(q.shape[:-1] + (n + 1,))
        a[..., 0] = 1.0
        a[..., 1:] = q
        Y = a @ GmT
        return a, Y, Y[..., :12] + _mv(Y[..., K:].reshape(q.shape[:-1] + (12, n)), q)

    def _mass_terms(self, Q):
        """The mass matrix's terms :meth:`parts` reads, (B, K) at modal coordinates Q (B, n): the
        upper triangles of the rotational inertia and of its Schur complement (the first 12,
        quadratic in q), then terms linear in q."""
        raise NotImplementedError

    @staticmethod
    def _features(lead, scalars, *arrays):
        """The feature vector s (``lead + (K,)``): 1, the ``scalars`` (floats, or columns (B,)),
        then the ``arrays`` (``lead + (k,)`` each)."""
        if not lead:
            return np.concatenate(((1.0, *scalars), *arrays))
        return np.concatenate((_stack((np.ones(lead), *scalars)), *arrays), axis=-1)

    def _fitted_f(self, s, a):
        """f (R,) or (B, R) of the fitted f = sum_kj G[k, r, j] s_k a_j, from the feature vectors s
        and a = [1, q]: for a batch f = s G[:, :, 0] plus the q-dependent part, formed only for the
        features and rows whose coefficients of q are not all exactly zero (:func:`_coefficients`);
        for one state (s (K,)) the same sum in two products with the whole of G."""
        if s.ndim == 1 and self._f_dense is not None:
            return (s @ self._f_dense).reshape(-1, a.size) @ a
        W0, blocks = self._f_coefficients
        f = s @ W0
        n = self.n
        q = a[..., 1:]
        lead = s.shape[:-1]
        for k, r, Wq in blocks:
            g = _mv((s[..., k] @ Wq).reshape(lead + (-1, n)), q)
            if isinstance(r, slice):
                f[..., r] += g
            else:
                f[..., r] = f[..., r] + g
        return f

    def _modal_inverse(self):
        """The inverse of the constant modal block of the mass matrix (made once, on first use)."""
        Mi = self.__dict__.get("_modal_Mi")
        if Mi is None:
            Mi = np.linalg.inv(self._modal_block)
            Mi = self._modal_Mi = 0.5 * (Mi + Mi.T)
        return Mi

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



def _cols(a):
    """The entries of a vector (m,) as Python floats, or the columns (B,) of a batch (B, m): the
    scalars of :meth:`NonlinearDynamics.parts`'s small vector algebra (a list is taken as it is)."""
    if isinstance(a, list):
        return a
    return a.tolist() if a.ndim == 1 else a.T


def _stack(values):
    """An array (k,) of k floats, or (B, k) of k columns (B,)."""
    return np.array(values).T


def _outer(a, b):
    """The outer products a b' (``lead + (i j,)``, row-major) of vectors a (..., i) and b (..., j)."""
    if a.ndim == 1:
        return (a[:, None] * b).ravel()
    return (a[..., :, None] * b[..., None, :]).reshape(a.shape[:-1] + (-1,))


def _sincos(x):
    """(sin x, cos x) of a float (as floats) or an array."""
    if isinstance(x, float):
        return math.sin(x), math.cos(x)
    return np.sin(x), np.cos(x)


def _sqrt(x):
    """The square root of a float (a float) or an array."""
    return math.sqrt(x) if isinstance(x, float) else np.sqrt(x)


def _mv(A, v):
    """A v of matrices A (..., r, k) and vectors v (..., k)."""
    return A @ v if v.ndim == 1 else (A @ v[..., None])[..., 0]


def _vm(v, A):
    """v' A of vectors v (..., r) and matrices A (..., r, k)."""
    return v @ A if v.ndim == 1 else (v[..., None, :] @ A)[..., 0, :]


def _solve_sym3(S, r):
    """x (3 scalars) of S x = r for a symmetric 3 x 3 S given by its upper triangle ``S`` =
    (s00, s01, s02, s11, s12, s22) and ``r`` (3 scalars): floats, or columns of a batch (by the
    adjugate)."""
    a, b, c, d, e, g = S
    r0, r1, r2 = r
    c00, c01, c02 = d * g - e * e, c * e - b * g, b * e - c * d
    c11, c12, c22 = a * g - c * c, b * c - a * e, a * d - b * b
    det = a * c00 + b * c01 + c * c02
    return ((c00 * r0 + c01 * r1 + c02 * r2) / det, (c01 * r0 + c11 * r1 + c12 * r2) / det,
            (c02 * r0 + c12 * r1 + c22 * r2) / det)


def _quat_rate(p, om):
    """dq/dt = 1/2 q (x) [0, om] (4 floats, or (B, 4)) of the quaternion p and the body rate om
    (4 and 3 scalars)."""
    qw, qx, qy, qz = p
    wx, wy, wz = om
    rate = (0.5 * (-qx * wx - qy * wy - qz * wz), 0.5 * (qw * wx + qy * wz - qz * wy),
            0.5 * (qw * wy - qx * wz + qz * wx), 0.5 * (qw * wz + qx * wy - qy * wx))
    return rate if isinstance(qw, float) else _stack(rate)


def _coefficients(G, n_py):
    """(G[:, :, 0] (K, R), [(features, rows, their coefficients of q (|features|, |rows| n))])
    of the fitted f = sum_kj G[k, r, j] sigma_k a_j (G (K, R, n + 1)), for the scalar features
    (the first ``n_py``) and the array features apart (the exact zeros of the fit left out:
    nothing is rounded away)."""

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
    return np.ascontiguousarray(G[:, :, 0]), blocks

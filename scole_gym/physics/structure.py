"""Discretization of the appendage (mast plus reflector) and the mass integrals of Meirovitch,
Quinn and Norris (1984).

The mast is a cantilever on the rigid shuttle, along body -z from the mast root at the origin
(``docs/scole.md`` section 1), bending in two planes and twisting, axially rigid, clamped at the
root: Hermite cubics for bending, linear elements for torsion, nodal degrees of freedom
``[ux, theta_y, uy, theta_x, theta_z]``.  The mass distribution is carried as *mass points* (Gauss
points, the reflector and shuttle c.m.) and *rotary inertias*, each with its displacement map
``u = Phi q`` and rotation map ``theta = Psi q``, so the sums are the consistent-mass integrals of
the report's Eqs. (9)-(10) and (22)-(27) (``P``, ``H0``, ``Mqq``, ``W``, ``E``).  The reflector is
rigid at the tip.  The integrals and the approximations: ``docs/physics.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .rotation import skew

__all__ = ["MassModel", "discretize_appendage", "DOF_PER_NODE"]

DOF_PER_NODE = 5  # ux, theta_y, uy, theta_x, theta_z
_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(4)
_GAUSS_X = 0.5 * (_GAUSS_X + 1.0)
_GAUSS_W = 0.5 * _GAUSS_W


@dataclass
class MassModel:
    """A flexible body as mass points and rotary inertias with linear displacement maps.

    Attributes (n generalized coordinates):

    * masses (Np,), positions (Np, 3), phi (Np, 3, n): point masses, undeformed positions a_j
      relative to the body origin, displacement maps.
    * inertias (Nr, 3, 3), psi (Nr, 3, n): rotary inertias (about their own c.m.) and rotation maps.
    * stiffness (n, n): the strain-energy matrix K (their K_A, Eq. 14).
    * reflector_phi (3, n), reflector_position (3,): the reflector c.m. map and position (LOS).
    """

    masses: np.ndarray
    positions: np.ndarray
    phi: np.ndarray
    inertias: np.ndarray
    psi: np.ndarray
    stiffness: np.ndarray
    reflector_phi: np.ndarray
    reflector_position: np.ndarray
    tip_psi: np.ndarray

    @property
    def n(self) -> int:
        return self.phi.shape[-1]

    def project(self, basis: np.ndarray, shift=None) -> "MassModel":
        """The same body with q = basis @ eta (and positions moved by ``shift``, a (3,) vector).

        ``shift`` moves the body origin: positions become a_j - shift (used for the laboratory,
        where the equations are written about the ball joint B).
        """
        shift = np.zeros(3) if shift is None else np.asarray(shift, dtype=float)
        return MassModel(
            masses=self.masses,
            positions=self.positions - shift,
            phi=self.phi @ basis,
            inertias=self.inertias,
            psi=self.psi @ basis,
            stiffness=basis.T @ self.stiffness @ basis,
            reflector_phi=self.reflector_phi @ basis,
            reflector_position=self.reflector_position - shift,
            tip_psi=self.tip_psi @ basis,
        )

    def deformed(self, q: np.ndarray) -> "MassModel":
        """The same maps about the deformed configuration q (positions a_j + Phi_j q)."""
        return MassModel(
            masses=self.masses,
            positions=self.positions + self.phi @ q,
            phi=self.phi,
            inertias=self.inertias,
            psi=self.psi,
            stiffness=self.stiffness,
            reflector_phi=self.reflector_phi,
            reflector_position=self.reflector_position + self.reflector_phi @ q,
            tip_psi=self.tip_psi,
        )

    # --- the report's mass integrals ---------------------------------------------------------
    @property
    def total_mass(self) -> float:
        return float(self.masses.sum())

    @property
    def first_moment(self) -> np.ndarray:
        """S0 = int a dm (3,)."""
        return self.masses @ self.positions

    @property
    def inertia(self) -> np.ndarray:
        """J0: inertia of the undeformed body about the origin (3, 3)."""
        a = self.positions
        r2 = np.einsum("j,ja,ja->", self.masses, a, a)
        return r2 * np.eye(3) - np.einsum("j,ja,jb->ab", self.masses, a, a) + self.inertias.sum(axis=0)

    @property
    def P(self) -> np.ndarray:
        return np.einsum("j,jai->ai", self.masses, self.phi)

    @property
    def H0(self) -> np.ndarray:
        return np.einsum("j,jab,jbi->ai", self.masses, skew(self.positions), self.phi) + self.H_rot

    @property
    def H_rot(self) -> np.ndarray:
        return np.einsum("kab,kbi->ai", self.inertias, self.psi)

    @property
    def J_rot(self) -> np.ndarray:
        return self.inertias.sum(axis=0)

    @property
    def mass_matrix_qq(self) -> np.ndarray:
        return np.einsum("j,jai,jal->il", self.masses, self.phi, self.phi) + np.einsum(
            "kai,kab,kbl->il", self.psi, self.inertias, self.psi
        )

    @property
    def W(self) -> np.ndarray:
        return np.einsum("j,jai,jbl->aibl", self.masses, self.phi, self.phi)

    @property
    def E(self) -> np.ndarray:
        return np.einsum("j,jai,jb->iab", self.masses, self.phi, self.positions)


def _hermite(xi, le):
    n1 = 1 - 3 * xi**2 + 2 * xi**3
    n2 = le * (xi - 2 * xi**2 + xi**3)
    n3 = 3 * xi**2 - 2 * xi**3
    n4 = le * (-(xi**2) + xi**3)
    d1 = (-6 * xi + 6 * xi**2) / le
    d2 = 1 - 4 * xi + 3 * xi**2
    d3 = (6 * xi - 6 * xi**2) / le
    d4 = -2 * xi + 3 * xi**2
    return np.array([n1, n2, n3, n4]), np.array([d1, d2, d3, d4])


def _bending_stiffness(ei, le):
    return (
        ei
        / le**3
        * np.array(
            [
                [12, 6 * le, -12, 6 * le],
                [6 * le, 4 * le**2, -6 * le, 2 * le**2],
                [-12, -6 * le, 12, -6 * le],
                [6 * le, 2 * le**2, -6 * le, 4 * le**2],
            ]
        )
    )


def _element_points(e, le, dofs, sign_x, ndof, mass_per_length, torsional_inertia_per_length):
    """The Gauss points of element ``e`` as lumped mass points: ``(mass, position, phi (3, ndof),
    rotary inertia (3, 3), psi (3, ndof))`` each, the shape functions Hermite in bending (``ix``:
    ux and theta_y, ``iy``: uy and theta_x) and linear in torsion (``it``), -1 for the clamped root."""
    ix, iy, it = dofs
    for xg, wg in zip(_GAUSS_X, _GAUSS_W):
        n, dn = _hermite(xg, le)
        s = (e + xg) * le
        phi = np.zeros((3, ndof))
        psi = np.zeros((3, ndof))
        for k in range(4):
            if ix[k] >= 0:
                phi[0, ix[k]] += sign_x[k] * n[k]
                psi[1, ix[k]] += -sign_x[k] * dn[k]  # theta_y = -ux'
            if iy[k] >= 0:
                phi[1, iy[k]] += n[k]
                psi[0, iy[k]] += dn[k]  # theta_x = uy'
        for k, lk in enumerate((1.0 - xg, xg)):
            if it[k] >= 0:
                psi[2, it[k]] += lk
        # thin-tube cross-section: polar inertia rho*Ip about the mast axis, half of it about
        # each bending axis (Rayleigh-beam rotary inertia; negligible but regularizing)
        yield (mass_per_length * le * wg, [0.0, 0.0, -s], phi, torsional_inertia_per_length * le * wg * np.diag([0.5, 0.5, 1.0]),
               psi)


def _tip_shapes(tip, ndof):
    """(phi, psi) of the tip node (its dofs ``tip``): displacement and rotation, (3, ndof) each."""
    phi_tip = np.zeros((3, ndof))
    psi_tip = np.zeros((3, ndof))
    phi_tip[0, tip[0]] = 1.0
    phi_tip[1, tip[2]] = 1.0
    psi_tip[0, tip[3]] = 1.0
    psi_tip[1, tip[1]] = 1.0
    psi_tip[2, tip[4]] = 1.0
    return phi_tip, psi_tip


def _node_dofs(node):
    """Global indices of ``[ux, theta_y, uy, theta_x, theta_z]`` at a node, or -1 at the clamped root."""
    if node == 0:
        return np.full(DOF_PER_NODE, -1)
    return np.arange(DOF_PER_NODE) + DOF_PER_NODE * (node - 1)


def _scatter(mat, idx, k_local):
    """Add the element matrix ``k_local`` into ``mat`` at the dofs ``idx`` (-1, clamped: left out)."""
    keep = idx >= 0
    mat[np.ix_(idx[keep], idx[keep])] += k_local[np.ix_(keep, keep)]


def _assemble_mast(ne, le, ndof, ei_x, ei_y, gj, mass_per_length, torsional_inertia_per_length):
    """The stiffness matrix (ndof, ndof) of the ``ne`` mast elements of length ``le`` and their
    Gauss points as lists ``(masses, positions, phis, inertias, psis)`` (see :func:`_element_points`)."""
    points = ([], [], [], [], [])
    K = np.zeros((ndof, ndof))
    kb_x = _bending_stiffness(ei_x, le)
    kb_y = _bending_stiffness(ei_y, le)
    kt = gj / le * np.array([[1.0, -1.0], [-1.0, 1.0]])
    sign_x = np.array([1.0, -1.0, 1.0, -1.0])  # (ux, theta_y) -> (w, w'): w' = -theta_y
    for e in range(ne):
        da, db = _node_dofs(e), _node_dofs(e + 1)
        ix = np.array([da[0], da[1], db[0], db[1]])  # ux, theta_y
        iy = np.array([da[2], da[3], db[2], db[3]])  # uy, theta_x
        it = np.array([da[4], db[4]])  # theta_z
        _scatter(K, ix, sign_x[:, None] * kb_x * sign_x[None, :])
        _scatter(K, iy, kb_y)
        _scatter(K, it, kt)
        for point in _element_points(e, le, (ix, iy, it), sign_x, ndof, mass_per_length, torsional_inertia_per_length):
            for values, value in zip(points, point):
                values.append(value)
    return K, points


def discretize_appendage(
    *,
    length,
    mass_per_length,
    ei_x,
    ei_y,
    gj,
    torsional_inertia_per_length,
    n_elements,
    tip_mass=0.0,
    tip_inertia=None,
    tip_offset=None,
    root_mass=0.0,
    root_inertia=None,
) -> MassModel:
    """Finite-element model of a clamped mast along -z with a rigid body at its tip.

    ``root_mass``/``root_inertia`` add the rigid shuttle at the origin (no elastic motion), so
    that the returned :class:`MassModel` holds the whole structure.  ``tip_mass = 0`` gives the
    bare cantilever (used by the analytic-limit tests).
    """
    tip_inertia = np.zeros((3, 3)) if tip_inertia is None else np.asarray(tip_inertia, float)
    tip_offset = np.zeros(3) if tip_offset is None else np.asarray(tip_offset, float)
    root_inertia = np.zeros((3, 3)) if root_inertia is None else np.asarray(root_inertia, float)
    ne = int(n_elements)
    le = length / ne
    ndof = DOF_PER_NODE * ne  # the root node (index 0) is clamped
    K, (masses, positions, phis, inertias, psis) = _assemble_mast(ne, le, ndof, ei_x, ei_y, gj, mass_per_length,
                                                                   torsional_inertia_per_length)
    phi_tip, psi_tip = _tip_shapes(_node_dofs(ne), ndof)
    tip_position = np.array([0.0, 0.0, -length])
    refl_position = tip_position + tip_offset
    refl_phi = phi_tip - skew(tip_offset) @ psi_tip  # u_R = u_tip + theta_tip x r
    if tip_mass > 0:
        masses.append(tip_mass)
        positions.append(refl_position)
        phis.append(refl_phi)
    if np.any(tip_inertia):
        inertias.append(tip_inertia)
        psis.append(psi_tip)
    if root_mass > 0:
        masses.append(root_mass)
        positions.append(np.zeros(3))
        phis.append(np.zeros((3, ndof)))
    if np.any(root_inertia):
        inertias.append(root_inertia)
        psis.append(np.zeros((3, ndof)))
    return MassModel(
        masses=np.asarray(masses, float),
        positions=np.asarray(positions, float),
        phi=np.asarray(phis, float),
        inertias=np.asarray(inertias, float),
        psi=np.asarray(psis, float),
        stiffness=K,
        reflector_phi=refl_phi,
        reflector_position=refl_position,
        tip_psi=psi_tip,
    )

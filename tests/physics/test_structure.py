"""Structure discretization: analytic limits and convergence of the frequencies."""

import math

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.optimize import brentq

import scole_gym
from scole_gym.physics.model import _full_mass_model, free_free_modes
from scole_gym.physics.parameters import OrbitParameters
from scole_gym.physics.structure import discretize_appendage

EB_ROOTS = np.array([1.8751040687, 4.6940911330, 7.8547574382])


def _cantilever(n_elements, tip_mass=0.0):
    # unit beam; the tiny torsional (and Rayleigh rotary) inertia keeps M regular and changes
    # the bending frequencies by less than 1e-5
    return discretize_appendage(
        length=1.0, mass_per_length=1.0, ei_x=1.0, ei_y=2.0, gj=1.0,
        torsional_inertia_per_length=1e-6, n_elements=n_elements, tip_mass=tip_mass,
    )


def _bending_frequencies(mm, plane):
    w2, v = sla.eigh(mm.stiffness, mm.mass_matrix_qq)
    dof = 0 if plane == "x" else 2  # ux or uy at the nodes
    in_plane = np.abs(v[dof::5]).sum(axis=0) > 1e-8 * np.abs(v).sum(axis=0)
    return np.sqrt(w2[in_plane])


def test_clamped_beam_matches_euler_bernoulli():
    mm = _cantilever(16)
    for plane, ei in (("x", 1.0), ("y", 2.0)):
        w = _bending_frequencies(mm, plane)[:3]
        exact = EB_ROOTS**2 * math.sqrt(ei / 1.0)
        np.testing.assert_allclose(w, exact, rtol=1e-4)


def test_clamped_beam_with_tip_mass_matches_characteristic_equation():
    mu = 1.0  # tip mass / beam mass
    mm = _cantilever(16, tip_mass=mu)

    def char(bl):  # 1 + cos cosh + mu bl (cos sinh - sin cosh) = 0
        return 1 + math.cos(bl) * math.cosh(bl) + mu * bl * (math.cos(bl) * math.sinh(bl) - math.sin(bl) * math.cosh(bl))

    roots = [brentq(char, a, b) for a, b in ((0.5, 2.0), (3.0, 5.0), (6.0, 8.0))]
    exact = np.array(roots) ** 2
    w = _bending_frequencies(mm, "x")[:3]
    np.testing.assert_allclose(w, exact, rtol=1e-4)


def test_free_free_frequencies_converge_and_match_scole():
    table = {}
    for ne in (4, 8, 16, 32):
        w, _ = free_free_modes(_full_mass_model(OrbitParameters(n_elements=ne)), 6)
        table[ne] = w / (2 * math.pi)
    # consistent-mass finite elements bound the frequencies from above: monotone convergence
    for a, b in ((4, 8), (8, 16), (16, 32)):
        assert np.all(table[b] <= table[a] * (1 + 1e-7))  # up to eigen-solver rounding
    # 16 elements (the default) agree with 32 to 1e-4 on the first six modes
    np.testing.assert_allclose(table[16], table[32], rtol=1e-4)
    # docs/scole.md section 1: first elastic modes near 0.28, 0.31, 0.81, 1.19, 2.05 Hz
    np.testing.assert_allclose(table[32][:5], [0.28, 0.31, 0.81, 1.19, 2.05], atol=0.006)


def test_mass_properties_of_the_whole_structure():
    p = OrbitParameters()
    mm = _full_mass_model(p)
    assert mm.total_mass == pytest.approx(p.shuttle_mass + p.mast_mass_per_length * p.mast_length + p.reflector_mass)
    # first moment: mast c.m. at -L/2 and the reflector at tip + offset
    expect = p.mast_mass_per_length * p.mast_length * np.array([0, 0, -p.mast_length / 2]) + p.reflector_mass * (
        np.array([0, 0, -p.mast_length]) + p.reflector_offset
    )
    np.testing.assert_allclose(mm.first_moment, expect, rtol=1e-12, atol=1e-9)
    Mqq = mm.mass_matrix_qq
    np.testing.assert_allclose(Mqq, Mqq.T, atol=1e-12 * np.abs(Mqq).max())
    assert np.linalg.eigvalsh(Mqq).min() > 0
    K = mm.stiffness
    np.testing.assert_allclose(K, K.T, atol=1e-12 * np.abs(K).max())
    assert np.linalg.eigvalsh(K).min() > 0  # clamped at the root: no rigid modes in q


def test_rigid_rotation_is_in_the_maps():
    """u = Phi q must reproduce a small rigid rotation of the mast about its root: a static check
    of the Hermite slopes, the torsion and the reflector offset map."""
    p = OrbitParameters(n_elements=4)
    mm = _full_mass_model(p)
    theta = np.array([1e-3, -2e-3, 3e-3])
    q = np.zeros(mm.n)
    for node in range(1, 5):
        s = node * p.mast_length / 4
        base = 5 * (node - 1)
        # rigid rotation theta of the point (0, 0, -s): u = theta x a
        u = np.cross(theta, [0, 0, -s])
        q[base + 0], q[base + 2] = u[0], u[1]
        q[base + 1], q[base + 3], q[base + 4] = theta[1], theta[0], theta[2]
    a = mm.positions
    expect = np.cross(theta, a)
    expect[:, 2] = 0.0  # axially rigid mast
    got = mm.phi @ q
    # the clamped root element cannot rotate rigidly; every element after it must
    mast = (np.abs(a[:, 0]) + np.abs(a[:, 1]) < 1e-12) & (-a[:, 2] > p.mast_length / 4)
    assert mast.sum() == 12
    np.testing.assert_allclose(got[mast], expect[mast], atol=1e-12)
    # the reflector c.m. moves with the tip rotation through its offset (z part included)
    np.testing.assert_allclose(mm.reflector_phi @ q, np.cross(theta, mm.reflector_position) * [1, 1, 1]
                               - [0, 0, np.cross(theta, [0, 0, -p.mast_length])[2]], atol=1e-12)


def test_model_frequencies_exposed():
    m = scole_gym.make_model("orbit", n_modes=6)
    assert m.frequencies_hz.shape == (6,)
    assert np.all(np.diff(m.frequencies_hz) > 0)
    lab = scole_gym.make_model("lab", n_modes=4)
    assert np.all(np.diff(lab.frequencies_hz) >= 0) and lab.frequencies_hz[0] > 0

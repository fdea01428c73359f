"""The laboratory model (Meirovitch, Quinn and Norris 1984, Eqs. 19-33): the analytic pendulum limit and the hanging equilibrium."""

import numpy as np
import pytest
import scipy.linalg as sla

import scole_gym
from scole_gym.physics.rotation import dcm


def _rigid_lab(**kw):
    # elasticity removed (mast 10^4 times stiffer), friction off, a very short taut cable so that
    # the ball joint B is effectively fixed
    from scole_gym.physics.parameters import LabParameters

    p = LabParameters()
    return scole_gym.make_model(
        "lab", n_modes=2, mast_ei_x=1e4 * p.mast_ei_x, mast_ei_y=1e4 * p.mast_ei_y, mast_gj=1e4 * p.mast_gj,
        friction_viscous=0.0, friction_coulomb=0.0, cable_length=0.01, n_cable_functions=1, **kw,
    )


def test_hanging_equilibrium_is_at_rest():
    m = scole_gym.make_model("lab")
    dyn = m.dynamics
    x = dyn.rest_state()
    f = dyn.rhs(0.0, x, np.zeros(5))
    assert np.abs(f).max() < 1e-10
    # B sits joint_offset above the (deflected) system c.m.
    # (the tensors are about B, so the c.m. is at S0/m = -e z)
    assert dyn.S0 / dyn.m == pytest.approx([0, 0, -m.params.joint_offset], abs=1e-12)


def test_small_swings_about_the_joint_at_sqrt_mge_over_I():
    m = _rigid_lab()
    dyn = m.dynamics
    mge = dyn.m * m.params.gravity * m.params.joint_offset
    J = dyn.rigid_inertia
    # matrix form of sqrt(m g e / I_B): stiffness m g e about the two horizontal axes, none about z
    w2 = sla.eigh(np.diag([mge, mge, 0.0]), J, eigvals_only=True)
    expect_hz = np.sqrt(w2[w2 > 1e-9]) / (2 * np.pi)
    np.testing.assert_allclose(m.frequencies_hz[:2], np.sort(expect_hz), rtol=2e-3)
    # and in the nonlinear simulation: a 0.5 degree swing about x has that period
    x = dyn.rest_state()
    x[:4] = [np.cos(np.radians(0.25)), np.sin(np.radians(0.25)), 0, 0]
    dt = 0.05
    integ = dyn.integrator(dt, 2)
    tilt = []
    for k in range(int(60 / dt)):
        x = integ.step(k * dt, x, np.zeros(5))
        tilt.append(dcm(x[:4])[2, 1])  # body y component of inertial z: the swing about x
    tilt = np.array(tilt)
    crossings = np.flatnonzero(np.diff(np.sign(tilt)) != 0)
    period = 2 * np.mean(np.diff(crossings)) * dt
    # the swing about x couples to y through the products of inertia: compare with the closest mode
    assert np.min(np.abs(1 / period - expect_hz)) / expect_hz.min() < 0.02


def test_lab_frequencies_include_pendulum_cable_and_elastic_modes():
    m = scole_gym.make_model("lab", n_modes=4)
    f = m.frequencies_hz
    assert f[0] < 0.1  # pendulum about B
    assert np.any((f > 0.2) & (f < 1.0))  # cable swing
    # the retained elastic modes appear among the suspended frequencies (shifted by gravity)
    for fm in m.modal_frequencies_hz[:2]:
        assert np.min(np.abs(f - fm) / fm) < 0.2

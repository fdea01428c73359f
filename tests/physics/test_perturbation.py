"""The perturbation model (Meirovitch, Quinn and Norris 1984, Eq. 34): linearization, discretization, agreement with the nonlinear model."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import scole_gym
from scole_gym.physics.rotation import dcm, rotvec_to_dcm


@pytest.mark.parametrize("config, t", [("orbit", 3.0), ("orbit", 9.0), ("lab", 1.0), ("lab", 2.5)])
def test_linearization_equals_finite_differences(config, t):
    m = scole_gym.make_model(config, n_modes=6)
    dyn, man = m.dynamics, m.maneuver("roll20")
    pm = m.perturbation(man, 0.05, man.duration + 0.5)
    A, B, d = pm.coefficients([t])
    C0, om0 = man.dcm(t), man.omega(t)
    u0 = m.reference_command(man)(t)
    n_p, n_x = dyn.n_p, pm.n_x

    def acc(dx, du):
        w = dx[3 + n_p :].copy()
        w[:3] += om0
        return dyn.accelerations(rotvec_to_dcm(dx[:3]) @ C0, dx[3 : 3 + n_p], w, u0 + du, t)

    h = 1e-6
    J = np.zeros((3 + n_p, n_x + 5))
    for j in range(n_x + 5):
        e = np.zeros(n_x + 5)
        e[j] = h * (1.0 if j < n_x else m.u_max[j - n_x])
        J[:, j] = (acc(e[:n_x], e[n_x:]) - acc(-e[:n_x], -e[n_x:])) / (2 * e[j])
    rows = slice(3 + n_p, None)
    np.testing.assert_allclose(A[0, rows], J[:, :n_x], rtol=1e-5, atol=1e-6 * np.abs(J[:, :n_x]).max())
    np.testing.assert_allclose(B[0, rows], J[:, n_x:], rtol=1e-5, atol=1e-6 * np.abs(J[:, n_x:]).max())
    # the forcing is the residual of the rigid maneuver in the nonlinear equations
    np.testing.assert_allclose(d[0, rows], acc(np.zeros(n_x), np.zeros(5)) - np.r_[man.omega_dot(t), np.zeros(n_p)], atol=1e-12)
    # the maneuver excites q: d(t) is far from zero in the elastic rows during the slew
    assert np.abs(d[0, 3 + n_p + 3 :]).max() > 1e-3


def test_mass_matrix_constant_and_gyroscopic_terms_time_varying():
    """Structure of the first-order system: at rest it is the free-free modal system (eigenvalues
    -zeta w +- i w sqrt(1-zeta^2)); during the slew the velocity-velocity block changes with
    omega0 (Coriolis), while the input matrix stays constant (constant mass matrix)."""
    m = scole_gym.make_model("orbit", n_modes=5, gravity_gradient=False)
    man = m.maneuver("roll20")
    pm = m.perturbation(man, 0.05, man.duration + 1)
    A, B, _ = pm.coefficients([0.0, 3.0, 6.0, man.duration + 0.5])
    n = m.n_modes
    lam = np.linalg.eigvals(A[3])
    elastic = lam[np.abs(lam) > 1e-6]
    w, z = m.modal_frequencies_rad, m.params.damping_ratio
    expect = np.concatenate([-z * w + 1j * w * np.sqrt(1 - z**2), -z * w - 1j * w * np.sqrt(1 - z**2)])
    np.testing.assert_allclose(np.sort_complex(elastic), np.sort_complex(expect), rtol=1e-9)
    vv = slice(3 + n, None)
    assert np.abs(A[1, vv, vv] - A[0, vv, vv]).max() > 1e-4  # Coriolis from omega0
    np.testing.assert_allclose(B[1], B[0], atol=1e-14 * np.abs(B[0]).max())
    np.testing.assert_allclose(B[2], B[0], atol=1e-14 * np.abs(B[0]).max())


@pytest.mark.parametrize("config, dt", [("orbit", 0.05), ("lab", 0.02)])
def test_discrete_step_equals_solve_ivp(config, dt):
    m = scole_gym.make_model(config, n_modes=6)
    man = m.maneuver("roll20")
    pm = m.perturbation(man, dt, man.duration + 1.0)
    rng = np.random.default_rng(0)
    # a window that contains the bang-bang switch
    k0 = int(man.duration / 2 / dt) - 3
    x = 1e-3 * rng.standard_normal(pm.n_x)
    xr = x.copy()
    worst = 0.0
    for k in range(k0, k0 + 6):
        du = rng.uniform(-1, 1, 5) * 0.05 * m.u_max
        x = pm.step(k, x, du)
        cuts = [k * dt, *[b for b in man.breakpoints if k * dt < b < (k + 1) * dt], (k + 1) * dt]
        for a, b in zip(cuts[:-1], cuts[1:]):
            sol = solve_ivp(lambda t, y: pm.rhs(t, y, du), (a, b), xr, method="DOP853", rtol=1e-10, atol=1e-13)
            xr = sol.y[:, -1]
        worst = max(worst, np.abs(x - xr).max() / np.abs(xr).max())
    assert worst < 1e-6


def test_perturbation_agrees_with_nonlinear_roll20():
    """Small feedback inputs along roll20 in orbit: pointing error and elastic energy agree."""
    m = scole_gym.make_model("orbit")
    dyn, man = m.dynamics, m.maneuver("roll20")
    dt = 0.05
    pm = m.perturbation(man, dt, 25.0)
    u0 = m.reference_command(man)
    tgt = m.target_los(man)
    rng = np.random.default_rng(1)
    du = rng.uniform(-1, 1, size=(pm.n_steps, 5)) * 0.01 * m.u_max
    integ = dyn.integrator(dt, 2, man.breakpoints)
    x, xp = dyn.rest_state(), np.zeros(pm.n_x)
    n = dyn.n
    rec = []
    for k in range(pm.n_steps):
        x = integ.step(k * dt, x, lambda t, k=k: u0(t) + du[k])
        xp = pm.step(k, xp, du[k])
        C, zeta, w = pm.configuration((k + 1) * dt, xp)
        rec.append((
            m.pointing_error_deg(dcm(x[:4]), x[4 : 4 + n], tgt), m.pointing_error_deg(C, zeta, tgt),
            m.elastic_energy(x[4 : 4 + n], x[7 + n :]), m.elastic_energy(zeta, w[3:]),
        ))
    pe_nl, pe_p, e_nl, e_p = np.array(rec).T
    after = dt * np.arange(1, pm.n_steps + 1) > man.duration
    # stated fractions: elastic energy within 1 % of its peak; pointing error after the slew within
    # 3 % of its peak there (the deviations are second order in the slew rate and the feedback)
    assert np.abs(e_nl - e_p).max() < 0.01 * e_nl.max()
    assert np.abs(pe_nl - pe_p)[after].max() < 0.03 * pe_nl[after].max()
    assert pe_nl[after].max() > 0.05  # the feedback really moved the structure off target


def test_perturbation_model_validates_substeps_and_caches():
    m = scole_gym.make_model("orbit", n_modes=4)
    man = m.maneuver("hold")
    with pytest.raises(ValueError, match="n_substeps must be an integer"):
        m.perturbation(man, 0.05, 1.0, n_substeps=0)
    a = m.perturbation(man, 0.05, 1.0)
    assert m.perturbation(man, 0.05, 1.0) is a


@pytest.mark.parametrize("gravity_gradient", [False, True])
def test_hold_at_rest(gravity_gradient):
    """Without gravity gradient rest is an equilibrium; with it the initial attitude (not a
    gravity-gradient equilibrium: Ixz != 0, offset reflector) feels a small constant forcing."""
    m = scole_gym.make_model("orbit", n_modes=4, gravity_gradient=gravity_gradient)
    pm = m.perturbation(m.maneuver("hold"), 0.05, 1.0)
    x = np.zeros(pm.n_x)
    for k in range(20):
        x = pm.step(k, x, np.zeros(5))
    if gravity_gradient:
        assert 1e-8 < np.abs(x).max() < 1e-3
    else:
        assert np.abs(x).max() < 1e-13

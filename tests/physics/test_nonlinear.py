"""Nonlinear equations: conservation laws, dissipation, the two implementations, the integrator."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import scole_gym
from scole_gym.physics.rotation import dcm


def _spinning_state(dyn, rng):
    """A large maneuver-like rate (0.06 rad/s, the peak roll rate Meirovitch, Quinn and Norris estimate) and elastic motion."""
    x = dyn.rest_state()
    n_p = dyn.n_p
    x[4 + n_p : 7 + n_p] = np.array([0.05, -0.025, 0.02])
    x[4 : 4 + n_p] = 0.05 * rng.standard_normal(n_p)
    x[7 + n_p :] = 0.05 * rng.standard_normal(n_p)
    return x


def test_orbit_energy_and_angular_momentum_conserved_100s():
    # damping, gravity gradient and inputs off; 4 modes keep solve_ivp fast
    m = scole_gym.make_model("orbit", n_modes=4, damping_ratio=0.0, gravity_gradient=False)
    dyn = m.dynamics
    x0 = _spinning_state(dyn, np.random.default_rng(0))
    u = np.zeros(5)
    sol = solve_ivp(lambda t, x: dyn.rhs(t, x, u), (0, 100), x0, method="DOP853", rtol=1e-10, atol=1e-12)
    assert sol.success
    X = sol.y.T
    E = dyn.energy(X)
    H = dyn.angular_momentum_inertial(X)
    # the elastic energy exchanges with the rotation (a real coupling), the total does not
    eta, etad = X[:, 4:8], X[:, 11:]
    assert np.ptp(dyn.elastic_energy(eta, etad)) > 1e-4 * E[0]  # 10^4 times the tolerance below
    assert np.abs(E / E[0] - 1).max() < 1e-8
    assert np.abs(H - H[0]).max() / np.linalg.norm(H[0]) < 1e-9


def test_lab_energy_conserved_with_gravity_and_cable():
    m = scole_gym.make_model(
        "lab", n_modes=3, damping_ratio=0.0, cable_damping_ratio=0.0,
        friction_viscous=0.0, friction_coulomb=0.0, n_cable_functions=1,
    )
    dyn = m.dynamics
    rng = np.random.default_rng(1)
    x0 = dyn.rest_state()
    n_p = dyn.n_p
    x0[4 + n_p : 7 + n_p] = [0.05, -0.03, 0.04]
    x0[4 : 4 + n_p] = 1e-3 * rng.standard_normal(n_p)
    u = np.zeros(5)
    sol = solve_ivp(lambda t, x: dyn.rhs(t, x, u), (0, 30), x0, method="DOP853", rtol=1e-10, atol=1e-12)
    E = dyn.energy(sol.y.T)
    # kinetic energy scale for the tolerance (E itself is measured from an arbitrary zero)
    scale = 0.5 * x0[4 + n_p : 7 + n_p] @ dyn.rigid_inertia @ x0[4 + n_p : 7 + n_p]
    assert np.abs(E - E[0]).max() < 1e-7 * scale


@pytest.mark.parametrize("config", ["orbit", "lab"])
def test_energy_never_increases_with_damping(config):
    # (one cable function in the lab keeps solve_ivp fast; the string modes are stiff)
    kw = {"gravity_gradient": False} if config == "orbit" else {"n_cable_functions": 1}
    m = scole_gym.make_model(config, n_modes=4, damping_ratio=0.05, **kw)
    dyn = m.dynamics
    x0 = dyn.rest_state()
    n_p = dyn.n_p
    x0[4 + n_p : 7 + n_p] = [0.03, -0.01, 0.02]
    x0[7 + n_p : 7 + n_p + 4] = 0.2
    u = np.zeros(5)
    sol = solve_ivp(lambda t, x: dyn.rhs(t, x, u), (0, 20), x0, method="DOP853", rtol=1e-10, atol=1e-12,
                    t_eval=np.linspace(0, 20, 801))
    E = dyn.energy(sol.y.T)
    scale = abs(E[0] - E.min()) + 1e-12
    assert E[-1] < E[0] - 0.1 * scale  # it does dissipate
    assert np.all(np.diff(E) <= 1e-9 * scale)  # and never gains


@pytest.mark.parametrize("config", ["orbit", "lab"])
def test_single_state_fast_path_equals_batched(config):
    m = scole_gym.make_model(config)
    dyn = m.dynamics
    rng = np.random.default_rng(2)
    for _ in range(3):
        x = dyn.rest_state()
        x[:4] = rng.standard_normal(4)
        x[:4] /= np.linalg.norm(x[:4])
        x[4:] = 0.01 * rng.standard_normal(x.size - 4)
        u = rng.uniform(-1, 1, 5) * m.u_max
        f1 = dyn.rhs(7.0, x, u)
        f2 = dyn.rhs(7.0, x[None], u[None])[0]
        np.testing.assert_allclose(f1, f2, rtol=1e-10, atol=1e-12 * np.abs(f2).max())


def test_lawson_integrator_converges_fourth_order():
    m = scole_gym.make_model("orbit", n_modes=6)
    dyn = m.dynamics
    man = m.maneuver("roll20")
    u0 = m.reference_command(man)
    x0 = dyn.rest_state()
    T = 8.0  # across the bang-bang switch at 6.48 s
    ref = solve_ivp(lambda t, x: dyn.rhs(t, x, u0(t)), (0, man.duration / 2), x0, method="DOP853", rtol=1e-11, atol=1e-13)
    ref = solve_ivp(lambda t, x: dyn.rhs(t, x, u0(t)), (man.duration / 2, T), ref.y[:, -1], method="DOP853", rtol=1e-11, atol=1e-13)
    errs = []
    for ns in (1, 2, 4):
        integ = dyn.integrator(0.1, ns, man.breakpoints)
        x = x0.copy()
        for k in range(80):
            x = integ.step(0.1 * k, x, u0)
        errs.append(np.abs(x - ref.y[:, -1]).max())
    print('Lawson errors for 1, 2, 4 substeps of 0.1 s:', errs)
    scale = np.abs(ref.y[:, -1]).max()
    assert errs[2] < errs[1] < errs[0]
    assert errs[0] / errs[2] > 50  # ~ 2^4 per halving (256 for two), allowing for the error constant
    assert errs[1] < 1e-4 * scale


def test_the_substeps_are_a_length_so_a_long_control_interval_keeps_the_accuracy():
    """The environments' Lawson-RK4 substeps are at most 25 ms long (5 ms in the laboratory),
    whatever the control interval: 10 s of a held command in 0.5 s steps (20 substeps each)
    match 10 s in 0.05 s steps and a DOP853 reference.  Two substeps per 0.5 s step, the former
    count per interval, are thousands of times farther off."""
    import gymnasium as gym

    m = scole_gym.make_model("orbit", n_modes=4)
    dyn = m.dynamics
    assert [dyn.lawson_substeps(dt) for dt in (0.05, 0.25, 0.5, 0.01)] == [2, 10, 20, 1]
    assert scole_gym.make_model("lab", n_modes=2).dynamics.lawson_substeps(0.02) == 4
    env = gym.make("scole_gym/OrbitSlew-v0", dynamics="nonlinear", control_dt=0.5, n_modes=4)
    assert env.unwrapped.task.sim.integ.n_substeps == 20
    with pytest.raises(ValueError, match="dt"):
        dyn.lawson_substeps(0.0)
    rng = np.random.default_rng(0)
    n_p = dyn.n_p
    x0 = dyn.rest_state()
    x0[4 + n_p : 7 + n_p] = [0.002, -0.001, 0.001]
    x0[4 : 4 + n_p] = 1e-3 * rng.standard_normal(n_p)
    x0[7 + n_p :] = 1e-3 * rng.standard_normal(n_p)
    u = 0.1 * m.u_max * np.array([1.0, -1.0, 1.0, 1.0, -1.0])
    T = 10.0
    ref = solve_ivp(lambda t, x: dyn.rhs(t, x, u), (0, T), x0, method="DOP853", rtol=1e-11, atol=1e-13).y[:, -1]

    def fly(dt, n_substeps):
        integ, x = dyn.integrator(dt, n_substeps, ()), x0.copy()
        for k in range(round(T / dt)):
            x = integ.step(dt * k, x, lambda t: u)
        return x

    scale = np.abs(ref).max()
    long, short = fly(0.5, dyn.lawson_substeps(0.5)), fly(0.05, dyn.lawson_substeps(0.05))
    err = np.abs(long - ref).max()
    print("error of 0.5 s steps, 20 and 2 substeps:", err, np.abs(fly(0.5, 2) - ref).max())
    assert np.abs(long - short).max() < 1e-9 * scale  # the same 25 ms substeps
    assert err < 1e-6 * scale  # measured 3.8e-7 of 11
    assert np.abs(fly(0.5, 2) - ref).max() > 1000 * err  # measured 4.4e-3: 11,000 times


def test_open_loop_roll20_reaches_target_attitude():
    """The zero-order command slews the (flexible) structure to the target: the LOS ends within
    a fraction of a degree of the target, and the remaining error is elastic ringing."""
    m = scole_gym.make_model("orbit")
    dyn = m.dynamics
    man = m.maneuver("roll20")
    assert man.duration == pytest.approx(12.96, abs=0.05)  # SCOLE: about 13 s
    assert man.peak_rate == pytest.approx(0.054, abs=0.003)  # Meirovitch, Quinn and Norris: about 0.06 rad/s
    u0 = m.reference_command(man)
    integ = dyn.integrator(0.05, 2, man.breakpoints)
    x = dyn.rest_state()
    tgt = m.target_los(man)
    pe = []
    for k in range(400):
        x = integ.step(0.05 * k, x, u0)
        pe.append(m.pointing_error_deg(dcm(x[:4]), x[4 : 4 + dyn.n], tgt))
    pe = np.array(pe)
    assert pe[0] > 19.0 and pe[-1] < 0.1
    assert np.all(np.abs(u0(np.linspace(0, man.duration, 500))[:, :3]) <= m.u_max[:3] * (1 + 1e-12))


@pytest.mark.parametrize("config", ["orbit", "lab"])
def test_reference_command_scalar_path_equals_batched(config):
    m = scole_gym.make_model(config, n_modes=3)
    for spec in ("roll20", "pitch90", ([1.0, 2.0, -1.0], 37.0)):
        man = m.maneuver(spec)
        u0 = m.reference_command(man)
        ts = np.linspace(-1.0, 1.2 * man.duration, 41)
        batched = u0(ts)
        scalar = np.array([u0(float(t)) for t in ts])
        np.testing.assert_allclose(scalar, batched, rtol=1e-12, atol=1e-12 * np.abs(batched).max())
        # within the limits at every instant
        assert np.all(np.abs(batched[:, :3]) <= m.u_max[:3] * (1 + 1e-12))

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


@pytest.mark.parametrize("config, n_modes", [("orbit", 10), ("lab", 10), ("orbit", 40)])
def test_one_state_takes_the_batch_s_fitted_equations(config, n_modes):
    """NonlinearDynamics.parts, the one definition of the fitted equations: one state (1-d
    arrays, its small vector algebra in Python floats; the laboratory's mass matrix by Cholesky)
    gives what the same state gives in a batch with others (columns; the laboratory's by
    elimination) to rounding, and what the formulas give (rhs of a 2-d state); rhs of a 1-d state
    is the fitted equations.  40 modes: one state's f through the blocks of nonzero
    coefficients, as a batch's."""
    m = scole_gym.make_model(config, n_modes=n_modes)
    dyn = m.dynamics
    rng = np.random.default_rng(2)
    B = 5
    x = np.tile(dyn.rest_state(), (B, 1))
    x[:, :4] = rng.standard_normal((B, 4))
    x[:, :4] /= np.linalg.norm(x[:, :4], axis=1, keepdims=True)
    x[:, 4:] = 0.01 * rng.standard_normal((B, x.shape[1] - 4))
    u = rng.uniform(-1, 1, (B, 5)) * m.u_max
    t = rng.uniform(0, 3000, B)
    d_b, w_b = dyn.parts(t, x[:, :4], x[:, 4:], u)
    n_p = dyn.n_p
    for i in range(B):
        d, w = dyn.parts(float(t[i]), x[i, :4], x[i, 4:], u[i])
        assert len(d) == 4 and w.shape == (3 + n_p,)
        np.testing.assert_allclose(d, d_b[i], rtol=1e-14, atol=1e-16)
        np.testing.assert_allclose(w, w_b[i], rtol=1e-11, atol=1e-13 * np.abs(w_b[i]).max())
        f1 = dyn.rhs(t[i], x[i], u[i])
        f2 = dyn.rhs(t[i], x[i][None], u[i][None])[0]
        np.testing.assert_allclose(f1[4 + n_p :], w, rtol=0, atol=0)
        np.testing.assert_allclose(f1, f2, rtol=1e-10, atol=1e-12 * np.abs(f2).max())


@pytest.mark.parametrize("q", [1e2, 1e6])
def test_a_state_far_outside_the_fit_diverges_as_in_a_batch(q):
    """The laboratory's mass matrix at modal coordinates of 1e2-1e6 (a diverging state) is not
    positive definite in floating point: one state's Cholesky factorization fails, and the step
    solves it as a batch of one, so the single env ends the episode as diverged, as the vector
    env does for the same copy, rather than raising LinAlgError."""
    from scole_gym.envs import LabSlewEnv
    from scole_gym.envs.vector import LabSlewVectorEnv

    single = LabSlewEnv(dynamics="nonlinear", n_modes=10)
    single.reset(seed=0)
    single.task.sim.x[..., 4:14] = q
    with np.errstate(all="ignore"):
        *_, terminated, truncated, info = single.step(np.zeros(5, np.float32))
    assert terminated and not truncated and info["diverged"]
    vec = LabSlewVectorEnv(num_envs=2, dynamics="nonlinear", n_modes=10)
    vec.reset(seed=0)
    vec.task.sim.x[0, 4:14] = q
    with np.errstate(all="ignore"):
        *_, terminated, truncated, info = vec.step(np.zeros((2, 5), np.float32))
    assert terminated.tolist() == [True, False] and np.asarray(info["diverged"]).tolist() == [True, False]
    # and the one state's equations are the batch of one's where the factorization fails
    dyn = scole_gym.make_model("lab", n_modes=10).dynamics
    x = dyn.rest_state()
    x[4:14] = q
    u = np.zeros(5)
    w = dyn.parts(0.0, x[:4], x[4:], u)[1]
    w1 = dyn.parts(np.zeros(1), x[None, :4], x[None, 4:], u[None])[1][0]
    np.testing.assert_allclose(w, w1, rtol=1e-9, atol=0)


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


# ---- the batched integrator (BatchedLawsonRK4) ------------------------------------------------
@pytest.mark.parametrize("config, n_modes", [("orbit", 4), ("lab", 3), ("orbit", 40)])
def test_batched_fitted_equations_equal_the_batched_formulas(config, n_modes):
    """NonlinearDynamics.parts over a batch (the fitted equations, the mass matrix solved
    through the Schur complement of its modal block) against rhs (the formulas); 40 modes."""
    dyn = scole_gym.make_model(config, n_modes=n_modes).dynamics
    rng = np.random.default_rng(4)
    B = 16
    x = np.tile(dyn.rest_state(), (B, 1))
    x[:, :4] = rng.standard_normal((B, 4))
    x[:, :4] /= np.linalg.norm(x[:, :4], axis=1, keepdims=True)
    x[:, 4:] = 0.02 * rng.standard_normal((B, dyn.n_x - 4))
    u = rng.uniform(-1, 1, (B, 5)) * scole_gym.make_model(config, n_modes=n_modes).u_max
    t = rng.uniform(0, 3000, B)
    d, wdot = dyn.parts(t, x[:, :4], x[:, 4:], u)
    ref = np.concatenate([dyn.rhs(t[i], x[i : i + 1], u[i : i + 1]) for i in range(B)])  # (the formulas: 2-d states)
    np.testing.assert_allclose(d, ref[:, :4], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(wdot, ref[:, 4 + dyn.n_p :], rtol=1e-10, atol=1e-12 * np.abs(ref).max())


def test_batched_lawson_equals_the_single_integrator_per_copy():
    """One BatchedLawsonRK4 step of copies on two structures, three maneuvers and their own
    times equals each copy's LawsonRK4.step (one state through the same lawson_substep and
    fitted equations) to rounding: intervals
    of 0.5 s (20 substeps) holding no breakpoint, the switch, the end of a slew, two
    breakpoints (a 0.3 s maneuver), or one at their start."""
    from scole_gym.physics.maneuver import Maneuver
    from scole_gym.physics.nonlinear import BatchedLawsonRK4

    models = [scole_gym.make_model("orbit", n_modes=4), scole_gym.make_model("orbit", n_modes=4, damping_ratio=0.02)]
    roll = models[0].maneuver("roll20")
    short = Maneuver(np.array([0.0, 0.6, 0.8]), roll.alpha * 0.15**2, roll.alpha)  # 0.3 s
    pitch = models[0].maneuver(([0.0, 1.0, 0.0], 10.0))
    mans = [roll, short, pitch]
    T = roll.duration
    dt = 0.5
    # (structure, maneuver, start time)
    copies = [(0, 0, T / 2 - 0.2), (0, 1, 0.0), (0, 0, 1.0), (1, 0, T - 0.25), (1, 1, 0.1), (1, 2, pitch.duration / 2),
              (0, 2, 3.3), (1, 0, T / 2 - 0.2)]
    s_idx = np.array([c[0] for c in copies])
    m_idx = np.array([c[1] for c in copies])
    t = np.array([c[2] for c in copies])
    B = len(copies)
    rng = np.random.default_rng(6)
    du = rng.uniform(-0.2, 0.2, (B, 5)) * models[0].u_max
    x = np.tile(models[0].dynamics.rest_state(), (B, 1))
    x[:, 4:] = 0.01 * rng.standard_normal((B, x.shape[1] - 4))
    u0 = [[m.reference_command(man) for man in mans] for m in models]
    ns = models[0].dynamics.lawson_substeps(dt)
    integs = [[m.dynamics.integrator(dt, ns, man.breakpoints) for man in mans] for m in models]
    bp = np.full((B, 3), np.inf)
    for i, m in enumerate(m_idx):
        bp[i, : len(mans[m].breakpoints)] = mans[m].breakpoints

    def u(tt, rows):  # tt (copies, k) -> (copies, k, 5)
        idx = np.arange(B)[rows] if rows is not None else np.arange(B)
        return np.array([[u0[s_idx[i]][m_idx[i]](float(tk)) + du[i] for tk in ti] for i, ti in zip(idx, tt)])

    batch = BatchedLawsonRK4([integs[0][0], integs[1][0]])
    xb, xs = x.copy(), x.copy()
    for step in range(3):
        xb = batch.step(t + step * dt, xb, u, s_idx, bp)
        for i in range(B):
            ui = lambda tt, i=i: u0[s_idx[i]][m_idx[i]](tt) + du[i]  # noqa: E731
            xs[i] = integs[s_idx[i]][m_idx[i]].step(t[i] + step * dt, xs[i], ui)
        scale = np.abs(xs).max(axis=1, keepdims=True)
        assert (np.abs(xb - xs) / scale).max() < 1e-12, step
    # a held command, no breakpoints
    plain = [m.dynamics.integrator(dt, ns) for m in models]
    ref = np.stack([plain[s].step(ti, xi, dui) for s, ti, xi, dui in zip(s_idx, t, x, du)])
    assert (np.abs(batch.step(t, x, du, s_idx) - ref) / np.abs(ref).max(axis=1, keepdims=True)).max() < 1e-12


def _spinning_batch(dyn, B, seed, elastic):
    rng = np.random.default_rng(seed)
    X = np.tile(dyn.rest_state(), (B, 1))
    n_p = dyn.n_p
    X[:, 4 + n_p : 7 + n_p] = rng.uniform(-0.05, 0.05, (B, 3))
    X[:, 4 : 4 + n_p] = elastic * rng.standard_normal((B, n_p))
    X[:, 7 + n_p :] = elastic * rng.standard_normal((B, n_p))
    return X


def test_batched_lawson_conserves_energy_and_angular_momentum_in_orbit():
    """No damping, no gravity gradient, no command: six spinning, vibrating copies for 100 s in
    the orbit env's 0.05 s steps (2 substeps), sampled every 0.25 s.  Energy and inertial
    angular momentum drift by 1.4e-9 of the kinetic energy and 4.7e-10 of |H| (Lawson-RK4's
    error at 25 ms; DOP853 at rtol 1e-10 holds 1e-8 and 1e-9 in
    test_orbit_energy_and_angular_momentum_conserved_100s), while 3.7e-4 of it moves between the
    rotation and the elastic motion: the bounds are 10 times the drifts."""
    from scole_gym.physics.nonlinear import BatchedLawsonRK4

    dyn = scole_gym.make_model("orbit", n_modes=4, damping_ratio=0.0, gravity_gradient=False).dynamics
    X = _spinning_batch(dyn, 6, 0, 0.05)
    n_p = dyn.n_p
    ke = np.einsum("bi,ij,bj->b", X[:, 4 + n_p : 7 + n_p], dyn.rigid_inertia, X[:, 4 + n_p : 7 + n_p]) / 2
    E0, H0 = dyn.energy(X), dyn.angular_momentum_inertial(X)
    el0 = dyn.elastic_energy(X[:, 4 : 4 + n_p], X[:, 7 + n_p :])
    batch = BatchedLawsonRK4([dyn.integrator(0.05, dyn.lawson_substeps(0.05))])
    dE = dH = d_el = 0.0
    for k in range(2000):
        X = batch.step(np.full(6, 0.05 * k), X, np.zeros((6, 5)))
        if k % 5:
            continue
        dE = max(dE, (np.abs(dyn.energy(X) - E0) / ke).max())
        dH = max(dH, (np.linalg.norm(dyn.angular_momentum_inertial(X) - H0, axis=1) / np.linalg.norm(H0, axis=1)).max())
        d_el = max(d_el, (np.abs(dyn.elastic_energy(X[:, 4 : 4 + n_p], X[:, 7 + n_p :]) - el0) / ke).max())
    print("energy, angular momentum, elastic energy:", dE, dH, d_el)
    assert d_el > 1e-5  # the elastic energy exchanges with the rotation, 10^3 times the bound below
    assert dE < 1.4e-8
    assert dH < 5e-9


def test_batched_lawson_conserves_energy_in_the_laboratory_to_fourth_order():
    """The laboratory without damping or friction (gravity and the cable on), four copies for
    5 s in its 0.02 s steps, sampled every 0.1 s: the energy drifts by 8.2e-7 of the kinetic
    energy with the env's 4 substeps and by 3.2e-8 with 8 (26 times less: fourth order, so the
    drift is the integrator's error, not a wrong term); the bounds: 12 times the drift, a ratio
    of at least 12."""
    from scole_gym.physics.nonlinear import BatchedLawsonRK4

    dyn = scole_gym.make_model("lab", n_modes=3, damping_ratio=0.0, cable_damping_ratio=0.0, friction_viscous=0.0,
                               friction_coulomb=0.0).dynamics
    X0 = _spinning_batch(dyn, 4, 1, 1e-3)
    n_p = dyn.n_p
    ke = np.einsum("bi,ij,bj->b", X0[:, 4 + n_p : 7 + n_p], dyn.rigid_inertia, X0[:, 4 + n_p : 7 + n_p]) / 2
    E0 = dyn.energy(X0)
    drift = []
    for ns in (4, 8):
        batch = BatchedLawsonRK4([dyn.integrator(0.02, ns)])
        X, d = X0.copy(), 0.0
        for k in range(250):
            X = batch.step(np.full(4, 0.02 * k), X, np.zeros((4, 5)))
            if k % 5 == 4:
                d = max(d, (np.abs(dyn.energy(X) - E0) / ke).max())
        drift.append(d)
    print("energy drift / kinetic energy, 4 and 8 substeps:", drift)
    assert drift[0] < 1e-5
    assert drift[0] / drift[1] > 12

"""The vibration energy (about the static deflection at the current attitude) and the env's
settled flag against the evaluator's settling time.

In the laboratory the structure hangs under gravity: at rest at a new attitude its modes sit at
a new static deflection, whose strain energy (0.36 J after roll20, against E_ref ~ 1.4e-3 J) is
not vibration.  The env measures the energy about that deflection, both for its settle test and
in the reward; in orbit nothing changes.
"""

import math

import numpy as np
import pytest

import scole_gym
from baselines import ENV_OPTIONS, make_baseline
from scole_gym.envs import LabSlewEnv, OrbitSlewEnv
from scole_gym.envs.slew import BatchedStepper
from scole_gym.evaluation import evaluate
from scole_gym.physics.rotation import cross, dcm, quat_from_axis_angle, rotvec_to_dcm

N_MODES = 6


def _attitudes(n=4, seed=0):
    """Random attitudes (inertial-to-body rotations) up to ~1 rad from upright, and upright."""
    rng = np.random.default_rng(seed)
    return [np.eye(3)] + [rotvec_to_dcm(v) for v in rng.normal(scale=0.6, size=(n, 3))]


def test_static_deflection_is_the_rest_state_of_the_nonlinear_equations():
    """At eta_s(C), with the cable straight, no rates and the shuttle holding the weight's moment
    about B, every acceleration of the nonlinear laboratory model vanishes; at eta = 0 (the
    upright deflection) tilted, they do not."""
    dyn = scole_gym.make_model("lab", n_modes=N_MODES).dynamics
    w = np.zeros(3 + dyn.n_p)
    for C in _attitudes():
        eta = dyn.static_deflection(C)
        g_b = C @ dyn.g_inertial
        S = dyn.S0 + dyn.P @ eta
        u = np.concatenate([-cross(S, g_b), [0.0, 0.0]])
        zeta = np.concatenate([eta, np.zeros(dyn.n_c)])
        assert np.abs(dyn.accelerations(C, zeta, w, u, 0.0)).max() < 1e-9
        if not np.allclose(C, np.eye(3)):
            u0 = np.concatenate([-cross(dyn.S0, g_b), [0.0, 0.0]])
            assert np.abs(dyn.accelerations(C, np.zeros(dyn.n_p), w, u0, 0.0)).max() > 1e-3
    # the modes are measured from the upright deflection; batched attitudes give the same
    assert np.abs(dyn.static_deflection(np.eye(3))).max() < 1e-10 * np.abs(dyn.static_deflection(_attitudes()[1])).max()
    Cs = np.stack(_attitudes())
    np.testing.assert_allclose(dyn.static_deflection(Cs), [dyn.static_deflection(C) for C in Cs], rtol=1e-12, atol=1e-18)


def test_vibration_energy_is_the_second_order_energy_about_the_equilibrium():
    """About the static equilibrium at a fixed attitude, the total mechanical energy of the
    nonlinear model (kinetic, strain, cable and the weight's potential: ``dynamics.energy``)
    has no first-order term in a modal displacement, and its second-order term is
    1/2 d' K d (K = diag(w^2)): the vibration energy's strain part.  The kinetic part is
    1/2 qdot' qdot for the mass-normalized modes; a structure at rest there has none."""
    model = scole_gym.make_model("lab", n_modes=N_MODES)
    dyn = model.dynamics
    n = dyn.n
    rng = np.random.default_rng(1)
    quat = quat_from_axis_angle(np.array([1.0, 0.3, -0.2]) / math.sqrt(1.13), 0.7)
    C = dcm(quat)
    eta_s = dyn.static_deflection(C)
    K = dyn.omega_modes**2

    def total(eta):
        x = dyn.rest_state(quat)
        x[4 : 4 + n] = eta
        return float(dyn.energy(x))

    d = rng.normal(size=n) * 1e-3 / dyn.omega_modes  # ~1e-6 J per mode
    e0, ep, em = total(eta_s), total(eta_s + d), total(eta_s - d)
    second = 0.5 * d @ (K * d)
    assert abs(ep - em) / 2 < 1e-6 * second  # no first-order term: an equilibrium
    assert (ep + em - 2 * e0) / 2 == pytest.approx(second, rel=1e-6)
    assert model.vibration_energy(C, eta_s + d, np.zeros(n)) == pytest.approx(ep - e0, rel=1e-5)
    assert model.vibration_energy(C, eta_s, np.zeros(n)) == 0.0
    v = rng.normal(size=n) * 1e-3
    assert model.vibration_energy(C, eta_s + d, v) == pytest.approx(second + 0.5 * v @ v, rel=1e-12)
    # about the upright deflection (the old measure) the same state holds the static sag
    assert model.elastic_energy(eta_s, np.zeros(n)) > 0.1


def _rest_at(env, k, dphi):
    """Put the env's (perturbation or nonlinear) simulator at rest at step k, attitude
    C = exp(-skew dphi) C0(k), the modes at their static deflection there."""
    task = env.unwrapped.task
    dyn = task.nominal_model.dynamics
    C = rotvec_to_dcm(dphi) @ task.C0_table[k]
    eta_s = dyn.static_deflection(C)
    sim = task.sim
    if sim.is_linear:
        x = np.zeros(sim.n_x)
        x[:3] = dphi
        x[3 : 3 + dyn.n] = eta_s
        if not task.feedforward:
            x[3 + dyn.n_p : 6 + dyn.n_p] = -task.om0_table[k]  # absolute rates zero
        sim.x = x[None, :]
    else:
        from scole_gym.envs.simulators import _quat_from_dcm

        x = dyn.rest_state(_quat_from_dcm(C))
        x[4 : 4 + dyn.n] = eta_s
        sim.x[0] = x
    sim.k[:] = k
    return task.measure(np.zeros((1, 5)), update=False), eta_s


@pytest.mark.parametrize(
    "dynamics, reference", [("perturbation", "bang-bang"), ("perturbation", "none"), ("nonlinear", "bang-bang")]
)
def test_lab_env_energy_is_zero_at_rest_at_the_current_attitude(dynamics, reference):
    """The env's energy is about the static deflection at the *current* attitude: zero at rest
    upright before the slew, at rest at the target after it, and at rest at an attitude off
    the nominal one mid-slew.  About the target's deflection it would be the static sag
    difference before the slew; about the upright one, after it (0.36 J, ~260 E_ref)."""
    env = LabSlewEnv(maneuver="roll20", dynamics=dynamics, reference=reference, n_modes=N_MODES)
    env.reset(seed=0)
    task = env.unwrapped.task
    k_end = int(math.ceil(task.maneuver.duration / task.dt)) + 1
    dyn = task.nominal_model.dynamics
    # off the nominal attitude only on the nonlinear dynamics: the perturbation model's own
    # equilibrium is first order in dphi (test_perturbation_equilibrium_off_the_nominal_attitude)
    tilt = np.array([0.05, -0.02, 0.03]) if dynamics == "nonlinear" else np.zeros(3)
    for k, dphi in ((0, np.zeros(3)), (k_end, np.zeros(3)), (k_end // 2, tilt)):
        m, eta_s = _rest_at(env, k, dphi)
        e_sag = float(dyn.elastic_energy(eta_s - dyn.static_deflection(task.C0_table[-1]), np.zeros(dyn.n)))
        assert m["elastic_energy_j"][0] < 1e-9 * task.energy_ref_j, (k, m["elastic_energy_j"][0])
        if k == 0:
            assert e_sag > 100 * task.energy_ref_j  # the target's deflection is not the upright one
    e_upright = float(dyn.elastic_energy(dyn.static_deflection(task.C0_table[k_end]), np.zeros(dyn.n)))
    assert e_upright > 100 * task.energy_ref_j


def test_perturbation_equilibrium_off_the_nominal_attitude():
    """On the perturbation dynamics, at rest after roll20 with an attitude error dphi: the state
    that the discrete model keeps still under shuttle moments alone (found by least squares from
    Phi, Gamma, c) has a vibration energy below 1e-3 E_ref, on the single-env fast path and the
    batched one (the measure takes the static deflection to first order in dphi; the model's
    own rest state differs from it by a term of second order in the sag, from linearizing
    M(q)^-1 f about the sagging nominal).  The upright measure gave it 260 E_ref."""
    kw = dict(maneuver="roll20", n_modes=N_MODES, terminate_on_settle=False)
    env, slow = LabSlewEnv(**kw), LabSlewEnv(**kw)
    slow.unwrapped.stepper = BatchedStepper(slow.unwrapped.task)
    task = env.unwrapped.task
    pm = task.sim.pm
    k = task.max_steps - 2
    n_x, n_p = pm.n_x, pm.n_p
    dphi = np.array([2e-3, -1e-3, 1.5e-3])
    # unknowns: zeta (n_p) and the shuttle moments (3); rates zero
    Phi, Gam, c = pm.Phi[k], pm.Gamma[k][:, :3], pm.c[k]
    lhs = np.hstack([(Phi - np.eye(n_x))[:, 3 : 3 + n_p], Gam]) / task.state_scale[:, None]
    rhs = -((Phi - np.eye(n_x))[:, :3] @ dphi + c) / task.state_scale
    sol, *_ = np.linalg.lstsq(lhs, rhs, rcond=None)
    assert np.abs(lhs @ sol - rhs).max() < 1e-6 * np.abs(rhs).max()  # a true equilibrium
    x = np.zeros(n_x)
    x[:3], x[3 : 3 + n_p] = dphi, sol[:n_p]
    u = np.zeros(5)
    u[:3] = sol[n_p:]
    for e in (env, slow):
        e.reset(seed=0)
        t = e.unwrapped.task
        t.sim.x = x[None, :]
        t.sim.k[:] = k
        _, _, _, _, info = e.step((u / t.u_max).astype(np.float32))
        assert info["elastic_energy_j"] < 1e-3 * t.energy_ref_j, info["elastic_energy_j"]
    n = task.nominal_model.n_modes
    e_upright = float(task.nominal_model.elastic_energy(x[3 : 3 + n], np.zeros(n)))
    assert e_upright > 100 * task.energy_ref_j


def test_orbit_energy_is_the_elastic_energy_and_unchanged():
    """In orbit no uniform gravity acts on the structure: the static deflection is zero and the
    env's energy is the elastic energy of the state, 1/2 sum(qdot^2 + w^2 q^2), on both paths.
    The gravity gradient's own static deflection (not subtracted) is below 1e-5 E_ref."""
    env = OrbitSlewEnv(n_modes=N_MODES, randomize={"initial": 3.0}, max_time_s=5.0)
    task = env.unwrapped.task
    model = task.nominal_model
    dyn = model.dynamics
    assert dyn.static_deflection_map is None and not np.any(dyn.static_deflection(np.eye(3)))
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    n, n_p = dyn.n, dyn.n_p
    for _ in range(30):
        _, _, te, tr, info = env.step(rng.uniform(-1, 1, 5).astype(np.float32))
        x = task.current()[0][0]
        want = 0.5 * np.sum(x[6 + n_p : 6 + n_p + n] ** 2 + dyn.omega_modes**2 * x[3 : 3 + n] ** 2)
        assert info["elastic_energy_j"] == pytest.approx(want, rel=1e-12)
    # the gravity-gradient modal force at rest (n^2 int Phi'(3 o o' - I) r dm), for the mast
    # along the local vertical and across it: its static deflection's strain energy
    z = lambda k: np.zeros((1, k))  # noqa: E731
    for o in np.eye(3):
        f = dyn._reference_terms(z(n), z(3), z(n), z(5), o[None])[0][0, 3:]
        assert 0.5 * np.sum(f**2 / dyn.omega_modes**2) < 1e-5 * task.energy_ref_j


def _lab_kwargs(name, maneuver, dynamics):
    return {"maneuver": maneuver, "dynamics": dynamics, **ENV_OPTIONS[name]}


@pytest.mark.parametrize(
    "name, dynamics", [("lqr", "perturbation"), ("time-optimal", "perturbation"), ("lqr", "nonlinear")]
)
def test_lab_roll20_env_settled_flag_agrees_with_the_evaluator(name, dynamics):
    """LabSlew roll20 (the default 10 modes): the env's own flag (info["settled"], recorded by
    the evaluator as env_settle_time_s) comes on within 10 % of the evaluator's settling time
    (the pointing error stays within 0.02 deg from then on, to the end of the record).
    TimeOptimal on the nonlinear dynamics (its shooting correction takes ~10 s) is measured by
    benchmarks/settling_agreement.py (docs/settling.md); pitch90: the test below."""
    kw = _lab_kwargs(name, "roll20", dynamics)
    res = evaluate(lambda env: make_baseline(name, env), "lab", env_kwargs=kw, progress=False)
    ep = res.episodes[0]
    assert math.isfinite(ep["settling_time_s"]) and ep["env_settled"], ep["env_settle_time_s"]
    assert abs(ep["env_settle_time_s"] - ep["settling_time_s"]) <= 0.1 * ep["settling_time_s"], (
        ep["env_settle_time_s"], ep["settling_time_s"])


@pytest.mark.slow
@pytest.mark.parametrize("name", ["lqr", "time-optimal"])
def test_lab_pitch90_env_settled_flag_agrees_with_the_evaluator(name):
    """LabSlew pitch90, perturbation dynamics (the slow slew, where gravity's moment on the tilting
    article is largest): the env's flag within 10 % of the evaluator's settling time."""
    res = evaluate(lambda env: make_baseline(name, env), "lab", env_kwargs=_lab_kwargs(name, "pitch90", "perturbation"), progress=False)
    ep = res.episodes[0]
    assert math.isfinite(ep["settling_time_s"]) and ep["env_settled"], ep["env_settle_time_s"]
    assert abs(ep["env_settle_time_s"] - ep["settling_time_s"]) <= 0.1 * ep["settling_time_s"], (
        ep["env_settle_time_s"], ep["settling_time_s"])


def test_lab_roll20_open_loop_is_never_settled():
    """The open-loop bang-bang slew leaves the mast ringing: no settling time, and the flag
    never comes on (the relaxed test does not flag a passing or ringing structure)."""
    kw = _lab_kwargs("bang-bang", "roll20", "perturbation")
    res = evaluate(lambda env: make_baseline("bang-bang", env), "lab", env_kwargs=kw, progress=False)
    ep = res.episodes[0]
    assert ep["settling_time_s"] == math.inf and not ep["env_settled"]

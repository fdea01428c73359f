"""Structural variants (``randomize``) mean what the nominal model means.

A variant's modes are matched to the nominal's by the modal assurance criterion (signs, and
order where frequencies cross: ``make_model(..., align_modes_to=nominal)``), so that a feedback
designed on the nominal model reads a variant's modal coordinates as the same motions; the
pointing error, the vibration energy and the sensors are those of the structure that flies.

Before the alignment the eigensolver's signs were kept: a 0.1 % stiffness change flipped most
modes, and every feedback on such a variant diverged (~50 deg off at the end of roll20).
"""

import gymnasium as gym
import numpy as np
import pytest

import scole_gym  # noqa: F401
from baselines import BASELINES, ENV_OPTIONS, make_baseline
from scole_gym.envs.library import model_key
from scole_gym.evaluation import evaluate
from scole_gym.physics import make_model

IDS = {"orbit": "scole_gym/OrbitSlew-v0", "lab": "scole_gym/LabSlew-v0"}


def _variant_params(model, stiffness=(1.0, 1.0, 1.0), mass=(1.0, 1.0)):
    p = model.params
    return dict(mast_ei_x=p.mast_ei_x * stiffness[0], mast_ei_y=p.mast_ei_y * stiffness[1], mast_gj=p.mast_gj * stiffness[2],
                reflector_mass=p.reflector_mass * mass[0], mast_mass_per_length=p.mast_mass_per_length * mass[1])


# ---- the alignment, as linear algebra ----------------------------------------------------------
@pytest.mark.parametrize("config", ["orbit", "lab"])
def test_aligned_modes_are_the_variants_own_modes_in_the_nominals_meaning(config):
    from scole_gym.physics.model import _effective_mass

    nom = make_model(config, n_modes=10)
    var = make_model(config, n_modes=10, align_modes_to=nom, **_variant_params(nom, (1.0007, 0.9996, 1.0009), (0.9993, 1.0005)))
    mm = var.full_mass_model
    M = _effective_mass(mm)
    V, w = var.mode_shapes, var.modal_frequencies_rad
    # still the variant's eigenpairs, mass-normalized
    resid = mm.stiffness @ V - (M @ V) * w**2
    assert np.max(np.abs(resid)) <= 1e-8 * np.max(np.abs(mm.stiffness @ V))
    np.testing.assert_allclose(V.T @ M @ V, np.eye(10), atol=1e-9)
    # each one the nominal's mode, with its sign: the cross-orthogonality is near the identity
    cross = nom.mode_shapes.T @ M @ V
    assert np.all(np.diag(cross) > 0.99), np.diag(cross)
    assert np.all(var.mode_mac > 0.999) and np.all(var.mode_mac <= 1.0 + 1e-12), var.mode_mac
    np.testing.assert_allclose(var.modal_frequencies_hz, nom.modal_frequencies_hz, rtol=1e-3)


def test_a_crossing_of_frequencies_keeps_each_modes_meaning():
    """Stiffer in x, softer in y by 20 %: the first two (bending) modes cross; the aligned
    variant keeps the nominal's order, so its frequencies are no longer ascending."""
    nom = make_model("orbit", n_modes=10)
    kw = _variant_params(nom, (1.2, 0.8, 0.8))
    own = make_model("orbit", n_modes=10, **kw)  # aligned to nothing: ascending
    var = make_model("orbit", n_modes=10, align_modes_to=nom, **kw)
    assert np.all(np.diff(own.modal_frequencies_hz) > 0)
    w = var.modal_frequencies_hz
    assert w[0] > w[1], w  # crossed: mode 1 of the nominal is now the higher one
    # the same two eigenvalues (the two solves keep different subsets: agreement to ~1e-9)
    np.testing.assert_allclose(np.sort(w[:2]), own.modal_frequencies_hz[:2], rtol=1e-7)
    assert np.all(var.mode_mac[:2] > 0.9), var.mode_mac


def test_aligned_to_itself_is_the_model_and_bad_references_are_refused():
    nom = make_model("orbit", n_modes=6)
    same = make_model("orbit", n_modes=6, align_modes_to=nom)
    # (the aligned solve keeps more eigenpairs than the plain one: they agree to ~1e-9, not in every bit)
    np.testing.assert_allclose(same.mode_shapes, nom.mode_shapes, atol=1e-7 * np.abs(nom.mode_shapes).max())
    np.testing.assert_allclose(same.modal_frequencies_rad, nom.modal_frequencies_rad, rtol=1e-7)
    np.testing.assert_allclose(same.mode_mac, 1.0, atol=1e-9)
    with pytest.raises(ValueError, match="n_modes"):
        make_model("orbit", n_modes=4, align_modes_to=nom)
    with pytest.raises(ValueError, match="config"):
        make_model("lab", n_modes=6, align_modes_to=nom)
    with pytest.raises(ValueError, match="SCOLEModel"):
        make_model("orbit", n_modes=6, align_modes_to="nominal")
    with pytest.raises(ValueError, match="aligned to nothing"):
        make_model("orbit", n_modes=6, align_modes_to=same)


def test_the_disk_cache_key_names_the_alignment():
    """A variant's perturbation models are cached under a key that names the model its modes
    are aligned to: an unaligned model of the same parameters (as built before) misses."""
    nom = make_model("orbit", n_modes=4)
    kw = _variant_params(nom, (1.001, 1.0, 1.0))
    man = nom.maneuver("roll20")
    a = model_key(make_model("orbit", n_modes=4, align_modes_to=nom, **kw), man, 0.05, 20.0, None, True)
    b = model_key(make_model("orbit", n_modes=4, **kw), man, 0.05, 20.0, None, True)
    assert a != b


# ---- what the env measures of a variant ---------------------------------------------------------
def _variant_episode(env, want=1, start=0):
    """Reset ``env`` with the first seed from ``start`` on whose episode flies structure ``want``."""
    for seed in range(start, start + 200):
        obs, info = env.reset(seed=seed)
        if int(env.unwrapped.task.variant[0]) == want:
            return seed, obs, info
    raise AssertionError(f"no seed in [{start}, {start + 200}) draws structure {want}")


@pytest.mark.parametrize("config", ["orbit", "lab"])
def test_the_measurement_is_of_the_structure_that_flies(config):
    """The pointing error and the vibration energy of a variant's episode equal the variant
    model's own (``SCOLEModel.pointing_error_deg`` and ``vibration_energy``: its LOS geometry,
    its frequencies), computed from the state apart from the task's tables, and differ from
    the nominal model's for a 10 % change."""
    env = gym.make(IDS[config], maneuver="roll20", n_modes=6, randomize={"stiffness": 0.1, "mass": 0.1, "n_variants": 1})
    _variant_episode(env)
    task = env.unwrapped.task
    var, nom = task.models[1], task.models[0]
    rng = np.random.default_rng(3)
    for _ in range(6):
        _, _, _, _, info = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
    x = task.current()[0][0]
    n, n_p = var.n_modes, var.dynamics.n_p
    k = int(task.sim.k[0])
    C = _exp_minus_skew(x[:3]) @ task.problem.C0_table[k]  # the perturbed attitude C = exp(-skew dphi) C0
    zeta, zeta_dot = x[3 : 3 + n], x[6 + n_p : 6 + n_p + n]
    target = nom.target_los(task.problem.target_maneuver)
    pe_var = var.pointing_error_deg(C, zeta, target)
    assert info["pointing_error_deg"] == pytest.approx(float(pe_var), rel=1e-9, abs=1e-12)
    assert abs(float(nom.pointing_error_deg(C, zeta, target)) - float(pe_var)) > 1e-6
    if config == "orbit":
        e_var = var.vibration_energy(C, zeta, zeta_dot)
        assert info["elastic_energy_j"] == pytest.approx(float(e_var), rel=1e-9)
        assert abs(float(nom.vibration_energy(C, zeta, zeta_dot)) - float(e_var)) > 1e-6 * float(e_var)


def _skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def _exp_minus_skew(phi):
    from scipy.linalg import expm

    return expm(-_skew(phi))


def test_the_sensors_read_the_structure_that_flies():
    """The reflector's rate gyro reads the shuttle's rate plus the tip's rotation rate of the
    variant's own mode shapes (Psi_tip V eta_dot), not the nominal's."""
    kw = dict(maneuver="roll20", n_modes=6, observation="sensors", sensor_noise={"gyro": 0.0, "accel": 0.0, "los": 0.0})
    env = gym.make(IDS["orbit"], randomize={"stiffness": 0.1, "mass": 0.1, "n_variants": 1}, **kw)
    _variant_episode(env)
    task = env.unwrapped.task
    var, nom = task.models[1], task.models[0]
    rng = np.random.default_rng(5)
    for _ in range(8):
        env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
    x = task.current()[0][0]
    n, n_p = var.n_modes, var.dynamics.n_p
    y = task.sensors(task.current()[0], task.sim.k * task.dt, None)[0]
    dom, etad = x[3 + n_p : 6 + n_p], x[6 + n_p : 6 + n_p + n]
    tip_var = var.full_mass_model.tip_psi @ var.mode_shapes
    tip_nom = nom.full_mass_model.tip_psi @ nom.mode_shapes
    np.testing.assert_allclose(y[3:6], dom + tip_var @ etad, rtol=1e-10, atol=1e-14)
    assert np.max(np.abs(y[3:6] - (dom + tip_nom @ etad))) > 1e-4 * np.max(np.abs(tip_var @ etad))


# ---- continuity and survival of the baselines -----------------------------------------------------
CONTINUITY_CASES = [(c, d) for c in ("orbit", "lab") for d in ("perturbation", "nonlinear")]


@pytest.mark.slow
@pytest.mark.parametrize("config, dynamics", CONTINUITY_CASES, ids=[f"{c}-{d}" for c, d in CONTINUITY_CASES])
def test_a_small_variant_changes_every_baselines_flight_a_little(config, dynamics):
    """A 0.1 % change of the stiffness changes every baseline's roll20 settling time
    by at most one control step (and the final error a little), on both configurations and both
    dynamics: the controller is built once from the nominal model and flown on the nominal
    structure and on the variant."""
    rnd = {"stiffness": 0.001, "n_variants": 1}
    failures = []
    for name in BASELINES:
        kw = dict(ENV_OPTIONS.get(name, {}), maneuver="roll20", dynamics=dynamics, n_modes=4, terminate_on_settle=False)
        env = gym.make(IDS[config], randomize=rnd, **kw)
        seed_nom, _, _ = _variant_episode(env, want=0)
        seed_var, _, _ = _variant_episode(env, want=1)
        controller = make_baseline(name, env)
        res = evaluate(controller, IDS[config], episodes=1, seed=seed_nom, env_kwargs=dict(kw, randomize=rnd), progress=False)
        res_v = evaluate(controller, IDS[config], episodes=1, seed=seed_var, env_kwargs=dict(kw, randomize=rnd), progress=False)
        a, b = res.episodes[0], res_v.episodes[0]
        dt = env.unwrapped.task.dt
        ok = (a["settled"] == b["settled"] and not b["diverged"]
              and (not a["settled"] or abs(a["settling_time_s"] - b["settling_time_s"]) <= dt + 1e-9)
              and abs(a["final_pointing_error_deg"] - b["final_pointing_error_deg"])
              <= 1e-3 + 0.02 * a["final_pointing_error_deg"])
        if not ok:
            failures.append(f"{name}: nominal {a['settling_time_s']} s ({a['final_pointing_error_deg']:.3g} deg), "
                            f"variant {b['settling_time_s']} s ({b['final_pointing_error_deg']:.3g} deg)")
        env.close()
    assert not failures, "; ".join(failures)


SURVIVAL = {"initial": 1.0, "stiffness": 0.1, "mass": 0.1, "damping": 0.5, "n_variants": 8}


@pytest.mark.slow
@pytest.mark.parametrize("config", ["orbit", "lab"])
@pytest.mark.parametrize("name", ["tracking-lqr", "lqr"])
def test_the_lqr_family_survives_a_structure_known_to_10_percent(name, config):
    """At +-10 % stiffness and mass and +-50 % damping (8 variants and the nominal, the initial
    state randomized), TrackingLQR and LQR designed on the nominal model settle at least 18 of
    20 episodes of roll20 on the perturbation dynamics, and none diverges (measured: 20 of 20)."""
    res = evaluate(lambda env: make_baseline(name, env), IDS[config], episodes=20, seed=930000,
                   env_kwargs={"maneuver": "roll20", "randomize": SURVIVAL}, progress=False)
    settled = sum(ep["settled"] for ep in res.episodes)
    assert not any(ep["diverged"] for ep in res.episodes)
    assert settled >= 18, [round(ep["final_pointing_error_deg"], 4) for ep in res.episodes]
    assert max(ep["final_pointing_error_deg"] for ep in res.episodes) < 0.02


def test_a_variants_library_is_built_on_its_aligned_modes(tmp_path, monkeypatch):
    """The maneuver library of a variant is built (in a worker's way: the model made again from
    its parameters and the nominal's) on the aligned modes: its maps equal the variant's own
    perturbation model, and a second build reads them from the disk cache, bit for bit."""
    from scole_gym.envs.library import CACHE_ENV, perturbation_models
    from scole_gym.physics.perturbation import PerturbationModel

    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    nom = make_model("orbit", n_modes=4)
    var = make_model("orbit", n_modes=4, align_modes_to=nom, **_variant_params(nom, (1.04, 0.97, 1.02)))
    mans = [nom.maneuver(((1.0, 0.0, 0.0), 10.0)), nom.maneuver(((0.0, 1.0, 0.0), 5.0))]
    pms = perturbation_models(var, mans, 0.05, 15.0, workers=1, progress=False)
    ref = PerturbationModel(var.dynamics, mans[1], var.reference_command(mans[1]), 0.05, 15.0)
    np.testing.assert_allclose(pms[1].Phi, ref.Phi, rtol=0, atol=1e-12)
    np.testing.assert_allclose(pms[1].Gamma, ref.Gamma, rtol=1e-12, atol=1e-18)
    assert len(list(tmp_path.glob("perturbation-*.npz"))) == 2
    var2 = make_model("orbit", n_modes=4, align_modes_to=nom, **_variant_params(nom, (1.04, 0.97, 1.02)))
    var2.__dict__.pop("_pinned_perturbations", None)
    var2._perturbation_cache.clear()
    again = perturbation_models(var2, mans, 0.05, 15.0, workers=1, progress=False)
    assert np.array_equal(again[0].Phi, pms[0].Phi) and np.array_equal(again[1].c, pms[1].c)

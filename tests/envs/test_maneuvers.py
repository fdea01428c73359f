"""The maneuver distribution: the library it is drawn from, the draws, the observation's target,
the per-copy maneuvers of the batched envs and the disk cache of the perturbation models.

Small models (2 modes, short records) and libraries of a few maneuvers keep it fast; the suite's
cache directory is a temporary one (``tests/conftest.py``).
"""

import math
import os

import gymnasium as gym
import numpy as np
import pytest
from scipy import stats

import scole_gym  # noqa: F401  (registers the ids)
from scole_gym.envs import OrbitSlewEnv
from scole_gym.envs.library import CACHE_ENV, WORKERS_ENV, model_key, perturbation_model, perturbation_models
from scole_gym.envs.maneuvers import MANEUVER_STREAM, maneuver_set, pair_of_info, resolve
from scole_gym.physics import make_model

ENV_ID = "scole_gym/OrbitSlew-v0"
RANDOM = {"axis": "random", "angle_deg": [5.0, 30.0], "n": 4, "seed": 3}
SMALL = {"n_modes": 2, "max_time_s": 3.0}


def _maneuver_of(info):
    axis, angle = pair_of_info(info["maneuver"])
    return np.asarray(axis), angle


# ---- the option --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "bad, match",
    [
        ({"axis": "random", "angle_deg": [30.0, 5.0]}, r"angle_deg=\[30.0, 5.0\].*reversed"),
        ({"axis": "random", "angle_deg": [5.0, 5.0]}, r"angle_deg=\[5.0, 5.0\].*empty"),
        ({"axis": "random", "angle_deg": [0.0, 5.0]}, r"angle_deg=\[0.0, 5.0\].*inside \(0, 180\]"),
        ({"axis": "random", "angle_deg": [5.0, 190.0]}, r"angle_deg=\[5.0, 190.0\].*inside \(0, 180\]"),
        ({"axis": [0.0, 0.0, 0.0], "angle_deg": [5.0, 10.0]}, r"axis=\[0.0, 0.0, 0.0\].*non-zero length"),
        ({"axis": "random", "angle_deg": [5.0, 10.0], "speed": 2}, r"key='speed'.*\['axis', 'angle_deg', 'n', 'seed'\]"),
        ({"axis": "sideways", "angle_deg": [5.0, 10.0]}, r"axis='sideways'.*'random' or a 3-vector"),
        ({"axis": "random", "angle_deg": [5.0, 10.0], "n": 0}, r"n=0"),
        ({"axis": "random", "angle_deg": [5.0, 10.0], "seed": -1}, r"seed=-1"),
        ({"axis": "random"}, r"'axis' and 'angle_deg'"),
        ([], r"non-empty list"),
        (["roll20", "yaw7"], r"maneuver='yaw7'"),
    ],
)
def test_bad_distribution_specs_name_the_value(bad, match):
    with pytest.raises(ValueError, match=match):
        maneuver_set(bad)
    with pytest.raises(ValueError, match=match):
        gym.make(ENV_ID, maneuver=bad, **SMALL)


def test_the_library_is_drawn_from_its_own_seed():
    a, b = maneuver_set(RANDOM), maneuver_set(dict(RANDOM))
    assert a.maneuvers == b.maneuvers and len(a) == 4
    other = maneuver_set({**RANDOM, "seed": 4})
    assert other.maneuvers != a.maneuvers
    for axis, angle in a.maneuvers:
        assert np.linalg.norm(axis) == pytest.approx(1.0, abs=1e-12) and 5.0 <= angle <= 30.0
    fixed = maneuver_set({"axis": [0.0, 0.0, 2.0], "angle_deg": [5.0, 10.0], "n": 3})
    assert all(axis == (0.0, 0.0, 1.0) for axis, _ in fixed.maneuvers)
    assert fixed.contains(((0, 0, 1), 7.0)) and not fixed.contains(((0, 0, 1), 12.0)) and not fixed.contains(((1, 0, 0), 7.0))
    assert a.contains(((1, 1, 0), 10.0)) and not a.contains(((1, 1, 0), 40.0))
    # a list is its own library; a fixed maneuver the one-point case, not a distribution
    lst = maneuver_set(["roll20", ((0, 0, 1), 10.0)])
    assert lst.maneuvers == ("roll20", ((0.0, 0.0, 1.0), 10.0)) and lst.distribution
    assert not maneuver_set("roll20").distribution and len(maneuver_set(((0, 1, 0), 5.0))) == 1


def _archimedes(n, seed):
    """Directions uniform on the sphere by another construction than the library's (normalized
    Gaussian vectors): z uniform on [-1, 1] and the azimuth uniform (Archimedes' theorem)."""
    rng = np.random.default_rng(seed)
    z, az = rng.uniform(-1, 1, n), rng.uniform(-math.pi, math.pi, n)
    r = np.sqrt(1 - z**2)
    return np.stack([r * np.cos(az), r * np.sin(az), z], axis=1)


def test_the_axes_are_uniform_on_the_sphere():
    """A library of 1000 random axes from a fixed seed against directions uniform by Archimedes'
    construction, on statistics that see the whole sphere: z, the azimuth, and the largest
    absolute coordinate (small where directions crowd the cube's diagonals); each must pass
    Kolmogorov-Smirnov at the 1 % level, and the angles must be uniform in the range.  The test
    can fail: the same statistics reject directions uniform in the cube, then normalized."""
    lib = maneuver_set({"axis": "random", "angle_deg": [5.0, 30.0], "n": 1000, "seed": 11})
    axes = np.array([a for a, _ in lib.maneuvers])
    angles = np.array([t for _, t in lib.maneuvers])
    ref = _archimedes(100_000, 2024)

    def pvalues(a):
        return (stats.ks_2samp(a[:, 2], ref[:, 2]).pvalue,
                stats.ks_2samp(np.arctan2(a[:, 1], a[:, 0]), np.arctan2(ref[:, 1], ref[:, 0])).pvalue,
                stats.ks_2samp(np.abs(a).max(axis=1), np.abs(ref).max(axis=1)).pvalue)

    assert min(pvalues(axes)) > 0.01, pvalues(axes)
    assert stats.kstest(angles, stats.uniform(5.0, 25.0).cdf).pvalue > 0.01
    cube = np.random.default_rng([MANEUVER_STREAM, 11]).uniform(-1, 1, (1000, 3))
    cube /= np.linalg.norm(cube, axis=1, keepdims=True)
    assert min(pvalues(cube)) < 1e-6, pvalues(cube)


# ---- the environments ----------------------------------------------------------------------------
def test_same_seed_same_maneuver_single_vector_and_batched():
    env = gym.make(ENV_ID, maneuver=RANDOM, **SMALL)
    lib = maneuver_set(RANDOM).maneuvers
    seen = {}
    for seed in range(12):
        _, info = env.reset(seed=seed)
        axis, angle = _maneuver_of(info)
        _, again = env.reset(seed=seed)
        assert pair_of_info(again["maneuver"]) == pair_of_info(info["maneuver"])
        seen[seed] = pair_of_info(info["maneuver"])
        # it is the library's maneuver of the index info gives, the task's
        j = info["maneuver"]["index"]
        assert type(j) is int and j == env.unwrapped.task.m_idx[0]
        np.testing.assert_allclose(axis, resolve(lib[j])[0], rtol=1e-12)
        assert angle == pytest.approx(resolve(lib[j])[1])
    assert len(set(seen.values())) >= 3  # 12 draws from 4 maneuvers
    # the vector env: copy i is the single env reset with seed s + i
    venv = gym.make_vec(ENV_ID, num_envs=4, vectorization_mode="vector_entry_point", maneuver=RANDOM, **SMALL)
    _, vinfo = venv.reset(seed=5)
    for i in range(4):
        axis, angle = seen[5 + i]
        np.testing.assert_array_equal(vinfo["maneuver"]["axis"][i], axis)
        assert vinfo["maneuver"]["angle_deg"][i] == angle
    np.testing.assert_array_equal(vinfo["maneuver"]["index"], venv.unwrapped.task.m_idx)
    pytest.importorskip("stable_baselines3")
    from agents.batched import BatchedVecEnv

    benv = BatchedVecEnv(ENV_ID, 4, {"maneuver": RANDOM, **SMALL})
    benv.seed(5)
    benv.reset()
    np.testing.assert_array_equal(benv.task.m_idx, venv.unwrapped.task.m_idx)


def test_info_and_observation_carry_the_episode_maneuver():
    env = OrbitSlewEnv(maneuver=RANDOM, **SMALL)
    assert env.observation_space.shape == (env.task.sim.n_x + 5,)
    fixed = OrbitSlewEnv(maneuver="roll20", **SMALL)
    assert fixed.observation_space.shape == (fixed.task.sim.n_x + 2,)
    for seed in (0, 1, 2):
        obs, info = env.reset(seed=seed)
        axis, angle = _maneuver_of(info)
        target = axis * math.radians(angle) / math.pi
        np.testing.assert_allclose(obs[-3:], target, rtol=1e-6)
        for _ in range(3):
            obs, _, _, _, step_info = env.step(np.zeros(5, np.float32))
            assert pair_of_info(step_info["maneuver"]) == pair_of_info(info["maneuver"])
            assert step_info["maneuver"]["index"] == info["maneuver"]["index"]
            assert step_info["maneuver"]["axis"] is not info["maneuver"]["axis"]  # each info its own array
            np.testing.assert_allclose(obs[-3:], target, rtol=1e-6)
        # the task's problem is the episode's: a controller built after the reset flies it
        assert env.task.problem.angle_deg == pytest.approx(angle)
        np.testing.assert_allclose(env.task.problem.maneuver.axis, axis)
    # a fixed maneuver may observe its target too (a policy trained on a distribution flies it)
    one = OrbitSlewEnv(maneuver=((0, 0, 1), 10.0), observe_target=True, **SMALL)
    obs, info = one.reset(seed=0)
    assert pair_of_info(info["maneuver"]) == ((0.0, 0.0, 1.0), 10.0) and info["maneuver"]["index"] == 0
    np.testing.assert_allclose(obs[-3:], [0.0, 0.0, math.radians(10.0) / math.pi], rtol=1e-6)
    with pytest.raises(ValueError, match="observe_target='yes'"):
        OrbitSlewEnv(maneuver="roll20", observe_target="yes", **SMALL)


@pytest.mark.parametrize("dynamics", ["perturbation", "nonlinear"])
def test_copies_fly_distinct_maneuvers_as_the_single_envs_do(dynamics):
    """A vector env's copies on different maneuvers step as single envs of their maneuver: the
    per-copy gather of the maps (perturbation) and of the integrators (nonlinear)."""
    kw = {"maneuver": RANDOM, "dynamics": dynamics, "n_modes": 2, "max_time_s": 1.0, "reference": "none"}
    n = 6
    venv = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **kw)
    obs, vinfo = venv.reset(seed=40)
    assert len({tuple(a) for a in vinfo["maneuver"]["axis"]}) >= 2
    assert venv.unwrapped.task.m0 is None  # the copies differ
    singles = [gym.make(ENV_ID, **kw) for _ in range(n)]
    sobs = [e.reset(seed=40 + i)[0] for i, e in enumerate(singles)]
    np.testing.assert_allclose(obs, np.array(sobs), rtol=1e-6, atol=1e-7)
    acts = np.random.default_rng(0).uniform(-0.5, 0.5, (10, n, 5)).astype(np.float32)
    for a in acts:
        obs, rew, *_ = venv.step(a)
        outs = [e.step(a[i]) for i, e in enumerate(singles)]
        np.testing.assert_allclose(obs, np.array([o[0] for o in outs]), rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(rew, [o[1] for o in outs], rtol=1e-6, atol=1e-9)


def test_a_fixed_maneuver_draws_nothing_for_it():
    """A fixed maneuver (the one-point case) takes no draw from the episode's generator, so its
    episodes are the ones they were (tests/agents/test_shipped_models.py replays them), and no
    target entries appear; a one-maneuver list is a distribution of one: the same episode, with
    the target observed."""
    kw = {"randomize": {"initial": 1.0}, **SMALL}
    fixed = OrbitSlewEnv(maneuver="roll20", **kw)
    listed = OrbitSlewEnv(maneuver=["roll20"], **kw)
    obs, info = fixed.reset(seed=7)
    lobs, linfo = listed.reset(seed=7)
    np.testing.assert_array_equal(listed.task.sim.x[0], fixed.task.sim.x[0])
    np.testing.assert_array_equal(lobs[:-3], obs)
    assert pair_of_info(info["maneuver"]) == pair_of_info(linfo["maneuver"]) == ((1.0, 0.0, 0.0), 20.0)
    assert obs.shape == (fixed.task.sim.n_x + 2,) and lobs.shape == (fixed.task.sim.n_x + 5,)


# ---- the library's disk cache ----------------------------------------------------------------
def test_library_cache_hit_is_bit_identical_and_a_changed_option_misses(tmp_path, monkeypatch):
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    model = make_model("orbit", n_modes=2)
    mans = [model.maneuver(((0.0, 0.0, 1.0), 7.0)), model.maneuver(((1.0, 1.0, 0.0), 9.0))]
    built = perturbation_models(model, mans, 0.05, 2.0, feedforward=True, workers=1, progress=False)
    files = sorted(os.listdir(tmp_path))
    assert len(files) == 2 and all(f.endswith(".npz") for f in files)
    # a fresh process sees only the disk: a new model object (another n_modes cache entry) reads them
    fresh = make_model("orbit", n_modes=2, mast_gj=model.params.mast_gj * 1.0)  # the same parameters
    assert fresh is model  # make_model's cache; so drop the in-process store to read the disk
    model.__dict__.pop("_pinned_perturbations", None)
    model._perturbation_cache.clear()
    loaded = perturbation_models(model, mans, 0.05, 2.0, feedforward=True, workers=1, progress=False)
    for a, b in zip(built, loaded):
        assert a is not b
        for name in ("Phi", "Gamma", "c"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert sorted(os.listdir(tmp_path)) == files  # nothing rebuilt
    # every option that defines the model changes the key
    base = model_key(model, mans[0], 0.05, 2.0, None, True)
    assert model_key(model, mans[0], 0.02, 2.0, None, True) != base
    assert model_key(model, mans[0], 0.05, 3.0, None, True) != base
    assert model_key(model, mans[0], 0.05, 2.0, None, False) != base
    assert model_key(model, mans[1], 0.05, 2.0, None, True) != base
    assert model_key(make_model("orbit", n_modes=3), mans[0], 0.05, 2.0, None, True) != base
    stiffer = make_model("orbit", n_modes=2, mast_ei_x=model.params.mast_ei_x * (1 + 1e-12))
    assert model_key(stiffer, mans[0], 0.05, 2.0, None, True) != base
    # a corrupt file is rebuilt, not trusted
    with open(tmp_path / files[0], "wb") as f:
        f.write(b"not an npz")
    model.__dict__.pop("_pinned_perturbations", None)
    model._perturbation_cache.clear()
    again = perturbation_models(model, mans, 0.05, 2.0, feedforward=True, workers=1, progress=False)
    for a, b in zip(built, again):
        np.testing.assert_array_equal(a.Phi, b.Phi)


def test_a_windows_maps_from_the_cache_are_those_the_model_builds(tmp_path, monkeypatch):
    """A drift chain's segment (``window``): its own file, keyed by the window, read back bit for
    bit as :meth:`SCOLEModel.perturbation` builds it, first step and all."""
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    model = make_model("orbit", n_modes=2)
    man = model.maneuver(((0.0, 0.0, 1.0), 7.0))
    want = model.perturbation(man, 0.05, 2.0, window=(10, 25))
    built = perturbation_models(model, [man], 0.05, 2.0, window=(10, 25), progress=False)[0]
    assert built is want  # (the in-process store: model.perturbation's own entry)
    model._perturbation_cache.clear()
    written = perturbation_models(model, [man], 0.05, 2.0, window=(10, 25), progress=False)[0]
    assert len(os.listdir(tmp_path)) == 1
    model._perturbation_cache.clear()
    loaded = perturbation_models(model, [man], 0.05, 2.0, window=(10, 25), progress=False)[0]
    assert loaded is not written and (loaded.first_step, loaded.end_step) == (written.first_step, written.end_step) == (10, 25)
    for name in ("Phi", "Gamma", "c"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(want, name))
        np.testing.assert_array_equal(getattr(written, name), getattr(want, name))
    base = model_key(model, man, 0.05, 2.0, None, True)
    assert len({base, model_key(model, man, 0.05, 2.0, None, True, (10, 25)),
                model_key(model, man, 0.05, 2.0, None, True, (10, None))}) == 3


def test_a_fixed_maneuvers_maps_come_from_the_disk_cache(tmp_path, monkeypatch):
    """A fixed maneuver's env (and LQR's and TimeOptimal's design model, ``feedforward=False``)
    reads its maps from the disk cache another process wrote, bit for bit, without building;
    another maneuver misses; a corrupt file is built again."""
    from scole_gym.physics.perturbation import PerturbationModel

    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    kw = {"maneuver": ((0.0, 1.0, 1.0), 8.5), "n_modes": 2, "max_time_s": 3.0}
    env = OrbitSlewEnv(**kw)
    model, built = env.task.models[0], env.task.sim.pm
    files = sorted(os.listdir(tmp_path))
    assert len(files) == 1 and files[0].startswith("perturbation-") and files[0].endswith(".npz")
    design = perturbation_model(model, built.maneuver, built.dt, built.horizon, feedforward=False)
    assert len(os.listdir(tmp_path)) == 2 and not np.array_equal(design.c, built.c)  # its own file

    def no_build(self):
        raise AssertionError("built, not read from the disk cache")

    model.drop_perturbations()  # (as a fresh process: the disk alone holds them)
    with monkeypatch.context() as m:
        m.setattr(PerturbationModel, "_discretize", no_build)
        read = OrbitSlewEnv(**kw).task.sim.pm
        read_design = perturbation_model(model, built.maneuver, built.dt, built.horizon, feedforward=False)
        with pytest.raises(AssertionError, match="built, not read"):  # another maneuver: a miss
            OrbitSlewEnv(**{**kw, "maneuver": ((0.0, 1.0, 1.0), 8.0)})
    assert read is not built and read_design is not design
    for a, b in ((read, built), (read_design, design)):
        for name in ("Phi", "Gamma", "c"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    # a corrupt file is built again (and written whole)
    (tmp_path / files[0]).write_bytes(b"not an npz")
    model.drop_perturbations()
    again = OrbitSlewEnv(**kw).task.sim.pm
    np.testing.assert_array_equal(again.Phi, built.Phi)
    with np.load(tmp_path / files[0]) as f:
        np.testing.assert_array_equal(f["Phi"], built.Phi)


def test_the_cache_can_be_turned_off(tmp_path, monkeypatch):
    monkeypatch.setenv(CACHE_ENV, "off")
    model = make_model("orbit", n_modes=1)
    mans = [model.maneuver(((0.0, 1.0, 0.0), 6.0)), model.maneuver(((0.0, 1.0, 1.0), 6.0))]
    perturbation_models(model, mans, 0.05, 1.0, workers=1, progress=False)
    assert not list(tmp_path.iterdir())


def test_lower_bounds_bound_the_episode_maneuver():
    """After a reset, ``lower_bounds(env)`` of a distribution env is that of the episode's own
    maneuver: the same as a fixed-maneuver env of it gives (on the library's record)."""
    from scole_gym import bounds

    kw = {"n_modes": 2, "reference": "none", "actuators": "shuttle"}
    env = gym.make(ENV_ID, maneuver=[((1.0, 0.0, 0.0), 4.0), ((0.0, 1.0, 0.0), 3.0)], **kw)
    seen = set()
    for seed in range(8):
        _, info = env.reset(seed=seed)
        man = pair_of_info(info["maneuver"])
        if man in seen:
            continue
        seen.add(man)
        b = bounds.lower_bounds(env)
        fixed = gym.make(ENV_ID, maneuver=man, max_time_s=env.unwrapped.max_time_s, **kw)
        want = bounds.lower_bounds(fixed)
        assert math.isfinite(b["flexible_min_time_s"]) and math.isfinite(b["rigid_min_time_s"])
        assert b["flexible_min_time_s"] == pytest.approx(want["flexible_min_time_s"], abs=1e-9)
        assert b["rigid_min_time_s"] == pytest.approx(want["rigid_min_time_s"], abs=1e-9)
    assert len(seen) >= 2


def test_a_script_without_a_main_guard_builds_in_parallel(tmp_path):
    """The library's workers (spawned) do not re-run the user's script: a plain top-level script
    that makes a distribution env builds its models in 2 workers and runs once."""
    import subprocess
    import sys

    script = tmp_path / "plain.py"
    script.write_text(
        "import gymnasium as gym\nimport scole_gym\n"
        f"env = gym.make({ENV_ID!r}, maneuver={RANDOM!r}, n_modes=2, max_time_s=3.0)\n"
        "obs, info = env.reset(seed=0)\nprint('RAN', info['maneuver']['angle_deg'])\n"
    )
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env = {**os.environ, CACHE_ENV: "off", "PYTHONPATH": root, "OMP_NUM_THREADS": "1"}
    env.pop(WORKERS_ENV, None)  # (the suite's workers build in-process: tests/conftest.py)
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.count("RAN") == 1 and "bootstrapping" not in out.stderr

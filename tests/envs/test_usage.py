"""What users and their tools do with an env: render the last frame, record videos, copy and
pickle it, re-seed it, pass it wrong inputs, read its step limit."""

import copy
import math
import pickle

import gymnasium as gym
import numpy as np
import pytest

import scole_gym
from scole_gym.envs import LabSlewEnv, LabSlewVectorEnv, OrbitSlewEnv, OrbitSlewVectorEnv
from scole_gym.envs.slew import BatchedStepper

ENVS = {"orbit": (OrbitSlewEnv, OrbitSlewVectorEnv), "lab": (LabSlewEnv, LabSlewVectorEnv)}
SHORT = dict(n_modes=3, max_time_s=0.5, control_dt=0.05)


def _actions(n, n_act, seed=0):
    return np.random.default_rng(seed).uniform(-1.2, 1.2, (n, n_act)).astype(np.float32)


def _assert_same_step(a, b):
    """Two step results are identical (observation, reward, flags, every info entry): for two
    runs of the same code path in one process (a copy and its original), which give the same
    bits on any machine."""
    (oa, ra, ta, tra, ia), (ob, rb, tb, trb, ib) = a, b
    np.testing.assert_array_equal(oa, ob)
    assert (ra, ta, tra) == (rb, tb, trb)
    assert set(ia) == set(ib)
    for key in ia:
        if isinstance(ia[key], dict):  # (reward_components, maneuver)
            assert list(ia[key]) == list(ib[key]), key
            for sub in ia[key]:
                np.testing.assert_array_equal(ia[key][sub], ib[key][sub], err_msg=f"{key}[{sub!r}]")
        else:
            np.testing.assert_array_equal(ia[key], ib[key], err_msg=key)


# ---- 1. rendering at the end of an episode -----------------------------------------------------
@pytest.mark.parametrize("config", ["orbit", "lab"])
def test_render_after_the_step_that_ends_the_episode(config):
    """The last frame renders, and it is the frame of the final state: the same as the frame
    of an env that took the batched path (which keeps its own record of the last step)."""
    fast = ENVS[config][0](render_mode="rgb_array", maneuver="hold", **SHORT)
    slow = ENVS[config][0](render_mode="rgb_array", maneuver="hold", **SHORT)
    slow.stepper = BatchedStepper(slow.task)
    for env in (fast, slow):
        env.reset(seed=1)
    done, n = False, 0
    for a in _actions(100, 5):
        *_, te, tr, _ = fast.step(a)
        slow.step(a)
        n += 1
        if te or tr:
            break
    assert tr and n == fast.max_episode_steps
    last = fast.render()
    assert last.dtype == np.uint8 and last.ndim == 3
    # the two paths' states agree to ~1e-15 relative (tests/envs/test_envs.py), not bit for bit
    # on every CPU: a line sample that lands on a pixel edge (np.rint) may move to the next
    # pixel, so a few pixels of the frame may differ, nothing more
    other = slow.render()
    assert other.shape == last.shape and other.dtype == last.dtype
    differ = (last != other).any(axis=-1).mean()
    assert differ <= 1e-3, f"{differ:.2%} of the pixels differ"
    with pytest.raises(RuntimeError, match="call reset"):
        ENVS[config][0](render_mode="rgb_array", **SHORT).render()


def test_render_modes_human_and_rgb_array_list_run_to_the_end_of_an_episode():
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    human = OrbitSlewEnv(render_mode="human", **SHORT)
    human.reset(seed=0)
    listed = gym.make("scole_gym/OrbitSlew-v0", render_mode="rgb_array_list", **SHORT)
    listed.reset(seed=0)
    for env in (human, listed):
        done, n = False, 0
        while not done:
            *_, te, tr, _ = env.step(np.zeros(5, np.float32))
            done, n = te or tr, n + 1
        assert n == math.ceil(0.5 / 0.05)
    frames = listed.render()
    assert len(frames) == n + 1  # the reset's frame and one per step, the last one included
    human.close()
    listed.close()


def test_record_video_saves_every_episode_the_env_ends_itself(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = gym.make("scole_gym/OrbitSlew-v0", render_mode="rgb_array", maneuver="hold", **SHORT)
    env = RecordVideo(env, str(tmp_path / "videos"), episode_trigger=lambda episode: True, disable_logger=True)
    for episode in range(2):
        env.reset(seed=episode)
        done = False
        while not done:
            *_, te, tr, _ = env.step(np.zeros(5, np.float32))
            done = te or tr
        assert tr  # ended by the env's own time limit (there is no TimeLimit wrapper)
    env.close()
    videos = sorted(p.name for p in (tmp_path / "videos").glob("*.mp4"))
    assert videos == ["rl-video-episode-0.mp4", "rl-video-episode-1.mp4"]
    assert all(p.stat().st_size > 0 for p in (tmp_path / "videos").glob("*.mp4"))


# ---- 2, 3. copies and pickles ------------------------------------------------------------------
COPY_CASES = [
    ("orbit", dict(dynamics="perturbation")),
    ("lab", dict(dynamics="perturbation", reference="none")),
    ("orbit", dict(dynamics="nonlinear")),
    ("lab", dict(observation="sensors")),
    ("lab", dict(dynamics="nonlinear", reference="none")),
    ("orbit", dict(randomize={"stiffness": 0.2, "initial": 1.0, "n_variants": 2})),
]


def _pickle_copy(env):
    return pickle.loads(pickle.dumps(env))


@pytest.mark.parametrize("make_copy", [copy.deepcopy, _pickle_copy], ids=["deepcopy", "pickle"])
@pytest.mark.parametrize("config, kw", COPY_CASES)
def test_a_copy_mid_episode_steps_like_the_original_and_apart_from_it(config, kw, make_copy):
    """A deep copy or a pickle round trip, mid-episode, steps exactly as the original, with the
    two stepped alternately (so a buffer they shared would show), through an episode's end and
    a re-seeded reset."""
    env = ENVS[config][0](**dict(SHORT, max_time_s=0.4), **kw)
    env.reset(seed=3)
    acts = _actions(40, env.action_space.shape[0])
    for a in acts[:4]:
        env.step(a)
    twin = make_copy(env)
    assert twin.task is not env.task
    for a in acts[4:]:
        step = env.step(a)
        _assert_same_step(step, twin.step(a))
        if step[2] or step[3]:
            break
    assert step[3]
    (oa, ia), (ob, ib) = env.reset(seed=9), twin.reset(seed=9)
    _assert_same_step((oa, 0.0, False, False, ia), (ob, 0.0, False, False, ib))
    for a in acts[:3]:
        _assert_same_step(env.step(a), twin.step(a))


def test_gym_make_env_deepcopies_and_the_vector_env_pickles():
    env = gym.make("scole_gym/LabSlew-v0", **SHORT)
    env.reset(seed=0)
    twin = copy.deepcopy(env)
    for a in _actions(5, 5):
        _assert_same_step(env.step(a), twin.step(a))
    venv = OrbitSlewVectorEnv(num_envs=3, **SHORT)
    venv.reset(seed=4)
    vtwin = _pickle_copy(venv)
    for a in _actions(12, 5).reshape(4, 3, 5):  # (the batch's actions)
        x, y = venv.step(a), vtwin.step(a)
        for u, v in zip(x[:4], y[:4]):
            np.testing.assert_array_equal(u, v)


def test_models_and_reference_commands_pickle():
    for config in ("orbit", "lab"):
        model = scole_gym.make_model(config, n_modes=3)
        man = model.maneuver("roll20")
        u0 = model.reference_command(man)
        pm = model.perturbation(man, 0.1, 2.0)
        model2 = pickle.loads(pickle.dumps(model))
        np.testing.assert_array_equal(model2.frequencies_hz, model.frequencies_hz)
        t = np.linspace(0.0, man.duration + 1.0, 37)
        u0b = pickle.loads(pickle.dumps(u0))
        np.testing.assert_array_equal(u0b(t), u0(t))
        assert [u0b(float(s)).tolist() for s in t] == [u0(float(s)).tolist() for s in t]
        # the rigid-body command is J theta'' e + theta'^2 e x J e (+ gravity): at t = 0+ only J alpha e
        if config == "orbit":
            np.testing.assert_allclose(u0(1e-9)[:3], man.alpha * model.dynamics.rigid_inertia @ man.axis, rtol=1e-6)
        pm2 = model2.perturbation(man, 0.1, 2.0)
        np.testing.assert_array_equal(pm2.Phi, pm.Phi)


# ---- 4. re-seeding with structural randomization -----------------------------------------------
RANDOM_STRUCTURE = {"stiffness": 0.3, "damping": 0.5, "mass": 0.2, "initial": 1.0, "n_variants": 3}


def _episode(env, seed, n=8):
    out = [env.reset(seed=seed)[0], env.task.variant.copy()]
    for a in _actions(n, env.action_space.shape[0], seed=1):
        o, r, *_ = env.step(a)
        out += [o, r]
    return out


def _same(a, b):
    return all(np.array_equal(x, y) for x, y in zip(a, b))


@pytest.mark.parametrize("dynamics", ["perturbation", "nonlinear"])
def test_a_seed_gives_the_same_episode_whenever_it_is_given(dynamics):
    env = OrbitSlewEnv(randomize=RANDOM_STRUCTURE, dynamics=dynamics, **SHORT)
    first = _episode(env, 5)
    other = _episode(env, 6)
    again = _episode(env, 5)
    assert _same(first, again)
    assert not _same(first, other)
    fresh = OrbitSlewEnv(randomize=RANDOM_STRUCTURE, dynamics=dynamics, **SHORT)
    _episode(fresh, 11)  # another seed first
    assert _same(first, _episode(fresh, 5))
    # the structures are the options' (their own seed), not the resets'
    stiff = [m.params.mast_ei_x for m in env.task.models]
    assert stiff == [m.params.mast_ei_x for m in fresh.task.models] and len(set(stiff)) == 4
    other_set = OrbitSlewEnv(randomize=dict(RANDOM_STRUCTURE, variant_seed=1), dynamics=dynamics, **SHORT)
    other_set.reset(seed=5)
    assert [m.params.mast_ei_x for m in other_set.task.models][1:] != stiff[1:]
    base = env.model.params.mast_ei_x
    assert all(abs(s / base - 1) <= 0.3 for s in stiff)


def test_vector_copies_equal_single_envs_with_structural_randomization():
    """Copy i of reset(seed=s) is the single env reset with seed s + i, variants included."""
    kw = dict(SHORT, randomize=RANDOM_STRUCTURE)
    venv = OrbitSlewVectorEnv(num_envs=3, **kw)
    singles = [OrbitSlewEnv(**kw) for _ in range(3)]
    vo, _ = venv.reset(seed=20)
    so = [e.reset(seed=20 + i)[0] for i, e in enumerate(singles)]
    np.testing.assert_allclose(vo, np.stack(so), rtol=1e-6, atol=1e-7)
    np.testing.assert_array_equal(venv.task.variant, [e.task.variant[0] for e in singles])
    for a in _actions(6, 5).reshape(2, 3, 5):
        vo, vr, *_ = venv.step(a)
        for i, e in enumerate(singles):
            o, r, *_ = e.step(a[i])
            np.testing.assert_allclose(vo[i], o, rtol=1e-6, atol=1e-7)
            assert vr[i] == pytest.approx(r, rel=1e-9, abs=1e-12)


def test_variant_seed_is_validated():
    with pytest.raises(ValueError, match=r"randomize\['variant_seed'\]=-1 is not allowed; allowed: an integer >= 0"):
        OrbitSlewEnv(randomize={"stiffness": 0.1, "variant_seed": -1})


# ---- 5. wrong inputs ---------------------------------------------------------------------------
@pytest.mark.parametrize("fast", [True, False])
@pytest.mark.parametrize(
    "action, match",
    [
        (np.zeros((1, 5)), r"action has shape \(1, 5\); expected \(5,\)"),
        (np.zeros((1, 5), np.float32), r"action has shape \(1, 5\); expected \(5,\)"),
        (np.zeros(5, complex), r"action=array\(\[0\.\+0\.j.*allowed: a real \(float or integer\) array of shape \(5,\), not dtype complex128"),
        ([0.5j, 0, 0, 0, 0], r"not dtype complex128"),
        (["a", "b", "c", "d", "e"], r"action=\['a', 'b', 'c', 'd', 'e'\] is not allowed; allowed: a real"),
        ([[0.0], 0, 0, 0, 0], r"action=\[\[0\.0\], 0, 0, 0, 0\] is not allowed; allowed: a real array of shape \(5,\)"),
        (0.0, r"action has shape \(\); expected \(5,\)"),
    ],
)
def test_wrong_actions_raise_naming_the_value_and_what_is_allowed(action, match, fast):
    env = OrbitSlewEnv(**SHORT)
    if not fast:
        env.stepper = BatchedStepper(env.task)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)
    *_, info = env.step([0, 0, 0, 0, 0])  # integers are real numbers; nothing was lost
    assert info["time_s"] == pytest.approx(0.05)


def test_vector_env_actions_have_the_batch_shape():
    venv = OrbitSlewVectorEnv(num_envs=1, **SHORT)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"action has shape \(5,\); expected \(1, 5\)"):
        venv.step(np.zeros(5))
    with pytest.raises(ValueError, match="not dtype complex128"):
        venv.step(np.zeros((1, 5), complex))
    venv.step(np.zeros((1, 5)))


@pytest.mark.parametrize(
    "config, overrides, match",
    [
        ("orbit", {"mast_ei_x": 1e30}, r"the parameters \{'mast_ei_x': 1e\+30\} give elastic frequencies"),
        ("lab", {"mast_gj": 1e-30}, r"\{'mast_gj': 1e-30\} give elastic frequencies .* allowed: parameters whose"),
        ("orbit", {"mast_length": 1e30}, r"\{'mast_length': 1e\+30\} give elastic frequencies"),
        ("orbit", {"reflector_mass": 1e32}, r"\{'reflector_mass': 1e\+32\} give no elastic modes"),
        ("orbit", {"shuttle_moment_max": [1e-6] * 3},
         r"max_time_s=\d+ \(the default: the .* s slew \+ margin, with model_overrides=\{'shuttle_moment_max'.*allowed: at most 200,000 steps"),
        ("lab", {"shuttle_inertia": np.eye(3) * 1e12}, r"with model_overrides=\{'shuttle_inertia'"),
    ],
)
def test_model_overrides_that_give_no_usable_model_raise_naming_the_value(config, overrides, match):
    with pytest.raises(ValueError, match=match):
        ENVS[config][0](n_modes=3, model_overrides=overrides)


def test_a_horizon_too_long_for_memory_raises_naming_it():
    with pytest.raises(ValueError, match=r"max_time_s=1000.0 at control_dt=0.001 is 1e\+06 steps"):
        LabSlewEnv(n_modes=3, max_time_s=1000.0, control_dt=0.001)


# ---- 10. the step limit ------------------------------------------------------------------------
@pytest.mark.parametrize(
    "config, kw",
    [("orbit", dict(max_time_s=1.0, control_dt=0.05)), ("lab", dict(max_time_s=0.3)),
     ("orbit", dict(maneuver="roll20", control_dt=0.25)), ("lab", dict(maneuver="hold", control_dt=0.1))],
)
def test_max_episode_steps_is_where_the_env_truncates(config, kw):
    env = gym.make(f"scole_gym/{config.capitalize()}Slew-v0", n_modes=3, terminate_on_settle=False, **kw)
    assert env.spec.max_episode_steps is None  # the env enforces its limit itself (see its docs)
    env.reset(seed=0)
    n, done = 0, False
    while not done:
        *_, te, tr, _ = env.step(np.zeros(5, np.float32))
        n += 1
        done = te or tr
    assert tr and not te
    assert env.unwrapped.max_episode_steps == n
    dt = env.unwrapped.control_dt
    expected_s = kw.get("max_time_s") or math.ceil(env.unwrapped.task.maneuver.duration + (40 if config == "orbit" else 15))
    assert n == round(expected_s / dt)
    venv = ENVS[config][1](num_envs=2, n_modes=3, **kw)
    assert venv.max_episode_steps == n

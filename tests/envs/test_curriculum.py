"""The env option ``curriculum``: validation, the band and the initial fraction against their
definitions, the band fixed per episode, the reward and settle test at the band, the batched
env against single envs, copies, the evaluator (which drops it) and a tiny training run."""

import copy
import math
import pickle

import gymnasium as gym
import numpy as np
import pytest

import scole_gym  # noqa: F401  (registers the ids)
from scole_gym.envs import OrbitSlewEnv, OrbitSlewVectorEnv
from scole_gym.envs.slew import BatchedStepper

ENV_ID = "scole_gym/OrbitSlew-v0"
FAST = {"maneuver": "roll20", "n_modes": 3, "max_time_s": 6.0}
HOLD = {"maneuver": "hold", "n_modes": 3, "max_time_s": 1.0}
ZERO = np.zeros(5, dtype=np.float32)
RND = {"initial": 1.0}


# ---- validation ---------------------------------------------------------------------------------
BAD = [
    # (curriculum, randomize, words the message must name)
    ("band", None, ["curriculum='band'"]),
    ([1.0], None, ["curriculum=[1.0]"]),
    ({}, None, ["curriculum={}", "tolerance_deg", "initial"]),
    ({"steps": 10}, None, ["curriculum=", "tolerance_deg", "initial"]),
    ({"tolerance_deg": 1.0}, None, ["curriculum=", "'steps'"]),
    ({"tolerance_deg": 1.0, "steps": 10, "rate": 2}, None, ["curriculum key='rate'", "tolerance_deg"]),
    *[({"tolerance_deg": v, "steps": 10}, None, ["curriculum['tolerance_deg']=" + repr(v), "(0.02, 10.0]"])
      for v in (0.02, 0.01, 0.0, -1.0, 10.5, math.nan, math.inf, True, "1", None)],
    *[({"initial": v, "steps": 10}, RND, ["curriculum['initial']=" + repr(v), "[0, 1]"])
      for v in (-0.1, 1.5, math.nan, math.inf, False, "0.5", None)],
    ({"initial": 0.5, "steps": 10}, None, ["curriculum['initial']=0.5", "randomize['initial'] > 0"]),
    ({"initial": 0.5, "steps": 10}, {"initial": 0.0, "stiffness": 0.1}, ["curriculum['initial']=0.5", "randomize['initial'] > 0"]),
    *[({"tolerance_deg": 1.0, "steps": v}, None, ["curriculum['steps']=" + repr(v), "an integer >= 1"])
      for v in (0, -3, 1.5, 10.0, True, "10", None)],
    *[({"tolerance_deg": 1.0, "steps": 10, "stages": v}, None, ["curriculum['stages']=" + repr(v), "an integer >= 1"])
      for v in (0, -2, 2.5, True, "3")],
]


@pytest.mark.parametrize("curriculum, randomize, words", BAD, ids=[repr(b[0]) for b in BAD])
def test_every_bad_curriculum_raises_naming_it(curriculum, randomize, words):
    for make in (lambda: OrbitSlewEnv(curriculum=curriculum, randomize=randomize, **FAST),
                 lambda: OrbitSlewVectorEnv(2, curriculum=curriculum, randomize=randomize, **FAST)):
        with pytest.raises(ValueError) as exc:
            make()
        for word in words:
            assert word in str(exc.value), (word, str(exc.value))


@pytest.mark.parametrize("progress", [-0.1, 1.1, math.nan, True, "0.5", None])
def test_bad_progress_raises_naming_it(progress):
    env = OrbitSlewEnv(curriculum={"tolerance_deg": 1.0, "steps": 10}, **FAST)
    with pytest.raises(ValueError, match=r"progress=.*allowed: a number in \[0, 1\]"):
        env.set_curriculum_progress(progress)
    with pytest.raises(ValueError, match="curriculum=None"):
        OrbitSlewEnv(**FAST).set_curriculum_progress(0.5)


GOOD = [
    # (curriculum, randomize, the validated curriculum, (tolerance_deg, initial_fraction) at p = 0)
    ({"tolerance_deg": 10, "steps": 1}, None, {"tolerance_deg": 10.0, "steps": 1, "stages": None}, (10.0, 1.0)),
    ({"tolerance_deg": 0.021, "steps": np.int64(5), "stages": 1}, None, {"tolerance_deg": 0.021, "steps": 5, "stages": 1}, (0.021, 1.0)),
    ({"initial": 0, "steps": 3}, RND, {"initial": 0.0, "steps": 3, "stages": None}, (0.02, 0.0)),
    ({"initial": 1.0, "tolerance_deg": 2.0, "steps": 3, "stages": None}, RND,
     {"initial": 1.0, "tolerance_deg": 2.0, "steps": 3, "stages": None}, (2.0, 1.0)),
]


@pytest.mark.parametrize("curriculum, randomize, validated, start", GOOD, ids=[repr(g[0]) for g in GOOD])
def test_good_curricula_are_accepted(curriculum, randomize, validated, start):
    # accepted: held as the validated dict (Python numbers, stages None where not given), and in
    # force: the first episode has the starting band and fraction, the last the problem's
    for env in (OrbitSlewEnv(curriculum=curriculum, randomize=randomize, **FAST),
                OrbitSlewVectorEnv(2, curriculum=curriculum, randomize=randomize, **FAST)):
        assert env.task.opts.curriculum == validated
        assert all(type(v) in (int, float, type(None)) for v in env.task.opts.curriculum.values()), env.task.opts.curriculum
    env = OrbitSlewEnv(curriculum=curriculum, randomize=randomize, **FAST)
    env.reset(seed=0)
    assert env.curriculum_progress == 0.0 and (env.tolerance_deg, env.initial_fraction) == start
    if validated["stages"] == 1:  # one stage: the start until the progress reaches 1
        assert _band_at(env, 0.99) == start
    assert _band_at(env, 1.0) == (0.02, 1.0)


# ---- the band and the initial fraction ------------------------------------------------------------
def _band_at(env, progress):
    env.set_curriculum_progress(progress)
    env.reset()
    return env.tolerance_deg, env.initial_fraction


def test_band_is_geometric_and_the_fraction_linear_in_the_progress():
    env = OrbitSlewEnv(curriculum={"tolerance_deg": 2.0, "initial": 0.2, "steps": 10}, randomize=RND, **FAST)
    env.reset(seed=0)
    assert (env.tolerance_deg, env.initial_fraction) == (2.0, 0.2)  # p = 0: the start
    assert env.curriculum_progress == 0.0
    tol, frac = _band_at(env, 0.5)
    assert tol == pytest.approx(math.sqrt(2.0 * 0.02), rel=1e-12)  # the geometric mean
    assert frac == pytest.approx(0.6, rel=1e-12)
    assert _band_at(env, 1.0) == (0.02, 1.0)  # exactly the problem's band at the end
    # the env counts its steps across episodes: 3 steps, then a reset at p = 3/10
    env.set_curriculum_progress(0.0)
    env.reset()
    for _ in range(3):
        env.step(ZERO)
    assert env.curriculum_progress == pytest.approx(0.3)
    env.reset()
    assert env.tolerance_deg == pytest.approx(2.0 * 0.01**0.3, rel=1e-12)
    assert env.initial_fraction == pytest.approx(0.2 + 0.8 * 0.3, rel=1e-12)
    for _ in range(20):  # beyond the end: p stays 1
        env.step(ZERO)
    assert env.curriculum_progress == 1.0


def test_stages_quantize_the_progress_down():
    env = OrbitSlewEnv(curriculum={"tolerance_deg": 2.0, "initial": 0.2, "steps": 8, "stages": 4}, randomize=RND, **FAST)
    env.reset(seed=0)
    assert _band_at(env, 0.24) == (2.0, 0.2)  # still stage 0
    tol, frac = _band_at(env, 0.6)  # stage 2 of 4: p = 0.5
    assert tol == pytest.approx(0.2, rel=1e-12) and frac == pytest.approx(0.6, rel=1e-12)
    tol, frac = _band_at(env, 0.99)  # p = 0.75: 2 * (0.01)^0.75 = 2 * 10^-1.5
    assert tol == pytest.approx(2.0 * 10**-1.5, rel=1e-12) and frac == pytest.approx(0.8, rel=1e-12)
    # 6 steps of 8 counted by the env: stage 3
    env.set_curriculum_progress(0.0)
    env.reset()
    for _ in range(6):
        env.step(ZERO)
    env.reset()
    assert env.tolerance_deg == pytest.approx(2.0 * 10**-1.5, rel=1e-12)


def test_band_is_fixed_within_an_episode_and_changes_at_the_next_reset():
    env = gym.make(ENV_ID, curriculum={"tolerance_deg": 2.0, "steps": 4}, **FAST)
    _, info = env.reset(seed=1)
    assert info["tolerance_deg"] == 2.0
    for _ in range(8):  # past the curriculum's end: the episode keeps its band
        _, _, te, tr, info = env.step(ZERO)
        assert not (te or tr) and info["tolerance_deg"] == 2.0
    assert env.unwrapped.curriculum_progress == 1.0 and env.unwrapped.tolerance_deg == 2.0
    _, info = env.reset()
    assert info["tolerance_deg"] == env.unwrapped.tolerance_deg == 0.02
    assert "tolerance_deg" not in gym.make(ENV_ID, **FAST).reset(seed=1)[1]  # none without a curriculum


def test_initial_fraction_scales_the_draw_and_keeps_the_generator_stream():
    cur = {"initial": 0.0, "steps": 1000}
    env = OrbitSlewEnv(curriculum=cur, randomize=RND, **FAST)
    ref = OrbitSlewEnv(randomize=RND, **FAST)
    nominal = OrbitSlewEnv(**FAST)
    obs, _ = env.reset(seed=5)
    np.testing.assert_array_equal(obs, nominal.reset(seed=5)[0])  # fraction 0: the nominal initial state
    first, _ = ref.reset(seed=5)
    assert np.abs(first - obs).max() > 1e-3  # (the draw is not zero)
    # the draw was consumed: at p = 1 the next episode is the reference's second one, exactly
    env.set_curriculum_progress(1.0)
    np.testing.assert_array_equal(env.reset()[0], ref.reset()[0])
    for _ in range(5):
        a = env.np_random.uniform(-0.2, 0.2, 5).astype(np.float32)
        r1, r2 = env.step(a), ref.step(a)
        np.testing.assert_array_equal(r1[0], r2[0])
        assert r1[1] == r2[1]
    # fraction 1/2 halves the drawn deviation (roll20 starts at zero)
    half = OrbitSlewEnv(curriculum={"initial": 0.5, "steps": 1000}, randomize=RND, **FAST)
    half.reset(seed=9)
    ref.reset(seed=9)
    x_half, x_ref = half.task.current()[0][0], ref.task.current()[0][0]
    np.testing.assert_allclose(x_half, 0.5 * x_ref, rtol=1e-15, atol=0.0)
    assert np.abs(x_ref).max() > 0


# ---- the reward and the settle test at the band ------------------------------------------------
@pytest.mark.parametrize("observation", ["state", "sensors"])  # the single env's fast path and the batched path
def test_pointing_term_uses_the_band(observation):
    band = 0.5
    kw = dict(FAST, observation=observation)
    env = OrbitSlewEnv(curriculum={"tolerance_deg": band, "steps": 1000}, **kw)
    plain = OrbitSlewEnv(**kw)
    env.reset(seed=2)
    plain.reset(seed=2)
    task = env.task
    t_ref = max(task.maneuver.duration, 5.0 / env.model.modal_frequencies_hz[0])  # the docs' T_ref
    for _ in range(4):
        _, _, _, _, info = env.step(ZERO)
        _, _, _, _, info0 = plain.step(ZERO)
        pe = info["pointing_error_deg"]
        assert pe == info0["pointing_error_deg"] and pe > 1.0
        expected = -1.0 * env.control_dt / t_ref * math.log1p(pe / band) / math.log(1001.0)
        assert info["reward_components"]["pointing"] == pytest.approx(expected, rel=1e-12)
        assert info0["reward_components"]["pointing"] == pytest.approx(
            expected * math.log1p(pe / 0.02) / math.log1p(pe / band), rel=1e-12)
        assert info["tolerance_deg"] == band


def test_settled_comes_on_at_the_loose_band_where_the_tight_band_does_not():
    """``hold`` starts ringing at 5 tolerances (0.1 deg of LOS error per mode): within a 1 deg
    band (energy and rate thresholds scaled by 50^2 and 50) at the first step, not within 0.02."""
    env = OrbitSlewEnv(curriculum={"tolerance_deg": 1.0, "steps": 1000}, **HOLD)
    plain = OrbitSlewEnv(**HOLD)
    env.reset(seed=0)
    plain.reset(seed=0)
    _, r, te, _, info = env.step(ZERO)
    _, r0, te0, _, info0 = plain.step(ZERO)
    assert 0.02 < info["pointing_error_deg"] < 1.0
    assert te and info["settled"] and info["reward_components"]["settle_bonus"] == 1.0
    assert not te0 and not info0["settled"] and info0["reward_components"]["settle_bonus"] == 0.0


def test_the_end_of_a_curriculum_is_the_env_without_one():
    env = OrbitSlewEnv(curriculum={"tolerance_deg": 3.0, "initial": 0.0, "steps": 50}, randomize=RND, **HOLD)
    plain = OrbitSlewEnv(randomize=RND, **HOLD)
    env.set_curriculum_progress(1.0)
    assert np.array_equal(env.reset(seed=4)[0], plain.reset(seed=4)[0])
    rng = np.random.default_rng(0)
    for _ in range(45):
        a = rng.uniform(-0.3, 0.3, 5).astype(np.float32)
        o1, r1, te1, tr1, i1 = env.step(a)
        o2, r2, te2, tr2, i2 = plain.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert (r1, te1, tr1) == (r2, te2, tr2)
        assert i1.pop("tolerance_deg") == 0.02
        assert i1["reward_components"] == i2["reward_components"]
        if te1 or tr1:
            env.reset()
            plain.reset()


# ---- the vector envs, copies ----------------------------------------------------------------------
def test_vector_env_keeps_a_band_per_copy():
    venv = OrbitSlewVectorEnv(3, curriculum={"tolerance_deg": 2.0, "steps": 10}, **HOLD)
    _, info = venv.reset(seed=0)
    np.testing.assert_array_equal(info["tolerance_deg"], [2.0, 2.0, 2.0])
    venv.set_curriculum_progress(1.0)
    _, _, te, _, info = venv.step(np.zeros((3, 5), np.float32))
    np.testing.assert_array_equal(info["tolerance_deg"], [2.0, 2.0, 2.0])  # fixed until each copy's reset
    assert te.all()  # settled in the 2 deg band; the next step resets them (NEXT_STEP) at p = 1
    _, _, _, _, info = venv.step(np.zeros((3, 5), np.float32))
    np.testing.assert_array_equal(info["tolerance_deg"], [0.02, 0.02, 0.02])
    np.testing.assert_array_equal(venv.tolerance_deg, [0.02, 0.02, 0.02])


def test_batched_vec_env_equals_single_envs_with_the_same_curriculum():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import DummyVecEnv

    from agents.batched import BatchedVecEnv
    from agents.factory import make_env

    kw = dict(HOLD, randomize={"initial": 3.0}, curriculum={"tolerance_deg": 0.5, "initial": 0.25, "steps": 60, "stages": 3})
    n, seed = 3, 11
    dummy = DummyVecEnv([lambda: make_env(ENV_ID, kw, None, monitor=True) for _ in range(n)])
    batched = BatchedVecEnv(ENV_ID, n, kw, None)
    dummy.seed(seed)
    batched.seed(seed)
    np.testing.assert_array_equal(batched.reset(), dummy.reset())
    acts = np.random.default_rng(seed).uniform(-0.3, 0.3, (90, n, 5)).astype(np.float32)
    bands, ends = set(), 0
    for t in range(len(acts)):
        od, rd, dd, infd = dummy.step(acts[t])
        ob, rb, db, infb = batched.step(acts[t])
        np.testing.assert_allclose(ob, od, rtol=1e-6, atol=1e-7, err_msg=f"observations at step {t}")
        np.testing.assert_allclose(rb, rd, rtol=1e-6, atol=1e-7, err_msg=f"rewards at step {t}")
        np.testing.assert_array_equal(db, dd, err_msg=f"dones at step {t}")
        for i in np.flatnonzero(dd):
            assert infb[i]["episode"]["l"] == infd[i]["episode"]["l"]
            ends += 1
        tol_d = dummy.get_attr("tolerance_deg")
        assert batched.get_attr("tolerance_deg") == tol_d and list(batched.tolerance_deg) == tol_d
        assert [batched.curriculum_progress] * n == dummy.get_attr("curriculum_progress")
        bands.update(tol_d)
    assert ends >= n and len(bands) >= 2  # episodes ended and the band moved
    # set through env_method, as on a DummyVecEnv
    batched.env_method("set_curriculum_progress", 1.0)
    dummy.env_method("set_curriculum_progress", 1.0)
    assert batched.curriculum_progress == 1.0 == dummy.get_attr("curriculum_progress")[0]
    with pytest.raises(ValueError, match="every copy"):
        batched.env_method("set_curriculum_progress", 0.5, indices=[0])


def test_copies_and_pickles_keep_the_progress_and_their_own_band():
    env = OrbitSlewEnv(curriculum={"tolerance_deg": 2.0, "steps": 10}, **FAST)
    env.reset(seed=3)
    for _ in range(4):
        env.step(ZERO)
    copies = (copy.deepcopy(env), pickle.loads(pickle.dumps(env)))
    for other in copies:
        assert other.curriculum_progress == env.curriculum_progress == pytest.approx(0.4)
        assert other.tolerance_deg == env.tolerance_deg == 2.0
    for other in copies:
        # the copy's fast step reads the copy's band, not the original's
        other.set_curriculum_progress(1.0)
        other.reset()
        assert other.step(ZERO)[4]["tolerance_deg"] == 0.02
        assert env.step(ZERO)[4]["tolerance_deg"] == 2.0


# ---- the evaluator drops it; a tiny training run with it --------------------------------------------
class _Zero:
    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.zeros(5, dtype=np.float32), state


def test_evaluate_drops_the_curriculum():
    from scole_gym.evaluation import evaluate

    cur = {"tolerance_deg": 1.0, "initial": 0.0, "steps": 10}
    kw = dict(HOLD, max_time_s=2.0, randomize={"initial": 1.0})
    with_cur = evaluate(_Zero(), ENV_ID, episodes=2, seed=3, env_kwargs={**kw, "curriculum": cur}, progress=False)
    plain = evaluate(_Zero(), ENV_ID, episodes=2, seed=3, env_kwargs=kw, progress=False)
    assert "curriculum" not in with_cur.env_kwargs
    for a, b in zip(with_cur.episodes, plain.episodes):
        assert a["return"] == b["return"] and a["final_pointing_error_deg"] == b["final_pointing_error_deg"]


def test_ars_run_with_a_curriculum_trains_resumes_and_evaluates_without_it(tmp_path):
    pytest.importorskip("sb3_contrib")
    import train
    import agents
    from scole_gym.evaluation import evaluate
    from tests.agents.test_train_ars import ARGS, ARS_HP, ITERATION, KW, _file, _rows

    steps = 160  # per copy: the run's 2 x 160 steps over 4 copies are half of it
    cur = {"tolerance_deg": 1.0, "steps": steps, "stages": 2}
    hp = {**ARS_HP, "env_kwargs": {**KW, "curriculum": cur}}
    out = str(tmp_path / "run")
    res = train.run(["--algo", "ars", "--hyperparams", _file(tmp_path, hp), "--out", out, "--seed", "1"] + ARGS)
    venv = res["model"].env
    assert res["num_timesteps"] == 2 * ITERATION
    assert venv.curriculum_progress == pytest.approx(2 * ITERATION / 4 / steps)
    agent = agents.load(out)
    assert agent.env_kwargs["curriculum"] == cur
    assert "curriculum" not in agent.env_options  # not an interface option
    ev = evaluate(agent, ENV_ID, episodes=1, seed=7, progress=False)
    assert "curriculum" not in ev.env_kwargs
    # the run's periodic evaluation (on the training kwargs, curriculum dropped) saw the same episode
    assert ev.summary["return"] == pytest.approx(float(_rows(f"{out}/eval_log.csv")[-1]["return"]), rel=1e-9)
    # a resumed run's fresh envs continue from the steps each copy has taken
    res2 = train.run(["--resume", "--out", out, "--timesteps", str(2 * ITERATION + 1)] + ARGS)
    assert res2["model"].env.curriculum_progress == pytest.approx(3 * ITERATION / 4 / steps)


def test_fast_and_batched_paths_agree_with_a_curriculum():
    cur = {"tolerance_deg": 1.0, "initial": 0.5, "steps": 40, "stages": 4}
    fast = OrbitSlewEnv(curriculum=cur, randomize=RND, **HOLD)
    slow = OrbitSlewEnv(curriculum=cur, randomize=RND, **HOLD)
    slow.stepper = BatchedStepper(slow.task)  # the batched path
    np.testing.assert_array_equal(fast.reset(seed=8)[0], slow.reset(seed=8)[0])
    rng = np.random.default_rng(1)
    seen = set()
    for t in range(120):
        a = rng.uniform(-0.3, 0.3, 5).astype(np.float32)
        of, rf, tef, trf, inf_f = fast.step(a)
        os_, rs, tes, trs, inf_s = slow.step(a)
        np.testing.assert_allclose(of, os_, rtol=1e-6, atol=1e-7, err_msg=f"step {t}")
        assert rf == pytest.approx(rs, rel=1e-9, abs=1e-12)
        assert (tef, trf, inf_f["settled"], inf_f["tolerance_deg"]) == (tes, trs, inf_s["settled"], inf_s["tolerance_deg"])
        seen.add(inf_f["tolerance_deg"])
        if tef or trf:
            fast.reset()
            slow.reset()
    assert len(seen) >= 3  # the band moved through the stages

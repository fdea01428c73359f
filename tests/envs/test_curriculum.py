"""The episode band (``set_band``, ``reset(options=...)``: :mod:`scole_gym.envs.band`) and the
curriculum's schedule of it (:mod:`agents.curriculum`): validation, the band and the initial
fraction against their definitions, the band fixed per episode, the reward and the settle test
at the band (the physics), the vector and batched envs per copy, copies, and the evaluator,
which has nothing to drop.  Training with a curriculum: ``tests/agents/test_curriculum_training.py``."""

import copy
import math
import pickle

import gymnasium as gym
import numpy as np
import pytest

import scole_gym  # noqa: F401  (registers the ids)
from agents.curriculum import CurriculumWrapper, check_curriculum, curriculum_band
from scole_gym.envs import OrbitSlewEnv, OrbitSlewVectorEnv
from scole_gym.envs.slew import BatchedStepper

ENV_ID = "scole_gym/OrbitSlew-v0"
FAST = {"maneuver": "roll20", "n_modes": 3, "max_time_s": 6.0}
HOLD = {"maneuver": "hold", "n_modes": 3, "max_time_s": 1.0}
ZERO = np.zeros(5, dtype=np.float32)
RND = {"initial": 1.0}


# ---- validation: the schedule, the env's band, the env option refused -------------------------------
BAD = [
    # (curriculum, randomize, words the message must name)
    ("band", None, ["curriculum='band'"]),
    ([1.0], None, ["curriculum=[1.0]"]),
    ({}, None, ["curriculum={}", "tolerance_deg", "initial"]),
    ({"steps": 10}, None, ["curriculum=", "tolerance_deg", "initial"]),
    ({"tolerance_deg": 1.0}, None, ["curriculum=", "'steps'"]),
    ({"tolerance_deg": 1.0, "steps": 10, "rate": 2}, None, ["curriculum key='rate'", "tolerance_deg"]),
    *[({"tolerance_deg": v, "steps": 10}, None, ["curriculum['tolerance_deg']=" + repr(v), "(0.02, 10.0]"])
      for v in (0.02, 0.01, 10.5, math.nan, math.inf, "1", True)],
    *[({"initial": v, "steps": 10}, RND, ["curriculum['initial']=" + repr(v), "[0, 1]"]) for v in (-0.1, 1.5, math.nan)],
    ({"initial": 0.5, "steps": 10}, None, ["curriculum['initial']=0.5", "randomize['initial'] > 0"]),
    ({"initial": 0.5, "steps": 10}, {"initial": 0.0, "stiffness": 0.1}, ["curriculum['initial']=0.5", "randomize['initial'] > 0"]),
    *[({"tolerance_deg": 1.0, "steps": v}, None, ["curriculum['steps']=" + repr(v), "an integer >= 1"]) for v in (0, -3, 2.5, "10")],
    *[({"tolerance_deg": 1.0, "steps": 10, "stages": v}, None, ["curriculum['stages']=" + repr(v), "an integer >= 1"])
      for v in (0, 1.5)],
]


@pytest.mark.parametrize("curriculum, randomize, words", BAD, ids=[repr(b[0]) for b in BAD])
def test_every_bad_curriculum_raises_naming_it(curriculum, randomize, words):
    from agents.hyperparams import validate_hyperparams

    for check in (lambda: check_curriculum(curriculum, randomize),
                  lambda: validate_hyperparams({"n_timesteps": 1, "env_kwargs": {"randomize": randomize}, "curriculum": curriculum},
                                               "ppo")):
        with pytest.raises(ValueError) as exc:
            check()
        for word in words:
            assert word in str(exc.value), (word, str(exc.value))


@pytest.mark.parametrize("make", [lambda kw: OrbitSlewEnv(**kw), lambda kw: OrbitSlewVectorEnv(2, **kw),
                                  lambda kw: gym.make(ENV_ID, **kw)], ids=["single", "vector", "gym.make"])
def test_the_env_option_curriculum_is_refused_saying_where_it_went(make):
    with pytest.raises(ValueError) as exc:
        make(dict(FAST, curriculum={"tolerance_deg": 1.0, "steps": 10}))
    for word in ("curriculum={'tolerance_deg': 1.0, 'steps': 10}", "'train.py' section", "CurriculumCallback", "set_band"):
        assert word in str(exc.value), (word, str(exc.value))


BAD_BANDS = [
    *[({"tolerance_deg": v}, f"tolerance_deg={v!r}", "[0.02, 10.0]") for v in (0.019, 10.5, math.nan, True, "1")],
    *[({"initial_fraction": v}, f"initial_fraction={v!r}", "[0, 1]") for v in (-0.1, 1.5, math.inf)],
    ({"initial_fraction": 0.5}, "initial_fraction=0.5", "randomize['initial'] > 0"),  # (FAST does not randomize)
]


@pytest.mark.parametrize("band, name, allowed", BAD_BANDS, ids=[b[1] for b in BAD_BANDS])
def test_every_bad_band_raises_naming_it(band, name, allowed):
    for env in (OrbitSlewEnv(**FAST), OrbitSlewVectorEnv(2, **FAST)):
        for set_it in (lambda: env.set_band(**band), lambda: env.reset(seed=0, options=band)):
            with pytest.raises(ValueError) as exc:
                set_it()
            assert name in str(exc.value) and allowed in str(exc.value), str(exc.value)
    with pytest.raises(ValueError, match=r"reset option='seed'.*\['tolerance_deg', 'initial_fraction'\]"):
        OrbitSlewEnv(**FAST).reset(options={"seed": 1})


GOOD = [
    # (curriculum, randomize, the validated curriculum, (tolerance_deg, initial_fraction) at p = 0)
    ({"tolerance_deg": 10, "steps": 1}, None, {"tolerance_deg": 10.0, "steps": 1, "stages": None}, (10.0, 1.0)),
    ({"tolerance_deg": 0.021, "steps": np.int64(5), "stages": 1}, None, {"tolerance_deg": 0.021, "steps": 5, "stages": 1}, (0.021, 1.0)),
    ({"initial": 0, "steps": 3}, RND, {"initial": 0.0, "steps": 3, "stages": None}, (0.02, 0.0)),
    ({"initial": 1.0, "tolerance_deg": 2.0, "steps": 3, "stages": None}, RND,
     {"initial": 1.0, "tolerance_deg": 2.0, "steps": 3, "stages": None}, (2.0, 1.0)),
]


@pytest.mark.parametrize("curriculum, randomize, validated, start", GOOD, ids=[repr(g[0]) for g in GOOD])
def test_good_curricula_are_accepted_and_run_from_their_start_to_the_problem(curriculum, randomize, validated, start):
    # held as the validated dict (Python numbers, stages None where not given); the wrapper's first
    # episode has the starting band and fraction, the episode after the schedule's end the problem's
    got = check_curriculum(curriculum, randomize)
    assert got == validated and all(type(v) in (int, float, type(None)) for v in got.values()), got
    env = CurriculumWrapper(OrbitSlewEnv(randomize=randomize, **FAST), curriculum)
    env.reset(seed=0)
    assert (env.unwrapped.tolerance_deg, env.unwrapped.initial_fraction) == start
    # just before the end: one stage still holds the start, a continuous schedule has moved on
    assert (curriculum_band(got, 0.99) == start) == (validated["stages"] == 1)
    env.steps_taken = validated["steps"]
    env.reset()
    assert (env.unwrapped.tolerance_deg, env.unwrapped.initial_fraction) == (0.02, 1.0) == curriculum_band(got, 1.0)


# ---- the schedule: the band and the initial fraction -------------------------------------------------
def test_band_is_geometric_and_the_fraction_linear_in_the_progress():
    cur = check_curriculum({"tolerance_deg": 2.0, "initial": 0.2, "steps": 10}, RND)
    assert curriculum_band(cur, 0.0) == (2.0, 0.2)  # p = 0: the start
    tol, frac = curriculum_band(cur, 0.5)
    assert tol == pytest.approx(math.sqrt(2.0 * 0.02), rel=1e-12)  # the geometric mean
    assert frac == pytest.approx(0.6, rel=1e-12)
    assert curriculum_band(cur, 1.0) == curriculum_band(cur, 7.0) == (0.02, 1.0)  # exactly the problem's band at the end
    # the wrapper counts the env's steps across episodes: 3 steps, then a reset at p = 3/10
    env = CurriculumWrapper(OrbitSlewEnv(randomize=RND, **FAST), cur)
    env.reset(seed=0)
    for _ in range(3):
        env.step(ZERO)
    assert env.progress == pytest.approx(0.3)
    env.reset()
    assert env.unwrapped.tolerance_deg == pytest.approx(2.0 * 0.01**0.3, rel=1e-12)
    assert env.unwrapped.initial_fraction == pytest.approx(0.2 + 0.8 * 0.3, rel=1e-12)
    for _ in range(20):  # beyond the end: p stays 1
        env.step(ZERO)
    assert env.progress == 1.0


def test_stages_quantize_the_progress_down():
    cur = check_curriculum({"tolerance_deg": 2.0, "initial": 0.2, "steps": 8, "stages": 4}, RND)
    assert curriculum_band(cur, 0.24) == (2.0, 0.2)  # still stage 0
    tol, frac = curriculum_band(cur, 0.6)  # stage 2 of 4: p = 0.5
    assert tol == pytest.approx(0.2, rel=1e-12) and frac == pytest.approx(0.6, rel=1e-12)
    tol, frac = curriculum_band(cur, 0.99)  # p = 0.75: 2 * (0.01)^0.75 = 2 * 10^-1.5
    assert tol == pytest.approx(2.0 * 10**-1.5, rel=1e-12) and frac == pytest.approx(0.8, rel=1e-12)
    env = CurriculumWrapper(OrbitSlewEnv(randomize=RND, **FAST), cur)  # 6 steps of 8 counted: stage 3
    env.reset(seed=0)
    for _ in range(6):
        env.step(ZERO)
    env.reset()
    assert env.unwrapped.tolerance_deg == pytest.approx(2.0 * 10**-1.5, rel=1e-12)


def test_band_is_fixed_within_an_episode_and_changes_at_the_next_reset():
    env = gym.make(ENV_ID, **FAST)
    assert "tolerance_deg" not in env.reset(seed=1)[1]  # none without a band set: the info of every env before
    _, info = env.reset(seed=1, options={"tolerance_deg": 2.0})
    assert info["tolerance_deg"] == 2.0
    env.unwrapped.set_band(tolerance_deg=0.5)
    for _ in range(8):  # the episode keeps its band
        _, _, te, tr, info = env.step(ZERO)
        assert not (te or tr) and info["tolerance_deg"] == 2.0 == env.unwrapped.tolerance_deg
    _, info = env.reset()
    assert info["tolerance_deg"] == env.unwrapped.tolerance_deg == 0.5
    _, info = env.reset()  # the band set holds for the next episodes too
    assert info["tolerance_deg"] == 0.5


def test_initial_fraction_scales_the_draw_and_keeps_the_generator_stream():
    env = OrbitSlewEnv(randomize=RND, **FAST)
    ref = OrbitSlewEnv(randomize=RND, **FAST)
    nominal = OrbitSlewEnv(**FAST)
    obs, _ = env.reset(seed=5, options={"initial_fraction": 0.0})
    np.testing.assert_array_equal(obs, nominal.reset(seed=5)[0])  # fraction 0: the nominal initial state
    first, _ = ref.reset(seed=5)
    assert np.abs(first - obs).max() > 1e-3  # (the draw is not zero)
    # the draw was consumed: at fraction 1 the next episode is the reference's second one, exactly
    np.testing.assert_array_equal(env.reset(options={"initial_fraction": 1.0})[0], ref.reset()[0])
    for _ in range(5):
        a = env.np_random.uniform(-0.2, 0.2, 5).astype(np.float32)
        r1, r2 = env.step(a), ref.step(a)
        np.testing.assert_array_equal(r1[0], r2[0])
        assert r1[1] == r2[1]
    # fraction 1/2 halves the drawn deviation (roll20 starts at zero)
    half = OrbitSlewEnv(randomize=RND, **FAST)
    half.reset(seed=9, options={"initial_fraction": 0.5})
    ref.reset(seed=9)
    x_half, x_ref = half.task.current()[0][0], ref.task.current()[0][0]
    np.testing.assert_allclose(x_half, 0.5 * x_ref, rtol=1e-15, atol=0.0)
    assert np.abs(x_ref).max() > 0


# ---- the physics: the reward and the settle test at the band ----------------------------------------------
@pytest.mark.parametrize("observation", ["state", "sensors"])  # the single env's fast path and the batched path
def test_pointing_term_uses_the_band(observation):
    band = 0.5
    kw = dict(FAST, observation=observation)
    env = OrbitSlewEnv(**kw)
    plain = OrbitSlewEnv(**kw)
    env.reset(seed=2, options={"tolerance_deg": band})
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


def _fly_lqr(band):
    """roll20 under LQR on the batched path, with the band ``band`` (None: none set), to its settle:
    each step's pointing error, vibration energy, squared rate error and info."""
    from baselines import make_baseline

    env = OrbitSlewEnv(maneuver="roll20", n_modes=3, max_time_s=40.0)
    env.stepper = BatchedStepper(env.task)  # (its simulator holds the state: the rate error read below)
    ctrl = make_baseline("lqr", env)
    obs, _ = env.reset(seed=0, options=None if band is None else {"tolerance_deg": band})
    rows, n_p = [], env.task.tables.n_p
    while True:
        obs, _, te, tr, info = env.step(ctrl.predict(obs, deterministic=True)[0])
        om = env.task.sim.deviation()[0][3 + n_p : 6 + n_p]  # the rate error (reference "bang-bang")
        rows.append((info["pointing_error_deg"], info["elastic_energy_j"], float(om @ om), info))
        if te or tr:
            return env, rows


def test_a_2_deg_band_settles_where_the_reward_s_settle_test_says_and_earlier_than_0_02():
    """The settle test at band b: pointing error <= b, energy <= E_ref (b / 0.02)^2, squared rate
    error <= (tol / 4 s)^2 (b / 0.02)^2; the time term -w f per step until then (that step's
    included: the time the reward charges is the settling time), the bonus at it.
    Measured on the record of the env with no band, the first step in spec at 2 deg is where the
    2 deg env settles, and the one at 0.02 deg where the plain env does (later)."""
    plain_env, plain = _fly_lqr(None)
    loose_env, loose = _fly_lqr(2.0)
    rew = plain_env.task.reward

    def first_in_spec(rows, tol):
        s2 = (tol / 0.02) ** 2
        return next(k for k, (pe, e, r2, _) in enumerate(rows)
                    if pe <= tol and e <= rew.energy_in_spec_j * s2 and r2 <= rew.rate_tol2 * s2)

    k_plain, k_loose = len(plain) - 1, len(loose) - 1  # (the last steps: each env ended at its settle)
    assert plain[-1][3]["settled"] and loose[-1][3]["settled"]
    assert k_plain == first_in_spec(plain, 0.02) and k_loose == first_in_spec(plain, 2.0) < k_plain
    assert (k_loose + 1) * loose_env.control_dt == pytest.approx(10.05) and (k_plain + 1) * plain_env.control_dt == pytest.approx(13.35)
    f = plain_env.control_dt / plain_env.task.t_ref
    for k, (pe, _, _, info) in enumerate(loose):  # the same flight until the settle, the terms at their bands
        pe0, _, _, info0 = plain[k]
        assert pe == pe0
        assert info["reward_components"]["time"] == info0["reward_components"]["time"] == -f
        assert info["reward_components"]["settle_bonus"] == (1.0 if k == k_loose else 0.0)
        assert info["reward_components"]["pointing"] == pytest.approx(-f * math.log1p(pe / 2.0) / math.log(1001.0), rel=1e-12)
        assert info0["reward_components"]["pointing"] == pytest.approx(-f * math.log1p(pe / 0.02) / math.log(1001.0), rel=1e-12)
    # the time the reward charges: f per step until the settle, (k + 1) f = settling time / T_ref
    for rows, k in ((loose, k_loose), (plain, k_plain)):
        assert sum(r[3]["reward_components"]["time"] for r in rows) == pytest.approx(-(k + 1) * f, rel=1e-12)


def test_settled_comes_on_at_the_loose_band_where_the_tight_band_does_not():
    """``hold`` starts ringing at 5 tolerances (0.1 deg of LOS error per mode): within a 1 deg
    band (energy and rate thresholds scaled by 50^2 and 50) at the first step, not within 0.02."""
    env = OrbitSlewEnv(**HOLD)
    plain = OrbitSlewEnv(**HOLD)
    env.reset(seed=0, options={"tolerance_deg": 1.0})
    plain.reset(seed=0)
    _, r, te, _, info = env.step(ZERO)
    _, r0, te0, _, info0 = plain.step(ZERO)
    assert 0.02 < info["pointing_error_deg"] < 1.0
    assert te and info["settled"] and info["reward_components"]["settle_bonus"] == 1.0
    assert not te0 and not info0["settled"] and info0["reward_components"]["settle_bonus"] == 0.0


def test_the_problem_s_band_steps_as_the_env_with_none_set():
    env = OrbitSlewEnv(randomize=RND, **HOLD)
    plain = OrbitSlewEnv(randomize=RND, **HOLD)
    env.set_band(tolerance_deg=0.02, initial_fraction=1.0)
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
    venv = OrbitSlewVectorEnv(3, **HOLD)
    _, info = venv.reset(seed=0, options={"tolerance_deg": 2.0})
    np.testing.assert_array_equal(info["tolerance_deg"], [2.0, 2.0, 2.0])
    venv.set_band(tolerance_deg=0.02)
    venv.set_band(tolerance_deg=0.5, indices=[2])
    _, _, te, _, info = venv.step(np.zeros((3, 5), np.float32))
    np.testing.assert_array_equal(info["tolerance_deg"], [2.0, 2.0, 2.0])  # fixed until each copy's reset
    assert te.all()  # settled in the 2 deg band; the next step resets them (NEXT_STEP) with their next bands
    _, _, _, _, info = venv.step(np.zeros((3, 5), np.float32))
    np.testing.assert_array_equal(info["tolerance_deg"], [0.02, 0.02, 0.5])
    np.testing.assert_array_equal(venv.tolerance_deg, [0.02, 0.02, 0.5])


def test_batched_vec_env_equals_single_envs_with_the_same_bands():
    from stable_baselines3.common.vec_env import DummyVecEnv

    from agents.batched import BatchedVecEnv
    from agents.factory import make_env

    kw = dict(HOLD, randomize={"initial": 3.0})
    cur = check_curriculum({"tolerance_deg": 0.5, "initial": 0.25, "steps": 60, "stages": 3}, kw["randomize"])
    n, seed = 3, 11
    dummy = DummyVecEnv([lambda: make_env(ENV_ID, kw, None, monitor=True) for _ in range(n)])
    batched = BatchedVecEnv(ENV_ID, n, kw, None)
    dummy.seed(seed)
    batched.seed(seed)
    for venv in (dummy, batched):
        venv.env_method("set_band", *curriculum_band(cur, 0.0))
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
        assert batched.get_attr("initial_fraction") == dummy.get_attr("initial_fraction")
        bands.update(tol_d)
        for venv in (dummy, batched):  # the schedule of the next resets, as the callback sets it
            venv.env_method("set_band", *curriculum_band(cur, (t + 2) / cur["steps"]))
    assert ends >= n and len(bands) >= 2  # episodes ended and the band moved
    batched.env_method("set_band", 0.3, indices=[1])  # one copy's, as on a DummyVecEnv
    dummy.env_method("set_band", 0.3, indices=[1])
    np.testing.assert_array_equal(batched.task.band.next_tolerance_deg, [0.02, 0.3, 0.02])
    with pytest.raises(NotImplementedError, match="allowed: 'set_band'"):
        batched.env_method("set_curriculum_progress", 0.5)


def test_a_dummy_vec_env_s_set_options_sets_the_band_of_its_next_reset():
    from stable_baselines3.common.vec_env import DummyVecEnv

    venv = DummyVecEnv([lambda: gym.make(ENV_ID, **HOLD) for _ in range(2)])
    venv.set_options({"tolerance_deg": 1.5})
    venv.reset()
    assert venv.get_attr("tolerance_deg") == [1.5, 1.5]
    venv.set_options({"tolerance": 1.5})
    with pytest.raises(ValueError, match=r"reset option='tolerance'"):
        venv.reset()


def test_copies_and_pickles_keep_their_own_band():
    env = OrbitSlewEnv(**FAST)
    env.reset(seed=3, options={"tolerance_deg": 2.0})
    for _ in range(4):
        env.step(ZERO)
    copies = (copy.deepcopy(env), pickle.loads(pickle.dumps(env)))
    for other in copies:
        assert other.tolerance_deg == env.tolerance_deg == 2.0
    for other in copies:
        # the copy's fast step reads the copy's band, not the original's
        other.reset(options={"tolerance_deg": 0.02})
        assert other.step(ZERO)[4]["tolerance_deg"] == 0.02
        assert env.step(ZERO)[4]["tolerance_deg"] == 2.0


def test_fast_and_batched_paths_agree_with_a_band():
    cur = check_curriculum({"tolerance_deg": 1.0, "initial": 0.5, "steps": 40, "stages": 4}, RND)
    fast = CurriculumWrapper(OrbitSlewEnv(randomize=RND, **HOLD), cur)
    slow = CurriculumWrapper(OrbitSlewEnv(randomize=RND, **HOLD), cur)
    slow.unwrapped.stepper = BatchedStepper(slow.unwrapped.task)  # the batched path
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


# ---- the evaluator: nothing to drop ----------------------------------------------------------------------
class _Zero:
    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.zeros(5, dtype=np.float32), state


def test_evaluate_flies_the_problem_and_refuses_a_curriculum_option(monkeypatch):
    from scole_gym.envs.band import EpisodeBand
    from scole_gym.evaluation import evaluate

    begun, infos = [], []
    begin, step = EpisodeBand.begin_episode, OrbitSlewEnv.step

    def record_begin(band, i):
        begin(band, i)
        begun.append((float(band.tolerance_deg[i]), float(band.spec_scale2[i]), bool(band.active_rows[i]), band.active))

    def record_step(env, action):
        out = step(env, action)
        infos.append(out[4])
        return out

    monkeypatch.setattr(EpisodeBand, "begin_episode", record_begin)
    monkeypatch.setattr(OrbitSlewEnv, "step", record_step)
    kw = dict(HOLD, max_time_s=2.0, randomize={"initial": 1.0})
    res = evaluate(_Zero(), ENV_ID, episodes=2, seed=3, env_kwargs=kw, progress=False)
    assert res.env_kwargs == {**kw, "terminate_on_settle": False}
    # no band active: every episode began at the problem's 0.02 deg, no info carries a band
    assert len(begun) >= 2 and set(begun) == {(0.02, 1.0, False, False)}
    assert infos and not any("tolerance_deg" in info for info in infos)
    with pytest.raises(ValueError, match=r"curriculum=.*'train.py' section"):
        evaluate(_Zero(), ENV_ID, episodes=1, seed=3, env_kwargs={**kw, "curriculum": {"tolerance_deg": 1.0, "steps": 10}},
                 progress=False)


# ---- the band's interface: SB3's set_options, the info from the next episode on, indices ------------
def test_a_batched_vec_env_s_set_options_sets_the_band_as_a_dummy_vec_env_s():
    from agents.batched import BatchedVecEnv

    venv = BatchedVecEnv(ENV_ID, 2, HOLD, None)
    venv.set_options({"tolerance_deg": 1.5})
    venv.reset()
    assert venv.get_attr("tolerance_deg") == [1.5, 1.5]
    venv.set_options([{"tolerance_deg": 0.5}, {}])  # one per copy
    venv.reset()
    assert venv.get_attr("tolerance_deg") == [0.5, 1.5]
    venv.reset()  # (the options are for one reset; the band stays for the episodes after it)
    assert venv.get_attr("tolerance_deg") == [0.5, 1.5]
    venv.set_options({"tolerance": 1.5})
    with pytest.raises(ValueError, match=r"reset option='tolerance' is not allowed; allowed: \['tolerance_deg', 'initial_fraction'\]"):
        venv.reset()


def test_a_bad_set_options_entry_changes_no_copy_s_band():
    """Every copy's options are checked before any is applied: a bad value for copy 1 leaves
    copy 0's band as it was (and says which copy); a list of another length is refused."""
    from agents.batched import BatchedVecEnv

    venv = BatchedVecEnv(ENV_ID, 2, HOLD, None)
    venv.reset()
    venv.set_options([{"tolerance_deg": 1.0}, {"tolerance_deg": 50.0}])
    with pytest.raises(ValueError, match=r"tolerance_deg=50.0 is not allowed") as exc:
        venv.reset()
    venv.set_options(None)
    venv.reset()
    assert venv.get_attr("tolerance_deg") == [0.02, 0.02]
    assert str(exc.value).startswith("set_options, copy 1: ")
    venv.set_options([{"tolerance_deg": 1.0}])
    with pytest.raises(ValueError, match=r"set_options: 1 entries is not allowed; allowed: one dict \(or None\) per copy \(2\)"):
        venv.reset()


def _single(batched_path):
    env = OrbitSlewEnv(**FAST)
    if batched_path:
        env.stepper = BatchedStepper(env.task)
    return env


def _first_info(env, seed):
    """The info of a SCOLE env's first step after a reset (a vector env's: copy 0's)."""
    env.reset(seed=seed)
    return _step_info(env)


def _step_info(env):
    if isinstance(env, OrbitSlewVectorEnv):
        info = env.step(np.zeros((env.num_envs, 5), np.float32))[4]
        return {k: v[0] for k, v in info.items() if not k.startswith("_") and not isinstance(v, dict)
                and (f"_{k}" not in info or info[f"_{k}"][0])}
    return env.step(ZERO)[4]


@pytest.mark.parametrize("path", ["fast", "batched-step", "vector"])
def test_a_band_set_mid_episode_enters_the_info_from_the_next_episode_on(path):
    env = {"fast": lambda: _single(False), "batched-step": lambda: _single(True), "vector": lambda: OrbitSlewVectorEnv(2, **FAST)}[path]()
    assert "tolerance_deg" not in _first_info(env, 1)
    env.set_band(tolerance_deg=1.0)
    assert "tolerance_deg" not in _step_info(env)  # the episode runs on as it began: no band, no key
    assert _first_info(env, 2)["tolerance_deg"] == 1.0  # the next one runs with it
    assert _step_info(env)["tolerance_deg"] == 1.0


def test_a_vector_env_s_info_carries_the_band_of_the_copies_that_began_with_one():
    venv = OrbitSlewVectorEnv(2, **HOLD)
    venv.reset(seed=0)
    venv.set_band(tolerance_deg=2.0, indices=[1])
    _, info = venv.reset(seed=0)
    np.testing.assert_array_equal(info["_tolerance_deg"], [False, True])  # copy 0 has none set
    assert info["tolerance_deg"][1] == 2.0 and info["_pointing_error_deg"].all()


@pytest.mark.parametrize("indices", [[0.7], [True], [2], [-1], [0, 5], 3, "0"])
def test_bad_indices_of_set_band_are_refused_naming_them_and_the_range(indices):
    from agents.batched import BatchedVecEnv

    for venv in (OrbitSlewVectorEnv(2, **HOLD), BatchedVecEnv(ENV_ID, 2, HOLD, None)):
        with pytest.raises(ValueError, match=r"indices=.* is not allowed; allowed: None or whole numbers in \[0, 2\)"):
            venv.set_band(tolerance_deg=1.0, indices=indices)
        np.testing.assert_array_equal(venv.task.band.next_tolerance_deg, [0.02, 0.02])  # nothing set
    venv.set_band(tolerance_deg=1.0, indices=np.array([1]))  # an integer array is whole numbers
    np.testing.assert_array_equal(venv.task.band.next_tolerance_deg, [0.02, 1.0])


def test_a_band_without_values_switches_nothing_on():
    env = OrbitSlewEnv(**FAST)
    env.set_band()
    env.reset(seed=1, options={"tolerance_deg": None, "initial_fraction": None})
    assert "tolerance_deg" not in env.step(ZERO)[4] and not env.task.band.active
    assert env.tolerance_deg == 0.02


def test_a_bad_band_option_is_refused_before_the_reset_re_seeds_the_env():
    env, twin = OrbitSlewEnv(randomize=RND, **FAST), OrbitSlewEnv(randomize=RND, **FAST)
    env.reset(seed=4)
    twin.reset(seed=4)
    with pytest.raises(ValueError, match="tolerance_deg=50"):
        env.reset(seed=99, options={"tolerance_deg": 50})
    np.testing.assert_array_equal(env.reset()[0], twin.reset()[0])  # its generator goes on as the twin's

"""The challenge ``"structure"`` (scole_gym.envs.challenge, scole_gym.envs.randomizer): its
per-episode draw is ``randomize``'s, bit for bit; its drift's chain switches at its segments and
converges as it is refined; a drift of 0 is none, bit for bit; a drift moves the first mode's
frequency by the square root of the stiffness; the single and vector envs draw alike; bad specs
raise."""

import numpy as np
import pytest

import scole_gym  # noqa: F401  (registers the ids)
from scole_gym.envs import LabSlewEnv, OrbitSlewEnv, OrbitSlewVectorEnv
from scole_gym.envs.randomizer import drift_segments

SMALL = dict(n_modes=3, max_time_s=2.0, control_dt=0.1)
SPREAD = {"stiffness": 0.2, "mass": 0.1, "damping": 0.3, "n_variants": 3}


def _states(env, actions, seed):
    """The states (perturbation coordinates) and observations of a rollout from a reset with ``seed``."""
    obs, _ = env.reset(seed=seed)
    xs, os_ = [env.unwrapped.task.current()[0][0].copy()], [obs]
    for a in actions:
        obs, _, te, tr, _ = env.step(a)
        xs.append(env.unwrapped.task.current()[0][0].copy())
        os_.append(obs)
        if te or tr:
            break
    return np.stack(xs), np.stack(os_)


def _actions(n, seed=0, amp=0.5):
    return np.random.default_rng(seed).uniform(-amp, amp, (n, 5)).astype(np.float32)


@pytest.mark.parametrize("dynamics", ["perturbation", "nonlinear"])
def test_without_a_drift_it_is_randomize_bit_for_bit(dynamics):
    """The same structures and the same draw per reset as ``randomize`` with the same keys (on
    the batched path either way: an empty challenge makes it the single env's step)."""
    kw = dict(SMALL, dynamics=dynamics, observation="sensors")
    a = OrbitSlewEnv(challenge={"structure": SPREAD}, **kw)
    b = OrbitSlewEnv(randomize=SPREAD, challenge={}, **kw)
    acts = _actions(20)
    picked = set()
    for seed in range(4):
        xa, oa = _states(a, acts, seed)
        xb, ob = _states(b, acts, seed)
        np.testing.assert_array_equal(xa, xb)
        np.testing.assert_array_equal(oa, ob)
        assert a.task.variant[0] == b.task.variant[0]
        picked.add(int(a.task.variant[0]))
    assert len(a.task.sims) == 4 and len(picked) > 1  # (the nominal and 3 variants; seeds pick different ones)


def test_a_drift_of_zero_is_no_drift_bit_for_bit():
    acts = _actions(20)
    a = OrbitSlewEnv(challenge={"structure": {**SPREAD, "drift": 0.0, "drift_steps": 5}}, **SMALL)
    b = OrbitSlewEnv(challenge={"structure": SPREAD}, **SMALL)
    for seed in (0, 1):
        xa, oa = _states(a, acts, seed)
        xb, ob = _states(b, acts, seed)
        np.testing.assert_array_equal(xa, xb)
        np.testing.assert_array_equal(oa, ob)
    assert len(a.task.sims) == len(b.task.sims) == 4 and a.task.drift_factors is None


@pytest.mark.parametrize("dynamics", ["perturbation", "nonlinear"])
def test_the_chain_switches_structure_at_its_segments(dynamics):
    """Each segment flies its base's structure with the mast stiffnesses times the drift's
    factor at the segment's midpoint, its modes the base's, its frequencies the base's times the
    factor's square root; the state is carried over at a switch (a step on the new structure
    from the old one's state)."""
    r, n = 0.3, 4
    env = OrbitSlewEnv(challenge={"structure": {"stiffness": 0.1, "n_variants": 2, "drift": r, "drift_steps": n}},
                       dynamics=dynamics, **SMALL)
    task = env.task
    env.reset(seed=3)
    starts, mids = drift_segments(task.max_steps, n)
    assert starts.tolist() == [0, 5, 10, 15] and task.max_steps == 20
    np.testing.assert_allclose(task.drift_factors, 1 + r * (starts + 2.5) / 20, rtol=1e-15)
    base = int(task.variant[0]) // n
    assert base in (0, 1, 2) and len(task.sims) == 3 * n
    m0 = task.models[base * n]
    seen = []
    for k in range(task.max_steps):
        seen.append(int(task.variant[0]))
        before = task.sims[seen[-1]].x[0].copy() if dynamics == "nonlinear" else None
        env.step(np.zeros(5, np.float32))
        v = int(task.variant[0])
        if dynamics == "nonlinear" and v != seen[-1]:  # the new structure starts from the old one's state
            np.testing.assert_array_equal(task.sims[v].x[0], task.sims[seen[-1]].x[0])
            assert not np.array_equal(task.sims[v].x[0], before)
    assert seen == [base * n + int(np.searchsorted(starts, k, side="right")) - 1 for k in range(20)]
    for j in range(n):
        m = task.models[base * n + j]
        f = task.drift_factors[j] / task.drift_factors[0]
        for key in ("mast_ei_x", "mast_ei_y", "mast_gj"):
            assert getattr(m.params, key) == pytest.approx(getattr(m0.params, key) * f, rel=1e-14)
        for key in ("mast_mass_per_length", "reflector_mass", "damping_ratio"):
            assert getattr(m.params, key) == getattr(m0.params, key)
        np.testing.assert_allclose(m.mode_shapes, m0.mode_shapes, atol=1e-8 * np.abs(m0.mode_shapes).max())
        np.testing.assert_allclose(m.modal_frequencies_rad, m0.modal_frequencies_rad * np.sqrt(f), rtol=1e-7)


def _crossings(t, y):
    """The times where ``y`` crosses zero (linear interpolation between samples)."""
    i = np.flatnonzero(np.sign(y[:-1]) * np.sign(y[1:]) < 0)
    return t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])


def _free_decay(dynamics, structure, n_modes=2, max_time_s=40.0):
    """The task and its states (perturbation coordinates, every step) of the orbit's ``hold``
    (the first two modes ringing) flown without feedback."""
    env = OrbitSlewEnv(n_modes=n_modes, max_time_s=max_time_s, control_dt=0.1, maneuver="hold", dynamics=dynamics,
                       challenge={"structure": structure})
    env.reset(seed=0)
    xs = [env.task.current()[0][0].copy()]
    for _ in range(env.task.max_steps):
        env.step(np.zeros(5, np.float32))
        xs.append(env.task.current()[0][0].copy())
    return env.task, np.stack(xs)


@pytest.mark.parametrize("dynamics", ["perturbation", "nonlinear"])
def test_a_drift_moves_the_first_modes_frequency_by_the_square_root_of_the_stiffness(dynamics):
    """The first mode's free decay in each half of the record (a chain of 2): its frequency,
    from the spacing of its zero crossings, is the nominal's times the square root of the half's
    stiffness factor, 1 + r t / T at its midpoint (t / T = 1/4, 3/4).

    The tolerance, 3e-5: the damped frequency is lower by zeta^2 / 2 = 4.5e-6 (zeta = 0.003);
    the crossings interpolated linearly between samples 0.1 s apart are off by up to
    (w dt)^2 dt / 24 ~ 1.3e-4 s each (w = 1.75 rad/s), over ~11 crossings ~20 s apart: ~1e-5 in
    the fitted spacing; the gravity gradient stiffens the mode by ~3 n^2 / w^2 ~ 1e-6 (n the
    orbital rate).  A drift of 0.01 moves the second half's frequency against the first's by
    2.4e-3, 80 times the tolerance; it changes the flight a little: the first mode's phase at the
    end by w (r / 4 + 3 r / 4) (T / 2) / 2 = w r T / 4 = 0.175 rad, so its (eta, eta' / w) moves
    by that fraction of its size, to ~5 % (the switch changes its amplitude by up to r / 4, the
    chord is 2 sin(phi / 2))."""
    out = {}
    for r in (0.0, 0.01, 0.2):
        task, xs = _free_decay(dynamics, {"drift": r, "drift_steps": 2})
        t = np.arange(len(xs)) * task.dt
        half = task.max_steps // 2
        w0 = task.nominal_model.modal_frequencies_rad[0]
        f = np.ones(2) if r == 0 else task.drift_factors
        np.testing.assert_allclose(f, [1 + r / 4, 1 + 3 * r / 4], rtol=1e-15)
        for j, (a, b) in enumerate(((0, half), (half, task.max_steps))):
            c = _crossings(t[a : b + 1], xs[a : b + 1, 3])
            assert len(c) >= 10
            w = np.pi / np.polyfit(np.arange(len(c)), c, 1)[0]
            assert w / (w0 * np.sqrt(f[j])) == pytest.approx(1.0, abs=3e-5), (r, j)
        n_p = task.tables.n_p
        out[r] = np.array([xs[-1, 3], xs[-1, 6 + n_p] / (w0 * np.sqrt(f[-1]))])  # mode 1's (eta, eta' / w) at the end
    T = task.max_steps * task.dt
    phase = np.linalg.norm(out[0.01] - out[0.0]) / np.linalg.norm(out[0.0])
    assert phase == pytest.approx(w0 * 0.01 * T / 4, rel=0.05)


@pytest.mark.parametrize("dynamics", ["perturbation", "nonlinear"])
def test_a_finer_chain_converges(dynamics):
    """The final state of the free decay (8 s, r = 0.2) on chains of 10, 20 and 40 segments:
    the change from 20 to 40 is under half that from 10 to 20 (about a quarter: the midpoint
    rule's second order, once a segment is short against the modes' periods, 3.2 s here)."""
    fin = {n: _free_decay(dynamics, {"drift": 0.2, "drift_steps": n}, max_time_s=8.0)[1][-1] for n in (10, 20, 40)}
    coarse, fine = np.linalg.norm(fin[20] - fin[10]), np.linalg.norm(fin[40] - fin[20])
    assert 0 < fine < 0.5 * coarse, (coarse, fine)


def test_the_laboratory_flies_a_drift_on_both_dynamics():
    """In the laboratory (each structure's modes about its own sag, which follows the
    stiffness), both dynamics fly the chain, on the same structures, and agree with each other
    to the linearization."""
    kw = dict(n_modes=3, max_time_s=1.0, challenge={"structure": {"stiffness": 0.1, "n_variants": 1, "drift": 0.2,
                                                                  "drift_steps": 4}})
    envs = {d: LabSlewEnv(dynamics=d, **kw) for d in ("perturbation", "nonlinear")}
    acts = _actions(60, amp=0.05)
    xs = {d: _states(e, acts, 0)[0] for d, e in envs.items()}
    for e in envs.values():
        assert int(e.task.variant[0]) == 7 and len(e.task.sims) == 8  # (seed 0 draws the variant; its last segment)
    scale = envs["perturbation"].task.state_scale
    err = np.abs(xs["perturbation"] - xs["nonlinear"]) / scale
    assert err.max() < 1e-2 * np.abs(xs["nonlinear"] / scale).max(), err.max()


@pytest.mark.parametrize("spec, match", [
    (0.1, r"challenge\['structure'\]=0.1 is not allowed; allowed: a dict with keys \['stiffness', 'mass', 'damping', "
          r"'n_variants', 'variant_seed', 'drift', 'drift_steps', 'drift_sign'\]"),
    ({"spread": 0.1}, r"challenge\['structure'\] key='spread' is not allowed; allowed: \['stiffness'"),
    ({"stiffness": 1.0}, r"challenge\['structure'\]\['stiffness'\]=1.0 is not allowed; allowed: a relative spread in \[0, 1\)"),
    ({"mass": -0.1}, r"challenge\['structure'\]\['mass'\]=-0.1 is not allowed; allowed: a relative spread"),
    ({"damping": float("nan")}, r"challenge\['structure'\]\['damping'\]=nan is not allowed"),
    ({"n_variants": 0}, r"challenge\['structure'\]\['n_variants'\]=0 is not allowed; allowed: an integer in \[1, 64\]"),
    ({"variant_seed": 1.5}, r"challenge\['structure'\]\['variant_seed'\]=1.5 is not allowed"),
    ({"drift": -1.0}, r"challenge\['structure'\]\['drift'\]=-1.0 is not allowed; allowed: a finite number in \(-1, 1\)"),
    ({"drift": True}, r"challenge\['structure'\]\['drift'\]=True is not allowed"),
    ({"drift": 0.1, "drift_steps": 0}, r"challenge\['structure'\]\['drift_steps'\]=0 is not allowed; allowed: an integer "
                                       r"in \[1, 64\]"),
    ({"drift": 0.1, "drift_sign": "up"}, r"challenge\['structure'\]\['drift_sign'\]='up' is not allowed; allowed: "
                                         r"\['fixed', 'random'\]"),
    ({"drift_sign": "random"}, r"challenge\['structure'\]=\{'drift_sign': 'random'\} is not allowed; allowed: "
                               r"drift_sign='random' only with a drift other than 0"),
])
def test_bad_structures_raise_naming_the_value(spec, match):
    with pytest.raises(ValueError, match=match):
        OrbitSlewEnv(challenge={"structure": spec}, n_modes=3)
    with pytest.raises(ValueError, match=match):
        OrbitSlewVectorEnv(num_envs=2, challenge={"structure": spec}, n_modes=3)


def test_randomize_and_the_structure_cannot_both_give_the_structures():
    match = (r"challenge\['structure'\]=\{.*'stiffness': 0.1.*\} is not allowed; allowed: only without randomize's "
             r"structural keys \['stiffness', 'damping', 'mass', 'n_variants', 'variant_seed'\].*but "
             r"randomize=\{'initial': 0.5, 'mass': 0.2\} gives \['mass'\]")
    with pytest.raises(ValueError, match=match):
        OrbitSlewEnv(challenge={"structure": {"stiffness": 0.1}}, randomize={"initial": 0.5, "mass": 0.2}, n_modes=3)
    # the initial state's spread goes with it; the defaults are filled in
    env = OrbitSlewEnv(challenge={"structure": {"stiffness": 0.1}}, randomize={"initial": 0.5}, n_modes=3)
    assert env.task.opts.challenge["structure"] == {"stiffness": 0.1, "mass": 0.0, "damping": 0.0, "n_variants": 4,
                                                     "variant_seed": 0, "drift": 0.0, "drift_steps": 8, "drift_sign": "fixed"}


def test_a_chain_has_at_most_a_segment_per_step():
    starts, mids = drift_segments(5, 8)
    assert starts.tolist() == [0, 1, 2, 3, 4]
    np.testing.assert_allclose(mids, (np.arange(5) + 0.5) / 5)
    starts, mids = drift_segments(10, 3)
    assert starts.tolist() == [0, 3, 6] and mids.tolist() == [0.15, 0.45, 0.8]


@pytest.mark.parametrize("config, dt, horizon", [("orbit", 0.1, 16.0), ("lab", 0.02, 8.0)])
def test_a_windows_maps_are_the_whole_records(config, dt, horizon):
    """A drift's chain builds each structure's perturbation maps over its segment alone: they are
    the whole record's maps of those steps (to the rounding; windows within the slew, across
    its end, where the laboratory's maps turn constant, and to the record's end)."""
    from scole_gym.physics import make_model

    m = make_model(config, n_modes=3)
    man = m.maneuver("roll20")
    full = m.perturbation(man, dt, horizon)
    kp = int(np.ceil(man.duration / dt - 1e-9))
    for k0, k1 in ((0, 7), (7, 40), (kp - 2, kp + 5), (kp, kp + 3), (kp + 1, None)):
        pw = m.perturbation(man, dt, horizon, window=(k0, k1))
        end = full.n_steps if k1 is None else k1
        assert pw.first_step == k0 and len(pw.Phi) == end - k0
        for a, b in ((pw.Phi, full.Phi), (pw.Gamma, full.Gamma), (pw.c, full.c)):
            np.testing.assert_allclose(a, b[k0:end], rtol=0, atol=1e-13 * np.abs(b).max())
        assert pw.step_index(k0) == 0 and pw.step_index(end + 5) == end - k0 - 1
    with pytest.raises(ValueError, match=r"window=\(5, 5\) is not allowed; allowed: None or \(k0, k1\)"):
        m.perturbation(man, dt, horizon, window=(5, 5))


def test_the_vector_env_flies_the_windowed_chain_as_the_whole_records_maps():
    """The copies of a vector env on their structures' chains (the batch indexes each segment's
    maps from its first step): as a chain whose structures hold the whole record's maps."""
    kw = dict(SMALL, challenge={"structure": {"stiffness": 0.2, "n_variants": 3, "drift": 0.3, "drift_steps": 4}})
    a, b = OrbitSlewVectorEnv(num_envs=3, **kw), OrbitSlewVectorEnv(num_envs=3, **kw)
    b.task.ensure_variants()
    b.task._build_sims(b.task.models)  # (the same structures, each with the whole record's maps)
    assert len(b.task.sims) == 16 and all(s.first_step == 0 for s in b.task.sims)
    a.task.ensure_variants()
    assert [s.first_step for s in a.task.sims[:4]] == [0, 5, 10, 15]
    acts = np.random.default_rng(0).uniform(-0.5, 0.5, (45, 3, 5)).astype(np.float32)
    oa, ob = a.reset(seed=4)[0], b.reset(seed=4)[0]
    assert len(set((a.task.variant // 4).tolist())) > 1  # (copies on different structures)
    for act in acts:  # (two episodes and more: across an autoreset)
        np.testing.assert_array_equal(oa, ob)
        np.testing.assert_array_equal(a.task.variant, b.task.variant)
        oa, ob = a.step(act)[0], b.step(act)[0]
    np.testing.assert_array_equal(oa, ob)


def test_a_random_drift_sign_is_drawn_per_episode():
    """``drift_sign="random"``: each reset draws the drift's sign after the structure (one draw);
    the episode flies its structure's chain of that sign, 1 +- r t / T, and the structure drawn
    is the one of the fixed sign's draw."""
    r, n = 0.3, 4
    spec = {"stiffness": 0.1, "n_variants": 2, "drift": r, "drift_steps": n}
    env = OrbitSlewEnv(challenge={"structure": {**spec, "drift_sign": "random"}}, **SMALL)
    fixed = OrbitSlewEnv(challenge={"structure": spec}, **SMALL)
    task = env.task
    signs = []
    for seed in range(8):
        env.reset(seed=seed)
        fixed.reset(seed=seed)
        v, sign = int(task.variant[0]), int(task.drift_signs[0])
        assert v % n == 0 and (v // n) % 2 == (sign < 0)
        assert v // (2 * n) == int(fixed.task.variant[0]) // n and fixed.task.drift_signs[0] == 1
        base = task.models[v]
        for j in range(n):
            m = task.models[v + j]
            f = (1 + sign * r * (j + 0.5) / n) / (1 + sign * r * 0.5 / n)
            for key in ("mast_ei_x", "mast_ei_y", "mast_gj"):
                assert getattr(m.params, key) == pytest.approx(getattr(base.params, key) * f, rel=1e-14)
        signs.append(sign)
    assert set(signs) == {-1, 1} and len(task.sims) == 3 * 2 * n


@pytest.mark.parametrize("dynamics", ["perturbation", "nonlinear"])
def test_a_copy_and_a_pickle_on_a_chain_step_as_the_original(dynamics):
    import copy
    import pickle

    from gymnasium.utils.env_checker import check_env

    kw = dict(SMALL, dynamics=dynamics, challenge={"structure": {"mass": 0.1, "n_variants": 2, "drift": 0.2, "drift_steps": 4,
                                                                 "drift_sign": "random"}})
    env = OrbitSlewEnv(**kw)
    acts = _actions(20)
    env.reset(seed=2)
    for a in acts[:7]:  # (past the first switch, at step 5)
        env.step(a)
    assert int(env.task.variant[0]) % 4 == 1
    twins = [copy.deepcopy(env), pickle.loads(pickle.dumps(env))]
    for a in acts[7:]:
        want = env.step(a)[0]
        for t in twins:
            np.testing.assert_array_equal(t.step(a)[0], want)
    check_env(OrbitSlewEnv(**kw), skip_render_check=True)

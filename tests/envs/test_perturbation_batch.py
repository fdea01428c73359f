"""The batched perturbation step (scole_gym.envs.perturbation_batch.PerturbationBatch) against
its definition and against the single envs.

The batch steps its copies in cohorts of equal maps: a main cohort (a batch in lockstep; else
one of half the batch or more) by one GEMM of the whole batch, the others (a library, copies
that reset at steps of their own) by one stacked product per bin of cohorts of one padded size.
Batches of 3 * GROUP_ROWS copies on two maneuvers and two structures, with actions large enough
that copies diverge and reset at different steps and records short enough that they truncate
together, go through every path.

The definition is the perturbation model itself, x[k+1] = Phi[k] x + Gamma[k] du + c[k] of each
copy's structure and maneuver (``sim.pms``), evaluated copy by copy; the batch's products round
differently (one GEMM or a batched product against a matrix-vector product), so states agree to
1e-12 of their size in scale units.  The single envs step through their own fused maps (FastStepper), or, with
structural variants, through a batch of one.
"""

import numpy as np
import pytest

from scole_gym.envs import LabSlewEnv, LabSlewVectorEnv, OrbitSlewEnv, OrbitSlewVectorEnv
from scole_gym.envs.perturbation_batch import GROUP_ROWS

ENVS = {"orbit": (OrbitSlewEnv, OrbitSlewVectorEnv), "lab": (LabSlewEnv, LabSlewVectorEnv)}
MANEUVERS = [((1, 0, 0), 20), ((0, 1, 0), 10)]
ROLL20, PITCH10 = MANEUVERS
N = 3 * GROUP_ROWS


def _kwargs(config, variants):
    kw = dict(n_modes=3, control_dt=0.5 if config == "orbit" else 0.05, max_time_s=20.0 if config == "orbit" else 3.0,
              maneuver=MANEUVERS, randomize={"initial": 2.0})
    if variants:
        kw["randomize"] = {"initial": 2.0, "stiffness": 0.05, "mass": 0.05, "n_variants": 1}
    return kw


def _actions(rng, steps, n, n_act):
    """Small random feedback; every third copy pushed all along by a push of its own size, so
    that it diverges again and again, each time after its own number of steps (the others run
    to the time limit together)."""
    acts = rng.uniform(-0.05, 0.05, (steps, n, n_act)).astype(np.float32)
    for i in range(0, n, 3):
        acts[:, i] += rng.uniform(0.3, 1.0)
    return np.clip(acts, -1.0, 1.0)


def _definition(task, x, k, du):
    """x[k+1] of every copy by the perturbation model's own matrices (its structure's, its
    maneuver's), copy by copy."""
    out = np.empty_like(x)
    for i in range(len(x)):
        pm = task.sims[int(task.variant[i])].pms[int(task.m_idx[i])]
        kk = min(int(k[i]), pm.n_steps - 1)
        out[i] = pm.Phi[kk] @ x[i] + pm.Gamma[kk] @ du[i] + pm.c[kk]
    return out


@pytest.mark.parametrize("config, variants", [("orbit", False), ("orbit", True), ("lab", True)])
def test_batch_follows_the_perturbation_model_through_every_path(config, variants):
    _, vec_cls = ENVS[config]
    venv = vec_cls(num_envs=N, **_kwargs(config, variants))
    venv.reset(seed=100)
    task = venv.task
    if variants:
        assert len(task.sims) == 2 and len(set(task.variant.tolist())) == 2
    assert len(set(task.m_idx.tolist())) == 2
    steps = 3 * task.max_steps
    acts = _actions(np.random.default_rng(5), steps, N, venv.single_action_space.shape[0])
    scale = task.state_scale
    paths, sizes = set(), set()
    for t in range(steps):
        x, k = task.sim.x.copy(), task.sim.k.copy()
        resetting = venv._prev_done.copy()
        venv.step(acts[t])
        batch = task.p_batch
        lay = batch.layout()
        paths.add(("main" if lay["main"] else "") + (" + bins" if lay["bins"] else ""))
        sizes.update(lay["bins"])
        stepped = ~resetting  # (the others were reset instead)
        if not stepped.any():
            continue
        want = _definition(task, x, k, task.last_du)
        got = task.sim.x
        size = np.maximum(1.0, np.abs(want[stepped] / scale).max(axis=1, keepdims=True))  # (diverging copies grow)
        err = np.abs(got[stepped] - want[stepped]) / scale / size
        assert err.max() <= 1e-12, f"step {t}: {err.max():.3g} of the state's size (in scale units) from the model"
        assert np.array_equal(task.sim.k[stepped], k[stepped] + 1)
    # both kinds of step ran (two maneuvers: never one cohort): the main cohort's GEMM with bins,
    # and bins alone (with two structures too, four blocks: no cohort holds half the batch);
    # bins of single copies (reset at steps of their own) and of larger cohorts
    assert ({" + bins"} if variants else {"main + bins", " + bins"}) <= paths, paths
    assert 1 in sizes and max(sizes) >= 8, sizes


@pytest.mark.parametrize("config, variants, maneuver", [("orbit", False, None), ("lab", True, None),
                                                         ("orbit", False, ROLL20), ("lab", False, PITCH10)])
def test_batch_equals_the_single_envs_with_resets_at_different_steps(config, variants, maneuver):
    """With two maneuvers (no lockstep) and with one (a main cohort, the lockstep shortcuts of the
    measurement and observation, and in the laboratory its one-product static offset)."""
    single_cls, vec_cls = ENVS[config]
    kw = _kwargs(config, variants)
    if maneuver is not None:
        kw["maneuver"] = maneuver
    n = N
    venv = vec_cls(num_envs=n, **kw)
    singles = [single_cls(**kw) for _ in range(n)]
    vo, _ = venv.reset(seed=200)
    so = np.stack([e.reset(seed=200 + i)[0] for i, e in enumerate(singles)])
    np.testing.assert_allclose(vo, so, rtol=1e-6, atol=1e-7)
    steps = 2 * venv.max_episode_steps
    acts = _actions(np.random.default_rng(6), steps, n, venv.single_action_space.shape[0])
    done = [False] * n
    ends = np.zeros(steps, dtype=int)
    for t in range(steps):
        vo, vr, vte, vtr, vinfo = venv.step(acts[t])
        for i, e in enumerate(singles):
            if done[i]:  # NEXT_STEP autoreset: this step resets copy i, its action is ignored
                o, info = e.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, info = e.step(acts[t, i])
            done[i] = te or tr
            np.testing.assert_allclose(vo[i], o, rtol=1e-6, atol=1e-7, err_msg=f"copy {i}, step {t}")
            assert vr[i] == pytest.approx(r, rel=1e-9, abs=1e-12), (i, t)
            assert (bool(vte[i]), bool(vtr[i])) == (te, tr), (i, t)
            assert vinfo["pointing_error_deg"][i] == pytest.approx(info["pointing_error_deg"], rel=1e-9, abs=1e-12)
            assert vinfo["elastic_energy_j"][i] == pytest.approx(info["elastic_energy_j"], rel=1e-9, abs=1e-15)
            np.testing.assert_allclose(vinfo["command"][i], info["command"], rtol=1e-12, atol=1e-9)
            np.testing.assert_array_equal(vinfo["maneuver"]["axis"][i], info["maneuver"]["axis"])
            assert vinfo["maneuver"]["index"][i] == info["maneuver"]["index"]
        ends[t] = int(np.sum(vte | vtr))
    # copies ended at many different steps (diverged ones), and together (the truncations)
    assert np.count_nonzero(ends) >= 8 and ends.max() >= GROUP_ROWS


def test_a_reset_of_a_few_copies_changes_their_rows_only():
    venv = OrbitSlewVectorEnv(num_envs=N, **_kwargs("orbit", False))
    venv.reset(seed=300)
    task = venv.task
    zero = np.zeros((N, 5), np.float32)
    venv.step(zero)
    batch = task.p_batch
    lay = batch.layout()  # lockstep on two maneuvers: a main cohort and one binned
    assert lay["main"] and lay["cohorts"] == 2 and sum(lay["bins"].values()) == 1, lay
    task.reset(np.array([3, 7]), venv._rngs)
    lay2 = batch.layout()  # no new partition: the two make a cohort of their own (their maneuvers' own if they differ)
    assert not batch.regroup_pending() and lay2["cohorts"] in (3, 4), lay2
    x, k = task.sim.x.copy(), task.sim.k.copy()
    task.step(zero)
    assert batch.layout() == lay2
    want = _definition(task, x, k, task.last_du)
    assert (np.abs(task.sim.x - want) / task.state_scale).max() <= 1e-12
    assert task.sim.k[3] == task.sim.k[7] == 1 and task.sim.k[0] == 2
    # a reset of a copy of a new cohort empties its slot there and makes a cohort again
    task.reset(np.array([3]), venv._rngs)
    x, k = task.sim.x.copy(), task.sim.k.copy()
    task.step(zero)
    want = _definition(task, x, k, task.last_du)
    assert (np.abs(task.sim.x - want) / task.state_scale).max() <= 1e-12
    # many copies reset at once: the cohorts found again at the next step
    task.reset(np.arange(GROUP_ROWS), venv._rngs)
    assert batch.regroup_pending()
    task.step(zero)
    assert not batch.regroup_pending() and batch.layout()["cohorts"] <= 4  # (two maneuvers, two phases)


def test_cohorts_are_found_again_once_resets_leave_much_work_empty():
    """Copies that reset one by one, each at a step of its own, leave empty slots in their
    cohorts (and the main cohort's GEMM steps copies it no longer holds); at a quarter of the
    batch the cohorts are found again, and the state follows the model throughout."""
    venv = OrbitSlewVectorEnv(num_envs=N, **{**_kwargs("orbit", False), "maneuver": ((1, 0, 0), 20)})
    venv.reset(seed=310)
    task = venv.task
    zero = np.zeros((N, 5), np.float32)
    venv.step(zero)
    batch = task.p_batch
    assert batch.layout() == {"main": True, "cohorts": 1, "bins": {}}  # lockstep: one GEMM
    regrouped = 0
    for i in list(range(N)) * 2:
        task.reset(np.array([i]), venv._rngs)
        regrouped += batch.regroup_pending()
        x, k = task.sim.x.copy(), task.sim.k.copy()
        task.step(zero)
        want = _definition(task, x, k, task.last_du)
        assert (np.abs(task.sim.x - want) / task.state_scale).max() <= 1e-12, i
    assert regrouped >= 2  # (the main cohort down to a quarter, and empty slots a quarter of the batch)
    # right after the cohorts are found again: one cohort per map in use (one maneuver, one
    # structure, maps that change at every step: one per step index, the record's last for the
    # copies stepped past it), none left empty
    batch.regroup()
    task.step(zero)
    last = task.sim.pms[0].n_steps - 1
    assert batch.layout()["cohorts"] == len(np.unique(np.minimum(task.sim.k - 1, last)))


def test_step_counters_set_from_outside_are_taken_up():
    venv = OrbitSlewVectorEnv(num_envs=N, **_kwargs("orbit", False))
    venv.reset(seed=400)
    task = venv.task
    zero = np.zeros((N, 5), np.float32)
    for _ in range(3):
        venv.step(zero)
    task.sim.k[:GROUP_ROWS] = 10  # (as tests and tools set a state and a time)
    x, k = task.sim.x.copy(), task.sim.k.copy()
    task.step(zero)
    want = _definition(task, x, k, task.last_du)
    assert (np.abs(task.sim.x - want) / task.state_scale).max() <= 1e-12
    assert np.array_equal(task.sim.k, k + 1)


def test_a_stiffness_drift_moves_copies_mid_episode_onto_their_next_structure():
    """The challenge "structure"'s drift: at each segment's first step the copies move onto the
    next structure of their chain (a cohort made for them at their step counter, not at its
    start); every step follows the model of the structure each copy flew, with copies resetting
    at steps of their own and both drift signs.  (In orbit, whose maps change at every step, a
    cohort at the wrong step fails it; the laboratory's hold would hide one.)"""
    _, vec_cls = ENVS["orbit"]
    kw = _kwargs("orbit", False)
    kw["challenge"] = {"structure": {"stiffness": 0.05, "mass": 0.05, "n_variants": 1, "drift": 0.05,
                                     "drift_steps": 3, "drift_sign": "random"}}
    n = 16
    venv = vec_cls(num_envs=n, **kw)
    venv.reset(seed=600)
    task = venv.task
    rng = np.random.default_rng(8)
    moved = 0
    for t in range(2 * task.max_steps):
        x, k = task.sim.x.copy(), task.sim.k.copy()
        variant, m_idx = task.variant.copy(), task.m_idx.copy()
        resetting = venv._prev_done.copy()
        a = rng.uniform(-1.0, 1.0, (n, venv.single_action_space.shape[0])).astype(np.float32)
        venv.step(a)
        moved += int(np.count_nonzero((task.variant != variant) & ~resetting & (task.sim.k > 0)))
        want = np.empty_like(x)
        for i in range(n):
            sim = task.sims[int(variant[i])]
            pm = sim.pms[int(m_idx[i])]
            kk = min(int(k[i]) - sim.first_step, pm.n_steps - 1)
            want[i] = pm.Phi[kk] @ x[i] + pm.Gamma[kk] @ task.last_du[i] + pm.c[kk]
        stepped = ~resetting
        if not stepped.any():  # (every copy reset at this step)
            continue
        size = np.maximum(1.0, np.abs(want[stepped] / task.state_scale).max(axis=1, keepdims=True))
        err = np.abs(task.sim.x[stepped] - want[stepped]) / task.state_scale / size
        assert err.max() <= 1e-12, f"step {t}: {err.max():.3g}"
    assert moved >= n  # (copies moved mid-episode, at every segment's start)


def test_the_maps_are_held_once():
    venv = OrbitSlewVectorEnv(num_envs=4, **_kwargs("orbit", True))
    venv.reset(seed=1)
    venv.step(np.zeros((4, 5), np.float32))
    task = venv.task
    batch = task.p_batch
    for sim in task.sims:
        assert sim._Ms is None  # the simulators let go of theirs
        assert sim._aug is batch.aug and sim.k is batch.k
    n_maps = sum(pm.n_steps for sim in task.sims for pm in sim.pms)
    assert len(batch.MT) <= n_maps
    # a simulator asked for its maps makes them again from its models
    M = task.sims[1].maps()[1]
    pm = task.sims[1].pms[1]
    np.testing.assert_array_equal(M[:, :, 6:], pm.Phi)


def test_a_copy_and_a_pickle_step_as_the_batch_does():
    """deepcopy and pickle of a vector env mid-run (cohorts, two copies reset alone): the copies hold their
    own maps, state and counters, and step as the original does, bit for bit."""
    import copy
    import pickle

    venv = OrbitSlewVectorEnv(num_envs=N, **_kwargs("orbit", False))
    venv.reset(seed=500)
    acts = _actions(np.random.default_rng(7), 60, N, venv.single_action_space.shape[0])
    for a in acts[:25]:
        venv.step(a)
    venv.task.reset(np.array([1, 2]), venv._rngs)  # (two in a cohort of their own)
    twins = [copy.deepcopy(venv), pickle.loads(pickle.dumps(venv))]
    for twin in twins:
        assert twin.task.p_batch.aug is twin.task.sim._aug and twin.task.p_batch.aug is not venv.task.p_batch.aug
    for a in acts[25:]:
        want = venv.step(a)
        for twin in twins:
            got = twin.step(a)
            for w, g in zip(want[:4], got[:4]):
                np.testing.assert_array_equal(g, w)


def test_an_empty_reset_changes_nothing_and_any_real_action_dtype_steps_alike():
    venv = OrbitSlewVectorEnv(num_envs=6, **_kwargs("orbit", False))
    venv.reset(seed=700)
    task = venv.task
    venv.step(np.zeros((6, 5), np.float32))
    x, k = task.sim.x.copy(), task.sim.k.copy()
    task.reset(np.array([], dtype=np.int64), venv._rngs)
    np.testing.assert_array_equal(task.sim.x, x)
    np.testing.assert_array_equal(task.sim.k, k)
    # the same action as float64, float32, longdouble and integers: the same float64 command
    a = np.random.default_rng(9).uniform(-1.5, 1.5, (6, 5)).round(0)
    got = []
    for dtype in (np.float64, np.float32, np.longdouble, np.int64):
        twin = OrbitSlewVectorEnv(num_envs=6, **_kwargs("orbit", False))
        twin.reset(seed=700)
        _, r, _, _, info = twin.step(a.astype(dtype))
        assert info["command"].dtype == np.float64 and info["feedback"].dtype == np.float64, dtype
        got.append((r, info["command"]))
    for r, cmd in got[1:]:
        np.testing.assert_array_equal(r, got[0][0])
        np.testing.assert_array_equal(cmd, got[0][1])

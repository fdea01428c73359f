"""The batched nonlinear env (one vectorized Lawson-RK4 call for every copy) against single envs.

Each copy of a vector env on ``dynamics="nonlinear"`` must fly what the single env with its seed
flies (the single env steps through the integrator's fitted single-state path): the whole state
to 1e-8 relative, over whole episodes, with copies on a maneuver library and on randomized
structures, random actions, and copies reset mid-episode, so that they leave lockstep and cross
their commands' breakpoints (the bang-bang switch, the end of the slew) at different steps.
"""

import numpy as np
import pytest

from scole_gym.envs import LabSlewEnv, LabSlewVectorEnv, OrbitSlewEnv, OrbitSlewVectorEnv

ENVS = {"orbit": (OrbitSlewEnv, OrbitSlewVectorEnv), "lab": (LabSlewEnv, LabSlewVectorEnv)}
LIBRARY = [((1, 0, 0), 20), ((0, 1, 0), 10)]


def _state(task, i):
    """Copy i's nonlinear state, on the structure it runs."""
    return task.sims[int(task.variant[i])].x[i]


def _fly_together(config, kw, n, steps, mid_resets, tol=1e-8):
    """Step a vector env and n single envs with the same seeds and actions; ``mid_resets``
    {step: copy} resets a copy (task and single env alike) before that step.  Returns the
    batch's step counts (n_steps, n_envs), the (maneuver, variant) pairs flown, the steps at
    which a part of the batch (not all of it) had a breakpoint inside its interval, and the env."""
    single_cls, vec_cls = ENVS[config]
    venv = vec_cls(num_envs=n, dynamics="nonlinear", **kw)
    singles = [single_cls(dynamics="nonlinear", **kw) for _ in range(n)]
    rng = np.random.default_rng(5)
    vo, _ = venv.reset(seed=40)
    so = [e.reset(seed=40 + i)[0] for i, e in enumerate(singles)]
    np.testing.assert_allclose(vo, np.stack(so), rtol=1e-6, atol=1e-7)
    task = venv.task
    done = [False] * n
    ks, seen, partial = [], set(), 0
    bps = [np.asarray(p.maneuver.breakpoints) for p in task.problems]
    for step in range(steps):
        if step in mid_resets:
            i = mid_resets[step]
            assert not done[i]
            task.reset(np.array([i]), venv._rngs)  # the same draws as the single env's reset
            singles[i].reset()
        t0 = task.sim.k * task.dt
        cut = [bool(np.any((bps[m] > t + 1e-12) & (bps[m] < t + task.dt - 1e-12))) for m, t in zip(task.m_idx, t0)]
        partial += 0 < sum(cut) < n
        act = rng.uniform(-1.0, 1.0, (n, venv.single_action_space.shape[0])).astype(np.float32)
        vo, vr, vte, vtr, _ = venv.step(act)
        for i, e in enumerate(singles):
            if done[i]:  # NEXT_STEP autoreset: this step resets copy i
                o, _ = e.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, _ = e.step(act[i])
            done[i] = te or tr
            assert (task.m_idx[i], task.variant[i]) == (e.task.m_idx[0], e.task.variant[0])
            xs, xv = _state(e.task, 0), _state(task, i)
            err = np.abs(xv - xs).max() / np.abs(xs).max()
            assert err <= tol, f"copy {i} at step {step}: {err:.2e} relative"
            np.testing.assert_allclose(vo[i], o, rtol=1e-6, atol=1e-7)
            assert vr[i] == pytest.approx(r, rel=1e-8, abs=1e-12)
            assert (vte[i], vtr[i]) == (te, tr)
            seen.add((int(task.m_idx[i]), int(task.variant[i])))
        ks.append(task.sim.k.copy())
    return np.array(ks), seen, partial, venv


@pytest.mark.parametrize(
    "config, max_time_s, steps, mid_resets",
    [("orbit", 25.0, 700, {150: 1, 300: 2}), ("lab", 4.0, 300, {60: 1, 110: 2})],
)
def test_each_copy_flies_its_single_env_on_a_library_and_randomized_structures(config, max_time_s, steps, mid_resets):
    """Orbit: the slews last 13 and 22 s (breakpoints at their halves and ends) in 25 s episodes;
    the laboratory's 3.0 s in 4 s.  Copies 1 and 2 restart mid-episode, the others at the time
    limit: they cross their breakpoints at different steps, on different maneuvers and structures."""
    kw = dict(n_modes=4, max_time_s=max_time_s, maneuver=LIBRARY,
              randomize={"initial": 2.0, "stiffness": 0.05, "n_variants": 2})
    ks, seen, partial, venv = _fly_together(config, kw, 4, steps, mid_resets)
    assert len(venv.task.sims) == 3  # the nominal structure and two variants
    assert {m for m, _ in seen} == {0, 1} and len({v for _, v in seen}) >= 2
    assert (ks != ks[:, :1]).any(axis=1).sum() > steps // 3  # out of lockstep for much of the run
    assert partial >= 4  # steps where the stepper cut the intervals of a part of the batch only


def test_a_held_command_without_the_reference_and_larger_batches():
    """``reference="none"`` (no feedforward: the command is held over the interval, no
    breakpoints); and more copies than one vectorized call takes (the stepper's chunks)."""
    from scole_gym.physics.nonlinear import BatchedLawsonRK4

    kw = dict(n_modes=3, max_time_s=2.0, reference="none", randomize={"initial": 2.0})
    old = BatchedLawsonRK4.chunk
    BatchedLawsonRK4.chunk = 2  # 5 copies in chunks of 2, 2 and 1
    try:
        _fly_together("orbit", kw, 5, 60, {15: 3})
    finally:
        BatchedLawsonRK4.chunk = old


def test_the_batch_steps_each_copy_on_its_own_structure_only():
    """A structure's simulator holds every copy; only the copies that run on it are stepped."""
    venv = OrbitSlewVectorEnv(num_envs=6, dynamics="nonlinear", n_modes=3, max_time_s=2.0,
                              randomize={"stiffness": 0.05, "n_variants": 2})
    venv.reset(seed=1)
    task = venv.task
    before = [s.x.copy() for s in task.sims]
    venv.step(np.full((6, venv.single_action_space.shape[0]), 0.5, np.float32))
    for j, sim in enumerate(task.sims):
        sel = task.variant == j
        assert (np.abs(sim.x[sel] - before[j][sel]).max(axis=1) > 0).all() if sel.any() else True
        np.testing.assert_array_equal(sim.x[~sel], before[j][~sel])
        np.testing.assert_array_equal(sim.k, 1)


def test_sensor_accelerations_of_a_batch_equal_the_per_copy_ones():
    """The accelerometers' d w/dt, one vectorized evaluation for a batch, against the single
    env's per-copy path."""
    for vec_cls in (OrbitSlewVectorEnv, LabSlewVectorEnv):
        venv = vec_cls(num_envs=4, dynamics="nonlinear", n_modes=3, maneuver=LIBRARY, observation="sensors",
                       randomize={"initial": 2.0})
        venv.reset(seed=3)
        rng = np.random.default_rng(0)
        for _ in range(23):
            venv.step(rng.uniform(-1, 1, (4, venv.single_action_space.shape[0])).astype(np.float32))
        sim, du = venv.task.sim, venv.task.last_du
        batch = sim.accelerations(du)
        k, m, x = sim.k, sim.m_idx.copy(), sim.x
        try:
            one = []
            for i in range(4):  # the same simulator as a batch of one
                sim.k, sim.m_idx, sim.x = k[i : i + 1], m[i : i + 1], x[i : i + 1]
                one.append(sim.accelerations(du[i : i + 1])[0])
        finally:
            sim.k, sim.m_idx, sim.x = k, venv.task.m_idx, x
        np.testing.assert_allclose(batch, np.array(one), rtol=1e-12, atol=1e-13 * np.abs(one).max())
        rows = np.array([3, 0])  # of some copies alone: theirs
        np.testing.assert_allclose(sim.accelerations(du, rows), batch[rows], rtol=1e-12, atol=1e-13 * np.abs(one).max())


def test_bang_bang_rates_are_each_maneuvers_own():
    """The rates and accelerations of a batch whose copies fly maneuvers of their own, in one
    pass, equal each Maneuver's omega and omega_dot: on the breakpoints, before, inside and
    after the slews, and for a hold."""
    from scole_gym.physics.maneuver import Maneuver, bang_bang_rates

    rng = np.random.default_rng(0)
    mans = [Maneuver(axis=v / np.linalg.norm(v), angle=float(rng.uniform(0.1, 0.5)), alpha=float(rng.uniform(1e-3, 1e-2)))
            for v in rng.standard_normal((6, 3))]
    mans.append(Maneuver(axis=np.array([1.0, 0.0, 0.0]), angle=0.0, alpha=1.0))
    m = rng.integers(0, len(mans), 400)
    t = rng.choice(np.arange(-2, 600) * 0.05, 400)
    m[:21] = np.repeat(np.arange(7), 3)
    t[:21] = [tt for man in mans for tt in (man.duration / 2, man.duration, 0.0)]
    w, wd = bang_bang_rates(mans, m, t)
    np.testing.assert_array_equal(w, np.stack([mans[j].omega(ti) for j, ti in zip(m, t)]))
    np.testing.assert_array_equal(wd, np.stack([mans[j].omega_dot(ti) for j, ti in zip(m, t)]))
    assert np.abs(wd).max() > 0 and np.abs(w).max() > 0
    one = bang_bang_rates(mans, np.full(5, 2), t[:5])  # one maneuver: its own functions
    np.testing.assert_array_equal(one[0], mans[2].omega(t[:5]))


def test_the_bang_bang_rate_and_acceleration_are_the_angles_derivatives():
    """The formulas bang_bang_rates and Maneuver share: theta' and theta'' are the central
    differences of theta and theta' (away from the breakpoints, to the differences' truncation and
    rounding), theta reaches the angle at the duration, and the slew is at rest outside [0, T]."""
    from scole_gym.physics.maneuver import Maneuver

    man = Maneuver(axis=np.array([0.0, 0.6, 0.8]), angle=0.35, alpha=4e-3)
    T, h = man.duration, 1e-4
    t = np.linspace(-1.0, T + 1.0, 997)
    t = t[np.min(np.abs(t[:, None] - man.breakpoints[None, :]), axis=1) > 10 * h]
    np.testing.assert_allclose(man.theta_dot(t), (man.theta(t + h) - man.theta(t - h)) / (2 * h), rtol=0, atol=1e-9)
    np.testing.assert_allclose(man.theta_ddot(t), (man.theta_dot(t + h) - man.theta_dot(t - h)) / (2 * h), rtol=0, atol=1e-9)
    assert man.theta(T) == pytest.approx(man.angle, rel=1e-15)
    outside = (t < 0) | (t > T)
    assert outside.any() and not np.any(man.theta_dot(t[outside])) and not np.any(man.theta_ddot(t[outside]))

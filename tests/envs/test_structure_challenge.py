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

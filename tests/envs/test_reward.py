"""The reward, settle and divergence tests of scole_gym.envs.reward: analytic values, and the same
numbers for Python floats (the single-env fast path) as for arrays (the batched path), but for the
last bit of a logarithm."""

import math

import numpy as np
import pytest

from scole_gym.envs.reward import TERMS, TOLERANCE_DEG, SlewReward

WEIGHTS = {"time": 1.0, "pointing": 2.0, "energy": 0.5, "effort": 0.1, "settle_bonus": 3.0, "diverge_penalty": 10.0}


def _reward(dwell=1):
    return SlewReward.from_weights(WEIGHTS, dt=0.1, t_ref=10.0, energy_ref_j=2.0, energy_in_spec_j=2.0,
                                   rate_tol=1e-3, dwell_steps=dwell, diverge_deg=50.0)


def test_terms_at_their_reference_values():
    rew = _reward()
    # log-scaled costs are 1 (times the weight) at 1000 x their reference; dt / t_ref = 0.01
    terms = rew.terms(1000.0 * TOLERANCE_DEG, 2000.0, 5.0, True, True, True)
    assert dict(zip(TERMS, terms)) == pytest.approx(
        {"time": -0.01, "pointing": -0.02, "energy": -0.005, "effort": -0.001, "settle_bonus": 3.0, "diverge_penalty": -10.0},
        rel=1e-12,
    )
    # settled before this step, not settling nor diverging now, at zero error: nothing at all
    assert rew.terms(0.0, 0.0, 0.0, False, False, False) == pytest.approx((0.0,) * 6, abs=0.0)


def test_settle_counts_consecutive_steps_in_spec():
    rew = _reward(dwell=3)
    count, settled, newly_at = 0, False, []
    for k, ok in enumerate([True, True, False, True, True, True, True]):
        pe = 0.5 * TOLERANCE_DEG if ok else 1.5 * TOLERANCE_DEG
        count, newly = rew.settle(count, not settled, pe, 1.0, 0.0)
        settled |= newly
        if newly:
            newly_at.append(k)
    assert newly_at == [5]  # the third of three consecutive steps in spec, once
    assert count == 4


def test_in_spec_and_diverged_thresholds():
    rew = _reward()

    def in_spec(pe, energy, rate2):
        return rew.settle(0, True, pe, energy, rate2)[0] == 1

    assert in_spec(TOLERANCE_DEG, 2.0, 1e-6)
    assert not in_spec(1.001 * TOLERANCE_DEG, 0.0, 0.0)
    assert not in_spec(0.0, 2.001, 0.0)
    assert not in_spec(0.0, 0.0, 1.001e-6)
    assert rew.diverged(50.1) and not rew.diverged(50.0)


def test_floats_give_what_arrays_give():
    rew = _reward(dwell=2)
    rng = np.random.default_rng(0)
    n = 64
    pe = TOLERANCE_DEG * 10.0 ** rng.uniform(-2, 4, n)
    energy = 2.0 * 10.0 ** rng.uniform(-3, 3, n)
    rate2 = 1e-6 * 10.0 ** rng.uniform(-2, 2, n)
    effort = rng.uniform(0, 5, n)
    count = rng.integers(0, 3, n)
    unsettled = rng.uniform(size=n) < 0.5
    ok = (pe <= TOLERANCE_DEG) & (energy <= 2.0) & (rate2 <= 1e-6)  # the thresholds of _reward
    cnt, newly = rew.settle(count, unsettled, pe, energy, rate2)
    np.testing.assert_array_equal(cnt, (count + 1) * ok)
    div = rew.diverged(pe)
    arr = rew.terms(pe, energy, effort, unsettled, newly, div, np.log1p)
    for i in range(n):
        c_i, newly_i = rew.settle(int(count[i]), bool(unsettled[i]), float(pe[i]), float(energy[i]), float(rate2[i]))
        assert (c_i, newly_i) == (cnt[i], newly[i])
        one = rew.terms(float(pe[i]), float(energy[i]), float(effort[i]), bool(unsettled[i]), newly_i,
                        rew.diverged(float(pe[i])), math.log1p)
        want = tuple(float(t[i]) for t in arr)
        # numpy's and math's log1p may differ in the last bit; the other terms are exact
        assert one == pytest.approx(want, rel=1e-14, abs=0.0)
        assert [one[j] for j in (0, 3, 4, 5)] == [want[j] for j in (0, 3, 4, 5)]

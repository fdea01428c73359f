"""The reward, settle and divergence tests of scole_gym.envs.reward (SlewReward.assess):
analytic values, and the same numbers for Python floats (the single-env fast path) as for arrays
(the batched path), but for the last bit of a logarithm; and the episode's end after a step
(step_end), the one definition of the single env's and the vector env's flags."""

import math

import numpy as np
import pytest

from scole_gym.envs.reward import TERMS, TOLERANCE_DEG, SlewReward, step_end

WEIGHTS = {"time": 1.0, "pointing": 2.0, "energy": 0.5, "effort": 0.1, "settle_bonus": 3.0, "diverge_penalty": 10.0}


def _reward(dwell=1):
    return SlewReward.from_weights(WEIGHTS, dt=0.1, t_ref=10.0, energy_ref_j=2.0, energy_in_spec_j=2.0,
                                   rate_tol=1e-3, dwell_steps=dwell, diverge_deg=50.0)


def test_terms_at_their_reference_values():
    rew = _reward()
    # log-scaled costs are 1 (times the weight) at 1000 x their reference; dt / t_ref = 0.01
    count, newly, diverged, reward, terms = rew.assess(0, True, 1000.0 * TOLERANCE_DEG, 2000.0, 0.0, 5.0)
    want = {"time": -0.01, "pointing": -0.02, "energy": -0.005, "effort": -0.001, "settle_bonus": 0.0,
            "diverge_penalty": 0.0}
    assert dict(zip(TERMS, terms)) == pytest.approx(want, rel=1e-12)
    assert (count, newly, diverged) == (0, False, False)
    assert reward == pytest.approx(-0.036, rel=1e-12)
    # in specification from unsettled: the bonus; above diverge_deg: the penalty
    assert rew.assess(0, True, 0.0, 0.0, 0.0, 0.0)[4] == pytest.approx((-0.01, 0.0, 0.0, 0.0, 3.0, 0.0), abs=1e-15)
    _, newly, diverged, reward, terms = rew.assess(0, True, 60.0, 0.0, 0.0, 0.0)
    assert (newly, diverged) == (False, True) and terms[5] == -10.0
    assert reward == pytest.approx(sum(terms), rel=1e-15)
    # settled before this step, not settling nor diverging now, at zero error: nothing at all
    assert rew.assess(5, False, 0.0, 0.0, 0.0, 0.0)[3:] == (0.0, (0.0,) * 6)


def test_settle_counts_consecutive_steps_in_spec():
    rew = _reward(dwell=3)
    count, settled, newly_at = 0, False, []
    for k, ok in enumerate([True, True, False, True, True, True, True]):
        pe = 0.5 * TOLERANCE_DEG if ok else 1.5 * TOLERANCE_DEG
        count, newly, *_ = rew.assess(count, not settled, pe, 1.0, 0.0, 0.0)
        settled |= newly
        if newly:
            newly_at.append(k)
    assert newly_at == [5]  # the third of three consecutive steps in spec, once
    assert count == 4


def test_in_spec_and_diverged_thresholds():
    rew = _reward()

    def in_spec(pe, energy, rate2, **kw):
        return rew.assess(0, True, pe, energy, rate2, 0.0, **kw)[0] == 1

    assert in_spec(TOLERANCE_DEG, 2.0, 1e-6)
    assert not in_spec(1.001 * TOLERANCE_DEG, 0.0, 0.0)
    assert not in_spec(0.0, 2.001, 0.0)
    assert not in_spec(0.0, 0.0, 1.001e-6)
    # an episode's band (set_band): the tolerance, and the energy and squared-rate thresholds x scale2
    assert in_spec(0.1, 2.0 * 25.0, 0.99 * 25e-6, tolerance_deg=0.1, spec_scale2=25.0)
    assert not in_spec(0.1, 0.0, 1.01 * 25e-6, tolerance_deg=0.1, spec_scale2=25.0)
    assert not in_spec(0.1, 2.001 * 25.0, 0.0, tolerance_deg=0.1, spec_scale2=25.0)
    assert rew.assess(0, True, 50.1, 0.0, 0.0, 0.0)[2] and not rew.assess(0, True, 50.0, 0.0, 0.0, 0.0)[2]


def test_nonfinite_diverges_and_settle_false_does_not_settle():
    rew = _reward()
    _, newly, diverged, _, terms = rew.assess(0, True, 0.0, 0.0, 0.0, 0.0, nonfinite=True)
    assert diverged and terms[5] == -10.0
    count, newly, diverged, _, terms = rew.assess(0, True, 0.0, 0.0, 0.0, 0.0, settle=False)
    assert count == 1 and not newly and not diverged and terms[4] == 0.0


def test_floats_give_what_arrays_give():
    rew = _reward(dwell=2)
    rng = np.random.default_rng(0)
    n = 256
    pe = TOLERANCE_DEG * 10.0 ** rng.uniform(-2, 4, n)
    energy = 2.0 * 10.0 ** rng.uniform(-3, 3, n)
    rate2 = 1e-6 * 10.0 ** rng.uniform(-2, 2, n)
    effort = rng.uniform(0, 5, n)
    count = rng.integers(0, 3, n)
    unsettled = rng.uniform(size=n) < 0.5
    ok = (pe <= TOLERANCE_DEG) & (energy <= 2.0) & (rate2 <= 1e-6)  # the thresholds of _reward
    cnt, newly, div, reward, arr = rew.assess(count, unsettled, pe, energy, rate2, effort, np.log1p)
    np.testing.assert_array_equal(cnt, (count + 1) * ok)
    np.testing.assert_array_equal(newly, (cnt >= 2) & unsettled)
    np.testing.assert_array_equal(div, pe > 50.0)
    assert newly.any() and div.any()  # both branches are exercised
    for i in range(n):
        c_i, newly_i, div_i, reward_i, one = rew.assess(
            int(count[i]), bool(unsettled[i]), float(pe[i]), float(energy[i]), float(rate2[i]), float(effort[i]))
        assert (c_i, newly_i, div_i) == (cnt[i], newly[i], div[i])
        want = tuple(float(t[i]) for t in arr)
        # numpy's and math's log1p may differ in the last bit; the other terms are exact
        assert one == pytest.approx(want, rel=1e-14, abs=0.0)
        assert [one[j] for j in (0, 3, 4, 5)] == [want[j] for j in (0, 3, 4, 5)]
        assert reward_i == pytest.approx(float(reward[i]), rel=1e-14, abs=1e-15)


#: the episode's end as the env docs state it ("Episode End"), by hand: (unsettled, newly,
#: diverged, k, terminate_on_settle) -> (settled, terminated, truncated), with max_steps 10
END_CASES = (
    ((True, False, False, 3, True), (False, False, False)),  # flying on
    ((True, True, False, 3, True), (True, True, False)),  # settles now: terminated
    ((True, True, False, 10, True), (True, True, False)),  # settles at the last step: terminated, not truncated
    ((True, True, False, 3, False), (True, False, False)),  # terminate_on_settle=False: settled, flies on
    ((False, False, False, 3, False), (True, False, False)),  # settled before: stays settled
    ((False, False, False, 10, False), (True, False, True)),  # settled, the time limit: truncated
    ((True, False, False, 10, True), (False, False, True)),  # the time limit: truncated
    ((True, False, False, 11, True), (False, False, True)),  # (past it, a nonlinear step's record)
    ((True, False, True, 3, True), (False, True, False)),  # diverged: terminated
    ((True, False, True, 10, True), (False, True, False)),  # diverged at the last step: terminated, not truncated
    ((True, False, True, 3, False), (False, True, False)),  # diverged without terminate_on_settle: terminated
)


@pytest.mark.parametrize("args, want", END_CASES)
def test_step_end_on_python_scalars(args, want):
    """step_end gives the documented flags, as Python bools (what the single env returns)."""
    unsettled, newly, diverged, k, tos = args
    got = step_end(unsettled, newly, diverged, k, 10, tos)
    assert got == want
    assert all(type(v) is bool for v in got)


def test_step_end_on_arrays_gives_what_scalars_give():
    """One call on arrays of every case (the batched record's) gives each case's scalar flags,
    terminate_on_settle a Python bool for the whole batch as the task has it."""
    for tos in (True, False):
        cases = [(a, w) for a, w in END_CASES if a[4] is tos]
        cols = [np.array([a[i] for a, _ in cases]) for i in range(4)]
        settled, terminated, truncated = step_end(*cols, 10, tos)
        assert settled.dtype == terminated.dtype == truncated.dtype == np.dtype(bool)
        np.testing.assert_array_equal(np.stack([settled, terminated, truncated], axis=1), [w for _, w in cases])

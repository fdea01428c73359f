"""tests/schedule.py: the order the suite's tests reach pytest-xdist's workers in."""

from tests import schedule


def _ids():
    return [
        "tests/a.py::test_quick",
        "tests/agents/test_shipped_models.py::test_shipped_model_repeats_its_recorded_episode[ars_lab_hard_s0-nominal]",
        "tests/agents/test_shipped_models.py::test_shipped_model_repeats_its_recorded_episode[ars_lab_hard_s0-perturbed1e-12]",
        "tests/agents/test_shipped_models.py::test_shipped_model_repeats_its_recorded_episode[ars_pure_s0-nominal]",
        "tests/test_sweep.py::test_load_sweep_normalizes_the_description",
        "tests/test_sweep.py::test_interrupted_sweep_resumes_without_redoing_finished_trials",
        "tests/test_sweep.py::test_two_trial_sweep_table_best_and_resume",
        *[f"tests/b.py::test_{i}" for i in range(20)],
    ]


def test_the_order_is_a_permutation_and_a_plain_run_keeps_the_collected_one():
    ids = _ids()
    for w in (1, 2, 3):
        assert sorted(schedule.order(ids, w)) == list(range(len(ids)))
    assert schedule.order(ids, 1) == list(range(len(ids)))
    assert schedule.shares(27, 2) == [13, 14] and schedule.shares(10, 3) == [3, 3, 4]


def test_the_long_tests_head_the_shares_balanced_and_a_fixture_module_stays_one_block():
    ids = _ids()
    out = [ids[i] for i in schedule.order(ids, 2)]
    first, second = out[:13], out[13:]
    # the sweep module (a module-scoped Ray fixture) is one block, its longest test first, at a head
    sweep = [nid for nid in out if nid.startswith("tests/test_sweep.py")]
    start = out.index(sweep[0])
    assert out[start:start + 3] == sweep and sweep[0].endswith("test_interrupted_sweep_resumes_without_redoing_finished_trials")
    assert start in (0, 13)
    # in each share the long tests come before every short one, and the loads are balanced: the
    # sweep block (135 s) in one, the two replays (61 + 38 s) in the other
    for share in (first, second):
        long_ = [schedule.duration(nid) >= schedule.LONG_S or nid.startswith("tests/test_sweep.py") for nid in share]
        assert long_ == sorted(long_, reverse=True)
    replays = [nid for nid in ids if "ars_lab_hard_s0" in nid]
    assert all(nid in second for nid in replays) == (start == 0) and all(nid in first for nid in replays) == (start == 13)
    # the short tests follow the long ones in their collected order
    short = [nid for nid in out if schedule.duration(nid) < schedule.LONG_S and not nid.startswith("tests/test_sweep.py")]
    assert short == [nid for nid in ids if nid in short]
    assert schedule.duration(first[0]) >= schedule.LONG_S and schedule.duration(second[0]) >= schedule.LONG_S


def test_the_simulation_balances_by_stealing_and_ends_at_the_longest_test():
    ids = _ids()
    # light tests only: the workers split their time by stealing
    light = {nid: 1.0 for nid in ids if "tests/b.py" in nid}
    ends = schedule.simulate(ids, light, 2)
    assert sum(ends) == 20.0 and max(ends) - min(ends) <= 1.0
    # one long test: the other worker takes the other tests but the last one of the long test's
    # queue (halving leaves it), and the run lasts the long one and at most that test
    one = {**light, ids[1]: 100.0}
    short, long_ = sorted(schedule.simulate(ids, one, 2))
    assert short + long_ == 120.0 and 100.0 <= long_ <= 101.0
    text = "12.50s call     tests/b.py::test_1\n0.50s setup    tests/b.py::test_1\n3.00s teardown tests/b.py::test_2\n"
    assert schedule.durations_of(text) == {"tests/b.py::test_1": 13.0, "tests/b.py::test_2": 3.0}

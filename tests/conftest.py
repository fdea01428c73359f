"""Suite-wide fixtures: the maneuver library's disk cache in a temporary directory (one per
test run, shared by its xdist workers), so that the suite neither reads nor writes the user's ``~/.cache``."""

import os

import pytest

# pytest-xdist runs a worker per core (README: python -m pytest -n 2 on 2 cores): each worker on one
# thread of OpenMP, OpenBLAS and MKL (torch reads OMP_NUM_THREADS at its import), since two workers
# of two threads each oversubscribe the cores (measured: tests/agents/test_train.py with
# test_structure_challenge.py under -n 2, 32 s with the libraries' default threads, 21 s with one).
# Set before the tests import numpy or torch; a value the user set is kept.
if os.environ.get("PYTEST_XDIST_WORKER"):
    for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(_var, "1")
    # and a maneuver library's perturbation models built in the worker itself, not in a pool of
    # spawned processes (scole_gym.envs.library, SCOLE_GYM_WORKERS): the cores are the workers'
    # already, and each pool is a fresh interpreter per core importing numpy, scipy and the package
    # (test_perturbation_batch.py's structure drift, 13 pools: 87 s of its 93 s waiting on them).
    # The maps are the same either way (the same _build); the pool itself has its own test
    # (tests/envs/test_maneuvers.py::test_a_script_without_a_main_guard_builds_in_parallel).
    os.environ.setdefault("SCOLE_GYM_WORKERS", "1")


@pytest.fixture(scope="session", autouse=True)
def _library_cache(tmp_path_factory):
    from scole_gym.envs.library import CACHE_ENV

    old = os.environ.get(CACHE_ENV)
    if os.environ.get("PYTEST_XDIST_WORKER"):
        # one cache for the run's workers (the root of their base temps; writes are atomic), so
        # that a library one worker built is not built again by the other
        path = tmp_path_factory.getbasetemp().parent / "scole_gym_cache"
        path.mkdir(exist_ok=True)
    else:
        path = tmp_path_factory.mktemp("scole_gym_cache")
    os.environ[CACHE_ENV] = str(path)
    yield
    if old is None:
        os.environ.pop(CACHE_ENV, None)
    else:
        os.environ[CACHE_ENV] = old


def pytest_collection_modifyitems(session, config, items):
    """Under pytest-xdist: the long tests first, at the heads of the workers' shares
    (:mod:`tests.schedule`); a plain run keeps the collected order."""
    from tests import schedule

    workers = schedule.n_workers()
    if os.environ.get("PYTEST_XDIST_WORKER") and workers > 1:
        items[:] = [items[i] for i in schedule.order([it.nodeid for it in items], workers)]

"""Suite-wide fixtures: the maneuver library's disk cache in a temporary directory (one per
test run, shared by its xdist workers), so that the suite neither reads nor writes the user's ``~/.cache``."""

import os

import pytest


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

"""Suite-wide fixtures: the maneuver library's disk cache in a temporary directory (per test
session and worker), so that the suite neither reads nor writes the user's ``~/.cache``."""

import os

import pytest


@pytest.fixture(scope="session", autouse=True)
def _library_cache(tmp_path_factory):
    from scole_gym.envs.library import CACHE_ENV

    old = os.environ.get(CACHE_ENV)
    os.environ[CACHE_ENV] = str(tmp_path_factory.mktemp("scole_gym_cache"))
    yield
    if old is None:
        os.environ.pop(CACHE_ENV, None)
    else:
        os.environ[CACHE_ENV] = old

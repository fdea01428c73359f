"""A run's configuration means what it meant before the configuration type: every shipped
hyperparameter file and every set of tests/agents/hyperparams_cases.py gives the validated set
(its values, types and key order), the ``hyperparams.yml`` and the SB3 arguments, or the error
message, that main's ``agents.hyperparams`` gave (tests/agents/data/hyperparams_snapshot.json,
written by tests/agents/make_config_snapshot.py from 3adac6f)."""

import json
import os

import pytest

from tests.agents import make_config_snapshot as snap
from tests.agents.hyperparams_cases import BAD, GOOD

SNAPSHOT_PATH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "hyperparams_snapshot.json")
with open(SNAPSHOT_PATH) as _f:
    SNAPSHOT = json.load(_f)


def test_the_snapshot_covers_every_shipped_file_and_case():
    assert sorted(SNAPSHOT["files"]) == sorted(snap.shipped_files())
    assert sorted(SNAPSHOT["cases"]) == sorted(name for name, _, _ in GOOD + BAD)


@pytest.mark.parametrize("rel", sorted(SNAPSHOT["files"]))
def test_shipped_file_loads_as_on_main(rel):
    import agents.hyperparams as H

    want = SNAPSHOT["files"][rel]
    hp = H.load_hyperparams(want["env_id"], want["algo"], os.path.join(H.DEFAULT_HYPERPARAMS_DIR, rel))
    got = snap.file_record(want["env_id"], hp)
    for key in ("hyperparams", "keys", "hyperparams_yml", "sb3_kwargs"):
        assert got[key] == want[key], key


@pytest.mark.parametrize("name,algo,hp", GOOD + BAD, ids=[c[0] for c in GOOD + BAD])
def test_case_validates_as_on_main(name, algo, hp):
    assert snap.case_record(algo, hp) == SNAPSHOT["cases"][name]

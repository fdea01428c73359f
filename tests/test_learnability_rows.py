"""benchmarks/learnability.py builds every row as it did before its rows went through
:class:`agents.config.RunConfig`: the same batched env, normalization, shaping, model
arguments, behaviour cloning and evaluated controller (tests/learnability_capture.py; the
record tests/data/learnability_rows.json, made from the study at 3adac6f; its three curriculum
rows rewritten since for the curriculum's move alone: their env options lose ``curriculum``, the
row's ``curriculum`` setting builds an agents.callbacks.CurriculumCallback after the model).
Nothing is trained."""

import json
import os

import pytest

from tests import learnability_capture as capture

RECORD_PATH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "learnability_rows.json")
with open(RECORD_PATH) as _f:
    RECORD = json.load(_f)


def test_the_record_has_every_row():
    assert sorted(RECORD) == sorted(capture.learnability.ROWS)


@pytest.mark.parametrize("name", sorted(RECORD))
def test_row_is_built_as_recorded(name, monkeypatch):
    assert capture.capture_row(name, monkeypatch) == RECORD[name]

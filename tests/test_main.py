"""The main job (`python -m scole_gym`) runs end to end and writes its table, CSV and plot."""

import csv

from scole_gym.__main__ import main


def test_main_job_writes_outputs(tmp_path, capsys):
    assert main(["--n-modes", "3", "--out", str(tmp_path), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "| perturbation |" in out and "| nonlinear |" in out
    rows = list(csv.reader(open(tmp_path / "bang_bang.csv")))
    assert rows[0][:3] == ["dynamics", "time_s", "pointing_error_deg"]
    assert {r[0] for r in rows[1:]} == {"perturbation", "nonlinear"}
    assert (tmp_path / "bang_bang.png").stat().st_size > 10_000

"""The main job (`python -m scole_gym`) runs end to end and writes its table, CSV and plot."""

import csv

import numpy as np

from scole_gym.__main__ import main
from tests.figures import check_png, record_saved_figures

COMMANDS = ["Mx", "My", "Mz", "Fx", "Fy"]


def test_main_job_writes_outputs(tmp_path, capsys, monkeypatch):
    figures = record_saved_figures(monkeypatch)
    assert main(["--n-modes", "3", "--out", str(tmp_path), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "| perturbation |" in out and "| nonlinear |" in out
    rows = list(csv.reader(open(tmp_path / "bang_bang.csv")))
    header = rows[0]
    assert header == ["dynamics", "time_s", "pointing_error_deg", "elastic_energy_j", *COMMANDS]
    assert {r[0] for r in rows[1:]} == {"perturbation", "nonlinear"}
    data = {d: np.array([[float(v) for v in r[1:]] for r in rows[1:] if r[0] == d]) for d in ("perturbation", "nonlinear")}
    col = {name: i - 1 for i, name in enumerate(header) if i}

    # the plot is the CSV's data: pointing error and elastic energy of both dynamics on a log
    # scale (floored at 1e-6 deg and 1e-9 J), the perturbation run's commands over their limits
    [pointing, energy, commands] = figures["bang_bang.png"]
    assert list(pointing)[:3] == ["perturbation", "nonlinear", "0.02 deg"] and list(energy)[:2] == ["perturbation", "nonlinear"]
    for d, rec in data.items():
        for panel, key, floor in ((pointing, "pointing_error_deg", 1e-6), (energy, "elastic_energy_j", 1e-9)):
            x, y = panel[d]
            np.testing.assert_array_equal(x, rec[:, col["time_s"]])
            np.testing.assert_array_equal(y, np.maximum(rec[:, col[key]], floor))
    assert not np.array_equal(pointing["perturbation"][1], pointing["nonlinear"][1])
    rec = data["perturbation"]
    for name in COMMANDS:
        x, y = commands[name]
        np.testing.assert_array_equal(x, rec[:, col["time_s"]])
        u = rec[:, col[name]]
        nz = u != 0
        if nz.any():  # y = u / u_max: one positive ratio for the whole line
            ratio = y[nz] / u[nz]
            np.testing.assert_allclose(ratio, ratio[0], rtol=1e-12)
            assert ratio[0] > 0
        else:
            assert not y.any()
        assert np.abs(y).max() <= 1.0 + 1e-12, name
    assert max(np.abs(commands[n][1]).max() for n in COMMANDS) == 1.0  # bang-bang: at a limit
    # 8 x 9 inches at 100 dpi; the lines C0 and C1 (about 1,200 and 3,500 pixels; the legends alone show 144 of C0)
    check_png(tmp_path / "bang_bang.png", (900, 800), min_pixels=600)

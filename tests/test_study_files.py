"""The learnability study's rows as files (benchmarks/study/, read by benchmarks/learnability.py):
every file loads as a row and as ``train.py``'s configuration (the algorithm ``train.py`` takes
from its name, validated by its rules), its ``learnability:`` section holds what the study reads,
and the files are what benchmarks/make_study_files.py writes from the rows at its source commit
(where the git history is there to read it).  What each row builds from its file is held to the
record of 0a4f338 by tests/test_learnability_rows.py."""

import os
import subprocess
import sys

import pytest

from agents.config import RunConfig
from agents.training_options import default_algo

BENCH = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks")
sys.path.insert(0, BENCH)

import learnability  # noqa: E402
import make_study_files  # noqa: E402

FILES = sorted(f for f in os.listdir(learnability.STUDY_DIR) if f.endswith(".yml"))


def test_every_row_has_one_file():
    assert len(FILES) == len(learnability.ROWS) == 58
    assert sorted(os.path.basename(r.path) for r in learnability.ROWS.values()) == FILES


@pytest.mark.parametrize("name", FILES)
def test_file_loads_and_validates(name):
    path = os.path.join(learnability.STUDY_DIR, name)
    row = learnability.Row(path)
    assert default_algo(path) == row.algo  # what train.py --hyperparams takes from the name
    config = RunConfig.load(row.env_id, row.algo, path)
    assert config == row.config() == learnability.row_config(row.name)
    assert config.eval.every == make_study_files.NO_PERIODIC == config.checkpoint_every
    assert RunConfig.from_document(config.to_document(row.env_id), row.env_id, row.algo) == config
    assert row.study["missing"] == []  # (train_run does every row)
    assert set(row.study["eval_env_kwargs"]) >= {"maneuver", "randomize"}
    if row.learner == "bc-ppo":  # the clone: the linear path's least squares (clone) or the MLP's regression (behaviour_cloning)
        assert (config.clone is None) != (config.behaviour_cloning is None) and row.study["clone_env_kwargs"]
        assert (config.clone or config.behaviour_cloning["teacher"]) in ("lqr", "tracking-lqr")
    if row.learner == "none":  # trains nothing: ARS's zero policy, 0 steps
        assert config.n_timesteps == 0 and config.agent["zero_policy"] is True and row.algo == "ars"


def test_a_bad_section_is_refused_by_name(tmp_path):
    src = os.path.join(learnability.STUDY_DIR, "ars-linear_ars.yml")
    text = open(src).read()
    (tmp_path / "ars-linear_ars.yml").write_text(text.replace("learnability:\n", "learnability:\n  minutes: 3\n"))
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['minutes'\] in the 'learnability' section"):
        learnability.Row(str(tmp_path / "ars-linear_ars.yml"))
    (tmp_path / "ars-linear_ppo.yml").write_text(text)
    with pytest.raises(ValueError, match=r"is named ars-linear_ars.yml"):
        learnability.Row(str(tmp_path / "ars-linear_ppo.yml"))


def test_the_rows_train_run_could_not_express_are_its_settings_now():
    """The six rows whose files stated what train_run did not do (``missing``) until its settings
    for them: the MLP clones (``behaviour_cloning``), the zeroed time weights
    (``ars_zero_time_weights``), the evaluation on the full record (``eval_env_kwargs``) and the row
    that trains nothing (0 steps); no file states anything missing."""
    assert [n for n, r in learnability.ROWS.items() if r.study["missing"]] == []
    rows = {n: r.config() for n, r in learnability.ROWS.items()}
    assert [n for n, c in rows.items() if c.behaviour_cloning] == ["bc", "bc-ppo"]
    assert [n for n, c in rows.items() if c.ars_zero_time_weights] == ["ars-moonshot-asinh-notime"]
    assert {n: dict(c.eval_env_kwargs) for n, c in rows.items() if c.eval_env_kwargs} == {
        "ars-horizon30": {"max_time_s": None}, "ars-run-on-30": {"max_time_s": None}}
    assert [n for n, c in rows.items() if c.n_timesteps == 0] == ["nothing"]
    # the rows' shaping and independent mirror draws are train_run's settings
    assert [n for n, r in learnability.ROWS.items() if r.config() is not None and r.config().shaping] == [
        "bc-lqr-ppo-warm-shaped", "bc-lqr-ppo-warm-shaped-none", "ppo-linear-mlp-shaped"]
    assert [n for n, r in learnability.ROWS.items() if r.config() is not None and r.config().ars_common_random_numbers is False] == [
        "ars-no-crn"]


def test_a_row_that_states_something_missing_is_refused_by_name(monkeypatch, tmp_path, capsys):
    """A file whose ``missing`` is not empty (none is now): ``learnability.py ROW`` refuses it
    by name, pointing to ``--study-trainers``, and so does run_row_train_run; nothing is trained."""
    import agents.training

    def trained(*args, **kwargs):
        raise AssertionError("the row was trained")

    monkeypatch.setitem(learnability.ROWS["bc"].study, "missing", ["the clone"])
    monkeypatch.setattr(agents.training, "train_run", trained)
    with pytest.raises(SystemExit) as exc:
        learnability.main(["bc", "--runs", str(tmp_path)])
    assert exc.value.code == 2
    assert "train_run does not do all of row(s) {'bc': ['the clone']}; pass --study-trainers" in capsys.readouterr().err
    with pytest.raises(ValueError, match=r"row 'bc': train_run does not do \['the clone'\]; run it with --study-trainers"):
        learnability.run_row_train_run("bc", 0, 0.1, str(tmp_path))
    assert os.listdir(tmp_path) == []


def test_the_files_are_what_the_generator_writes():
    try:
        old = make_study_files.old_study()
    except (subprocess.CalledProcessError, FileNotFoundError):
        pytest.skip(f"no git history with {make_study_files.SOURCE_COMMIT} here")
    for name in old.ROWS:
        file_name, text = make_study_files.render(old, name)
        with open(os.path.join(learnability.STUDY_DIR, file_name)) as f:
            assert f.read() == text, file_name


def test_the_cli_lists_the_rows_and_helps(capsys):
    assert learnability.main(["--list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == sorted(learnability.ROWS)
    assert [line.split()[0] for line in lines if line[28] == "*"] == []  # (no row states anything missing)
    with pytest.raises(SystemExit) as exc:
        learnability.main(["--help"])
    assert exc.value.code == 0 and "--study-trainers" in capsys.readouterr().out


def test_the_recorded_table_is_the_recorded_csvs():
    root = os.path.dirname(BENCH)
    table = learnability.markdown_table(os.path.join(root, "docs", "results", "learnability.csv")).splitlines()
    with open(os.path.join(root, "docs", "results.md")) as f:
        doc = f.read().splitlines()
    assert len(table) > 100 and [line for line in table if line not in doc] == []


def test_a_learning_curve_moves_the_evaluations_not_the_checkpoints():
    """``--curve-every``: the evaluation every so many steps, the checkpoints as the file has them
    (RunConfig.with_overrides would move them with the evaluation: a SAC row would pickle its replay
    buffer at every point of its curve); the study's budget where the file has none."""
    plain = learnability.train_config("sac-dt05", 3.0)
    curve = learnability.train_config("sac-dt05", 3.0, curve_every=20000)
    assert curve.eval.every == 20000 and plain.eval.every != 20000
    assert curve.checkpoint_every == plain.checkpoint_every == learnability.ROWS["sac-dt05"].config().checkpoint_every
    assert plain.max_minutes == curve.max_minutes == 3.0
    assert learnability.train_config("bc-lqr", 3.0).max_minutes == 0.0  # (the file's own budget)

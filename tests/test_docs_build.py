"""The documentation site (docs/conf.py: Sphinx, myst-parser for the Markdown pages, autodoc for
the API reference and the environments' pages) builds with warnings as errors, as README.md says
to build it, and holds the pages it promises."""

import importlib.util
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MISSING = [m for m in ("sphinx", "myst_parser") if importlib.util.find_spec(m) is None]


@pytest.mark.skipif(bool(MISSING), reason=f"the docs extra is not installed (no {', '.join(MISSING)}): "
                    'pip install -e ".[docs]"')
def test_the_site_builds_without_warnings(tmp_path):
    out = tmp_path / "html"
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", "docs", str(out)],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, f"sphinx-build failed (exit {proc.returncode}):\n{proc.stderr[-6000:]}"

    # the environments' pages are their class docstrings, sections and all
    for page, first_line in (("envs/orbit.html", "SCOLE in a circular orbit"),
                             ("envs/lab.html", "The SCOLE laboratory model hung from a cable")):
        html = (out / page).read_text()
        assert first_line in html, page
        for section in ("Action Space", "Observation Space", "Rewards", "Starting State", "Episode End", "Arguments"):
            assert f">{section}<" in html, (page, section)
    assert "OrbitSlewVectorEnv" in (out / "envs/vector.html").read_text()
    # the specification, the results and the other Markdown pages
    for page in ("scole", "physics", "settling", "baselines", "training", "performance", "results",
                 "results/README", "results/robustness/results", "README", "records"):
        assert (out / f"{page}.html").is_file(), page
    # the API reference: a page per public module of the three packages
    for module in ("scole_gym", "scole_gym.envs.slew", "scole_gym.envs.vector", "scole_gym.physics.nonlinear",
                   "scole_gym.bounds", "scole_gym.bounds.spec", "scole_gym.bounds.flexible",
                   "agents", "agents.training", "agents.sweeps.driver", "baselines", "baselines.time_optimal"):
        assert (out / "api" / f"{module}.html").is_file(), module
    assert not (out / "api" / "scole_gym.__main__.html").exists()

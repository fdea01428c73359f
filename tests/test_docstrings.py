"""The public docstrings of scole_gym (what help() shows) cite the source document by its authors:
Meirovitch, Quinn and Norris (1984), never as "the seed"."""

import importlib
import inspect
import pkgutil
import re

import scole_gym
from scole_gym.envs.slew import LabSlewEnv, OrbitSlewEnv

#: "seed Eq. 18", "Seed Eq. (33)", "seed Eqs. 19-33", "seed equation(s)"
SEED_CITATION = re.compile(r"\bseed\s+(eqs?\b|equations?\b)", re.IGNORECASE)
AUTHORS = "Meirovitch, Quinn and Norris"


def _modules():
    yield scole_gym
    for info in pkgutil.walk_packages(scole_gym.__path__, scole_gym.__name__ + "."):
        if not any(part.startswith("_") for part in info.name.split(".")[1:]):
            yield importlib.import_module(info.name)


def _public_docstrings():
    """(qualified name, docstring) of every public module, class, function and method of
    scole_gym (the members each module defines itself)."""
    seen = set()
    for mod in _modules():
        yield mod.__name__, inspect.getdoc(mod) or ""
        for name, obj in vars(mod).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != mod.__name__ or id(obj) in seen:
                continue
            if not (inspect.isclass(obj) or inspect.isfunction(obj)):
                continue
            seen.add(id(obj))
            yield f"{mod.__name__}.{name}", inspect.getdoc(obj) or ""
            if inspect.isclass(obj):
                for attr, member in vars(obj).items():
                    if attr.startswith("_") and attr != "__init__":
                        continue
                    member = getattr(member, "__func__", member)
                    if isinstance(member, property):
                        member = member.fget
                    if inspect.isfunction(member):
                        yield f"{mod.__name__}.{name}.{attr}", inspect.getdoc(member) or ""


def test_the_walk_reaches_the_envs_and_the_physics():
    names = {name for name, _ in _public_docstrings()}
    assert {"scole_gym.envs.slew.OrbitSlewEnv", "scole_gym.envs.slew.LabSlewEnv",
            "scole_gym.physics.nonlinear.orbit.OrbitDynamics", "scole_gym.physics.nonlinear.lab.LabDynamics"} <= names


def test_no_public_docstring_cites_the_seed():
    bad = [(name, m.group(0)) for name, doc in _public_docstrings() for m in [SEED_CITATION.search(doc)] if m]
    assert bad == [], f"docstrings citing 'seed Eq.' instead of {AUTHORS} (1984): {bad}"


def test_env_docstrings_name_the_authors():
    for cls in (OrbitSlewEnv, LabSlewEnv):
        first = inspect.getdoc(cls).splitlines()[0]
        assert f"{AUTHORS} (1984)" in first, first

"""The project's own Python sources, for the tests that read them statically (ast): the files of
the packages ``scole_gym``, ``agents`` and ``baselines`` (tests/test_exits.py,
tests/test_private_attributes.py, tests/test_code_size.py)."""

import os

#: the repository's root
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: the packages whose sources the rules cover
PACKAGES = ("scole_gym", "agents", "baselines")


def python_sources(root=ROOT, packages=PACKAGES):
    """The path of every ``.py`` file of ``packages`` under ``root``, in a fixed order (hidden and
    dunder folders left out)."""
    for package in packages:
        for dirpath, dirnames, filenames in os.walk(os.path.join(root, package)):
            dirnames[:] = sorted(d for d in dirnames if not d.startswith((".", "__")))
            for name in sorted(filenames):
                if name.endswith(".py"):
                    yield os.path.join(dirpath, name)

"""Library code does not exit: no module of ``scole_gym``, ``agents`` or ``baselines`` raises
``SystemExit`` (or a subclass it defines), calls ``sys.exit`` / ``exit`` / ``quit`` /
``os._exit`` or an argument parser's ``error``, outside a command line's own code, read
statically (ast) from their source.

A command line's own code is a function named ``main`` (``python -m scole_gym``,
``python -m agents.teacher``) and a module's ``if __name__ == "__main__":`` block.  Everything
else raises an exception, :class:`scole_gym.validation.UserError` for a user's mistake, and the
entry point (``train.py``, ``evaluate.py``, ``sweep.py``, a ``main``) turns it into a message and
an exit status; tests/test_sweep.py checks that ``sweep.py`` keeps its messages and statuses.
"""

import ast
import os
import textwrap

import pytest

from tests.source_files import PACKAGES, ROOT, python_sources
EXIT_CALLS = {("sys", "exit"), ("os", "_exit"), (None, "exit"), (None, "quit")}
ENTRY_FUNCTIONS = {"main"}


def _is_main_guard(node):
    """``if __name__ == "__main__":``"""
    test = node.test
    return (isinstance(test, ast.Compare) and isinstance(test.left, ast.Name) and test.left.id == "__name__"
            and len(test.comparators) == 1 and isinstance(test.comparators[0], ast.Constant)
            and test.comparators[0].value == "__main__")


def _call_name(func):
    """``(object name or None, attribute or function name)`` of a call's function."""
    if isinstance(func, ast.Name):
        return None, func.id
    if isinstance(func, ast.Attribute):
        return (func.value.id if isinstance(func.value, ast.Name) else "?"), func.attr
    return "?", "?"


def _exit_classes(tree):
    """``SystemExit`` and the classes the module derives from it."""
    names = {"SystemExit"}
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef) and any(isinstance(b, ast.Name) and b.id in names for b in node.bases):
            names.add(node.name)
    return names


def _parsers(func):
    """The names a function binds to ``ArgumentParser(...)`` (or ``argparse.ArgumentParser(...)``)."""
    out = set()
    for node in ast.walk(func):
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Call):
            if _call_name(node.value.func)[1] == "ArgumentParser":
                out |= {t.id for t in node.targets if isinstance(t, ast.Name)}
    return out


def exits(source, filename="<source>"):
    """``[(line, what)]`` of the exits in ``source`` outside a ``main`` and a ``__main__`` block."""
    tree = ast.parse(source, filename=filename)
    exit_classes = _exit_classes(tree)
    found = []

    def visit(node, parsers):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                if child.name in ENTRY_FUNCTIONS:
                    continue
                visit(child, parsers | _parsers(child))
                continue
            if isinstance(child, ast.If) and _is_main_guard(child):
                visit(ast.Module(body=child.orelse, type_ignores=[]), parsers)
                continue
            if isinstance(child, ast.Raise) and child.exc is not None:
                exc = child.exc.func if isinstance(child.exc, ast.Call) else child.exc
                if isinstance(exc, ast.Name) and exc.id in exit_classes:
                    found.append((child.lineno, f"raise {exc.id}"))
            if isinstance(child, ast.Call):
                obj, name = _call_name(child.func)
                if (obj, name) in EXIT_CALLS:
                    found.append((child.lineno, f"{obj + '.' if obj else ''}{name}()"))
                elif name == "error" and obj in parsers:
                    found.append((child.lineno, f"{obj}.error()"))
            visit(child, parsers)

    visit(tree, set())
    return found


def test_the_check_finds_every_kind_of_exit_outside_an_entry_point():
    source = textwrap.dedent('''
        import argparse, os, sys

        class Stop(SystemExit):
            pass

        def helper(x):
            if x:
                raise SystemExit("helper: bad x")
            raise Stop(2)

        class Thing:
            def method(self):
                sys.exit(1)

        def parse(argv):
            ap = argparse.ArgumentParser()
            args = ap.parse_args(argv)
            ap.error("bad")
            os._exit(3)
            exit(4)

        def main(argv=None):
            ap = argparse.ArgumentParser()
            ap.error("allowed in main")
            raise SystemExit(2)

        if __name__ == "__main__":
            raise SystemExit(main())
        else:
            quit()
    ''')
    assert [what for _, what in exits(source)] == [
        "raise SystemExit", "raise Stop", "sys.exit()", "ap.error()", "os._exit()", "exit()", "quit()",
    ]
    assert exits("class UserError(Exception):\n    pass\ndef f():\n    raise UserError('x')\n") == []


@pytest.mark.parametrize("package", PACKAGES)
def test_library_code_raises_instead_of_exiting(package):
    found = []
    for path in python_sources():
        rel = os.path.relpath(path, ROOT)
        if rel.split(os.sep)[0] != package:
            continue
        with open(path, encoding="utf-8") as fh:
            found += [f"{rel}:{line}: {what}" for line, what in exits(fh.read(), rel)]
    assert not found, "library code exits; raise scole_gym.validation.UserError and let the entry point exit:\n" + "\n".join(found)

"""No module of ``scole_gym``, ``agents`` or ``baselines`` reads or writes a private attribute of
another module's object, read statically (ast) from their source.

The rule: an attribute ``obj._name`` (one leading underscore, or a name-mangled ``__name``; not
a dunder) is private to the module that defines it.  A module may use it

* on ``self``, ``cls`` or ``super()`` (its own object, or the protected API of a base class it
  extends: a subclass of an SB3 class overriding and calling ``_setup_model``,
  ``_get_constructor_parameters`` ...);
* on any other object where the module itself defines ``_name`` (as ``self._name = ...`` or
  ``cls._name = ...``, in a class body, or at the module's top level): another instance of its
  own class (``other._base`` in a copy), its own module-level objects;
* where :data:`ALLOWED` lists it, each with its reason.

Everything else reads through a public field (the task's tables: ``task.tables``,
:class:`scole_gym.envs.tables.TaskTables`), property or method.
"""

import ast
import os

import pytest

from tests.source_files import PACKAGES, ROOT, python_sources

#: ``(module path, attribute): reason`` of the reads the rule would flag that stay
ALLOWED = {}
#: attributes private by name only, public by design: a namedtuple's API (underscored so as not
#: to clash with its field names)
PUBLIC_BY_DESIGN = frozenset({"_replace", "_asdict", "_fields", "_field_defaults", "_make"})


def _is_private(name):
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _is_own(node):
    """Whether ``node`` (an attribute's object) is ``self``, ``cls`` or ``super()``."""
    if isinstance(node, ast.Name):
        return node.id in ("self", "cls")
    return isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "super"


def _targets(node):
    """The names and attributes an assignment-like statement binds."""
    if isinstance(node, ast.Assign):
        return node.targets
    if isinstance(node, (ast.AugAssign, ast.AnnAssign)):
        return [node.target]
    return []


def _defined(tree):
    """The private names the module defines: ``self._x = ``/``cls._x = `` anywhere, a class
    body's or the module's own ``_x`` (assigned, a function or a class)."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store) and _is_own(node.value):
            names.add(node.attr)
        if isinstance(node, (ast.Module, ast.ClassDef)):
            for stmt in node.body:
                if isinstance(stmt, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                    names.add(stmt.name)
                for target in _targets(stmt):
                    for sub in ast.walk(target):
                        if isinstance(sub, ast.Name):
                            names.add(sub.id)
    return {n for n in names if _is_private(n)}


def private_uses(source, path="<source>"):
    """``[(line, 'obj._name')]``: the uses in ``source`` of another module's private attributes
    (the module docstring's rule; :data:`ALLOWED` not applied)."""
    tree = ast.parse(source, filename=path)
    own = _defined(tree)
    out = []
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Attribute) and _is_private(node.attr)):
            continue
        if _is_own(node.value) or node.attr in own or node.attr in PUBLIC_BY_DESIGN:
            continue
        out.append((node.lineno, ast.unparse(node)))
    return sorted(out)


def _sources(root):
    for path in python_sources(root, PACKAGES):
        yield os.path.relpath(path, root).replace(os.sep, "/"), path


def _uses(root=ROOT):
    """``{(module path, attribute): ['path:line obj._name', ...]}`` of the three packages."""
    found = {}
    for rel, path in _sources(root):
        with open(path, encoding="utf-8") as fh:
            source = fh.read()
        for line, text in private_uses(source, path):
            found.setdefault((rel, text.rsplit(".", 1)[1]), []).append(f"{rel}:{line} {text}")
    return found


def test_the_packages_are_read():
    rels = {rel for rel, _ in _sources(ROOT)}
    assert {"scole_gym/envs/measure.py", "agents/ars.py", "baselines/__init__.py"} <= rels


def test_no_module_uses_another_modules_private_attributes():
    found = _uses()
    bad = [use for key, uses in sorted(found.items()) if key not in ALLOWED for use in uses]
    assert bad == [], ("private attributes of another module's object (read them through a public field, "
                       "property or method, or list them in ALLOWED with the reason):\n" + "\n".join(bad))
    # and the allowlist holds no entry that the code no longer needs, each with its reason
    assert [key for key in ALLOWED if key not in found] == [] and all(ALLOWED.values())


@pytest.mark.parametrize("source, flagged", [
    ("def f(task):\n    return task._n\n", [(2, "task._n")]),
    ("def f(task):\n    task._fb = 1\n", [(2, "task._fb")]),  # a write is a use too
    ("def f(sim):\n    return sim.fused._m\n", [(2, "sim.fused._m")]),
    ("class A:\n    def f(self):\n        return self._x, super()._y, type(self).__name__\n", []),
    ("class A:\n    def __init__(self):\n        self._base = 1\n    def copy(self, other):\n        return other._base\n", []),
    ("class A:\n    _cache = {}\ndef f(a):\n    return a._cache\n", []),
    ("_registry = {}\ndef f(mod):\n    return mod._registry\n", []),
    ("def f(p):\n    return p._replace(x=1)\n", []),
    ("def f(o):\n    return o.__private\n", [(2, "o.__private")]),
])
def test_the_rule(source, flagged):
    assert private_uses(source) == flagged

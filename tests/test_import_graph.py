"""The import graph of ``scole_gym``, read statically (ast) from its source: the core imports no
controller (neither ``baselines`` nor ``agents``), and its modules import each other without a
circle.  Every import statement counts, a deferred one inside a function included (it runs the
first time the function does), and so does ``importlib.import_module("...")`` with a literal name.
"""

import ast
import os

import scole_gym

ROOT = os.path.dirname(os.path.abspath(scole_gym.__file__))
CONTROLLER_PACKAGES = ("baselines", "agents")


def _modules():
    """``{dotted name: path}`` of every module of scole_gym (a package by its ``__init__``)."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(ROOT):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith((".", "__")))
        rel = os.path.relpath(dirpath, os.path.dirname(ROOT)).split(os.sep)
        for name in sorted(filenames):
            if name.endswith(".py"):
                parts = rel if name == "__init__.py" else rel + [name[:-3]]
                out[".".join(parts)] = os.path.join(dirpath, name)
    return out


def _imports(module, path, modules):
    """The modules ``module`` (source at ``path``) imports: ``[(imported name, line)]``, each
    import resolved to the module it names (``from pkg import sub`` to ``pkg.sub`` when that is a
    module, else to ``pkg``)."""
    is_pkg = os.path.basename(path) == "__init__.py"
    package = module if is_pkg else module.rpartition(".")[0]
    with open(path, encoding="utf-8") as fh:
        tree = ast.parse(fh.read(), filename=path)
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(alias.name, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - (node.level - 1)])
                base = f"{base}.{node.module}" if node.module else base
            else:
                base = node.module
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                found.append((sub if sub in modules else base, node.lineno))
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "import_module"
              and node.args and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)):
            found.append((node.args[0].value, node.lineno))
    return found


def _graph():
    modules = _modules()
    edges, controller_imports = {}, []
    for module, path in modules.items():
        edges[module] = set()
        for name, line in _imports(module, path, modules):
            if name.split(".")[0] in CONTROLLER_PACKAGES:
                controller_imports.append(f"{os.path.relpath(path, os.path.dirname(ROOT))}:{line} imports {name}")
            elif name in modules and name != module:
                edges[module].add(name)
    return edges, controller_imports


def _cycles(edges):
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def test_the_graph_is_read():
    edges, _ = _graph()
    assert "scole_gym.evaluation" in edges and "scole_gym.envs" in edges["scole_gym.evaluation"]
    assert "scole_gym.envs.task" in edges["scole_gym.envs.vector"]


def test_the_core_imports_no_controller():
    _, controller_imports = _graph()
    assert controller_imports == []


def test_the_core_has_no_import_circle():
    edges, _ = _graph()
    assert _cycles(edges) == []


def test_a_circle_is_found():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []

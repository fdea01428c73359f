"""The house's size rules (issue 31's "Done when"), read statically from the source: no file of
``scole_gym``, ``agents`` or ``baselines`` over 600 lines, and at most 4 functions (methods and
nested functions included) over 60 lines."""

import ast
import os

from tests.source_files import ROOT, python_sources

MAX_FILE_LINES = 600
MAX_FUNCTION_LINES = 60
MAX_LONG_FUNCTIONS = 4


def test_no_file_is_over_600_lines():
    long = {}
    for path in python_sources():
        with open(path, encoding="utf-8") as fh:
            n = sum(1 for _ in fh)
        if n > MAX_FILE_LINES:
            long[os.path.relpath(path, ROOT)] = n
    assert not long, f"files over {MAX_FILE_LINES} lines: {long}"


def test_at_most_4_functions_are_over_60_lines():
    long = []
    for path in python_sources():
        with open(path, encoding="utf-8") as fh:
            tree = ast.parse(fh.read(), filename=path)
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    long.append((f"{os.path.relpath(path, ROOT)}:{node.lineno} {node.name}", n))
    assert len(long) <= MAX_LONG_FUNCTIONS, f"{len(long)} functions over {MAX_FUNCTION_LINES} lines: {sorted(long)}"

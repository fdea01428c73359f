"""Sphinx configuration of the scole-gym documentation site.

Build: ``python -m sphinx -W --keep-going -b html docs docs/_build/html`` (the ``docs`` extra;
``tests/test_docs_build.py`` runs the same build with warnings as errors).

The pages are the Markdown files of ``docs/`` (read by myst-parser), the environments' pages
(``envs/*.md``: each class's docstring, which is Markdown in Gymnasium's manner, put in at
``source-read``) and the API reference (``api.rst``: autosummary over the public modules of
``scole_gym``, ``agents`` and ``baselines``, autodoc from their reStructuredText docstrings).
"""

import importlib
import inspect
import os
import re
import shutil
import sys

from sphinx.ext.napoleon import Config as NapoleonConfig
from sphinx.ext.napoleon.docstring import GoogleDocstring

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, ROOT)

project = "scole-gym"
author = "scole-gym contributors"
copyright = "scole-gym contributors"
release = version = importlib.import_module("scole_gym").__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
templates_path = ["_templates"]
exclude_patterns = ["_build", "_templates"]
html_theme = "alabaster"
# the docstrings quote dicts and strings in prose ({'gyro': 1e-06, ...}): keep their quotes straight
smartquotes = False

# myst: "#" headings get anchors (links such as scole.md#the-line-of-sight)
myst_heading_anchors = 4

autosummary_generate = True
# autosummary writes a page per module into api/ (git-ignored); start from none, so that a module
# removed or renamed leaves no stale page behind (a page in no toctree: a warning)
shutil.rmtree(os.path.join(os.path.dirname(os.path.abspath(__file__)), "api"), ignore_errors=True)
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"

#: the environments whose class docstring is a Markdown page (Gymnasium's manner): class -> page
ENV_PAGES = {
    "scole_gym.envs.OrbitSlewEnv": "envs/orbit",
    "scole_gym.envs.LabSlewEnv": "envs/lab",
}
#: a page's marker line, replaced at source-read by the docstring of the class it names
ENV_DOCSTRING = re.compile(r"^<!-- env-docstring: ([\w.]+) -->$", re.MULTILINE)


def _resolve(qualname):
    module, _, name = qualname.rpartition(".")
    return getattr(importlib.import_module(module), name)


def _env_docstring(match):
    """The class docstring, its first line as the lead paragraph, its "##" sections as the page's."""
    return inspect.getdoc(_resolve(match.group(1)))


def _insert_env_docstrings(app, docname, source):
    source[0] = ENV_DOCSTRING.sub(_env_docstring, source[0])


_HEADING = re.compile(r"^(#{1,6}) ")
_FENCE = re.compile(r"^\s*(```|~~~)")


def _title_records(app, docname, source):
    """The records that the project's commands write (``results/*/results.md``,
    ``evaluation.md``, ...) start with a sentence, not a title, and some have only "###"
    headings: on the site such a page is titled by its path and its headings are raised so that
    the highest is "##". The files are left as the commands wrote them."""
    if not docname.startswith("results/") or docname == "results/README":
        return
    lines = source[0].splitlines()
    if next((line for line in lines if line.strip()), "").startswith("# "):
        return
    fenced, levels = False, []
    for i, line in enumerate(lines):
        if _FENCE.match(line):
            fenced = not fenced
        elif not fenced and _HEADING.match(line):
            levels.append(i)
    shift = min((len(_HEADING.match(lines[i]).group(1)) for i in levels), default=2) - 2
    for i in levels:
        lines[i] = lines[i][shift:] if shift > 0 else lines[i]
    source[0] = "\n".join([f"# {docname}.md", ""] + lines) + "\n"


RECORDS_TOCTREE = "<!-- records-toctree -->"


def _records_toctree(app, docname, source):
    """The records page lists every record under results/ (not results/README.md) by its path."""
    if docname != "records":
        return
    results = os.path.join(app.srcdir, "results")
    pages = sorted(os.path.relpath(os.path.join(d, f), app.srcdir)[:-3].replace(os.sep, "/")
                   for d, _, files in os.walk(results) if d != results for f in files if f.endswith(".md"))
    toctree = ["```{toctree}", ":maxdepth: 1", ""] + [f"{page}.md <{page}>" for page in pages] + ["```"]
    source[0] = source[0].replace(RECORDS_TOCTREE, "\n".join(toctree))


def _always_reread_generated_pages(app, env, added, changed, removed):
    """The env pages come from the code, the records page from the files: read them at every build."""
    return [page for page in [*ENV_PAGES.values(), "records"] if page in env.found_docs]


_MARKDOWN_CLASSES = {}


def _point_markdown_docstrings_to_their_page(app, what, name, obj, options, lines):
    """An env class's docstring is Markdown: in the API reference (reStructuredText) keep its
    first line and link its page, where it is rendered whole."""
    page = _MARKDOWN_CLASSES.get(id(obj)) if what == "class" else None
    if page is not None and lines:
        lines[:] = [lines[0], "", f"Its documentation page: :doc:`/{page}`.", ""]


#: napoleon's reading of the docstrings' Google-style sections ("Args:", "Returns:", ...)
_NAPOLEON = NapoleonConfig(napoleon_numpy_docstring=False)


def _google_sections(app, what, name, obj, options, lines):
    """napoleon on functions, classes and modules; not on attributes, properties and data, whose
    one-line docstrings ("The episode's time limit (s)", "ids: ...") it would split at their
    first colon into a type and a description."""
    if what not in ("attribute", "data", "property"):
        lines[:] = GoogleDocstring(lines, _NAPOLEON, app, what, name, obj, options).lines()


def _resolve_reexports(app, env, node, contnode):
    """A reference to a re-exported name (``scole_gym.envs.OrbitSlewEnv``) goes to the module that
    defines it (``scole_gym.envs.slew.OrbitSlewEnv``), where the API reference documents it."""
    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "")
    for candidate in (target, f"{node.get('py:module')}.{target}" if node.get("py:module") else None):
        try:
            obj = _resolve(candidate)
        except Exception:  # not an importable name: leave it unresolved
            continue
        canonical = f"{getattr(obj, '__module__', '')}.{getattr(obj, '__qualname__', '')}"
        if canonical != candidate:
            return env.get_domain("py").resolve_xref(env, node["refdoc"], app.builder, node["reftype"],
                                                     canonical, node, contnode)
    return None


def setup(app):
    for qualname, page in ENV_PAGES.items():
        _MARKDOWN_CLASSES[id(_resolve(qualname))] = page
    app.connect("source-read", _insert_env_docstrings)
    app.connect("source-read", _title_records)
    app.connect("source-read", _records_toctree)
    app.connect("env-get-outdated", _always_reread_generated_pages)
    app.connect("autodoc-process-docstring", _point_markdown_docstrings_to_their_page)
    app.connect("autodoc-process-docstring", _google_sections)  # after the two above
    app.connect("missing-reference", _resolve_reexports)

"""Sphinx configuration of the netfeat documentation (``sphinx-build -W -n docs docs/_build/html``)."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS / "_ext"))

import netfeat  # noqa: E402  (installed, or on the path of an editable install)

project = "netfeat"
author = "the netfeat authors"
copyright = "the netfeat authors, MIT licence"
release = netfeat.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "benchtable",
    "reexports",
]
# Markdown pages are read by MyST (the ``docs`` extra).
extensions.append("myst_parser")
myst_heading_anchors = 3
suppress_warnings = ["myst.header"]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "README-*.md", "scale_checks", "**/.ipynb_checkpoints"]
templates_path = ["_templates"]
nitpicky = True

# API reference from the numpydoc docstrings.
autosummary_generate = True
# The generated pages are rebuilt on every build (never committed): a module that moved or went away
# must not leave a stale page behind that fails the build.
shutil.rmtree(DOCS / "generated", ignore_errors=True)
# Each object is documented once, in the module that defines it; ``reexports`` links the names
# users import (``netfeat.Problem``) to it.
autosummary_imported_members = False
autosummary_ignore_module_all = True
autodoc_default_options = {"members": True, "undoc-members": True, "ignore-module-all": True,
                           "show-inheritance": False}
autodoc_member_order = "bysource"
# Signatures keep their names and defaults; types are in the numpydoc sections, whose free-form
# shapes ("(n, n) float array") are prose, not cross-references.
autodoc_typehints = "none"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
# Private names (a leading underscore) are not part of the API reference.
nitpick_ignore_regex = [(r"py:.*", r"(.*\.)?_[A-Za-z]\w*(\..*)?")]
# The standard library's modules (there is no intersphinx inventory offline).
nitpick_ignore = [("py:mod", "sqlite3")]
nitpick_ignore_regex.append((r"py:.*", r"(numpy|scipy|matplotlib|gtsam|dask|plotly)\..*"))

html_theme = "pydata_sphinx_theme"
html_title = f"netfeat {release}"
html_static_path: list[str] = []
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
}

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
# The installed version; a source tree that was never installed (PYTHONPATH=src) reads pyproject.toml
# instead of showing netfeat's "0+unknown" in every page's title.
release = netfeat.__version__
_PYPROJECT = Path(netfeat.__file__).resolve().parents[2] / "pyproject.toml"
if release == "0+unknown" and _PYPROJECT.is_file():
    import tomllib

    release = tomllib.loads(_PYPROJECT.read_text())["project"]["version"]
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "benchtable",
    "reexports",
    "autosummary_wrap",  # after sphinx.ext.autosummary: its signatures may wrap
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
# numpydoc validates the docstrings of the public faces (every name in netfeat.__all__ and in the
# __all__ of each public package and top-level module, read from the code: docs/_ext/apifaces.py);
# a missing Parameters or Returns entry is a warning, so the -W build fails on it.
import apifaces  # noqa: E402  (docs/_ext)
import reexports  # noqa: E402  (docs/_ext)

reexports.adopt_private_definitions()  # the names the faces are documented under
numpydoc_validation_checks = set(apifaces.CHECKS)
numpydoc_validation_exclude = {apifaces.exclude_all_but(set(apifaces.face_objects()))}
# Private names (a leading underscore) are not part of the API reference.
nitpick_ignore_regex = [(r"py:.*", r"(.*\.)?_[A-Za-z]\w*(\..*)?")]
# The standard library's modules (there is no intersphinx inventory offline).
nitpick_ignore = [("py:mod", "sqlite3")]
nitpick_ignore_regex.append((r"py:.*", r"(numpy|scipy|matplotlib|gtsam|dask|plotly)\..*"))

html_theme = "pydata_sphinx_theme"
html_title = f"netfeat {release}"
html_static_path = ["_static"]
# Autosummary tables that fit the page, navbar entries on one line (docs/_static/netfeat.css).
html_css_files = ["netfeat.css"]
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    # The page titles are short (one or two words) so that this many fit on one row at 1,100 px;
    # the rest are under "More".
    "header_links_before_dropdown": 4,
}

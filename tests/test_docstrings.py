"""The public faces' docstrings pass numpydoc's validation, and every summary is a whole sentence.

The docs build (tests/test_docs.py, slow) fails on the same numpydoc checks; this test runs them
without Sphinx so that a missing ``Parameters`` entry is caught by the fast tier too.
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import pkgutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.skipif(importlib.util.find_spec("numpydoc") is None
                                or importlib.util.find_spec("sphinx") is None,
                                reason="numpydoc or sphinx is not installed (the docs extra)")


@pytest.fixture(scope="module")
def apifaces():
    sys.path.insert(0, str(ROOT / "docs" / "_ext"))
    try:
        import apifaces
        import reexports
        reexports.adopt_private_definitions()  # the names the docs build documents them under
        yield apifaces
    finally:
        sys.path.remove(str(ROOT / "docs" / "_ext"))


def _errors(obj, checks):
    from numpydoc.docscrape import get_doc_object
    from numpydoc.validate import validate

    return [f"{code}: {message}" for code, message in validate(get_doc_object(obj))["errors"] if code in checks]


def test_faces_are_read_from_the_code(apifaces):
    modules = apifaces.face_modules()
    # Every public package is a face, at any depth, and so is each public module under netfeat.
    for name in ("netfeat", "netfeat.selection", "netfeat.selection.decentralized", "netfeat.io",
                 "netfeat.estimation", "netfeat.datasets", "netfeat.experiments.stereo", "netfeat.stats",
                 "netfeat.scores"):
        assert name in modules, name
    assert "netfeat.selection.base" not in modules  # a module inside a package is not a face
    objects = apifaces.face_objects()
    import netfeat
    for name in ("Problem", "leverage_scores", "select", "Selection", "load_problem"):
        obj = getattr(netfeat, name)
        assert f"{obj.__module__}.{obj.__qualname__}" in objects, name
    assert not any(name.endswith((".Selector", ".Objective")) for name in objects)  # protocols: no constructor
    # Every face's classes bring their methods, not only the root's: a sub-package's class, a
    # protocol's methods, and a method inherited from a private netfeat base, under that base's name.
    from netfeat.estimation import TeamFilter
    from netfeat.measures import LogDetObjective, Objective
    from netfeat.selection.decentralized import Robot
    base = LogDetObjective.__mro__[1]
    tree = next(c for c in Robot.__mro__[1:] if c.__module__.startswith("netfeat"))
    for cls, attr in ((TeamFilter, "predict"), (Objective, "gains"), (base, "gains"), (tree, "send_tree")):
        assert f"{cls.__module__}.{cls.__qualname__}.{attr}" in objects, (cls, attr)


def test_every_face_passes_numpydoc_validation(apifaces):
    failures = {name: errs for name, obj in apifaces.face_objects().items()
                if (errs := _errors(obj, apifaces.CHECKS))}
    assert not failures, "\n".join(f"{name}: {errs}" for name, errs in sorted(failures.items()))


def test_validation_catches_a_missing_parameter(apifaces):
    def undocumented(x, y):
        """Add two numbers.

        Parameters
        ----------
        x : float
            The first.

        Returns
        -------
        float
            Their sum.
        """
        return x + y

    assert any(err.startswith("PR01") and "'y'" in err for err in _errors(undocumented, apifaces.CHECKS))


def test_the_exclusion_pattern_spares_only_the_faces(apifaces):
    import re

    pattern = re.compile(apifaces.exclude_all_but({"netfeat.scores.leverage_scores", "netfeat.problem.Problem"}))
    assert pattern.search("netfeat.scores.leverage_scores") is None  # validated
    assert pattern.search("netfeat.problem.Problem") is None
    assert pattern.search("netfeat.problem.Problem.information")  # excluded: a method
    assert pattern.search("netfeat.scores.leverage_scores_x")
    assert pattern.search("netfeat.sparse.assemble")


def _summary(doc: str) -> str:
    from docutils.frontend import get_default_settings
    from docutils.parsers.rst import Parser
    from sphinx.ext.autosummary import extract_summary

    return extract_summary(doc.splitlines(), get_default_settings(Parser))


def _documented():
    import netfeat

    def private(name):
        return any(part.startswith("_") and not part.startswith("__") for part in name.split("."))

    names = ["netfeat"] + [info.name for info in pkgutil.walk_packages(netfeat.__path__, "netfeat.")
                           if not private(info.name) and not info.name.endswith("__main__")]
    seen = set()
    for modname in names:
        module = importlib.import_module(modname)
        members = [(modname, module)] + [
            (f"{modname}.{name}", obj) for name, obj in vars(module).items()
            if not name.startswith("_") and (inspect.isclass(obj) or inspect.isfunction(obj))
            and str(getattr(obj, "__module__", "")).startswith("netfeat")]
        for name, obj in members:
            if id(obj) not in seen and inspect.getdoc(obj):
                seen.add(id(obj))
                yield name, inspect.getdoc(obj)


def test_summary_cut_at_an_abbreviation_is_caught():
    # autosummary's first sentence ends at the first ". ": "(eq. lever_score)" is cut to "(eq.".
    assert _summary("Leverage scores (eq. lever_score) of every candidate.") == "Leverage scores (eq."
    assert _summary("Leverage scores (equation lever_score) of every candidate.").endswith("candidate.")


def test_every_summary_is_a_whole_sentence():
    bad = []
    for name, doc in _documented():
        summary = _summary(doc)
        words = summary.rstrip(".").split()
        if (summary.count("(") != summary.count(")") or summary.count("``") % 2
                or (words and words[-1].lstrip("(").lower() in {"eq", "eqs", "fig", "cf", "resp", "approx"})):
            bad.append(f"{name}: {summary!r}")
    assert not bad, "\n".join(bad)

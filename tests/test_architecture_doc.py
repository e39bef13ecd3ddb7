"""docs/architecture.md is true: its tree is the code's, and its table of what a contributor touches holds.

The tree is generated (docs/_ext/srctree.py) and compared here; the "selector with one option" and
"estimator with one option" rows are exercised by registering toy entries exactly as the rows say
(one class and one registry line) and driving them through the public paths the page lists.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "docs" / "_ext"))
import srctree  # noqa: E402  (docs/_ext)

sys.path.remove(str(ROOT / "docs" / "_ext"))


def test_the_tree_on_the_page_is_the_code():
    page = srctree.DOC.read_text()
    assert srctree.block(page) == srctree.tree(), (
        "docs/architecture.md's tree differs from src/netfeat: run `python docs/_ext/srctree.py`")


def test_the_tree_names_every_package_and_module():
    text = srctree.tree()
    lines = text.splitlines()[1:-1]
    files = [p for p in srctree.PACKAGE.rglob("*.py") if p.name != "__init__.py" and "__pycache__" not in p.parts]
    packages = [p for p in srctree.PACKAGE.rglob("__init__.py") if p.parent != srctree.PACKAGE]
    assert len(lines) == 1 + len(files) + len(packages)
    names = {line.split()[0] for line in lines}
    for f in files:
        assert f.name in names, f
    for pkg in packages:
        assert pkg.parent.name + "/" in names, pkg


def test_the_tree_sees_a_new_module(tmp_path):
    # The generator reads the folder, so a new module or package shows up (and the page test then fails).
    pkg = tmp_path / "netfeat"
    (pkg / "newpkg").mkdir(parents=True)
    (pkg / "__init__.py").write_text('"""Root. More."""\n')
    (pkg / "newpkg" / "__init__.py").write_text('"""A new package."""\n')
    (pkg / "newpkg" / "thing.py").write_text('"""A new module: it does things. Details."""\n')
    text = srctree.tree(pkg)
    assert "  newpkg/" in text and "A new package." in text
    assert "thing.py" in text and "A new module: it does things." in text and "Details" not in text


class _ToySelector:
    """Take the first ``budget`` candidates, or every ``stride``-th (the one option)."""

    name = "toy-stride"

    def __init__(self, stride: int = 1):
        from netfeat.errors import InputError

        if not isinstance(stride, int) or stride < 1:
            raise InputError(f"stride must be an integer >= 1; got {stride!r}.")
        self.stride = stride

    def select(self, problem, budget=None, rng=None):
        from netfeat.selection import Selection, check_budget

        k = check_budget(budget, problem)
        picks = np.arange(0, problem.m, self.stride)[:k]
        return Selection(self.name, picks, problem, params={"stride": self.stride})


def test_a_selector_with_one_option_is_a_class_and_a_registry_line(monkeypatch):
    import netfeat
    from netfeat.errors import ConfigError, InputError
    from netfeat.experiments.stereo.study import method_options
    from netfeat.scenarios.paper import PaperScenario
    from netfeat.selection import SELECTORS, get_selector, selector_options
    from netfeat.simulation.loop import selector_for

    monkeypatch.setitem(SELECTORS, "toy-stride", _ToySelector)  # the one registry line
    problem = netfeat.random_problem(robots=2, horizon=2, landmarks=30, rng=0)
    sel = netfeat.select(problem, "toy-stride", budget=3, stride=2)
    assert list(sel.selected) == [0, 2, 4] and sel.method == "toy-stride"
    assert selector_options(SELECTORS["toy-stride"]) == {"stride"}
    with pytest.raises(InputError, match="toy-stride"):
        get_selector("toy-stride", strid=2)  # an unknown option is refused by name
    with pytest.raises(InputError, match="stride"):
        get_selector("toy-stride", stride=0)
    # netfeat stereo's options: routed to the selectors that take them, refused where none does.
    assert method_options(["toy-stride", "uniform"], {"stride": 3}) == {"toy-stride": {"stride": 3}, "uniform": {}}
    with pytest.raises(ConfigError, match="toy-stride"):
        method_options(["uniform"], {"stride": 3})
    # The case study takes the name (with the option's default: the page says so).
    sc = PaperScenario(method="toy-stride")
    assert isinstance(selector_for(sc), _ToySelector) and selector_for(sc).stride == 1


def test_an_estimator_with_one_option_is_a_class_and_a_registry_line(monkeypatch):
    from typing import ClassVar

    from netfeat.errors import ConfigError
    from netfeat.estimation import TeamFilter
    from netfeat.estimation.registry import (
        ESTIMATORS,
        EstimatorEntry,
        EstimatorOption,
        describe_estimators,
        make_estimator,
    )
    from netfeat.scenarios.paper import PaperScenario
    from netfeat.simulation.world import estimator_for

    class ToyFilter(TeamFilter):
        def __init__(self, mean, covariance, inflate=1.0):
            super().__init__(mean, inflate * covariance)
            self.inflate = inflate

    class ToyEntry(EstimatorEntry):
        """A filter whose initial covariance is inflated (the toy's one option)."""

        name: ClassVar[str] = "toy-filter"
        options: ClassVar[tuple[EstimatorOption, ...]] = (
            EstimatorOption("inflate", "float", 1.0, "initial covariance factor", low=0.0, low_open=True),)

        @classmethod
        def build(cls, mean, covariance, setting, **options):
            return ToyFilter(mean, covariance, **options)

    monkeypatch.setitem(ESTIMATORS, "toy-filter", ToyEntry)  # the one registry line
    sc = PaperScenario(estimator="toy-filter", estimator_options={"inflate": 2.0})
    mean, cov = np.zeros((sc.robots, 3)), np.eye(3 * sc.robots)
    est = estimator_for(sc, mean, cov)
    assert isinstance(est, ToyFilter) and est.inflate == 2.0
    assert isinstance(make_estimator("toy-filter", mean, cov), ToyFilter)
    assert any("toy-filter" in line for line in describe_estimators())
    assert any("inflate" in line for line in describe_estimators())
    with pytest.raises(ConfigError, match="inflate"):
        PaperScenario(estimator="toy-filter", estimator_options={"inflate": -1.0})
    with pytest.raises(ConfigError, match="toy-filter"):
        PaperScenario(estimator="toy-filter", estimator_options={"deflate": 2.0})


def test_the_api_page_lists_every_public_module():
    # docs/api.rst's module table is hand-ordered; it must name every public module and package
    # directly under netfeat (a new one would be missing from the API reference otherwise).
    import re

    text = (ROOT / "docs" / "api.rst").read_text()
    listed = set(re.findall(r"^   ([a-z_]+)$", text.split("Modules\n-------", 1)[1], flags=re.M))
    public = {p.stem for p in srctree.PACKAGE.glob("*.py") if not p.name.startswith("_")}
    public |= {p.name for p in srctree.PACKAGE.iterdir() if (p / "__init__.py").is_file() and not p.name.startswith("_")}
    assert listed == public, (sorted(public - listed), sorted(listed - public))

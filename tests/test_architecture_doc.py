"""docs/architecture.md is true: its tree is the code's, and its table of what a contributor touches holds.

The tree is generated (docs/_ext/srctree.py) and compared here; the "selector with one option" and
"estimator with one option" rows are exercised by registering toy entries exactly as the rows say
(one class and one registry line) and driving them through the public paths the page lists.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from netfeat.selection import SelectorOption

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
    options = (SelectorOption("stride", "int", 1, "take every stride-th candidate", low=1),)
    made: list[int] = []  # the stride of every selector the case study built (workers = 1: this process)

    def __init__(self, stride: int = 1):
        self.stride = self.options[0].check(stride)  # a one-line InputError
        _ToySelector.made.append(self.stride)

    def select(self, problem, budget=None, rng=None):
        from netfeat.selection import Selection, check_budget

        k = check_budget(budget, problem)
        picks = np.arange(0, problem.m, self.stride)[:k]
        return Selection(self.name, picks, problem, params={"stride": self.stride})


@pytest.fixture
def toy_selector(monkeypatch):
    from netfeat.selection import SELECTORS

    monkeypatch.setitem(SELECTORS, "toy-stride", _ToySelector)  # the one registry line
    monkeypatch.setattr(_ToySelector, "made", [])
    return _ToySelector


def test_a_selector_with_one_option_is_a_class_and_a_registry_line(toy_selector):
    import netfeat
    from netfeat.errors import ConfigError, InputError
    from netfeat.experiments.stereo.study import method_options
    from netfeat.scenarios.paper import PaperScenario
    from netfeat.selection import SELECTORS, describe_selectors, get_selector, selector_options
    from netfeat.simulation.loop import selector_for

    problem = netfeat.random_problem(robots=2, horizon=2, landmarks=30, rng=0)
    sel = netfeat.select(problem, "toy-stride", budget=3, stride=2)
    assert list(sel.selected) == [0, 2, 4] and sel.method == "toy-stride"
    assert selector_options(SELECTORS["toy-stride"]) == {"stride"}
    assert "    stride (int in [1, inf), default 1): take every stride-th candidate" in describe_selectors()
    with pytest.raises(InputError, match="toy-stride"):
        get_selector("toy-stride", strid=2)  # an unknown option is refused by name
    with pytest.raises(InputError, match="stride"):
        get_selector("toy-stride", stride=0)
    # netfeat stereo's options: routed to the selectors that take them, refused where none does.
    assert method_options(["toy-stride", "uniform"], {"stride": 3}) == {"toy-stride": {"stride": 3}, "uniform": {}}
    with pytest.raises(ConfigError, match="toy-stride"):
        method_options(["uniform"], {"stride": 3})
    # The case study: the name, and the option by [scenario] selector_options.
    assert isinstance(selector_for(PaperScenario(method="toy-stride")), _ToySelector)
    assert selector_for(PaperScenario(method="toy-stride", selector_options={"stride": 4})).stride == 4
    with pytest.raises(ConfigError, match="stride"):
        PaperScenario(method="toy-stride", selector_options={"stride": 0})


def _select_json(capsys, *argv):
    from netfeat.cli import main

    assert main(["select", *map(str, argv), "--json"]) == 0, capsys.readouterr().err
    return json.loads(capsys.readouterr().out)


def test_the_toy_selectors_option_reaches_the_command_line(toy_selector, tmp_path, capsys):
    import netfeat
    from netfeat.cli import main

    path = tmp_path / "p.npz"
    netfeat.save_problem(path, netfeat.random_problem(robots=2, horizon=2, landmarks=30, rng=0))
    by_name = _select_json(capsys, path, "--method", "toy-stride", "--budget", 3, "--selector-option", "stride=2")
    by_flag = _select_json(capsys, path, "--method", "toy-stride", "--budget", 3, "--stride", 3)  # its own flag
    assert by_name["selected"] == [0, 2, 4] and by_flag["selected"] == [0, 3, 6]
    assert main(["select", str(path), "--method", "greedy", "--budget", "3", "--stride", "2"]) == 2
    assert "--stride applies to toy-stride, not to 'greedy'" in capsys.readouterr().err
    assert main(["select", str(path), "--method", "toy-stride", "--budget", "3", "--stride", "0"]) == 2
    assert capsys.readouterr().err.count("\n") == 1  # the selector's one line
    with pytest.raises(SystemExit):
        main(["select", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--stride N toy-stride: take every stride-th candidate (default 1)" in text
    assert "toy-stride: Take the first budget candidates" in text and "stride (int in [1, inf), default 1)" in text


@pytest.mark.slow  # a whole (tiny) netfeat run with its figures: 7.5 s on the shared 2-core VM
def test_the_toy_selectors_option_reaches_a_case_study_run(toy_selector, tmp_path, capsys):
    from netfeat.cli import main

    config = tmp_path / "toy.toml"
    config.write_text("[scenario]\nrobots = 2\nhorizon = 2\nsteps = 3\nlandmarks = 40\nbudget = 2\n"
                      "selector_options = {stride = 2}\n"
                      "[run]\nmethods = [\"toy-stride\"]\nconnectivity_method = \"toy-stride\"\nbetas = [1.0]\n"
                      "corollary = false\nseeds = 1\nworkers = 1\nplanned_every = 0\n")
    assert main(["run", "--config", str(config), "--out", str(tmp_path / "runs"), "--no-progress"]) == 0, \
        capsys.readouterr().err
    assert _ToySelector.made and set(_ToySelector.made) == {2}  # every selector the run built had stride 2
    (summary,) = (tmp_path / "runs").glob("run-*/summary.json")
    assert "toy-stride" in json.loads(summary.read_text())["by_method"]
    config.write_text(config.read_text().replace("stride = 2", "stride = 0"))
    assert main(["run", "--config", str(config), "--out", str(tmp_path / "runs2"), "--no-progress"]) == 2
    assert capsys.readouterr().err.count("\n") == 1 and not (tmp_path / "runs2").exists()


def _toy_estimator():
    from typing import ClassVar

    from netfeat.estimation import TeamFilter
    from netfeat.estimation.registry import EstimatorEntry, EstimatorOption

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

    return ToyFilter, ToyEntry


def test_an_estimator_with_one_option_is_a_class_and_a_registry_line(monkeypatch):
    from netfeat.errors import ConfigError
    from netfeat.estimation.registry import ESTIMATORS, describe_estimators, make_estimator
    from netfeat.scenarios.paper import PaperScenario
    from netfeat.simulation.world import estimator_for

    ToyFilter, ToyEntry = _toy_estimator()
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


def test_the_toy_estimator_is_benchmarked(monkeypatch):
    pytest.importorskip("gtsam")  # the section times iSAM2 and fixed-lag too (skipped without GTSAM)
    from netfeat.bench.estimators import estimators_section
    from netfeat.estimation.registry import ESTIMATORS

    _, ToyEntry = _toy_estimator()
    monkeypatch.setitem(ESTIMATORS, "toy-filter", ToyEntry)
    out = estimators_section(True, 0, steps=3, long_steps=0,
                             scenario=dict(robots=2, horizon=2, landmarks=40, budget=2))
    for world in ("linear", "nonlinear"):
        per = out.by_steps["3"][world]
        assert list(per) == ["filter", "isam2", "fixed-lag", "toy-filter"]
        toy = per["toy-filter"]
        assert toy.ms_mean > 0 and toy.iterations_mean is None and toy.meets_aim is not None
        # The flat rows are aliases of by_steps' filter and isam2.
        flat = getattr(out, world)
        assert (flat.filter_ms, flat.isam2_ms) == (per["filter"].ms_mean, per["isam2"].ms_mean)
        assert flat.ratio == per["isam2"].ratio_to_filter and flat.meets_aim == per["isam2"].meets_aim


def test_the_api_page_lists_every_public_module():
    # docs/api.rst's module table is hand-ordered; it must name every public module and package
    # directly under netfeat (a new one would be missing from the API reference otherwise).
    import re

    text = (ROOT / "docs" / "api.rst").read_text()
    listed = set(re.findall(r"^   ([a-z_]+)$", text.split("Modules\n-------", 1)[1], flags=re.M))
    public = {p.stem for p in srctree.PACKAGE.glob("*.py") if not p.name.startswith("_")}
    public |= {p.name for p in srctree.PACKAGE.iterdir() if (p / "__init__.py").is_file() and not p.name.startswith("_")}
    assert listed == public, (sorted(public - listed), sorted(listed - public))

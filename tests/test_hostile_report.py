"""Issue 29, causes 10 and 4: ``sweep --report`` on damaged metadata is one line; the report
folder's files appear all at once.

* 10: no ``config`` row, ``config`` not JSON or a JSON list, a ``trials`` table with other
  columns: KeyError / JSONDecodeError / AttributeError tracebacks before.
* 4: an interrupted report left a fresh ``summary.csv`` and half of ``figures/`` but no
  ``summary.md``; now the files are staged and renamed into place together at the end.
"""

from __future__ import annotations

import shutil
import sqlite3

import pytest

from netfeat.cli import main
from netfeat.errors import ConfigError
from netfeat.experiments.sweep.config import as_sweep_config
from netfeat.experiments.sweep.report import sweep_report
from netfeat.experiments.sweep.table import ResultsTable

CFG = {"seeds": 2, "scenario": {"robots": 4, "horizon": 4, "steps": 6, "landmarks": 60, "budget": 3}}


@pytest.fixture(scope="module")
def empty_table(tmp_path_factory):
    d = tmp_path_factory.mktemp("table") / "sweep"
    ResultsTable(d, as_sweep_config(CFG)).close()
    return d


def _damaged(src, dst, *sql):
    shutil.copytree(src, dst)
    con = sqlite3.connect(dst / "results.sqlite")
    with con:
        for q in sql:
            con.execute(q)
    con.close()
    return dst


_DAMAGE = {
    "no config row": ("DELETE FROM meta WHERE key = 'config'",),
    "no config hash": ("DELETE FROM meta WHERE key = 'config_hash'",),
    "config not JSON": ("UPDATE meta SET value = '{\"grid\": [' WHERE key = 'config'",),
    "config a JSON list": ("UPDATE meta SET value = '[1, 2]' WHERE key = 'config'",),
    "grid a JSON list": ("UPDATE meta SET value = '{\"grid\": [\"beta\"]}' WHERE key = 'config'",),
    "other trials columns": ("DROP TABLE trials", "CREATE TABLE trials (trial_id TEXT, status TEXT, x REAL)"),
    "no trials table": ("DROP TABLE trials",),
    "other schema": ("UPDATE meta SET value = '99' WHERE key = 'schema_version'",),
}


@pytest.mark.parametrize("case", sorted(_DAMAGE))
def test_damaged_metadata_is_one_line_and_writes_nothing(empty_table, tmp_path, capsys, case):
    d = _damaged(empty_table, tmp_path / "d", *_DAMAGE[case])
    with pytest.raises(ConfigError):
        sweep_report(d)
    assert main(["sweep", "--report", str(d)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("netfeat: error: ") and "Traceback" not in err
    assert sorted(p.name for p in d.iterdir()) == ["results.sqlite"]


def test_undamaged_empty_table_reports(empty_table, tmp_path, capsys):  # the damage is what is refused
    d = _damaged(empty_table, tmp_path / "ok")
    assert main(["sweep", "--report", str(d), "--no-figures"]) == 0
    assert (d / "summary.md").is_file() and (d / "summary.csv").is_file()


# --- 4: the report's files appear all at once ----------------------------------------------------

import netfeat.experiments.sweep.writer as sweep_writer  # noqa: E402
from netfeat._outputs import OutputError, folder_lock  # noqa: E402


def _interrupt(*args, **kwargs):
    raise KeyboardInterrupt


def _listing(d):
    return {str(p.relative_to(d)): (p.read_bytes() if p.is_file() else None) for p in sorted(d.rglob("*"))}


def test_interrupted_report_leaves_the_folder_as_it_was(empty_table, tmp_path, monkeypatch, capsys):
    d = _damaged(empty_table, tmp_path / "d")
    before = _listing(d)
    monkeypatch.setattr(sweep_writer, "summary_markdown", _interrupt)  # after summary.csv is written
    assert main(["sweep", "--report", str(d), "--no-figures"]) == 130
    assert _listing(d) == before  # a fresh summary.csv and no summary.md before
    monkeypatch.undo()
    assert main(["sweep", "--report", str(d), "--no-figures"]) == 0
    first = _listing(d)
    assert {"summary.csv", "summary.md"} <= set(first)
    monkeypatch.setattr(sweep_writer, "summary_markdown", _interrupt)
    assert main(["sweep", "--report", str(d), "--no-figures"]) == 130
    assert _listing(d) == first  # the previous report whole, no staging folder left
    capsys.readouterr()


def test_a_second_report_into_the_folder_is_refused_while_one_writes(empty_table, tmp_path, capsys):
    d = _damaged(empty_table, tmp_path / "d")
    with folder_lock(d, ".report.lock"):
        with pytest.raises(OutputError, match="Another netfeat process"):
            sweep_writer.write_report(d, figures=False)
    assert sorted(p.name for p in d.iterdir()) == ["results.sqlite"]


@pytest.mark.slow
def test_report_interrupted_among_its_figures_keeps_the_previous_figures(tmp_path, monkeypatch, capsys):
    import netfeat.plotting.sweep as figures_module  # sweep_figures' own name for save_figure
    from netfeat.experiments.sweep.compute import sweep

    cfg = {"seeds": 2, "grid": {"method": ["leverage", "uniform"]}, "scenario": CFG["scenario"]}
    assert sweep(cfg, out=tmp_path, workers=1, progress=False).failed == 0
    assert main(["sweep", "--report", str(tmp_path)]) == 0
    first = _listing(tmp_path)
    assert sum(k.startswith("figures/") for k in first) >= 4
    real, calls = figures_module.save_figure, []

    def save_then_stop(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(figures_module, "save_figure", save_then_stop)
    assert main(["sweep", "--report", str(tmp_path)]) == 130
    assert len(calls) == 2 and _listing(tmp_path) == first
    capsys.readouterr()

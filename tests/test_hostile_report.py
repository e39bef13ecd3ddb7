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
from netfeat.experiments.sweep_config import as_sweep_config
from netfeat.experiments.sweep_report import sweep_report
from netfeat.experiments.sweep_table import ResultsTable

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

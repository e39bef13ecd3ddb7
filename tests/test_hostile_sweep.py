"""Issue 11, causes 5 and 9: a corrupted sweep table is reported by trial id; --skip-bad; sweep budget."""

from __future__ import annotations

import sqlite3

import pytest

from netfeat.cli import main
from netfeat.errors import ConfigError
from netfeat.experiments.sweep import sweep
from netfeat.experiments.sweep_report import sweep_report
from netfeat.experiments.sweep_table import UnreadableRowsError

# Every test runs a sweep.
pytestmark = pytest.mark.slow

CFG = {"seeds": 3, "scenario": {"robots": 4, "horizon": 4, "steps": 6, "landmarks": 60, "budget": 3}}


@pytest.fixture(scope="module")
def corrupted(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweep")
    assert sweep(CFG, out=d, workers=1, progress=False).ran == 3
    con = sqlite3.connect(d / "results.sqlite")
    ids = [r[0] for r in con.execute("SELECT trial_id FROM trials ORDER BY trial_id")]
    with con:
        con.execute("UPDATE trials SET netfeat_version = CAST(x'ff41fe' AS TEXT) WHERE trial_id = ?", (ids[0],))
        con.execute("UPDATE trials SET series = substr(series, 1, 20) WHERE trial_id = ?", (ids[1],))
    con.close()
    return d, ids


def test_corrupt_rows_named_by_trial_id(corrupted):
    d, ids = corrupted
    with pytest.raises(UnreadableRowsError) as e:
        sweep_report(d)
    msg = str(e.value)
    assert "2 unreadable row(s)" in msg and ids[0] in msg and ids[1] in msg and "--skip-bad" in msg
    assert "\\x" not in msg and "\n" not in msg  # no raw bytes dumped


def test_cli_report_exit_2_then_skip_bad(corrupted, capsys):
    d, ids = corrupted
    assert main(["sweep", "--report", str(d), "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and ids[0] in err
    assert main(["sweep", "--report", str(d), "--no-figures", "--skip-bad"]) == 0
    cap = capsys.readouterr()
    assert "skipped 2 unreadable row(s)" in cap.err
    assert "(1 trials ok, 0 failed)" in cap.out
    assert sweep_report(d, skip_bad=True).ok == 1


def test_sweep_budget_above_candidates_is_refused(tmp_path):
    cfg = {"seeds": 2, "scenario": {**CFG["scenario"], "budget": 500}}
    with pytest.raises(ConfigError, match="'budget' = 500 is larger than the"):
        sweep(cfg, out=tmp_path, workers=1, progress=False)

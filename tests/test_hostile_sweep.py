"""Issue 11, causes 5 and 9: a corrupted sweep table is reported by trial id; --skip-bad; sweep budget."""

from __future__ import annotations

import sqlite3

import pytest

from netfeat.cli import main
from netfeat.errors import ConfigError
from netfeat.experiments.sweep.compute import sweep
from netfeat.experiments.sweep.report import sweep_report
from netfeat.experiments.sweep.table import UnreadableRowsError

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


# --- comm_range = inf in a grid; SQLite errors are one line; a refused sweep leaves no table ----

from netfeat.errors import InputError, ResultsTableError  # noqa: E402
from netfeat.experiments.sweep.config import canonical_json  # noqa: E402
from netfeat.experiments.sweep.table import ResultsTable, exclusive  # noqa: E402


def test_canonical_json_writes_inf_and_leaves_finite_configs_as_they_were():
    assert canonical_json({"b": [2.5, float("inf")], "a": 1.0}) == '{"a":1.0,"b":[2.5,"inf"]}'
    assert canonical_json({"x": -float("inf")}) == '{"x":"-inf"}'
    with pytest.raises(ValueError):
        canonical_json({"x": float("nan")})


def test_sweep_over_comm_range_inf_runs_and_reports(tmp_path):
    cfg = {"seeds": 1, "scenario": CFG["scenario"], "grid": {"comm_range": [2.5, float("inf")]}}
    out = sweep(cfg, out=tmp_path / "s", workers=1, progress=False)
    assert (out.total, out.ran, out.failed) == (2, 2, 0)
    assert len(sweep_report(tmp_path / "s").rows) == 2


def test_refused_sweep_leaves_no_table_behind(tmp_path):
    cfg = {"seeds": 2, "scenario": {**CFG["scenario"], "budget": 500}}
    with pytest.raises(ConfigError, match="larger than the"):
        sweep(cfg, out=tmp_path / "new", workers=1, progress=False)
    assert not (tmp_path / "new").exists()
    (tmp_path / "old").mkdir()
    with pytest.raises(ConfigError):
        sweep(cfg, out=tmp_path / "old", workers=1, progress=False)
    assert not list((tmp_path / "old").iterdir())


def _fill_disk_after_first_record(monkeypatch):
    real = ResultsTable.record

    def record(self, sc, rec):
        real(self, sc, rec)
        pages = self.conn.execute("PRAGMA page_count").fetchone()[0]
        self.conn.execute(f"PRAGMA max_page_count = {pages}")  # SQLite's own "database or disk is full"

    monkeypatch.setattr(ResultsTable, "record", record)


def test_disk_full_during_a_sweep_is_one_line_and_keeps_the_recorded_trials(tmp_path, monkeypatch, capsys):
    _fill_disk_after_first_record(monkeypatch)
    cfg = tmp_path / "s.toml"
    cfg.write_text("seeds = 4\n[scenario]\nrobots = 4\nhorizon = 4\nsteps = 6\nlandmarks = 60\nbudget = 3\n")
    with pytest.raises(ResultsTableError, match=r"disk is full.* trial\(s\) recorded by this run are kept"):
        sweep(str(cfg), out=tmp_path / "api", workers=1, progress=False)
    assert main(["sweep", "--config", str(cfg), "--out", str(tmp_path / "cli"), "--workers", "1",
                 "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and "disk is full" in err
    kept = int(err.split(" trial(s) recorded")[0].rsplit(" ", 1)[1])
    assert 1 <= kept < 4
    monkeypatch.undo()
    again = sweep(str(cfg), out=tmp_path / "cli", workers=1, progress=False)  # resumes
    assert (again.skipped, again.ran, again.failed) == (kept, 4 - kept, 0)


def test_scribbled_table_page_is_one_line_even_with_skip_bad(tmp_path, capsys):
    d = tmp_path / "s"
    sweep(CFG, out=d, workers=1, progress=False)
    con = sqlite3.connect(d / "results.sqlite")
    con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    page, count = (con.execute(f"PRAGMA {k}").fetchone()[0] for k in ("page_size", "page_count"))
    con.close()
    data = bytearray((d / "results.sqlite").read_bytes())
    for p in range(2, count):  # every page header but the first two
        data[p * page:p * page + 64] = b"\xab" * 64
    (d / "results.sqlite").write_bytes(bytes(data))
    for flags in ([], ["--skip-bad"]):
        assert main(["sweep", "--report", str(d), "--no-figures", *flags]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "Traceback" not in err and "cannot be read" in err
    assert not (d / "summary.csv").exists() and not (d / "summary.md").exists()


def test_the_lock_refuses_a_second_sweep_and_is_gone_when_the_sweep_ends(tmp_path):
    lock = tmp_path / ".sweep.lock"
    with exclusive(tmp_path):
        assert lock.exists()
        with pytest.raises(InputError, match="Another sweep is writing to"):
            with exclusive(tmp_path):
                pass
        assert lock.exists()  # the refused one leaves the holder's lock alone
    assert not lock.exists()
    with exclusive(tmp_path):  # the next sweep locks again, and leaves nothing either
        assert lock.exists()
    assert not lock.exists()


def test_a_lock_file_removed_under_a_waiting_sweep_is_not_held_twice(tmp_path, monkeypatch):
    """A sweep whose lock file was removed (by the sweep before, as it ended) between its open and its
    flock must lock the file at the path, or a third sweep could hold the lock beside it."""
    import fcntl

    lock = tmp_path / ".sweep.lock"
    real_flock, calls = fcntl.flock, []

    def flock(fh, op):
        calls.append(op)
        real_flock(fh, op)
        if len(calls) == 1:  # the first file is removed and replaced after it was locked
            lock.unlink()
            lock.write_text("")

    monkeypatch.setattr(fcntl, "flock", flock)
    with exclusive(tmp_path):
        monkeypatch.setattr(fcntl, "flock", real_flock)
        assert len(calls) == 2  # the replaced file was locked in its turn
        with pytest.raises(InputError, match="Another sweep"):
            with exclusive(tmp_path):
                pass
    assert not lock.exists()

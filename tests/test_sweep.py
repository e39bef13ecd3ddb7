"""Sweeps: config validation, the results table, resume after kill -9, local vs Dask vs alone.

Every trial uses a tiny scenario (4 robots, horizon 4, 6 to 10 steps, 60 landmarks, budget 3:
11 to 21 candidates per step, about 40 ms a trial).  The Dask tests start their own
LocalCluster with 2 worker processes (``processes=True``: the trials are pickled to other
processes as on a real cluster; it starts in about 3 s).
"""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time

import numpy as np
import pytest
import tomli_w

from netfeat.errors import ConfigError, InputError
from netfeat.experiments.casestudy.results import METRICS, trial_metrics
from netfeat.experiments.sweep.compute import sweep
from netfeat.experiments.sweep.config import sweep_from_dict, trial_id
from netfeat.experiments.sweep.table import RESULTS_FILE, ResultsTable
from netfeat.plotting.bins import HIST_BINS
from netfeat.scenarios.paper import PaperScenario
from netfeat.simulation import simulate

TINY = {"robots": 4, "horizon": 4, "steps": 6, "landmarks": 60, "budget": 3}
GRID = {"method": ["leverage", "greedy", "uniform"], "beta": [0.0, 1.0]}
#: initial_std = 1e-200 makes Sigma_0 = 0 (it underflows), so the filter's first inversion raises.
FAILING = 1e-200


def config(grid=None, seeds=2, **scenario) -> dict:
    return {"base": "paper", "seeds": seeds, "scenario": {**TINY, **scenario}, "grid": GRID if grid is None else grid}


def write(path, cfg: dict):
    path.write_text(tomli_w.dumps(cfg))
    return path


def cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "netfeat", "sweep", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, timeout=120)


def by_id(rows):
    return {r["trial_id"]: r for r in rows}


def assert_same_metrics(a: dict, b: dict):
    for m in METRICS:
        assert a[m] == b[m], (m, a[m], b[m])  # exactly: same seeds give bit-identical results
    assert a["series"] == b["series"]
    assert a["pi_hist"] == b["pi_hist"]


# --------------------------------------------------------------------------- config


def test_grid_times_seeds_with_stable_ids():
    cfg = sweep_from_dict(config(seeds=3))
    trials = cfg.trials()
    assert len(trials) == 3 * 2 * 3
    assert len({trial_id(t) for t in trials}) == len(trials)
    assert {t.seed for t in trials} == {0, 1, 2}
    assert all(t.robots == 4 and t.budget == 3 for t in trials)
    # Same set of trials written differently (values reordered, ints for floats, a fixed
    # parameter as a one-value list, seeds as a list): the same sweep.
    other = sweep_from_dict({"seeds": [0, 1, 2], "scenario": {k: v for k, v in TINY.items() if k != "budget"},
                             "grid": {"beta": [1, 0], "budget": [3], "method": ["uniform", "greedy", "leverage"]}})
    assert other.config_hash() == cfg.config_hash()
    assert sweep_from_dict(config(seeds=2)).config_hash() != cfg.config_hash()
    assert trial_id(PaperScenario(**TINY, beta=1)) == trial_id(PaperScenario(**TINY, beta=1.0))
    assert sweep_from_dict({"seeds": 2, "scenario": {"seed": 5}}).seeds == (5, 6)


@pytest.mark.parametrize("data, match", [
    ({"grid": {"betta": [1.0]}}, "Unknown parameter 'grid.betta'"),
    ({"scenario": {"robot": 3}}, "Unknown parameter 'scenario.robot'"),
    ({"grid": {"beta": []}}, "'grid.beta' is an empty list"),
    ({"seeds": []}, "'seeds' is an empty list"),
    ({"seeds": 0}, "'seeds' must be a count >= 1"),
    ({"grid": {"beta": 1.0}}, "'grid.beta' must be a list"),
    ({"grid": {"beta": [1.0, 1]}}, "more than once"),
    ({"grid": {"seed": [1, 2]}}, "'grid.seed' is not allowed"),
    ({"grid": {"budget": [3, "4"]}}, r"'grid.budget\[1\]' must be an integer"),
    ({"grid": {"budget": [0]}}, "'budget' parameter must be an int in the range"),
    ({"grid": {"method": ["leverage", "greedyy"]}}, "'method' parameter must be one of"),
    ({"scenario": {"beta": 1.0}, "grid": {"beta": [2.0]}}, "both"),
    ({"base": "garden"}, "Unknown base scenario"),
    ({"run": {}}, "Unknown key"),
])
def test_bad_configs_are_refused_naming_the_key(data, match):
    with pytest.raises(ConfigError, match=match):
        sweep_from_dict(data)


@pytest.mark.slow
def test_cli_refuses_bad_config_with_one_line_and_status_2(tmp_path):
    for grid, match in (({"beta": [0.0], "robot": [2]}, "Unknown parameter 'grid.robot'"),
                        ({"method": []}, "'grid.method' is an empty list")):
        res = cli("--config", write(tmp_path / "bad.toml", config(grid)), "--out", tmp_path / "out")
        assert res.returncode == 2, res.stderr
        assert "Traceback" not in res.stderr
        assert len(res.stderr.splitlines()) == 1 and match in res.stderr, res.stderr
        assert not (tmp_path / "out").exists()  # nothing ran, nothing was made


# --------------------------------------------------------------------------- table, failures, report


@pytest.mark.slow
def test_failing_trial_is_recorded_and_the_sweep_goes_on(tmp_path):
    cfg = write(tmp_path / "sweep.toml", config({"method": ["leverage"], "initial_std": [0.3, FAILING]}, seeds=2))
    res = cli("--config", cfg, "--out", tmp_path / "out", "--workers", 1, "--no-progress")
    assert res.returncode == 1, res.stderr  # some trials failed
    assert "4 trials, 0 already done, ran 4, 2 failed" in res.stdout
    assert "LinAlgError" in res.stderr
    with ResultsTable(tmp_path / "out") as t:
        rows = t.rows()
    assert sorted(r["status"] for r in rows) == ["failed", "failed", "ok", "ok"]
    for r in rows:
        if r["status"] == "failed":
            assert r["initial_std"] == FAILING and r["error"].startswith("LinAlgError")
            assert "Traceback" in r["traceback"] and r["mean_theta"] is None
        else:
            assert r["netfeat_version"] and r["mean_theta"] > 0 and len(r["series"]["theta"]) == 7
    # Resume runs only the failed trials again (they fail again; the ok ones are kept).
    out = sweep(cfg, out=tmp_path / "out", workers=1, progress=False)
    assert (out.skipped, out.ran, out.failed) == (2, 2, 2)
    # The report aggregates the ok trials and lists the failed ones.
    res = cli("--report", tmp_path / "out", "--no-figures")
    assert res.returncode == 0, res.stderr
    md = (tmp_path / "out" / "summary.md").read_text()
    assert "## Failed trials" in md and md.count("LinAlgError") == 2


@pytest.mark.slow
def test_out_folder_of_another_sweep_is_refused(tmp_path):
    out = tmp_path / "out"
    sweep(config({"method": ["uniform"]}, seeds=1), out=out, workers=1, progress=False)
    with pytest.raises(ConfigError, match="different sweep"):
        sweep(config({"method": ["uniform"]}, seeds=2), out=out, workers=1, progress=False)
    res = cli("--config", write(tmp_path / "b.toml", config({"method": ["greedy"]}, seeds=1)), "--out", out)
    assert res.returncode == 2 and len(res.stderr.splitlines()) == 1 and "different sweep" in res.stderr
    with ResultsTable(out) as t:
        assert [r["method"] for r in t.rows()] == ["uniform"]  # nothing mixed in
    (tmp_path / "junk").mkdir()
    sqlite3.connect(tmp_path / "junk" / RESULTS_FILE).execute("CREATE TABLE x (a)").connection.commit()
    with pytest.raises(ConfigError, match="not a netfeat sweep table"):
        sweep(config({"method": ["uniform"]}, seeds=1), out=tmp_path / "junk", workers=1, progress=False)


def test_api_argument_errors(tmp_path, monkeypatch):
    with pytest.raises(InputError, match="not both"):
        sweep(config(), client=object(), scheduler="tcp://127.0.0.1:1", out=tmp_path / "o")
    with pytest.raises(InputError, match="workers"):
        sweep(config(), workers=0, out=tmp_path / "o")
    monkeypatch.setitem(sys.modules, "distributed", None)  # as if dask were not installed
    with pytest.raises(InputError, match=r"netfeat\[distributed\]"):
        sweep(config(seeds=1), scheduler="tcp://127.0.0.1:1", out=tmp_path / "o", progress=False)


# --------------------------------------------------------------------------- same results everywhere


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    """The 12-trial grid run in a local pool of 2 spawned processes."""
    out = tmp_path_factory.mktemp("local") / "out"
    res = sweep(config(), out=out, workers=2, progress=False)
    assert (res.total, res.ran, res.failed) == (12, 12, 0)
    return out


@pytest.fixture(scope="module")
def dask_client():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl, \
            distributed.Client(cl) as client:
        yield client


@pytest.mark.slow
def test_local_dask_and_lone_trials_give_identical_metrics(local_sweep, dask_client, tmp_path):
    res = sweep(config(), client=dask_client, out=tmp_path / "dask", progress=False)
    assert (res.total, res.ran, res.failed) == (12, 12, 0)
    with ResultsTable(local_sweep) as t:
        local = by_id(t.rows())
    dask = by_id(res.rows())
    assert local.keys() == dask.keys()
    for tid in local:
        assert_same_metrics(local[tid], dask[tid])
    for tid in sorted(local)[:3]:  # a lone simulate() call, in this process
        sc = PaperScenario(**local[tid]["params"])
        assert trial_id(sc) == tid
        assert_same_metrics(local[tid], trial_metrics(simulate(sc)))
    # Resuming on Dask a sweep that is complete runs nothing.
    again = sweep(config(), client=dask_client, out=tmp_path / "dask", progress=False)
    assert (again.skipped, again.ran) == (12, 0)


@pytest.mark.slow
def test_report_summary_and_figures(local_sweep):
    from scipy import stats

    from netfeat.experiments.sweep.writer import write_report

    rep = write_report(local_sweep)
    assert rep.ok == 12 and rep.failed == 0
    for stem in ("estimation_error", "covariance_ratio", "connectivity_covariance", "histogram_pi", "by_method", "by_beta"):
        assert (local_sweep / "figures" / f"{stem}.png").stat().st_size > 0
    lines = (local_sweep / "summary.csv").read_text().splitlines()
    assert lines[0] == "method,beta,metric,n,mean,std,ci95_low,ci95_high"
    with ResultsTable(local_sweep) as t:
        vals = [r["mean_theta"] for r in t.rows() if r["method"] == "greedy" and r["beta"] == 1.0]
    row = next(line.split(",") for line in lines if line.startswith("greedy,1.0,mean_theta,"))
    m, s = np.mean(vals), np.std(vals, ddof=1)
    half = stats.t.ppf(0.975, 1) * s / np.sqrt(2)
    assert int(row[3]) == 2
    np.testing.assert_allclose([float(x) for x in row[4:]], [m, s, m - half, m + half], rtol=1e-12)
    md = (local_sweep / "summary.md").read_text()
    assert "## mean_theta" in md and "| greedy | 1.0 | 2 |" in md
    # pi is reported for leverage only
    assert "leverage,0.0,pi_std," in "\n".join(lines) and "uniform,0.0,pi_std," not in "\n".join(lines)


# --------------------------------------------------------------------------- kill -9 and resume


def _rows(path) -> int:
    try:
        con = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=5)
        try:
            return con.execute("SELECT count(*) FROM trials").fetchone()[0]
        finally:
            con.close()
    except sqlite3.OperationalError:  # not created yet
        return 0


@pytest.mark.slow
def test_kill_9_mid_sweep_then_resume_equals_an_uninterrupted_run(tmp_path):
    psutil = pytest.importorskip("psutil")
    cfg_dict = config({"method": ["leverage", "uniform"], "beta": [0.0, 1.0, 2.0]}, seeds=6, steps=10)  # 36 trials
    cfg = write(tmp_path / "sweep.toml", cfg_dict)
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "netfeat", "sweep", "--config", str(cfg), "--out", str(out),
                             "--workers", "2", "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while _rows(out / RESULTS_FILE) < 4:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the sweep wrote no rows in 60 s"
            time.sleep(0.01)
        workers = psutil.Process(proc.pid).children(recursive=True)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate()
    assert proc.returncode == -signal.SIGKILL
    # The pool's workers notice that their parent died and exit.
    gone, alive = psutil.wait_procs(workers, timeout=10)
    assert not alive
    con = sqlite3.connect(out / RESULTS_FILE)
    assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    n_before = con.execute("SELECT count(*) FROM trials").fetchone()[0]
    con.close()
    assert 4 <= n_before < 36
    res = cli("--config", cfg, "--out", out, "--workers", 2, "--no-progress")
    assert res.returncode == 0, res.stderr
    assert f"36 trials, {n_before} already done, ran {36 - n_before}, 0 failed" in res.stdout
    whole = sweep(cfg_dict, out=tmp_path / "whole", workers=1, progress=False)
    assert whole.ran == 36
    with ResultsTable(out) as a, ResultsTable(tmp_path / "whole") as b:
        resumed, uninterrupted = by_id(a.rows()), by_id(b.rows())
    assert resumed.keys() == uninterrupted.keys()
    for tid in resumed:
        assert resumed[tid]["status"] == "ok"
        assert_same_metrics(resumed[tid], uninterrupted[tid])


@pytest.mark.slow
def test_stored_pi_counts_keep_scores_beyond_the_last_bin():
    """A trial's pi_hist is the paper's 60 bins plus the count above 0.06: nothing is clipped."""
    r = simulate(PaperScenario(**TINY, method="leverage"))
    pi = np.concatenate(r.pi)
    h = trial_metrics(r)["pi_hist"]
    assert len(h) == len(HIST_BINS) and sum(h) == pi.size
    assert h[-1] == np.count_nonzero(pi > HIST_BINS[-1]) > 0  # 11 to 21 candidates: many pi_f above 0.06
    np.testing.assert_array_equal(h[:-1], np.histogram(pi[pi <= HIST_BINS[-1]], bins=HIST_BINS)[0])


def test_a_table_made_before_a_scenario_field_existed_is_read_and_resumed(tmp_path):
    """A table made before ``selector_options`` joined PaperScenario (its trials ran at the default) is still
    reported, reads the column as None, and a resume adds it and runs only the new trials."""
    out = tmp_path / "out"
    first = sweep(config({"method": ["uniform"]}, seeds=1), out=out, workers=1, progress=False)
    assert first.ran == 1
    conn = sqlite3.connect(out / RESULTS_FILE)
    conn.execute('ALTER TABLE trials DROP COLUMN "selector_options"')  # the table as an older netfeat made it
    conn.commit()
    conn.close()
    with ResultsTable(out) as t:
        (row,) = t.rows()
    assert row["selector_options"] is None and row["status"] == "ok"
    res = cli("--report", out, "--no-figures")
    assert res.returncode == 0, res.stderr
    resumed = sweep(config({"method": ["uniform"]}, seeds=1), out=out, workers=1, progress=False)
    assert (resumed.skipped, resumed.ran) == (1, 0)
    cols = {r[1] for r in sqlite3.connect(out / RESULTS_FILE).execute("PRAGMA table_info(trials)")}
    assert "selector_options" in cols
    # A column the sweep itself writes (not a scenario field) is still required.
    conn = sqlite3.connect(out / RESULTS_FILE)
    conn.execute('ALTER TABLE trials DROP COLUMN "mean_psi"')
    conn.commit()
    conn.close()
    with pytest.raises(ConfigError, match="lacks the column"):
        ResultsTable(out)

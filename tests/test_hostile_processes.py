"""Issue 11, cause 3 and the process promises: SIGTERM is Ctrl-C, no orphan workers, stale partials.

The run is a subprocess; every wait has a short timeout.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from netfeat.experiments.casestudy.run import OWNER_FILE, stale_partials

# Every test runs netfeat in a subprocess and signals it.
pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc (Linux)")]


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(d.name))
    return out


def _alive(pids) -> list[int]:
    alive = []
    for p in pids:
        try:
            state = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            alive.append(p)
    return alive


def _start_run(tmp_path):
    proc = subprocess.Popen([sys.executable, "-m", "netfeat", "run", "--quick", "--workers", "2", "--no-progress",
                             "--out", str(tmp_path / "runs")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        kids = [k for k in _children(proc.pid)
                if b"spawn_main" in Path(f"/proc/{k}/cmdline").read_bytes()]
        if len(kids) >= 2:
            time.sleep(1.0)  # let the workers reach their first job
            return proc, kids
        time.sleep(0.2)
    proc.kill()
    pytest.fail("the run did not start two workers in 30 s")


def _wait_gone(pids, seconds=10.0) -> list[int]:
    deadline = time.monotonic() + seconds
    while _alive(pids) and time.monotonic() < deadline:
        time.sleep(0.2)
    return _alive(pids)


def test_sigterm_is_ctrl_c_and_stops_the_workers(tmp_path):
    proc, workers = _start_run(tmp_path)
    proc.send_signal(signal.SIGTERM)
    try:
        out, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    left = _wait_gone(workers)
    for p in left:
        os.kill(p, signal.SIGKILL)
    assert proc.returncode == 130
    assert "netfeat: interrupted" in err and "Traceback" not in err
    assert not left
    assert not list((tmp_path / "runs").glob(".run-*.partial"))


def test_kill_9_leaves_no_orphan_workers(tmp_path):
    proc, workers = _start_run(tmp_path)
    proc.kill()
    proc.communicate(timeout=30)
    left = _wait_gone(workers)
    for p in left:
        os.kill(p, signal.SIGKILL)
    assert not left, f"workers {left} outlived their killed parent"


def test_stale_partial_is_removed_or_reported(tmp_path):
    runs = tmp_path / "runs"
    dead = runs / ".run-001.partial"
    dead.mkdir(parents=True)
    # A pid that is surely gone: a child that has exited and been reaped.
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait(timeout=30)
    (dead / OWNER_FILE).write_text(f"{child.pid}\n")
    unknown = runs / ".run-002.partial"
    unknown.mkdir()
    live = runs / ".run-003.partial"
    live.mkdir()
    (live / OWNER_FILE).write_text(f"{os.getpid()}\n")
    notes = stale_partials(runs)
    assert not dead.exists() and unknown.exists() and live.exists()
    assert len(notes) == 2 and "removed" in notes[0] and "interrupted run" in notes[1]


_SMALL_RUN = """
import os, signal, sys, time
from netfeat.experiments.casestudy import report
from netfeat.cli import main

def stall(folder, study):  # SIGTERM arrives while the run folder is being written
    (folder / "half-written.png").write_bytes(b"x")
    os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(20)

report.write_artifacts = stall
sys.exit(main(["run", "--config", sys.argv[1], "--no-progress", "--workers", "1", "--out", sys.argv[2]]))
"""


def test_sigterm_while_writing_removes_the_partial_folder(tmp_path):
    cfg = tmp_path / "small.toml"
    cfg.write_text("[scenario]\nrobots = 4\nhorizon = 4\nsteps = 6\nlandmarks = 60\nbudget = 3\n[run]\nseeds = 1\n")
    runs = tmp_path / "runs"
    r = subprocess.run([sys.executable, "-c", _SMALL_RUN, str(cfg), str(runs)], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 130, r.stderr
    assert "netfeat: interrupted" in r.stderr and "Traceback" not in r.stderr
    # neither a partial nor a complete-looking folder; the --out folder the run made, still empty, is
    # removed too (issue 29: the run claims its folder before the trials run, and unclaims it)
    assert not runs.exists()

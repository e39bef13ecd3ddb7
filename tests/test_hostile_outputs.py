"""Issue 11, outputs: only a regular file or a new path is written; OS errors on output are one line.

Each test names the cause of the issue it covers; each failed on the code before the fix
(a FIFO or device replaced with exit 0, a traceback, or exit 0 with the output lost).
"""

from __future__ import annotations

import os
import stat
import subprocess
import sys

import pytest

from netfeat._outputs import OutputError, check_output_file, check_output_folder
from netfeat.cli import main
from netfeat.errors import InputError

PY = [sys.executable, "-m", "netfeat"]


def _run(args, **kw):
    return subprocess.run(PY + args, capture_output=True, text=True, timeout=60, **kw)


@pytest.fixture
def small_problem(tmp_path):
    path = tmp_path / "p.npz"
    assert main(["problem", "random", "--robots", "2", "--horizon", "2", "--landmarks", "20", "-o", str(path)]) == 0
    return path


def _refused(capsys, argv, needle):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err and "Traceback" not in err


def test_fifo_is_not_replaced(tmp_path, capsys):  # cause 1
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    _refused(capsys, ["problem", "random", "-o", str(fifo)], "FIFO")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_device_is_not_replaced(tmp_path, capsys):  # cause 1: the /dev/full case, on a private node
    dev = tmp_path / "full"
    try:
        os.mknod(dev, stat.S_IFCHR | 0o666, os.makedev(1, 7))
    except (PermissionError, OSError):
        pytest.skip("creating a device node needs root")
    _refused(capsys, ["problem", "random", "-o", str(dev)], "character device")
    assert stat.S_ISCHR(os.lstat(dev).st_mode)


def test_symlink_is_not_followed_or_replaced(tmp_path, capsys):  # cause 1
    target = tmp_path / "target.npz"
    target.write_bytes(b"keep")
    link = tmp_path / "link.npz"
    link.symlink_to(target)
    _refused(capsys, ["problem", "random", "-o", str(link)], "symbolic link")
    assert link.is_symlink() and target.read_bytes() == b"keep"


@pytest.mark.parametrize("name, needle", [("", "empty"), ("adir", "directory"), ("nodir/x.npz", "does not exist")])
def test_bad_output_paths_are_one_line(tmp_path, capsys, name, needle):  # cause 4
    (tmp_path / "adir").mkdir()
    os.chdir(tmp_path)
    _refused(capsys, ["problem", "random", "-o", name], needle)


def test_unwritable_folder_is_refused_by_probe(tmp_path):  # cause 4: /proc/x.npz as root
    if os.path.isdir("/proc/self"):
        with pytest.raises(OutputError, match="not writable"):
            check_output_file("/proc/x.npz")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):
            pytest.skip("root writes to read-only folders")
        with pytest.raises(OutputError, match="not writable"):
            check_output_file(ro / "x.npz")
    finally:
        ro.chmod(0o700)


def test_out_under_a_file_is_refused_before_the_run(tmp_path, capsys):  # cause 4: --out afile/sub
    (tmp_path / "afile").write_text("x")
    _refused(capsys, ["run", "--quick", "--no-progress", "--out", str(tmp_path / "afile" / "sub")], "--out")
    with pytest.raises(InputError):
        check_output_folder(tmp_path / "afile")


def test_bench_json_path_checked_before_running(tmp_path, capsys):  # cause 4: bench --json nodir/b.json
    # The old code ran the whole benchmark (a minute) and then lost it; now it stops at once.
    _refused(capsys, ["bench", "--quick", "--only", "paper", "--json", str(tmp_path / "nodir" / "b.json")],
             "does not exist")


@pytest.mark.slow
def test_epipe_is_quiet(small_problem):  # cause 4: netfeat scores big.npz --json | head -c 1
    big = small_problem.parent / "big.npz"
    assert main(["problem", "random", "--robots", "3", "--horizon", "4", "--landmarks", "3000", "-o", str(big)]) == 0
    p = subprocess.Popen(PY + ["scores", str(big)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert p.stdout.read(1)
    p.stdout.close()  # the reader goes away with most of the table unread
    err = p.stderr.read().decode()
    assert p.wait(timeout=60) == 0 and err == ""


@pytest.mark.slow
def test_enospc_on_stdout_is_exit_2(small_problem):  # cause 4: > /dev/full
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full")
    with open("/dev/full", "w") as full:
        r = subprocess.run(PY + ["scores", str(small_problem)], stdout=full, stderr=subprocess.PIPE, text=True, timeout=60)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "No space left" in r.stderr


@pytest.mark.slow
def test_closed_stdout_is_an_error(small_problem):  # cause 4: >&-
    r = subprocess.run(PY + ["scores", str(small_problem)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                       text=True, timeout=60, pass_fds=(), preexec_fn=lambda: os.close(1))
    assert r.returncode == 2
    assert "standard output is closed" in r.stderr and "Traceback" not in r.stderr

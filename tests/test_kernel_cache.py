"""The kernels' disk cache: one per machine in the user's cache folder, and never a traceback when it is damaged,
unwritable or full (issue 29, item 9).  Each case runs in a fresh process with its own NUMBA_CACHE_DIR."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("numba")

SRC = Path(__file__).resolve().parents[1] / "src"
#: Warm every kernel, then check one result against numpy (a damaged cache must not give wrong numbers).
PROBE = ("import numpy as np; from netfeat import kernels; w = kernels.warm_up(); "
         "from netfeat.kernels import _compiled as c; H = np.zeros((3, 3)); "
         "c.scatter_group(H, np.arange(3, dtype=np.int64).reshape(1, 3), np.full((1, 3, 3), 2.0), False); "
         "assert (H == 2.0).all(); print(w['backend'], w['cached'])")


def _run(env_extra: dict[str, str], code: str = PROBE) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "NETFEAT_KERNELS")}
    env.update(env_extra, PYTHONPATH=str(SRC))
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)


def _files(folder: Path, suffix: str) -> list[Path]:
    return sorted(p for p in folder.rglob(f"*{suffix}") if p.is_file())


@pytest.fixture(scope="module")
def warm(tmp_path_factory):
    """A cache folder filled by one run (the kernels compiled once)."""
    folder = tmp_path_factory.mktemp("numba-cache")
    proc = _run({"NUMBA_CACHE_DIR": str(folder)})
    assert proc.returncode == 0 and proc.stdout.split() == ["numba", "True"], proc.stderr
    assert _files(folder, ".nbi") and _files(folder, ".nbc")
    return folder


@pytest.mark.slow
def test_the_cache_goes_to_the_user_cache_folder(tmp_path):
    proc = _run({"XDG_CACHE_HOME": str(tmp_path), "HOME": str(tmp_path / "home")})
    assert proc.returncode == 0, proc.stderr
    assert _files(tmp_path / "netfeat" / "numba", ".nbi")  # $XDG_CACHE_HOME/netfeat/numba


def _copy(src: Path, dst: Path) -> Path:
    import shutil

    shutil.copytree(src, dst)
    return dst


@pytest.mark.slow
@pytest.mark.parametrize("damage", ["garbage index", "empty data", "truncated data", "empty index"])
def test_a_damaged_cache_is_rebuilt(warm, tmp_path, damage):
    folder = _copy(warm, tmp_path / "cache")
    if damage == "garbage index":
        for p in _files(folder, ".nbi"):
            p.write_bytes(b"garbage\n")
    elif damage == "empty index":
        for p in _files(folder, ".nbi"):
            p.write_bytes(b"")
    else:
        for p in _files(folder, ".nbc"):
            data = p.read_bytes()
            p.write_bytes(b"" if damage == "empty data" else data[: len(data) // 2])
    proc = _run({"NUMBA_CACHE_DIR": str(folder)})
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    again = _run({"NUMBA_CACHE_DIR": str(folder)})  # the rebuilt cache loads cleanly
    assert again.returncode == 0 and again.stderr == "", again.stderr


@pytest.mark.slow
def test_an_unusable_cache_folder_compiles_without_a_cache(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    proc = _run({"NUMBA_CACHE_DIR": str(blocker / "cache")})
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    # numba falls back to its other cache locations (beside the source, where writable); the blocked one stays empty
    assert proc.stdout.split()[0] == "numba" and blocker.read_text() == "not a folder"


@pytest.mark.slow
def test_a_full_disk_names_the_file(tmp_path):
    code = ("import errno, numba.core.caching as cc\n"
            "def full(self, key, data):\n"
            "    raise OSError(errno.ENOSPC, 'No space left on device', self._index_path)\n"
            "cc.IndexDataCacheFile.save = full\n" + PROBE)
    proc = _run({"NUMBA_CACHE_DIR": str(tmp_path / "cache")}, code)
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    lines = [x for x in proc.stderr.splitlines() if x.startswith("netfeat: cannot write the compiled-kernel cache file")]
    assert lines and "No space left on device" in lines[0] and str(tmp_path / "cache") in lines[0]


def test_a_bogus_backend_is_refused_up_front(tmp_path, monkeypatch, capsys):
    """``netfeat sweep`` with NETFEAT_KERNELS=cuda: one line and exit 2 before any trial (and nothing written)."""
    from netfeat import kernels
    from netfeat.cli import main
    from netfeat.errors import InputError

    config = tmp_path / "sweep.toml"
    config.write_text('base = "paper"\nseeds = 1\n')
    monkeypatch.setenv("NETFEAT_KERNELS", "cuda")
    out = tmp_path / "sweep-out"
    assert main(["sweep", "--config", str(config), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "NETFEAT_KERNELS='cuda' is not a kernel backend" in err and "Traceback" not in err
    assert not out.exists()
    with pytest.raises(InputError, match="NETFEAT_KERNELS='cuda' is not a kernel backend"):
        kernels.check_backend()

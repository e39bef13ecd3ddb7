"""Issue 29, causes 1 and 2: a v3 problem file is read by one bounded, validated member reader.

* A loaded problem no longer maps its file: another program truncating the file in place
  (``cp`` over it) cannot kill the process with SIGBUS (``mmap=True`` maps on request).
* Every member's ``.npy`` header is checked against the bytes the zip says the member holds:
  negative, wrapping and compound shapes, and a header longer than its member, are refused.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest

import netfeat as nf
from netfeat._memory import MemoryRequestError
from netfeat.errors import ProblemFileError
from netfeat.features import BlockFactors
from netfeat.io import load_problem, save_problem
from netfeat.io._v3 import MAP_MIN_BYTES, read_members

SRC = str(Path(__file__).resolve().parents[1] / "src")


def _factored_problem(m: int = 1000, s: int = 150, n: int = 300) -> nf.Problem:
    """``m`` rank-one features of support ``s``: the factor member holds m s floats (1.2 MB here)."""
    rng = np.random.default_rng(0)
    index = np.concatenate([np.sort(rng.choice(n, s, replace=False)) for _ in range(m)])
    ptr = np.arange(m + 1, dtype=np.int64) * s
    fac = BlockFactors(np.ones(m, dtype=np.int64), ptr.copy(), rng.standard_normal(m * s),
                       np.zeros(m + 1, dtype=np.int64), np.zeros(0))
    return nf.Problem(np.eye(n), nf.FeatureSet.from_factors(n, ptr, index, fac))


_TRUNCATE = textwrap.dedent("""
    import os, sys
    import numpy as np
    from netfeat.io import load_problem
    path = sys.argv[1]
    p = load_problem(path)
    os.truncate(path, 1000)  # another program cuts the file in place while the problem lives
    fac = p.features.factors
    print(float(np.sum(fac.data)), float(np.sum(p.features.index)))
""")


def test_truncating_a_loaded_v3_file_cannot_kill_the_process(tmp_path):
    path = save_problem(tmp_path / "f.npz", _factored_problem(), version=3)
    sizes = {i.filename: i.file_size for i in zipfile.ZipFile(path).infolist()}
    assert sizes["feature_factor.npy"] >= MAP_MIN_BYTES  # the member the loader used to map
    want = load_problem(path)
    r = subprocess.run([sys.executable, "-c", _TRUNCATE, str(path)], capture_output=True, text=True,
                       env={**os.environ, "PYTHONPATH": SRC}, timeout=120)
    assert r.returncode == 0, (r.returncode, r.stderr[-500:])  # -7 (SIGBUS) before
    total, idx = map(float, r.stdout.split())
    assert total == float(np.sum(want.features.factors.data)) and idx == float(np.sum(want.features.index))


def test_mapping_is_on_request_only(tmp_path):
    path = save_problem(tmp_path / "f.npz", _factored_problem(), version=3)
    assert not any(isinstance(v, np.memmap) for v in read_members(path).values())
    mapped = read_members(path, mmap=True)
    assert isinstance(mapped["feature_factor"], np.memmap)
    q = load_problem(path, mmap=True)
    assert np.array_equal(q.features.factors.data, load_problem(path).features.factors.data)


# --- crafted headers (cause 2) -------------------------------------------------------------------

def _npy(arr: np.ndarray, header: dict | None = None) -> bytes:
    """``arr`` as .npy bytes, its header dict replaced by ``header`` where given (data unchanged)."""
    h = dict(np.lib.format.header_data_from_array_1_0(arr), **(header or {}))
    text = "{" + "".join(f"'{k}': {h[k]!r}, " for k in ("descr", "fortran_order", "shape")) + "}"
    pad = 64 - (10 + len(text) + 1) % 64
    raw = (text + " " * pad + "\n").encode("latin1")
    return b"\x93NUMPY\x01\x00" + len(raw).to_bytes(2, "little") + raw + np.ascontiguousarray(arr).tobytes()


def _craft(src: Path, dst: Path, key: str, header: dict, cut: int = 0) -> Path:
    """``src`` rewritten with member ``key``'s header replaced and its last ``cut`` bytes left out
    (stored members, as np.savez writes)."""
    members = {k: np.array(v) for k, v in read_members(src).items()}
    with zipfile.ZipFile(dst, "w", zipfile.ZIP_STORED) as z:
        for k, v in members.items():
            raw = _npy(v, header if k == key else None)
            z.writestr(f"{k}.npy", raw[:len(raw) - cut] if k == key else raw)
    return dst


@pytest.fixture(scope="module")
def v3_file(tmp_path_factory):
    p = nf.random_problem(robots=2, horizon=3, landmarks=15, rng=0)
    return save_problem(tmp_path_factory.mktemp("v3") / "ok.npz", p, version=3)


_HEADERS = [
    ("feature_factor", lambda a: {"shape": (-len(a),)}, "negative shape"),
    ("feature_factor", lambda a: {"shape": (2**32, 2**32)}, "needs 128 EiB"),  # wraps to 0 in int64
    ("feature_factor", lambda a: {"shape": (2**31, 2**31, 4)}, "needs 128 EiB"),
    ("feature_factor", lambda a: {"descr": [("", "<f8", (2,))], "shape": (len(a) // 2,)}, "compound dtype"),
    ("feature_factor", lambda a: {"descr": ("<f8", (2,)), "shape": (len(a) // 2,)}, "compound dtype"),
    ("feature_factor", lambda a: {"shape": (len(a) + 16,)}, "header declares"),  # read the next member's bytes
    ("feature_ptr", lambda a: {"shape": (len(a) + 1,)}, "header declares"),
    ("prior", lambda a: {"shape": (a.shape[0], a.shape[1] + 1)}, "header declares"),
    ("feature_factor", lambda a: {"shape": (len(a) - 1,)}, "header declares"),  # shorter than its member
]


@pytest.mark.parametrize("key,change,match", _HEADERS)
def test_crafted_v3_headers_are_refused(v3_file, tmp_path, key, change, match):
    arr = np.array(read_members(v3_file)[key])
    bad = _craft(v3_file, tmp_path / "bad.npz", key, change(arr))
    with pytest.raises((ProblemFileError, MemoryRequestError), match=match):
        load_problem(bad)


@pytest.mark.parametrize("key", ["feature_factor", "prior", "landmarks", "format_version"])
def test_member_shorter_than_its_header_is_refused(v3_file, tmp_path, key):  # read the next member's bytes before
    bad = _craft(v3_file, tmp_path / "short.npz", key, {}, cut=8)
    # format_version is read by the zip reader (before the version is known), which refuses it too
    with pytest.raises(ProblemFileError, match="header declares" if key != "format_version" else "unreadable"):
        load_problem(bad)


def test_crafting_an_unchanged_header_still_loads(v3_file, tmp_path):  # the helper itself writes valid files
    ok = _craft(v3_file, tmp_path / "same.npz", "feature_factor", {})
    assert np.array_equal(load_problem(ok).features.factors.data, load_problem(v3_file).features.factors.data)


@pytest.mark.slow
def test_short_member_is_exit_2_not_nan_in_a_subprocess(v3_file, tmp_path):
    bad = _craft(v3_file, tmp_path / "bad.npz", "feature_factor", {}, cut=8)
    r = subprocess.run([sys.executable, "-m", "netfeat", "scores", str(bad)], capture_output=True, text=True,
                       env={**os.environ, "PYTHONPATH": SRC}, timeout=120)
    assert r.returncode == 2 and "nan" not in r.stdout
    assert r.stderr.count("\n") == 1 and "header declares" in r.stderr


@pytest.mark.parametrize("shape", [(2**32, 2**32), (2**62, 4), (-1, -5)])
def test_member_reader_counts_bytes_without_wrapping(v3_file, tmp_path, shape):
    """The reader itself (behind the memory check of load_problem): (2**32)**2 * 8 is 0 in int64."""
    bad = _craft(v3_file, tmp_path / "wrap.npz", "feature_factor", {"shape": shape})
    with pytest.raises(ProblemFileError, match="header declares|negative shape"):
        read_members(bad)

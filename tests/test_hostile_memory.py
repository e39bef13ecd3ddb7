"""Issue 11, cause 2 (sizes beyond the machine) and cause 7 (--range): refused up front, with figures."""

from __future__ import annotations

import io
import tracemalloc
import zipfile

import numpy as np
import pytest

from netfeat._memory import MemoryRequestError, available_bytes, format_bytes, npz_array_bytes
from netfeat.cli import main
from netfeat.errors import ConfigError, InputError
from netfeat.experiments.sweep_config import sweep_from_dict
from netfeat.io import load_problem
from netfeat.scenarios import random_scene


def _huge_npz(path, shape=(10**6, 10**6)):
    """An npz whose 'prior' header declares ``shape`` float64 but holds 64 bytes."""
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False, "shape": shape})
    buf.write(b"\0" * 64)
    ver = io.BytesIO()
    np.save(ver, np.int64(1))
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("format_version.npy", ver.getvalue())
        z.writestr("prior.npy", buf.getvalue())


def test_format_bytes():
    assert format_bytes(26.8 * 2**30) == "26.8 GiB"
    assert format_bytes(8 * 10**12) == "7.28 TiB"


def test_npz_header_declared_size_read_without_loading(tmp_path):
    _huge_npz(tmp_path / "h.npz")
    tracemalloc.start()
    sizes = npz_array_bytes(tmp_path / "h.npz")
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert sizes["prior"] == 8 * 10**12 and sizes["format_version"] == 8
    assert peak < 2**20


def test_npz_declaring_7_tib_is_refused(tmp_path, capsys):
    _huge_npz(tmp_path / "h.npz")
    with pytest.raises(MemoryRequestError, match=r"needs 7\.28 TiB; this machine has .* available"):
        load_problem(tmp_path / "h.npz")
    assert main(["scores", str(tmp_path / "h.npz")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "7.28 TiB" in err


def test_random_scene_too_large_is_refused_before_allocating(capsys):
    tracemalloc.start()
    with pytest.raises(MemoryRequestError, match=r"needs .* GiB; this machine has"):
        random_scene(20000, 5, 50, 0)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 2**24  # nothing of the 46.9 GiB was attempted
    assert isinstance(MemoryRequestError("x"), InputError)
    assert main(["problem", "random", "--robots", "20000", "-o", "unused.npz"]) == 2
    assert "Lower --robots or --horizon" in capsys.readouterr().err


def test_machine_sized_request_passes():
    assert available_bytes() > 2**20
    random_scene(2, 2, 5, 0)  # small requests are not refused


def test_sweep_with_1e8_seeds_is_refused():
    with pytest.raises(MemoryRequestError, match="100000000 trials"):
        sweep_from_dict({"seeds": 100_000_000})


@pytest.mark.parametrize("value", ["nan", "inf", "-5", "0"])
def test_range_must_be_finite_and_positive(tmp_path, capsys, value):  # cause 7
    assert main(["problem", "random", "--range", value, "-o", str(tmp_path / "r.npz")]) == 2
    err = capsys.readouterr().err
    assert "max_range" in err and err.count("\n") == 1
    assert not (tmp_path / "r.npz").exists()


def test_seeds_must_fit_sqlite_integer():  # cause 6
    with pytest.raises(ConfigError, match="2\\*\\*63 - 1"):
        sweep_from_dict({"seeds": 2, "scenario": {"seed": 2**63 - 1}})
    sweep_from_dict({"seeds": 1, "scenario": {"seed": 2**63 - 1}})  # the largest seed itself fits

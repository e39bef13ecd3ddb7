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
from netfeat.experiments.sweep.config import sweep_from_dict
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


# --- estimates that count every array of a request; bounded hops and plans ----------------------

import netfeat._memory as memory  # noqa: E402
from netfeat import Problem, leverage_scores  # noqa: E402
from netfeat.scenarios import random_problem  # noqa: E402


@pytest.mark.parametrize("k", [10**9, 10**30])
def test_huge_sketch_size_is_refused_up_front(k, tmp_path, capsys):
    p = random_problem(robots=2, horizon=3, landmarks=30, rng=0)
    tracemalloc.start()
    with pytest.raises(MemoryRequestError, match=rf"sketch with k = {k} probes on n = {p.n} states .* needs"):
        leverage_scores(p, solver="sketch", sketch_size=k)
    assert tracemalloc.get_traced_memory()[1] < 2**24
    tracemalloc.stop()
    from netfeat.io import save_problem

    save_problem(tmp_path / "p.npz", p)
    assert main(["scores", str(tmp_path / "p.npz"), "--solver", "sketch", "--sketch-size", str(k)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--sketch-size" in err and "robots" not in err


def test_dense_solver_counts_both_dense_copies_of_a_sparse_problem(monkeypatch):
    import scipy.sparse as sp

    p = random_problem(robots=2, horizon=3, landmarks=30, rng=0)
    sparse = Problem(sp.csr_matrix(p.prior), p.features)
    one = 8 * p.n * p.n
    monkeypatch.setattr(memory, "available_bytes", lambda: int(1.5 * one))
    leverage_scores(p, solver="dense")  # a dense problem: one (n, n) copy fits
    with pytest.raises(MemoryRequestError, match=r"2 dense .* copies of H\(Theta\) and the sparse prior"):
        leverage_scores(sparse, solver="dense")
    monkeypatch.setattr(memory, "available_bytes", lambda: int(2.5 * one))
    leverage_scores(sparse, solver="dense")


def test_random_scene_counts_its_landmarks_visibility_and_blocks(capsys):
    with pytest.raises(MemoryRequestError, match=r"200000000 landmarks .* kB per landmark\) needs .*TiB"):
        random_scene(3, 5, 200_000_000, 0)
    assert main(["problem", "random", "--landmarks", "200000000", "-o", "unused.npz"]) == 2
    assert "Lower --landmarks" in capsys.readouterr().err


def test_landmark_estimate_is_within_a_factor_of_the_measured_peak():
    """The pilot estimate against tracemalloc's peak of building the problem (20,000 landmarks)."""
    import netfeat.scenarios.random as R

    seen = {}
    real = R._check_memory

    def spy(N, M, L, per=0.0):
        seen[L] = per
        return real(N, M, L, per)

    R._check_memory = spy
    try:
        tracemalloc.start()
        random_scene(3, 5, 20_000, 0).build_problem()
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    finally:
        R._check_memory = real
    est = 20_000 * seen[20_000]
    assert 0.5 * peak < est < 2.5 * peak, (est, peak)


def test_hops_beyond_the_team_are_refused(tmp_path, capsys):
    from netfeat.scenarios.paper import PaperScenario

    with pytest.raises(ConfigError, match=r"'hops' parameter must be an int in the range \[1, 10\]"):
        PaperScenario(hops=2**63)
    assert PaperScenario(hops=10).hops == 10
    from netfeat.io import save_problem

    f = tmp_path / "p.npz"
    save_problem(f, random_problem(robots=3, horizon=3, landmarks=40, rng=0))
    assert main(["select", str(f), "--method", "decentralized-leverage", "--budget", "2", "--hops", str(2**63)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "[1, 3]" in err and "diameter" in err


@pytest.mark.slow
def test_run_with_1e8_seeds_or_1e6_betas_is_refused_before_planning(tmp_path, capsys):
    from netfeat.experiments.casestudy.config import config_from_dict
    from netfeat.experiments.casestudy.run import check_plan_fits, planned_trials_bound

    tracemalloc.start()
    with pytest.raises(MemoryRequestError, match=r"A run of up to \d+ trials"):
        check_plan_fits(config_from_dict({"run": {"betas": [float(b) for b in range(1_000_000)]}}))
    assert main(["run", "--quick", "--seeds", "100000000", "--out", str(tmp_path / "runs"), "--no-progress"]) == 2
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 2**28  # the betas themselves (about 40 MB), never the 3 million trials
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--seeds" in err and not (tmp_path / "runs").exists()
    small = config_from_dict({"run": {"seeds": 2}})
    assert planned_trials_bound(small) >= len(small.trials()) + len(small.world_trials())


def test_deeply_nested_config_is_one_line(tmp_path, capsys):
    f = tmp_path / "deep.toml"
    f.write_text("[run]\nbetas = " + "[" * 3000 + "]" * 3000 + "\n")
    assert main(["run", "--config", str(f), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "too deeply" in err
    f.write_text("[run]\nmethods = [[1]]\n")
    assert main(["run", "--config", str(f), "--out", str(tmp_path / "r")]) == 2
    assert "Unknown method" in capsys.readouterr().err


def test_check_fits_reuses_a_recent_reading_only_far_below_it(monkeypatch):
    """A request under RECENT_READING_SHARE of a reading of a moment ago is not read again; a larger
    one, a stale reading or another reader (as a monkeypatched one) reads afresh."""
    reads = []

    def reader():
        reads.append(1)
        return 1000

    monkeypatch.setattr(memory, "available_bytes", reader)
    memory.check_fits(10, "a")
    memory.check_fits(memory.RECENT_READING_SHARE * 1000, "b")
    assert len(reads) == 1
    with pytest.raises(MemoryRequestError, match="c needs 1001 B; this machine has 1000 B"):
        memory.check_fits(1001, "c")
    assert len(reads) == 2
    memory.check_fits(300, "d")  # above the share: read again
    assert len(reads) == 3
    monkeypatch.setattr(memory, "RECENT_READING_S", 0.0)
    memory.check_fits(10, "e")
    assert len(reads) == 4
    monkeypatch.setattr(memory, "RECENT_READING_S", 1.0)
    monkeypatch.setattr(memory, "available_bytes", lambda: 5)
    with pytest.raises(MemoryRequestError):
        memory.check_fits(10, "f")

"""The full ``netfeat bench`` (not ``--quick``), every section and its large size, at a size the suite affords.

``netfeat bench`` without ``--quick`` once ended in a traceback at its large section (a sparse
prior has no ``nbytes`` under scipy 1.17) that the quick run, which skips that section, never
reached.  These tests run the full run's code paths on :data:`netfeat.bench.scenes.TEST_SIZES`.
"""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest
import scipy.sparse as sp

from netfeat.bench.cli import SECTIONS, compute_benchmark, main, matrix_bytes
from netfeat.bench.result import BenchResult
from netfeat.bench.scenes import TEST_SIZES


def test_matrix_bytes_counts_sparse_storage():
    a = np.arange(12.0).reshape(3, 4)
    assert matrix_bytes(a) == 96
    csr = sp.csr_matrix(np.array([[1.0, 0, 2], [0, 0, 3]]))
    # 3 float64 values + 3 int32 column indices + 3 int32 row pointers
    assert matrix_bytes(csr) == csr.data.nbytes + csr.indices.nbytes + csr.indptr.nbytes == 3 * 8 + 3 * 4 + 3 * 4
    coo = csr.tocoo()
    assert matrix_bytes(coo) == 3 * 8 + 2 * 3 * coo.row.itemsize
    lil = csr.tolil()
    assert matrix_bytes(lil) == matrix_bytes(csr)


@pytest.mark.slow
def test_full_bench_runs_every_section(tmp_path):
    """compute_benchmark(quick=False) with the large section, at TEST_SIZES: every section ends and is written."""
    result = compute_benchmark(quick=False, seed=1, sizes=TEST_SIZES)
    assert result.ok
    assert result.large is not None and result.large.problem_bytes > 0
    assert set(result.scenes) >= {"paper-62", "paper-2500", "paper-2500-wide", "large-25000"}
    assert result.scenes["large-25000"].m == TEST_SIZES.large_m
    assert result.find("b", "large-25000") is not None
    assert result.find("e", "paper-2500", TEST_SIZES.budgets[1]).same_picks_as_greedy
    assert result.naive is not None and result.naive.ok and result.naive.k_big == TEST_SIZES.naive_k[2]
    assert result.casestudy is not None and set(result.casestudy) == {"leverage", "uniform", "greedy"}
    assert result.estimators is not None and (result.estimators.skipped or result.estimators.steps
                                              == TEST_SIZES.estimator_steps)
    assert result.streams is not None
    assert result.size_scans is not None and [p.m for p in result.size_scans.vs_m] == list(TEST_SIZES.scan_m)
    assert result.floors is not None and result.floors.rows
    from netfeat.bench import cli

    path = tmp_path / "bench.json"
    cli.write_json(result, str(path))
    again = BenchResult.from_dict(json.loads(path.read_text()))
    assert [r.op for r in again.rows] == [r.op for r in result.rows]
    assert {t.target for t in again.targets if t.measured is not None} >= {"b@large", "b@large/mem"}
    assert SECTIONS[-1] == "floors" and "streams" in SECTIONS
    data = json.loads(path.read_text())
    if "skipped" not in data["estimators"]:
        _check_estimators_json(data["estimators"])
        assert {t.target for t in again.targets if t.measured is not None} >= {"fixed-lag@100", "kitti/leverage",
                                                                                  "kitti/fixed-lag", "euroc/vio-isam2"}
    if "skipped" not in data["streams"]:
        _check_streams_json(data["streams"])
    assert again.streams == data["streams"] and again.estimators.by_steps == result.estimators.by_steps  # read back


def _positive(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x > 0


def _check_estimators_json(est: dict) -> None:
    """``estimators.by_steps.<steps>.<world>.<estimator>``: every estimator at both lengths, positive finite times;
    the older flat rows are still there."""
    assert est["steps"] == TEST_SIZES.estimator_steps and {"linear", "nonlinear"} <= set(est)
    assert _positive(est["nonlinear"]["isam2_ms"]) and _positive(est["nonlinear"]["filter_ms"])
    short, long = str(TEST_SIZES.estimator_steps), str(TEST_SIZES.estimator_long_steps)
    assert set(est["by_steps"]) == {short, long} and set(est["by_steps"][long]) == {"nonlinear"}
    for steps, worlds in est["by_steps"].items():
        for world, per in worlds.items():
            assert set(per) == {"filter", "isam2", "fixed-lag"}, (steps, world)
            for name, t in per.items():
                assert all(_positive(t[k]) for k in ("ms_mean", "ms_median", "ms_last_quarter", "step_ms", "ratio_to_filter"))
                assert (t["meets_aim"] is None) == (name == "filter")
                assert (t["iterations_mean"] is None) == (name == "filter")
            assert per["filter"]["ratio_to_filter"] == 1.0


def _check_streams_json(streams: dict) -> None:
    """``streams.<stream>.<method>.selection_ms_per_frame`` and ``streams.<stream>.estimators.<estimator>.ms_per_frame``,
    median and p95, positive and finite."""
    assert set(streams) == {"kitti", "euroc"}
    frames = dict(TEST_SIZES.stream_frames)
    expected = {"kitti": {"stereo-isam2", "stereo-fixed-lag"}, "euroc": {"vio-isam2", "vio-fixed-lag"}}
    for name, s in streams.items():
        assert s["frames"] == frames[name] and _positive(s["wall_s"])
        for m in ("leverage", "lazy-greedy", "uniform"):
            for key in ("selection_ms_per_frame", "planning_ms_per_frame", "selection_cpu_ms_per_frame"):
                v = s[m][key]
                assert _positive(v["median"]) and _positive(v["p95"]) and v["p95"] >= v["median"], (name, m, key)
        assert set(s["estimators"]) == expected[name]
        for e, v in s["estimators"].items():
            for key in ("ms_per_frame", "cpu_ms_per_frame"):
                assert _positive(v[key]["median"]) and v[key]["p95"] >= v[key]["median"], (name, e, key)
    kitti = streams["kitti"]["estimators"]
    assert all(_positive(v["ate_m"]) and v["ate_m"] < 1.0 for v in kitti.values())  # 4 frames, 3 m: well tracked
    assert all(not v["failed"] and _positive(v["ate_m"]) for v in streams["euroc"]["estimators"].values())


@pytest.mark.slow
def test_scaling_figure_goes_into_its_output_folder(tmp_path, monkeypatch):
    """``netfeat bench --scaling`` writes netfeat-scaling.png into --out, nothing into the working directory."""
    import netfeat.bench.scaling as scaling

    real = scaling.run_scaling
    monkeypatch.setattr(scaling, "run_scaling", lambda sizes, **kw: real(sizes, methods=("sparse",), **kw))  # one method
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    out = tmp_path / "bench-out"
    assert main(["--scaling", "--scaling-sizes", "2,3", "--out", str(out), "--json", str(tmp_path / "s.json")]) == 0
    assert (out / "netfeat-scaling.png").stat().st_size > 0
    assert os.listdir(cwd) == []
    assert json.loads((tmp_path / "s.json").read_text())["settings"]["sizes"] == [2, 3]

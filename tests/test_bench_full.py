"""The full ``netfeat bench`` (not ``--quick``), every section and its large size, at a size the suite affords.

``netfeat bench`` without ``--quick`` once ended in a traceback at its large section (a sparse
prior has no ``nbytes`` under scipy 1.17) that the quick run, which skips that section, never
reached.  These tests run the full run's code paths on :data:`netfeat.bench.scenes.TEST_SIZES`.
"""

from __future__ import annotations

import json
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
    assert result.size_scans is not None and [p.m for p in result.size_scans.vs_m] == list(TEST_SIZES.scan_m)
    assert result.floors is not None and result.floors.rows
    from netfeat.bench import cli

    path = tmp_path / "bench.json"
    cli.write_json(result, str(path))
    again = BenchResult.from_dict(json.loads(path.read_text()))
    assert [r.op for r in again.rows] == [r.op for r in result.rows]
    assert {t.target for t in again.targets if t.measured is not None} >= {"b@large", "b@large/mem"}
    assert SECTIONS[-1] == "floors"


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

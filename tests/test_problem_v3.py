"""netfeat-problem-v3 files: low-rank factors of the blocks, members read (or mapped on request); v1 and v2 still load."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

import netfeat as nf
import reference
from netfeat import InputError
from netfeat.errors import ProblemFileError
from netfeat.io import FACTOR_FORMAT_VERSION, load_problem, save_problem
from netfeat.io._v3 import read_members


@pytest.fixture(scope="module")
def scene_problem():
    return nf.random_problem(robots=4, horizon=5, landmarks=80, rng=1)


@pytest.mark.parametrize("sparse", [False, True])
def test_round_trip_equals_the_problem(scene_problem, sparse, tmp_path):
    p = scene_problem
    if sparse:
        p = nf.Problem(sp.csr_matrix(p.prior), p.features, dynamics=p.dynamics, network=p.network, scene=p.scene)
    save_problem(tmp_path / "v1.npz", p)
    path = save_problem(tmp_path / "v3.npz", p, version=3)
    assert path.stat().st_size < (tmp_path / "v1.npz").stat().st_size  # vision blocks have rank 2 n_f - 3 < 3 n_f
    members = read_members(path)
    assert int(members["format_version"]) == FACTOR_FORMAT_VERSION
    rows = members["feature_factor_rows"]
    assert np.all((rows >= 0) & (rows < p.features.sizes))  # every vision block factored
    assert np.mean(rows == 2 * p.features.sizes // 3 - 3) > 0.9  # at its rank 2 n_f - 3 (up to rounding)
    q = load_problem(path)
    assert q.is_sparse == p.is_sparse
    assert np.array_equal(q.features.ptr, p.features.ptr) and np.array_equal(q.features.index, p.features.index)
    assert np.array_equal(q.features.ids, p.features.ids)
    scale = np.abs(p.features.block).max()
    assert np.abs(q.features.block - p.features.block).max() <= 1e-12 * scale
    for f in range(q.m):
        B = q.features.block_of(f)
        assert np.array_equal(B, B.T)
    for k, v in p.scene.items():
        assert np.array_equal(np.asarray(q.scene[k]), np.asarray(v)), k
    np.testing.assert_allclose(nf.leverage_scores(q).r, nf.leverage_scores(p).r, rtol=1e-10)
    dense = (q.prior.toarray() if q.is_sparse else q.prior)
    assert np.array_equal(dense, p.prior.toarray() if p.is_sparse else p.prior)


def test_full_rank_and_indefinite_blocks_are_stored_whole(tmp_path):
    p = reference.synthetic_problem(np.random.default_rng(7), n=18, m=9)
    fs = p.features
    s0 = fs.sizes[0]
    full = fs.block.copy()
    full[:s0 * s0] += np.eye(s0).ravel()  # block 0 of full rank: no smaller factor
    p = p.with_features(nf.FeatureSet(fs.n, fs.ptr, fs.index, fs.block_ptr, full))
    q = load_problem(save_problem(tmp_path / "a.npz", p, version=3))
    rows = read_members(tmp_path / "a.npz")["feature_factor_rows"]
    assert rows[0] == -1 and (rows[1:] >= 0).all()
    assert np.abs(q.features.block - p.features.block).max() <= 1e-12 * np.abs(p.features.block).max()
    assert np.array_equal(q.features.block[:s0 * s0], full[:s0 * s0])  # stored whole: bitwise
    bad = fs.block.copy()
    bad[:s0 * s0] = -np.eye(s0).ravel()  # an indefinite block
    badp = p.with_features(nf.FeatureSet(fs.n, fs.ptr, fs.index, fs.block_ptr, bad, validate=False))
    path = save_problem(tmp_path / "bad.npz", badp, version=3)
    assert read_members(path)["feature_factor_rows"][0] == -1  # no factor reproduces it
    with pytest.raises(ProblemFileError, match="Feature 0: its block is indefinite"):
        load_problem(path)


def test_large_members_are_memory_mapped(tmp_path):
    p = nf.random_problem(robots=6, horizon=8, landmarks=400, rng=0)
    path = save_problem(tmp_path / "big.npz", p, version=3)
    m = read_members(path, mmap=True)
    big = [k for k, v in m.items() if v.nbytes >= 1 << 20]
    assert big and all(isinstance(m[k], np.memmap) for k in big)
    assert not isinstance(m["format_version"], np.memmap)


def test_corrupt_v3_files_are_refused(scene_problem, tmp_path):
    path = save_problem(tmp_path / "ok.npz", scene_problem, version=3)
    arrays = {k: np.array(v) for k, v in read_members(path).items()}
    np.savez_compressed(tmp_path / "z.npz", **arrays)
    with pytest.raises(ProblemFileError, match="compressed"):
        load_problem(tmp_path / "z.npz")
    broken = dict(arrays, feature_factor_ptr=arrays["feature_factor_ptr"] + 1)
    np.savez(tmp_path / "b.npz", **broken)
    with pytest.raises(ProblemFileError, match="feature_factor_ptr"):
        load_problem(tmp_path / "b.npz")
    data = path.read_bytes()
    (tmp_path / "t.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(ProblemFileError):
        load_problem(tmp_path / "t.npz")
    with pytest.raises(InputError, match="Unknown problem-file version 4"):
        save_problem(tmp_path / "x.npz", scene_problem, version=4)

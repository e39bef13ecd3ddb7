"""Features stored as low-rank factors ``H^f = G_f^T G_f``: blocks built only on request, the sketch
straight from the factors (against a dense brute force), and the loader's checks of v3 files."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest
import scipy.linalg
import scipy.sparse as sp
from hypothesis import given, settings, strategies as st

import netfeat as nf
import netfeat.io.problem_files as nio
import netfeat.validation as validation
import reference
from netfeat import InputError
from netfeat.errors import ProblemFileError
from netfeat.features import BlockFactors, factor_blocks
from netfeat.io import load_problem, save_problem
from netfeat.sparse import sketch_traces


def _factored(p: nf.Problem, probability=None) -> nf.Problem:
    """``p`` with its features as factors (as a v3 file holds them), and optional probabilities."""
    fs = p.features
    fac = factor_blocks(fs.sizes, fs.block_ptr, fs.block)
    return p.with_features(nf.FeatureSet.from_factors(fs.n, fs.ptr, fs.index, fac, ids=fs.ids, probability=probability))


@pytest.fixture(scope="module")
def scene():
    p = nf.random_problem(robots=4, horizon=4, landmarks=60, rng=3)
    return nf.Problem(sp.csr_matrix(p.prior), p.features, dynamics=sp.csr_matrix(p.dynamics), network=sp.csr_matrix(p.network),
                      scene=p.scene)


def _brute_sketch(p: nf.Problem, k: int, seed: int) -> np.ndarray:
    """The sketched scores from dense matrices: ``L`` the Cholesky factor of ``H(Theta)`` in the band order,
    ``W^T = L^-T Q^T``, ``r_f = p_f Tr(W H_tilde W^T) / sum p + Tr(W_S p_f H^f W_S^T)`` with each ``H^f``
    dense from its factor."""
    o = p.ordering
    fac, fs = p.features.factors, p.features
    Hfs = []
    for f in range(p.m):
        S, s, r = fs.support(f), int(fs.sizes[f]), int(fac.rows[f])
        B = fac.whole[fac.whole_ptr[f]:fac.whole_ptr[f + 1]].reshape(s, s) if r < 0 else \
            (lambda G: G.T @ G)(fac.data[fac.ptr[f]:fac.ptr[f + 1]].reshape(r, s))
        H = np.zeros((p.n, p.n))
        H[np.ix_(S, S)] = B * fs.weights[f]
        Hfs.append(H)
    prior = p.dense_prior
    H = prior + sum(Hfs)
    L = np.linalg.cholesky(H[np.ix_(o.perm, o.perm)])
    Qt = np.random.default_rng(seed).standard_normal((p.n, k)) / np.sqrt(k)
    WT = scipy.linalg.solve_triangular(L.T, Qt[o.perm], lower=False)[o.inv]
    shared = np.trace(WT.T @ prior @ WT) * fs.weights / fs.weights.sum()
    return shared + np.array([np.trace(WT.T @ Hf @ WT) for Hf in Hfs])


@pytest.mark.parametrize("probability", [False, True])
def test_sketch_from_factors_equals_a_dense_brute_force(scene, probability):
    prob = np.random.default_rng(0).uniform(0.3, 1.0, scene.m) if probability else None
    q = _factored(scene, prob)
    r = nf.leverage_scores(q, solver="sketch", sketch_size=24, rng=7).r
    assert not q.features.has_blocks  # assembly and traces came from the factors
    np.testing.assert_allclose(r, _brute_sketch(q, 24, 7), rtol=1e-10)


def test_sketch_from_factors_equals_the_block_path_to_rounding(scene):
    """Same seed: the same factor of H(Theta) (its assembly is bitwise the block path's), traces
    ``||G W_S^T||^2`` against ``sum((B W_S^T) * W_S^T)``: equal to 1e-12, not bitwise."""
    q = _factored(scene)
    blocks = q.with_features(nf.FeatureSet(q.n, q.features.ptr, q.features.index, q.features.block_ptr,
                                           q.features.block, ids=q.features.ids))
    from netfeat.sparse import assemble

    a = assemble(sp.csr_matrix(q.prior), _factored(scene).features, q.ordering)
    b = assemble(sp.csr_matrix(q.prior), blocks.features, q.ordering)
    assert np.array_equal(a.data, b.data)
    r1 = nf.leverage_scores(_factored(scene), solver="sketch", rng=3).r
    r2 = nf.leverage_scores(blocks, solver="sketch", rng=3).r
    np.testing.assert_allclose(r1, r2, rtol=1e-12)
    exact = nf.leverage_scores(scene, solver="dense").r
    np.testing.assert_allclose(nf.leverage_scores(_factored(scene), solver="sparse").r, exact, rtol=1e-10)


def test_blocks_are_built_only_when_asked_for_and_equal_g_transpose_g(scene):
    fs = _factored(scene).features
    fac = fs.factors
    assert fac is not None and (fac.rows >= 0).all() and not fs.has_blocks
    f = int(np.argmax(fs.sizes))
    s, r = int(fs.sizes[f]), int(fac.rows[f])
    G = fac.data[fac.ptr[f]:fac.ptr[f + 1]].reshape(r, s)
    np.testing.assert_allclose(fs.block_of(f), G.T @ G, rtol=0, atol=1e-12 * np.abs(G.T @ G).max())
    assert not fs.has_blocks  # one block from its factor
    sub = fs.subset(np.array([f, 0]))
    assert sub.factors is not None and not sub.has_blocks and np.array_equal(sub.block_of(0), fs.block_of(f))
    assert np.abs(fs.block - scene.features.block).max() <= 1e-12 * np.abs(scene.features.block).max()
    assert fs.has_blocks
    for g in fs.groups:  # groups from factors equal the blocks of the flat layout
        for i, f in enumerate(g.positions[:3].tolist()):
            assert np.array_equal(g.block[i], fs.block_of(f))
    back = pickle.loads(pickle.dumps(_factored(scene).features))
    assert np.array_equal(back.block, fs.block)
    with pytest.raises(dataclasses.FrozenInstanceError):
        fs.n = 3  # type: ignore[misc]


def test_saving_a_factored_problem_writes_its_factors_as_they_are(scene, tmp_path):
    q = _factored(scene)
    path = save_problem(tmp_path / "f.npz", q, version=3)
    assert not q.features.has_blocks
    back = load_problem(path)
    for a, b in zip(dataclasses.astuple(back.features.factors), dataclasses.astuple(q.features.factors)):
        assert np.array_equal(a, b)


def test_a_whole_block_refused_on_loading_is_named_by_its_position(tmp_path):
    p = reference.synthetic_problem(np.random.default_rng(7), n=18, m=9)
    fs = p.features
    for f, fix, message in ((3, lambda B: -np.eye(len(B)), "Feature 3: its block is indefinite"),
                            (5, lambda B: B + np.triu(np.ones_like(B), 1) + np.eye(len(B)), "Feature 5: its block is not symmetric")):
        bad = fs.block.copy()
        a, b = fs.block_ptr[f], fs.block_ptr[f + 1]
        bad[a:b] = fix(bad[a:b].reshape(fs.sizes[f], -1)).ravel()
        q = p.with_features(nf.FeatureSet(fs.n, fs.ptr, fs.index, fs.block_ptr, bad, ids=fs.ids + 100, validate=False))
        path = save_problem(tmp_path / f"bad{f}.npz", q, version=3)
        rows = nio.read_members(path)["feature_factor_rows"]
        assert rows[f] == -1 and (np.delete(rows, f) >= 0).all()  # only the bad block is stored whole
        with pytest.raises(ProblemFileError, match=message):
            load_problem(path)
        assert load_problem(path, validate=False).features.factors is not None


def test_dense_v3_prior_stays_dense_and_parts_are_checked(tmp_path):
    p = nf.random_problem(robots=3, horizon=3, landmarks=30, rng=2)
    q = load_problem(save_problem(tmp_path / "d.npz", p, version=3))
    assert isinstance(q.prior, np.ndarray) and isinstance(q.network, np.ndarray) and not q.is_sparse
    assert np.array_equal(q.prior, p.prior)
    members = {k: np.array(v) for k, v in nio.read_members(tmp_path / "d.npz").items()}
    members["network"] = members["network"] * 2.0
    np.savez(tmp_path / "e.npz", **members)
    with pytest.raises(ProblemFileError, match=r"'prior' must equal 'dynamics' \+ 'network'"):
        load_problem(tmp_path / "e.npz")


@pytest.mark.parametrize("version", [2, 3])
def test_csr_matrices_of_a_file_are_checked_and_copied_once(scene, tmp_path, monkeypatch, version):
    path = save_problem(tmp_path / "s.npz", scene, version=version)
    calls: list[str] = []
    real = validation.check_csr_arrays

    def counting(*args, **kw):
        calls.append(args[4])
        return real(*args, **kw)

    monkeypatch.setattr(validation, "check_csr_arrays", counting)
    monkeypatch.setattr(nio, "check_csr_arrays", counting)
    q = load_problem(path)
    assert sorted(calls) == ["dynamics", "network", "prior"]
    assert (q.prior != scene.prior).nnz == 0
    A = scene.prior.copy()  # a caller's matrix is still copied by Problem
    r = nf.Problem(A, scene.features)
    A.data[:] = 0.0
    assert r.prior.nnz == scene.prior.nnz and abs(r.prior - scene.prior).max() == 0


def test_check_array_refuses_uint64_beyond_int64():
    big = np.array([1, 2**63], dtype=np.uint64)
    with pytest.raises(InputError, match=r"^'feature_ptr' holds 9223372036854775808, beyond the int64 range") as err:
        validation.check_array(big, "feature_ptr", dtype=np.int64)
    assert "\n" not in str(err.value)
    ok = validation.check_array(np.array([0, 2**63 - 1], dtype=np.uint64), "x", dtype=np.int64)
    assert ok.dtype == np.int64 and ok[1] == 2**63 - 1
    with pytest.raises(InputError, match="beyond the int64 range"):
        nf.FeatureSet(4, big, np.arange(2), np.array([0, 1]), np.ones(1))


def test_a_feature_set_does_not_share_the_callers_arrays():
    p = reference.synthetic_problem(np.random.default_rng(1), n=12, m=5)
    f0 = p.features
    arrays = [f0.ptr.copy(), f0.index.copy(), f0.block_ptr.copy(), f0.block.copy()]
    ids, prob = np.arange(5) + 10, np.full(5, 0.5)
    fs = nf.FeatureSet(f0.n, *arrays, ids=ids, probability=prob)
    for a in arrays + [ids, prob]:
        a[...] = 0
    assert np.array_equal(fs.block, f0.block) and np.array_equal(fs.index, f0.index)
    assert np.array_equal(fs.ids, np.arange(5) + 10) and np.all(fs.probability == 0.5)
    fac = factor_blocks(f0.sizes, f0.block_ptr, f0.block)
    mine = BlockFactors(*(a.copy() for a in dataclasses.astuple(fac)))
    ff = nf.FeatureSet.from_factors(f0.n, f0.ptr, f0.index, mine)
    for a in dataclasses.astuple(mine):
        a[...] = 0
    assert np.abs(ff.block - f0.block).max() <= 1e-12 * np.abs(f0.block).max()
    block = f0.block.copy()
    shared = nf.FeatureSet(f0.n, f0.ptr, f0.index, f0.block_ptr, block, copy=False)
    assert np.shares_memory(shared.block, block)  # copy=False: the caller's arrays, as promised


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 7), st.integers(1, 5))
def test_traces_from_factors_blocks_and_dense_agree(seed, m, k):
    """``sketch_traces`` from factors of any rank (0 included) and whole blocks, as a factored and as a
    block set, against ``Tr(W_S^T p_f H^f W_S)`` formed densely."""
    rng = np.random.default_rng(seed)
    n = 12
    supports, blocks = [], []
    for _ in range(m):
        s = int(rng.integers(1, 7))
        G = rng.normal(size=(int(rng.integers(0, s + 1)), s))
        supports.append(np.sort(rng.choice(n, size=s, replace=False)))
        blocks.append(G.T @ G + (np.eye(s) if rng.random() < 0.3 else 0.0))  # some of full rank: whole
    prob = rng.uniform(0.1, 1.0, m)
    fs = nf.FeatureSet.from_blocks(n, supports, blocks, probability=prob)
    ff = nf.FeatureSet.from_factors(n, fs.ptr, fs.index, factor_blocks(fs.sizes, fs.block_ptr, fs.block), probability=prob)
    WT = rng.normal(size=(n, k))
    brute = np.array([np.trace(WT.T @ fs.dense(f) @ WT) for f in range(m)])
    scale = np.abs(brute).max() + 1.0
    np.testing.assert_allclose(sketch_traces(WT, ff), brute, rtol=0, atol=1e-11 * scale)
    np.testing.assert_allclose(sketch_traces(WT, fs), brute, rtol=0, atol=1e-11 * scale)
    chunks = list(ff.block_chunks(40))
    assert sorted(np.concatenate([c.positions for c in chunks]).tolist()) == list(range(m))
    for c in chunks:
        for i, f in enumerate(c.positions.tolist()):
            np.testing.assert_allclose(c.block[i], fs.block_of(f), rtol=0, atol=1e-12 * (np.abs(fs.block_of(f)).max() + 1))

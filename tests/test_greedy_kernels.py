"""The compiled greedy log det kernels (kernels/_greedy.py) against numpy and dense brute force."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import netfeat as nf
import reference
from netfeat import bench, kernels
from netfeat.kernels import _eigh3
from netfeat.measures import LogDetObjective, _greedy_kernels
from netfeat.selection import Greedy, LazyGreedy

pytest.importorskip("numba")
greedy = kernels.greedy_kernels()
pytestmark = pytest.mark.skipif(greedy is None, reason="the numpy path is selected (NETFEAT_KERNELS=numpy)")


def _symmetric(rng, scale_exp: int, rank: int) -> np.ndarray:
    """A random symmetric 3 x 3 matrix of scale ``10**scale_exp``: PSD of ``rank`` (1..3), or indefinite (0)."""
    G = rng.standard_normal((3, 3))
    if rank == 0:
        A = G + G.T
    else:
        A = G[:, :rank] @ G[:, :rank].T
    return A * 10.0 ** scale_exp


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(-8, 8), st.integers(0, 3))
def test_eigh3_equals_lapack(seed, scale_exp, rank):
    A = np.stack([_symmetric(np.random.default_rng([seed, k]), scale_exp, rank) for k in range(8)])
    w, V = _eigh3.eigh3(A)
    w_np, V_np = np.linalg.eigh(A)
    scale = np.abs(w_np).max(axis=1)
    assert np.all(np.abs(w - w_np).max(axis=1) <= 1e-12 * scale)  # eigenvalues: equal to 1e-12 of the largest
    assert np.all(np.diff(w, axis=1) >= 0)  # ascending, as numpy's
    assert np.abs(np.swapaxes(V, 1, 2) @ V - np.eye(3)).max() <= 1e-12  # orthonormal
    recon = np.einsum("gij,gj,gkj->gik", V, w, V)
    assert np.all(np.abs(recon - A).max(axis=(1, 2)) <= 1e-12 * scale)
    # Eigenvectors of well-separated eigenvalues: numpy's up to sign.
    for j in range(3):
        sep = np.min(np.abs(w_np - w_np[:, j:j + 1]) + np.where(np.arange(3) == j, np.inf, 0.0), axis=1)
        ok = sep >= 0.1 * scale
        dots = np.abs(np.einsum("gi,gi->g", V[ok, :, j], V_np[ok, :, j]))
        assert np.all(np.abs(dots - 1.0) <= 1e-12)


def test_eigh3_diagonal_and_repeated():
    A = np.stack([np.diag([3.0, 1.0, 2.0]), np.eye(3), np.zeros((3, 3)), np.diag([0.0, 5.0, 5.0])])
    w, V = _eigh3.eigh3(A)
    np.testing.assert_array_equal(w, [[1, 2, 3], [1, 1, 1], [0, 0, 0], [0, 5, 5]])
    np.testing.assert_allclose(np.abs(V[0]), np.eye(3)[:, [1, 2, 0]], atol=0)


def _scene(seed: int, robots: int = 3, candidates: int = 30, horizon: int = 5) -> nf.Problem:
    return bench.bench_scene(robots, candidates, seed, horizon=horizon).build_problem()


@pytest.mark.parametrize("seed", range(3))
def test_packed_structure_is_numpys(seed):
    """The kernels' bearing structure: the same rows as :class:`Structure`'s, the same planes, and ``T Bt T^T = B``."""
    p = _scene(seed)
    packed = _greedy_kernels.Packed(greedy, p.features)
    checked = 0
    for g in p.features.groups:
        ref = _greedy_kernels.Structure(g.block)
        assert np.array_equal(packed.kind[g.positions] == 1, ref.slot >= 0)
        q = g.size // 3
        for row, f in enumerate(g.positions):
            T = packed.T[packed.tptr[f]:packed.tptr[f] + q]
            Tn = ref.T[ref.slot[row]]
            # The plane is numpy's where the null direction is unique (a landmark seen twice has
            # rank-1 diagonal blocks: any plane holding their range serves, and the gains agree).
            B = g.block[row]
            diag = np.stack([B[3 * o:3 * o + 3, 3 * o:3 * o + 3] for o in range(q)])
            w = np.linalg.eigvalsh(diag)
            unique = w[:, 1] > 1e-6 * w[:, 2]
            assert unique.any() or q == 2
            proj, proj_np = T @ np.swapaxes(T, 1, 2), Tn @ np.swapaxes(Tn, 1, 2)
            np.testing.assert_allclose(proj[unique], proj_np[unique], rtol=0, atol=1e-9)
            checked += int(unique.sum())
            Bt = packed.M[packed.mptr[f]:packed.mptr[f] + 4 * q * q].reshape(2 * q, 2 * q)
            E = np.zeros((3 * q, 2 * q))
            for o in range(q):
                E[3 * o:3 * o + 3, 2 * o:2 * o + 2] = T[o]
            assert np.abs(E @ Bt @ E.T - B).max() <= 1e-10 * np.abs(B).max()
            assert np.array_equal(Bt, Bt.T)
    assert checked > 20


def test_packed_generic_blocks_are_copied():
    rng = np.random.default_rng(3)
    p = reference.synthetic_problem(rng, n=20, m=8, smax=7)
    packed = _greedy_kernels.Packed(greedy, p.features)
    for f in range(p.m):
        s = int(p.features.sizes[f])
        if packed.kind[f] == 2:
            np.testing.assert_array_equal(packed.M[packed.mptr[f]:packed.mptr[f] + s * s].reshape(s, s),
                                          p.features.block_of(f))


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 40), st.integers(0, 40), st.integers(0, 2**32 - 1))
def test_psd_factor_reconstructs_and_finds_the_rank(d, rank, seed):
    rng = np.random.default_rng(seed)
    rank = min(rank, d)
    G = rng.standard_normal((d, rank)) * rng.uniform(0.1, 10.0, rank)
    A = G @ G.T
    X = greedy._psd_factor(A, 1e-13)
    scale = max(np.abs(A).max(), 1e-300)
    assert X.shape == (rank, d) or (rank == 0 and X.shape[0] == 0)
    assert np.abs(X.T @ X - A).max() <= 1e-12 * scale * d


def _committed(p: nf.Problem, picks, backend: str) -> LogDetObjective:
    obj = LogDetObjective()
    with kernels.using(backend):
        obj.initialize(p)
        for f in picks:
            obj.commit(int(f))
    return obj


@pytest.mark.parametrize("kind", ["scene", "generic"])
@pytest.mark.parametrize("seed", range(3))
def test_commit_factor_downdates_like_numpy_and_brute_force(seed, kind):
    p = _scene(seed) if kind == "scene" else reference.synthetic_problem(np.random.default_rng(seed), n=24, m=12, smax=9)
    picks = np.random.default_rng(seed).permutation(p.m)[:5]
    got, ref = _committed(p, picks, "numba"), _committed(p, picks, "numpy")
    iu = np.triu_indices(p.n)
    scale = np.abs(ref.sigma[iu]).max()
    assert np.abs(got.sigma[iu] - ref.sigma[iu]).max() <= 1e-12 * scale
    dense = np.linalg.inv(p.information(picks))  # brute force: the covariance of what was chosen
    assert np.abs(got.sigma[iu] - dense[iu]).max() <= 1e-9 * np.abs(dense).max()
    with kernels.using("numba"):
        g = got.gains(np.arange(p.m))
    with kernels.using("numpy"):
        g_ref = ref.gains(np.arange(p.m))
    np.testing.assert_allclose(g, g_ref, rtol=1e-12, atol=1e-12 * np.abs(g_ref).max())


def test_commit_of_an_uninformative_feature_changes_nothing():
    p = _scene(0)
    prob = np.ones(p.m)
    prob[2] = 0.0
    q = p.with_features(p.features.with_probability(prob))
    obj = _committed(q, [], "numba")
    before = obj.sigma.copy()
    with kernels.using("numba"):
        obj.commit(2)
    assert np.array_equal(obj.sigma, before) and obj.chosen == [2]


def _dense(p: nf.Problem) -> np.ndarray:
    return np.stack(reference.dense_blocks(p.features))


@settings(max_examples=12, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from(["scene", "generic"]))
def test_greedy_picks_equal_numpy_and_dense_brute_force(seed, kind):
    if kind == "scene":
        p = _scene(seed % 50, robots=3, candidates=24, horizon=4)
    else:
        p = reference.synthetic_problem(np.random.default_rng(seed), n=20, m=10, smax=8)
    k = min(6, p.m)
    picks, gains = bench.naive_greedy(p.prior, _dense(p), k, "logdet")
    with kernels.using("numpy"):
        lazy_np, plain_np = LazyGreedy().select(p, k), Greedy("logdet").select(p, k)
    with kernels.using("numba"):
        lazy, plain = LazyGreedy().select(p, k), Greedy("logdet").select(p, k)
    for sel in (lazy, plain):
        assert np.array_equal(sel.selected, lazy_np.selected) and np.array_equal(sel.selected, plain_np.selected)
        assert np.array_equal(sel.selected, picks)
        np.testing.assert_allclose(sel.gains, lazy_np.gains, rtol=1e-12)
        np.testing.assert_allclose(sel.gains, gains, rtol=1e-9)
    assert lazy.params == lazy_np.params  # the same refresh sequence: as many evaluations


def test_lazy_greedy_at_bench_size_equals_numpy():
    p = bench.bench_scene(6, 300, 0).build_problem(validate=False)
    with kernels.using("numpy"):
        ref = LazyGreedy().select(p, 30)
    got = LazyGreedy().select(p, 30)
    assert got.selected.tolist() == ref.selected.tolist() and got.params == ref.params
    np.testing.assert_allclose(got.gains, ref.gains, rtol=1e-12)

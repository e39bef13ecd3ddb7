"""Measures and the certificate of sparse problems from band factors (netfeat.measures.sparse), against dense brute force."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings, strategies as st

from netfeat.measures.sparse import band_matmul, largest_eigenvalue, sparse_certificate, sparse_measures
from netfeat.scenarios import random_scene
from netfeat.scores import certificate
from netfeat.sparse import assemble
from reference import bf_certificate


def _sparse_problem(N, M, lpr, seed):
    return random_scene(N, M, rng=seed, landmarks_per_robot=lpr).build_problem(sparse=True)


@given(st.integers(3, 50), st.integers(0, 5), st.integers(1, 4), st.integers(0, 2**31 - 1))
def test_band_matmul_equals_the_dense_product(n, bw, k, seed):
    g = np.random.default_rng(seed)
    A = g.normal(size=(n, n))
    A = A + A.T
    H = sp.csr_matrix(A * (np.abs(np.subtract.outer(np.arange(n), np.arange(n))) <= bw))
    bt = assemble(H, None)
    o = bt.order
    X = g.normal(size=(n, k))
    Xb = np.zeros((o.nb * o.b, k))
    Xb[o.inv] = X
    Y = band_matmul(bt, Xb)
    np.testing.assert_allclose(Y[o.inv], H.toarray() @ X, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(Y[o.n:], Xb[o.n:])  # padding is the identity


@given(st.integers(1, 40), st.integers(0, 2**31 - 1))
@settings(max_examples=30)
def test_largest_eigenvalue_of_an_explicit_matrix(n, seed):
    g = np.random.default_rng(seed)
    X = g.normal(size=(n, n))
    A = X @ X.T
    assert largest_eigenvalue(lambda V: A @ V, n) == pytest.approx(np.linalg.eigvalsh(A)[-1], rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("seed", [0, 3])
def test_sparse_certificate_equals_brute_force_with_weights(seed):
    p = _sparse_problem(5, 3, 10, seed)
    g = np.random.default_rng(seed)
    sel = np.sort(g.choice(p.m, size=p.m // 3, replace=False))
    w = g.uniform(0.2, 3.0, size=len(sel))
    HT = p.information_sparse(None).toarray()
    HP = p.information_sparse(sel, w).toarray()
    got = sparse_certificate(p.prior, p.features, p.information_sparse(sel, w), p.ordering)
    assert got == pytest.approx(bf_certificate(HT, HP), rel=1e-9)
    assert certificate(p, sel, w) == pytest.approx(got, rel=1e-12)


def test_sparse_certificate_of_nothing_and_of_everything():
    p = _sparse_problem(4, 3, 10, 1)
    HT = p.information_sparse(None).toarray()
    assert certificate(p, []) == pytest.approx(bf_certificate(HT, p.prior.toarray()), rel=1e-9)
    assert certificate(p, np.arange(p.m)) == pytest.approx(1.0, rel=1e-10)


def test_sparse_certificate_grows_with_the_selection():
    p = _sparse_problem(5, 3, 10, 2)
    order = np.random.default_rng(2).permutation(p.m)
    c = [certificate(p, order[:k]) for k in (0, p.m // 4, p.m // 2, p.m)]
    assert all(a <= b * (1 + 1e-9) for a, b in zip(c, c[1:]))
    assert c[0] < c[-1]


def test_sparse_measures_of_the_prior_equal_dense():
    p = _sparse_problem(6, 3, 10, 4)
    H = p.prior.toarray()
    got = sparse_measures(p.prior, p.ordering)
    w = np.linalg.eigvalsh(H)
    assert got["logdet"] == pytest.approx(np.sum(np.log(w)), rel=1e-10)
    assert got["spectral"] == pytest.approx(1.0 / w[0], rel=1e-9)
    assert got["trace_inverse"] == pytest.approx(np.sum(1.0 / w), rel=1e-10)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_lambda_min_band_equals_dense_and_needs_a_proven_shift(seed, monkeypatch):
    from netfeat.measures import sparse as spectra

    p = _sparse_problem(6, 3, 10, seed)
    H = p.information_sparse(np.arange(0, p.m, 3))
    bt = assemble(H, None, p.ordering)
    stored = bt.data.copy()
    bt.factor()
    want = np.linalg.eigvalsh(H.toarray())[0]
    assert spectra.lambda_min_band(stored, bt) == pytest.approx(want, rel=1e-10)
    # A rough bound far off (or a shift list whose first shifts overshoot) still gives the same value.
    monkeypatch.setattr(spectra, "SHIFTS", (-0.5, 1e-3, 1.0))
    assert spectra.lambda_min_band(stored, bt) == pytest.approx(want, rel=1e-10)


def test_sparse_scores_with_node_and_partial_supports_equal_dense():
    """Supports of whole nodes take the node-pair positions (sub-diagonal blocks doubled); others entry by entry."""
    from netfeat.features import FeatureSet
    from netfeat.problem import Problem
    from netfeat.scores import leverage_scores
    from netfeat.sparse._bandindex import node_supports
    from reference import bf_scores

    N = 20
    base = _sparse_problem(N, 3, 10, 7)
    g = np.random.default_rng(7)
    supports, blocks = [], []
    for f in range(base.m):
        s, b = base.features.support(f), base.features.block_of(f)
        supports.append(s)
        blocks.append(b)
    for v in g.choice(base.n // 3 - N, size=8, replace=False):  # partial nodes: robot i at steps k and k + 1
        s = np.array([3 * v + 1, 3 * v + 2, 3 * (v + N)])
        X = g.normal(size=(3, 2))
        supports.append(s)
        blocks.append(X @ X.T)
    p = Problem(base.prior, FeatureSet.from_blocks(base.n, supports, blocks), scene=base.scene)
    order = p.ordering
    assert order.nb >= 2  # sub-diagonal blocks exist
    assert sum(node_supports(grp) is None for grp in p.features.groups) >= 1  # both paths run
    got = leverage_scores(p, solver="sparse").r
    Hfs = [p.features.dense(f) for f in range(p.m)]
    np.testing.assert_allclose(got, bf_scores(p.prior.toarray(), Hfs), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(got, leverage_scores(p, solver="dense").r, rtol=1e-10, atol=1e-13)


def test_gather_refuses_a_doubled_storage():
    p = _sparse_problem(6, 3, 10, 0)
    bt = assemble(p.prior, p.features, p.ordering)
    v = bt.gather(np.arange(p.n), np.arange(p.n))
    bt.double_subdiagonal()
    with pytest.raises(RuntimeError, match="doubled"):
        bt.gather(np.arange(p.n), np.arange(p.n))
    np.testing.assert_array_equal(np.diagonal(bt.data[:bt.order.nb], axis1=1, axis2=2).ravel()[bt.order.inv], v)


def test_selection_builds_h_phi_once_for_measures_and_certificate(monkeypatch):
    from netfeat.problem import Problem
    from netfeat.selection import get_selector

    p = _sparse_problem(5, 3, 10, 3)
    sel = get_selector("leverage", solver="sparse").select(p, p.m // 3, rng=0)
    want = certificate(p, sel.selected, sel.weights)
    calls = []
    original = Problem.information_sparse
    monkeypatch.setattr(Problem, "information_sparse", lambda self, *a, **k: calls.append(a) or original(self, *a, **k))
    assert sel.measures["logdet"] > 0 and sel.certificate == pytest.approx(want, rel=1e-12)
    assert len(calls) == 1

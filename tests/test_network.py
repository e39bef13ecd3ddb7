"""Network term blkdiag(L_k (x) I_3) with L = C W C^T (section IV-B) against explicit incidence matrices."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, strategies as st

from netfeat import InputError, network_information
from netfeat.models import edges_from_weights, exponential_weights, incidence_matrix, laplacian, weights_from_graph
from reference import dense_network, incidence


def _random_weights(seed: int, steps: int, robots: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    W = rng.uniform(0.1, 3.0, (steps, robots, robots)) * (rng.uniform(size=(steps, robots, robots)) < 0.7)
    W = np.triu(W, 1)
    return W + np.swapaxes(W, 1, 2)


@pytest.mark.parametrize("seed,steps,robots", [(0, 1, 2), (1, 3, 3), (2, 5, 3), (3, 4, 1), (4, 2, 4)])
def test_network_information_matches_incidence_construction(seed, steps, robots):
    W = _random_weights(seed, steps, robots)
    H = network_information(W)
    assert sp.issparse(H)
    np.testing.assert_allclose(H.toarray(), dense_network(W), rtol=0, atol=1e-12)


def test_laplacian_of_edge_list_matches_C_W_Ct():
    W = _random_weights(5, 1, 4)[0]
    edges, w = edges_from_weights(W)
    assert np.all(edges[:, 0] < edges[:, 1])
    C, wref = incidence(W)
    np.testing.assert_allclose(laplacian(edges, w, 4), C @ np.diag(wref) @ C.T, atol=1e-12)
    # the edge list reproduces the weight matrix
    back = np.zeros((4, 4))
    back[edges[:, 0], edges[:, 1]] = w
    np.testing.assert_array_equal(back + back.T, W)


def test_incidence_matrix_columns():
    C = incidence_matrix(np.array([[0, 2], [1, 2], [0, 1]]), 3)
    np.testing.assert_array_equal(C, [[-1, 0, -1], [0, -1, 1], [1, 1, 0]])


@given(seed=st.integers(0, 2**32 - 1), steps=st.integers(1, 4), robots=st.integers(1, 3))
def test_network_term_is_psd_and_blind_to_common_translation(seed, steps, robots):
    """A Laplacian never fixes the team's absolute position (docs/paper-notes.md, note 10)."""
    W = _random_weights(seed, steps, robots)
    H = network_information(W).toarray()
    assert np.linalg.eigvalsh(H)[0] >= -1e-12 * max(1.0, np.abs(H).max())
    rng = np.random.default_rng(seed)
    for k in range(steps):
        shift = np.zeros(H.shape[0])
        shift[3 * robots * k:3 * robots * (k + 1)] = np.tile(rng.normal(size=3), robots)
        np.testing.assert_allclose(H @ shift, 0.0, atol=1e-12)


def test_exponential_weights():
    rng = np.random.default_rng(3)
    x = rng.normal(size=(2, 3, 3))
    w = exponential_weights(x, alpha=1.7, beta=0.6)
    for k in range(2):
        for i in range(3):
            for j in range(3):
                want = 0.0 if i == j else 1.7 * np.exp(-0.6 * np.sqrt(np.sum((x[k, i] - x[k, j]) ** 2)))
                assert w[k, i, j] == pytest.approx(want, rel=1e-12, abs=0)
    d01 = np.linalg.norm(x[0, 0] - x[0, 1])
    cut = exponential_weights(x[0], alpha=1.0, beta=1.0, radius=d01 * 0.999)
    assert cut[0, 1] == 0.0 and cut[1, 0] == 0.0
    assert exponential_weights(x[0], radius=d01 * 1.001)[0, 1] == pytest.approx(np.exp(-d01))
    # beta = 0 gives the complete graph with weight alpha
    np.testing.assert_allclose(exponential_weights(x[0], alpha=2.0, beta=0.0), 2.0 * (1 - np.eye(3)))


def test_weights_from_networkx_graph():
    g = nx.Graph()
    g.add_edge(0, 1, weight=2.5)
    g.add_edge(1, 2)  # no weight attribute: 1
    W = weights_from_graph(g, 3)
    np.testing.assert_array_equal(W, [[0, 2.5, 0], [2.5, 0, 1], [0, 1, 0]])
    bad = nx.Graph()
    bad.add_edge(0, 5)
    with pytest.raises(InputError, match=r"Graph node 5 is not a robot index in \[0, 2\]"):
        weights_from_graph(bad, 3)
    neg = nx.Graph()
    neg.add_edge(0, 1, weight=-1.0)
    with pytest.raises(InputError, match="invalid weight"):
        weights_from_graph(neg, 3)


def test_rejected_inputs():
    W = _random_weights(0, 2, 3)
    with pytest.raises(InputError, match="must be non-negative"):
        network_information(-W)
    asym = W.copy()
    asym[0, 0, 1] += 1.0
    with pytest.raises(InputError, match="must be symmetric"):
        network_information(asym)
    with pytest.raises(InputError, match=r"'weights' must have shape \(K, N, N\)"):
        network_information(np.zeros((2, 3, 4)))
    with pytest.raises(InputError, match="Expected a 3-D array for 'weights'"):
        network_information(W[0])
    nanw = W.copy()
    nanw[1, 0, 2] = nanw[1, 2, 0] = np.nan
    with pytest.raises(InputError, match="non-finite"):
        network_information(nanw)
    with pytest.raises(InputError, match="one weight per edge"):
        laplacian(np.array([[0, 1]]), np.array([1.0, 2.0]), 2)
    with pytest.raises(InputError, match=r"robot indices in \[0, 1\]"):
        laplacian(np.array([[0, 2]]), np.array([1.0]), 2)
    with pytest.raises(InputError, match="non-negative"):
        laplacian(np.array([[0, 1]]), np.array([-1.0]), 2)
    with pytest.raises(InputError, match="'alpha' parameter must be in the range"):
        exponential_weights(np.zeros((2, 3)), alpha=-1.0)
    with pytest.raises(InputError, match=r"'positions' must have shape \(N, 3\) or \(K, N, 3\)"):
        exponential_weights(np.zeros((2, 2)))


def test_a_subnormal_beta_keeps_every_link_without_an_overflow_warning():
    import warnings

    from netfeat.models.network import link_cutoff_distance

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an overflow in the cut-off would be a RuntimeWarning
        assert link_cutoff_distance(1.0, 5e-324) == np.inf
        assert link_cutoff_distance(1.0, 5e-324, radius=3.0) == 3.0
    assert link_cutoff_distance(1.0, 2.0) == pytest.approx(np.log(1e9) / 2.0, rel=1e-15)

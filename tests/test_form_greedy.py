"""Selection on features in factor form (FeatureSet.from_form) against dense brute force and the block path.

H^f = G_f^T (I - V_f V_f^T) G_f is checked against blkdiag(A_o) - U_f U_f^T assembled densely; the factor-form
log det gains and the pick's covariance update against log det(I + Sigma H^f) and (Sigma^-1 + H^f)^-1 on all
n states; the leverage scores against Tr(H(Theta)^-1 (H_tilde / m + H^f)); and the selectors' picks against
the same problem with its blocks built (a FeatureSet without the form), on both kernel backends.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from netfeat import FeatureSet, Problem, kernels
from netfeat.measures import LogDetObjective
from netfeat.scores import SchurFactors, leverage_scores
from netfeat.selection import get_selector
from reference import dense_schur_block


def _factors(rng: np.random.Generator, K: int, d: int, r: int, m: int, prior_weight: float = 0.3) -> SchurFactors:
    """Random factor-form features with their observation factors: z_o = F_o x_k + E_o p + noise, a prior
    ``prior_weight I`` on p (0: none), p marginalised."""
    q = d + r  # rows per observation: more than r, so one observation fixes the point without a prior
    feat, blocks, A, U, G, V, Q = [], [], [], [], [], [], []
    for f in range(m):
        ks = np.sort(rng.choice(K, size=rng.integers(1, K + 1), replace=False))
        F = rng.normal(size=(len(ks), q, d))
        E = rng.normal(size=(len(ks), q, r))
        P = prior_weight * np.eye(r)
        S = np.einsum("oai,oaj->ij", E, E) + P
        L = np.linalg.cholesky(np.linalg.inv(S))
        feat += [f] * len(ks)
        blocks += ks.tolist()
        A += list(np.swapaxes(F, 1, 2) @ F)
        U += list(np.swapaxes(F, 1, 2) @ E @ L)
        G += list(F)
        V += list(E @ L)
        Q.append(L.T @ P @ L)
    return SchurFactors(m, K, d, np.array(feat), np.array(blocks), np.array(A), np.array(U), np.array(G), np.array(V),
                        np.array(Q))



def _instance(seed: int, prior_weight: float = 0.3):
    rng = np.random.default_rng(seed)
    K, d, r, m = int(rng.integers(1, 5)), int(rng.integers(1, 5)), int(rng.integers(1, 4)), int(rng.integers(2, 25))
    fac = _factors(rng, K, d, r, m, prior_weight)
    X = rng.normal(size=(fac.n, fac.n))
    prior = X @ X.T / fac.n + 0.5 * np.eye(fac.n)
    return fac, prior


def _blocks_problem(fac: SchurFactors, prior: np.ndarray) -> Problem:
    """The same problem with its blocks built and no form: the block path."""
    return Problem(prior, FeatureSet.from_groups(fac.n, fac.m, fac.block_groups()))


@pytest.mark.parametrize("seed", range(5))
def test_observation_factors_give_the_blocks(seed):
    fac, _ = _instance(seed)
    ptr = fac.observation_ptr()
    for f in range(fac.m):
        o = slice(ptr[f], ptr[f + 1])
        n, d, q = fac.n, fac.block_dim, fac.G.shape[1]
        Gf = np.zeros((q * (ptr[f + 1] - ptr[f]), n))  # blkdiag(G_o) placed on the states
        for i, k in enumerate(fac.obs_block[o]):
            Gf[q * i:q * i + q, d * k:d * k + d] = fac.G[ptr[f] + i]
        Vf = fac.V[o].reshape(-1, fac.V.shape[2])
        ref = dense_schur_block(fac, f)
        got = Gf.T @ (np.eye(len(Vf)) - Vf @ Vf.T) @ Gf
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-10 * np.abs(ref).max())
        np.testing.assert_allclose(fac.Q[f], np.eye(len(fac.Q[f])) - Vf.T @ Vf, rtol=0, atol=1e-10)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
@pytest.mark.parametrize("seed, prior_weight", [(0, 0.3), (1, 0.3), (2, 0.0), (3, 1.0), (4, 0.0)])
def test_gains_and_update_equal_the_dense_brute_force(backend, seed, prior_weight):
    fac, prior = _instance(seed, prior_weight)
    problem = Problem(prior, FeatureSet.from_form(fac))
    with kernels.using(backend):
        obj = LogDetObjective()
        obj.initialize(problem)
        sigma = np.linalg.inv(prior)
        gains = obj.gains(np.arange(fac.m))
        for f in range(fac.m):
            ref = np.linalg.slogdet(np.eye(fac.n) + sigma @ dense_schur_block(fac, f))[1]
            assert abs(gains[f] - ref) <= 1e-10 * max(1.0, abs(ref))
            assert obj.gain_of(f) == pytest.approx(gains[f], rel=1e-12, abs=1e-14)
        H = prior.copy()
        for f in (fac.m - 1, 0):
            obj.commit(f)
            H += dense_schur_block(fac, f)
            ref = np.linalg.inv(H)
            np.testing.assert_allclose(obj.sigma, ref, rtol=0, atol=1e-10 * np.abs(ref).max())
            assert np.array_equal(obj.sigma, obj.sigma.T)  # exactly symmetric
    assert not problem.features.has_blocks  # no block was built


@pytest.mark.parametrize("backend", ["numba", "numpy"])
@pytest.mark.parametrize("method", ["lazy-greedy", "greedy"])
@pytest.mark.parametrize("seed", range(6))
def test_greedy_picks_equal_the_block_path(backend, method, seed):
    fac, prior = _instance(10 + seed)
    k = max(1, fac.m // 2)
    with kernels.using(backend):
        ref = get_selector(method).select(_blocks_problem(fac, prior), k)
        form = Problem(prior, FeatureSet.from_form(fac))
        got = get_selector(method).select(form, k)
    assert got.selected.tolist() == ref.selected.tolist()
    np.testing.assert_allclose(got.gains, ref.gains, rtol=1e-10, atol=1e-12)
    assert not form.features.has_blocks


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10**6), prior_weight=st.sampled_from([0.0, 0.3]))
def test_form_leverage_scores_are_the_brute_force_and_sum_to_n(seed, prior_weight):
    fac, prior = _instance(seed, prior_weight)
    problem = Problem(prior, FeatureSet.from_form(fac))
    got = leverage_scores(problem)
    assert got.solver == "factor" and not problem.features.has_blocks
    H = prior + sum(dense_schur_block(fac, f) for f in range(fac.m))
    sigma = np.linalg.inv(H)
    ref = np.array([np.trace(sigma @ (prior / fac.m + dense_schur_block(fac, f))) for f in range(fac.m)])
    np.testing.assert_allclose(got.r, ref, rtol=0, atol=1e-10 * max(1.0, np.abs(ref).max()))
    assert abs(got.r.sum() - fac.n) <= 1e-9 * fac.n  # sum_f r_f = Tr(I_n) = n


@pytest.mark.parametrize("seed", range(4))
def test_leverage_race_picks_equal_the_block_path(seed):
    fac, prior = _instance(20 + seed)
    keys = np.random.default_rng(seed).exponential(size=fac.m)
    k = max(1, fac.m // 3)
    ref = get_selector("leverage").select(_blocks_problem(fac, prior), k, keys=keys).selected
    got = get_selector("leverage").select(Problem(prior, FeatureSet.from_form(fac)), k, keys=keys).selected
    assert got.tolist() == ref.tolist()


def test_form_set_builds_its_blocks_only_when_asked():
    fac, prior = _instance(3)
    fs = FeatureSet.from_form(fac)
    assert not fs.has_blocks and fs.form is fac
    ref_diag = np.diag(sum(dense_schur_block(fac, f) for f in range(fac.m)))
    np.testing.assert_allclose(fs.information_diagonal, ref_diag, rtol=0, atol=1e-12 * np.abs(ref_diag).max())
    assert not fs.has_blocks
    get_selector("uniform").select(Problem(prior, fs), 2, rng=0)
    assert not fs.has_blocks  # uniform needs no block
    for f in range(fac.m):  # asked for: the brute-force blocks
        ref = dense_schur_block(fac, f)
        np.testing.assert_allclose(fs.dense(f), ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    assert fs.has_blocks


def test_probabilities_take_the_block_path():
    fac, prior = _instance(5)
    p = np.linspace(0.2, 1.0, fac.m)
    form = Problem(prior, FeatureSet.from_form(fac).with_probability(p))
    blocks = Problem(prior, FeatureSet.from_groups(fac.n, fac.m, fac.block_groups()).with_probability(p))
    np.testing.assert_allclose(leverage_scores(form).r, leverage_scores(blocks).r, rtol=0, atol=1e-12)
    k = max(1, fac.m // 2)
    assert (get_selector("lazy-greedy").select(form, k).selected.tolist()
            == get_selector("lazy-greedy").select(blocks, k).selected.tolist())

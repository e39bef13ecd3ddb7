"""Leverage scores of features in factor form (netfeat.scores.SchurFactors) against the dense path and a
brute force: the blocks are blkdiag(A_o) - U_f U_f^T, and the factor-form scores are the dense scores."""

from __future__ import annotations

import numpy as np
import pytest

from netfeat import FeatureSet, Problem
from netfeat.errors import InputError
from netfeat.models.stereo import schur_feature_set
from netfeat.scores import SchurFactors, leverage_scores, schur_leverage_scores
from reference import dense_schur_block


def _factors(rng: np.random.Generator, K: int, d: int, r: int, m: int) -> SchurFactors:
    """Random PSD factor-form features: each is a marginalised point z_o = F_o x_k + E_o p (exactly the model)."""
    feat, blocks, A, U = [], [], [], []
    for f in range(m):
        ks = np.sort(rng.choice(K, size=rng.integers(1, K + 1), replace=False))
        F = rng.normal(size=(len(ks), d + 1, d))  # per observation: d + 1 rows on the block's d states
        E = rng.normal(size=(len(ks), d + 1, r))  # ... and on the r point coordinates
        S = np.einsum("oai,oaj->ij", E, E) + 0.3 * np.eye(r)  # E^T E + P_f (a prior on the point)
        L = np.linalg.cholesky(np.linalg.inv(S))
        feat += [f] * len(ks)
        blocks += ks.tolist()
        A += list(np.swapaxes(F, 1, 2) @ F)
        U += list(np.swapaxes(F, 1, 2) @ E @ L)
    return SchurFactors(m, K, d, np.array(feat), np.array(blocks), np.array(A), np.array(U))



@pytest.mark.parametrize("K, d, r, m", [(3, 2, 1, 5), (4, 6, 3, 12), (5, 3, 2, 30), (1, 6, 3, 4)])
def test_feature_set_blocks_are_the_brute_force_blocks(K, d, r, m):
    fac = _factors(np.random.default_rng(K * 100 + m), K, d, r, m)
    fs = schur_feature_set(fac)
    for f in range(m):
        ref = dense_schur_block(fac, f)
        np.testing.assert_allclose(fs.dense(f), ref, rtol=0, atol=1e-12 * np.abs(ref).max())
        assert np.linalg.eigvalsh(ref).min() > -1e-9 * np.abs(ref).max()  # a marginal information: PSD


@pytest.mark.parametrize("seed", range(6))
def test_factor_form_scores_equal_the_dense_scores(seed):
    rng = np.random.default_rng(seed)
    K, d, r, m = int(rng.integers(1, 6)), int(rng.integers(1, 7)), int(rng.integers(1, 4)), int(rng.integers(1, 40))
    fac = _factors(rng, K, d, r, m)
    X = rng.normal(size=(fac.n, fac.n))
    prior = X @ X.T + fac.n * np.eye(fac.n)
    blocks = FeatureSet.from_groups(fac.n, fac.m, fac.block_groups())  # the block path: no form
    ref = leverage_scores(Problem(prior, blocks), solver="dense")
    got = schur_leverage_scores(prior, fac)
    np.testing.assert_allclose(got.r, ref.r, rtol=0, atol=1e-12 * np.abs(ref.r).max())
    np.testing.assert_allclose(got.pi, ref.pi, rtol=0, atol=1e-12 * np.abs(ref.pi).max())
    assert got.solver == "factor" and got.n == fac.n
    assert abs(got.r.sum() - fac.n) < 1e-9 * fac.n  # sum_f r_f = n (Definition 1)


def test_planted_informative_feature_has_the_highest_score():
    rng = np.random.default_rng(11)
    fac = _factors(rng, 4, 3, 2, 10)
    A = fac.A.copy()
    A[fac.obs_feature == 7] *= 50.0  # feature 7 observes its blocks far more precisely
    planted = SchurFactors(fac.m, fac.blocks, fac.block_dim, fac.obs_feature, fac.obs_block, A, fac.U)
    r = schur_leverage_scores(np.eye(planted.n), planted).r
    assert int(np.argmax(r)) == 7


def test_bad_inputs_are_refused():
    fac = _factors(np.random.default_rng(0), 2, 2, 1, 3)
    with pytest.raises(InputError, match=r"shape \(4, 4\)"):
        schur_leverage_scores(np.eye(3), fac)
    empty = SchurFactors(0, 2, 2, np.zeros(0, int), np.zeros(0, int), np.zeros((0, 2, 2)), np.zeros((0, 2, 1)))
    with pytest.raises(InputError, match="no candidate"):
        schur_leverage_scores(np.eye(4), empty)

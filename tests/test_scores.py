"""Leverage scores r_f, pi_f (Definition 1, Remark 1), Theorem 2's q and the certificate."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

import netfeat as nf
from netfeat import FeatureSet, InputError, Problem, certificate, leverage_scores, sample_count
from reference import bf_certificate, bf_scores, dense_blocks, synthetic_problem


@pytest.mark.parametrize("which", ["tiny_problem", "small_problem", "synthetic_problem"])
def test_scores_match_dense_definition(which, request):
    p = request.getfixturevalue(which)
    s = leverage_scores(p)
    want = bf_scores(p.prior, dense_blocks(p.features))
    np.testing.assert_allclose(s.r, want, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(s.pi, want / p.n, rtol=1e-9, atol=1e-12)
    assert s.n == p.n
    assert np.all(s.r > 0)


def test_scores_use_survival_probability(synthetic_problem):
    p = synthetic_problem
    prob = np.linspace(0.2, 1.0, p.m)
    q = p.with_features(p.features.with_probability(prob))
    Hfs = [c * H for c, H in zip(prob, dense_blocks(p.features))]
    # The shared term Tr(H(Theta)^-1 H_tilde) goes in proportion to p_f (issue 11), not 1 / m.
    HTi = np.linalg.inv(p.prior + sum(Hfs))
    want = np.array([np.trace(HTi @ (c / prob.sum() * p.prior + H)) for c, H in zip(prob, Hfs)])
    np.testing.assert_allclose(leverage_scores(q).r, want, rtol=1e-9)
    np.testing.assert_allclose(leverage_scores(q).r.sum(), p.n, rtol=1e-9)


@given(seed=st.integers(0, 2**32 - 1), n=st.integers(3, 24), m=st.integers(1, 12))
def test_scores_sum_to_n_synthetic(seed, n, m):
    p = synthetic_problem(np.random.default_rng(seed), n=n, m=m, smax=min(n, 9))
    s = leverage_scores(p)
    assert abs(s.r.sum() - n) <= 1e-9 * n
    assert abs(s.pi.sum() - 1.0) <= 1e-9


@settings(max_examples=15)
@given(seed=st.integers(0, 10_000), robots=st.integers(1, 3), horizon=st.integers(1, 4))
def test_scores_sum_to_n_scenes(seed, robots, horizon):
    p = nf.random_problem(robots=robots, horizon=horizon, landmarks=15, rng=seed)
    if p.m == 0:
        with pytest.raises(InputError, match="no candidate features"):
            leverage_scores(p)
        return
    r = leverage_scores(p).r
    assert abs(r.sum() - p.n) <= 1e-9 * p.n


def _planted(seed: int, factor: float = 1e3):
    """A random scene plus one landmark seen by every robot at every step, its H^f scaled by ``factor``.

    Why the planted feature must win: r_f = Tr(H(Theta)^-1 H_tilde)/m + t_f with t_f =
    Tr(H(Theta)^-1 H^f), the first term is the same for every f, and sum_f t_f <= n.  A
    landmark seen from all K N states has rank(H^f) = 2 K N - 3 (two directions per view,
    less the landmark's three), and scaling it by 1e3 drives t_f close to that rank (each of
    its directions keeps a fraction of order prior / (1e3 H^f) uninformed).  With N = 3, K = 4 that is 21 > n / 2 = 18, so every other t_g <= n - t_f < t_f.
    """
    scene = nf.random_scene(robots=3, horizon=3, landmarks=40, rng=seed)
    K, N = scene.positions.shape[:2]
    centre = scene.positions.reshape(-1, 3).mean(axis=0)
    rng = np.random.default_rng(seed)
    lm = np.vstack([scene.landmarks, centre + rng.normal(size=3) * 3 + np.array([0, 0, 4.0])])
    vis = np.concatenate([scene.visible, np.ones((1, K, N), dtype=bool)])
    p = dataclasses.replace(scene, landmarks=lm, visible=vis).build_problem()
    fs = p.features
    planted = int(np.flatnonzero(fs.ids == len(lm) - 1)[0])
    supports = [fs.support(f) for f in range(len(fs))]
    blocks = [fs.block_of(f) * (factor if f == planted else 1.0) for f in range(len(fs))]
    return p.with_features(FeatureSet.from_blocks(p.n, supports, blocks, ids=fs.ids)), planted


@settings(max_examples=15)
@given(seed=st.integers(0, 10_000))
def test_planted_feature_has_highest_score_and_is_picked_first(seed):
    p, planted = _planted(seed)
    assume(p.m >= 3)  # the planted landmark and at least two others
    r = leverage_scores(p).r
    assert int(np.argmax(r)) == planted
    assert r[planted] > 2 * np.delete(r, planted).max()
    assert nf.select(p, "greedy", budget=1).selected[0] == planted
    assert nf.select(p, "lazy-greedy", budget=1).selected[0] == planted


def test_planted_feature_reaches_its_rank():
    """The reasoning behind the planted test: scaled by 1e3, t_f is close to rank(H^f) = 21 > n/2 = 18."""
    p, planted = _planted(0)
    Hfs = dense_blocks(p.features)
    HTi = np.linalg.inv(p.prior + sum(Hfs))
    t = np.array([np.trace(HTi @ H) for H in Hfs])
    assert np.linalg.matrix_rank(Hfs[planted], tol=1e-8 * np.abs(Hfs[planted]).max()) == 21
    assert 21 - 0.5 < t[planted] <= 21 + 1e-9
    assert p.n / 2 < t[planted]
    unscaled, _ = _planted(0, 1.0)
    assert leverage_scores(unscaled).r[planted] < leverage_scores(p).r[planted] - 1.0


def test_sample_count():
    assert sample_count(630, 0.5, 0.5) == math.ceil(2 * 630 * math.log(1260) / 0.25) == 35980
    assert sample_count(10, 0.1, 0.1) == math.ceil(2 * 10 * math.log(100) / 0.01)
    with pytest.raises(InputError, match=r"'epsilon' parameter must be in the range \(0, 1\)"):
        sample_count(10, 1.0, 0.5)
    with pytest.raises(InputError, match=r"'delta' parameter must be in the range \(0, 0.75\)"):
        sample_count(10, 0.5, 0.75)
    with pytest.raises(InputError, match=r"'n' parameter must be an int in the range \[1, inf\)"):
        sample_count(0, 0.5, 0.5)


def test_certificate_matches_whitened_eigenvalue(small_problem):
    p = small_problem
    Hfs = dense_blocks(p.features)
    HT = p.prior + sum(Hfs)
    rng = np.random.default_rng(0)
    values = []
    for sel in ([], [4], list(rng.choice(p.m, 6, replace=False)), list(range(p.m - 1)), list(range(p.m))):
        HP = p.prior + sum((Hfs[f] for f in sel), np.zeros_like(HT))
        got = certificate(p, sel)
        assert got == pytest.approx(bf_certificate(HT, HP), rel=1e-8, abs=1e-12)
        values.append(got)
    assert values[-1] == pytest.approx(1.0, rel=1e-10)
    assert 0 < values[0] < values[-1]
    # weights scale the chosen blocks
    got = certificate(p, [1, 2], weights=[3.0, 0.5])
    HP = p.prior + 3.0 * Hfs[1] + 0.5 * Hfs[2]
    assert got == pytest.approx(bf_certificate(HT, HP), rel=1e-8)


@given(seed=st.integers(0, 2**32 - 1))
def test_certificate_grows_with_the_selection(small_problem, seed):
    p = small_problem
    order = np.random.default_rng(seed).permutation(p.m)
    c = [certificate(p, order[:k]) for k in (0, 3, 8, p.m)]
    assert all(a <= b * (1 + 1e-10) for a, b in zip(c, c[1:]))
    assert 0 < c[0] <= 1 and c[-1] == pytest.approx(1.0)


def test_empty_problem_has_no_scores():
    p = Problem(np.eye(3), FeatureSet.from_blocks(3, [], []))
    with pytest.raises(InputError, match="no candidate features"):
        leverage_scores(p)

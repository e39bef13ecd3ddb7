"""Issue 11, cause 9 and 8: bad priors, p_f = 0 and non-finite gains get netfeat errors."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from netfeat import FeatureSet, Problem
from netfeat.errors import InputError, NetfeatError


def _features(n=2):
    return FeatureSet.from_blocks(n, [np.array([0, 1])], [np.array([[1.0, -1.0], [-1.0, 1.0]])])


@pytest.mark.parametrize("prior", ["abc", [["a", "b"], ["c", "d"]]])
def test_text_prior_is_a_netfeat_error(prior):
    with pytest.raises(NetfeatError, match="real numbers"):
        Problem(prior, _features())


def test_complex_prior_is_refused_without_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InputError, match="real numbers"):
            Problem(np.eye(2) * (1 + 1e-3j), _features())


def test_real_prior_still_accepted():
    assert Problem([[2.0, 0.0], [0.0, 2.0]], _features()).n == 2


# --- p_f = 0 (cause 9) and non-finite gains (cause 8) ---------------------------------------------

from netfeat.scenarios import random_problem  # noqa: E402
from netfeat.scores import leverage_scores  # noqa: E402
from netfeat.selection import get_selector  # noqa: E402


@pytest.fixture(scope="module")
def base():
    return random_problem(robots=2, horizon=3, landmarks=40, rng=1)


def _with_p(problem, p):
    return problem.with_features(problem.features.with_probability(np.asarray(p, dtype=float)))


def test_leverage_never_draws_zero_probability(base):
    m = base.m
    p = np.where(np.arange(m) % 2 == 0, 0.0, 0.7)
    prob = _with_p(base, p)
    s = leverage_scores(prob)
    assert np.all(s.r[p == 0] == 0)
    assert abs(s.r.sum() - prob.n) < 1e-8 * prob.n  # still sums to n
    for seed in range(5):
        sel = get_selector("leverage").select(prob, int((p > 0).sum()) // 2, rng=seed)
        assert np.all(p[sel.selected] > 0)
    sel = get_selector("leverage", draws=500).select(prob, None, rng=0)
    assert np.all(p[sel.selected] > 0)


def test_shared_term_unchanged_without_probabilities(base):
    r0 = leverage_scores(base).r
    r1 = leverage_scores(_with_p(base, np.ones(base.m))).r
    np.testing.assert_array_equal(r0, r1)


def test_all_zero_probability_is_refused(base):
    prob = _with_p(base, np.zeros(base.m))
    for method in ("leverage", "greedy", "lazy-greedy", "uniform"):
        with pytest.raises(InputError, match="usable candidates"):
            get_selector(method).select(prob, 1, rng=0)
    with pytest.raises(InputError, match="non-zero probability"):
        get_selector("leverage", draws=10).select(prob, None, rng=0)


def test_budget_above_usable_is_refused_and_greedy_never_picks_p0(base):
    p = np.where(np.arange(base.m) < 5, 1.0, 0.0)
    prob = _with_p(base, p)
    with pytest.raises(InputError, match="larger than the 5 usable"):
        get_selector("greedy").select(prob, 6)
    sel = get_selector("greedy").select(prob, 5)
    assert set(sel.selected) <= set(range(5))


def test_greedy_stops_early_on_zero_gain():
    n = 2
    fs = FeatureSet.from_blocks(n, [np.array([0, 1])] * 2,
                                [np.array([[1.0, -1.0], [-1.0, 1.0]]), np.array([[1e-300, 0.0], [0.0, 0.0]])])
    prob = Problem(np.eye(n), fs)
    for method in ("greedy", "lazy-greedy"):
        sel = get_selector(method).select(prob, 2)
        assert list(sel.selected) == [0] and "stopped_early" in sel.params


def test_nan_gains_are_refused_not_argmin_of_empty():
    from netfeat.selection.base import pick_best

    with pytest.raises(InputError, match="not finite"):
        pick_best(np.array([np.nan, np.nan]), np.array([0, 1]))


def test_blocks_near_1e300_are_refused_by_every_greedy(base):  # cause 8: LinAlgError before
    from netfeat.errors import NotPositiveDefiniteError

    fs = base.features
    big = base.with_features(FeatureSet(fs.n, fs.ptr, fs.index, fs.block_ptr, fs.block * 1e300, ids=fs.ids))
    for method in ("greedy", "lazy-greedy", "stochastic-greedy"):
        with pytest.raises(NotPositiveDefiniteError, match="Rescale"):
            get_selector(method).select(big, 3, rng=0)

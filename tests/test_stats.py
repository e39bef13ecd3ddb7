"""netfeat.stats against independent computations and seeded Monte Carlo coverage."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from netfeat.errors import InputError
from netfeat.stats import Interval, mean_interval, nees_interval, paired_ratio, ratio_verdict, t_half_width


def test_mean_interval_against_hand_formula():
    # t_{0.975, 4} = 2.7764451051977987 (tables); values chosen with sd = sqrt(2.5)
    x = [1.0, 2.0, 3.0, 4.0, 5.0]
    iv = mean_interval(x)
    half = 2.7764451051977987 * math.sqrt(2.5) / math.sqrt(5)
    assert iv.n == 5 and iv.mean == 3.0 and iv.sd == pytest.approx(math.sqrt(2.5), rel=1e-15)
    assert (iv.low, iv.high) == pytest.approx((3.0 - half, 3.0 + half), rel=1e-12)


def test_none_values_are_left_out_and_too_few_give_no_interval():
    assert mean_interval([1.0, None, 3.0]).n == 2
    one = mean_interval([None, 2.0])
    assert one.n == 1 and one.mean == 2.0 and math.isnan(one.low) and math.isnan(one.high)
    assert one.json_interval() is None and ratio_verdict(one) == "not shown"
    none = mean_interval([])
    assert none.n == 0 and math.isnan(none.mean)


@pytest.mark.slow
def test_mean_interval_covers_at_its_level():
    """Seeded Monte Carlo: 4,000 samples of 6 normals; coverage 0.95 +- 3.5 binomial sd (0.012)."""
    rng = np.random.default_rng(7)
    hits = 0
    for _ in range(4000):
        iv = mean_interval(rng.normal(2.0, 3.0, size=6).tolist())
        hits += iv.low <= 2.0 <= iv.high
    assert abs(hits / 4000 - 0.95) < 0.012


def test_paired_ratio_is_the_interval_of_per_seed_ratios():
    rng = np.random.default_rng(3)
    den = rng.uniform(1, 2, size=9)
    num = den * rng.normal(0.9, 0.05, size=9)
    iv = paired_ratio(num, den)
    r = num / den
    assert iv.mean == pytest.approx(r.mean(), rel=1e-15)
    assert iv.high - iv.mean == pytest.approx(t_half_width(r.std(ddof=1), 9), rel=1e-12)
    with pytest.raises(InputError, match="same length"):
        paired_ratio([1.0, 2.0], [1.0])


def test_nees_interval_covers_averages_of_chi_square_runs():
    """Seeded Monte Carlo: the average of R chi2(dof) draws falls inside the interval 95% of the time."""
    dof, runs = 6, 4
    lo, hi = nees_interval(dof, runs)
    rng = np.random.default_rng(11)
    avg = rng.chisquare(dof, size=(20000, runs)).mean(axis=1)
    inside = np.mean((avg >= lo) & (avg <= hi))
    assert abs(inside - 0.95) < 0.006  # 3.9 binomial sd
    assert np.mean(avg < lo) == pytest.approx(0.025, abs=0.004)


@given(st.floats(0.01, 10), st.floats(0.01, 10))
@settings(max_examples=50, deadline=None)
def test_ratio_verdict_follows_the_interval(a, b):
    lo, hi = min(a, b), max(a, b)
    v = ratio_verdict(Interval(5, (lo + hi) / 2, 1.0, lo, hi))
    assert v == ("supported" if hi < 1 else "contradicted" if lo > 1 else "not shown")

"""The claims as dataclasses: one verdict each, and summary.json's ``claims`` read back key for key."""

from __future__ import annotations

import json

import pytest

from netfeat.experiments.casestudy.verdicts import (
    Claims,
    ConnectivityClaim,
    CorollaryClaim,
    HistogramClaim,
    MethodsClaim,
    PairedRatio,
    PaperStd,
)
from netfeat.stats import Interval


def _claims(**changes) -> Claims:
    base = dict(
        connectivity_monotone=ConnectivityClaim([0.0, 1.0, 5.0], [0.01, 0.02, 0.03], [0.5, 0.4, 0.6], [2.0, 3.0, 4.0]),
        estimator_consistent=True,
        estimation_error=MethodsClaim(True, True, 0.9, 0.95),
        covariance_ratio=MethodsClaim(True, False, 1.1, 0.99),
        histogram_spread=HistogramClaim([0.01, 0.02], PaperStd([1.0, 5.0], [0.011, 0.018], [-0.09, 0.11], 0.2)),
        paired_ratios={"leverage/uniform": {"mean_theta": PairedRatio(0.9, (0.8, 0.95), 3, "supported"),
                                            "mean_psi": PairedRatio(1.0, None, 1, "not shown")}},
        uniform_corollary=CorollaryClaim([0.0, 5.0], 1, [1.0, 0.9], [[None, None], [None, None]], "too few seeds to tell"),
    )
    return Claims(**{**base, **changes})


def test_claims_read_back_from_their_json_key_for_key():
    c = _claims()
    d = json.loads(json.dumps(c.to_dict()))
    assert Claims.from_dict(d) == c and Claims.from_dict(d).to_dict() == d
    assert d["connectivity_monotone"] == {
        "betas": [0.0, 1.0, 5.0], "mean_spectral": [0.01, 0.02, 0.03], "spectral_increases_with_beta": True,
        "planned_spectral": [0.5, 0.4, 0.6], "planned_spectral_increases_with_beta": False,
        "planned_trace_inverse": [2.0, 3.0, 4.0], "planned_trace_inverse_increases_with_beta": True}
    assert d["histogram_spread"]["std_within_tolerance_of_paper"] is True and d["histogram_spread"]["tolerance"] == 0.2
    assert d["paired_ratios"]["leverage/uniform"]["mean_psi"] == {  # the one interval shape, null for NaN
        "ratio": 1.0, "interval_95": {"n": 1, "mean": 1.0, "sd": None, "low": None, "high": None}, "seeds": 1,
        "verdict": "not shown"}
    bare = _claims(estimation_error=None, covariance_ratio=None, histogram_spread=None, paired_ratios=None,
                   uniform_corollary=None)
    assert set(bare.to_dict()) == {"connectivity_monotone", "estimator_consistent"}
    assert Claims.from_dict(bare.to_dict()) == bare


def test_every_claim_has_one_verdict():
    c = _claims()
    assert c.estimation_error.verdict == "supported" and c.covariance_ratio.verdict == "not supported"
    assert c.connectivity_monotone.verdict == "supported"
    assert ConnectivityClaim([1.0], [0.02]).verdict == "not tested"
    assert ConnectivityClaim([1.0, 2.0], [0.02, 0.01]).verdict == "not supported"
    assert c.histogram_spread.verdict == "supported in direction and magnitude"
    far = PaperStd([1.0, 5.0], [0.011, 0.018], [-0.3, 0.11], 0.2)
    assert HistogramClaim([0.01, 0.02], far).verdict == "supported in direction only"
    assert HistogramClaim([0.02, 0.01], far).verdict == "not supported"
    assert HistogramClaim([0.01, 0.02]).verdict == "supported"
    assert c.verdict == "supported" and _claims(estimator_consistent=False).verdict == "not supported"


@pytest.mark.parametrize("iv, verdict", [
    (Interval(4, 0.9, 0.05, 0.8, 0.97), "supported"),
    (Interval(4, 1.1, 0.05, 1.02, 1.2), "contradicted"),
    (Interval(4, 1.0, 0.05, 0.9, 1.1), "not shown"),
    (Interval(1, 0.5, float("nan"), float("nan"), float("nan")), "not shown"),
])
def test_a_paired_ratio_takes_its_verdict_and_interval_from_stats(iv, verdict):
    p = PairedRatio.of(iv)
    assert p.verdict == verdict and p.seeds == iv.n and p.ratio == iv.mean
    assert p.interval_95 == (None if iv.n < 2 else (iv.low, iv.high))
    assert PairedRatio.from_dict(json.loads(json.dumps(p.to_dict()))) == p

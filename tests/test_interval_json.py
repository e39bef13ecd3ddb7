"""One JSON shape for every interval of a mean (docs/formats.md, "Intervals in JSON"), and older files still read."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from hypothesis import given, settings, strategies as st

from netfeat.experiments.casestudy.results import SCHEMA_VERSION, RunSummary
from netfeat.experiments.casestudy.verdicts import CorollaryClaim, PairedRatio, VsUniform
from netfeat.stats import Interval, mean_interval, paired_ratio

DATA = Path(__file__).resolve().parent / "data"
SHAPE = {"n", "mean", "sd", "low", "high"}


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=0, max_size=8))
def test_an_interval_is_one_json_object_and_reads_back(values):
    iv = mean_interval(values)
    d = json.loads(json.dumps(iv.to_json(), allow_nan=False))  # JSON has no NaN: nulls instead
    assert set(d) == SHAPE and d["n"] == len(values)
    assert (d["low"] is None) == (len(values) < 2) and (d["mean"] is None) == (len(values) == 0)
    back = Interval.from_json(d)
    for a, b in zip((back.mean, back.sd, back.low, back.high), (iv.mean, iv.sd, iv.low, iv.high)):
        assert (math.isnan(a) and math.isnan(b)) or a == b


def test_older_spellings_of_an_interval_are_read():
    new = Interval(3, 2.0, 1.0, -0.5, 4.5)
    assert Interval.from_json({"n": 3, "mean": 2.0, "std": 1.0, "low": -0.5, "high": 4.5}) == new  # stereo/vio v1
    assert Interval.from_json({"mean": 2.0, "lo": -0.5, "hi": 4.5, "n": 3, "sd": 1.0}) == new  # decentral.json
    assert math.isnan(Interval.from_json({"n": 1, "mean": 2.0, "std": None, "low": None, "high": None}).low)


def test_claims_write_each_interval_in_the_one_shape():
    iv = paired_ratio([0.9, 0.8, 0.85, 0.7], [1.0, 1.0, 0.9, 1.1])
    d = PairedRatio.of(iv).to_dict()
    assert d["interval_95"] == iv.to_json() and d["ratio"] == iv.mean and d["seeds"] == 4
    assert PairedRatio.from_dict(d) == PairedRatio.of(iv)
    one = PairedRatio.of(paired_ratio([0.9], [1.0])).to_dict()
    assert one["interval_95"] == {"n": 1, "mean": 0.9, "sd": None, "low": None, "high": None}
    vs = VsUniform(-0.1, (-0.3, 0.1), 3, 0.9, 0.08)
    assert vs.to_dict()["ci_95"] == {"n": 3, "mean": -0.1, "sd": 0.08, "low": -0.3, "high": 0.1}
    assert VsUniform.from_dict(vs.to_dict()) == vs


def test_schema_1_claims_are_read():
    pr = PairedRatio.from_dict({"ratio": 0.9, "interval_95": [0.8, 1.0], "seeds": 3, "verdict": "not shown"})
    assert pr.interval_95 == (0.8, 1.0) and pr.sd is None
    assert PairedRatio.from_dict({"ratio": 0.9, "interval_95": None, "seeds": 1, "verdict": "not shown"}).interval_95 is None
    vs = VsUniform.from_dict({"mean": -0.1, "ci_95": [-0.3, 0.1], "seeds": 3, "ratio": 0.9, "beats_uniform": True,
                              "beats_uniform_95": False})
    assert vs.ci_95 == (-0.3, 0.1) and vs.verdict == "is ahead of, within noise,"
    c = CorollaryClaim.from_dict({"betas": [0.0, 5.0], "seeds": 1, "leverage_over_uniform_theta": [1.0, 0.9],
                                  "interval_95": [[None, None], [None, None]], "verdict": "too few seeds to tell"})
    assert c.interval_95 == [[None, None], [None, None]]
    assert c.to_dict()["interval_95"][1] == {"n": 1, "mean": 0.9, "sd": None, "low": None, "high": None}


def test_a_schema_1_summary_file_is_still_read():
    """summary.json of the quick run before the one shape (main at 87b9fce): read, and written as schema 2."""
    old = json.loads((DATA / "summary-schema1-quick.json").read_text())
    assert old["schema_version"] == 1 and SCHEMA_VERSION == 2
    s = RunSummary.from_dict(old)
    got = s.claims.paired_ratios["leverage/uniform"]["mean_theta"]
    want = old["claims"]["paired_ratios"]["leverage/uniform"]["mean_theta"]
    assert got.interval_95 == tuple(want["interval_95"]) and got.ratio == want["ratio"] and got.sd is None
    assert s.claims.uniform_corollary.interval_95 == old["claims"]["uniform_corollary"]["interval_95"]
    new = json.loads(s.to_json())
    assert new["schema_version"] == 2
    iv = new["claims"]["paired_ratios"]["leverage/uniform"]["mean_theta"]["interval_95"]
    assert set(iv) == SHAPE and [iv["low"], iv["high"]] == want["interval_95"] and iv["n"] == want["seeds"]
    assert RunSummary.from_dict(new) == s
    # everything but the intervals is as it was
    strip = lambda d: {k: v for k, v in d.items() if k not in ("claims", "schema_version")}  # noqa: E731
    assert strip(new) == strip(old)
    with pytest.raises(ValueError, match="schema_version"):
        RunSummary.from_dict({**old, "schema_version": 3})


def test_the_selection_map_reads_both_shapes():
    from netfeat.plotting.sweep import _bounds

    assert _bounds({"n": 3, "mean": 1.0, "sd": 0.1, "low": 0.8, "high": 1.2}) == [0.8, 1.2]
    assert _bounds([0.8, 1.2]) == [0.8, 1.2]
    assert all(math.isnan(v) for v in _bounds(None) + _bounds({"n": 1, "mean": 1.0, "sd": None, "low": None,
                                                                "high": None}))

"""Issue 29, cause 3: finite inputs whose products overflow float64 are refused, not scored as nan.

Factors of 1e200 are finite, but ``G_f^T G_f`` holds 1e400; blocks of 1e308 are finite, but two on
one state sum to inf.  ``diag(H(Theta))`` bounds every entry of the PSD sums the scores form.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import netfeat as nf
from netfeat.cli import main
from netfeat.errors import InputError
from netfeat.features import INFORMATION_MAX, BlockFactors
from netfeat.io import load_problem, save_problem
from netfeat.scores import leverage_scores


@pytest.fixture(scope="module")
def factored(tmp_path_factory):
    p = nf.random_problem(robots=2, horizon=3, landmarks=15, rng=0)
    path = save_problem(tmp_path_factory.mktemp("ovf") / "ok.npz", p, version=3)
    return load_problem(path)


def _scaled_factors(q, value):
    f = q.features.factors
    data = f.data.copy()
    data[:5] = value  # the first factor's first entries: finite
    return BlockFactors(f.rows, f.ptr, data, f.whole_ptr, f.whole)


def test_finite_factors_whose_gram_overflows_are_refused(factored):
    fac = _scaled_factors(factored, 1e200)
    with pytest.raises(InputError, match="overflows float64"):
        nf.FeatureSet.from_factors(factored.n, factored.features.ptr, factored.features.index, fac)


@pytest.mark.parametrize("solver", ["dense", "sparse", "sketch"])
def test_unvalidated_overflow_is_refused_by_the_scores(factored, solver):
    fs = nf.FeatureSet.from_factors(factored.n, factored.features.ptr, factored.features.index,
                                    _scaled_factors(factored, 1e200), validate=False)
    p = nf.Problem(factored.prior, fs, validate=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow warning line either
        with pytest.raises(InputError, match="H\\(Theta\\) overflows float64"):
            leverage_scores(p, solver=solver)


def test_finite_blocks_whose_sum_overflows_are_refused():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InputError, match="overflows float64: its diagonal entry 0 is inf"):
            nf.FeatureSet.from_blocks(3, [np.arange(3), np.arange(3)], [np.eye(3) * 1e308, np.eye(3) * 1e308])


def test_large_but_representable_information_still_scores():
    fs = nf.FeatureSet.from_blocks(3, [np.arange(3), np.arange(3)], [np.eye(3) * 1e300, np.eye(3) * 1e300])
    s = leverage_scores(nf.Problem(np.eye(3), fs))
    assert np.all(np.isfinite(s.r)) and abs(s.r.sum() - 3) < 1e-9  # sum r_f = n (Definition 1)
    assert INFORMATION_MAX > 2e300


@pytest.mark.parametrize("json", [False, True])
def test_cli_scores_of_an_overflowing_v3_file_is_one_line(factored, tmp_path, capsys, json):
    fs = nf.FeatureSet.from_factors(factored.n, factored.features.ptr, factored.features.index,
                                    _scaled_factors(factored, 1e200), validate=False)
    path = save_problem(tmp_path / "bad.npz", nf.Problem(factored.prior, fs, validate=False), version=3)
    assert main(["scores", str(path)] + (["--json"] if json else [])) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and "overflows float64" in err


@pytest.mark.parametrize("seed", range(4))
def test_information_diagonal_equals_the_dense_sum(seed, factored):
    """Against the dense brute force ``diag(sum_f p_f H^f)``, factors, whole blocks and probabilities."""
    rng = np.random.default_rng(seed)
    base = factored.features
    prob = rng.uniform(0, 1, len(base)) if seed % 2 else np.ones(len(base))
    fs = base.with_probability(prob) if seed % 2 else base
    dense = sum(prob[f] * base.dense(f) for f in range(len(base)))  # the unscaled blocks, weighted here
    blocks = nf.FeatureSet(fs.n, fs.ptr, fs.index, fs.block_ptr, fs.block, probability=fs.probability)
    for x in (fs, blocks):
        assert np.allclose(x.information_diagonal, np.diagonal(dense), rtol=1e-12, atol=0)

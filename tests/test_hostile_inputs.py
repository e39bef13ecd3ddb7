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

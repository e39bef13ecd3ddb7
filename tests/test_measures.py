"""Performance measures (Table I), their low-rank greedy gains, and Theorem 1."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, strategies as st

import netfeat as nf
from netfeat import InputError, NotPositiveDefiniteError, Objective, all_measures, logdet, spectral, trace_inverse
from netfeat.measures import MEASURES, get_objective
from reference import (
    BF_MEASURES,
    bf_logdet,
    bf_spectral,
    bf_trace_inverse,
    dense_blocks,
    random_laplacian_term,
    random_spd,
)


@pytest.mark.parametrize("d", [1, 3, 12, 40])
def test_measures_match_numpy(d):
    H = random_spd(np.random.default_rng(d), d, 0.01, 50.0)
    assert logdet(H) == pytest.approx(bf_logdet(H), rel=1e-12, abs=1e-12)
    assert trace_inverse(H) == pytest.approx(bf_trace_inverse(H), rel=1e-10)
    assert spectral(H) == pytest.approx(bf_spectral(H), rel=1e-10)
    assert spectral(H) == pytest.approx(1.0 / np.linalg.eigvalsh(H)[0], rel=1e-10)
    m = all_measures(H)
    assert set(m) == {"logdet", "trace_inverse", "spectral"}
    assert m == {"logdet": logdet(H), "trace_inverse": trace_inverse(H), "spectral": spectral(H)}


def test_spectral_is_largest_covariance_eigenvalue_not_smallest():
    """lambda_max(H^-1) (docs/paper-notes.md, note 4), not Table I's lambda_min(H^-1)."""
    H = np.diag([0.5, 2.0, 8.0])
    assert spectral(H) == pytest.approx(2.0)
    assert trace_inverse(H) == pytest.approx(2.0 + 0.5 + 0.125)
    assert logdet(H) == pytest.approx(np.log(8.0))


def test_measures_reject_matrices_that_are_not_positive_definite():
    H = np.diag([1.0, -1.0, 2.0])
    with pytest.raises(NotPositiveDefiniteError, match="not positive definite"):
        logdet(H)
    with pytest.raises(NotPositiveDefiniteError, match="not positive definite"):
        trace_inverse(H)
    with pytest.raises(InputError, match="not positive definite"):
        spectral(H)


def _check_gains(problem, measure, commits):
    obj = get_objective(measure)
    obj.initialize(problem)
    value, sign = BF_MEASURES[measure]
    Hfs = dense_blocks(problem.features)
    H = problem.prior.copy()
    for f in [None] + list(commits):
        if f is not None:
            obj.commit(f)
            H = H + Hfs[f]
        cand = np.arange(problem.m)
        got = obj.gains(cand)
        v0 = value(H)
        want = np.array([sign * (value(H + Hfs[g]) - v0) for g in cand])
        scale = max(np.abs(want).max(), 1e-300)
        np.testing.assert_allclose(got, want, rtol=1e-7, atol=1e-9 * scale)


@pytest.mark.parametrize("measure", ["logdet", "trace", "spectral"])
def test_low_rank_gains_match_recomputation(measure, small_problem, synthetic_problem):
    """Determinant lemma / Woodbury gains equal the from-scratch measure differences, before and after commits."""
    _check_gains(small_problem, measure, commits=[3, 17, 0])
    _check_gains(synthetic_problem, measure, commits=[1, 4])


def test_spectral_gains_on_the_lanczos_path():
    """n > 64 switches the spectral gain to ARPACK; it must agree with the dense recomputation too."""
    p = nf.random_problem(robots=3, horizon=7, landmarks=25, rng=5)
    assert p.n == 72 and p.m >= 5
    _check_gains(p, "spectral", commits=[0])


def test_objective_registry_and_contract():
    assert set(MEASURES) == {"logdet", "trace", "spectral"}
    for name, cls in MEASURES.items():
        obj = get_objective(name)
        assert isinstance(obj, cls) and obj.name == name
        assert isinstance(obj, Objective)
    assert MEASURES["logdet"].submodular and not MEASURES["trace"].submodular
    mine = MEASURES["trace"]()
    assert get_objective(mine) is mine
    with pytest.raises(InputError, match=r"Unknown measure 'entropy'; choose one of: logdet, trace, spectral"):
        get_objective("entropy")
    with pytest.raises(InputError, match="measure must be a name"):
        get_objective(42)


# ---------------------------------------------------------------------------- Theorem 1
@given(seed=st.integers(0, 2**32 - 1), scale=st.floats(0.01, 100.0), k=st.integers(0, 11))
def test_theorem1_more_connectivity_never_worsens_a_measure(tiny_problem, seed, scale, k):
    """L <= L' (PSD difference) implies rho(H'(Phi)) <= rho(H(Phi)) for all three measures, fixed Phi."""
    p = tiny_problem
    rng = np.random.default_rng(seed)
    selected = rng.choice(p.m, size=k, replace=False)
    extra = scale * random_laplacian_term(rng, robots=3, steps=4)
    q = p.with_prior(p.prior + extra, network=p.network + extra)
    before = all_measures(p.information(selected))
    after = all_measures(q.information(selected))
    tol = 1e-9
    assert after["logdet"] >= before["logdet"] - tol * abs(before["logdet"])
    assert after["trace_inverse"] <= before["trace_inverse"] * (1 + tol)
    assert after["spectral"] <= before["spectral"] * (1 + tol)


@given(seed=st.integers(0, 1000), factor=st.floats(1.0, 20.0))
def test_theorem1_larger_alpha(seed, factor):
    """Scaling every network weight by factor >= 1 (alpha -> factor alpha) in a random scene."""
    s1 = nf.random_scene(robots=2, horizon=2, landmarks=12, rng=seed, alpha=0.5)
    s2 = nf.random_scene(robots=2, horizon=2, landmarks=12, rng=seed, alpha=0.5 * factor)
    p1, p2 = s1.build_problem(), s2.build_problem()
    np.testing.assert_allclose(p2.network, factor * p1.network, rtol=1e-12, atol=1e-12)
    sel = np.arange(p1.m)[::2]
    a, b = all_measures(p1.information(sel)), all_measures(p2.information(sel))
    assert b["logdet"] >= a["logdet"] - 1e-9 * abs(a["logdet"])
    assert b["trace_inverse"] <= a["trace_inverse"] * (1 + 1e-9)
    assert b["spectral"] <= a["spectral"] * (1 + 1e-9)
    if factor > 1.5:  # the network term is not empty: the entropy strictly improves
        assert b["logdet"] > a["logdet"] + 1e-6

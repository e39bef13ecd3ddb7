"""Feature survival probability p_f: expected information p_f H^f everywhere (scores, selectors, files, CLI)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import netfeat as nf
from netfeat.cli import main
from netfeat.errors import InputError, ProblemFileError

#: Every selector with the parameters that make it deterministic given a seed.
SELECTOR_CASES = [
    ("leverage", {}),
    ("leverage", {"draws": 40, "reweight": True}),
    ("uniform", {}),
    ("greedy", {"measure": "logdet"}),
    ("greedy", {"measure": "trace"}),
    ("greedy", {"measure": "spectral"}),
    ("lazy-greedy", {}),
    ("stochastic-greedy", {"measure": "logdet"}),
]
GREEDY_CASES = [c for c in SELECTOR_CASES if "greedy" in c[0]]


@pytest.fixture(scope="module")
def problem() -> nf.Problem:
    p = nf.random_problem(robots=3, horizon=4, landmarks=40, rng=0)
    assert p.m == 18
    return p


def _with_p(problem: nf.Problem, p) -> nf.Problem:
    return problem.with_features(problem.features.with_probability(p))


def _scaled_by_hand(problem: nf.Problem, p: np.ndarray) -> nf.Problem:
    """The same problem with each block multiplied by p_f explicitly and no probability attached."""
    fs = problem.features
    blocks = [fs.block[fs.block_ptr[f]:fs.block_ptr[f + 1]].reshape(fs.sizes[f], fs.sizes[f]) * p[f]
              for f in range(len(fs))]
    scaled = nf.FeatureSet.from_blocks(fs.n, [fs.support(f) for f in range(len(fs))], blocks, ids=fs.ids)
    return problem.with_features(scaled)


def _probabilities(m: int, seed: int = 3) -> np.ndarray:
    p = np.random.default_rng(seed).uniform(0.05, 1.0, m)
    p[[1, 5]] = 1.0
    return p


# --------------------------------------------------------------------------- p_f = 1
def test_probability_one_gives_identical_scores(problem):
    ones = _with_p(problem, np.ones(problem.m))
    a, b = nf.leverage_scores(problem), nf.leverage_scores(ones)
    np.testing.assert_array_equal(a.r, b.r)
    np.testing.assert_array_equal(a.pi, b.pi)
    np.testing.assert_array_equal(problem.information(None), ones.information(None))


@pytest.mark.parametrize("method, params", SELECTOR_CASES)
def test_probability_one_gives_identical_picks(problem, method, params):
    ones = _with_p(problem, np.ones(problem.m))
    a = nf.select(problem, method, budget=6, rng=11, **params)
    b = nf.select(ones, method, budget=6, rng=11, **params)
    np.testing.assert_array_equal(a.selected, b.selected)
    if a.gains is not None:
        np.testing.assert_array_equal(a.gains, b.gains)
    if a.weights is not None:
        np.testing.assert_array_equal(a.weights, b.weights)
    assert a.measures == b.measures
    assert a.certificate == b.certificate


# --------------------------------------------------------------------------- p_f = 0
@pytest.mark.parametrize("method, params", GREEDY_CASES)
def test_zero_probability_is_never_picked_by_greedy(problem, method, params):
    full = nf.select(problem, method, budget=problem.m, rng=0, **params)
    dead = full.selected[:4]  # kill the four features greedy liked best
    p = np.ones(problem.m)
    p[dead] = 0.0
    live = problem.m - len(dead)
    sel = nf.select(_with_p(problem, p), method, budget=live, rng=0, **params)
    assert not set(sel.selected.tolist()) & set(dead.tolist())
    assert len(set(sel.selected.tolist())) == live
    # A budget beyond the live candidates is refused (issue 11): p_f = 0 features are never taken.
    with pytest.raises(nf.InputError, match=f"larger than the {live} usable"):
        nf.select(_with_p(problem, p), method, budget=problem.m, rng=0, **params)


def test_zero_probability_feature_adds_no_information(problem):
    p = np.ones(problem.m)
    p[3] = 0.0
    q = _with_p(problem, p)
    np.testing.assert_array_equal(q.information([3]), problem.prior)
    np.testing.assert_array_equal(q.features.block_of(3), np.zeros((q.features.sizes[3],) * 2))
    np.testing.assert_allclose(q.information(None), problem.information(np.delete(np.arange(problem.m), 3)),
                               rtol=0, atol=1e-12 * np.abs(problem.prior).max())


# --------------------------------------------------------------------------- 0 < p_f < 1
def test_scores_equal_hand_scaled_blocks(problem):
    p = _probabilities(problem.m)
    a, b = nf.leverage_scores(_with_p(problem, p)), nf.leverage_scores(_scaled_by_hand(problem, p))
    # The H^f terms equal the hand-scaled ones; the shared term Tr(H(Theta)^-1 H_tilde) goes in
    # proportion to p_f instead of 1 / m (issue 11: a feature with p_f = 0 scores 0).
    H = _scaled_by_hand(problem, p).information(None)
    tr = np.trace(np.linalg.solve(H, problem.prior))
    np.testing.assert_allclose(a.r, b.r + tr * (p / p.sum() - 1.0 / problem.m), rtol=1e-10, atol=1e-12)
    assert abs(a.r.sum() - problem.n) < 1e-8 * problem.n  # still a partition of Tr(I_n)
    assert not np.allclose(a.r, nf.leverage_scores(problem).r)  # and p_f does change them


# Leverage is left out: its shared term follows p_f (issue 11), so it differs from hand-scaled blocks.
@pytest.mark.parametrize("method, params", [c for c in SELECTOR_CASES if c[0] != "leverage"])
def test_picks_and_measures_equal_hand_scaled_blocks(problem, method, params):
    p = _probabilities(problem.m)
    a = nf.select(_with_p(problem, p), method, budget=6, rng=5, **params)
    b = nf.select(_scaled_by_hand(problem, p), method, budget=6, rng=5, **params)
    np.testing.assert_array_equal(a.selected, b.selected)
    for k, v in b.measures.items():
        assert a.measures[k] == pytest.approx(v, rel=1e-10), k
    assert a.certificate == pytest.approx(b.certificate, rel=1e-8, abs=1e-12)
    if a.gains is not None:
        np.testing.assert_allclose(a.gains, b.gains, rtol=1e-8)
    np.testing.assert_allclose(a.information(), b.information(), rtol=1e-12, atol=1e-12 * problem.prior.max())


def test_measures_scale_with_probability(problem):
    """Dense check of the expected information: H(Phi) = H_tilde + sum p_f H^f."""
    p = _probabilities(problem.m)
    q = _with_p(problem, p)
    chosen = [0, 2, 7]
    dense = problem.prior + sum(p[f] * problem.features.dense(f) for f in chosen)
    np.testing.assert_allclose(q.information(chosen), dense, rtol=1e-13, atol=1e-13 * dense.max())
    assert nf.logdet(q.information(chosen)) < nf.logdet(problem.information(chosen))


def test_subset_keeps_probability(problem):
    p = _probabilities(problem.m)
    sub = _with_p(problem, p).features.subset(np.array([4, 0, 9]))
    np.testing.assert_array_equal(sub.probability, p[[4, 0, 9]])
    np.testing.assert_array_equal(sub.block_of(0), problem.features.block_of(4) * p[4])


# --------------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    "p, match",
    [
        (np.full(18, 1.5), r"\[0, 1\]"),
        (np.full(18, -0.1), r"\[0, 1\]"),
        (np.full(18, np.nan), "non-finite"),
        (np.ones(17), "shape"),
    ],
)
def test_bad_probability_rejected(problem, p, match):
    with pytest.raises(InputError, match=match):
        problem.features.with_probability(p)


# --------------------------------------------------------------------------- files and CLI
def test_file_round_trip_keeps_probability(tmp_path, problem):
    p = _probabilities(problem.m)
    q = _with_p(problem, p)
    path = nf.save_problem(tmp_path / "p.npz", q)
    back = nf.load_problem(path)
    np.testing.assert_array_equal(back.features.probability, p)
    np.testing.assert_array_equal(back.features.block, problem.features.block)  # raw H^f is stored, not p_f H^f
    np.testing.assert_array_equal(nf.leverage_scores(back).r, nf.leverage_scores(q).r)
    with np.load(path) as data:
        np.testing.assert_array_equal(data["feature_probability"], p)
    nf.save_problem(tmp_path / "plain.npz", problem)
    with np.load(tmp_path / "plain.npz") as data:
        assert "feature_probability" not in data.files
    assert nf.load_problem(tmp_path / "plain.npz").features.probability is None


def test_file_with_bad_probability_is_rejected(tmp_path, problem):
    path = nf.save_problem(tmp_path / "p.npz", problem)
    with np.load(path) as data:
        arrays = dict(data)
    arrays["feature_probability"] = np.full(problem.m, 2.0)
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(ProblemFileError, match="feature_probability"):
        nf.load_problem(tmp_path / "bad.npz")


@pytest.mark.parametrize("method, extra", [("greedy", ["--measure", "trace"]), ("lazy-greedy", []), ("leverage", [])])
def test_cli_select_on_a_file_with_probability(tmp_path, capsys, problem, method, extra):
    p = _probabilities(problem.m)
    p[0] = 0.0
    q = _with_p(problem, p)
    path = nf.save_problem(tmp_path / "p.npz", q)
    rc = main(["select", str(path), "--method", method, "--budget", "5", "--seed", "4", "--json", *extra])
    out = capsys.readouterr().out
    assert rc == 0
    got = json.loads(out)
    params = {"measure": "trace"} if extra else {}
    want = nf.select(q, method, budget=5, rng=4, **params)
    assert got["selected"] == want.selected.tolist()
    assert got["measures"]["logdet"] == pytest.approx(want.measures["logdet"], rel=1e-12)
    if method != "leverage":
        assert 0 not in got["selected"]
    rc = main(["scores", str(path), "--json"])
    assert rc == 0
    np.testing.assert_allclose(json.loads(capsys.readouterr().out)["scores"], nf.leverage_scores(q).r, rtol=1e-15)

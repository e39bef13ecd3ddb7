"""Selectors: greedy against brute-force greedy, lazy and stochastic greedy against greedy,
the samplers' two modes, golden picks, determinism and bad input."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.stats

import netfeat as nf
from netfeat import InputError, Problem, get_selector, leverage_scores, select
from netfeat.selection import (
    SELECTORS,
    TIE_RTOL,
    Greedy,
    LazyGreedy,
    LeverageSampler,
    Selection,
    Selector,
    StochasticGreedy,
    UniformSampler,
    draw_distinct,
)
from reference import BF_MEASURES, bf_certificate, bf_logdet, bf_spectral, bf_trace_inverse, brute_greedy, dense_blocks

MEASURE_NAMES = ["logdet", "trace", "spectral"]


def _with_duplicates(problem: Problem, order) -> Problem:
    """The same prior with candidates ``problem.features[order]``: repeated entries are exact copies."""
    return problem.with_features(problem.features.subset(np.asarray(order)))


@pytest.fixture(scope="module")
def dup_problem(tiny_problem) -> Problem:
    # 11 originals, with 0, 3, 5 and 7 repeated (5 three times), interleaved
    order = [0, 1, 2, 0, 3, 4, 5, 3, 6, 5, 7, 8, 9, 5, 10, 7]
    return _with_duplicates(tiny_problem, order)


def test_tie_rule_is_the_documented_one():
    assert TIE_RTOL == 1e-10  # reference.bf_pick hard-codes the same rule


# ---------------------------------------------------------------------------- greedy == brute force
@pytest.mark.parametrize("measure", MEASURE_NAMES)
@pytest.mark.parametrize("which,k", [("tiny_problem", 6), ("small_problem", 7), ("synthetic_problem", 5),
                                     ("dup_problem", 10)])
def test_greedy_equals_brute_force_greedy(measure, which, k, request):
    p = request.getfixturevalue(which)
    want, want_gains = brute_greedy(p.prior, dense_blocks(p.features), k, measure)
    sel = Greedy(measure).select(p, k)
    assert sel.selected.tolist() == want
    np.testing.assert_allclose(sel.gains, want_gains, rtol=1e-7, atol=1e-10 * np.abs(want_gains).max())
    assert sel.params == {"measure": measure, "budget": k}


@pytest.mark.parametrize("measure", MEASURE_NAMES)
def test_ties_go_to_the_lowest_position(measure, dup_problem):
    """Copies of one feature have equal gains until one is taken: the earlier copy must come first."""
    copies = {0: [0, 3], 3: [4, 7], 5: [6, 9, 13], 7: [10, 15]}
    picks = Greedy(measure).select(dup_problem, dup_problem.m).selected.tolist()
    assert sorted(picks) == list(range(dup_problem.m))
    for positions in copies.values():
        order = [picks.index(q) for q in positions]
        assert order == sorted(order), (measure, positions, picks)


@pytest.mark.parametrize("measure", MEASURE_NAMES)
def test_rounding_level_differences_are_ties(measure, tiny_problem):
    """A copy scaled by 1 + 1e-12 gains 1e-12 more: a tie by the documented rule, so the lower position wins."""
    fs = tiny_problem.features
    best = Greedy(measure).select(tiny_problem, 1).selected[0]
    order = [f for f in range(len(fs)) if f != best] + [best]  # the original goes last...
    supports = [fs.support(f) for f in order] + [fs.support(best)]
    blocks = [fs.block_of(f) for f in order] + [fs.block_of(best) * (1 + 1e-12)]  # ...and a copy after it
    p = tiny_problem.with_features(nf.FeatureSet.from_blocks(fs.n, supports, blocks))
    first = len(order) - 1
    picks = Greedy(measure).select(p, 2).selected.tolist()
    assert picks[0] == first
    if measure == "logdet":
        assert LazyGreedy().select(p, 2).selected.tolist() == picks
    assert StochasticGreedy(measure, epsilon=1e-12).select(p, 2, rng=0).selected.tolist() == picks


# ---------------------------------------------------------------------------- lazy greedy
@pytest.mark.parametrize("seed", range(6))
def test_lazy_greedy_equals_greedy(seed):
    p = nf.random_problem(robots=3, horizon=3, landmarks=40, rng=seed)
    k = min(p.m, 9)
    lazy = LazyGreedy().select(p, k)
    greedy = Greedy("logdet").select(p, k)
    assert lazy.selected.tolist() == greedy.selected.tolist()
    np.testing.assert_allclose(lazy.gains, greedy.gains, rtol=1e-9)
    # lazy evaluation pays off: fewer gain evaluations than greedy's k m - k(k-1)/2
    assert lazy.params["evaluations"] < k * p.m - k * (k - 1) // 2


def test_lazy_greedy_with_ties_equals_greedy(dup_problem, synthetic_problem):
    for p in (dup_problem, _with_duplicates(synthetic_problem, [3, 3, 0, 1, 3, 2, 1, 4, 5, 6, 7, 8, 0])):
        for k in (1, 5, p.m):
            assert LazyGreedy("logdet").select(p, k).selected.tolist() == Greedy("logdet").select(p, k).selected.tolist()


def test_lazy_greedy_needs_a_submodular_measure():
    for measure in ("trace", "spectral"):
        with pytest.raises(InputError, match="lazy-greedy needs a submodular measure"):
            LazyGreedy(measure)


# ---------------------------------------------------------------------------- stochastic greedy
@pytest.mark.parametrize("measure", MEASURE_NAMES)
def test_stochastic_greedy_with_full_subsets_is_greedy(measure, small_problem, dup_problem):
    for p, k in ((small_problem, 6), (dup_problem, 8)):
        sg = StochasticGreedy(measure, epsilon=1e-12)
        assert sg.subset_size(p.m, k) >= p.m
        got = sg.select(p, k, rng=np.random.default_rng(5))
        assert got.selected.tolist() == Greedy(measure).select(p, k).selected.tolist()


def test_stochastic_greedy_subset_size_and_gains(small_problem):
    p = small_problem
    sg = StochasticGreedy("trace", epsilon=0.2)
    assert sg.subset_size(25, 5) == int(np.ceil(25 / 5 * np.log(1 / 0.2))) == 9
    assert sg.subset_size(3, 100) == 1
    sel = sg.select(p, 5, rng=3)
    assert sel.params["subset_size"] == 9
    # each recorded gain is the true improvement of Tr(H^-1) given the earlier picks
    Hfs = dense_blocks(p.features)
    H = p.prior.copy()
    for f, g in zip(sel.selected, sel.gains):
        new = H + Hfs[f]
        assert g == pytest.approx(bf_trace_inverse(H) - bf_trace_inverse(new), rel=1e-7)
        H = new
    with pytest.raises(InputError, match=r"'epsilon' parameter must be in the range \(0, 1\)"):
        StochasticGreedy(epsilon=0.0)


# ---------------------------------------------------------------------------- golden picks
GOLDEN = {
    # random_problem(robots=3, horizon=4, landmarks=60, rng=0) (n = 45, m = 25), budget 6, rng=0
    ("leverage", ()): [17, 6, 0, 20, 23, 16],
    ("uniform", ()): [15, 6, 1, 0, 20, 22],
    ("greedy", (("measure", "logdet"),)): [24, 12, 17, 19, 5, 11],
    ("greedy", (("measure", "trace"),)): [24, 12, 2, 8, 13, 5],
    ("greedy", (("measure", "spectral"),)): [17, 18, 9, 24, 4, 12],
    ("lazy-greedy", ()): [24, 12, 17, 19, 5, 11],
    ("stochastic-greedy", ()): [20, 24, 17, 12, 5, 6],
    ("stochastic-greedy", (("measure", "trace"), ("epsilon", 0.3))): [17, 12, 24, 6, 13, 18],
}


@pytest.mark.parametrize("method,params", list(GOLDEN), ids=lambda v: str(v))
def test_golden_picks(method, params, small_problem):
    sel = select(small_problem, method, budget=6, rng=0, **dict(params))
    assert sel.selected.tolist() == GOLDEN[(method, params)]


def test_golden_picks_draw_mode(small_problem):
    sel = select(small_problem, "leverage", budget=None, rng=0, draws=10)
    assert sel.draws == 10
    assert sel.selected.tolist() == [17, 6, 0, 20, 23, 16, 18, 13, 24]
    sel = select(small_problem, "uniform", budget=None, rng=0, draws=10)
    assert sel.draws == 10
    assert sel.selected.tolist() == [15, 6, 1, 0, 20, 22, 18, 13, 23]


# ---------------------------------------------------------------------------- determinism
@pytest.mark.parametrize("method", ["leverage", "uniform", "stochastic-greedy"])
def test_same_seed_same_picks(method, small_problem):
    a = select(small_problem, method, budget=8, rng=11).selected.tolist()
    b = select(small_problem, method, budget=8, rng=11).selected.tolist()
    c = select(small_problem, method, budget=8, rng=np.random.default_rng(11)).selected.tolist()
    d = select(small_problem, method, budget=8, rng=np.random.default_rng(11)).selected.tolist()
    assert a == b == c == d
    others = {tuple(select(small_problem, method, budget=8, rng=s).selected.tolist()) for s in range(12, 20)}
    assert len(others | {tuple(a)}) > 2  # the seed matters


def test_a_generator_is_consumed_not_copied(small_problem):
    g = np.random.default_rng(4)
    a = select(small_problem, "uniform", budget=5, rng=g).selected.tolist()
    b = select(small_problem, "uniform", budget=5, rng=g).selected.tolist()
    assert a != b
    assert a == select(small_problem, "uniform", budget=5, rng=4).selected.tolist()


# ---------------------------------------------------------------------------- samplers
@pytest.mark.parametrize("cls", [LeverageSampler, UniformSampler])
def test_sampler_modes(cls, small_problem):
    p = small_problem
    for q in (1, 3, 17, 100, 150):  # 100 and 150 exceed one internal batch of draws
        sel = cls(draws=q).select(p, None, rng=q)
        assert sel.draws == q
        assert 1 <= len(sel.selected) <= min(q, p.m)
        assert len(set(sel.selected.tolist())) == len(sel.selected)
        assert sel.weights is None and sel.gains is None
    # draws and a budget: stop as soon as the budget is reached
    sel = cls(draws=1000).select(p, 4, rng=1)
    assert len(sel.selected) == 4 and 4 <= sel.draws < 1000
    # budget mode: exactly k distinct, however many draws that takes
    for k in (1, 5, p.m):
        sel = cls().select(p, k, rng=k)
        assert len(sel.selected) == k and len(set(sel.selected.tolist())) == k
        assert sel.draws >= k
    # a budget-mode draw sequence is the prefix of a longer one with the same seed
    full = cls(draws=400).select(p, None, rng=9).selected.tolist()
    assert cls().select(p, 7, rng=9).selected.tolist() == full[:7]


def test_reweighting_is_count_over_q_pi(small_problem):
    p = small_problem
    pi = leverage_scores(p).pi
    for q in (5, 40, 300):
        sel = LeverageSampler(draws=q, reweight=True).select(p, None, rng=q)
        counts = sel.weights * q * pi[sel.selected]
        np.testing.assert_allclose(counts, np.round(counts), atol=1e-9)
        assert np.all(np.round(counts) >= 1) and np.round(counts).sum() == q
        # the weights enter H(Phi)
        Hfs = dense_blocks(p.features)
        H = p.prior + sum(w * Hfs[f] for f, w in zip(sel.selected, sel.weights))
        np.testing.assert_allclose(sel.information(), H, atol=1e-9)
    sel = UniformSampler(draws=50, reweight=True).select(p, None, rng=0)
    counts = sel.weights * 50 / p.m
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-9)
    assert np.round(counts).sum() == 50
    # off by default: the paper's algorithm adds H^f unweighted
    assert LeverageSampler(draws=40).select(p, None, rng=40).weights is None


def test_leverage_draw_frequencies_match_pi(small_problem):
    """Seeded Monte Carlo: q = 20000 draws, chi-square goodness of fit to pi.

    With a correct sampler a seed fails at level 1e-3 with probability 1e-3; the seed is
    fixed, so the test is deterministic.  Against the uniform law the same counts are
    rejected overwhelmingly, which shows the test has power at this q.
    """
    p = small_problem
    pi = leverage_scores(p).pi
    q = 20_000
    sel = LeverageSampler(draws=q, reweight=True).select(p, None, rng=2024)
    counts = np.zeros(p.m)
    counts[sel.selected] = np.round(sel.weights * q * pi[sel.selected])
    assert counts.sum() == q
    expected = q * pi / pi.sum()
    assert expected.min() > 5  # the chi-square approximation holds
    assert scipy.stats.chisquare(counts, expected).pvalue > 1e-3
    assert scipy.stats.chisquare(counts, np.full(p.m, q / p.m)).pvalue < 1e-6
    assert np.abs(counts / q - pi).max() < 4 * np.sqrt(pi.max() / q)


def test_draw_distinct_cannot_exceed_support():
    rng = np.random.default_rng(0)
    with pytest.raises(InputError, match="Cannot draw 3 distinct features: only 2 candidates"):
        draw_distinct(np.array([0.5, 0.5, 0.0]), rng, budget=3, draws=None)
    chosen, made, counts = draw_distinct(np.array([0.0, 1.0, 0.0]), rng, budget=None, draws=7)
    assert chosen.tolist() == [1] and made == 7 and counts.tolist() == [7.0]


# ---------------------------------------------------------------------------- the result object
def test_selection_result(small_problem):
    p = small_problem
    sel = select(p, "greedy", budget=4, measure="trace")
    assert isinstance(sel, Selection)
    np.testing.assert_array_equal(sel.ids, p.features.ids[sel.selected])
    Hfs = dense_blocks(p.features)
    HP = p.prior + sum(Hfs[f] for f in sel.selected)
    np.testing.assert_allclose(sel.information(), HP, atol=1e-9)
    assert sel.measures["logdet"] == pytest.approx(bf_logdet(HP), rel=1e-10)
    assert sel.measures["trace_inverse"] == pytest.approx(bf_trace_inverse(HP), rel=1e-9)
    assert sel.measures["spectral"] == pytest.approx(bf_spectral(HP), rel=1e-9)
    assert sel.certificate == pytest.approx(bf_certificate(p.prior + sum(Hfs), HP), rel=1e-8)
    d = sel.to_dict()
    assert {"method", "selected", "ids", "gains", "measures", "certificate", "seconds"} <= set(d)
    assert d["selected"] == sel.selected.tolist() and d["method"] == "greedy"
    assert sel.seconds >= 0


class CoverageObjective:
    """A toy objective through the public contract: number of new states a feature touches."""

    name = "coverage"

    def initialize(self, problem):
        self.problem, self.covered = problem, set()

    def gains(self, candidates):
        fs = self.problem.features
        return np.array([len(set(fs.support(f).tolist()) - self.covered) for f in candidates], dtype=float)

    def commit(self, f):
        self.covered |= set(self.problem.features.support(f).tolist())


def test_custom_objective_through_the_contract(small_problem):
    obj = CoverageObjective()
    assert isinstance(obj, nf.Objective)
    sel = Greedy(obj).select(small_problem, 3)
    sizes = small_problem.features.sizes
    assert sel.selected[0] == int(np.flatnonzero(sizes == sizes.max())[0])
    assert sel.gains[0] == sizes.max()
    assert np.all(np.diff(sel.gains) <= 0)


# ---------------------------------------------------------------------------- bad input
def test_registry():
    assert set(SELECTORS) == {"leverage", "uniform", "greedy", "lazy-greedy", "stochastic-greedy", "decentralized-leverage"}
    for name, cls in SELECTORS.items():
        s = get_selector(name)
        assert isinstance(s, cls) and s.name == name and isinstance(s, Selector)
    g = Greedy("spectral")
    assert get_selector(g) is g
    with pytest.raises(InputError, match=r"Unknown method 'greddy'; choose one of: leverage, uniform, greedy"):
        get_selector("greddy")
    with pytest.raises(InputError, match="Bad parameters for method 'greedy'"):
        get_selector("greedy", draws=3)
    with pytest.raises(InputError, match="Unknown measure 'logdeth'"):
        get_selector("greedy", measure="logdeth")
    with pytest.raises(InputError, match="Parameters can only be given with a method name"):
        get_selector(g, measure="trace")
    with pytest.raises(InputError, match="method must be a name"):
        get_selector(3.5)
    with pytest.raises(InputError, match=r"'draws' parameter must be an int in the range \[1, 100000000\]"):
        get_selector("leverage", draws=0)


@pytest.mark.parametrize("method", list(SELECTORS))
@pytest.mark.parametrize("budget", [0, -1, 26, 2.5, True, "3"])
def test_bad_budget(method, budget, small_problem):
    with pytest.raises(InputError, match=r"'budget' must be an int in the range \[1, 25\]"):
        select(small_problem, method, budget=budget, rng=0)


@pytest.mark.parametrize("method", list(SELECTORS))
def test_missing_budget(method, small_problem):
    with pytest.raises(InputError, match="A budget .* is required"):
        select(small_problem, method, budget=None, rng=0)


@pytest.mark.parametrize("method", ["leverage", "uniform", "stochastic-greedy"])
@pytest.mark.parametrize("rng,match", [("abc", "rng must be None, a non-negative int seed or a numpy.random.Generator"),
                                       (1.5, "rng must be None"),
                                       (np.random.RandomState(0), "got RandomState instead"),
                                       (-3, "seed must be a non-negative integer")])
def test_bad_rng(method, rng, match, small_problem):
    with pytest.raises(InputError, match=match):
        select(small_problem, method, budget=3, rng=rng)


def test_no_candidates():
    p = Problem(np.eye(3), nf.FeatureSet.from_blocks(3, [], []))
    for method in SELECTORS:
        with pytest.raises(InputError, match="no candidate features"):
            select(p, method, budget=1)


def test_greedy_gains_are_measure_differences(tiny_problem):
    """The recorded gain of each pick is the improvement of the measure it was chosen for."""
    p = tiny_problem
    Hfs = dense_blocks(p.features)
    for measure in MEASURE_NAMES:
        value, sign = BF_MEASURES[measure]
        sel = Greedy(measure).select(p, 4)
        H = p.prior.copy()
        for f, g in zip(sel.selected, sel.gains):
            assert g > 0
            assert g == pytest.approx(sign * (value(H + Hfs[f]) - value(H)), rel=1e-7)
            H = H + Hfs[f]

"""Issue 11, cause 9 and 8: bad priors, p_f = 0 and non-finite gains get netfeat errors."""

from __future__ import annotations

import dataclasses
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


# --- one CSR validator for files and callers: no segfault, no shared or mutated caller arrays ----

import subprocess  # noqa: E402
import sys  # noqa: E402

import scipy.sparse as sp  # noqa: E402
from hypothesis import given, settings, strategies as st  # noqa: E402

from netfeat.errors import ProblemFileError  # noqa: E402
from netfeat.io import load_problem, save_problem  # noqa: E402
from netfeat.validation import check_csr_arrays, check_sparse_matrix  # noqa: E402


@pytest.fixture(scope="module")
def v2_arrays(base, tmp_path_factory):
    f = tmp_path_factory.mktemp("v2") / "s.npz"
    save_problem(f, Problem(sp.csr_matrix(base.prior), base.features))
    with np.load(f) as z:
        return {k: z[k] for k in z.files}


def _uint64_far(a):
    a = a.astype(np.uint64)
    a[3] = a[-1] + 10**6  # non-monotone; np.diff on uint64 wraps and calls it increasing
    return a


def _uint64_wrap(a):
    a = a.astype(np.uint64)
    a[-1] = 2**64 - 1
    return a


_CRAFTED = [  # (key, change, what the one line must name)
    ("prior_indptr", _uint64_far, "non-decreasing"),
    ("prior_indptr", _uint64_wrap, "int64 range"),
    ("prior_indptr", lambda a: np.where(np.arange(len(a)) == 5, a[4] - 3, a), "non-decreasing"),
    ("prior_indptr", lambda a: np.where(np.arange(len(a)) == len(a) - 1, a[-1] + 7, a), "must end at"),
    ("prior_indptr", lambda a: a + 1, "must start at 0"),
    ("prior_indices", lambda a: np.where(np.arange(len(a)) == 7, 10**6, a), r"outside \[0, "),
    ("prior_indices", lambda a: np.where(np.arange(len(a)) == 7, 2**64 - 1, a).astype(np.uint64), "int64 range"),
    ("prior_indices", lambda a: a.astype(np.float64), "must hold integers"),
    ("prior_data", lambda a: a[:-1], "as many entries"),
    ("prior_data", lambda a: a * (1 + 1j), "real numbers"),
    ("prior_shape", lambda a: np.array([2**64 - 1] * 2, dtype=np.uint64), "below 2\\*\\*63"),
]


@pytest.mark.slow
@pytest.mark.parametrize("key,change,match", _CRAFTED)
def test_crafted_v2_file_is_one_line_in_a_subprocess(tmp_path, v2_arrays, key, change, match):
    arrays = dict(v2_arrays)
    arrays[key] = change(arrays[key])
    f = tmp_path / "crafted.npz"
    np.savez(f, **arrays)
    r = subprocess.run([sys.executable, "-m", "netfeat", "scores", str(f)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2, (r.returncode, r.stderr[-500:])  # -11 was the segfault
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr and r.stdout == ""
    assert key in r.stderr
    with pytest.raises(ProblemFileError, match=match):
        load_problem(f)


_API_CRASH = """
import numpy as np, scipy.sparse as sp, sys
from netfeat import Problem
from netfeat.errors import NetfeatError
from netfeat.scenarios import random_problem
p = random_problem(robots=2, horizon=3, landmarks=40, rng=1)
A = sp.csr_matrix(p.prior)
if sys.argv[1] == "indptr":
    A.indptr[3] = A.nnz + 10**6
else:
    A.indices[5] = 10**6
try:
    Problem(A, p.features)
except NetfeatError as exc:
    print(type(exc).__name__, exc)
"""


@pytest.mark.slow
@pytest.mark.parametrize("case,match", [("indptr", "non-decreasing"), ("indices", "outside")])
def test_caller_csr_beyond_its_data_is_an_input_error_in_a_subprocess(case, match):
    r = subprocess.run([sys.executable, "-c", _API_CRASH, case], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stderr == "", (r.returncode, r.stderr[-500:])  # -11 / RuntimeError before
    assert r.stdout.startswith("InputError") and match in r.stdout


def _csr_parts(A):
    return A.data, A.indices, A.indptr, A.shape


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 7), st.integers(0, 30), st.integers(0, 2**31 - 1))
def test_csr_validator_canonicalises_a_copy_like_scipy(n, nnz, seed):
    g = np.random.default_rng(seed)
    rows, cols = np.sort(g.integers(0, n, nnz)), g.integers(0, n, nnz)  # repeats and unsorted columns
    vals = g.normal(size=nnz)
    ptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=n))])
    parts = [vals, cols.astype(np.int32), ptr.astype(np.uint64)]
    before = [a.copy() for a in parts]
    for a in parts:
        a.flags.writeable = False  # read-only caller arrays work
    A = check_csr_arrays(*parts, (n, n), "A")
    dense = np.zeros((n, n))
    np.add.at(dense, (rows, cols), vals)
    np.testing.assert_allclose(A.toarray(), dense, rtol=1e-13, atol=1e-13)
    assert A.has_canonical_format and A.dtype == np.float64
    for a, b in zip(parts, before):
        assert np.array_equal(a, b) and not np.shares_memory(a, A.data) and not np.shares_memory(a, A.indices)
    for fmt in ("csc", "coo", "lil", "dok", "bsr"):
        np.testing.assert_allclose(check_sparse_matrix(sp.csr_matrix(dense).asformat(fmt), "A").toarray(), dense)


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 6), st.lists(st.integers(-3, 40), min_size=0, max_size=8), st.integers(0, 2**31 - 1))
def test_csr_validator_refuses_any_broken_indptr(n, ptr, seed):
    """A random indptr is either a valid structure or an InputError, never a scipy call on bad data."""
    nnz = 6
    idx = np.random.default_rng(seed).integers(0, n, nnz)
    p = np.asarray(ptr, dtype=np.int64)
    valid = len(p) == n + 1 and p[0] == 0 and p[-1] == nnz and np.all(np.diff(p) >= 0)
    if valid:
        assert check_csr_arrays(np.ones(nnz), idx, p, (n, n), "A").nnz <= nnz
    else:
        with pytest.raises(InputError, match="A.indptr"):
            check_csr_arrays(np.ones(nnz), idx, p, (n, n), "A")


def test_caller_csr_is_copied_not_canonicalised_in_place(base):
    A = sp.csr_matrix(base.prior)
    # a duplicate entry: the first stored value split in two, so the matrix is unchanged
    k = 0
    data = np.insert(A.data, k, 0.5 * A.data[k])
    data[k + 1] *= 0.5
    indices = np.insert(A.indices, k, A.indices[k])
    indptr = A.indptr.copy()
    indptr[1:] += 1
    B = sp.csr_matrix((data, indices, indptr), shape=A.shape)
    kept = [a.copy() for a in _csr_parts(B)[:3]]
    for a in _csr_parts(B)[:3]:
        a.flags.writeable = False
    p = Problem(B, base.features)
    assert B.nnz == A.nnz + 1 and all(np.array_equal(a, b) for a, b in zip(_csr_parts(B)[:3], kept))
    assert p.prior.nnz == A.nnz and not np.shares_memory(p.prior.data, B.data)
    np.testing.assert_allclose(p.prior.toarray(), base.prior, rtol=1e-15)
    D = sp.csr_matrix(base.dynamics)
    q = Problem(A, base.features, dynamics=D, network=np.array(base.network))
    A.data[:] = 0.0  # later edits by the caller do not reach the Problem
    D.data[:] = 0.0
    assert q.prior.nnz and np.abs(q.prior.data).max() > 0 and np.abs(q.dynamics.data).max() > 0


def test_dense_arrays_are_not_shared_either(base):
    H = np.array(base.prior)
    for validate in (True, False):
        p = Problem(H, base.features, network=H, validate=validate)
        assert not np.shares_memory(p.prior, H) and not np.shares_memory(p.network, H)
    assert base.with_features(base.features).prior is base.prior  # no copy among Problems


@pytest.mark.parametrize("part", ["prior", "dynamics", "network"])
def test_copy_false_keeps_the_arrays_and_still_checks_them(base, part):
    """``copy=False`` (arrays made for the Problem) shares them, but refuses a NaN all the same."""
    kw = {"prior": np.array(base.prior), "dynamics": np.array(base.dynamics), "network": np.array(base.network)}
    p = Problem(features=base.features, validate=False, copy=False, **kw)
    assert all(getattr(p, k) is kw[k] for k in kw)
    assert dataclasses.replace(p, validate=False).prior is not kw["prior"]  # replace copies again
    kw[part][0, 0] = np.nan
    with pytest.raises(InputError, match=f"'{part}' contains 1 non-finite"):
        Problem(features=base.features, validate=False, copy=False, **kw)


@pytest.mark.parametrize("part", ["prior", "dynamics", "network"])
@pytest.mark.parametrize("bad", ["complex", "nan"])
def test_complex_or_nan_sparse_matrices_are_refused(base, part, bad):
    M = sp.csr_matrix(base.prior if part == "prior" else getattr(base, part)).astype(complex if bad == "complex" else float)
    if bad == "nan":
        M.data[0] = np.nan
    kw = {"prior": sp.csr_matrix(base.prior), "features": base.features, part: M}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InputError, match="real numbers" if bad == "complex" else "non-finite"):
            Problem(**kw)


def test_scipy_value_errors_become_input_errors(base):
    A = sp.coo_matrix(base.prior)
    A.row = A.row[:-1]  # scipy would refuse it with a bare ValueError
    with pytest.raises(InputError, match="same length"):
        Problem(A, base.features)
    B = sp.bsr_matrix(base.dynamics, blocksize=(3, 3))
    B.indptr[1] = B.indptr[2] + 5  # scipy's conversion raises a bare ValueError
    with pytest.raises(InputError, match="not a usable sparse matrix"):
        Problem(sp.csr_matrix(base.prior), base.features, dynamics=B)


# --- one InputError for any non-Problem argument ------------------------------------------------

import netfeat as nf  # noqa: E402
from netfeat.selection import SELECTORS  # noqa: E402

_PROBLEM_TAKERS = {
    "leverage_scores": lambda x: nf.leverage_scores(x),
    "certificate": lambda x: nf.certificate(x, [0]),
    "save_problem": lambda x: nf.save_problem("never-written.npz", x),
    "select": lambda x: nf.select(x, "greedy", 1),
    **{f"{name}.select": (lambda x, c=cls: c().select(x, 1)) for name, cls in SELECTORS.items()},
}


@pytest.mark.parametrize("bad", ["abc", None, 3, [[1.0]], np.eye(2)])
@pytest.mark.parametrize("call", sorted(_PROBLEM_TAKERS))
def test_non_problem_argument_is_one_input_error(call, bad, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError, match=r"needs a netfeat\.Problem; got \w+ instead"):
        _PROBLEM_TAKERS[call](bad)
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("fn", [nf.logdet, nf.trace_inverse, nf.spectral, nf.all_measures])
@pytest.mark.parametrize("bad,match", [("abc", "real numbers"), ([[1.0, 2.0, 3.0]], "square"),
                                       (np.eye(2) * 1j, "real numbers"), ([[np.nan]], "non-finite")])
def test_measures_refuse_text_complex_nan_and_non_square(fn, bad, match):
    with pytest.raises(InputError, match=match):
        fn(bad)


# --- extreme noise, a broken GTSAM install, greedy at extreme scales -----------------------------

from netfeat.errors import ConfigError  # noqa: E402


@pytest.mark.parametrize("sigma", [1e-300, 1e-7, 0.0])
def test_sigma_angle_below_a_thousandth_of_a_pixel_is_refused(sigma):
    from netfeat.scenarios.paper import PaperScenario

    with pytest.raises(ConfigError, match=r"'sigma_angle' parameter must be in the range \[1e-06"):
        PaperScenario(world="nonlinear", sigma_angle=sigma)
    assert PaperScenario(world="nonlinear", sigma_angle=1e-6).sigma_angle == 1e-6


def test_filter_weight_of_a_tiny_sigma_angle_is_an_input_error_not_overflow():
    from netfeat.estimation.measurements import bearing_weight

    assert bearing_weight(0.5) == 4.0
    with pytest.raises(InputError, match="overflows float64"):
        bearing_weight(1e-300)


_BROKEN_GTSAM = """
import sys
from netfeat.estimation.gtsam_support import gtsam_available
print(gtsam_available())
sys.exit(__import__("netfeat.cli", fromlist=["main"]).main(["run", "--config", sys.argv[1], "--out", sys.argv[2]]))
"""


@pytest.mark.slow
def test_broken_gtsam_install_is_the_one_line_hint(tmp_path):
    fake = tmp_path / "site" / "gtsam"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text('raise ImportError("libgtsam.so.4: cannot open shared object file")\n')
    cfg = tmp_path / "c.toml"
    cfg.write_text('[scenario]\nworld = "nonlinear"\nestimator = "isam2"\n')
    env = {**__import__("os").environ, "PYTHONPATH": str(tmp_path / "site")}
    r = subprocess.run([sys.executable, "-c", _BROKEN_GTSAM, str(cfg), str(tmp_path / "runs")], capture_output=True,
                       text=True, timeout=120, env=env)
    assert r.returncode == 2 and r.stdout.strip() == "False", (r.returncode, r.stdout, r.stderr[-400:])
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert 'pip install ".[gtsam]"' in r.stderr and "libgtsam.so.4" in r.stderr


@pytest.mark.parametrize("scale", [1e300, 1e-300])
@pytest.mark.parametrize("method,measure", [("greedy", "logdet"), ("greedy", "trace"), ("greedy", "spectral"),
                                            ("lazy-greedy", "logdet"), ("stochastic-greedy", "trace")])
def test_greedy_at_extreme_scales_gives_no_warning_lines(base, scale, method, measure):
    fs = base.features
    for prior_scale in (1.0, scale):
        p = Problem(base.prior * prior_scale, FeatureSet(fs.n, fs.ptr, fs.index, fs.block_ptr, fs.block * scale,
                                                         ids=fs.ids))
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a RuntimeWarning fails the test
            try:
                sel = get_selector(method, measure=measure).select(p, 3, rng=0)
            except NetfeatError:
                continue  # the clean one-line refusal
            sel.measures, sel.certificate


@pytest.mark.parametrize("selected,weights,match", [(["a"], None, "'selected' must hold integers"),
                                                    ([[0]], None, "1-D"), ([0.5], None, "must hold integers"),
                                                    ([0], ["x"], "'weights' must hold real numbers"),
                                                    ([0, 1], [1.0], "'weights' must have shape")])
def test_information_refuses_bad_positions_and_weights(base, selected, weights, match):
    for fn in (base.information, base.information_sparse):
        with pytest.raises(InputError, match=match):
            fn(selected, weights)

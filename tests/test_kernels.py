"""Compiled kernels (netfeat.kernels) against the numpy path they replace, and the backend switch."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, strategies as st
from hypothesis.extra import numpy as hnp

import netfeat as nf
from netfeat import InputError, kernels
from netfeat._linalg import blas_threads
from netfeat.measures import LogDetObjective
from netfeat.selection import LazyGreedy

pytest.importorskip("numba")
comp = kernels.numba_kernels()
greedy = kernels.greedy_kernels()
pytestmark = pytest.mark.skipif(comp is None, reason="the numpy path is selected (NETFEAT_KERNELS=numpy)")


def _generic(problem: nf.Problem, rng) -> nf.Problem:
    """The problem with every block rotated on its support: no bearing structure (the s x s form)."""
    fs = problem.features
    blocks = []
    for f in range(len(fs)):
        s = fs.sizes[f]
        Q = np.linalg.qr(rng.standard_normal((s, s)))[0]
        B = Q @ fs.block_of(f) @ Q.T
        blocks.append((0.5 * (B + B.T)).ravel())
    new = nf.FeatureSet(fs.n, fs.ptr, fs.index, fs.block_ptr, np.concatenate(blocks), ids=fs.ids, validate=False)
    return problem.with_features(new)


def _objective_after_picks(problem, picks):
    obj = LogDetObjective()
    obj.initialize(problem)
    obj.gains(np.arange(problem.m))
    for f in picks:
        obj.commit(f)
    return obj


@pytest.mark.parametrize("generic", [False, True])
@pytest.mark.parametrize("seed", range(3))
def test_kernel_gains_equal_numpy_gains(seed, generic):
    p = nf.random_problem(robots=3, horizon=4, landmarks=60, rng=seed)
    if generic:
        p = _generic(p, np.random.default_rng(seed))
    obj = _objective_after_picks(p, [0, 3])
    bound = np.zeros(p.m)
    stamp = np.full(p.m, 7, dtype=np.int64)
    obj.refresh_tops(bound, stamp, 7, np.arange(p.m))  # builds the packed layout (nothing stale)
    packed = obj._packed
    assert (packed.kind == 2).sum() > p.m // 2 if generic else (packed.kind == 1).all()
    with blas_threads(1):
        ref = np.array([obj.gain_of(f) for f in range(p.m)])
    got = np.array([greedy.gain_one(obj.sigma, f, *packed.arrays()) for f in range(p.m)])
    assert np.all(ref > 0)
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-13)


def test_kernel_gains_are_logdet_differences(small_problem):
    p = small_problem
    obj = _objective_after_picks(p, [1])
    obj.refresh_tops(np.zeros(p.m), np.zeros(p.m, dtype=np.int64), 0, np.arange(p.m))
    H = p.information([1])
    base = np.linalg.slogdet(H)[1]
    for f in range(p.m):
        dense = np.linalg.slogdet(H + p.features.dense(f))[1] - base
        assert greedy.gain_one(obj.sigma, f, *obj._packed.arrays()) == pytest.approx(dense, rel=1e-9, abs=1e-11)


@pytest.mark.parametrize("generic", [False, True])
@pytest.mark.parametrize("seed", range(4))
def test_lazy_greedy_kernel_and_numpy_give_the_same_selection(seed, generic):
    p = nf.random_problem(robots=4, horizon=5, landmarks=80, rng=seed)
    if generic:
        p = _generic(p, np.random.default_rng(seed))
    k = min(p.m, 25)
    with kernels.using("numpy"):
        ref = LazyGreedy().select(p, k)
    with kernels.using("numba") as name:
        assert name == "numba"
        got = LazyGreedy().select(p, k)
    assert got.selected.tolist() == ref.selected.tolist()
    np.testing.assert_allclose(got.gains, ref.gains, rtol=1e-12)  # the kernels' sums: not bitwise
    assert got.params == ref.params  # the same refresh sequence: as many evaluations


def test_refresh_tops_is_the_python_loop(small_problem):
    p = small_problem
    obj = _objective_after_picks(p, [2, 5])
    rng = np.random.default_rng(1)
    with blas_threads(1):
        fresh = np.array([obj.gain_of(f) for f in range(p.m)])
    bound = fresh + rng.uniform(0.0, 1.0, p.m)  # stale upper bounds
    stamp = rng.integers(0, 2, p.m)  # some of them fresh already (round 1)
    bound[stamp == 1] = fresh[stamp == 1]
    stamp[np.argmax(bound)] = 0  # the top is stale
    b2, s2 = bound.copy(), stamp.copy()
    top, evals = obj.refresh_tops(bound, stamp, 1, np.arange(p.m))
    n = 0  # the loop of LazyGreedy._rounds on the numpy path
    t = int(np.argmax(b2))
    while s2[t] != 1:
        b2[t], s2[t], n = fresh[t], 1, n + 1
        t = int(np.argmax(b2))
    assert (top, evals) == (t, n) and evals > 0
    assert np.array_equal(stamp, s2)
    np.testing.assert_allclose(bound, b2, rtol=1e-12)


@given(hnp.arrays(np.float64, st.integers(1, 30), elements=st.sampled_from([0.0, 1.0, -2.0, 3.5, np.nan, np.inf])))
def test_tournament_winner_is_numpys_argmax(x):
    """The refresh loop's tournament tree keeps ``np.argmax`` (first maximum, first NaN) as its top."""
    assert all(greedy._better(x, a, b) == a + int(np.argmax(x[[a, b]])) * (b - a) for a in range(len(x)) for b in range(a + 1, len(x)))
    stamp = np.zeros(len(x), dtype=np.int64)  # every bound fresh: no refresh, the top is argmax
    p = nf.random_problem(robots=2, horizon=2, landmarks=len(x) + 5, rng=0)
    obj = _objective_after_picks(p, [])
    cand = np.arange(len(x), dtype=np.int64)
    assert greedy.refresh_tops(obj.sigma, x.copy(), stamp, 0, cand, *obj._layout()) == (int(np.argmax(x)), 0)


@pytest.mark.parametrize("n", [1, 2, 5, 17, 40])
def test_lu_logabsdet_matches_slogdet(n):
    rng = np.random.default_rng(n)
    A = rng.standard_normal((n, n))
    A[0, 0] = 0.0  # needs a pivot
    ref = np.linalg.slogdet(A)[1]
    assert greedy._lu_logabsdet(A.copy()) == pytest.approx(ref, rel=1e-12, abs=1e-12)
    assert greedy._lu_logabsdet(np.zeros((n, n))) == -np.inf


def test_backend_switch(monkeypatch):
    assert kernels.backend() == "numba"
    with kernels.using("numpy") as name:
        assert name == "numpy" and kernels.numba_kernels() is None
    assert kernels.backend() == "numba"
    with pytest.raises(InputError, match="Unknown kernel backend 'fortran'"):
        with kernels.using("fortran"):
            pass
    kernels._load.cache_clear()
    try:
        monkeypatch.setenv(kernels.ENV, "numpy")
        assert kernels.backend() == "numpy"
        kernels._load.cache_clear()
        monkeypatch.setenv(kernels.ENV, "fast")
        with pytest.raises(InputError, match="NETFEAT_KERNELS='fast' is not a kernel backend"):
            kernels.backend()
    finally:
        kernels._load.cache_clear()
        monkeypatch.delenv(kernels.ENV)
    assert kernels.backend() == "numba"


def test_warm_up_reports_compile_time():
    out = kernels.warm_up()
    assert out["backend"] == "numba" and out["seconds"] >= 0.0 and isinstance(out["cached"], bool)


# ---------------------------------------------------------------------------- leverage scores
@pytest.mark.parametrize("seed", range(3))
def test_scatter_is_np_add_at_bitwise(seed):
    p = nf.random_problem(robots=4, horizon=5, landmarks=80, rng=seed)
    H1 = np.array(p.dense_prior, order="C", copy=True)
    H2 = H1.copy()
    H3 = H1.copy()
    for g in p.features.groups:
        comp.scatter_group(H1, g.index, g.block, False)
        comp.scatter_group(H3, g.index, g.block, True)
        np.add.at(H2.reshape(-1), (g.index[:, :, None] * p.n + g.index[:, None, :]).ravel(), g.block.ravel())
    assert np.array_equal(H1, H2)
    low = np.tril_indices(p.n)
    assert np.array_equal(H3[low], H2[low])  # the lower triangle: bitwise
    assert np.array_equal(np.triu(H3, 1), np.triu(p.dense_prior, 1))  # nothing added above
    with kernels.using("numpy"):  # hence bitwise the same covariance
        from netfeat._linalg import spd_inverse
        assert np.array_equal(spd_inverse(H3), spd_inverse(H2))
    assert np.allclose(H1, p.information(None), rtol=1e-13, atol=1e-12 * np.abs(H1).max())


@pytest.mark.parametrize("seed", range(3))
def test_scores_kernel_equal_numpy_and_dense_brute_force(seed):
    p = nf.random_problem(robots=4, horizon=5, landmarks=80, rng=seed)
    with kernels.using("numpy"):
        ref = nf.leverage_scores(p, solver="dense").r
    got = nf.leverage_scores(p, solver="dense").r
    assert np.array_equal(got, ref)  # bitwise: the scatter's lower triangle and the gathered values are
    Sigma = np.linalg.inv(p.information(None))
    shared = np.trace(Sigma @ p.dense_prior) / p.m
    brute = np.array([shared + np.trace(Sigma @ p.features.dense(f)) for f in range(p.m)])
    np.testing.assert_allclose(got, brute, rtol=1e-9)
    assert got.sum() == pytest.approx(p.n, rel=1e-10)


# ---------------------------------------------------------------------------- vision H^f
def _blas_is_an_fma_chain() -> bool:
    """Whether numpy's stacked matmul with inner size 3 rounds as ``fma(a2, b2, fma(a1, b1, a0 b0))``."""
    g = np.random.default_rng(5)
    A, B = g.standard_normal((4, 6, 3)), g.standard_normal((4, 3, 6))
    ref = A @ B
    return all(comp._dot3(*A[r, i], *B[r, :, j]) == ref[r, i, j] for r in range(4) for i in range(6) for j in range(6))


@pytest.mark.parametrize("seed", range(3))
def test_vision_blocks_equal_numpy_and_stacked_model(seed):
    from netfeat.models.vision import feature_information, stacked_model

    p = nf.random_problem(robots=4, horizon=5, landmarks=80, rng=seed)
    sc = p.scene
    args = (sc["positions"], sc["camera_rotation"], sc["camera_offset"], sc["landmarks"])
    vis, sv = np.asarray(sc["visible"], dtype=bool), sc["sigma_vision"]
    with kernels.using("numpy"):
        ref = feature_information(*args, vis, sv).features
    got = feature_information(*args, vis, sv).features
    assert len(got) == len(ref) > 5 and np.array_equal(got.index, ref.index) and np.array_equal(got.ptr, ref.ptr)
    scale = max(float(np.abs(ref.block).max()), 1.0)
    np.testing.assert_allclose(got.block, ref.block, rtol=0, atol=1e-12 * scale)
    if _blas_is_an_fma_chain():  # numpy's BLAS forms length-3 products as the kernel does: bitwise
        assert np.array_equal(got.block, ref.block)
    for f in range(len(got)):
        B = got.block_of(f)
        assert np.array_equal(B, B.T)  # exactly symmetric, as the numpy path
    f = int(np.argmax(got.sizes))  # one landmark against the paper's stacked model, dense
    F, E, sd = stacked_model(*args[:3], args[3][got.ids[f]], vis[got.ids[f]], sv)
    D = np.diag(sd ** -2.0)
    dense = F.T @ D @ F - F.T @ D @ E @ np.linalg.solve(E.T @ D @ E, E.T @ D @ F)
    np.testing.assert_allclose(got.dense(f), dense, rtol=0, atol=1e-9 * np.abs(dense).max())


def test_kernels_compile_without_a_cache_where_none_is_writable(monkeypatch):
    ns: dict = {}
    exec("def f(x):\n    return x + 1\n", ns)  # no source file: numba finds no cache folder for it
    monkeypatch.setattr(comp.JIT, "cached", True)
    g = comp.JIT(ns["f"])
    assert g(1) == 2 and comp.JIT.cached is False


def test_large_supports_take_lapack_and_agree():
    p = nf.random_problem(robots=6, horizon=8, landmarks=30, rng=0)
    assert (2 * p.features.sizes // 3 > greedy.LU_MAX_N).any()  # some structured gains above the LU loop's size
    obj = _objective_after_picks(p, [0])
    obj.refresh_tops(np.zeros(p.m), np.zeros(p.m, dtype=np.int64), 0, np.arange(p.m))
    with blas_threads(1):
        ref = np.array([obj.gain_of(f) for f in range(p.m)])
    got = np.array([greedy.gain_one(obj.sigma, f, *obj._packed.arrays()) for f in range(p.m)])
    np.testing.assert_allclose(got, ref, rtol=1e-12)
    with kernels.using("numpy"):
        a = LazyGreedy().select(p, 6)
    b = LazyGreedy().select(p, 6)
    assert a.selected.tolist() == b.selected.tolist()
    np.testing.assert_allclose(b.gains, a.gains, rtol=1e-12)


def test_typed_accessors_return_the_modules_their_protocols_describe():
    """Each typed accessor gives the compiled module with every member its protocol declares, and None on numpy."""
    import inspect

    from netfeat.kernels import protocols

    pairs = {kernels.vision_kernels: (protocols.VisionKernels, "_vision"),
             kernels.score_kernels: (protocols.ScoreKernels, "_scores"),
             kernels.stacked_kernels: (protocols.StackedKernels, None),
             kernels.greedy_kernels: (protocols.GreedyKernels, "_greedy"),
             kernels.schur_kernels: (protocols.SchurKernels, "_schur")}
    for accessor, (proto, name) in pairs.items():
        mod = accessor()
        assert mod is (comp if name is None else kernels.compiled(name)), accessor.__name__
        members = [m for m, v in vars(proto).items() if inspect.isfunction(v) and not m.startswith("_")]
        assert members, proto
        for m in members:  # every declared kernel exists and takes the declared parameters
            declared = list(inspect.signature(getattr(proto, m)).parameters)[1:]  # without self
            got = getattr(mod, m)
            got = getattr(got, "py_func", got)  # a numba dispatcher: its Python function
            assert list(inspect.signature(got).parameters) == declared, (proto.__name__, m)
        with kernels.using("numpy"):
            assert accessor() is None

"""Kernels of one case-study step (vision H^f of a window, the dense scores over the flat layout) against the
numpy path and dense brute force; the filter's relative update and the dense prior parts against their loops."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import netfeat as nf
import netfeat.models.vision as vision
import netfeat.scores as scores
from netfeat import InputError, kernels
from netfeat.estimation.filter import TeamFilter
from netfeat.features import FeatureSet
from netfeat.models.motion import motion_information
from netfeat.models.network import network_information
from netfeat.models.vision import feature_information, stacked_model

pytest.importorskip("numba")
pytestmark = pytest.mark.skipif(kernels.numba_kernels() is None,
                                reason="the numpy path is selected (NETFEAT_KERNELS=numpy)")


def _scene_args(p: nf.Problem):
    sc = p.scene
    return (sc["positions"], sc["camera_rotation"], sc["camera_offset"], sc["landmarks"],
            np.asarray(sc["visible"], dtype=bool), sc["sigma_vision"])


def _flat(fs: FeatureSet) -> FeatureSet:
    """The same features with no stacks built (as the flat vision pass makes them)."""
    return FeatureSet(fs.n, fs.ptr, fs.index, fs.block_ptr, fs.block, ids=fs.ids, probability=fs.probability,
                      validate=False)


def _brute_scores(p: nf.Problem) -> np.ndarray:
    Sigma = np.linalg.inv(p.information(None))
    w = p.features.weights
    shared = np.trace(Sigma @ p.dense_prior) * w / w.sum()
    return shared + np.array([np.trace(Sigma @ p.features.dense(f)) for f in range(p.m)])


# ---------------------------------------------------------------------------- vision H^f of a window
@pytest.mark.parametrize("flat", [True, False])
@pytest.mark.parametrize("seed", range(3))
def test_window_blocks_equal_the_numpy_path_and_the_stacked_model(seed, flat, monkeypatch):
    p = nf.random_problem(robots=4, horizon=5, landmarks=80, rng=seed)
    args = _scene_args(p)
    with kernels.using("numpy"):
        ref = feature_information(*args).features
    monkeypatch.setattr(vision, "STACKED_MIN_PER_SIZE", 10**9 if flat else 0)
    got = feature_information(*args).features
    assert ("groups" not in got.__dict__) == flat  # the flat pass builds no stacks; the other path does
    assert len(got) == len(ref) > 5
    assert np.array_equal(got.ptr, ref.ptr) and np.array_equal(got.index, ref.index)
    assert np.array_equal(got.block_ptr, ref.block_ptr) and np.array_equal(got.ids, ref.ids)
    scale = max(float(np.abs(ref.block).max()), 1.0)
    np.testing.assert_allclose(got.block, ref.block, rtol=0, atol=1e-12 * scale)
    assert np.array_equal(got.block, feature_information(*args).features.block)  # deterministic
    for arr in (got.ptr, got.index, got.block_ptr, got.block):  # numpy's own dtypes (np.add.at's fast path)
        assert arr.dtype.isbuiltin == 1
    for f in range(len(got)):
        assert np.array_equal(got.block_of(f), got.block_of(f).T)
    f = int(np.argmax(got.sizes))  # the largest support against the paper's literal stacked model
    F, E, sd = stacked_model(*args[:3], args[3][got.ids[f]], args[4][got.ids[f]], args[5])
    D = np.diag(sd ** -2.0)
    dense = F.T @ D @ F - F.T @ D @ E @ np.linalg.solve(E.T @ D @ E, E.T @ D @ F)
    np.testing.assert_allclose(got.dense(f), dense, rtol=0, atol=1e-9 * np.abs(dense).max())


def test_window_blocks_equal_the_per_size_kernel_bitwise(monkeypatch):
    """The flat pass repeats the per-size kernel's roundings: the same blocks, bitwise, on any BLAS."""
    p = nf.random_problem(robots=5, horizon=6, landmarks=90, rng=4)
    args = _scene_args(p)
    monkeypatch.setattr(vision, "STACKED_MIN_PER_SIZE", 10**9)
    flat = feature_information(*args).features
    monkeypatch.setattr(vision, "STACKED_MIN_PER_SIZE", 0)
    stacked = feature_information(*args).features
    assert "groups" in stacked.__dict__ and np.array_equal(flat.block, stacked.block)
    assert np.array_equal(flat.index, stacked.index)


# ---------------------------------------------------------------------------- dense scores, flat layout
@pytest.mark.parametrize("probability", [False, True])
@pytest.mark.parametrize("seed", range(3))
def test_fused_scores_equal_the_numpy_path_and_brute_force(seed, probability):
    p = nf.random_problem(robots=4, horizon=5, landmarks=80, rng=seed)
    if probability:  # scaled blocks p_f H^f, and a p_f = 0
        pf = np.random.default_rng(seed).uniform(0.2, 1.0, p.m)
        pf[0] = 0.0
        fs = p.features
        p = p.with_features(FeatureSet(fs.n, fs.ptr, fs.index, fs.block_ptr, fs.block, ids=fs.ids, probability=pf))
    with kernels.using("numpy"):
        ref = nf.leverage_scores(p, solver="dense").r
    flat = p.with_features(_flat(p.features))
    got = scores._dense_scores_fused(flat)
    assert np.array_equal(got, ref)  # the numpy path's sums in its order: bitwise
    assert np.array_equal(scores._dense_scores_fused(p), ref)  # in the stacks' order too
    np.testing.assert_allclose(got, _brute_scores(p), rtol=1e-9, atol=1e-12 * p.n)
    assert got.sum() == pytest.approx(p.n, rel=1e-10)
    if probability:
        assert got[0] == 0.0


def test_fused_scores_keep_einsum_where_its_order_differs(monkeypatch):
    p = nf.random_problem(robots=4, horizon=5, landmarks=80, rng=1)
    with kernels.using("numpy"):
        ref = nf.leverage_scores(p, solver="dense").r
    monkeypatch.setattr(kernels.compiled("_scores"), "einsum_order_holds", lambda bufsize: False)
    assert np.array_equal(scores._dense_scores_fused(p.with_features(_flat(p.features))), ref)


def test_scores_take_the_flat_pass_only_without_large_stacks(monkeypatch):
    p = nf.random_problem(robots=4, horizon=5, landmarks=80, rng=2)
    calls = []
    monkeypatch.setattr(scores, "_dense_scores_fused", lambda q: calls.append(q) or np.zeros(q.m))
    flat = p.with_features(_flat(p.features))
    nf.leverage_scores(flat, solver="dense")
    assert len(calls) == 1 and "groups" not in flat.features.__dict__  # no stacks built for it
    monkeypatch.setattr(scores, "STACKED_MIN_PER_SIZE", 0)
    assert len(p.features.groups) > 1  # stacks built
    assert nf.leverage_scores(p, solver="dense").r.sum() == pytest.approx(p.n)  # stacked: the per-size kernels
    assert len(calls) == 1


def test_scores_of_a_case_study_window_equal_the_numpy_path():
    from netfeat.scenarios.paper import PaperScenario
    from netfeat.simulation import TrialLoop

    loop = TrialLoop(PaperScenario(method="leverage", seed=3, robots=4, horizon=6, steps=12))
    loop.run_to(4)
    problem = loop.plan()
    assert "groups" not in problem.features.__dict__  # a window: few landmarks a size, the flat pass
    with kernels.using("numpy"):
        ref_problem = loop.scene.build_problem(validate=False)
        ref = nf.leverage_scores(ref_problem).r
    assert np.array_equal(problem.features.block, ref_problem.features.block)
    assert np.array_equal(nf.leverage_scores(problem).r, ref)


# ---------------------------------------------------------------------------- einsum's order of summation
def test_einsum_order_matches_this_numpy():
    comp = kernels.compiled("_scores")
    if not comp.einsum_order_holds(int(np.getbufsize())):
        pytest.skip("this numpy's einsum sums in another order; the compiled path keeps einsum (tested above)")
    gen = np.random.default_rng(7)
    for s in (1, 2, 3, 5, 8, 17, 45, 90, 91, 130, 200):
        for g in (1, 2, 3):
            X, Y = gen.standard_normal((2, g, s, s))
            ref = np.einsum("gab,gab->g", X, Y)
            if g == 1:
                got = [comp.einsum_dot_single(X[0].ravel(), Y[0].ravel(), int(np.getbufsize()))]
            else:
                got = [comp.einsum_dot(X[r].ravel(), Y[r].ravel()) for r in range(g)]
            assert np.array_equal(ref, got), (s, g)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 300), st.integers(0, 2**31 - 1))
def test_einsum_dot_is_a_dot_product(n, seed):
    comp = kernels.compiled("_scores")
    x, y = np.random.default_rng(seed).standard_normal((2, n))
    exact = float(np.sum(x.astype(np.longdouble) * y.astype(np.longdouble)))
    bound = 4 * n * np.finfo(float).eps * float(np.sum(np.abs(x * y)))
    assert abs(comp.einsum_dot(x, y) - exact) <= bound
    assert abs(comp.einsum_dot_single(x, y, 16) - exact) <= bound


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 300), st.integers(0, 2**31 - 1))
def test_einsum_dot4_is_four_einsum_dots_bitwise(n, seed):
    """The interleaved reduction of the traces: each pair as its own einsum_dot and einsum, bitwise."""
    comp = kernels.compiled("_scores")
    X, Y = np.random.default_rng(seed).standard_normal((2, 4, n))
    got = comp.einsum_dot4(X[0], Y[0], X[1], Y[1], X[2], Y[2], X[3], Y[3])
    assert list(got) == [comp.einsum_dot(X[r], Y[r]) for r in range(4)]
    if n > 1:
        assert np.array_equal(np.einsum("gab,gab->g", X.reshape(4, 1, n), Y.reshape(4, 1, n)), got)
    exact = np.sum(X.astype(np.longdouble) * Y.astype(np.longdouble), axis=1).astype(float)
    assert np.all(np.abs(np.array(got) - exact) <= 4 * n * np.finfo(float).eps * np.abs(X * Y).sum(axis=1))


def test_compiled_modules_and_warm_up():
    assert kernels.compiled("_vision") is not None and kernels.compiled("_scores") is not None
    with kernels.using("numpy"):
        assert kernels.compiled("_vision") is None
        with pytest.raises(InputError, match="Unknown kernel module '_nope'"):
            kernels.compiled("_nope")
    with pytest.raises(InputError, match="Unknown kernel module '_nope'"):
        kernels.compiled("_nope")
    out = kernels.warm_up()
    assert out["backend"] == "numba" and isinstance(out["cached"], bool) and out["seconds"] >= 0.0


# ---------------------------------------------------------------------------- filter and dense prior parts
def _loop_update_relative(f: TeamFilter, W, meas) -> None:
    """The update as the loop over pairs it replaced."""
    for (i, j), xi in meas.items():
        w = float(W[i, j])
        a, b = 3 * i, 3 * j
        for (r, sr) in ((a, 1.0), (b, -1.0)):
            for (c, sc) in ((a, 1.0), (b, -1.0)):
                f.J[r:r + 3, c:c + 3] += sr * sc * w * np.eye(3)
        f.h[a:a + 3] += w * xi
        f.h[b:b + 3] -= w * xi


@pytest.mark.parametrize("seed", range(5))
def test_update_relative_is_the_pairwise_loop_bitwise(seed):
    rng = np.random.default_rng(seed)
    N = 6
    X = rng.standard_normal((3 * N, 3 * N))
    f1 = TeamFilter(rng.standard_normal((N, 3)), X @ X.T + np.eye(3 * N))
    f1._slot(5)  # one tracked landmark: J is larger than the team block
    f1.J[0, 1] = -0.0  # a signed zero the update must treat as the loop does
    f2 = TeamFilter(np.zeros((N, 3)), np.eye(3 * N))
    f2.J, f2.h = f1.J.copy(), f1.h.copy()
    W = rng.uniform(0.0, 2.0, (N, N))
    W = W + W.T
    meas = {(i, j): rng.standard_normal(3) for i in range(N) for j in range(i + 1, N) if rng.uniform() < 0.7}
    _loop_update_relative(f1, W, meas)
    f2.update_relative(W, meas)
    assert np.array_equal(f1.J, f2.J) and np.array_equal(f1.h, f2.h)
    assert np.array_equal(np.signbit(f1.J), np.signbit(f2.J))
    J, h = f2.J.copy(), f2.h.copy()
    f2.update_relative(W, {})
    assert np.array_equal(f2.J, J) and np.array_equal(f2.h, h)


@pytest.mark.parametrize("N,M,identity", [(1, 0, True), (2, 3, False), (10, 20, True), (5, 1, False)])
def test_dense_prior_parts_are_the_sparse_ones_bitwise(N, M, identity):
    rng = np.random.default_rng(N + M)
    A = np.eye(3) if identity else np.eye(3) + 0.3 * rng.standard_normal((3, 3))
    X = rng.standard_normal((3 * N, 3 * N))
    S0, Q = X @ X.T + np.eye(3 * N), np.diag(rng.uniform(0.1, 1.0, 3))
    W = rng.uniform(0.0, 1.0, (M + 1, N, N))
    W = W + W.swapaxes(1, 2)
    W[W < 0.6] = 0.0
    for sparse, dense in ((motion_information(A, S0, Q, N, M), motion_information(A, S0, Q, N, M, dense=True)),
                          (network_information(W), network_information(W, dense=True))):
        ref = sparse.toarray()
        assert isinstance(dense, np.ndarray) and np.array_equal(dense, ref)
        assert np.array_equal(np.signbit(dense), np.signbit(ref))  # no -0.0 where the sparse one has none


@pytest.mark.parametrize("n", [1, 2, 31, 32, 33, 100, 630])
def test_mirror_lower_copies_the_lower_triangle(n):
    A = np.random.default_rng(n).standard_normal((n, n))
    ref = np.tril(A) + np.tril(A, -1).T
    B = A.copy()
    kernels.compiled("_scores").mirror_lower(B)
    assert np.array_equal(B, ref)
    with kernels.using("numpy"):  # the numpy path of spd_inverse's mirror: the same matrix
        from netfeat._linalg import spd_inverse

        H = A @ A.T + n * np.eye(n)
        ref_inv = spd_inverse(H)
    assert np.array_equal(spd_inverse(H), ref_inv)


def test_window_poses_are_the_reference_with_the_current_estimate_first():
    from netfeat.scenarios.paper import PaperScenario, camera_rotations, reference_positions, window_poses

    sc = PaperScenario(robots=3, horizon=4, steps=10)
    cur = np.arange(9.0).reshape(3, 3)
    pos, rot = window_poses(sc, 2, cur)
    tau = 2 + np.arange(5)
    ref = reference_positions(sc, tau)
    assert np.array_equal(pos[0], cur) and np.array_equal(pos[1:], ref[1:])
    assert np.array_equal(rot, camera_rotations(sc, tau))
    pos[1] += 1.0  # the caller's copies: a second call is unchanged
    rot[0] = 0.0
    again, rot2 = window_poses(sc, 2, cur + 1.0)
    assert np.array_equal(again[1:], ref[1:]) and np.array_equal(again[0], cur + 1.0)
    assert np.array_equal(rot2, camera_rotations(sc, tau))

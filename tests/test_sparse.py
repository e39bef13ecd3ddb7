"""Sparse prior, sparse / sketch solvers, cKDTree visibility and network, v2 files.

Every fast path is checked against the dense reference on small problems (N <= 30).
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, strategies as st

import netfeat as nf
from netfeat.errors import InputError, NotPositiveDefiniteError, ProblemFileError
from netfeat.io import load_problem, save_problem
from netfeat.measures import all_measures
from netfeat.measures.sparse import sparse_measures
from netfeat.models import motion
from netfeat.models.network import (
    DEFAULT_MIN_LINK_WEIGHT,
    exponential_weights,
    link_cutoff_distance,
    network_information,
    sparse_network_information,
)
from netfeat.models.vision import visibility, visible_observations
from netfeat.scenarios import random_scene
from netfeat.scores import certificate, choose_solver, leverage_scores
from netfeat.selection import get_selector
from netfeat.sparse import assemble, band_ordering
from reference import bf_scores


def _pair(N=6, M=4, lpr=12, seed=0, **kw):
    sc = random_scene(N, M, rng=seed, landmarks_per_robot=lpr, **kw)
    return sc.build_problem(sparse=False), sc.build_problem(sparse=True)


# -- block tridiagonal kernels ----------------------------------------------------------
@given(st.integers(5, 60), st.integers(0, 6), st.integers(0, 2**31 - 1))
def test_selected_inverse_equals_dense_inverse_in_the_band(n, bw, seed):
    g = np.random.default_rng(seed)
    A = np.zeros((n, n))
    for d in range(min(bw, n - 1) + 1):
        v = g.normal(size=n - d)
        A += np.diag(v, -d)
    H = A @ A.T + 0.5 * np.eye(n)
    Hs = sp.csr_matrix(H * (np.abs(np.subtract.outer(np.arange(n), np.arange(n))) <= 2 * bw))
    Hd = Hs.toarray()
    bt = assemble(Hs, None)
    bt.factor()
    assert bt.logdet == pytest.approx(np.linalg.slogdet(Hd)[1], rel=1e-10, abs=1e-10)
    y = g.normal(size=(n, 2))
    np.testing.assert_allclose(bt.solve(y), np.linalg.solve(Hd, y), rtol=1e-9, atol=1e-9)
    bt.selected_inverse()
    S = np.linalg.inv(Hd)
    i, j = Hs.nonzero()
    np.testing.assert_allclose(bt.gather(i, j), S[i, j], rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(bt.diagonal(), np.diag(S), rtol=1e-9)


def test_band_ordering_puts_every_entry_in_adjacent_blocks():
    _, ps = _pair(8, 3, 10, seed=3)
    o = ps.ordering
    H = ps.information_sparse().tocoo()
    P, Q = o.inv[H.row] // o.b, o.inv[H.col] // o.b
    assert np.max(np.abs(P - Q)) <= 1
    assert sorted(o.perm.tolist()) == list(range(ps.n))
    assert ps.ordering is o  # computed once per problem (a cached property)
    assert dataclasses.replace(ps).ordering is not o  # a new problem orders its own H(Theta)
    # robot-major is tried: never wider than RCM alone
    assert o.b <= band_ordering(ps.prior, ps.features).b


def test_factor_rejects_an_indefinite_matrix():
    H = sp.csr_matrix(np.diag([1.0, -1.0, 2.0]))
    with pytest.raises(NotPositiveDefiniteError, match="not positive definite"):
        assemble(H, None).factor()


# -- scores -----------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(4))
def test_sparse_scores_equal_dense_and_brute_force(seed):
    pd, ps = _pair(5 + seed, 3 + seed % 3, 10, seed=seed)
    ref = bf_scores(pd.prior, [pd.features.dense(f) for f in range(pd.m)])
    d = leverage_scores(pd, solver="dense").r
    for p in (pd, ps):
        s = leverage_scores(p, solver="sparse")
        assert s.solver == "sparse"
        np.testing.assert_allclose(s.r, d, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(d, ref, rtol=1e-9, atol=1e-9)
    assert leverage_scores(ps, solver="dense").r == pytest.approx(d, rel=1e-12, abs=1e-12)


def test_sparse_scores_with_survival_probabilities():
    pd, ps = _pair(5, 3, 10, seed=7)
    prob = np.random.default_rng(0).uniform(0.2, 1.0, pd.m)
    pd2, ps2 = pd.with_features(pd.features.with_probability(prob)), ps.with_features(ps.features.with_probability(prob))
    np.testing.assert_allclose(leverage_scores(ps2, solver="sparse").r, leverage_scores(pd2, solver="dense").r,
                               rtol=1e-9, atol=1e-9)


def test_sketch_is_unbiased_with_error_sqrt_2_over_k():
    """Over 40 seeds: the mean sketch is within 4 standard errors of the exact score, and the
    RMS relative error of each ``Tr(Sigma_SS B_f)`` is at most ``sqrt(2/k)`` (Hutchinson bound)."""
    pd, ps = _pair(6, 4, 12, seed=1)
    exact = leverage_scores(pd, solver="dense").r
    k, seeds = 40, 40
    shared = float(np.trace(np.linalg.solve(pd.information(), pd.prior))) / pd.m
    draws = np.array([leverage_scores(ps, solver="sketch", sketch_size=k, rng=s).r for s in range(seeds)])
    t_exact = exact - shared
    rel = (draws - exact) / exact
    rms_t = np.sqrt(np.mean(((draws - exact) / t_exact) ** 2, axis=0))
    assert np.all(rms_t <= np.sqrt(2 / k) * 1.35)  # 40 draws: the RMS itself fluctuates by ~11 %
    se = draws.std(axis=0, ddof=1) / np.sqrt(seeds)
    assert np.all(np.abs(draws.mean(axis=0) - exact) <= 4 * se + 1e-12)
    # the relative error shrinks like 1 / sqrt(k)
    big = np.array([leverage_scores(ps, solver="sketch", sketch_size=16 * k, rng=s).r for s in range(8)])
    assert np.median(np.abs((big - exact) / exact)) < 0.5 * np.median(np.abs(rel))


def test_sketch_is_deterministic_per_seed():
    _, ps = _pair(4, 3, 10, seed=2)
    a = leverage_scores(ps, solver="sketch", sketch_size=30, rng=5).r
    b = leverage_scores(ps, solver="sketch", sketch_size=30, rng=np.random.default_rng(5)).r
    assert np.array_equal(a, b)
    assert not np.array_equal(a, leverage_scores(ps, solver="sketch", sketch_size=30, rng=6).r)


def test_auto_picks_dense_at_small_sizes_and_bad_arguments_are_rejected(small_problem):
    assert choose_solver(small_problem) == "dense"
    assert leverage_scores(small_problem).solver == "dense"
    assert np.array_equal(leverage_scores(small_problem).r, leverage_scores(small_problem, solver="dense").r)
    with pytest.raises(InputError, match="Unknown solver 'qr'"):
        leverage_scores(small_problem, solver="qr")
    with pytest.raises(InputError, match="sketch_size"):
        leverage_scores(small_problem, solver="dense", sketch_size=10)
    with pytest.raises(InputError, match="sketch_size"):
        leverage_scores(small_problem, solver="sketch", sketch_size=0)


@pytest.mark.parametrize("solver", ["dense", "sparse", "sketch"])
@pytest.mark.parametrize("method", ["leverage", "uniform"])
def test_samplers_work_with_every_solver(solver, method):
    pd, ps = _pair(5, 3, 10, seed=4)
    kw = {"solver": solver, "sketch_size": 50 if solver == "sketch" else None} if method == "leverage" else {}
    a = get_selector(method, **kw).select(ps, 8, rng=0)
    assert len(a.selected) == 8 and len(set(a.selected.tolist())) == 8
    if solver != "sketch":  # exact scores: the same picks from the dense and the sparse problem
        b = get_selector(method, **kw).select(pd, 8, rng=0)
        assert np.array_equal(a.selected, b.selected)
        assert a.measures == pytest.approx(b.measures, rel=1e-9)


# -- sparse measures and certificate ------------------------------------------------------
def test_sparse_measures_and_certificate_equal_dense():
    pd, ps = _pair(6, 3, 12, seed=5)
    sel = np.arange(0, pd.m, 2)
    w = np.linspace(0.5, 2.0, len(sel))
    dense = all_measures(pd.information(sel, w))
    sparse_ = sparse_measures(ps.information_sparse(sel, w), ps.ordering)
    for k in dense:
        assert sparse_[k] == pytest.approx(dense[k], rel=1e-9)
    assert certificate(ps, sel) == pytest.approx(certificate(pd, sel), rel=1e-8, abs=1e-10)


def test_greedy_is_refused_up_front_above_its_size(monkeypatch):
    from netfeat.measures import _covariance  # the module whose initialize() reads the limit

    _, ps = _pair(4, 3, 10, seed=0)
    monkeypatch.setattr(_covariance, "GREEDY_MAX_N", ps.n - 1)
    for method in ("greedy", "lazy-greedy", "stochastic-greedy"):
        with pytest.raises(InputError, match="refused above n"):
            get_selector(method).select(ps, 3, rng=0)


# -- problem, scene, network, visibility ----------------------------------------------------
def test_sparse_problem_is_validated_like_a_dense_one():
    _, ps = _pair(4, 3, 10, seed=0)
    assert ps.is_sparse and isinstance(ps.prior, sp.csr_matrix)
    bad = ps.prior.tolil()
    bad[0, 1] += 1.0
    with pytest.raises(InputError, match="not symmetric"):
        nf.Problem(bad.tocsr(), ps.features)
    with pytest.raises(NotPositiveDefiniteError, match="not positive definite"):
        nf.Problem(-ps.prior, ps.features)
    with pytest.raises(InputError, match="square"):
        nf.Problem(sp.csr_matrix((4, 5)), ps.features)
    np.testing.assert_allclose(ps.information(), ps.information_sparse().toarray(), rtol=1e-14, atol=1e-12)


def test_scene_builds_the_same_problem_sparse_and_dense():
    pd, ps = _pair(7, 4, 10, seed=8)
    np.testing.assert_allclose(ps.prior.toarray(), pd.prior, rtol=0, atol=1e-12 * np.abs(pd.prior).max())
    np.testing.assert_allclose(ps.network.toarray(), pd.network, rtol=0, atol=1e-14)
    assert np.array_equal(ps.features.block, pd.features.block)
    assert np.array_equal(ps.scene["visible"], pd.scene["visible"])


def test_sparse_motion_information_equals_dense(monkeypatch):
    g = np.random.default_rng(0)
    N, M = 5, 3
    S0 = np.kron(np.eye(N), np.diag([0.1, 0.2, 0.3]))
    lam = np.diag([0.01, 0.02, 0.03])
    A = np.eye(3) + 0.1 * g.normal(size=(3, 3))
    monkeypatch.setattr(motion, "SPARSE_MOTION_MIN_DIM", 1)
    for S in (S0, S0 + 0.001 * np.ones((3 * N, 3 * N))):  # block diagonal, and full
        got = motion.motion_information(A, S, lam, N, M).toarray()
        monkeypatch.setattr(motion, "SPARSE_MOTION_MIN_DIM", 10**9)
        want = motion.motion_information(A, S, lam, N, M).toarray()
        monkeypatch.setattr(motion, "SPARSE_MOTION_MIN_DIM", 1)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9)


@given(st.floats(0.0, 3.0), st.sampled_from([0.0, 1e-9, 1e-3, 0.2]), st.integers(0, 1000))
def test_sparse_network_equals_dense_with_the_same_cutoff(beta, mlw, seed):
    x = np.random.default_rng(seed).uniform(0, 6, (3, 9, 3))
    W = exponential_weights(x, 1.7, beta, None, mlw)
    assert np.all((W == 0) | (W >= mlw * 1.7))
    dense = network_information(W).toarray()
    got = sparse_network_information(x, 1.7, beta, None, mlw).toarray()
    np.testing.assert_allclose(got, dense, rtol=1e-12, atol=1e-13)


def test_min_link_weight_cutoff_distance():
    assert link_cutoff_distance(1.0, 1.0, None, 1e-9) == pytest.approx(np.log(1e9))
    assert link_cutoff_distance(1.0, 0.0, None, 1e-9) == np.inf
    assert link_cutoff_distance(1.0, 2.0, 3.0, 1e-9) == 3.0
    assert DEFAULT_MIN_LINK_WEIGHT == 1e-9
    # a link just past the cutoff is dropped, one just inside is kept
    d = np.log(1e3) / 1.0
    x = np.array([[[0, 0, 0], [d * 0.999, 0, 0], [d * 2.0, 0, 0]]], dtype=float)
    W = exponential_weights(x, 1.0, 1.0, None, 1e-3)
    assert W[0, 0, 1] > 0 and W[0, 1, 2] == 0 and W[0, 0, 2] == 0


@pytest.mark.parametrize("seed", range(3))
def test_kdtree_visibility_equals_dense(seed):
    sc = random_scene(12, 4, rng=seed, landmarks_per_robot=15)
    dense = visibility(sc.positions, sc.camera_rotation, sc.camera_offset, sc.landmarks, sc.fov_deg, sc.max_range)
    lm, kk, ii = visible_observations(sc.positions, sc.camera_rotation, sc.camera_offset, sc.landmarks,
                                      sc.fov_deg, sc.max_range)
    for a, b in zip((lm, kk, ii), np.nonzero(dense)):
        assert np.array_equal(a, b)


def test_large_scene_keeps_only_observations(monkeypatch):
    from netfeat.scenarios import scene as scene_mod

    monkeypatch.setattr(scene_mod, "DENSE_VISIBILITY_MAX", 10)
    sc = random_scene(6, 3, rng=1, landmarks_per_robot=10)
    assert sc.visible is None
    monkeypatch.setattr(scene_mod, "DENSE_VISIBILITY_MAX", 10**9)
    ref = random_scene(6, 3, rng=1, landmarks_per_robot=10)
    a, b = sc.build_problem(sparse=False), ref.build_problem(sparse=False)
    assert np.array_equal(a.features.block, b.features.block)
    assert np.array_equal(a.scene["visible"], b.scene["visible"])


def test_random_scene_keeps_its_density():
    for N in (3, 10, 30):
        sc = random_scene(N, 4, rng=0, landmarks_per_robot=10)
        assert len(sc.landmarks) == 10 * N
    # fixed spacing: neighbour distances do not grow with N
    gaps = [np.median(np.linalg.norm(np.diff(random_scene(N, 2, rng=0).positions[0], axis=0), axis=1)) for N in (5, 30)]
    assert gaps[1] == pytest.approx(gaps[0], rel=0.3)


# -- files ---------------------------------------------------------------------------------
def test_v2_round_trip_and_v1_still_written_for_dense(tmp_path):
    pd, ps = _pair(5, 3, 10, seed=6)
    f2, f1 = tmp_path / "s.npz", tmp_path / "d.npz"
    save_problem(f2, ps)
    save_problem(f1, pd)
    with np.load(f2) as z:
        assert int(z["format_version"]) == 2 and "prior" not in z.files
        assert {"prior_data", "prior_indices", "prior_indptr", "prior_shape", "network_data"} <= set(z.files)
    with np.load(f1) as z:
        assert int(z["format_version"]) == 1 and "prior" in z.files
    q = load_problem(f2)
    assert q.is_sparse and (q.prior != ps.prior).nnz == 0
    assert np.array_equal(leverage_scores(q, solver="sparse").r, leverage_scores(ps, solver="sparse").r)
    assert not load_problem(f1).is_sparse


@pytest.mark.parametrize("key,value,match", [
    ("prior_indptr", lambda v: v[:-1], "prior_indptr"),
    ("prior_indices", lambda v: v + 10**6, "prior_indices"),
    ("prior_data", lambda v: np.where(np.arange(len(v)) == 0, np.nan, v), "non-finite"),
    ("prior_shape", lambda v: np.array([v[0], v[0] + 1]), "square"),
    ("prior_data", lambda v: v.astype(np.complex128), "dtype"),
])
def test_v2_bad_csr_arrays_are_rejected(tmp_path, key, value, match):
    _, ps = _pair(4, 3, 10, seed=0)
    f = tmp_path / "s.npz"
    save_problem(f, ps)
    with np.load(f) as z:
        arrays = {k: z[k] for k in z.files}
    arrays[key] = value(arrays[key])
    np.savez(f, **arrays)
    with pytest.raises(ProblemFileError, match=match):
        load_problem(f)


def test_v2_asymmetric_prior_is_rejected(tmp_path):
    _, ps = _pair(4, 3, 10, seed=0)
    f = tmp_path / "s.npz"
    save_problem(f, ps)
    with np.load(f) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["prior_data"] = arrays["prior_data"].copy()
    arrays["prior_data"][1] += 5.0
    np.savez(f, **arrays)
    with pytest.raises(ProblemFileError, match="symmetric|dynamics"):
        load_problem(f)


# -- command line --------------------------------------------------------------------------
def _run(*args):
    return subprocess.run([sys.executable, "-m", "netfeat", *map(str, args)], capture_output=True, text=True, timeout=120)


@pytest.mark.slow
def test_cli_solvers_and_landmarks_per_robot(tmp_path):
    f = tmp_path / "p.npz"
    res = _run("problem", "random", "--robots", 6, "--horizon", 3, "--landmarks-per-robot", 10, "--seed", 1, "-o", f)
    assert res.returncode == 0, res.stderr
    out = {}
    for solver in ("dense", "sparse", "sketch"):
        res = _run("scores", f, "--json", "--solver", solver, "--sketch-size", 64) if solver == "sketch" else \
            _run("scores", f, "--json", "--solver", solver)
        assert res.returncode == 0, res.stderr
        out[solver] = json.loads(res.stdout)
        assert out[solver]["solver"] == solver
    np.testing.assert_allclose(out["sparse"]["scores"], out["dense"]["scores"], rtol=1e-9)
    assert out["sketch"]["sketch_size"] == 64
    res = _run("select", f, "--method", "leverage", "--budget", 5, "--solver", "sketch", "--sketch-size", 64, "--json")
    assert res.returncode == 0, res.stderr
    assert len(json.loads(res.stdout)["selected"]) == 5
    res = _run("problem", "random", "--landmarks", 5, "--landmarks-per-robot", 3, "-o", tmp_path / "x.npz")
    assert res.returncode == 2 and "not both" in res.stderr and "Traceback" not in res.stderr
    res = _run("scores", f, "--solver", "dense", "--sketch-size", 5)
    assert res.returncode == 2 and "sketch_size" in res.stderr and "Traceback" not in res.stderr

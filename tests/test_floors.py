"""The paper-size speed paths (issue 12, deliverable 6) against the paths they replace and dense brute force.

Speed work must not change results: the upper-triangle covariance of the log det objective
gives bitwise the numbers of the full one, and the array-kept lazy greedy rounds refresh
exactly the candidates a heap would (same picks, gains and evaluation count).
"""

from __future__ import annotations

import heapq

import numpy as np
import pytest

import netfeat as nf
import reference
from netfeat import bench, kernels, measures
from netfeat._linalg import blas_threads
from netfeat.selection import Greedy, LazyGreedy
from netfeat.selection.base import TIE_RTOL


def _scene_problem(seed: int):
    return bench.bench_scene(3, 30, seed, horizon=5).build_problem()


def _generic_problem(seed: int):
    rng = np.random.default_rng(seed)
    return reference.synthetic_problem(rng, n=24, m=12, smax=9)


@pytest.fixture(params=[("scene", 0), ("scene", 1), ("generic", 3), ("generic", 4)], ids=str)
def problem(request):
    kind, seed = request.param
    return _scene_problem(seed) if kind == "scene" else _generic_problem(seed)


def test_upper_only_logdet_equals_full_bitwise(problem):
    """Sigma kept as its upper triangle: same gains (bitwise) as the full Sigma, and brute force agrees."""
    up, full = measures.LogDetObjective(), measures.LogDetObjective()
    full.upper_only = False
    up.initialize(problem)
    full.initialize(problem)
    assert up._upper and not full._upper
    everyone = np.arange(problem.m)
    picks = Greedy("logdet").select(problem, min(5, problem.m)).selected
    Hfs = reference.dense_blocks(problem.features)
    H = problem.dense_prior.copy()
    for f in picks:
        g_up, g_full = up.gains(everyone), full.gains(everyone)
        assert np.array_equal(g_up, g_full)
        brute = np.array([reference.bf_logdet(H + B) - reference.bf_logdet(H) for B in Hfs])
        assert np.max(np.abs(g_up - brute)) <= 1e-9 * np.max(np.abs(brute))
        S = problem.features.support(f)
        assert np.array_equal(up._columns(S), full.sigma[:, S])
        up.commit(int(f))
        full.commit(int(f))
        H = H + Hfs[f]
        iu = np.triu_indices(problem.n)
        assert np.array_equal(up.sigma[iu], full.sigma[iu])
    # The kept triangle is the covariance of what was chosen.
    Sigma = np.linalg.inv(H)
    iu = np.triu_indices(problem.n)
    assert np.max(np.abs(up.sigma[iu] - Sigma[iu])) <= 1e-9 * np.max(np.abs(Sigma))


def _heap_lazy(problem, k):
    """The heap-kept lazy greedy that LazyGreedy replaced (informative candidates only)."""
    obj = measures.LogDetObjective()
    obj.initialize(problem)
    first = obj.gains(np.arange(problem.m))
    heap = [(-float(first[f]), int(f), 0) for f in range(problem.m)]
    heapq.heapify(heap)
    chosen, gains, evaluations = [], [], problem.m
    for rnd in range(k):
        while True:
            b, f, stamp = heap[0]
            if stamp != rnd:
                heapq.heapreplace(heap, (-float(obj.gains(np.array([f]))[0]), f, rnd))
                evaluations += 1
                continue
            best = -b
            tol = TIE_RTOL * max(abs(best), np.finfo(float).tiny)
            stale = [i for i, e in enumerate(heap) if e[2] != rnd and -e[0] >= best - tol]
            if not stale:
                break
            for i, g_ in zip(stale, obj.gains(np.array([heap[i][1] for i in stale]))):
                heap[i] = (-float(g_), heap[i][1], rnd)
            evaluations += len(stale)
            heapq.heapify(heap)
        best = -heap[0][0]
        tol = TIE_RTOL * max(abs(best), np.finfo(float).tiny)
        f, g = min((e[1], -e[0]) for e in heap if e[2] == rnd and -e[0] >= best - tol)
        heap = [e for e in heap if e[1] != f]
        heapq.heapify(heap)
        obj.commit(f)
        chosen.append(f)
        gains.append(g)
    return chosen, gains, evaluations


def _with_twins(problem):
    """The problem with every feature twice (exact ties between twins at every round)."""
    fs = problem.features
    twice = fs.subset(np.repeat(np.arange(problem.m), 2))
    return problem.with_features(twice)


@pytest.mark.parametrize("twins", [False, True])
def test_lazy_rounds_refresh_like_a_heap(problem, twins):
    p = _with_twins(problem) if twins else problem
    k = min(8, p.m)
    sel = LazyGreedy().select(p, k)
    chosen, gains, evaluations = _heap_lazy(p, k)
    assert sel.selected.tolist() == chosen
    assert np.array_equal(sel.gains, np.array(gains))
    assert sel.params["evaluations"] == evaluations
    assert sel.selected.tolist() == Greedy("logdet").select(p, k).selected.tolist()
    if twins:  # ties go to the lowest position: a second twin comes only after its first
        picks = sel.selected.tolist()
        assert all(f - 1 in picks[:i] for i, f in enumerate(picks) if f % 2)


def test_lazy_greedy_leaves_uninformative_candidates():
    p = nf.random_problem(robots=3, horizon=3, landmarks=30, rng=0)
    prob = np.ones(p.m)
    prob[[0, 3]] = 0.0
    q = p.with_features(p.features.with_probability(prob))
    sel = LazyGreedy().select(q, q.m - 2)  # every usable candidate
    assert sorted(sel.selected.tolist()) == sorted(set(range(q.m)) - {0, 3})
    assert sel.selected.tolist() == Greedy("logdet").select(q, q.m - 2).selected.tolist()


def test_gain_of_equals_gains_bitwise(problem):
    """The numpy path: lazy greedy's one-candidate path gives exactly the batched gains, before and after commits."""
    obj = measures.LogDetObjective()
    with kernels.using("numpy"):  # the backend is the one initialize() finds
        obj.initialize(problem)
    for f in (None, 0, problem.m // 2):
        if f is not None:
            obj.commit(f)
        batched = obj.gains(np.arange(problem.m))
        with blas_threads(1):  # gain_of's contract, as gains() runs
            one = np.array([obj.gain_of(g) for g in range(problem.m)])
        assert np.array_equal(one, batched)
        assert np.array_equal(one, np.array([obj.gains(np.array([g]))[0] for g in range(problem.m)]))


def test_shifted_window_visibility_equals_full():
    """The case study's visibility, shifted from the last window, is exactly the full computation."""
    from netfeat.models.vision import visibility
    from netfeat.scenarios.paper import PaperScenario
    from netfeat.simulation import TrialLoop

    sc = PaperScenario(robots=4, horizon=6, steps=14, landmarks=80, method="uniform", seed=3)
    loop = TrialLoop(sc)
    seen = 0
    for t in range(12):
        problem = loop.plan()
        s = loop.scene
        full = visibility(s.positions, s.camera_rotation, s.camera_offset, s.landmarks, sc.fov_deg, sc.max_range)
        assert np.array_equal(s.visible, full)
        seen += int(full[:, 0].any(axis=1).sum())
        _, ids = loop.select(problem)
        loop.advance(ids)
    assert seen > 0  # landmarks are seen at the re-planned first step

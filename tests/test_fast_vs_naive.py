"""The fast kernels against the naive dense reference that ships with the benchmark.

Speed must not change results: on small instances the fast and naive paths agree
to ``CHECK_RTOL`` (1e-9, relative to the largest entry) on ``H^f`` and on the leverage scores,
and give identical greedy picks for log det and trace of the inverse.  The naive reference
(:mod:`netfeat.bench.naive`) builds every ``H^f`` as a dense ``n x n`` matrix from the paper's
stacked model and recomputes the measure from scratch for every candidate.

The last test runs ``netfeat bench --quick`` end to end once (about 45 s, marked slow).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import netfeat as nf
from netfeat import bench, measures
from netfeat._linalg import flat_block_index, gather_blocks, spd_inverse, take_blocks
from netfeat.measures import _greedy_kernels
from netfeat.models.vision import TRIANGULATION_RTOL, feature_information
from netfeat.selection import Greedy, LazyGreedy, get_selector

RTOL = bench.CHECK_RTOL


def _rel(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b)))


def _scene(seed: int, robots: int = 3, candidates: int = 30, horizon: int = 5):
    sc = bench.bench_scene(robots, candidates, seed, horizon=horizon)
    return sc, sc.build_problem()


@pytest.fixture(scope="module", params=[0, 1, 2])
def scene_problem(request):
    return _scene(request.param)


@pytest.fixture(scope="module")
def generic_problem():
    """Random PSD blocks (no bearing structure) with survival probabilities: the generic path."""
    rng = np.random.default_rng(7)
    n, m = 30, 14
    supports, blocks = [], []
    for _ in range(m):
        s = int(rng.integers(2, 10))
        S = np.sort(rng.choice(n, size=s, replace=False))
        G = rng.normal(size=(s, max(1, s - 2)))
        supports.append(S)
        blocks.append(G @ G.T)
    A = rng.normal(size=(n, n))
    fs = nf.FeatureSet.from_blocks(n, supports, blocks, probability=rng.uniform(0.2, 1.0, m))
    return nf.Problem(A @ A.T / n + np.eye(n), fs)


def _dense(problem) -> list[np.ndarray]:
    return [problem.features.dense(f) for f in range(problem.m)]


def test_feature_information_matches_stacked_model(scene_problem):
    sc, p = scene_problem
    naive = bench.naive_feature_information(sc)
    assert len(naive) == p.m
    for f in range(p.m):
        assert _rel(p.features.dense(f), naive[f]) <= RTOL


def test_feature_groups_match_flat_layout(scene_problem):
    sc, p = scene_problem
    terms = feature_information(sc.positions, sc.camera_rotation, sc.camera_offset, sc.landmarks, sc.visible,
                                sc.sigma_vision, TRIANGULATION_RTOL)
    fs = terms.features
    for g in fs.groups:  # the stacks handed over by feature_information, not gathered again
        for r, f in enumerate(g.positions):
            assert np.array_equal(g.index[r], fs.support(f))
            assert np.array_equal(g.block[r], fs.block_of(f))
            assert np.array_equal(g.block[r], g.block[r].T)


@pytest.mark.parametrize("which", ["scene", "generic"])
def test_leverage_scores_match_naive(which, scene_problem, generic_problem):
    p = scene_problem[1] if which == "scene" else generic_problem
    r_naive = bench.naive_leverage_scores(p.prior, _dense(p), probability=p.features.probability)
    s = nf.leverage_scores(p)
    assert _rel(s.r, r_naive) <= RTOL
    assert abs(s.r.sum() - p.n) <= 1e-9 * p.n


def test_leverage_scores_naive_from_a_function(scene_problem):
    p = scene_problem[1]
    a = bench.naive_leverage_scores(p.prior, _dense(p))
    b = bench.naive_leverage_scores(p.prior, p.features.dense, p.m)
    assert np.array_equal(a, b)


@pytest.mark.parametrize("measure", ["logdet", "trace"])
@pytest.mark.parametrize("which", ["scene", "generic"])
def test_greedy_picks_match_naive(measure, which, scene_problem, generic_problem):
    p = scene_problem[1] if which == "scene" else generic_problem
    k = min(8, p.m)
    picks, gains = bench.naive_greedy(p.prior, _dense(p), k, measure)
    sel = Greedy(measure).select(p, k)
    assert np.array_equal(sel.selected, picks)
    assert _rel(sel.gains, gains) <= RTOL
    if measure == "logdet":
        lazy = LazyGreedy(measure).select(p, k)
        assert np.array_equal(lazy.selected, picks)
        assert _rel(lazy.gains, gains) <= RTOL


def test_structured_and_generic_gains_agree(scene_problem, monkeypatch):
    """The bearing-structure path (2s/3 dimensions) and the s x s path give the same gains."""
    p = scene_problem[1]
    fast = {m: Greedy(m).select(p, 6) for m in ("logdet", "trace")}
    assert all(st.all for st in _structures(p))
    monkeypatch.setattr(_greedy_kernels, "STRUCTURE_RTOL", -1.0)  # no block qualifies: generic path only
    assert not any(st.all for st in _structures(p))
    for m, sel in fast.items():
        gen = Greedy(m).select(p, 6)
        assert np.array_equal(gen.selected, sel.selected)
        assert _rel(gen.gains, sel.gains) <= 1e-11


def _structures(p):
    return [_greedy_kernels.Structure(g.block) for g in p.features.groups]


def test_structure_reconstructs_the_blocks(scene_problem):
    p = scene_problem[1]
    for g in p.features.groups:
        st = _greedy_kernels.Structure(g.block)
        assert st.all
        q = g.size // 3
        T = np.zeros((len(g.positions), g.size, 2 * q))
        for o in range(q):
            T[:, 3 * o:3 * o + 3, 2 * o:2 * o + 2] = st.T[:, o]
        B = T @ st.Bt @ T.transpose(0, 2, 1)
        scale = np.abs(g.block).max(axis=(1, 2))
        assert np.all(np.abs(B - g.block).max(axis=(1, 2)) <= 1e-10 * scale)


def test_stochastic_greedy_unchanged_by_grouping(scene_problem):
    """Subsets of groups (stochastic greedy) use the same kernels as full groups."""
    p = scene_problem[1]
    a = get_selector("stochastic-greedy", epsilon=0.5).select(p, 5, rng=3)
    obj = measures.LogDetObjective()
    obj.initialize(p)
    for f, g in zip(a.selected, a.gains):
        full = obj.gains(np.arange(p.m))
        one = obj.gains(np.array([f]))[0]
        assert abs(full[f] - g) <= 1e-12 * abs(g) and abs(one - g) <= 1e-12 * abs(g)
        obj.commit(int(f))


@pytest.mark.parametrize("mask_max_n", [2048, 0])  # the masked copy, and the tiles
def test_spd_inverse_in_place_and_symmetric(mask_max_n, monkeypatch):
    from netfeat import _linalg

    monkeypatch.setattr(_linalg, "_MIRROR_MASK_MAX_N", mask_max_n)
    rng = np.random.default_rng(0)
    for n in (1, 3, 255, 256, 300):
        A = rng.normal(size=(n, n))
        H = A @ A.T + n * np.eye(n)
        ref = np.linalg.inv(H)
        S = spd_inverse(H)
        assert np.array_equal(S, S.T)
        assert _rel(S, ref) <= 1e-12
        H2 = H.copy()
        S2 = spd_inverse(H2, overwrite=True)
        assert np.shares_memory(S2, H2) and np.array_equal(S2, S)
    with pytest.raises(nf.NotPositiveDefiniteError, match="not positive definite"):
        spd_inverse(-np.eye(3))


def test_take_blocks_equals_gather(generic_problem):
    p = generic_problem
    A = np.arange(p.n * p.n, dtype=float).reshape(p.n, p.n)
    for g in p.features.groups:
        assert np.array_equal(take_blocks(A, flat_block_index(g.index, p.n)), gather_blocks(A, g.index))


def test_feature_sum_matches_dense(generic_problem):
    p = generic_problem
    dense = _dense(p)
    pos = np.array([0, 3, 3, 5, 9])
    w = np.array([1.0, 2.0, 0.5, 3.0, 0.25])
    ref = sum(c * dense[f] for f, c in zip(pos, w))
    assert _rel(p.features.sum(pos, w), ref) <= 1e-14
    assert _rel(p.features.sum(), sum(dense)) <= 1e-14
    with pytest.raises(nf.InputError, match="C-contiguous"):
        p.features.add_to(np.zeros((p.n, p.n)).T.copy(order="F"))


@pytest.mark.slow
def test_bench_quick_runs(tmp_path):
    """``netfeat bench --quick`` end to end, so the benchmark never rots (CI runs it once).

    Its run time is printed by the benchmark, not asserted here: timing targets belong in the
    benchmark's table, never in a unit test.
    """
    out = tmp_path / "bench.json"
    png = tmp_path / "bench.png"
    env = dict(os.environ)
    proc = subprocess.run([sys.executable, "-m", "netfeat", "bench", "--quick", "--json", str(out), "--plot", str(png)],
                          capture_output=True, text=True, timeout=900, env=env, cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "all fast/naive checks passed" in proc.stdout
    res = json.loads(out.read_text())
    assert res["ok"] and res["naive"]["ok"] and png.stat().st_size > 0
    assert {t["target"] for t in res["targets"]} == set(bench.TARGETS)
    from netfeat.bench.floors import FLOOR_TARGETS  # ratios to the floor, beside their targets

    assert {r["name"] for r in res["floors"]["rows"]} == set(FLOOR_TARGETS)
    assert all(r["floors"] > 0 and r["target_floors"] == FLOOR_TARGETS[r["name"]] for r in res["floors"]["rows"])
    assert res["seconds"] > 0
    assert [p["m"] for p in res["size_scans"]["vs_m"]] == [62, 250, 1000, 2500]  # the size scans of the plot

"""Benchmark: ``netfeat bench [--quick] [--json FILE] [--plot FILE]`` or ``python -m netfeat.bench``.

It times, on seeded random scenes (median of several repeats, ``time.perf_counter``):

(a) building every ``H^f`` (:func:`~netfeat.models.vision.feature_information`),
(b) all leverage scores, (c) leverage selection in budget mode, (d) greedy log det,
(e) lazy greedy log det, (f) greedy trace of the inverse, and (g) one whole step of the
case-study loop (``netfeat.experiments.casestudy.time_one_step``),

at the sizes of issue 6: *paper* (N = 10 robots, M = 20, n = 630) with 62 and 2,500 candidates,
budgets 20 and 100; *large* (N = 100, M = 20, n = 6,300) with 25,000 candidates, budget 200
(full run only; greedy (d) and (f) there with ``--large-greedy-budget``, 20 by default, since
200 picks take about 4 and 9 minutes).  ``--only`` runs some sections (:data:`SECTIONS`).  Peak memory is the ``tracemalloc`` peak of the allocations made during one
extra, untimed call (numpy reports its buffers to tracemalloc; BLAS workspaces are not
counted); the process's peak resident size (``resource.getrusage``) is printed at the end.

It also runs a naive dense reference that ships here (:func:`naive_feature_information`,
:func:`naive_leverage_scores`, :func:`naive_greedy`): every ``H^f`` as a dense ``n x n``
matrix from the paper's stacked model (eq. Hf_mat), leverage as ``Tr(H(Theta)^-1 H~^f)``
with dense matrices, and greedy selection that recomputes the measure from scratch for every
candidate.  It checks that the fast and naive paths give the same ``H^f`` and scores (to
``CHECK_RTOL`` relative to the largest entry) and identical picks before it prints the
speed-up of each fast path, and it writes a log-log plot of time against the number of
candidates (N = 10) and against N (250 candidates per robot).

Scenes
------
``random_scene`` trajectories (robots 1 apart, moving 0.3 per step) with cameras of field of
view 60 degrees and range 4: every landmark is seen by a few robots over part of the
horizon, so supports stay local (about 10 observations, ``s_f`` about 30 of n states, at
every N).  Landmarks are uniform in the box of ``random_scene`` (the trajectories' box grown
by range/2 horizontally and 2 vertically); the first ``m`` triangulable ones are kept.  The
command line's default camera (90 degrees, range 8) makes every landmark visible to most
robots (``s_f`` about 110 at N = 10): the full run reports that scene too, as a reference,
without targets.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import resource
import sys
import time
import tracemalloc
from typing import Any, Callable

import numpy as np

from .cli import register_command

__all__ = [
    "TARGETS", "CHECK_RTOL", "bench_scene", "naive_feature_information", "naive_leverage_scores",
    "naive_greedy", "run_benchmark", "main",
]

#: Relative agreement required between the fast and the naive paths: ``max |fast - naive|``
#: over ``max |naive|`` for the ``H^f`` blocks, the leverage scores and the greedy gains.
CHECK_RTOL = 1e-9

#: Camera of the benchmark scenes (see module docstring): full field of view, degrees, and range.
FOV_DEG, MAX_RANGE = 60.0, 4.0

#: Targets of issue 6 on a 2-core machine: key -> (description, limit, unit).
TARGETS: dict[str, tuple[str, float, str]] = {
    "a@paper-2500": ("all H^f, paper size, 2,500 candidates", 0.050, "s"),
    "b@paper-2500": ("all leverage scores, paper size, 2,500 candidates", 0.030, "s"),
    "d@paper-2500/k100": ("greedy log det, 2,500 candidates, k = 100", 5.0, "s"),
    "e@paper-2500/k100": ("lazy greedy log det, 2,500 candidates, k = 100", 1.0, "s"),
    "g/leverage": ("one case-study step with leverage selection", 0.020, "s"),
    "g/uniform": ("one case-study step with uniform selection", 0.020, "s"),
    "g/greedy": ("one case-study step with greedy selection", 0.100, "s"),
    "speedup/b": ("leverage scores vs naive dense, paper size", 100.0, "x"),
    "speedup/d": ("greedy log det vs naive dense, paper size", 100.0, "x"),
    "b@large": ("all leverage scores, N = 100, 25,000 candidates", 10.0, "s"),
    "b@large/mem": ("peak memory of the leverage scores, large size", 4.0 * 2**30, "B"),
}

_LOG: list[str] = []


def _say(line: str = "") -> None:
    print(line, flush=True)
    _LOG.append(line)


# -- scenes ----------------------------------------------------------------------------
def bench_scene(robots: int, candidates: int, seed: int = 0, fov_deg: float = FOV_DEG, max_range: float = MAX_RANGE,
                horizon: int = 20):
    """A :class:`~netfeat.scenarios.Scene` with exactly ``candidates`` triangulable landmarks.

    Trajectories and cameras come from ``random_scene(robots, horizon, 0, seed)``; landmarks
    are drawn uniformly from ``random_scene``'s landmark box in chunks (seeded by ``seed``),
    their visibility computed chunk by chunk (it is (L, K, N) per chunk), and the first
    ``candidates`` triangulable ones are kept in draw order.
    """
    from .models.vision import TRIANGULATION_RTOL, feature_information, visibility
    from .scenarios import random_scene

    base = random_scene(robots, horizon, 0, seed, fov_deg=fov_deg, max_range=max_range)
    pos = base.positions
    lo = pos.reshape(-1, 3).min(axis=0) - [max_range / 2, max_range / 2, 2.0]
    hi = pos.reshape(-1, 3).max(axis=0) + [max_range / 2, max_range / 2, 2.0]
    rng = np.random.default_rng([seed, 6])
    K, N = pos.shape[:2]
    # Draw about 8 landmarks per wanted candidate at a time, with at most 160 MB of (L, K, N, 3) temporaries.
    chunk = int(min(max(256, 8 * candidates), max(256, 2e7 // (K * N * 3))))
    kept_lm, kept_vis = [], []
    have = 0
    for _ in range(10_000):
        lm = rng.uniform(lo, hi, (chunk, 3))
        vis = visibility(pos, base.camera_rotation, base.camera_offset, lm, fov_deg, max_range)
        two = vis.reshape(chunk, -1).sum(axis=1) >= 2
        lm, vis = lm[two], vis[two]
        if len(lm):
            terms = feature_information(pos, base.camera_rotation, base.camera_offset, lm, vis,
                                        base.sigma_vision, TRIANGULATION_RTOL)
            ok = terms.features.ids
            kept_lm.append(lm[ok])
            kept_vis.append(vis[ok])
            have += len(ok)
        if have >= candidates:
            break
    lm = np.concatenate(kept_lm)[:candidates]
    vis = np.concatenate(kept_vis)[:candidates]
    return dataclasses.replace(base, landmarks=lm, visible=vis)


def _scene_stats(problem) -> dict[str, Any]:
    s = problem.features.sizes
    return {"n": problem.n, "m": problem.m, "mean_support": float(s.mean()), "max_support": int(s.max()),
            "block_MiB": float((s.astype(float) ** 2).sum() * 8 / 2**20), "groups": len(problem.features.groups)}


# -- naive dense reference -------------------------------------------------------------
def naive_feature_information(scene) -> list[np.ndarray]:
    """Every landmark's ``H^f`` as a dense ``(n, n)`` matrix from the stacked model (eq. Hf_mat).

    ``H^f = F^T D F - F^T D E (E^T D E)^-1 E^T D F`` with ``D = diag(sigma^-2)`` and the
    literal ``F``, ``E`` of :func:`~netfeat.models.vision.stacked_model`.
    """
    from .models.vision import stacked_model

    out = []
    for l in range(len(scene.landmarks)):
        F, E, sd = stacked_model(scene.positions, scene.camera_rotation, scene.camera_offset, scene.landmarks[l],
                                 scene.visible[l], scene.sigma_vision)
        D = sd**-2
        FtD = F.T * D
        H = FtD @ F - (FtD @ E) @ np.linalg.solve((E.T * D) @ E, E.T * D @ F)
        out.append(0.5 * (H + H.T))
    return out


def naive_leverage_scores(prior: np.ndarray, dense: "list[np.ndarray] | Callable[[int], np.ndarray]",
                          m: int | None = None) -> np.ndarray:
    """``r_f = Tr(H(Theta)^-1 H~^f)`` with ``H~^f = H_tilde / m + H^f`` (eq. lever_score), all dense.

    ``dense`` is the list of dense ``H^f`` or a function ``f -> H^f`` (then ``m`` is needed; the
    matrices are made twice, once for ``H(Theta)`` and once for the traces, so that only one is
    held at a time).  ``H(Theta)^-1`` by ``numpy.linalg.inv``; each trace as ``sum(Sigma * H~^f)``,
    the O(n^2) form of ``Tr(Sigma H~^f)`` for symmetric matrices (cheaper than the product, so
    the speed-ups reported against it are conservative).
    """
    get = dense.__getitem__ if not callable(dense) else dense
    m = len(dense) if m is None else m
    H = prior.copy()
    for f in range(m):
        H += get(f)
    sigma = np.linalg.inv(H)
    return np.array([float(np.sum(sigma * (prior / m + get(f)))) for f in range(m)])


def naive_greedy(prior: np.ndarray, dense: "list[np.ndarray] | Callable[[int], np.ndarray]", budget: int,
                 measure: str = "logdet", m: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Greedy selection that recomputes the measure from scratch for every candidate.

    ``measure`` is ``"logdet"`` (gain ``log det(H + H^f) - log det H``) or ``"trace"`` (gain
    ``Tr(H^-1) - Tr((H + H^f)^-1)``), each by a dense Cholesky of ``H + H^f``.  ``dense`` is
    the list of dense ``H^f`` or a function ``f -> H^f`` (then ``m`` is needed).  Ties go to
    the lowest position, as in :func:`netfeat.selection.pick_best`.  Returns (picks, gains).
    """
    from .measures import logdet, trace_inverse
    from .selection import pick_best

    get = dense.__getitem__ if not callable(dense) else dense
    m = len(dense) if m is None else m
    value = logdet if measure == "logdet" else (lambda H: -trace_inverse(H))
    H = prior.copy()
    remaining = np.arange(m)
    chosen, gains = [], []
    for _ in range(budget):
        now = value(H)
        g = np.array([value(H + get(f)) - now for f in remaining])
        j = pick_best(g, remaining)
        f = int(remaining[j])
        H = H + get(f)
        chosen.append(f)
        gains.append(float(g[j]))
        remaining = np.delete(remaining, j)
    return np.array(chosen, dtype=np.int64), np.array(gains)


# -- measuring -------------------------------------------------------------------------
def _timed(fn: Callable[[], Any], repeats: int) -> tuple[list[float], Any]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return times, out


def _peak_bytes(fn: Callable[[], Any]) -> int:
    """tracemalloc peak of the allocations made during one call of ``fn``."""
    was = tracemalloc.is_tracing()
    if not was:
        tracemalloc.start()
    tracemalloc.reset_peak()
    base = tracemalloc.get_traced_memory()[0]
    fn()
    peak = tracemalloc.get_traced_memory()[1] - base
    if not was:
        tracemalloc.stop()
    return int(peak)


class _Rows:
    """Collects measurement rows and prints them as a table."""

    def __init__(self) -> None:
        self.rows: list[dict[str, Any]] = []

    def measure(self, op: str, size: str, fn: Callable[[], Any], repeats: int, k: int | None = None,
                memory: bool = True, note: str = "") -> tuple[dict[str, Any], Any]:
        times, out = _timed(fn, repeats)
        row = {"op": op, "size": size, "k": k, "median_s": float(np.median(times)), "min_s": float(min(times)),
               "repeats": repeats, "peak_bytes": _peak_bytes(fn) if memory else None, "note": note}
        self.rows.append(row)
        _say(f"  {op:<3} {size:<14} {'' if k is None else 'k=' + str(k):<6} median {_fmt_s(row['median_s']):>9}"
             f"  min {_fmt_s(row['min_s']):>9}  x{repeats}"
             + ("" if row["peak_bytes"] is None else f"  peak {row['peak_bytes'] / 2**20:8.1f} MiB") + (f"  {note}" if note else ""))
        return row, out

    def find(self, op: str, size: str, k: int | None = None) -> dict[str, Any] | None:
        for r in self.rows:
            if r["op"] == op and r["size"] == size and r["k"] == k:
                return r
        return None


def _fmt_s(t: float | None) -> str:
    if t is None:
        return "-"
    if t < 1e-3:
        return f"{t * 1e6:.0f} us"
    if t < 1.0:
        return f"{t * 1e3:.1f} ms"
    return f"{t:.2f} s"


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(float(np.max(np.abs(b))), np.finfo(float).tiny)) if b.size else 0.0


# -- the benchmark ---------------------------------------------------------------------
def _problem_of(scene):
    return scene.build_problem(validate=False)


def _ops_on(rows: _Rows, size: str, scene, problem, plan: dict[str, Any], seed: int) -> dict[str, Any]:
    """Time (a)-(f) on one scene as ``plan`` says; returns the selections made."""
    from .models.vision import TRIANGULATION_RTOL, feature_information
    from .scores import leverage_scores
    from .selection import get_selector

    args = (scene.positions, scene.camera_rotation, scene.camera_offset, scene.landmarks, scene.visible,
            scene.sigma_vision, TRIANGULATION_RTOL)
    out: dict[str, Any] = {}
    R = plan["repeats"]
    rows.measure("a", size, lambda: feature_information(*args), plan.get("build_repeats", R))
    rows.measure("b", size, lambda: leverage_scores(problem), R)
    for k in plan.get("leverage_k", []):
        rows.measure("c", size, lambda: get_selector("leverage").select(problem, k, seed), R, k=k)
    for k in plan.get("greedy_k", []):
        _, out[("d", k)] = rows.measure("d", size, lambda: get_selector("greedy", measure="logdet").select(problem, k, seed),
                                        plan.get("greedy_repeats", 1), k=k, memory=plan.get("greedy_memory", True))
    for k in plan.get("lazy_k", []):
        _, out[("e", k)] = rows.measure("e", size, lambda: get_selector("lazy-greedy", measure="logdet").select(problem, k, seed),
                                        plan.get("lazy_repeats", R), k=k, memory=plan.get("greedy_memory", True))
        d = out.get(("d", k))
        if d is not None:
            same = bool(np.array_equal(d.selected, out[("e", k)].selected))
            rows.rows[-1]["same_picks_as_greedy"] = same
            _say(f"      lazy greedy picks {'identical to' if same else 'DIFFER from'} greedy's (k = {k})")
            if not same:
                out["failed"] = True
    for k in plan.get("trace_k", []):
        _, out[("f", k)] = rows.measure("f", size, lambda: get_selector("greedy", measure="trace").select(problem, k, seed),
                                        plan.get("greedy_repeats", 1), k=k, memory=plan.get("greedy_memory", True))
    return out


def _naive_section(rows: _Rows, small: tuple, paper: tuple, k_logdet: int, k_trace: int, seed: int,
                   repeats: int, k_big: int = 0) -> dict[str, Any]:
    """Naive dense reference against the fast paths; checks first, then speed-ups.

    ``small`` = (scene, problem) with few candidates (the case study's 62): every naive path
    runs on it, from the stacked-model ``H^f`` on.  ``paper`` = the 2,500-candidate problem:
    naive leverage scores (c, b) run on it too, with dense ``H^f`` made from the stored blocks
    one at a time (8 GB would not fit at once), and so does naive greedy log det with budget
    ``k_big`` when it is positive (each step is 2,500 dense Cholesky factorisations).  Both
    paths run BLAS on one thread, as the fast path does at n < THREADED_MIN_N.
    """
    from ._linalg import blas_threads
    from ._validation import check_random_state
    from .models.vision import TRIANGULATION_RTOL, feature_information
    from .scores import leverage_scores
    from .selection import LeverageSampler, draw_distinct, get_selector

    scene, problem = small
    big = paper[1]
    size = f"naive/m{problem.m}"
    res: dict[str, Any] = {"n": problem.n, "m": problem.m, "m_scores": big.m, "k_logdet": k_logdet, "k_trace": k_trace,
                           "k_big": k_big, "checks": {}}
    args = (scene.positions, scene.camera_rotation, scene.camera_offset, scene.landmarks, scene.visible,
            scene.sigma_vision, TRIANGULATION_RTOL)
    t_naive: dict[str, float] = {}
    checks = res["checks"]
    with blas_threads(1):
        t0 = time.perf_counter()
        dense = naive_feature_information(scene)
        t_naive["a"] = time.perf_counter() - t0
        r_small = naive_leverage_scores(problem.prior, dense)
        t0 = time.perf_counter()
        r_big = naive_leverage_scores(big.prior, big.features.dense, big.m)
        picks_c = draw_distinct(np.maximum(r_big, 0.0), check_random_state(seed), k_logdet, None)[0]
        t_naive["c"] = time.perf_counter() - t0
        t_naive["b"] = t_naive["c"]  # the draws take microseconds
        t0 = time.perf_counter()
        picks_d, gains_d = naive_greedy(problem.prior, dense, k_logdet, "logdet")
        t_naive["d"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        picks_f, gains_f = naive_greedy(problem.prior, dense, k_trace, "trace")
        t_naive["f"] = time.perf_counter() - t0
        if k_big:
            t0 = time.perf_counter()
            picks_D, gains_D = naive_greedy(big.prior, big.features.dense, k_big, "logdet", big.m)
            t_naive["D"] = time.perf_counter() - t0
    fs = problem.features
    checks["H^f"] = max(_rel(fs.dense(f), dense[f]) for f in range(problem.m))
    checks["scores"] = _rel(leverage_scores(problem).r, r_small)
    t_fast: dict[str, float] = {}
    row, _ = rows.measure("a", size, lambda: feature_information(*args), repeats)
    t_fast["a"] = row["median_s"]
    row, lev = rows.measure("b", f"naive/m{big.m}", lambda: leverage_scores(big), 2 * repeats + 1)
    t_fast["b"] = row["median_s"]
    checks[f"scores m={big.m}"] = _rel(lev.r, r_big)
    row, sel_c = rows.measure("c", f"naive/m{big.m}", lambda: LeverageSampler().select(big, k_logdet, seed), repeats, k=k_logdet)
    t_fast["c"] = row["median_s"]
    checks["picks c"] = bool(np.array_equal(sel_c.selected, picks_c))
    row, sel_d = rows.measure("d", size, lambda: get_selector("greedy", measure="logdet").select(problem, k_logdet, seed),
                              repeats, k=k_logdet)
    t_fast["d"] = row["median_s"]
    row, sel_e = rows.measure("e", size, lambda: get_selector("lazy-greedy", measure="logdet").select(problem, k_logdet, seed),
                              repeats, k=k_logdet)
    t_fast["e"] = row["median_s"]
    row, sel_f = rows.measure("f", size, lambda: get_selector("greedy", measure="trace").select(problem, k_trace, seed),
                              repeats, k=k_trace)
    t_fast["f"] = row["median_s"]
    if k_big:
        row, sel_D = rows.measure("d", f"naive/m{big.m}", lambda: get_selector("greedy", measure="logdet").select(big, k_big, seed),
                                  repeats, k=k_big)
        t_fast["D"] = row["median_s"]
        checks[f"picks d m={big.m}"] = bool(np.array_equal(sel_D.selected, picks_D))
        checks[f"gains d m={big.m}"] = _rel(sel_D.gains, gains_D)
    checks["picks d"] = bool(np.array_equal(sel_d.selected, picks_d))
    checks["gains d"] = _rel(sel_d.gains, gains_d)
    checks["picks e"] = bool(np.array_equal(sel_e.selected, picks_d))
    checks["picks f"] = bool(np.array_equal(sel_f.selected, picks_f))
    checks["gains f"] = _rel(sel_f.gains, gains_f)
    ok = all((v <= CHECK_RTOL) if isinstance(v, float) else v for v in checks.values())
    res["ok"] = ok
    res["naive_s"] = t_naive
    res["fast_s"] = t_fast
    _say(f"  naive dense reference, n = {problem.n}: H^f, greedy log det (k = {k_logdet}) and trace (k = {k_trace}) on "
         f"m = {problem.m}; leverage scores and selection (k = {k_logdet}) on m = {big.m}")
    for key, v in checks.items():
        if isinstance(v, float):
            _say(f"      check {key:<14} max|fast - naive| / max|naive| = {v:.2e}  {'ok' if v <= CHECK_RTOL else 'FAIL'} "
                 f"(<= {CHECK_RTOL:g})")
        else:
            _say(f"      check {key:<14} {'identical picks' if v else 'DIFFERENT PICKS'}")
    # (e) is compared with naive greedy (same picks, same k); (c) is naive scores + the same draws.
    ref = {"a": "a", "b": "b", "c": "c", "d": "d", "D": "D", "e": "d", "f": "f"}
    what = {"a": f"m = {problem.m}", "b": f"m = {big.m}", "c": f"m = {big.m}", "d": f"m = {problem.m}",
            "D": f"m = {big.m}", "e": f"m = {problem.m}", "f": f"m = {problem.m}"}
    res["speedup"] = {}
    for op in ["a", "b", "c", "d"] + (["D"] if k_big else []) + ["e", "f"]:
        if ok:
            sp = t_naive[ref[op]] / t_fast[op]
            res["speedup"][op] = sp
            label = "d" if op == "D" else op
            kk = {"c": k_logdet, "d": k_logdet, "e": k_logdet, "f": k_trace, "D": k_big}.get(op)
            _say(f"      ({label}) {what[op]:<9} {'' if kk is None else 'k=' + str(kk):<5} naive {_fmt_s(t_naive[ref[op]]):>9}  "
                 f"fast {_fmt_s(t_fast[op]):>9}  speed-up {sp:8.0f}x")
        else:
            _say(f"      ({op}) speed-up not reported: a check failed")
    return res


def _casestudy_section(rows: _Rows, quick: bool, seed: int) -> dict[str, Any]:
    try:
        from .experiments.casestudy import time_one_step
    except ImportError:
        _say("  (g) not available yet")
        return {"available": False}
    out: dict[str, Any] = {"available": True}
    for method in ("leverage", "uniform", "greedy"):
        kw = {"repeats": 3, "warm_steps": 5} if quick else {}
        t0 = time.perf_counter()
        parts = time_one_step(method, seed, **kw)
        out[method] = parts
        row = {"op": "g", "size": f"case-study/{method}", "k": None, "median_s": float(parts["total"]),
               "min_s": None, "repeats": kw.get("repeats", 5), "peak_bytes": None,
               "note": "build {build:.1f} ms, select {select:.1f} ms, filter {filter:.1f} ms".format(
                   **{k: v * 1e3 for k, v in parts.items() if k != "total"})}
        rows.rows.append(row)
        _say(f"  g   {'case-study':<14} {method:<6} median {_fmt_s(row['median_s']):>9}  ({row['note']};"
             f" {time.perf_counter() - t0:.1f} s with warm-up)")
    return out


def _sweeps(quick: bool, seed: int, built: dict[tuple[int, int], tuple]) -> dict[str, Any]:
    """Times of (a), (b), (d) and (e) (k = 20) against m at N = 10 and against N at m = 250 N.

    ``built`` maps (N, m) to scenes and problems already made (they are reused).
    """
    from .models.vision import TRIANGULATION_RTOL, feature_information
    from .scores import leverage_scores
    from .selection import get_selector

    def point(N, m, reps):
        if (N, m) not in built:
            sc = bench_scene(N, m, seed)
            built[(N, m)] = (sc, _problem_of(sc))
        scene, problem = built[(N, m)]
        args = (scene.positions, scene.camera_rotation, scene.camera_offset, scene.landmarks, scene.visible,
                scene.sigma_vision, TRIANGULATION_RTOL)
        k = min(20, problem.m)
        return {"N": N, "m": m, "n": problem.n,
                "a": float(np.median(_timed(lambda: feature_information(*args), reps)[0])),
                "b": float(np.median(_timed(lambda: leverage_scores(problem), reps)[0])),
                "d": float(np.median(_timed(lambda: get_selector("greedy").select(problem, k, seed), 1)[0])),
                "e": float(np.median(_timed(lambda: get_selector("lazy-greedy").select(problem, k, seed), reps)[0]))}

    ms = [62, 250, 1000, 2500] if quick else [62, 250, 1000, 2500, 5000]
    Ns = [2, 5, 10] if quick else [2, 5, 10, 20, 50, 100]
    return {"k": 20, "vs_m": [point(10, m, 3) for m in ms],
            "vs_N": [point(N, 250 * N, 1 if N >= 50 else 3) for N in Ns]}


def plot_sweeps(sweeps: dict[str, Any], path: str) -> None:
    """Log-log plot of time against candidates (N = 10) and against N (m = 250 N)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = {"a": "(a) all H^f", "b": "(b) leverage scores", "d": "(d) greedy log det, k=20", "e": "(e) lazy greedy, k=20"}
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, key, xk, xl in ((axes[0], "vs_m", "m", "candidates |Theta| (N = 10, n = 630)"),
                            (axes[1], "vs_N", "N", "robots N (M = 20, 250 candidates per robot)")):
        pts = sweeps[key]
        x = [p[xk] for p in pts]
        for op, lab in labels.items():
            ax.loglog(x, [p[op] for p in pts], "o-", label=lab)
        ax.set_xlabel(xl)
        ax.set_ylabel("median time, s")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("netfeat bench: time on this machine (log-log)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _status(key: str, value: float | None) -> tuple[str, str]:
    desc, limit, unit = TARGETS[key]
    if value is None:
        return "-", "not run"
    if unit == "x":
        ok = value >= limit
        return f">= {limit:.0f}x", ("PASS" if ok else f"MISS ({value / limit:.2f} of the target)")
    if unit == "B":
        ok = value <= limit
        return f"<= {limit / 2**30:.0f} GiB", ("PASS" if ok else f"MISS ({value / limit:.2f}x the limit)")
    ok = value <= limit
    return f"<= {_fmt_s(limit)}", ("PASS" if ok else f"MISS ({value / limit:.2f}x the limit)")


def _targets_table(rows: _Rows, naive: dict[str, Any] | None, large_mem: float | None) -> list[dict[str, Any]]:
    def med(op, size, k=None):
        r = rows.find(op, size, k)
        return None if r is None else r["median_s"]

    values = {
        "a@paper-2500": med("a", "paper-2500"),
        "b@paper-2500": med("b", "paper-2500"),
        "d@paper-2500/k100": med("d", "paper-2500", 100),
        "e@paper-2500/k100": med("e", "paper-2500", 100),
        "g/leverage": med("g", "case-study/leverage"),
        "g/uniform": med("g", "case-study/uniform"),
        "g/greedy": med("g", "case-study/greedy"),
        "speedup/b": None if not naive or not naive.get("ok") else naive["speedup"]["b"],
        "speedup/d": None if not naive or not naive.get("ok") else naive["speedup"].get("D", naive["speedup"]["d"]),
        "b@large": med("b", "large-25000"),
        "b@large/mem": large_mem,
    }
    where = {}
    if naive and naive.get("ok"):
        where["speedup/b"] = f" (m = {naive['m_scores']})"
        where["speedup/d"] = (f" (m = {naive['m_scores']}, k = {naive['k_big']})" if "D" in naive["speedup"]
                              else f" (m = {naive['m']}, k = {naive['k_logdet']})")
    out = []
    _say("")
    _say(f"{'target':<66} {'measured':>12} {'target':>10}  status")
    for key, v in values.items():
        desc, limit, unit = TARGETS[key]
        desc += where.get(key, "")
        tgt, st = _status(key, v)
        shown = "-" if v is None else (f"{v:.0f}x" if unit == "x" else f"{v / 2**30:.2f} GiB" if unit == "B" else _fmt_s(v))
        _say(f"{desc:<66} {shown:>12} {tgt:>10}  {st}")
        out.append({"target": key, "description": desc, "measured": v, "limit": limit, "unit": unit, "status": st})
    return out


#: The benchmark's sections, in the order they run (``--only`` picks some).
SECTIONS = ("paper", "naive", "casestudy", "large", "sweeps", "floors")


def run_benchmark(quick: bool = False, seed: int = 0, json_path: str | None = None, plot_path: str | None = "netfeat-bench.png",
                  large: bool | None = None, large_greedy_budget: int = 20, only: "set[str] | None" = None) -> int:
    """Run the benchmark and print the table; returns 0, or 1 when a fast/naive check failed.

    ``large`` (default: not ``quick``) runs the N = 100 size: (a), (b), (c) and (e) with budget
    200, (d) and (f) with ``large_greedy_budget`` (20 by default: with 200 they take about 4
    and 9 minutes here).  ``only`` restricts the run to some of :data:`SECTIONS`.
    """
    _LOG.clear()
    t_start = time.perf_counter()
    large = (not quick) if large is None else large
    only = set(SECTIONS) if only is None else set(only)
    if not large:
        only.discard("large")
    rows = _Rows()
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    _say(f"netfeat bench ({'quick' if quick else 'full'}), seed {seed}: {platform.machine()}, {os.cpu_count()} cores, "
         f"numpy {np.__version__}, load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} at start")
    _say(f"scenes: random_scene trajectories, camera fov {FOV_DEG:g} deg, range {MAX_RANGE:g}; times are medians "
         "(time.perf_counter); peak = tracemalloc peak of one more call")
    failed = False
    result: dict[str, Any] = {"quick": quick, "seed": seed, "machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                                                                          "numpy": np.__version__, "load_average": load}}
    scenes = {}
    for label, m in (("paper-62", 62), ("paper-2500", 2500)):
        sc = bench_scene(10, m, seed)
        p = _problem_of(sc)
        scenes[label] = (sc, p)
        result.setdefault("scenes", {})[label] = _scene_stats(p)
    for label, (sc, p) in scenes.items():
        st = result["scenes"][label]
        _say(f"{label}: n = {st['n']}, m = {st['m']}, mean support {st['mean_support']:.1f} states (max {st['max_support']}), "
             f"H^f blocks {st['block_MiB']:.1f} MiB")
        if label == "paper-62":
            plan = {"repeats": 5, "leverage_k": [20], "greedy_k": [20], "lazy_k": [20], "trace_k": [20], "greedy_repeats": 3}
        elif quick:
            plan = {"repeats": 5, "leverage_k": [20, 100], "greedy_k": [100], "lazy_k": [100], "trace_k": [20],
                    "greedy_repeats": 1, "lazy_repeats": 3, "greedy_memory": False}
        else:
            plan = {"repeats": 7, "leverage_k": [20, 100], "greedy_k": [20, 100], "lazy_k": [20, 100], "trace_k": [20, 100],
                    "greedy_repeats": 3, "lazy_repeats": 5}
        if "paper" in only:
            sel = _ops_on(rows, label, sc, p, plan, seed)
            failed |= bool(sel.get("failed"))

    if not quick and "paper" in only:
        _say("")
        sc = bench_scene(10, 2500, seed, fov_deg=90.0, max_range=8.0)
        p = _problem_of(sc)
        st = result["scenes"]["paper-2500-wide"] = _scene_stats(p)
        _say(f"paper-2500-wide (reference, no targets: camera fov 90 deg, range 8, the CLI's default): n = {st['n']}, "
             f"m = {st['m']}, mean support {st['mean_support']:.1f} states (max {st['max_support']}), "
             f"H^f blocks {st['block_MiB']:.1f} MiB")
        _ops_on(rows, "paper-2500-wide", sc, p, {"repeats": 3, "leverage_k": [100], "lazy_k": [100], "lazy_repeats": 1,
                                                 "greedy_memory": False}, seed)
        del sc, p

    naive = None
    if "naive" in only:
        _say("")
        naive = _naive_section(rows, scenes["paper-62"], scenes["paper-2500"], k_logdet=5 if quick else 20,
                               k_trace=3 if quick else 10, seed=seed, repeats=5, k_big=0 if quick else 2)
        failed |= not naive["ok"]
        result["naive"] = naive

    if "casestudy" in only:
        _say("")
        result["casestudy"] = _casestudy_section(rows, quick, seed)

    large_pair = None
    large_mem = None
    if "large" in only:
        _say("")
        t0 = time.perf_counter()
        sc = bench_scene(100, 25_000, seed)
        p = _problem_of(sc)
        large_pair = (sc, p)
        st = result.setdefault("scenes", {})["large-25000"] = _scene_stats(p)
        _say(f"large-25000: n = {st['n']}, m = {st['m']}, mean support {st['mean_support']:.1f} states (max {st['max_support']}), "
             f"H^f blocks {st['block_MiB']:.1f} MiB (scene built in {time.perf_counter() - t0:.1f} s)")
        plan = {"repeats": 3, "build_repeats": 5, "leverage_k": [200], "greedy_k": [large_greedy_budget], "lazy_k": [200],
                "trace_k": [large_greedy_budget], "greedy_repeats": 1, "lazy_repeats": 1, "greedy_memory": False}
        sel = _ops_on(rows, "large-25000", sc, p, plan, seed)
        failed |= bool(sel.get("failed"))
        lev = rows.find("b", "large-25000")
        problem_bytes = p.prior.nbytes + sum(a.nbytes for a in (p.dynamics, p.network) if a is not None) \
            + p.features.block.nbytes + sum(g.block.nbytes + g.index.nbytes for g in p.features.groups)
        large_mem = lev["peak_bytes"] + problem_bytes
        _say(f"      leverage at the large size: {lev['peak_bytes'] / 2**20:.0f} MiB allocated during the call "
             f"+ {problem_bytes / 2**20:.0f} MiB of problem data = {large_mem / 2**30:.2f} GiB")
        # A Johnson-Lindenstrauss estimate is not needed: the exact dense path meets the target.
        del lev

    if "sweeps" in only:
        _say("")
        _say("sweeps for the plot (k = 20):")
        built = {(10, 62): scenes["paper-62"], (10, 2500): scenes["paper-2500"]}
        if large_pair is not None:
            built[(100, 25_000)] = large_pair
        sweeps = _sweeps(quick or not large, seed, built)
        for key in ("vs_m", "vs_N"):
            for pt in sweeps[key]:
                _say(f"  N = {pt['N']:>3}, m = {pt['m']:>6}: (a) {_fmt_s(pt['a']):>9}  (b) {_fmt_s(pt['b']):>9}  "
                     f"(d) {_fmt_s(pt['d']):>9}  (e) {_fmt_s(pt['e']):>9}")
        result["sweeps"] = sweeps
        if plot_path:
            plot_sweeps(sweeps, plot_path)
            _say(f"wrote {plot_path}")

    if "floors" in only:  # issue 12: the paper size against its floor, ratios beside targets
        from .floors import floor_ratios

        _say("")
        _say("paper size against the floor (one single-thread 630 x 630 dpotrf + dpotri, measured in this run):")
        result["floors"] = floor_ratios(seed, repeats=1 if quick else 7, say=_say, warm_steps=3 if quick else 20)
        _say(f"  floor = {result['floors']['floor_s'] * 1e3:.2f} ms")

    result["targets"] = _targets_table(rows, naive, large_mem)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # ru_maxrss is in KiB on Linux
    result["max_rss_bytes"] = rss
    result["rows"] = rows.rows
    result["seconds"] = time.perf_counter() - t_start
    result["ok"] = not failed
    _say("")
    _say(f"process peak resident memory (getrusage ru_maxrss): {rss / 2**30:.2f} GiB; "
         f"benchmark took {result['seconds']:.1f} s; {'all fast/naive checks passed' if not failed else 'A CHECK FAILED'}")
    if json_path:
        with open(json_path, "w") as fh:
            json.dump(_jsonable(result), fh, indent=1, allow_nan=True)
        _say(f"wrote {json_path}")
    return 0 if not failed else 1


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k) if not isinstance(k, tuple) else "/".join(map(str, k)): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


# -- command line ----------------------------------------------------------------------
def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quick", action="store_true", help="small run for CI (under a minute): no large size")
    p.add_argument("--json", metavar="FILE", default=None, help="also write all numbers as JSON")
    p.add_argument("--plot", metavar="FILE", default="netfeat-bench.png", help="log-log plot (default netfeat-bench.png)")
    p.add_argument("--seed", type=int, default=0, help="scene seed (default 0)")
    p.add_argument("--no-large", action="store_true", help="skip the large size (N = 100, 25,000 candidates)")
    p.add_argument("--large-greedy-budget", type=int, default=20, metavar="K",
                   help="budget of greedy log det and trace at the large size (default 20; 200 takes ~13 min)")
    p.add_argument("--only", default=None, metavar="SECTIONS",
                   help=f"comma-separated subset of: {', '.join(SECTIONS)} (default all)")
    # issue 12: the scaling figure (netfeat.scaling); the lead may move these into bench/.
    p.add_argument("--scaling", action="store_true",
                   help="time dense/sparse/sketch scores and lazy greedy for N in 10..1000 instead (writes --scaling-plot)")
    p.add_argument("--scaling-sizes", default="10,30,100,300,1000", metavar="N,N,...", help="team sizes of --scaling")
    p.add_argument("--scaling-plot", default="netfeat-scaling.png", metavar="FILE", help="figure of --scaling")


def _run(a: argparse.Namespace) -> int:
    from .errors import InputError

    only = None
    if a.only:
        only = {x.strip() for x in a.only.split(",") if x.strip()}
        bad = only - set(SECTIONS)
        if bad:
            raise InputError(f"Unknown section(s) {', '.join(sorted(bad))} for --only; choose from: {', '.join(SECTIONS)}.")
    if a.large_greedy_budget < 1:
        raise InputError(f"--large-greedy-budget must be at least 1; got {a.large_greedy_budget}.")
    if getattr(a, "scaling", False):
        return _run_scaling(a)
    return run_benchmark(quick=a.quick, seed=a.seed, json_path=a.json, plot_path=a.plot,
                         large=False if a.no_large else None, large_greedy_budget=a.large_greedy_budget, only=only)


def _run_scaling(a: argparse.Namespace) -> int:
    """``netfeat bench --scaling`` (issue 12): :func:`netfeat.scaling.run_scaling` and its figure."""
    from .errors import InputError
    from .plotting.scaling import save_scaling_figure
    from .scaling import format_slopes, run_scaling

    try:
        sizes = [int(x) for x in a.scaling_sizes.split(",") if x.strip()]
    except ValueError:
        raise InputError(f"--scaling-sizes must be comma-separated integers; got {a.scaling_sizes!r}.") from None
    if not sizes or min(sizes) < 2:
        raise InputError(f"--scaling-sizes needs team sizes of at least 2; got {a.scaling_sizes!r}.")
    _say(f"netfeat bench --scaling, seed {a.seed}: N in {sizes}, M = 10, 10 landmarks per robot; each measurement in a "
         "fresh process (time.perf_counter, peak RSS from getrusage)")
    res = run_scaling(sizes, seed=a.seed, progress=_say)
    _say("fitted log-log slopes against N:")
    for line in format_slopes(res):
        _say(line)
    path = save_scaling_figure(res, a.scaling_plot)
    _say(f"wrote {path}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(_jsonable(res.to_dict()), fh, indent=1, allow_nan=True)
        _say(f"wrote {a.json}")
    return 0


register_command("bench", "time the kernels against issue 6's targets and a naive dense reference", add_arguments, _run)


def main(argv: list[str] | None = None) -> int:
    """``python -m netfeat.bench [--quick] [--json FILE]``."""
    p = argparse.ArgumentParser(prog="python -m netfeat.bench", description="netfeat benchmark (issue 6)")
    add_arguments(p)
    return _run(p.parse_args(argv))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

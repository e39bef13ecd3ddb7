"""The benchmark's measuring: timing, peak memory, rows, and the sections it runs (nothing printed here:
:mod:`netfeat.bench.text` makes the text of what these return).

Times are medians of several repeats (``time.perf_counter``).  Peak memory is the
``tracemalloc`` peak of the allocations made during one extra, untimed call (numpy reports its
buffers to tracemalloc; BLAS workspaces are not counted).
"""

from __future__ import annotations

import time
import tracemalloc
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from .naive import CHECK_RTOL, naive_feature_information, naive_greedy, naive_leverage_scores
from .result import NaiveSection, Row, SizePoint, SizeScans, StepTimes
from .scenes import bench_scene

__all__ = ["Rows", "Plan", "timed", "peak_bytes", "rel", "problem_of", "ops_on", "naive_section", "casestudy_section",
           "size_scans"]


def timed(fn: Callable[[], Any], repeats: int) -> tuple[list[float], Any]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return times, out


def peak_bytes(fn: Callable[[], Any]) -> int:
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


class Rows:
    """Collects the measurement rows (:class:`~netfeat.bench.result.Row`) in the order measured."""

    def __init__(self) -> None:
        self.rows: list[Row] = []

    def measure(self, op: str, size: str, fn: Callable[[], Any], repeats: int, k: int | None = None,
                memory: bool = True, note: str = "") -> tuple[Row, Any]:
        """Time ``fn`` ``repeats`` times (and its peak memory once more); returns its row and its last output."""
        times, out = timed(fn, repeats)
        row = Row(op=op, size=size, k=k, median_s=float(np.median(times)), min_s=float(min(times)), repeats=repeats,
                  peak_bytes=peak_bytes(fn) if memory else None, note=note)
        self.rows.append(row)
        return row, out

    def find(self, op: str, size: str, k: int | None = None) -> Row | None:
        """The first row of ``op`` on ``size`` with budget ``k`` (None: not measured)."""
        return next((r for r in self.rows if r.op == op and r.size == size and r.k == k), None)


def rel(a: np.ndarray, b: np.ndarray) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(float(np.max(np.abs(b))), np.finfo(float).tiny)) if b.size else 0.0


def problem_of(scene):
    """The scene's problem, unvalidated (the benchmark's scenes are valid by construction)."""
    return scene.build_problem(validate=False)


@dataclass(frozen=True)
class Plan:
    """What :func:`ops_on` times on one scene: repeats of each operation and the budgets of (c)-(f).

    ``build_repeats`` (of (a)) and ``lazy_repeats`` default to ``repeats``; ``greedy_memory``: measure the
    peak memory of (d)-(f) too (one more call each).
    """

    repeats: int
    leverage_k: tuple[int, ...] = ()
    greedy_k: tuple[int, ...] = ()
    lazy_k: tuple[int, ...] = ()
    trace_k: tuple[int, ...] = ()
    greedy_repeats: int = 1
    lazy_repeats: int | None = None
    build_repeats: int | None = None
    greedy_memory: bool = True


def ops_on(rows: Rows, size: str, scene, problem, plan: Plan, seed: int) -> bool:
    """Time (a)-(f) on one scene as ``plan`` says; True when lazy greedy's picks differ from greedy's."""
    from ..models.vision import TRIANGULATION_RTOL, feature_information
    from ..scores import leverage_scores
    from ..selection import get_selector

    args = (scene.positions, scene.camera_rotation, scene.camera_offset, scene.landmarks, scene.visible,
            scene.sigma_vision, TRIANGULATION_RTOL)
    greedy: dict[int, Any] = {}
    failed = False
    R = plan.repeats
    rows.measure("a", size, lambda: feature_information(*args), plan.build_repeats or R)
    rows.measure("b", size, lambda: leverage_scores(problem), R)
    for k in plan.leverage_k:
        rows.measure("c", size, lambda: get_selector("leverage").select(problem, k, seed), R, k=k)
    for k in plan.greedy_k:
        _, greedy[k] = rows.measure("d", size, lambda: get_selector("greedy", measure="logdet").select(problem, k, seed),
                                    plan.greedy_repeats, k=k, memory=plan.greedy_memory)
    for k in plan.lazy_k:
        row, lazy = rows.measure("e", size, lambda: get_selector("lazy-greedy", measure="logdet").select(problem, k, seed),
                                 plan.lazy_repeats or R, k=k, memory=plan.greedy_memory)
        if k in greedy:
            row.same_picks_as_greedy = bool(np.array_equal(greedy[k].selected, lazy.selected))
            failed |= not row.same_picks_as_greedy
    for k in plan.trace_k:
        rows.measure("f", size, lambda: get_selector("greedy", measure="trace").select(problem, k, seed),
                     plan.greedy_repeats, k=k, memory=plan.greedy_memory)
    return failed


@dataclass
class _NaiveReference:
    """The naive dense paths' seconds by operation (``t``), and what the fast paths must match."""

    t: dict[str, float]
    dense: Any  # every H^f, dense (n, n)
    r_small: np.ndarray
    r_big: np.ndarray
    picks_c: np.ndarray
    picks_d: np.ndarray
    gains_d: np.ndarray
    picks_f: np.ndarray
    gains_f: np.ndarray
    picks_D: np.ndarray | None = None
    gains_D: np.ndarray | None = None


def naive_section(rows: Rows, small: tuple, paper: tuple, k_logdet: int, k_trace: int, seed: int,
                   repeats: int, k_big: int = 0) -> NaiveSection:
    """Naive dense reference against the fast paths; checks first, then speed-ups.

    ``small`` = (scene, problem) with few candidates (the case study's 62): every naive path
    runs on it, from the stacked-model ``H^f`` on.  ``paper`` = the 2,500-candidate problem:
    naive leverage scores (c, b) run on it too, with dense ``H^f`` made from the stored blocks
    one at a time (8 GB would not fit at once), and so does naive greedy log det with budget
    ``k_big`` when it is positive (each step is 2,500 dense Cholesky factorisations).  Both
    paths run BLAS on one thread, as the fast path does at n < THREADED_MIN_N.
    """
    scene, problem = small
    big = paper[1]
    checks: dict[str, float | bool] = {}
    naive = _naive_reference(scene, problem, big, k_logdet, k_trace, k_big, seed)
    t_fast = _fast_against_naive(rows, checks, small, big, naive, k_logdet, k_trace, k_big, seed, repeats)
    ok = all((v <= CHECK_RTOL) if isinstance(v, float) else v for v in checks.values())
    # (e) is compared with naive greedy (same picks, same k); (c) is naive scores + the same draws.
    ref = {"a": "a", "b": "b", "c": "c", "d": "d", "D": "D", "e": "d", "f": "f"}
    ops = ["a", "b", "c", "d"] + (["D"] if k_big else []) + ["e", "f"]
    speedup = {op: naive.t[ref[op]] / t_fast[op] for op in ops} if ok else {}
    return NaiveSection(n=problem.n, m=problem.m, m_scores=big.m, k_logdet=k_logdet, k_trace=k_trace, k_big=k_big,
                        checks=checks, ok=ok, naive_s=naive.t, fast_s=t_fast, speedup=speedup)


def _naive_reference(scene: Any, problem: Any, big: Any, k_logdet: int, k_trace: int, k_big: int,
                     seed: int) -> _NaiveReference:
    """Every naive path, timed, with the scores, picks and gains the fast paths must match."""
    from .._linalg import blas_threads
    from ..selection import draw_distinct
    from ..validation import check_random_state

    t: dict[str, float] = {}
    with blas_threads(1):
        t0 = time.perf_counter()
        dense = naive_feature_information(scene)
        t["a"] = time.perf_counter() - t0
        r_small = naive_leverage_scores(problem.prior, dense)
        t0 = time.perf_counter()
        r_big = naive_leverage_scores(big.prior, big.features.dense, big.m)
        picks_c = draw_distinct(np.maximum(r_big, 0.0), check_random_state(seed), k_logdet, None)[0]
        t["c"] = time.perf_counter() - t0
        t["b"] = t["c"]  # the draws take microseconds
        t0 = time.perf_counter()
        picks_d, gains_d = naive_greedy(problem.prior, dense, k_logdet, "logdet")
        t["d"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        picks_f, gains_f = naive_greedy(problem.prior, dense, k_trace, "trace")
        t["f"] = time.perf_counter() - t0
        picks_D = gains_D = None
        if k_big:
            t0 = time.perf_counter()
            picks_D, gains_D = naive_greedy(big.prior, big.features.dense, k_big, "logdet", big.m)
            t["D"] = time.perf_counter() - t0
    return _NaiveReference(t, dense, r_small, r_big, picks_c, picks_d, gains_d, picks_f, gains_f, picks_D, gains_D)


def _fast_against_naive(rows: Rows, checks: dict[str, Any], small: tuple, big: Any, naive: _NaiveReference,
                        k_logdet: int, k_trace: int, k_big: int, seed: int, repeats: int) -> dict[str, float]:
    """Time the fast paths and fill ``checks`` with their agreement with ``naive``; returns the fast times."""
    from ..models.vision import TRIANGULATION_RTOL, feature_information
    from ..scores import leverage_scores
    from ..selection import LeverageSampler, get_selector

    scene, problem = small
    size = f"naive/m{problem.m}"
    args = (scene.positions, scene.camera_rotation, scene.camera_offset, scene.landmarks, scene.visible,
            scene.sigma_vision, TRIANGULATION_RTOL)
    fs = problem.features
    checks["H^f"] = max(rel(fs.dense(f), naive.dense[f]) for f in range(problem.m))
    checks["scores"] = rel(leverage_scores(problem).r, naive.r_small)
    t_fast: dict[str, float] = {}
    row, _ = rows.measure("a", size, lambda: feature_information(*args), repeats)
    t_fast["a"] = row.median_s
    row, lev = rows.measure("b", f"naive/m{big.m}", lambda: leverage_scores(big), 2 * repeats + 1)
    t_fast["b"] = row.median_s
    checks[f"scores m={big.m}"] = rel(lev.r, naive.r_big)
    row, sel_c = rows.measure("c", f"naive/m{big.m}", lambda: LeverageSampler().select(big, k_logdet, seed), repeats, k=k_logdet)
    t_fast["c"] = row.median_s
    checks["picks c"] = bool(np.array_equal(sel_c.selected, naive.picks_c))
    row, sel_d = rows.measure("d", size, lambda: get_selector("greedy", measure="logdet").select(problem, k_logdet, seed),
                              repeats, k=k_logdet)
    t_fast["d"] = row.median_s
    row, sel_e = rows.measure("e", size, lambda: get_selector("lazy-greedy", measure="logdet").select(problem, k_logdet, seed),
                              repeats, k=k_logdet)
    t_fast["e"] = row.median_s
    row, sel_f = rows.measure("f", size, lambda: get_selector("greedy", measure="trace").select(problem, k_trace, seed),
                              repeats, k=k_trace)
    t_fast["f"] = row.median_s
    if k_big:
        assert naive.picks_D is not None and naive.gains_D is not None  # the naive run had k_big too
        row, sel_D = rows.measure("d", f"naive/m{big.m}", lambda: get_selector("greedy", measure="logdet").select(big, k_big, seed),
                                  repeats, k=k_big)
        t_fast["D"] = row.median_s
        checks[f"picks d m={big.m}"] = bool(np.array_equal(sel_D.selected, naive.picks_D))
        checks[f"gains d m={big.m}"] = rel(sel_D.gains, naive.gains_D)
    checks["picks d"] = bool(np.array_equal(sel_d.selected, naive.picks_d))
    checks["gains d"] = rel(sel_d.gains, naive.gains_d)
    checks["picks e"] = bool(np.array_equal(sel_e.selected, naive.picks_d))
    checks["picks f"] = bool(np.array_equal(sel_f.selected, naive.picks_f))
    checks["gains f"] = rel(sel_f.gains, naive.gains_f)
    return t_fast


def casestudy_section(rows: Rows, quick: bool, seed: int, scenario: dict[str, Any] | None = None,
                      warm_steps: int = 20) -> dict[str, StepTimes]:
    """One whole case-study step with each selection method (a row ``g`` each); the step's parts by method.

    ``scenario``: :class:`~netfeat.scenarios.paper.PaperScenario` overrides (none: the paper's); ``warm_steps``: loop
    steps before the timed ones (the quick run: at most 5).
    """
    from ..simulation.timing import time_one_step

    out: dict[str, StepTimes] = {}
    for method in ("leverage", "uniform", "greedy"):
        kw: dict[str, Any] = {"repeats": 3, "warm_steps": min(5, warm_steps)} if quick else {"warm_steps": warm_steps}
        t0 = time.perf_counter()
        parts = time_one_step(method, seed, **kw, **(scenario or {}))
        step = StepTimes(build=parts["build"], select=parts["select"], filter=parts["filter"], total=parts["total"])
        note = f"build {step.build * 1e3:.1f} ms, select {step.select * 1e3:.1f} ms, filter {step.filter * 1e3:.1f} ms"
        rows.rows.append(Row(op="g", size=f"case-study/{method}", k=None, median_s=float(step.total), min_s=None,
                             repeats=kw.get("repeats", 5), peak_bytes=None, note=note))
        step.wall_s = time.perf_counter() - t0
        out[method] = step
    _planner_rows(rows, quick, seed)
    return out


def _planner_rows(rows: Rows, quick: bool, seed: int) -> None:
    """The planner's cost per step (building the step's problem) in the nonlinear world with each model:
    rows ``p`` ``planner/paper`` and ``planner/camera``; the camera's note gives its ratio to the paper's."""
    from ..simulation.timing import time_one_step

    kw = {"repeats": 3, "warm_steps": 5} if quick else {}
    build = {}
    for planner in ("paper", "camera"):
        parts = time_one_step("leverage", seed, world="nonlinear", planner=planner, **kw)
        build[planner] = parts["build"]
        note = "" if planner == "paper" else f"{build['camera'] / build['paper']:.2f}x the paper model's"
        rows.rows.append(Row(op="p", size=f"planner/{planner}", k=None, median_s=float(parts["build"]), min_s=None,
                             repeats=kw.get("repeats", 5), peak_bytes=None, note=note))


def size_scans(seed: int, built: dict[tuple[int, int], tuple], robots: int = 10,
               ms: tuple[int, ...] = (62, 250, 1000, 2500, 5000), Ns: tuple[int, ...] = (2, 5, 10, 20, 50, 100),
               k: int = 20, per_robot: int = 250) -> SizeScans:
    """Size scans: times of (a), (b), (d) and (e) (budget ``k``) against m (``ms``) at N = ``robots`` and against
    N (``Ns``) at m = ``per_robot`` N.

    ``built`` maps (N, m) to scenes and problems already made (they are reused).
    """
    from ..models.vision import TRIANGULATION_RTOL, feature_information
    from ..scores import leverage_scores
    from ..selection import get_selector

    def point(N: int, m: int, reps: int) -> SizePoint:
        if (N, m) not in built:
            sc = bench_scene(N, m, seed)
            built[(N, m)] = (sc, problem_of(sc))
        scene, problem = built[(N, m)]
        args = (scene.positions, scene.camera_rotation, scene.camera_offset, scene.landmarks, scene.visible,
                scene.sigma_vision, TRIANGULATION_RTOL)
        kk = min(k, problem.m)
        return SizePoint(N=N, m=m, n=problem.n,
                         a=float(np.median(timed(lambda: feature_information(*args), reps)[0])),
                         b=float(np.median(timed(lambda: leverage_scores(problem), reps)[0])),
                         d=float(np.median(timed(lambda: get_selector("greedy").select(problem, kk, seed), 1)[0])),
                         e=float(np.median(timed(lambda: get_selector("lazy-greedy").select(problem, kk, seed), reps)[0])))

    return SizeScans(k=k, vs_m=[point(robots, m, 3) for m in ms],
                     vs_N=[point(N, per_robot * N, 1 if N >= 50 else 3) for N in Ns])

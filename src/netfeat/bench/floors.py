"""The paper size against its floor: one single-thread 630 x 630 Cholesky inverse.

The floor is what any exact method must pay at least once at the paper's size (N = 10,
M = 20, n = 630): ``dpotrf`` + ``dpotri`` of an SPD ``n x n`` matrix on one BLAS thread.
:func:`floor_ratios` times it and, in the same run and process, on each kernel backend
(:mod:`netfeat.kernels`: the compiled kernels and the numpy path, alternated),

* all leverage scores of the 2,500-candidate paper-size problem (target: 1.5 floors),
* one whole case-study step with leverage (build, select, filter; target: 2.0 floors),
* lazy greedy log det with k = 100 on the 2,500 candidates (target: 20 floors),
* one whole case-study step with (lazy) greedy log det, the step of the default ``netfeat run``
  (no target),

and returns each as a ratio to the floor, with its target.  Medians of several repeats;
every timed call runs BLAS on one thread, like the floor.  The kernels' first call (compile, or
load from numba's cache) is timed apart, before any of this.
"""

from __future__ import annotations

import time
from typing import Any, Callable

import numpy as np
from scipy.linalg import lapack

from .result import FloorRow, FloorsSection, KernelsWarmUp
from .text import floors_body_lines

__all__ = ["FLOOR_TARGETS", "floor_seconds", "floor_ratios"]

#: Targets in floors (None: reported without a target): issue 30's (2.0 / 2.5 / 30 before 2026-12-22).
FLOOR_TARGETS: dict[str, float | None] = {"leverage_scores_2500": 1.5, "casestudy_step_leverage": 2.0,
                                          "lazy_greedy_k100": 20.0, "casestudy_step_greedy": None}


def _median_time(fn: Callable[[], Any], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def floor_seconds(n: int = 630, repeats: int = 21, seed: int = 0) -> float:
    """Median seconds of one single-thread ``dpotrf`` + ``dpotri`` of an SPD ``n x n`` matrix (with its copy)."""
    from .._linalg import blas_threads

    g = np.random.default_rng(seed)
    X = g.standard_normal((n, n))
    H = np.asfortranarray(X @ X.T / n + np.eye(n))

    def once():
        c, info = lapack.dpotrf(H, lower=False, clean=False, overwrite_a=False)
        lapack.dpotri(c, lower=False, overwrite_c=True)

    with blas_threads(1):
        once()
        return _median_time(once, repeats)


def _timed(backends, repeats: int, jobs: dict[str, Callable[[], Any]]) -> dict[tuple[str, str], list[float]]:
    """Seconds of each job on each backend, alternated: round by round, backend by backend."""
    from .. import kernels

    out: dict[tuple[str, str], list[float]] = {}
    for _ in range(repeats):
        for b in backends:
            with kernels.using(b):
                for name, fn in jobs.items():
                    t0 = time.perf_counter()
                    fn()
                    out.setdefault((name, b), []).append(time.perf_counter() - t0)
    return out


def floor_ratios(seed: int = 0, repeats: int = 7, say: Callable[[str], None] | None = None,
                 warm_steps: int = 20, backends: tuple[str, ...] = ("numba", "numpy"),
                 sizes: Any = None) -> FloorsSection:
    """Time the paper-size operations and the floor in one run, on each backend; ratios beside targets.

    ``warm_steps``: loop steps run before the case-study steps are timed (fewer for a quick run);
    ``say``, when given, receives the lines of :func:`~netfeat.bench.text.floors_body_lines` at the end;
    ``sizes`` (a :class:`~netfeat.bench.scenes.BenchSizes`, the paper's by default): the scene, the budget
    (its large one) and the scenario of the steps.

    Returns a :class:`~netfeat.bench.result.FloorsSection`; its ``kernels`` is the first call of the
    compiled kernels (compile or cache load), timed apart.
    """
    from .. import kernels
    from .._linalg import blas_threads
    from ..scores import leverage_scores
    from ..selection import get_selector
    from ..simulation.timing import time_one_step
    from .scenes import PAPER_SIZES, bench_scene

    sizes = PAPER_SIZES if sizes is None else sizes
    k = sizes.budgets[1]
    first = kernels.warm_up()
    problem = bench_scene(sizes.robots, sizes.paper_m, seed).build_problem(validate=False)
    floors = [floor_seconds(problem.n, repeats=3 * repeats, seed=seed)]
    with blas_threads(1):
        leverage_scores(problem)
        lazy = lambda: get_selector("lazy-greedy", measure="logdet").select(problem, k, seed)  # noqa: E731
        times = _timed(backends, repeats, {"leverage_scores_2500": lambda: leverage_scores(problem)})
        times.update(_timed(backends, max(1, repeats // 2), {"lazy_greedy_k100": lazy}))
    floors.append(floor_seconds(problem.n, repeats=3 * repeats, seed=seed))
    for half in range(2):  # the steps: each backend twice, alternated (the machine's load drifts)
        for b in backends:
            with kernels.using(b):
                for method in ("leverage", "greedy"):
                    t = time_one_step(method, seed=seed, repeats=max(1, repeats // 2), warm_steps=warm_steps,
                                      **sizes.scenario_kw)["total"]
                    times.setdefault((f"casestudy_step_{method}", b), []).append(t)
    floors.append(floor_seconds(problem.n, repeats=3 * repeats, seed=seed))
    floor = min(floors)
    rows = []
    for name, target in FLOOR_TARGETS.items():
        for b in backends:
            t = float(np.median(times[(name, b)]))
            ratio = t / floor
            status = "-" if target is None else "PASS" if ratio <= target else f"MISS ({ratio / target:.2f}x the target)"
            rows.append(FloorRow(name=name, backend=b, seconds=t, floors=ratio, target_floors=target, status=status))
    section = FloorsSection(floor_s=floor, n=problem.n, m=problem.m, rows=rows,
                            kernels=KernelsWarmUp(backend=str(first["backend"]), seconds=float(first["seconds"]),
                                                  cached=bool(first["cached"])))
    if say is not None:
        for line in floors_body_lines(section):
            say(line)
    return section

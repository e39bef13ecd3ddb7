"""The paper size against its floor: one single-thread 630 x 630 Cholesky inverse.

The floor is what any exact method must pay at least once at the paper's size (N = 10,
M = 20, n = 630): ``dpotrf`` + ``dpotri`` of an SPD ``n x n`` matrix on one BLAS thread.
:func:`floor_ratios` times it and, in the same run and process,

* all leverage scores of the 2,500-candidate paper-size problem (target: 1.5 floors),
* one whole case-study step with leverage (build, select, filter; target: 2 floors),
* lazy greedy log det with k = 100 on the 2,500 candidates (target: 30 floors),

and returns each as a ratio to the floor, with its target.  Medians of several repeats;
every timed call runs BLAS on one thread, like the floor.
"""

from __future__ import annotations

import time
from typing import Any, Callable

import numpy as np
from scipy.linalg import lapack

__all__ = ["FLOOR_TARGETS", "floor_seconds", "floor_ratios"]

#: The targets, in floors.
FLOOR_TARGETS = {"leverage_scores_2500": 1.5, "casestudy_step_leverage": 2.0, "lazy_greedy_k100": 30.0}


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


def floor_ratios(seed: int = 0, repeats: int = 7, say: Callable[[str], None] | None = None,
                 warm_steps: int = 20) -> dict[str, Any]:
    """Time the three paper-size operations and the floor in one run; ratios beside targets.

    ``warm_steps``: loop steps run before the case-study step is timed (fewer for a quick run).

    Returns ``{"floor_s": ..., "rows": [{"name", "seconds", "floors", "target_floors", "status"}]}``.
    """
    from .._linalg import blas_threads
    from .scenes import bench_scene
    from ..experiments.casestudy import time_one_step
    from ..scores import leverage_scores
    from ..selection import get_selector

    say = say or (lambda line: None)
    problem = bench_scene(10, 2500, seed).build_problem(validate=False)
    floor = floor_seconds(problem.n, repeats=3 * repeats, seed=seed)
    with blas_threads(1):
        leverage_scores(problem)
        t_scores = _median_time(lambda: leverage_scores(problem), repeats)
        t_lazy = _median_time(lambda: get_selector("lazy-greedy", measure="logdet").select(problem, 100, seed), max(1, repeats // 2))
    t_step = time_one_step("leverage", seed=seed, repeats=repeats, warm_steps=warm_steps)["total"]
    floor2 = floor_seconds(problem.n, repeats=3 * repeats, seed=seed)  # again: the machine's load drifts
    floor = min(floor, floor2)
    rows = []
    for name, t in (("leverage_scores_2500", t_scores), ("casestudy_step_leverage", t_step), ("lazy_greedy_k100", t_lazy)):
        ratio = t / floor
        target = FLOOR_TARGETS[name]
        status = "PASS" if ratio <= target else f"MISS ({ratio / target:.2f}x the target)"
        rows.append({"name": name, "seconds": t, "floors": ratio, "target_floors": target, "status": status})
        say(f"  {name:<26} {t * 1e3:9.2f} ms = {ratio:6.2f} floors   target <= {target:g}   {status}")
    return {"floor_s": floor, "n": problem.n, "m": problem.m, "rows": rows}

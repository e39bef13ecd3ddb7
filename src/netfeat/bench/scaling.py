"""Scaling benchmark: time and peak memory of the score solvers and lazy greedy against N.

:func:`run_scaling` builds, for each team size N, the random problem of the command line
(``random_scene(N, horizon, landmarks_per_robot=...)``: a formation of fixed spacing, so the
density, the neighbours per robot and the support sizes stay constant) and times

* ``dense``, ``sparse``, ``sketch``: :func:`~netfeat.scores.leverage_scores` with that solver;
* ``lazy-greedy``: lazy greedy log det with budget ``greedy_budget``;

each in a fresh process (``multiprocessing`` spawn; it inherits ``NETFEAT_KERNELS``, and
``settings["kernels"]`` records the backend: :mod:`netfeat.kernels`) that loads the problem file and reports
its wall time and its peak resident memory (``resource.getrusage``; it includes the
interpreter and the problem, about 100 MB plus the problem's size).  A method is not run at a
size where it is predicted to pass ``time_limit_s`` (its previous time scaled by its expected
exponent in n: 3 for dense, 1 for sparse and sketch, 2 for lazy greedy's dense downdates) or
``memory_limit_bytes`` (dense: ``3 x 8 n^2`` bytes; greedy: refused above
:data:`~netfeat.measures.GREEDY_MAX_N`); that size is recorded as where it stops, with the
reason.  Slopes are least-squares fits of ``log time`` and ``log memory`` on ``log N`` over
the sizes a method ran at.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import tempfile
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

__all__ = ["ScalingResult", "run_scaling", "SCALING_METHODS", "DEFAULT_SIZES"]

#: Methods :func:`run_scaling` knows.
SCALING_METHODS = ("dense", "sparse", "sketch", "lazy-greedy")
#: Team sizes of ``netfeat bench --scaling``.
DEFAULT_SIZES = (10, 30, 100, 300, 1000)
#: Expected growth of each method's time with n (for the prediction that skips a size).
_EXPONENT = {"dense": 3.0, "sparse": 1.0, "sketch": 1.0, "lazy-greedy": 2.0}


@dataclass
class ScalingResult:
    """What :func:`run_scaling` measured.

    Attributes
    ----------
    rows : list of dict
        One per (method, N): ``method``, ``N``, ``n``, ``m``, ``seconds`` (None when not
        run), ``peak_rss_bytes``, ``status`` ("ok", or why it did not run), and for a run
        ``kernels_first_call_s`` (compile or cache load of the kernels, before ``seconds``).
    problems : list of dict
        One per N: ``N``, ``n``, ``m``, ``build_seconds``, ``build_peak_rss_bytes``.
    slopes : dict
        ``method -> {"time": slope, "memory": slope}`` on log-log axes against N (None with
        fewer than two sizes).
    stops : dict
        ``method -> {"N": first size not run, "reason": ...}`` for methods that stopped.
    """

    rows: list[dict[str, Any]] = field(default_factory=list)
    problems: list[dict[str, Any]] = field(default_factory=list)
    slopes: dict[str, dict[str, float | None]] = field(default_factory=dict)
    stops: dict[str, dict[str, Any]] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)

    def ran(self, method: str) -> list[dict[str, Any]]:
        """Rows of ``method`` that ran, by N."""
        return [r for r in self.rows if r["method"] == method and r["seconds"] is not None]

    def to_dict(self) -> dict[str, Any]:
        return {"rows": self.rows, "problems": self.problems, "slopes": self.slopes, "stops": self.stops,
                "settings": self.settings}


def _rss_bytes() -> int:
    import resource

    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) * 1024  # KiB on Linux


def _child_build(path: str, N: int, horizon: int, lpr: float, seed: int, out) -> None:
    from ..io import save_problem
    from ..scenarios import random_scene

    t0 = time.perf_counter()
    p = random_scene(N, horizon, rng=seed, landmarks_per_robot=lpr).build_problem()
    seconds = time.perf_counter() - t0
    save_problem(path, p)
    out.put({"n": p.n, "m": p.m, "seconds": seconds, "peak_rss_bytes": _rss_bytes()})


def _child_method(path: str, method: str, seed: int, budget: int, sketch_size: int | None, out) -> None:
    from ..io import load_problem
    from ..kernels import warm_up
    from ..scores import leverage_scores
    from ..selection import get_selector

    p = load_problem(path, validate=False)
    first = warm_up()["seconds"]  # the kernels' compile or cache load: reported apart, not timed below
    t0 = time.perf_counter()
    try:
        if method == "lazy-greedy":
            get_selector("lazy-greedy", measure="logdet").select(p, min(budget, p.m), rng=seed)
        else:
            leverage_scores(p, solver=method, sketch_size=sketch_size if method == "sketch" else None, rng=seed)
    except Exception as exc:  # reported as the row's status, not raised: the harness goes on
        out.put({"error": f"{type(exc).__name__}: {exc}"})
        return
    out.put({"seconds": time.perf_counter() - t0, "peak_rss_bytes": _rss_bytes(), "kernels_first_call_s": first})


def _in_child(target: Callable, args: tuple, timeout: float) -> dict[str, Any]:
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    proc = ctx.Process(target=target, args=(*args, q))
    proc.start()
    try:
        res = q.get(timeout=timeout)
    except Exception:
        res = {"error": f"no result within {timeout:.0f} s (stopped)"}
    proc.join(timeout=10)
    if proc.is_alive():  # pragma: no cover - only when a child hangs
        proc.kill()
        proc.join()
    if proc.exitcode not in (0, None) and "error" not in res and "seconds" not in res:  # pragma: no cover
        res = {"error": f"worker exited with status {proc.exitcode}"}
    return res


def _fit(xs: list[float], ys: list[float]) -> float | None:
    if len(xs) < 2:
        return None
    return float(np.polyfit(np.log(xs), np.log(ys), 1)[0])


def _skip_reason(method: str, n: int, stops: dict, last: dict[str, tuple[int, float]],
                 time_limit_s: float, memory_limit_bytes: int) -> str | None:
    """Why ``method`` is not run at ``n`` states (None: run it): a stop, memory, or a predicted time."""
    from ..measures import GREEDY_MAX_N

    if method in stops:
        return "stopped at a smaller N"
    if method == "dense" and 3 * 8 * n * n > memory_limit_bytes:
        return f"memory: 3 x 8 n^2 = {3 * 8 * n * n / 2**30:.1f} GiB > {memory_limit_bytes / 2**30:.0f} GiB"
    if method == "lazy-greedy" and n > GREEDY_MAX_N:
        return f"refused: n = {n} > GREEDY_MAX_N = {GREEDY_MAX_N} (dense {n} x {n} covariance)"
    if method in last:
        n0, t0 = last[method]
        pred = t0 * (n / n0) ** _EXPONENT[method]
        if pred > time_limit_s:
            return f"time: predicted {pred:.0f} s > {time_limit_s:.0f} s"
    return None


def _measure(method: str, path: str, N: int, n: int, m: int, stops: dict[str, dict[str, Any]],
             last: dict[str, tuple[int, float]], seed: int, greedy_budget: int, sketch_size: int | None,
             time_limit_s: float, memory_limit_bytes: int) -> dict[str, Any]:
    """One method at one size in a fresh process (or why not): its row; updates ``stops`` and ``last``."""
    row: dict[str, Any] = {"method": method, "N": N, "n": n, "m": m, "seconds": None, "peak_rss_bytes": None}
    reason = _skip_reason(method, n, stops, last, time_limit_s, memory_limit_bytes)
    if reason is None:
        out = _in_child(_child_method, (path, method, seed, greedy_budget, sketch_size), timeout=2 * time_limit_s + 60)
        if "error" in out:
            reason = out["error"]
        else:
            row["seconds"], row["peak_rss_bytes"] = out["seconds"], out["peak_rss_bytes"]
            row["kernels_first_call_s"] = out["kernels_first_call_s"]
            last[method] = (n, out["seconds"])
            if out["peak_rss_bytes"] > memory_limit_bytes or out["seconds"] > time_limit_s:
                stops[method] = {"N": N, "reason": "measured past the limits"}
    if reason is not None:
        row["status"] = reason
        if method not in stops:
            stops[method] = {"N": N, "reason": reason}
    else:
        row["status"] = "ok"
    return row


def run_scaling(
    sizes=DEFAULT_SIZES,
    methods=SCALING_METHODS,
    horizon: int = 10,
    landmarks_per_robot: float = 10.0,
    seed: int = 0,
    greedy_budget: int = 50,
    sketch_size: int | None = None,
    time_limit_s: float = 180.0,
    memory_limit_bytes: int = 8 << 30,
    progress: Callable[[str], None] | None = None,
) -> ScalingResult:
    """Time and peak memory of each method against N; see the module docstring.

    Parameters
    ----------
    sizes : sequence of int
        Team sizes N.
    methods : sequence of str
        Some of :data:`SCALING_METHODS`.
    horizon, landmarks_per_robot, seed
        The random problem (``netfeat problem random --horizon M --landmarks-per-robot K``).
    greedy_budget : int
        k of lazy greedy.
    sketch_size : int, optional
        Probes of the sketch (default of :func:`~netfeat.scores.leverage_scores`).
    time_limit_s, memory_limit_bytes
        A method stops at the first size where it is predicted (or measured) to pass either.
    progress : callable, optional
        Called with one line per measurement.

    Returns
    -------
    ScalingResult
    """
    from ..errors import InputError
    from ..kernels import backend

    bad = [m for m in methods if m not in SCALING_METHODS]
    if bad:
        raise InputError(f"Unknown scaling method(s) {', '.join(bad)}; choose from {', '.join(SCALING_METHODS)}.")
    say = progress or (lambda line: None)
    res = ScalingResult(settings={"sizes": list(sizes), "methods": list(methods), "horizon": horizon,
                                  "landmarks_per_robot": landmarks_per_robot, "seed": seed,
                                  "greedy_budget": greedy_budget, "sketch_size": sketch_size,
                                  "time_limit_s": time_limit_s, "memory_limit_bytes": memory_limit_bytes,
                                  "kernels": backend()})
    last: dict[str, tuple[int, float]] = {}
    with tempfile.TemporaryDirectory(prefix="netfeat-scaling-") as tmp:
        for N in sorted(sizes):
            path = os.path.join(tmp, f"N{N}.npz")
            b = _in_child(_child_build, (path, N, horizon, landmarks_per_robot, seed),
                          timeout=max(600.0, 4 * time_limit_s))
            if "error" in b:
                say(f"N = {N}: building the problem failed: {b['error']}")
                res.problems.append({"N": N, "error": b["error"]})
                break
            n, m = b["n"], b["m"]
            res.problems.append({"N": N, "n": n, "m": m, "build_seconds": b["seconds"],
                                 "build_peak_rss_bytes": b["peak_rss_bytes"]})
            say(f"N = {N}: n = {n}, m = {m}, built in {b['seconds']:.2f} s (peak RSS {b['peak_rss_bytes'] / 2**20:.0f} MiB)")
            for method in methods:
                row = _measure(method, path, N, n, m, res.stops, last, seed, greedy_budget, sketch_size,
                               time_limit_s, memory_limit_bytes)
                res.rows.append(row)
                shown = "-" if row["seconds"] is None else f"{row['seconds']:.3f} s, peak RSS {row['peak_rss_bytes'] / 2**20:.0f} MiB"
                say(f"  {method:<12} {shown}" + ("" if row["status"] == "ok" else f"  ({row['status']})"))
    for method in methods:
        ran = res.ran(method)
        res.slopes[method] = {
            "time": _fit([r["N"] for r in ran], [r["seconds"] for r in ran]),
            "memory": _fit([r["N"] for r in ran], [r["peak_rss_bytes"] for r in ran]),
        }
    return res


def format_slopes(res: ScalingResult) -> list[str]:
    """One line per method: fitted slopes and where it stops."""
    out = []
    for method, sl in res.slopes.items():
        t = "-" if sl["time"] is None else f"{sl['time']:.2f}"
        mem = "-" if sl["memory"] is None else f"{sl['memory']:.2f}"
        stop = res.stops.get(method)
        out.append(f"  {method:<12} time ~ N^{t:<5} peak RSS ~ N^{mem:<5}"
                   + ("runs at every size" if stop is None else f"stops at N = {stop['N']}: {stop['reason']}"))
    return out

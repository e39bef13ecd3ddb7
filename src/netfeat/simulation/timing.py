"""Timing of the loop: one whole step (:func:`time_one_step`) and each estimator's share of a step
(:func:`time_estimators`), for the benchmarks."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..scenarios.paper import PaperScenario
from .loop import TrialLoop

__all__ = ["time_one_step", "time_estimators"]


def time_one_step(method: str = "leverage", seed: int = 0, repeats: int = 5, warm_steps: int = 20,
                  **scenario) -> dict[str, float]:
    """Median seconds of one whole loop step (build + select + filter) at the paper size.

    Runs ``warm_steps`` steps first so the filter tracks landmarks as in a real run.
    Returns ``{"build", "select", "filter", "total"}`` medians over ``repeats`` further steps.

    Parameters
    ----------
    method : str
        The selector.
    seed : int
        The scenario's seed.
    repeats : int
        Steps timed after the warm-up.
    warm_steps : int
        Steps run before timing.
    **scenario
        Fields of :class:`~netfeat.scenarios.paper.PaperScenario` to override.

    Returns
    -------
    dict of str to float
        ``{"build", "select", "filter", "total"}``, seconds.
    """
    from .._linalg import blas_threads

    sc = PaperScenario(method=method, seed=seed, **scenario)
    with blas_threads(1):
        return _time_steps(sc, repeats, warm_steps)


def _time_steps(sc: PaperScenario, repeats: int, warm_steps: int) -> dict[str, float]:
    loop = TrialLoop(sc)
    loop.run_to(warm_steps)
    rows = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        problem = loop.plan()
        t1 = time.perf_counter()
        _, ids = loop.select(problem)
        t2 = time.perf_counter()
        loop.advance(ids)
        loop.filter.estimate()
        t3 = time.perf_counter()
        rows.append((t1 - t0, t2 - t1, t3 - t2, t3 - t0))
    med = np.median(np.array(rows), axis=0)
    return {"build": float(med[0]), "select": float(med[1]), "filter": float(med[2]), "total": float(med[3])}


def time_estimators(steps: int | None = None, seed: int = 0, method: str = "leverage", world: str = "linear",
                    warm: int = 0, check_lm: bool = False, **scenario) -> dict[str, Any]:
    """Milliseconds per loop step of the filter and of iSAM2 in one trial each, same scenario.

    The estimator's share of a step is the bearing/relative fusion, the motion step and the
    team marginal (what ``TrialResult.filter_seconds`` counts).  Runs the whole trial (``steps``,
    the scenario's by default), because iSAM2's graph grows with time; the first ``warm`` steps
    are left out of the statistics (warm-up).  iSAM2 runs with the scenario's iteration settings
    (converged by default, see :class:`~netfeat.estimation.isam2.TeamISAM2`).

    Parameters
    ----------
    steps : int, optional
        Trial length (the scenario's by default).
    seed : int
        The scenario's seed.
    method : str
        The selector.
    world : str
        ``"linear"`` or ``"nonlinear"``.
    warm : int
        Steps left out of the statistics.
    check_lm : bool
        Also compare iSAM2's graph error with batch Levenberg-Marquardt's at the last step.
    **scenario
        Fields of :class:`~netfeat.scenarios.paper.PaperScenario` to override.

    Returns
    -------
    dict
        ``{"filter_ms", "isam2_ms"}`` (mean per step), ``"filter_ms_median"``,
        ``"isam2_ms_median"``, ``"*_ms_last_quarter"``, ``"ratio"`` (isam2 / filter, means),
        ``"step_ms"`` (the whole loop step of the filter run, for scale),
        ``"isam2_iterations_mean"`` (``ISAM2.update`` calls per step) and the scenario size;
        with ``check_lm``, ``"isam2_graph_error"`` and ``"lm_graph_error"`` at the last step
        (:meth:`~netfeat.estimation.isam2.TeamISAM2.graph_errors`, nonlinear world).
    """
    from .._linalg import blas_threads
    from ..estimation import TeamISAM2

    base = PaperScenario(method=method, seed=seed, world=world, **scenario)
    if steps is not None:
        base = base.replace(steps=steps)
    out: dict[str, Any] = {"robots": base.robots, "horizon": base.horizon, "steps": base.steps, "world": world}
    with blas_threads(1):
        for est in ("filter", "isam2"):
            loop = TrialLoop(base.replace(estimator=est))
            fused, whole = np.zeros(base.steps), np.zeros(base.steps)
            for t in range(base.steps):
                t0 = time.perf_counter()
                _, ids = loop.select(loop.plan())
                t1 = time.perf_counter()
                loop.advance(ids)
                loop.filter.estimate()
                t2 = time.perf_counter()
                fused[t], whole[t] = t2 - t1, t2 - t0
            ms = fused[warm:] * 1e3
            out[f"{est}_ms"] = float(ms.mean())
            out[f"{est}_ms_median"] = float(np.median(ms))
            out[f"{est}_ms_last_quarter"] = float(ms[3 * len(ms) // 4:].mean())
            if est == "filter":
                out["step_ms"] = float(whole[warm:].mean() * 1e3)
            else:
                isam = loop.filter
                assert isinstance(isam, TeamISAM2)  # estimator = "isam2" (its Pose3 form in the nonlinear world)
                out["isam2_iterations_mean"] = float(np.mean(isam.iterations[1 + warm:]))
                if check_lm and world == "nonlinear":
                    out["isam2_graph_error"], out["lm_graph_error"] = isam.graph_errors()
    out["ratio"] = out["isam2_ms"] / out["filter_ms"]
    return out

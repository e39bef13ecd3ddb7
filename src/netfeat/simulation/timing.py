"""Timing of the loop: one whole step (:func:`time_one_step`) and each estimator's share of a step
(:func:`time_estimators`), for the benchmarks."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..scenarios.paper import PaperScenario
from .loop import TrialLoop

__all__ = ["time_one_step", "time_estimators", "time_estimator_steps", "flat_estimator_timing"]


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


def time_estimator_steps(estimators=None, steps: int | None = None, seed: int = 0,
                         method: str = "leverage", world: str = "linear", warm: int = 0, check_lm: bool = False,
                         **scenario) -> dict[str, dict[str, Any]]:
    """Milliseconds per loop step of each estimator of ``estimators`` (names of the ``ESTIMATORS`` registry), one
    trial each, same scenario and seed, one after the other.

    The estimator's share of a step is the bearing/relative fusion, the motion step and the team marginal (what
    ``TrialResult.filter_seconds`` counts), timed over the whole trial (``steps``, the scenario's by default:
    iSAM2's graph grows with time); the first ``warm`` steps are left out (warm-up).

    Parameters
    ----------
    estimators : sequence of str, optional
        Estimator names, timed in this order (None: every name of the registry, ``ESTIMATORS``).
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
        ``{estimator: {"ms_mean", "ms_median", "ms_last_quarter", "step_ms"}}`` (``step_ms``: the whole loop
        step, for scale); the GTSAM back ends add ``"iterations_mean"`` (``ISAM2.update`` calls per step) and,
        with ``check_lm`` in the nonlinear world, ``"graph_error"`` and ``"lm_graph_error"`` at the last step
        (:meth:`~netfeat.estimation.isam2.TeamISAM2.graph_errors`; full-history iSAM2 only).
    """
    from .._linalg import blas_threads
    from ..estimation import TeamISAM2
    from ..estimation.registry import ESTIMATORS

    base = PaperScenario(method=method, seed=seed, world=world, **scenario)
    if steps is not None:
        base = base.replace(steps=steps)
    out: dict[str, dict[str, Any]] = {}
    estimators = tuple(ESTIMATORS) if estimators is None else estimators
    with blas_threads(1):
        for est in estimators:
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
            row: dict[str, Any] = {"ms_mean": float(ms.mean()), "ms_median": float(np.median(ms)),
                                   "ms_last_quarter": float(ms[3 * len(ms) // 4:].mean()),
                                   "step_ms": float(whole[warm:].mean() * 1e3)}
            if isinstance(loop.filter, TeamISAM2):  # isam2 and fixed-lag (their Pose3 forms in the nonlinear world)
                row["iterations_mean"] = float(np.mean(loop.filter.iterations[1 + warm:]))
                if check_lm and world == "nonlinear" and est == "isam2":
                    row["graph_error"], row["lm_graph_error"] = loop.filter.graph_errors()
            out[est] = row
    return out


def time_estimators(steps: int | None = None, seed: int = 0, method: str = "leverage", world: str = "linear",
                    warm: int = 0, check_lm: bool = False, **scenario) -> dict[str, Any]:
    """Milliseconds per loop step of the filter and of iSAM2 in one trial each, same scenario
    (:func:`time_estimator_steps` of both, in this flat form).

    Parameters
    ----------
    steps : int, optional
        Steps of each trial (None: the scenario's).
    seed : int
        The scenario's seed.
    method : str
        The selector of both trials.
    world : str
        ``"linear"`` or ``"nonlinear"``.
    warm : int
        First steps left out of the statistics (warm-up).
    check_lm : bool
        Also iSAM2's last graph error against batch Levenberg-Marquardt's (nonlinear world).
    **scenario
        Other :class:`~netfeat.scenarios.paper.PaperScenario` parameters.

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
    base = PaperScenario(method=method, seed=seed, world=world, **scenario)
    if steps is not None:
        base = base.replace(steps=steps)
    timed = time_estimator_steps(("filter", "isam2"), base.steps, seed, method, world, warm, check_lm, **scenario)
    return flat_estimator_timing(timed, base.robots, base.horizon, base.steps, world)


def flat_estimator_timing(timed: dict[str, dict[str, Any]], robots: int, horizon: int, steps: int,
                          world: str) -> dict[str, Any]:
    """:func:`time_estimator_steps`' filter and isam2 rows in :func:`time_estimators`' flat form."""
    f, i = timed["filter"], timed["isam2"]
    out: dict[str, Any] = {"robots": robots, "horizon": horizon, "steps": steps, "world": world,
                           "filter_ms": f["ms_mean"], "filter_ms_median": f["ms_median"],
                           "filter_ms_last_quarter": f["ms_last_quarter"], "step_ms": f["step_ms"],
                           "isam2_ms": i["ms_mean"], "isam2_ms_median": i["ms_median"],
                           "isam2_ms_last_quarter": i["ms_last_quarter"], "isam2_iterations_mean": i["iterations_mean"]}
    if "graph_error" in i:
        out["isam2_graph_error"], out["lm_graph_error"] = i["graph_error"], i["lm_graph_error"]
    out["ratio"] = out["isam2_ms"] / out["filter_ms"]
    return out

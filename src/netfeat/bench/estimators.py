"""The ``estimators`` section of ``netfeat bench``: each case-study estimator, ms per step at the paper's size.

:func:`estimators_section` runs :func:`netfeat.simulation.timing.time_estimator_steps` (one leverage trial per
estimator, same scenario and seed, N = 10, M = 20, the default 265 landmarks) for every estimator of the
registry :data:`netfeat.estimation.registry.ESTIMATORS` (:func:`estimator_names`: ``filter``, ``isam2``,
``fixed-lag``, and any added there, with no edit here) in the linear and the nonlinear world over the run's
steps (6 quick, 40 full), and, in the full run, in the nonlinear world over :data:`LONG_STEPS` steps (iSAM2's
graph grows with the history; fixed-lag's window does not).  It records ``{estimator: timing}`` per steps and
world (``by_steps``), each estimator's ratio to the filter beside the aim of :data:`ISAM2_AIM` (3x, the aim
of issue 30 for the GTSAM back ends), and keeps the older flat rows (``linear``, ``nonlinear``: ``filter_ms``,
``isam2_ms``, ``ratio``, ...), aliases of ``by_steps``' filter and isam2 over the run's steps.  iSAM2 runs converged (the scenario's iteration settings: relinearization fitted to the
noise, updates until no variable moves by more); in the nonlinear world the section also checks iSAM2's
last graph error against batch Levenberg-Marquardt on the same graph.  The first step is left out of the
means (warm-up: imports, GTSAM's first graph).
"""

from __future__ import annotations

import time
from typing import Any

from .result import EstimatorsSection, EstimatorTiming, EstimatorWorld

__all__ = ["estimators_section", "ISAM2_AIM", "ESTIMATOR_STEPS", "estimator_names", "LONG_STEPS"]

#: The aim: converged iSAM2 (and fixed-lag) at most this many times the filter's ms per step at the paper's size.
ISAM2_AIM = 3.0
#: Steps timed per trial: (quick, full).  iSAM2's graph grows with time: the full run times 40 steps.
ESTIMATOR_STEPS = (6, 40)
#: The full run's longer trial (nonlinear world): issue 30's "fixed-lag at most 3x the filter at 100 steps".
LONG_STEPS = 100


def estimator_names() -> tuple[str, ...]:
    """The estimators the section times: every name of :data:`netfeat.estimation.registry.ESTIMATORS`, read
    when called, the filter (the reference of every ratio) first.

    Returns
    -------
    tuple of str
        ``("filter", "isam2", "fixed-lag", ...)``.
    """
    from ..estimation.registry import ESTIMATORS

    return ("filter",) + tuple(name for name in ESTIMATORS if name != "filter")


def _timings(timed: dict[str, dict[str, Any]]) -> dict[str, EstimatorTiming]:
    """Each estimator's :class:`EstimatorTiming`, its ratio to the filter's mean beside :data:`ISAM2_AIM`."""
    base = timed["filter"]["ms_mean"]
    out = {}
    for name, row in timed.items():
        ratio = row["ms_mean"] / base
        out[name] = EstimatorTiming(ms_mean=row["ms_mean"], ms_median=row["ms_median"],
                                    ms_last_quarter=row["ms_last_quarter"], step_ms=row["step_ms"],
                                    iterations_mean=row.get("iterations_mean"), ratio_to_filter=ratio,
                                    meets_aim=None if name == "filter" else bool(ratio <= ISAM2_AIM))
    return out


def estimators_section(quick: bool, seed: int, steps: int | None = None, scenario: dict[str, Any] | None = None,
                       long_steps: int | None = None) -> EstimatorsSection:
    """Every estimator's timing in both worlds beside the aim (and the full run's long trial), or why it was skipped.

    ``steps``: steps timed (None: :data:`ESTIMATOR_STEPS` of the run); ``long_steps``: the nonlinear world's
    longer trial (None: :data:`LONG_STEPS` in the full run, none in the quick one; 0: none);
    ``scenario``: :class:`~netfeat.scenarios.paper.PaperScenario` overrides (none: the paper's).
    """
    from ..estimation.gtsam_support import gtsam_available
    from ..simulation.timing import flat_estimator_timing, time_estimator_steps

    if not gtsam_available():
        return EstimatorsSection(skipped="gtsam is not installed")
    if steps is None:
        steps = ESTIMATOR_STEPS[0] if quick else ESTIMATOR_STEPS[1]
    if long_steps is None:
        long_steps = 0 if quick else LONG_STEPS
    out = EstimatorsSection(steps=steps, aim=ISAM2_AIM, by_steps={})
    overrides = {k: v for k, v in (scenario or {}).items() if k != "steps"}  # ``steps`` says how long
    runs = [(steps, "linear"), (steps, "nonlinear")] + ([(long_steps, "nonlinear")] if long_steps else [])
    for n, world in runs:
        t0 = time.perf_counter()
        timed = time_estimator_steps(estimator_names(), steps=n, seed=seed, world=world, warm=1, check_lm=True,
                                     **overrides)
        assert out.by_steps is not None
        out.by_steps.setdefault(str(n), {})[world] = _timings(timed)
        if n == steps and "isam2" in timed:  # the flat rows of the run's steps, as before: aliases of by_steps
            sc = _size(overrides)
            r = flat_estimator_timing(timed, sc.robots, sc.horizon, n, world)
            row = EstimatorWorld(**r, meets_aim=bool(r["ratio"] <= ISAM2_AIM))
            row.wall_s = time.perf_counter() - t0
            setattr(out, world, row)
    return out


def _size(overrides: dict[str, Any]):
    from ..scenarios.paper import PaperScenario

    return PaperScenario(**overrides)

"""The ``estimators`` section of ``netfeat bench``: iSAM2 against the filter, ms per step at the paper's size.

:func:`estimators_section` runs :func:`netfeat.simulation.timing.time_estimators` (one leverage
trial per estimator, same scenario and seed, N = 10, M = 20, the default 265 landmarks) for a few
steps in the linear and the nonlinear world, and records both estimators' ms per step (the
estimator's share: fusion, motion step and team marginal) beside the aim of :data:`ISAM2_AIM`.
iSAM2 runs converged (the scenario's iteration settings: relinearization fitted to the noise,
updates until no variable moves by more); in the nonlinear world the section also prints the
updates per step and checks the last step's graph error against batch Levenberg-Marquardt on
the same graph.  The first step is left out of the means (warm-up: imports, GTSAM's first graph).
"""

from __future__ import annotations

import time
from typing import Any

from .result import EstimatorsSection, EstimatorWorld

__all__ = ["estimators_section", "ISAM2_AIM", "ESTIMATOR_STEPS"]

#: The aim: converged iSAM2 at most this many times the filter's ms per step at the paper's size.
ISAM2_AIM = 3.0
#: Steps timed per trial: (quick, full).  iSAM2's graph grows with time: the full run times 40 steps.
ESTIMATOR_STEPS = (6, 40)


def estimators_section(quick: bool, seed: int, steps: int | None = None,
                       scenario: dict[str, Any] | None = None) -> EstimatorsSection:
    """Both worlds' :func:`~netfeat.simulation.timing.time_estimators` beside the aim, or why it was skipped.

    ``steps``: steps timed (None: :data:`ESTIMATOR_STEPS` of the run); ``scenario``:
    :class:`~netfeat.scenarios.paper.PaperScenario` overrides (none: the paper's).
    """
    from ..estimation.gtsam_support import gtsam_available
    from ..simulation.timing import time_estimators

    if not gtsam_available():
        return EstimatorsSection(skipped="gtsam is not installed")
    if steps is None:
        steps = ESTIMATOR_STEPS[0] if quick else ESTIMATOR_STEPS[1]
    out = EstimatorsSection(steps=steps, aim=ISAM2_AIM)
    for world in ("linear", "nonlinear"):
        t0 = time.perf_counter()
        overrides = {k: v for k, v in (scenario or {}).items() if k != "steps"}  # ``steps`` says how long
        r = time_estimators(steps=steps, seed=seed, world=world, warm=1, check_lm=True, **overrides)
        timed = EstimatorWorld(**r, meets_aim=bool(r["ratio"] <= ISAM2_AIM))
        timed.wall_s = time.perf_counter() - t0
        setattr(out, world, timed)
    return out

"""Simulation: the case study's receding-horizon trial loop and what it records.

Below :mod:`netfeat.experiments` (which turns trials into runs, reports and sweeps) and beside
:mod:`netfeat.bench` (which times the loop); it imports neither.

* :mod:`.loop`: :class:`~.loop.TrialLoop`, one running trial (plan, select, advance);
* :mod:`.trial`: :func:`~.trial.simulate`, a whole trial, and :func:`~.trial.problem_at`;
* :mod:`.results`: :class:`~.results.TrialResult`, what a trial records per step;
* :mod:`.world`: the linear and nonlinear worlds and the estimator of a scenario;
* :mod:`.draws`: common random numbers, every draw keyed by its meaning;
* :mod:`.trajectories`: trajectories in TUM format;
* :mod:`.timing`: one step's time and each estimator's share of it.
"""

from .loop import MIN_WEIGHT, TrialLoop, selector_for
from .results import TrialResult
from .timing import time_estimators, time_one_step
from .trial import problem_at, simulate

__all__ = ["TrialLoop", "TrialResult", "simulate", "problem_at", "selector_for", "time_one_step",
           "time_estimators", "MIN_WEIGHT"]

"""A run's times, typed: :class:`RunTiming` is ``timing.json`` (kept out of ``summary.json``: times vary);
computed by :func:`~.run.run_timing`.

``timing.json``::

    elapsed_seconds   float   the run's wall time, simulation and writing
    per_method        {method: {selection_ms_mean, selection_ms_median, build_ms_mean, filter_ms_mean}}
                              milliseconds per step of each method at the comparison beta (MethodTiming)
    workers           int     processes
    estimators        {"world/estimator": {ms_mean, ms_median, steps}}   only with ``run.worlds``: the
                              estimator's milliseconds per step over all its trials (EstimatorTiming)
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from ..._records import OMIT_NONE, JsonRecord

__all__ = ["RunTiming", "MethodTiming", "EstimatorTiming"]


@dataclass(frozen=True)
class MethodTiming(JsonRecord):
    """One method's milliseconds per step: selection (mean, median), building the problem, the filter."""

    selection_ms_mean: float
    selection_ms_median: float
    build_ms_mean: float
    filter_ms_mean: float


@dataclass(frozen=True)
class EstimatorTiming(JsonRecord):
    """One ``"world/estimator"``'s milliseconds per step (fusion, motion step, team marginal) over ``steps`` steps."""

    ms_mean: float
    ms_median: float
    steps: int


@dataclass(frozen=True)
class RunTiming(JsonRecord):
    """``timing.json`` (see the module docstring); ``to_dict()`` is its object, keys in that order."""

    elapsed_seconds: float
    per_method: dict[str, MethodTiming]
    workers: int
    estimators: dict[str, EstimatorTiming] | None = field(default=None, metadata=OMIT_NONE)

    def plus_seconds(self, seconds: float) -> "RunTiming":
        """The same times with ``seconds`` more elapsed (the writing, once it is done)."""
        return dataclasses.replace(self, elapsed_seconds=self.elapsed_seconds + seconds)

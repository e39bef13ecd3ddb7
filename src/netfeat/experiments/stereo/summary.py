"""The stereo study's summary: a typed record computed from the study before anything is written.

:func:`summarize` turns a :class:`~netfeat.experiments.stereo.study.StereoStudy` into a
:class:`StereoSummary`; the writer stores :meth:`StereoSummary.to_json` as ``summary.json``
(``netfeat-stereo-summary-v2``), and the table (:mod:`~netfeat.experiments.stereo.markdown`) and the figure
(:func:`netfeat.plotting.stereo.stereo_figure`) read the record itself, never a parsed file.

``summary.json`` holds:

* ``estimator`` and ``estimator_options``: the stream estimator every run used (``stereo-isam2``, the default,
  or ``stereo-fixed-lag`` with its ``lag``);
* ``runs``: one row per run (method, budget, seed, ``ate_m``, ``rpe_translation_percent``,
  ``rpe_rotation_deg_per_m``, ``selection_ms_per_frame``, ``estimator_ms_per_frame`` (wall) and
  their CPU-time twins ``selection_cpu_ms_per_frame``, ``estimator_cpu_ms_per_frame``,
  ``selection_ms_max``, ``selection_ms_median``, ``candidates_median``, the trajectory files);
  ``excess_m``, the aligned ATE of the run's trajectory against the all-features run's (null without one);
* ``by_method``: per method and budget, each metric's mean and Student-t 95% interval over seeds
  (``all`` and ``floor``, which select nothing, under the key ``"all"``);
* ``comparisons``: per budget the paired per-seed ratio leverage / uniform of ATE and of RPE
  (both methods of one seed share the landmarks' race keys), its 95% interval and the verdict of
  :func:`netfeat.stats.ratio_verdict`, the rule of a case-study run's paired claims: ``supported``
  when the interval lies below 1 (leverage's error lower), ``contradicted`` when it lies above 1,
  ``not shown`` otherwise and with one seed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ...stats import Interval, mean_interval, paired_ratio, ratio_verdict
from ...streams.stereo import REFERENCE_METHODS
from .study import METRICS, RPE_DELTA, ScoredRun, StereoStudy

__all__ = ["FORMAT", "RATIO_METRICS", "RunRow", "Comparison", "StereoSummary", "summarize", "interval_json",
           "trajectory_files"]

#: ``format`` of summary.json.
FORMAT = "netfeat-stereo-summary-v2"
#: The metrics of the paired leverage / uniform comparison.
RATIO_METRICS = ("ate_m", "rpe_translation_percent", "rpe_rotation_deg_per_m")


def interval_json(iv: Interval) -> dict[str, Any]:
    """An interval as summary.json states it: the one shape ``{"n", "mean", "sd", "low", "high"}``, null for NaN
    (:meth:`netfeat.stats.Interval.to_json`; v1 files spelled ``sd`` as ``std``)."""
    return iv.to_json()


def trajectory_files(name: str) -> dict[str, str]:
    """The files of run ``name`` inside the output folder: ``{"tum": ..., "kitti": ...}``."""
    return {"tum": f"trajectories/{name}.tum", "kitti": f"trajectories/{name}.kitti"}


@dataclass(frozen=True)
class RunRow:
    """One run's row of ``runs``: its settings, its metrics (keys of :data:`~netfeat.experiments.stereo.study.METRICS`) and files."""

    method: str
    budget: int | None
    seed: int
    metrics: dict[str, float]
    selection_ms_max: float
    selection_ms_median: float
    candidates_median: float
    trajectory: dict[str, str]

    def to_json(self) -> dict[str, Any]:
        """The row; a metric that is not finite (``excess_m`` without an ``all`` run, an RPE over a path
        that does not move) is null: JSON has no NaN or infinity."""
        metrics = {k: (float(v) if np.isfinite(v) else None) for k, v in self.metrics.items()}
        return {"method": self.method, "budget": self.budget, "seed": self.seed, **metrics,
                "selection_ms_max": self.selection_ms_max, "selection_ms_median": self.selection_ms_median,
                "candidates_median": self.candidates_median, "trajectory": self.trajectory}


@dataclass(frozen=True)
class Comparison:
    """The paired leverage / uniform ratio at one budget: per metric of :data:`RATIO_METRICS`, its interval and verdict."""

    seeds: int
    ratio: dict[str, Interval]
    verdict: dict[str, str]

    def to_json(self) -> dict[str, Any]:
        return {"seeds": self.seeds, **{key: {"ratio": interval_json(iv), "verdict": self.verdict[key]}
                                        for key, iv in self.ratio.items()}}


@dataclass(frozen=True)
class StereoSummary:
    """Everything summary.json, the table and the figure state about a study.

    Parameters
    ----------
    data, notice : str, str or None
        Where the stream came from, and the notice that travels with it (None when it has none).
    frames, observations : int
        Frames and stereo observations of the stream.
    estimated_frames : int
        Frames with observations, which every run plans and estimates (the others are skipped).
    horizon : int
        Frames planned ahead.
    budgets : list of int
        The budgets run.
    methods : list of str
        The methods run.
    seeds : int
        Seeds per (method, budget).
    rpe_delta_frames : int
        The frame gap of the relative pose error.
    wall_s : float
        Wall time of all runs.
    by_method : dict
        ``{method: {budget or "all": {metric: Interval}}}`` over seeds.
    comparisons : dict
        ``{budget: Comparison}`` (empty unless both leverage and uniform ran).
    runs : list of RunRow
        One row per run.
    estimator, estimator_options : str, dict
        The stream estimator of every run and its options.
    """

    data: str
    notice: str | None
    frames: int
    observations: int
    estimated_frames: int
    horizon: int
    budgets: list[int]
    methods: list[str]
    seeds: int
    rpe_delta_frames: int
    wall_s: float
    by_method: dict[str, dict[str, dict[str, Interval]]]
    comparisons: dict[str, Comparison]
    runs: list[RunRow]
    estimator: str = "stereo-isam2"
    estimator_options: dict[str, Any] | None = None

    def to_json(self) -> dict[str, Any]:
        """The ``summary.json`` object (keys in the order of ``netfeat-stereo-summary-v2``).

        Returns
        -------
        dict of str to object
            The JSON object, every interval in the one interval shape.
        """
        return {
            "format": FORMAT, "data": self.data, "notice": self.notice, "frames": self.frames,
            "observations": self.observations, "horizon": self.horizon, "budgets": self.budgets,
            "methods": self.methods, "seeds": self.seeds, "rpe_delta_frames": self.rpe_delta_frames,
            "wall_s": self.wall_s, "estimated_frames": self.estimated_frames,
            "estimator": self.estimator, "estimator_options": dict(self.estimator_options or {}),
            "by_method": {m: {k: {key: interval_json(iv) for key, iv in row.items()} for k, row in per.items()}
                          for m, per in self.by_method.items()},
            "comparisons": {k: c.to_json() for k, c in self.comparisons.items()},
            "runs": [r.to_json() for r in self.runs],
        }


def _row(r: ScoredRun) -> RunRow:
    return RunRow(r.run.method, r.run.budget, r.run.seed, dict(r.metrics), float(1e3 * r.run.selection_s.max()),
                  float(1e3 * np.median(r.run.selection_s)), float(np.median(r.run.candidates)),
                  trajectory_files(r.name))


def comparisons(study: StereoStudy) -> dict[str, Comparison]:
    """Per budget, the paired per-seed ratio leverage / uniform of each of :data:`RATIO_METRICS` and its verdict."""
    out: dict[str, Comparison] = {}
    if not {"leverage", "uniform"} <= set(study.methods):
        return out
    for k in study.budgets:
        lev = {r.run.seed: r.metrics for r in study.runs if r.run.method == "leverage" and r.run.budget == k}
        uni = {r.run.seed: r.metrics for r in study.runs if r.run.method == "uniform" and r.run.budget == k}
        seeds = sorted(set(lev) & set(uni))
        ratio = {key: paired_ratio([lev[s][key] for s in seeds], [uni[s][key] for s in seeds]) for key in RATIO_METRICS}
        out[str(k)] = Comparison(len(seeds), ratio, {key: ratio_verdict(iv) for key, iv in ratio.items()})
    return out


def summarize(study: StereoStudy, stream) -> StereoSummary:
    """The summary of a study on ``stream`` (see the module docstring); computes, writes nothing.

    Parameters
    ----------
    study : StereoStudy
        The study.
    stream : StereoStream
        Its stream.

    Returns
    -------
    StereoSummary
        The summary.
    """
    by_method: dict[str, dict[str, dict[str, Interval]]] = {}
    for m in study.methods:
        by_method[m] = {}
        for k in ([None] if m in REFERENCE_METHODS else study.budgets):
            group = [r for r in study.runs if r.run.method == m and r.run.budget == k]
            by_method[m]["all" if k is None else str(k)] = {key: mean_interval([g.metrics[key] for g in group])
                                                           for key in METRICS}
    estimated = len(study.runs[0].run.frames) if study.runs else 0
    return StereoSummary(stream.source, stream.notice, stream.frames, int(len(stream.observations)), estimated,
                         study.horizon,
                         list(study.budgets), list(study.methods), study.seeds, RPE_DELTA, study.wall_s, by_method,
                         comparisons(study), [_row(r) for r in study.runs], study.estimator,
                         dict(study.estimator_options))

"""The study's typed summary (``netfeat-vio-summary-v1``) and its markdown table.

:func:`summarize` turns the scored runs of :func:`~netfeat.experiments.vio.study.compute_study` into
a :class:`VIOSummary`; ``to_dict()`` is ``summary.json``.  Keys (public: extend, never change):

* ``runs``: one row per method, budget and seed: ``ate_m`` (causal, SE(3)-aligned), ``ate_sim3_m``,
  ``ate_smoothed_m``, ``rpe_translation_m``, ``selection_ms_per_frame`` (the selector, median CPU ms
  a keyframe), ``planning_ms_per_frame`` (the planner's problem), ``estimator_ms_per_frame`` (median
  CPU ms a keyframe), ``landmarks``, ``dropped``, ``failed``, ``failure``, ``chosen_tracks``,
  ``keyframes_per_chosen_track``, ``visibility`` (predicted against realized), ``trajectory``,
  ``trajectory_smoothed``, ``seed_independent`` (a deterministic method's one run, repeated per seed);
* every interval is the one shape ``n``, ``mean``, ``sd``, ``low``, ``high`` (null for NaN,
  :meth:`netfeat.stats.Interval.to_json`) with ``std`` beside ``sd`` (the same number; v1 wrote ``std`` only);
* ``by_method[method][budget]``: ``n``, ``mean``, ``std``, ``low``, ``high`` of ``ate_m`` over the
  seeds that did not fail, ``failed``, and the means of the other metrics (``all``'s budget is ``"all"``);
* ``comparisons[budget]["a/b"]["ate_m"]``: the paired per-seed ratio (``n``, ``mean``, ``std``, ``low``,
  ``high``) and its ``verdict`` (:func:`netfeat.stats.ratio_verdict`), for leverage/uniform,
  lazy-greedy/uniform, leverage/lazy-greedy and leverage/all where both ran;
* ``floor``: ``ate_m`` of all features but one random observation a keyframe over its seeds.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ...stats import Interval, mean_interval, paired_ratio, ratio_verdict
from .study import DETERMINISTIC, RunResult, VIOConfig

__all__ = ["FORMAT", "PAIRS", "VIOSummary", "summarize", "run_name", "markdown_table", "interval_json"]

FORMAT = "netfeat-vio-summary-v1"
#: The paired comparisons, numerator / denominator.
PAIRS = (("leverage", "uniform"), ("lazy-greedy", "uniform"), ("leverage", "lazy-greedy"), ("leverage", "all"))
_OTHER = ("ate_sim3_m", "ate_smoothed_m", "rpe_translation_m")


def run_name(method: str, budget: int | None, seed: int) -> str:
    """``<method>_k<budget>_s<seed>`` (``kall`` for every observation)."""
    return f"{method}_k{'all' if budget is None else budget}_s{seed}"


def interval_json(iv: Interval) -> dict[str, Any]:
    """An interval as summary.json states it: the one shape ``{"n", "mean", "sd", "low", "high"}``, null for
    NaN (:meth:`netfeat.stats.Interval.to_json`), with ``std`` beside ``sd`` (the same number: the key
    issue 32 names for ``by_method``, kept in every interval of the file)."""
    out = iv.to_json()
    return {**out, "std": out["sd"]}


def _interval(values: list) -> dict:
    return interval_json(mean_interval([v for v in values if v is not None]))


@dataclass(frozen=True)
class VIOSummary:
    """``summary.json`` as an object: see the module docstring for the keys."""

    config: dict
    data: str
    frames: int
    runs: list
    by_method: dict
    comparisons: dict
    floor: dict | None

    def to_dict(self) -> dict[str, Any]:
        return {"format": FORMAT, "data": self.data, "frames": self.frames, "config": self.config,
                "budgets": list(self.config["budgets"]), "seeds": self.config["seeds"],
                "horizon": self.config["horizon"], "runs": self.runs, "by_method": self.by_method,
                "comparisons": self.comparisons, "floor": self.floor}


def _rows(config: VIOConfig, results: list[RunResult]) -> list[dict]:
    rows = []
    for r in results:
        seeds = range(config.seeds) if r.method in DETERMINISTIC else [r.seed]
        name = run_name(r.method, r.budget, r.seed)
        for s in seeds:
            rows.append({"method": r.method, "budget": r.budget, "seed": s, **r.scores,
                         "selection_ms_per_frame": r.selection_ms_per_frame,
                         "planning_ms_per_frame": r.planning_ms_per_frame,
                         "estimator_ms_per_frame": r.estimator_ms_per_frame, "landmarks": r.landmarks,
                         "dropped": r.dropped, "failed": r.failed, "failure": r.failure,
                         "chosen_tracks": r.chosen_tracks, "keyframes_per_chosen_track": r.keyframes_per_chosen_track,
                         "visibility": r.visibility, "trajectory": f"trajectories/{name}.tum",
                         "trajectory_smoothed": f"trajectories/{name}_smoothed.tum",
                         "seed_independent": r.method in DETERMINISTIC})
    return rows


def _by_method(rows: list[dict]) -> dict:
    out: dict = {}
    for row in rows:
        if row["method"] == "floor" or (row["seed_independent"] and row["seed"] != 0):
            continue  # a deterministic method's run counts once
        key = "all" if row["budget"] is None else str(row["budget"])
        out.setdefault(row["method"], {}).setdefault(key, []).append(row)
    table: dict = {}
    for m, per in out.items():
        for k, rs in per.items():
            cell = _interval([r["ate_m"] for r in rs])
            cell["failed"] = int(sum(r["failed"] for r in rs))
            for key in _OTHER + ("selection_ms_per_frame", "planning_ms_per_frame", "estimator_ms_per_frame",
                                 "landmarks", "keyframes_per_chosen_track"):
                vals = [r[key] for r in rs if r[key] is not None]
                cell[key] = float(np.mean(vals)) if vals else None
            table.setdefault(m, {})[k] = cell
    return table


def _comparisons(rows: list[dict], budgets) -> dict:
    by = {(r["method"], r["budget"], r["seed"]): r["ate_m"] for r in rows}
    out: dict = {}
    for k in budgets:
        for a, b in PAIRS:
            kb = None if b == "all" else k
            seeds = sorted(s for (m, kk, s) in by if m == a and kk == k)
            pairs: list[tuple[float, float]] = []
            for s in seeds:
                x, y = by[(a, k, s)], by.get((b, kb, s))
                if x is not None and y is not None:
                    pairs.append((x, y))
            if not seeds or not any((m == b and kk == kb) for (m, kk, _) in by):
                continue
            iv = paired_ratio([x for x, _ in pairs], [y for _, y in pairs]) if pairs else mean_interval([])
            out.setdefault(str(k), {})[f"{a}/{b}"] = {"ate_m": {**interval_json(iv), "verdict": ratio_verdict(iv)}}
    return out


def summarize(config: VIOConfig, results: list[RunResult], data: str, frames: int) -> VIOSummary:
    """The summary of a study's scored runs (no computation beyond statistics)."""
    rows = _rows(config, results)
    fl = [r for r in rows if r["method"] == "floor"]
    floor = None
    if fl:
        floor = _interval([r["ate_m"] for r in fl])
        floor["failed"] = int(sum(r["failed"] for r in fl))
        floor["seeds"] = len(fl)
    cfg = {"budgets": list(config.budgets), "methods": list(config.methods), "seeds": config.seeds,
           "horizon": config.horizon, "floor_seeds": config.floor_seeds, "estimator": config.estimator,
           "estimator_options": dict(config.estimator_options)}
    return VIOSummary(cfg, data, frames, rows, _by_method(rows), _comparisons(rows, config.budgets), floor)


def _fmt(cell: dict, key: str = "mean") -> str:
    v = cell.get(key)
    return "-" if v is None else f"{v:.4f}"


def markdown_table(summary: dict) -> str:
    """The study's ATE table and its comparisons, as markdown (what the CLI prints and docs/vio.md records)."""
    lines = ["| method | k | n | ATE m (mean) | 95% interval | smoothed ATE m | landmarks | failed | selection ms | planning ms |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for m, per in summary["by_method"].items():
        for k, c in per.items():
            ci = "-" if c["low"] is None else f"[{c['low']:.4f}, {c['high']:.4f}]"
            lines.append(f"| {m} | {k} | {c['n']} | {_fmt(c)} | {ci} | {_fmt(c, 'ate_smoothed_m')} | "
                         f"{c['landmarks']:.0f} | {c['failed']} | {c['selection_ms_per_frame']:.2f} | "
                         f"{c['planning_ms_per_frame']:.2f} |")
    fl = summary.get("floor")
    if fl:
        ci = "-" if fl["low"] is None else f"[{fl['low']:.4f}, {fl['high']:.4f}]"
        lines.append(f"| floor (all but one) | all | {fl['n']} | {_fmt(fl)} | {ci} | - | - | {fl['failed']} | - | - |")
    lines += ["", "| k | ratio | n | mean | 95% interval | verdict |", "|---|---|---|---|---|---|"]
    for k, per in summary["comparisons"].items():
        for pair, c in per.items():
            iv = c["ate_m"]
            ci = "-" if iv["low"] is None else f"[{iv['low']:.3f}, {iv['high']:.3f}]"
            mean = "-" if iv["mean"] is None else f"{iv['mean']:.3f}"
            lines.append(f"| {k} | {pair} | {iv['n']} | {mean} | {ci} | {iv['verdict']} |")
    return "\n".join(lines)

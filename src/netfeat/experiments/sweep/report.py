"""``netfeat sweep --report DIR``: a sweep's table aggregated across seeds (computed here; written by :mod:`~netfeat.experiments.sweep.writer`).

Trials are grouped by ``method``, ``beta`` and every other parameter the sweep's grid varies;
the seeds of a group are its samples.  For each group and metric the summary gives the number of
seeds ``n``, the mean, the sample standard deviation (ddof 1) and the 95% confidence interval of
the mean, ``mean +- t_{0.975, n-1} s / sqrt(n)`` (Student t; empty for ``n = 1``).

Written into ``DIR`` all at once (into a staging folder ``DIR/.staging-*``, moved into place when
complete with ``summary.md`` last, so a report interrupted halfway leaves the previous one whole;
a second report into ``DIR`` at the same time is refused):

* ``summary.csv``: one row per group and metric (group columns, ``metric``, ``n``, ``mean``,
  ``std``, ``ci95_low``, ``ci95_high``), in a fixed order;
* ``figures/``: the case study's figures with 95% confidence bands across seeds
  (``estimation_error``, ``covariance_ratio``, ``connectivity_covariance``, ``histogram_pi``
  when leverage trials are present) and one ``by_<parameter>`` figure per varied parameter
  (mean with 95% CI of mean theta, psi and spectral measure), PNG and PDF;
* ``figures/regime_map``: when the grid varies ``alpha``, ``sigma_vision`` and ``beta`` with leverage
  trials (``examples/regime.toml``), the spread ratio of the scores per cell (:func:`regime_map`),
  the default scene outlined;
* ``claims.json`` and ``claims.md``: the paired ratios of the methods per cell, with their 95%
  intervals and verdicts (:mod:`netfeat.experiments.sweep.claims`; the rule of a run's
  ``claims.paired_ratios``), when a cell holds two methods of a pair; ``figures/selection_map``
  when the grid varies ``budget`` and ``alpha`` (``examples/selection_map.toml``);
* ``summary.md``: the tables, the failed trials and links to the figures (written last).

Only trials with status ``ok`` enter the aggregates; failed ones are listed.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..._aggregate import group_rows
from ...stats import mean_interval
from ..casestudy.results import METRICS, TIMING_METRICS
from .table import ResultsTable

__all__ = ["sweep_report", "summarize_rows", "group_keys", "SweepReport", "RegimeMap", "regime_map"]


def group_keys(config: dict[str, Any]) -> list[str]:
    """``method``, ``beta`` and the other parameters the sweep's grid varies (seed excluded)."""
    return ["method", "beta"] + [k for k in config.get("grid", {}) if k not in ("method", "beta")]


def summarize_rows(rows: list[dict], keys: list[str]) -> list[dict[str, Any]]:
    """One record per group and metric: the group's values, ``metric``, n, mean, std, CI bounds."""
    out = []
    for g, members in group_rows(rows, keys).items():
        for metric in METRICS + TIMING_METRICS:
            iv = mean_interval([r[metric] for r in members])
            if iv.n == 0:
                continue
            out.append({**dict(zip(keys, g)), "metric": metric, "n": iv.n, "mean": iv.mean, "std": iv.sd,
                        "ci95_low": iv.low, "ci95_high": iv.high})
    return out


@dataclass
class SweepReport:
    """A sweep's table aggregated (:func:`sweep_report`); ``figures`` lists what was drawn once written.

    Parameters
    ----------
    folder : Path
        The sweep's out folder.
    table_path : Path
        Its ``results.sqlite``.
    meta : dict
        The table's meta entries (config hash, config, versions).
    keys, varied : list of str
        The group columns, and those of them that the grid varies.
    rows, failed_rows : list of dict
        The ok and the failed trials' rows.
    summary : list of dict
        One record per group and metric (:func:`summarize_rows`).
    regime : RegimeMap or None
        The spread ratio over (alpha, sigma_vision) when the grid varies them (:func:`regime_map`).
    figures : list of str
        The figures drawn, once written.
    skipped : list of (str, str, str)
        Unreadable rows left out (``skip_bad``).
    """

    folder: Path
    table_path: Path
    meta: dict[str, str]
    keys: list[str]
    varied: list[str]
    rows: list[dict]
    failed_rows: list[dict]
    summary: list[dict]
    regime: "RegimeMap | None" = None
    figures: list[str] = field(default_factory=list)
    skipped: list[tuple[str, str, str]] = field(default_factory=list)  # unreadable rows left out (--skip-bad)

    @property
    def ok(self) -> int:
        """Number of trials that finished."""
        return len(self.rows)

    @property
    def failed(self) -> int:
        """Number of trials that failed."""
        return len(self.failed_rows)

    def __repr__(self) -> str:
        return f"SweepReport({self.folder}, ok={self.ok}, failed={self.failed}, figures={len(self.figures)})"


def sweep_report(folder: str | os.PathLike, skip_bad: bool = False) -> SweepReport:
    """Aggregate ``folder/results.sqlite`` across seeds (see module docstring); writes nothing.

    Unreadable rows raise :class:`~netfeat.experiments.sweep.table.UnreadableRowsError`, or with
    ``skip_bad`` are left out and listed in ``report.skipped``.

    Parameters
    ----------
    folder : str or os.PathLike
        The sweep's out folder.
    skip_bad : bool
        Leave unreadable rows out (listed in ``report.skipped``) instead of refusing.

    Returns
    -------
    SweepReport
        The aggregated table.

    Raises
    ------
    UnreadableRowsError
        For unreadable rows without ``skip_bad``.
    """
    folder = Path(folder)
    with ResultsTable(folder) as table:
        config = table.config()
        rows = table.rows("ok", skip_bad=skip_bad)
        skipped = list(table.skipped)
        failed = table.rows("failed", skip_bad=skip_bad)
        skipped += table.skipped
        meta, path = dict(table.meta or {}), table.path
    keys = group_keys(config)
    varied = [k for k in keys if k in config.get("grid", {})]
    return SweepReport(folder, path, meta, keys, varied, rows, failed, summarize_rows(rows, keys), regime_map(rows),
                       skipped=skipped)


@dataclass(frozen=True)
class RegimeMap:
    """Spread ratio of the leverage scores over an (alpha, sigma_vision) grid (see :func:`regime_map`)."""

    alphas: np.ndarray
    sigmas: np.ndarray
    betas: tuple[float, float]
    ratio: np.ndarray  # (len(sigmas), len(alphas)); NaN where a cell lacks trials at either beta


def regime_map(rows: list[dict]) -> RegimeMap | None:
    """``std(pi | beta_hi) / std(pi | beta_lo)`` per (alpha, sigma_vision), the stds averaged over seeds.

    ``beta_lo``/``beta_hi`` are the smallest and largest beta among the leverage trials.  None unless the
    rows vary alpha, sigma_vision and beta with leverage scores recorded (``examples/regime.toml``).
    """
    lev = [r for r in rows if r.get("pi_std") is not None]
    alphas = np.array(sorted({float(r["alpha"]) for r in lev}))
    sigmas = np.array(sorted({float(r["sigma_vision"]) for r in lev}))
    betas = sorted({float(r["beta"]) for r in lev})
    if len(alphas) < 2 or len(sigmas) < 2 or len(betas) < 2:
        return None
    lo, hi = betas[0], betas[-1]
    ratio = np.full((len(sigmas), len(alphas)), np.nan)
    for i, s in enumerate(sigmas):
        for j, a in enumerate(alphas):
            cell = [r for r in lev if float(r["alpha"]) == a and float(r["sigma_vision"]) == s]
            std_lo = [r["pi_std"] for r in cell if float(r["beta"]) == lo]
            std_hi = [r["pi_std"] for r in cell if float(r["beta"]) == hi]
            if std_lo and std_hi:
                ratio[i, j] = float(np.mean(std_hi) / np.mean(std_lo))
    return RegimeMap(alphas, sigmas, (lo, hi), ratio)



"""Claims of the case study beyond the core verdicts of :func:`netfeat.experiments.results.claims_of`.

* :func:`against_paper`: the histogram stds against the paper's own histograms (shipped in
  :mod:`netfeat.data`), so the histogram claim is judged in magnitude as well as direction;
* :func:`corollary`: the corollary after Theorem 3 (on a strongly connected team uniform sampling does
  as well as leverage sampling), from paired seeds at the smallest and largest beta.

Both return JSON-ready dicts that :func:`netfeat.experiments.run.summarize` merges into
``summary.json``'s ``claims`` (``claims.histogram_spread`` gains keys; ``claims.uniform_corollary``).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ..stats import paired_ratio
from .config import RunConfig
from .results import GroupSummary, TrialResult, group_results

__all__ = ["against_paper", "corollary", "corollary_verdict", "ratio_interval", "PAPER_STD_TOLERANCE"]


#: The histogram claim holds in magnitude when every std is within this fraction of the paper's.
PAPER_STD_TOLERANCE = 0.2


def against_paper(by_beta: dict[str, GroupSummary]) -> dict[str, Any]:
    """Our histogram stds against the paper's panels (netfeat.data) at the betas the paper shows."""
    from ..data import paper_histograms

    paper = paper_histograms()
    common = [b for b in by_beta if float(b) in paper and by_beta[b].histogram is not None]
    if not common:
        return {}
    ours = [by_beta[b].histogram.std for b in common]  # type: ignore[union-attr]
    theirs = [paper[float(b)].std for b in common]
    rel = [a / p - 1.0 for a, p in zip(ours, theirs)]
    return {
        "paper_betas": [float(b) for b in common],
        "paper_std": theirs,
        "std_relative_to_paper": rel,
        "std_within_tolerance_of_paper": bool(all(abs(r) <= PAPER_STD_TOLERANCE for r in rel)),
        "tolerance": PAPER_STD_TOLERANCE,
    }


def ratio_interval(num: np.ndarray, den: np.ndarray, level: float = 0.95) -> tuple[float, float, float]:
    """``(mean, low, high)`` of :func:`netfeat.stats.paired_ratio`: the mean of the per-seed ratios
    ``num / den`` and its Student-t ``level`` interval (``(nan, nan)`` with one seed)."""
    iv = paired_ratio(num, den, level)
    return iv.mean, iv.low, iv.high


def corollary_verdict(strong: tuple[float, float], weak: tuple[float, float], seeds: int) -> str:
    """Verdict on the corollary from the 95% intervals of leverage / uniform at the smallest beta
    (``strong`` connectivity) and the largest (``weak``); see :func:`corollary`.

    Examples
    --------
    >>> corollary_verdict((0.9, 1.1), (0.7, 0.9), 5), corollary_verdict((0.7, 0.9), (0.6, 0.8), 5)
    ('supported', 'not supported')
    >>> corollary_verdict((0.9, 1.1), (0.8, 1.05), 5), corollary_verdict((0.9, 1.1), (0.7, 0.9), 1)
    ('too few seeds to tell', 'too few seeds to tell')
    """
    if seeds < 2:
        return "too few seeds to tell"
    if not strong[0] <= 1.0 <= strong[1]:
        return "not supported"
    return "supported" if weak[1] < 1.0 else "too few seeds to tell"


def corollary(config: RunConfig, results: Sequence[TrialResult]) -> dict[str, Any]:
    """The paper's corollary of Theorem 3: on a strongly connected team uniform does as well as leverage.

    Ratio leverage / uniform of each seed's mean theta at the smallest and the largest beta, with 95%
    intervals over the seeds.  Verdict: *supported* when the interval at the smallest beta contains 1
    (no detectable difference on the strongly connected team) while the one at the largest beta lies
    below 1 (leverage helps the weakly connected team); *not supported* when the interval at the smallest
    beta excludes 1; otherwise *too few seeds to tell* (no contrast can be shown with these seeds).
    """
    rows = {}
    for b in config.corollary_betas:
        lev = {r.scenario.seed: r.theta[1:].mean() for r in group_results(results, "leverage", b)}
        uni = {r.scenario.seed: r.theta[1:].mean() for r in group_results(results, "uniform", b)}
        seeds = sorted(set(lev) & set(uni))
        mean, lo, hi = ratio_interval(np.array([lev[s] for s in seeds]), np.array([uni[s] for s in seeds]))
        rows[b] = (mean, lo, hi, len(seeds))
    (b_lo, (m_lo, lo_lo, hi_lo, n)), (b_hi, (m_hi, lo_hi, hi_hi, _)) = rows.items()
    verdict = corollary_verdict((lo_lo, hi_lo), (lo_hi, hi_hi), n)
    return {
        "betas": [b_lo, b_hi],
        "seeds": n,
        "leverage_over_uniform_theta": [m_lo, m_hi],
        # null with one seed: an interval needs two (JSON has no NaN)
        "interval_95": [[None, None] if n < 2 else [a, b] for a, b in ((lo_lo, hi_lo), (lo_hi, hi_hi))],
        "verdict": verdict,
    }

"""The claims of the case study: ``summary.json``'s ``claims``.

* :func:`claims_of`: the core verdicts (who beats uniform, monotone covariance, histogram spread,
  consistency) from the groups' means;
* :func:`paired_ratios`: ``claims.paired_ratios``, the paired per-seed ratios of the methods with
  their 95% intervals and interval-only verdicts (:mod:`netfeat.stats`);
* :func:`against_paper`: the histogram stds against the paper's own histograms (shipped in
  :mod:`netfeat.data`), so the histogram claim is judged in magnitude as well as direction;
* :func:`corollary`: the corollary after Theorem 3 (on a strongly connected team uniform sampling does
  as well as leverage sampling), from paired seeds at the smallest and largest beta.

Each returns the claim dataclasses of :mod:`netfeat.experiments.casestudy.verdicts`, one verdict each, that
:func:`netfeat.experiments.casestudy.run.summarize` gathers into a :class:`~netfeat.experiments.casestudy.verdicts.Claims`
(``summary.json``'s ``claims``).
"""

from __future__ import annotations

from typing import Sequence

from ...simulation.results import TrialResult
from ...stats import Interval, paired_ratio
from .config import RunConfig
from .results import GroupSummary, group_results, per_seed
from .verdicts import (
    Claims,
    ConnectivityClaim,
    CorollaryClaim,
    HistogramClaim,
    MethodsClaim,
    PairedRatio,
    PaperStd,
    PooledNees,
)

__all__ = ["claims_of", "paired_ratios", "paired_interval", "against_paper", "corollary", "corollary_verdict", "PAIRS", "PAIRED_METRICS", "PAPER_STD_TOLERANCE"]


#: The histogram claim holds in magnitude when every std is within this fraction of the paper's.
PAPER_STD_TOLERANCE = 0.2


#: The pairs of ``claims.paired_ratios``: numerator method / denominator method.
PAIRS = (("leverage", "uniform"), ("greedy", "uniform"), ("leverage", "greedy"))
#: The metrics of ``claims.paired_ratios`` (lower is better for both).
PAIRED_METRICS = ("mean_theta", "mean_psi")


def paired_ratios(seed_values: dict[str, dict[str, list]], pairs=PAIRS, metrics=PAIRED_METRICS) -> dict[str, dict[str, PairedRatio]]:
    """``claims.paired_ratios``: per pair ``"a/b"`` and metric, the paired ratio with its interval and verdict.

    Parameters
    ----------
    seed_values : dict of method to ``{"seeds": [...], metric: [...], ...}``
        Each method's per-trial values (``by_method.<method>.per_seed``).  Pairs with a method
        missing are left out.

    Returns
    -------
    dict
        ``{"a/b": {metric: PairedRatio}}``: ``ratio`` the mean over the seeds both methods ran of the
        per-seed ratio ``a / b`` (:func:`netfeat.stats.paired_ratio`), ``interval_95`` its Student-t
        interval (None with one seed), ``seeds`` how many seeds were paired, ``verdict`` "supported"
        (interval below 1: ``a`` lower), "contradicted" (above 1) or "not shown".

    Examples
    --------
    >>> ps = {"leverage": {"seeds": [0, 1, 2], "mean_theta": [0.9, 0.8, 0.85]},
    ...       "uniform": {"seeds": [0, 1, 2], "mean_theta": [1.0, 1.0, 1.0]}}
    >>> paired_ratios(ps, metrics=("mean_theta",))["leverage/uniform"]["mean_theta"].verdict
    'supported'
    """
    out: dict[str, dict[str, PairedRatio]] = {}
    for a, b in pairs:
        if a in seed_values and b in seed_values:
            out[f"{a}/{b}"] = {m: PairedRatio.of(paired_interval(seed_values[a], seed_values[b], m)) for m in metrics}
    return out


def paired_interval(a: dict[str, list], b: dict[str, list], metric: str) -> Interval:
    """:func:`netfeat.stats.paired_ratio` of ``metric`` a / b over the seeds both ran (in seed order).

    ``a`` and ``b`` are per-seed values ``{"seeds": [...], metric: [...]}``
    (:func:`~netfeat.experiments.casestudy.results.per_seed`).
    """
    ia = {s: k for k, s in enumerate(a["seeds"])}
    ib = {s: k for k, s in enumerate(b["seeds"])}
    seeds = sorted(set(ia) & set(ib))
    return paired_ratio([a[metric][ia[s]] for s in seeds], [b[metric][ib[s]] for s in seeds])


def against_paper(by_beta: dict[str, GroupSummary]) -> PaperStd | None:
    """Our histogram stds against the paper's panels (netfeat.data) at the betas the paper shows (None: no
    beta in common)."""
    from ...data import paper_histograms

    paper = paper_histograms()
    common = [b for b in by_beta if float(b) in paper and by_beta[b].histogram is not None]
    if not common:
        return None
    ours = [by_beta[b].histogram.std for b in common]  # type: ignore[union-attr]
    theirs = [paper[float(b)].std for b in common]
    rel = [a / p - 1.0 for a, p in zip(ours, theirs)]
    return PaperStd([float(b) for b in common], theirs, rel, PAPER_STD_TOLERANCE)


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


def corollary(config: RunConfig, results: Sequence[TrialResult]) -> CorollaryClaim:
    """The paper's corollary of Theorem 3: on a strongly connected team uniform does as well as leverage.

    Ratio leverage / uniform of each seed's mean theta at the smallest and the largest beta, with 95%
    intervals over the seeds.  Verdict: *supported* when the interval at the smallest beta contains 1
    (no detectable difference on the strongly connected team) while the one at the largest beta lies
    below 1 (leverage helps the weakly connected team); *not supported* when the interval at the smallest
    beta excludes 1; otherwise *too few seeds to tell* (no contrast can be shown with these seeds).
    """
    rows = {}
    for b in config.corollary_betas:
        lev, uni = (per_seed(group_results(results, m, b)) for m in ("leverage", "uniform"))
        iv = paired_interval(lev, uni, "mean_theta")
        rows[b] = (iv.mean, iv.low, iv.high, iv.n, iv.sd)
    (b_lo, (m_lo, lo_lo, hi_lo, n, sd_lo)), (b_hi, (m_hi, lo_hi, hi_hi, _, sd_hi)) = rows.items()
    verdict = corollary_verdict((lo_lo, hi_lo), (lo_hi, hi_hi), n)
    # null with one seed: an interval needs two (JSON has no NaN)
    intervals: list[list[float | None]] = [[None, None] if n < 2 else [a, b] for a, b in ((lo_lo, hi_lo), (lo_hi, hi_hi))]
    sds: list[float | None] | None = None if n < 2 else [float(sd_lo), float(sd_hi)]
    return CorollaryClaim(betas=[b_lo, b_hi], seeds=n, leverage_over_uniform_theta=[m_lo, m_hi],
                          interval_95=intervals, verdict=verdict, sd=sds)


def claims_of(by_method: dict[str, GroupSummary], by_beta: dict[str, GroupSummary], pooled: PooledNees,
              paper: bool = False, corollary_claim: CorollaryClaim | None = None) -> Claims:
    """The verdicts on the paper's claims (section VI), as a :class:`~netfeat.experiments.casestudy.verdicts.Claims`.

    ``estimation_error`` and ``covariance_ratio`` (when leverage, greedy and uniform ran): who beats
    uniform, and the ratios; ``connectivity_monotone`` (Theorem 1): the spectral measure per beta
    and whether it grows with beta (also on the planned window when measured);
    ``histogram_spread`` (Theorem 3): the std of ``pi_f`` per beta (against the paper's
    histograms with ``paper``, :func:`against_paper`); ``estimator_consistent``: the pooled NEES
    inside its 95% interval; ``paired_ratios`` (:func:`paired_ratios`); ``uniform_corollary``:
    ``corollary_claim`` (:func:`corollary`) when given.
    """
    methods: dict[str, MethodsClaim] = {}
    if {"leverage", "greedy", "uniform"} <= set(by_method):
        L, G, U = by_method["leverage"], by_method["greedy"], by_method["uniform"]
        for key, name in (("mean_theta", "estimation_error"), ("mean_psi", "covariance_ratio")):
            lv, gv, uv = getattr(L, key), getattr(G, key), getattr(U, key)
            methods[name] = MethodsClaim(leverage_beats_uniform=lv < uv, greedy_beats_uniform=gv < uv,
                                         greedy_over_leverage=gv / lv, leverage_over_uniform=lv / uv)
    betas = list(by_beta)
    planned = [by_beta[b].planned_window for b in betas]
    measured = all(p is not None for p in planned)
    mono = ConnectivityClaim(
        betas=[float(b) for b in betas], mean_spectral=[by_beta[b].mean_spectral for b in betas],
        planned_spectral=[p["spectral"] for p in planned if p is not None] if measured else None,
        planned_trace_inverse=[p["trace_inverse"] for p in planned if p is not None] if measured else None)
    hists = [by_beta[b].histogram for b in betas]
    spread = None
    if all(h is not None for h in hists):
        spread = HistogramClaim([h.std for h in hists if h is not None], against_paper(by_beta) if paper else None)
    per = {m: g.per_seed for m, g in by_method.items() if g.per_seed is not None}
    pr = paired_ratios(per) if any(a in per and b in per for a, b in PAIRS) else None
    return Claims(connectivity_monotone=mono, estimator_consistent=pooled.consistent,
                  estimation_error=methods.get("estimation_error"), covariance_ratio=methods.get("covariance_ratio"),
                  histogram_spread=spread, paired_ratios=pr, uniform_corollary=corollary_claim)

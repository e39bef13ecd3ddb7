"""The paired claims of a sweep: ``claims.json`` and ``claims.md`` of ``netfeat sweep --report DIR``.

The trials of a sweep are grouped into *cells* by every group key but ``method`` (``beta`` and the
other parameters its grid varies); within a cell the methods are paired by seed, and each pair of
:data:`~netfeat.experiments.casestudy.claims.PAIRS` and metric of
:data:`~netfeat.experiments.casestudy.claims.PAIRED_METRICS` gets what a case-study run's
``claims.paired_ratios`` gets (:func:`~netfeat.experiments.casestudy.claims.paired_ratios`, the same rule):
the mean over paired seeds of the per-seed ratio, its Student-t 95% interval, the number of seeds,
and the verdict "supported" (interval below 1), "contradicted" (above 1) or "not shown".

``claims.json``::

    format    str     "netfeat-sweep-claims-v2" (absent from v1 files, whose interval_95 was [low, high] or null)
    rule      str     the verdict rule, in words
    pairs     [str]   "leverage/uniform", "greedy/uniform", "leverage/greedy"
    metrics   [str]   "mean_theta", "mean_psi"
    cells     [{"params": {key: value}, "paired_ratios": {pair: {metric: {ratio, interval_95, seeds,
              verdict}}}}]   one per cell with at least one pair, in the report's group order;
              interval_95 is the one interval shape {"n", "mean", "sd", "low", "high"}, null for NaN
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

from ..._aggregate import group_rows
from ..._records import JsonRecord
from ..casestudy.claims import PAIRED_METRICS, PAIRS, paired_ratios
from ..casestudy.verdicts import PairedRatio

__all__ = ["SweepClaims", "Cell", "sweep_claims", "claims_json", "RULE", "FORMAT"]

#: ``format`` of claims.json.
FORMAT = "netfeat-sweep-claims-v2"

#: The verdict rule of every paired comparison.
RULE = ("ratio = mean over paired seeds of the per-seed ratio a/b; interval_95 = its two-sided Student-t 95% "
        "interval; verdict 'supported' if the interval lies below 1, 'contradicted' if above 1, else 'not shown' "
        "(also with fewer than 2 seeds)")


@dataclass(frozen=True)
class Cell(JsonRecord):
    """One cell of a sweep: its parameters (every group key but ``method``) and its paired ratios."""

    params: dict[str, Any]
    paired_ratios: dict[str, dict[str, PairedRatio]]


@dataclass(frozen=True)
class SweepClaims(JsonRecord):
    """``claims.json`` of a sweep (see the module docstring); ``to_dict()`` is its JSON object."""

    JSON_PROPERTIES = ("format",)

    cells: list[Cell]
    rule: str = RULE
    pairs: tuple[str, ...] = tuple(f"{a}/{b}" for a, b in PAIRS)
    metrics: tuple[str, ...] = PAIRED_METRICS

    @property
    def format(self) -> str:
        """:data:`FORMAT`, the version of claims.json."""
        return FORMAT


def sweep_claims(rows: list[dict], keys: list[str]) -> SweepClaims | None:
    """The paired claims of the ok ``rows`` grouped by ``keys`` (see module docstring).

    None when no cell holds both methods of any pair.
    """
    cell_keys = [k for k in keys if k != "method"]
    cells = []
    for g, members in group_rows(rows, cell_keys).items():
        per: dict[str, dict[str, list]] = {}
        for r in members:  # group_rows keeps the members in seed order
            d = per.setdefault(r["method"], {"seeds": [], **{m: [] for m in PAIRED_METRICS}})
            d["seeds"].append(r["seed"])
            for m in PAIRED_METRICS:
                d[m].append(r[m])
        pr = paired_ratios(per)
        if pr:
            cells.append(Cell(dict(zip(cell_keys, g)), pr))
    if not cells:
        return None
    return SweepClaims(cells)


def claims_json(claims: SweepClaims) -> str:
    """``claims.json``'s text: sorted keys, 2-space indent, a final newline."""
    return json.dumps(claims.to_dict(), indent=2, sort_keys=True) + "\n"



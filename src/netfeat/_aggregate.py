"""Small aggregation helpers shared by the run summary, the sweep report and its figures (numpy/scipy only)."""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np
from scipy import stats

__all__ = ["mean_ci", "sort_key", "group_rows", "nees_interval", "messages_summary"]


def mean_ci(values: Sequence[float | None], level: float = 0.95) -> tuple[int, float, float, float, float]:
    """``(n, mean, std, low, high)``: the Student-t ``level`` interval of the mean (NaN for n < 2).

    ``None`` values are left out.  ``std`` is the sample standard deviation (ddof 1), and the
    interval is ``mean +- t_{(1 + level) / 2, n - 1} std / sqrt(n)``.

    Examples
    --------
    >>> n, m, s, lo, hi = mean_ci([1.0, 2.0, 3.0])
    >>> n, m, s, round(lo, 4), round(hi, 4)
    (3, 2.0, 1.0, -0.4841, 4.4841)
    """
    x = np.asarray([v for v in values if v is not None], dtype=float)
    n = int(x.size)
    if n == 0:
        return 0, math.nan, math.nan, math.nan, math.nan
    mean = float(x.mean())
    if n < 2:
        return n, mean, math.nan, math.nan, math.nan
    sd = float(x.std(ddof=1))
    half = float(stats.t.ppf(0.5 + level / 2, n - 1)) * sd / math.sqrt(n)
    return n, mean, sd, mean - half, mean + half


def sort_key(value: Any) -> tuple:
    """Numbers first in numeric order, then everything else by its text."""
    return (0, value, "") if isinstance(value, (int, float)) and not isinstance(value, bool) else (1, 0, str(value))


def group_rows(rows: list[dict], keys: Sequence[str]) -> dict[tuple, list[dict]]:
    """Rows grouped by their values of ``keys`` (groups in :func:`sort_key` order, members by seed)."""
    out: dict[tuple, list[dict]] = {}
    for r in rows:
        out.setdefault(tuple(r[k] for k in keys), []).append(r)
    return {g: sorted(out[g], key=lambda r: r["seed"]) for g in sorted(out, key=lambda g: tuple(map(sort_key, g)))}


def nees_interval(dof: int, runs: int, level: float = 0.95) -> tuple[float, float]:
    """Two-sided ``level`` interval of the average NEES of ``runs`` consistent runs: chi2(runs dof) / runs."""
    a = (1 - level) / 2
    return float(stats.chi2.ppf(a, runs * dof) / runs), float(stats.chi2.ppf(1 - a, runs * dof) / runs)


def messages_summary(per_step: Sequence[dict]) -> dict[str, float] | None:
    """Per-step ``{"bytes_per_robot", "messages_per_robot", "rounds"}`` averaged over the steps (None if none)."""
    if not per_step:
        return None
    return {k: float(np.mean([s[k] for s in per_step])) for k in ("bytes_per_robot", "messages_per_robot", "rounds")}

"""Small aggregation helpers shared by the run summary, the sweep report and its figures.

Intervals come from :mod:`netfeat.stats`."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

__all__ = ["sort_key", "group_rows", "messages_summary"]


def sort_key(value: Any) -> tuple:
    """Numbers first in numeric order, then everything else by its text."""
    return (0, value, "") if isinstance(value, (int, float)) and not isinstance(value, bool) else (1, 0, str(value))


def group_rows(rows: list[dict], keys: Sequence[str]) -> dict[tuple, list[dict]]:
    """Rows grouped by their values of ``keys`` (groups in :func:`sort_key` order, members by seed)."""
    out: dict[tuple, list[dict]] = {}
    for r in rows:
        out.setdefault(tuple(r[k] for k in keys), []).append(r)
    return {g: sorted(out[g], key=lambda r: r["seed"]) for g in sorted(out, key=lambda g: tuple(map(sort_key, g)))}


def messages_summary(per_step: Sequence[dict]) -> dict[str, float] | None:
    """Per-step ``{"bytes_per_robot", "messages_per_robot", "rounds"}`` averaged over the steps (None if none)."""
    if not per_step:
        return None
    return {k: float(np.mean([s[k] for s in per_step])) for k in ("bytes_per_robot", "messages_per_robot", "rounds")}

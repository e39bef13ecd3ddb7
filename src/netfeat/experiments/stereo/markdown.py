"""The stereo study's tables as markdown, from its typed summary (what ``netfeat stereo`` prints)."""

from __future__ import annotations

import numpy as np

from ...stats import Interval
from .summary import StereoSummary

__all__ = ["summary_markdown", "interval_text"]

#: Metric, column title and number format of the table.
_COLUMNS = (("ate_m", "ATE (m)", "{:.3f}"), ("rpe_translation_percent", "RPE translation (%)", "{:.2f}"),
            ("rpe_rotation_deg_per_m", "RPE rotation (deg/m)", "{:.4f}"))
#: The extra column of the method table: the distance from the all-features run.
_EXCESS = ("excess_m", "excess over all (m)", "{:.3f}")


def interval_text(iv: Interval, fmt: str) -> str:
    """``mean [low, high]``, or the mean alone without an interval (one run)."""
    text = fmt.format(iv.mean)
    return text + (f" [{fmt.format(iv.low)}, {fmt.format(iv.high)}]" if np.isfinite(iv.low) else "")


def summary_markdown(summary: StereoSummary) -> str:
    """Two markdown tables: every method and budget (mean and 95% interval over seeds, times a frame), and the
    paired leverage / uniform ratios with their verdicts (when both ran).

    Parameters
    ----------
    summary : StereoSummary
        The study's summary.

    Returns
    -------
    str
        The markdown.
    """
    lines = ["| method | k | runs | " + " | ".join(title for _, title, _ in (*_COLUMNS, _EXCESS))
             + " | selection ms/frame | estimator ms/frame |", "|---" * (len(_COLUMNS) + 6) + "|"]
    for m, per in summary.by_method.items():
        for k, row in per.items():
            cells = [interval_text(row[key], fmt) if np.isfinite(row[key].mean) else "-"
                     for key, _, fmt in (*_COLUMNS, _EXCESS)]
            lines.append(f"| {m} | {k} | {row['ate_m'].n} | " + " | ".join(cells)
                         + f" | {row['selection_ms_per_frame'].mean:.1f} | {row['estimator_ms_per_frame'].mean:.1f} |")
    if summary.comparisons:
        lines += ["", "| k | seeds | " + " | ".join(f"leverage / uniform: {title} | verdict" for _, title, _ in _COLUMNS)
                  + " |", "|---" * (2 + 2 * len(_COLUMNS)) + "|"]
        for k, c in summary.comparisons.items():
            cells = [f"{interval_text(c.ratio[key], '{:.3f}')} | {c.verdict[key]}" for key, _, _ in _COLUMNS]
            lines.append(f"| {k} | {c.seeds} | " + " | ".join(cells) + " |")
    return "\n".join(lines)

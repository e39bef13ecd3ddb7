"""The benchmark's figure: time against problem size, log-log."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .figures import new_figure, save_figure, series_color

__all__ = ["plot_size_scans_on_axes", "plot_size_scans"]

#: The operations drawn, as the benchmark names them.
_OPS = {"a": "(a) all H^f", "b": "(b) leverage scores", "d": "(d) greedy log det, k=20", "e": "(e) lazy greedy, k=20"}


def plot_size_scans_on_axes(ax, points: list[dict[str, Any]], x_key: str, x_label: str) -> None:
    """Median time of each operation against ``x_key`` (``"m"`` or ``"N"``) of the scan's points, log-log."""
    x = [p[x_key] for p in points]
    for k, (op, label) in enumerate(_OPS.items()):
        ax.loglog(x, [p[op] for p in points], "o-", label=label, color=series_color(k))
    ax.set_xlabel(x_label)
    ax.set_ylabel("median time, s")
    ax.grid(True, which="both", alpha=0.3)


def plot_size_scans(scans: dict[str, Any], path: str | Path) -> Path:
    """Both size scans of ``netfeat bench`` side by side, saved as one image at ``path`` (120 dpi)."""
    fig, axes = new_figure(width=10.0, height=4.0, ncols=2)
    plot_size_scans_on_axes(axes[0], scans["vs_m"], "m", "candidates |Theta| (N = 10, n = 630)")
    plot_size_scans_on_axes(axes[1], scans["vs_N"], "N", "robots N (M = 20, 250 candidates per robot)")
    axes[0].legend(fontsize=8)
    fig.suptitle("netfeat bench: time on this machine (log-log)")
    path = Path(path)
    return save_figure(fig, path.with_suffix(""), formats=(path.suffix.lstrip(".") or "png",), dpi=120)[0]

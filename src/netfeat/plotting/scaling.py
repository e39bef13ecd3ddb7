"""The scaling figure: time and peak memory against N on log-log axes, with fitted slopes.

Draws a :class:`~netfeat.bench.scaling.ScalingResult`; computes nothing.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["plot_scaling_on_axes", "save_scaling_figure"]

_COLORS = {"dense": "C3", "sparse": "C0", "sketch": "C2", "lazy-greedy": "C1"}
_LABELS = {"dense": "dense scores", "sparse": "sparse scores (exact)", "sketch": "sketched scores",
           "lazy-greedy": "lazy greedy log det"}


def plot_scaling_on_axes(ax, result, quantity: str = "time") -> None:
    """Draw ``quantity`` ("time" in s, or "memory" as peak RSS in GiB) against N for every method.

    Each method's legend entry carries its fitted log-log slope; where a method stops, an
    ``x`` at the first size it did not run marks it (at the top of the axes).
    """
    key = "seconds" if quantity == "time" else "peak_rss_bytes"
    scale = 1.0 if quantity == "time" else 2.0**-30
    top = 0.0
    for method, sl in result.slopes.items():
        ran = result.ran(method)
        if not ran:
            continue
        xs = [r["N"] for r in ran]
        ys = [r[key] * scale for r in ran]
        top = max(top, max(ys))
        slope = sl["time" if quantity == "time" else "memory"]
        lab = _LABELS.get(method, method) + ("" if slope is None else f"  (slope {slope:.2f})")
        ax.loglog(xs, ys, "o-", color=_COLORS.get(method), label=lab)
    for method, stop in result.stops.items():
        ran = result.ran(method)
        y = (ran[-1]["seconds" if quantity == "time" else "peak_rss_bytes"] * scale) if ran else top
        ax.plot([stop["N"]], [y], "x", color=_COLORS.get(method), markersize=10, mew=2)
        ax.annotate("stops", (stop["N"], y), textcoords="offset points", xytext=(4, 4), fontsize=7,
                    color=_COLORS.get(method))
    ax.set_xlabel("robots N (M = 10, 10 landmarks per robot)")
    ax.set_ylabel("time, s" if quantity == "time" else "peak resident memory, GiB")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)


def save_scaling_figure(result, path: str | Path) -> Path:
    """Time and memory panels side by side, written as PNG to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 4.2), constrained_layout=True)
    ax1, ax2 = fig.subplots(1, 2)
    plot_scaling_on_axes(ax1, result, "time")
    plot_scaling_on_axes(ax2, result, "memory")
    fig.suptitle("netfeat: leverage scores and lazy greedy against team size (x: where a method stops)")
    path = Path(path)
    fig.savefig(path, dpi=120)
    return path

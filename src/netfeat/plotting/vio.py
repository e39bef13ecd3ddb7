"""The visual-inertial study's figure: causal ATE against the budget per method, with the floor and "all".

Numbers come from ``summary.json`` (:func:`netfeat.experiments.vio.summary.summarize`); nothing here
computes results.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

__all__ = ["plot_vio_ate_on_axes", "vio_figure"]

_STYLE = {"leverage": ("C0", "o-"), "lazy-greedy": ("C2", "s-"), "uniform": ("C1", "^-"),
          "longest-tracked": ("C3", "v-")}


def plot_vio_ate_on_axes(ax, summary: Mapping[str, Any]) -> None:
    """Mean and 95% interval over seeds of ``ate_m`` against the budget; ``all`` and the floor as lines."""
    budgets = summary["budgets"]
    for m, per in summary["by_method"].items():
        if m == "all":
            v = per["all"]["mean"]
            if v is not None:
                ax.axhline(v, color="k", ls="--", lw=1, label=f"all features ({v:.4f} m)")
            continue
        color, style = _STYLE.get(m, ("C4", "d-"))
        ks = [k for k in budgets if str(k) in per and per[str(k)]["mean"] is not None]
        ax.plot(ks, [per[str(k)]["mean"] for k in ks], style, color=color, label=m)
        band = [k for k in ks if per[str(k)]["low"] is not None]
        for k in band:  # the interval as a bar too, so that a single budget shows it
            c = per[str(k)]
            ax.plot([k, k], [c["low"], c["high"]], color=color, lw=1.5, alpha=0.6)
        if len(band) > 1:
            ax.fill_between(band, [per[str(k)]["low"] for k in band], [per[str(k)]["high"] for k in band],
                            color=color, alpha=0.2, lw=0)
    fl = summary.get("floor")
    if fl and fl["mean"] is not None:
        ax.axhline(fl["mean"], color="0.5", ls=":", lw=1.2, label=f"floor: all but one ({fl['mean']:.4f} m)")
        if fl["low"] is not None:
            ax.axhspan(fl["low"], fl["high"], color="0.5", alpha=0.12, lw=0)
    ax.set_xticks(budgets)
    ax.set_xticklabels([str(k) for k in budgets])
    ax.set_xlabel("features a keyframe (budget k)")
    ax.set_ylabel("causal ATE, SE(3)-aligned (m)")
    ax.grid(alpha=0.3)


def vio_figure(summary: Mapping[str, Any], path: str | Path) -> Path:
    """Write ``vio_ate.png``."""
    from .figures import new_figure, save_figure

    fig, ax = new_figure(6.5, 4.5)
    plot_vio_ate_on_axes(ax, summary)
    ax.legend(fontsize="small")
    ax.set_title(f"{summary['data']}: {summary['frames']} frames, horizon M = {summary['horizon']}; "
                 f"bands: 95% over {summary['seeds']} seeds", fontsize="small")
    p = Path(path)
    return save_figure(fig, p.with_suffix(""), formats=("png",))[0]

"""The stereo study's figure: aligned ATE and RPE against the budget, per method, intervals over seeds.

Numbers come from the study's typed summary (:class:`netfeat.experiments.stereo.summary.StereoSummary`,
read by attribute: plotting never imports the experiments); nothing here computes results.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

__all__ = ["plot_metric_vs_budget_on_axes", "stereo_figure"]

_STYLE = {"leverage": ("C0", "o-"), "lazy-greedy": ("C2", "s-"), "uniform": ("C1", "^-"), "stochastic-greedy": ("C3", "v-")}


def plot_metric_vs_budget_on_axes(ax, summary: Any, key: str, label: str) -> None:
    """Mean and 95% interval over seeds of metric ``key`` against the budget, one line per method.

    ``summary`` is a StereoSummary (``budgets``, ``by_method[method][budget][key]`` an Interval);
    ``all`` (every observation) is drawn as a horizontal line, ``floor`` (all but one a frame) as a
    dotted one with its band over seeds.
    """
    budgets = summary.budgets
    for m, per_budget in summary.by_method.items():
        if m in ("all", "floor"):
            iv = per_budget["all"][key]
            if not math.isfinite(iv.mean):
                continue
            ls, name = ("--", "all features") if m == "all" else (":", "floor: all but one")
            ax.axhline(iv.mean, color="k", ls=ls, lw=1, label=f"{name} ({iv.mean:.3g})")
            if math.isfinite(iv.low) and math.isfinite(iv.high):
                ax.axhspan(iv.low, iv.high, color="k", alpha=0.08, lw=0)
            continue
        color, style = _STYLE.get(m, ("C4", "d-"))
        ks = [k for k in budgets if str(k) in per_budget]
        ivs = [per_budget[str(k)][key] for k in ks]
        ax.plot(ks, [iv.mean for iv in ivs], style, color=color, label=m)
        if ivs and all(math.isfinite(iv.low) and math.isfinite(iv.high) for iv in ivs):
            ax.fill_between(ks, [iv.low for iv in ivs], [iv.high for iv in ivs], color=color, alpha=0.2, lw=0)
    ax.set_xscale("log")
    ax.set_xticks(budgets)
    ax.set_xticklabels([str(k) for k in budgets])
    ax.set_xlabel("landmarks selected a frame (budget k)")
    ax.set_ylabel(label)
    ax.grid(alpha=0.3)


def stereo_figure(summary: Any, path: str | Path) -> Path:
    """Write ``stereo_ate.png`` of a StereoSummary: ATE, RPE translation and RPE rotation against the budget."""
    from .figures import new_figure, save_figure

    fig, axes = new_figure(13.0, 4.0, ncols=3)
    for ax, (key, label) in zip(axes, (("ate_m", "aligned ATE (m)"),
                                       ("rpe_translation_percent", "RPE translation (% over 10 frames)"),
                                       ("rpe_rotation_deg_per_m", "RPE rotation (deg/m)"))):
        plot_metric_vs_budget_on_axes(ax, summary, key, label)
    axes[0].legend(fontsize="small")
    fig.suptitle(f"{summary.data}: {summary.frames} frames, horizon M = {summary.horizon}; "
                 f"bands: 95% intervals over {summary.seeds} seeds (random methods)", fontsize="medium")
    p = Path(path)
    return save_figure(fig, p.with_suffix(""), formats=("png",))[0]

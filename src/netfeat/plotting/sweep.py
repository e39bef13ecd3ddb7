"""The sweep report's figures, from the rows of a sweep's results table (plain dicts).

Each ``*_figure`` returns a matplotlib figure (no pyplot state) for
:func:`~netfeat.plotting.figures.save_figure`; the bands and error bars are 95% Student-t
confidence intervals of the mean across seeds.  Colours come from
:data:`~netfeat.plotting.figures.METHOD_COLORS`, histograms follow
:func:`~netfeat.plotting.bins.pi_histogram`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from .._aggregate import group_rows, sort_key
from ..stats import mean_interval
from .figures import new_figure, plot_band_on_axes, plot_histogram_on_axes, save_figure, series_color

__all__ = ["time_figure", "histogram_figure", "by_parameter_figure", "sweep_figures", "regime_figure", "selection_map_figure"]


def _label(keys: list[str], g: tuple, drop: Sequence[str]) -> str:
    parts = [str(v) if k == "method" else f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
             for k, v in zip(keys, g) if k not in drop]
    return ", ".join(parts) or "all"


def _stack(members: list[dict], name: str) -> np.ndarray:
    series = [r["series"][name] for r in members if r.get("series")]
    T = min(len(s) for s in series)
    return np.array([s[:T] for s in series])


def time_figure(groups, keys, panel_key: str, name: str, ylabel: str, title: str, constant: Sequence[str] = ()):
    panels = sorted({g[keys.index(panel_key)] for g in groups}, key=sort_key)
    fig, axes = new_figure(width=max(6.4, 4.2 * len(panels)), height=4.0, ncols=len(panels))
    axes = np.atleast_1d(axes)
    for ax, pv in zip(axes, panels):
        k = 0
        for g, members in groups.items():
            if g[keys.index(panel_key)] != pv:
                continue
            runs = _stack(members, name)
            method = g[keys.index("method")]
            shown = [k_ for k_ in keys if k_ not in (panel_key, *constant)]
            color = series_color(k, method if shown == ["method"] else None)
            plot_band_on_axes(ax, np.arange(runs.shape[1]), runs, _label(keys, g, [panel_key, *constant]), color,
                              band="ci95")
            k += 1
        ax.set_xlabel(r"time step $t$")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize="small")
        pv_s = f"{pv:g}" if isinstance(pv, float) else str(pv)
        ax.set_title(f"{title} ({panel_key} = {pv_s})", fontsize="medium")
    return fig


def histogram_figure(rows: list[dict]):
    """Figure histogram_of_probability per beta, from the trials' stored ``pi_hist`` counts."""
    by_beta: dict[float, np.ndarray] = {}
    for r in rows:
        if r.get("pi_hist") is not None:
            h = np.asarray(r["pi_hist"], dtype=float)
            by_beta[r["beta"]] = by_beta.get(r["beta"], 0) + h
    betas = sorted(by_beta)
    fig, axes = new_figure(width=3.2 * len(betas), height=3.2, ncols=len(betas))
    for ax, b in zip(np.atleast_1d(axes), betas):
        plot_histogram_on_axes(ax, None, b, counts=by_beta[b])
    return fig


def by_parameter_figure(rows: list[dict], keys: list[str], param: str):
    values = sorted({r[param] for r in rows}, key=sort_key)
    x = np.arange(len(values), dtype=float)
    others = [k for k in keys if k != param]
    lines = group_rows(rows, others) if others else {(): rows}
    metrics = [("mean_theta", r"mean $\theta_t$"), ("mean_psi", r"mean $\psi(H_t)$"),
               ("mean_spectral", r"mean $\rho_\lambda(H_t)$")]
    fig, axes = new_figure(width=12.0, height=3.8, ncols=len(metrics))
    width = 0.8 / max(len(lines), 1)
    for ax, (metric, ylabel) in zip(axes, metrics):
        for k, (g, members) in enumerate(lines.items()):
            cis = [mean_interval([r[metric] for r in members if r[param] == v]) for v in values]
            mean = np.array([c.mean for c in cis])
            err = np.array([[c.mean - c.low, c.high - c.mean] for c in cis]).T
            err = np.nan_to_num(err)
            label = _label(others, g, []) if others else param
            color = series_color(k, g[0] if others == ["method"] else None)
            if param == "method":
                ax.bar(x + (k - (len(lines) - 1) / 2) * width, mean, width, yerr=err, capsize=3, label=label, color=f"C{k % 10}")
            else:
                ax.errorbar(x, mean, yerr=err, marker="o", capsize=3, label=label, color=color)
        ax.set_xticks(x, [f"{v:g}" if isinstance(v, float) else str(v) for v in values])
        ax.set_xlabel(param)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize="small")
    fig.suptitle(f"mean over seeds with 95% CI, by {param}")
    return fig


def sweep_figures(folder: Path, rows: list[dict], keys: list[str], varied: list[str]) -> list[str]:
    made: list[str] = []
    groups = group_rows(rows, keys)
    if not groups:
        return made
    # Parameters with one value among the ok trials only lengthen the legends.
    constant = [k for k in keys if k != "method" and len({r[k] for r in rows}) == 1]
    specs = [("estimation_error", "beta", "theta", r"$\theta_t = \|x_t - \mu_t\|_2$", "Localization error"),
             ("covariance_ratio", "beta", "psi", r"$\psi(H_t)$", "Covariance ratio"),
             ("connectivity_covariance", "method", "spectral", r"$\rho_\lambda(H_t) = \lambda_{\max}(H_t^{-1})$",
              "Spectral measure")]
    for stem, panel, name, ylabel, title in specs:
        save_figure(time_figure(groups, keys, panel, name, ylabel, title, constant), folder / stem)
        made.append(stem)
    if any(r.get("pi_hist") is not None for r in rows):
        save_figure(histogram_figure(rows), folder / "histogram_pi")
        made.append("histogram_pi")
    for param in varied:
        if len({r[param] for r in rows}) > 1:
            save_figure(by_parameter_figure(rows, keys, param), folder / f"by_{param}")
            made.append(f"by_{param}")
    return made


def regime_figure(alphas: np.ndarray, sigmas: np.ndarray, ratio: np.ndarray, **kwargs):
    """The regime map (:func:`~netfeat.plotting.figures.plot_regime_map_on_axes`) as a figure."""
    from .figures import plot_regime_map_on_axes

    fig, ax = new_figure(width=7.0, height=4.2)
    plot_regime_map_on_axes(ax, alphas, sigmas, ratio, **kwargs)
    return fig


def _bounds(iv) -> list[float]:
    """``[low, high]`` of an interval as claims.json states it (the one shape, or ``[low, high]``/null of
    older files), NaN where absent."""
    if isinstance(iv, dict):
        iv = [iv.get("low"), iv.get("high")]
    return [np.nan if v is None else float(v) for v in (iv or [None, None])]


def selection_map_figure(cells: list[dict], x: str = "budget", panel: str = "alpha",
                         pairs: Sequence[str] = ("leverage/uniform", "greedy/uniform"),
                         metrics: Sequence[str] = ("mean_theta", "mean_psi")):
    """Paired ratios per cell with their 95% intervals: one panel per (metric, ``panel`` value), ``x`` along.

    ``cells`` are ``claims.json``'s cells (``{"params": {...}, "paired_ratios": {pair: {metric: {ratio,
    interval_95, ...}}}}``, ``interval_95`` the one interval shape ``{n, mean, sd, low, high}`` or, from an older file,
    ``[low, high]`` or null); the dashed line at 1 is no effect, below it the first method is better.
    """
    panels = sorted({c["params"][panel] for c in cells}, key=sort_key)
    xs = sorted({c["params"][x] for c in cells}, key=sort_key)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4.2 * len(panels), 3.4 * len(metrics)), constrained_layout=True)
    axes = fig.subplots(len(metrics), len(panels), squeeze=False)
    names = {"mean_theta": r"mean $\theta$ ratio", "mean_psi": r"mean $\psi$ ratio"}
    for i, metric in enumerate(metrics):
        for j, pv in enumerate(panels):
            ax = axes[i, j]
            for k, pair in enumerate(pairs):
                pts = [(xs.index(c["params"][x]), c["paired_ratios"][pair][metric]) for c in cells
                       if c["params"][panel] == pv and pair in c["paired_ratios"]]
                if not pts:
                    continue
                pos = np.array([p for p, _ in pts]) + (k - (len(pairs) - 1) / 2) * 0.15
                r = np.array([c["ratio"] for _, c in pts])
                iv = np.array([_bounds(c["interval_95"]) for _, c in pts], dtype=float)
                ax.errorbar(pos, r, yerr=[r - iv[:, 0], iv[:, 1] - r], fmt="o", capsize=3, label=pair,
                            color=series_color(k, pair.split("/")[0]))
            ax.axhline(1.0, color="0.4", ls="--", lw=1)
            ax.set_xticks(range(len(xs)), [f"{v:g}" if isinstance(v, float) else str(v) for v in xs])
            ax.set_xlabel(x)
            ax.set_ylabel(names.get(metric, metric))
            ax.set_title(f"{panel} = {pv:g}" if isinstance(pv, float) else f"{panel} = {pv}", fontsize="medium")
            ax.grid(alpha=0.3)
            ax.legend(fontsize="small")
    fig.suptitle("Paired per-seed ratios with 95% intervals (below 1: the first method's error is lower)",
                 fontsize="medium")
    return fig

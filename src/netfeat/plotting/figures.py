"""The case study's figures (paper section VI), drawn from plain arrays.

Each ``plot_*_on_axes(ax, ...)`` draws on a matplotlib ``Axes`` and returns
nothing; :func:`save_figure` writes PNG and PDF.  Numbers come from
:mod:`netfeat.experiments.run`; nothing here computes results.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np

from .bins import HIST_BINS

__all__ = [
    "HIST_BINS",
    "plot_band_on_axes",
    "plot_estimation_error_on_axes",
    "plot_covariance_ratio_on_axes",
    "plot_connectivity_on_axes",
    "plot_histogram_on_axes",
    "plot_selection_time_on_axes",
    "new_figure",
    "save_figure",
]


_COLORS = {"leverage": "C0", "greedy": "C3", "uniform": "C2", "lazy-greedy": "C1", "stochastic-greedy": "C4"}
_BETA_COLORS = ["C0", "C1", "C2", "C3", "C4", "C5", "C6"]


def new_figure(width: float = 6.4, height: float = 4.0, ncols: int = 1):
    """A figure (no pyplot state) and its axes."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), constrained_layout=True)
    axes = fig.subplots(1, ncols, squeeze=False)[0]
    return fig, (axes[0] if ncols == 1 else axes)


def save_figure(fig, path_stem: str | Path) -> list[Path]:
    """Save ``fig`` as ``<stem>.png`` (150 dpi) and ``<stem>.pdf``; returns both paths."""
    stem = Path(path_stem)
    out = []
    for ext in ("png", "pdf"):
        p = stem.with_suffix("." + ext)
        fig.savefig(p, dpi=150)
        out.append(p)
    return out


def plot_band_on_axes(ax, t: np.ndarray, runs: np.ndarray, label: str, color: str | None = None) -> None:
    """Mean over runs (rows of ``runs``, shape (R, T)) with a band of +-1 standard deviation."""
    runs = np.atleast_2d(runs)
    mean = runs.mean(axis=0)
    ax.plot(t, mean, label=label, color=color, lw=1.6)
    if runs.shape[0] > 1:
        sd = runs.std(axis=0, ddof=1)
        ax.fill_between(t, mean - sd, mean + sd, color=color, alpha=0.2, lw=0)


def _methods(ax, t, data: Mapping[str, np.ndarray]) -> None:
    for name, runs in data.items():
        plot_band_on_axes(ax, t, runs, name, _COLORS.get(name))
    ax.legend(title="selection")
    ax.grid(alpha=0.3)
    ax.set_xlabel(r"time step $t$")


def plot_estimation_error_on_axes(ax, t: np.ndarray, theta: Mapping[str, np.ndarray], beta: float) -> None:
    """Fig. estimation_error: ``theta_t = ||x_t - mu_t||`` per method, mean over seeds with a +-1 sd band."""
    _methods(ax, t, theta)
    ax.set_ylabel(r"localization error $\theta_t = \|x_t - \mu_t\|_2$")
    ax.set_title(rf"Multi-agent localization error ($\beta = {beta:g}$)")


def plot_covariance_ratio_on_axes(ax, t: np.ndarray, psi: Mapping[str, np.ndarray], beta: float) -> None:
    """Fig. covariance ratio: ``psi(H_t) = rho_lambda(H_t) / lambda_min(I_N (x) Lambda)`` per method."""
    _methods(ax, t, psi)
    ax.set_ylabel(r"$\psi(H_t) = \rho_\lambda(H_t) / \lambda_{\min}(I_N \otimes \Lambda)$")
    ax.set_title(rf"Covariance ratio ($\beta = {beta:g}$)")


def plot_connectivity_on_axes(ax, t: np.ndarray, spectral: Mapping[float, np.ndarray], method: str,
                              ylabel: str = r"$\rho_\lambda(H_t) = \lambda_{\max}(H_t^{-1})$") -> None:
    """Fig. network_connectivity_vs covariance: the spectral measure over time for each beta."""
    for k, (beta, runs) in enumerate(sorted(spectral.items())):
        plot_band_on_axes(ax, t, runs, rf"$\beta = {beta:g}$", _BETA_COLORS[k % len(_BETA_COLORS)])
    ax.legend(title=f"{method} selection")
    ax.grid(alpha=0.3)
    ax.set_xlabel(r"time step $t$")
    ax.set_ylabel(ylabel)
    ax.set_title("Impact of network connectivity on estimation covariance")


def plot_histogram_on_axes(ax, pi: np.ndarray, beta: float) -> None:
    """Fig. histogram_of_probability: frequencies (summing to 1) of ``pi_f = r_f / n``, bins of 0.001."""
    pi = np.asarray(pi, dtype=float)
    counts, edges = np.histogram(pi, bins=HIST_BINS)
    freq = counts / max(len(pi), 1)  # over all scores: bins beyond 0.06 are not drawn but counted
    ax.bar(edges[:-1], freq, width=np.diff(edges), align="edge", color="C0", edgecolor="C0", alpha=0.8)
    ax.set_xlim(HIST_BINS[0], HIST_BINS[-1])
    ax.set_xlabel(r"leverage score $\pi_f = r_f / n$")
    ax.set_ylabel("frequency")
    title = rf"$\beta = {beta:g}$: mean {pi.mean():.4f}, sd {pi.std():.4f}" if len(pi) else rf"$\beta = {beta:g}$"
    above = float(np.mean(pi > HIST_BINS[-1])) if len(pi) else 0.0
    if above > 0:
        title += f"\n({100 * above:.1f}% above {HIST_BINS[-1]:g})"
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)


def plot_selection_time_on_axes(ax, seconds: Mapping[str, np.ndarray]) -> None:
    """Selection time per step for each method (box plot, milliseconds, log scale)."""
    names = list(seconds)
    data = [np.asarray(seconds[n]).ravel() * 1e3 for n in names]
    ax.boxplot(data, tick_labels=names, showfliers=False)
    ax.set_yscale("log")
    ax.set_ylabel("selection time per step [ms]")
    ax.set_title("Selection time")
    ax.grid(alpha=0.3, axis="y")

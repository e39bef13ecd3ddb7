"""The case study's figures (paper section VI), drawn from plain arrays.

Each ``plot_*_on_axes(ax, ...)`` draws on a matplotlib ``Axes`` and returns
nothing; :func:`new_figure` makes a figure without pyplot state and :func:`save_figure` writes
it as PNG and PDF, atomically.  Numbers come from :mod:`netfeat.experiments`; nothing here
computes results.  :data:`METHOD_COLORS` is the one colour table of every netfeat figure.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal, Mapping

import numpy as np

from ..io import atomic_write
from ..stats import t_half_width
from .bins import HIST_BINS, pi_histogram

__all__ = [
    "METHOD_COLORS",
    "series_color",
    "plot_band_on_axes",
    "plot_estimation_error_on_axes",
    "plot_covariance_ratio_on_axes",
    "plot_connectivity_on_axes",
    "plot_histogram_on_axes",
    "plot_selection_time_on_axes",
    "plot_regime_map_on_axes",
    "new_figure",
    "save_figure",
]


#: The colour of each selection method in every figure (matplotlib's cycle colours).
METHOD_COLORS = {"leverage": "C0", "greedy": "C3", "uniform": "C2", "lazy-greedy": "C1", "stochastic-greedy": "C4"}


def series_color(k: int, method: str | None = None) -> str:
    """The colour of a method (:data:`METHOD_COLORS`), or of the ``k``-th series when ``method`` is None."""
    if method is not None and method in METHOD_COLORS:
        return METHOD_COLORS[method]
    return f"C{k % 10}"


def new_figure(width: float = 6.4, height: float = 4.0, ncols: int = 1) -> tuple[Any, Any]:
    """A figure (no pyplot state) and its axes."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), constrained_layout=True)
    axes = fig.subplots(1, ncols, squeeze=False)[0]
    return fig, (axes[0] if ncols == 1 else axes)


def save_figure(fig, path_stem: str | Path, formats: tuple[str, ...] = ("png", "pdf"), dpi: int = 150) -> list[Path]:
    """Save ``fig`` as ``<stem>.png`` (``dpi``) and ``<stem>.pdf``, each atomically; returns the paths.

    Each file is written to a temporary file beside it and renamed, so an interrupted save
    leaves the previous file whole.
    """
    stem = Path(path_stem)
    out = []
    for ext in formats:
        p = stem.with_name(stem.name + "." + ext)
        atomic_write(p, lambda fh, ext=ext: fig.savefig(fh, format=ext, dpi=dpi))
        out.append(p)
    return out


def plot_band_on_axes(ax, t: np.ndarray, runs: np.ndarray, label: str, color: str | None = None,
                      band: Literal["sd", "ci95"] = "sd") -> None:
    """Mean over runs (rows of ``runs``, shape (R, T)) with a band across runs.

    ``band = "sd"``: +-1 sample standard deviation; ``"ci95"``: the 95% Student-t confidence
    interval of the mean, ``+- t_{0.975, R-1} sd / sqrt(R)``.  No band for one run.
    """
    runs = np.atleast_2d(runs)
    mean = runs.mean(axis=0)
    ax.plot(t, mean, label=label, color=color, lw=1.6)
    R = runs.shape[0]
    if R > 1:
        half = runs.std(axis=0, ddof=1)
        if band == "ci95":
            half = t_half_width(half, R, 0.95)
        ax.fill_between(t, mean - half, mean + half, color=color, alpha=0.2, lw=0)


def _methods(ax, t, data: Mapping[str, np.ndarray]) -> None:
    for name, runs in data.items():
        plot_band_on_axes(ax, t, runs, name, series_color(0, name))
    ax.legend(title="selection")
    ax.grid(alpha=0.3)
    ax.set_xlabel(r"time step $t$")


def plot_estimation_error_on_axes(ax, t: np.ndarray, theta: Mapping[str, np.ndarray], beta: float) -> None:
    """Figure estimation_error: ``theta_t = ||x_t - mu_t||`` per method, mean over seeds with a +-1 sd band."""
    _methods(ax, t, theta)
    ax.set_ylabel(r"localization error $\theta_t = \|x_t - \mu_t\|_2$")
    ax.set_title(rf"Multi-agent localization error ($\beta = {beta:g}$)")


def plot_covariance_ratio_on_axes(ax, t: np.ndarray, psi: Mapping[str, np.ndarray], beta: float) -> None:
    """Figure covariance ratio: ``psi(H_t) = rho_lambda(H_t) / lambda_min(I_N (x) Lambda)`` per method."""
    _methods(ax, t, psi)
    ax.set_ylabel(r"$\psi(H_t) = \rho_\lambda(H_t) / \lambda_{\min}(I_N \otimes \Lambda)$")
    ax.set_title(rf"Covariance ratio ($\beta = {beta:g}$)")


def plot_connectivity_on_axes(ax, t: np.ndarray, spectral: Mapping[float, np.ndarray], method: str,
                              ylabel: str = r"$\rho_\lambda(H_t) = \lambda_{\max}(H_t^{-1})$") -> None:
    """Figure network_connectivity_vs covariance: the spectral measure over time for each beta."""
    for k, (beta, runs) in enumerate(sorted(spectral.items())):
        plot_band_on_axes(ax, t, runs, rf"$\beta = {beta:g}$", series_color(k))
    ax.legend(title=f"{method} selection")
    ax.grid(alpha=0.3)
    ax.set_xlabel(r"time step $t$")
    ax.set_ylabel(ylabel)
    ax.set_title("Impact of network connectivity on estimation covariance")


def plot_histogram_on_axes(ax, pi: np.ndarray | None, beta: float, counts: np.ndarray | None = None,
                           extra: Mapping[str, np.ndarray] | None = None, paper: Any = None) -> None:
    """Figure histogram_of_probability: frequencies (summing to 1) of ``pi_f = r_f / n``, bins of 0.001.

    Give the scores ``pi`` or their ``counts`` (:func:`~netfeat.plotting.bins.pi_histogram`,
    the count beyond the last bin last).  Scores beyond the last bin (0.06) count in the
    frequencies but are not drawn; the title says how many there are.  ``extra`` maps labels
    to other series of frequencies on the same bins (60 values each), drawn as outlines.  ``paper``
    (a :class:`netfeat.data.PaperHistogram`) is the paper's panel at this beta, drawn as a black
    outline on the same bins, with its mean and std in the title.
    """
    if counts is None:
        pi = np.asarray(pi, dtype=float)
        counts = pi_histogram(pi)
    counts = np.asarray(counts, dtype=float)
    total = counts.sum()
    freq = counts[:-1] / max(total, 1.0)
    edges = HIST_BINS
    ax.bar(edges[:-1], freq, width=np.diff(edges), align="edge", color="C0", edgecolor="C0", alpha=0.8,
           label="netfeat" if paper is not None else None)
    if paper is not None:
        ax.stairs(paper.frequency, paper.edges, color="k", lw=1.0, label="paper")
    for k, (label, series) in enumerate((extra or {}).items()):
        ax.stairs(np.asarray(series, dtype=float), edges, label=label, color=series_color(k + 1), lw=1.2)
    if extra or paper is not None:
        ax.legend(fontsize="small")
    ax.set_xlim(edges[0], edges[-1])
    ax.set_xlabel(r"leverage score $\pi_f = r_f / n$")
    ax.set_ylabel("frequency")
    if pi is not None and len(pi):
        title = rf"$\beta = {beta:g}$: mean {pi.mean():.4f}, sd {pi.std():.4f}"
    elif total:  # from counts alone the mean is unknown (the scores beyond the last bin have no value)
        title = rf"$\beta = {beta:g}$: {int(total)} scores"
    else:
        title = rf"$\beta = {beta:g}$"
    if paper is not None:
        title += f"\n(paper: mean {paper.mean:.4f}, sd {paper.std:.4f})"
    if counts[-1] > 0:
        title += f"\n({100 * counts[-1] / total:.1f}% above {edges[-1]:g})"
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


def plot_regime_map_on_axes(ax, alphas: np.ndarray, sigmas: np.ndarray, ratio: np.ndarray,
                            mark: tuple[float, float] | None = None, betas: tuple[float, float] = (0.0, 5.0),
                            paper_ratio: float | None = None) -> None:
    """Where Theorem 3's effect lives: the spread ratio ``std(pi | beta_hi) / std(pi | beta_lo)`` over a grid.

    ``ratio`` is (len(sigmas), len(alphas)) (NaN where a cell has no trials); columns are the link
    strengths ``alpha``, rows the bearing noises ``sigma_vision``.  ``mark`` = (alpha, sigma) outlines a
    cell (the default scene); ``paper_ratio`` is named in the colour bar.
    """
    ratio = np.asarray(ratio, dtype=float)
    im = ax.imshow(ratio, origin="lower", aspect="auto", cmap="viridis",
                   vmin=1.0, vmax=max(np.nanmax(ratio) if np.isfinite(ratio).any() else 1.0, 1.5))
    for i in range(ratio.shape[0]):
        for j in range(ratio.shape[1]):
            if np.isfinite(ratio[i, j]):
                light = ratio[i, j] < 0.5 * (1.0 + im.get_clim()[1])
                ax.text(j, i, f"{ratio[i, j]:.2f}", ha="center", va="center", fontsize=8,
                        color="w" if light else "k")
    ax.set_xticks(np.arange(len(alphas)), [f"{a:g}" for a in alphas])
    ax.set_yticks(np.arange(len(sigmas)), [f"{s:g}" for s in sigmas])
    ax.set_xlabel(r"link information $\alpha$ (a link's std at zero distance is $\alpha^{-1/2}$)")
    ax.set_ylabel(r"bearing noise $\sigma_{\mathrm{vision}}$")
    if mark is not None:
        a, s = mark
        ja = np.flatnonzero(np.isclose(alphas, a))
        js = np.flatnonzero(np.isclose(sigmas, s))
        if ja.size and js.size:
            ax.add_patch(_rectangle((ja[0] - 0.5, js[0] - 0.5), 1.0, 1.0))
            ax.text(ja[0], js[0] + 0.38, "default", ha="center", va="center", fontsize=7, color="r")
    label = rf"spread ratio std($\pi$ | $\beta$={betas[1]:g}) / std($\pi$ | $\beta$={betas[0]:g})"
    if paper_ratio is not None:
        label += f"\n(paper: {paper_ratio:.2f})"
    ax.figure.colorbar(im, ax=ax, label=label)
    ax.set_title("Theorem 3's effect needs the network to rival the features")


def _rectangle(xy, w, h):
    from matplotlib.patches import Rectangle

    return Rectangle(xy, w, h, fill=False, edgecolor="r", lw=2.0)

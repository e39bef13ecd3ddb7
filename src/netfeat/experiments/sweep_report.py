"""``netfeat sweep --report DIR``: a sweep's table aggregated across seeds, as tables and figures.

Trials are grouped by ``method``, ``beta`` and every other parameter the sweep's grid varies;
the seeds of a group are its samples.  For each group and metric the summary gives the number of
seeds ``n``, the mean, the sample standard deviation (ddof 1) and the 95% confidence interval of
the mean, ``mean +- t_{0.975, n-1} s / sqrt(n)`` (Student t; empty for ``n = 1``).

Written into ``DIR`` (each file atomically: a temporary file renamed over the target, so a
report interrupted halfway leaves the previous files whole):

* ``summary.csv``: one row per group and metric (group columns, ``metric``, ``n``, ``mean``,
  ``std``, ``ci95_low``, ``ci95_high``), in a fixed order;
* ``figures/``: the case study's figures with 95% confidence bands across seeds
  (``estimation_error``, ``covariance_ratio``, ``connectivity_covariance``, ``histogram_pi``
  when leverage trials are present) and one ``by_<parameter>`` figure per varied parameter
  (mean with 95% CI of mean theta, psi and spectral measure), PNG and PDF;
* ``summary.md``: the tables, the failed trials and links to the figures (written last).

Only trials with status ``ok`` enter the aggregates; failed ones are listed.
"""

from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from scipy import stats

from ..io import atomic_write
from .sweep import METRICS, PI_BINS, TIMING_METRICS, ResultsTable

__all__ = ["write_report", "summarize_rows", "group_keys", "mean_ci", "SweepReport", "regime_map", "RegimeMap"]

#: Metrics shown in summary.md (summary.csv has all of METRICS and TIMING_METRICS).
MD_METRICS = ("mean_theta", "final_theta", "mean_psi", "mean_spectral", "nees_mean", "pi_std", "selection_ms")

_COLORS = {"leverage": "C0", "greedy": "C3", "uniform": "C2", "lazy-greedy": "C1", "stochastic-greedy": "C4"}


def mean_ci(values: Sequence[float], level: float = 0.95) -> tuple[int, float, float, float, float]:
    """``(n, mean, std, low, high)``: the Student-t ``level`` interval of the mean (NaN for n < 2).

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


def group_keys(config: dict[str, Any]) -> list[str]:
    """``method``, ``beta`` and the other parameters the sweep's grid varies (seed excluded)."""
    return ["method", "beta"] + [k for k in config.get("grid", {}) if k not in ("method", "beta")]


def _sort_key(value: Any):
    return (0, value, "") if isinstance(value, (int, float)) and not isinstance(value, bool) else (1, 0, str(value))


def _groups(rows: list[dict], keys: list[str]) -> dict[tuple, list[dict]]:
    out: dict[tuple, list[dict]] = {}
    for r in rows:
        out.setdefault(tuple(r[k] for k in keys), []).append(r)
    return {g: sorted(out[g], key=lambda r: r["seed"]) for g in sorted(out, key=lambda g: tuple(map(_sort_key, g)))}


def summarize_rows(rows: list[dict], keys: list[str]) -> list[dict[str, Any]]:
    """One record per group and metric: the group's values, ``metric``, n, mean, std, CI bounds."""
    out = []
    for g, members in _groups(rows, keys).items():
        for metric in METRICS + TIMING_METRICS:
            n, mean, sd, lo, hi = mean_ci([r[metric] for r in members])
            if n == 0:
                continue
            out.append({**dict(zip(keys, g)), "metric": metric, "n": n, "mean": mean, "std": sd,
                        "ci95_low": lo, "ci95_high": hi})
    return out


def _fmt(x: float) -> str:
    return "" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.6g}"


def _csv(summary: list[dict], keys: list[str]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    cols = keys + ["metric", "n", "mean", "std", "ci95_low", "ci95_high"]
    w.writerow(cols)
    for rec in summary:
        w.writerow([rec[c] if c in keys or c in ("metric", "n") else repr(float(rec[c])) for c in cols])
    return buf.getvalue()


def _md(table: ResultsTable, rows: list[dict], failed: list[dict], summary: list[dict], keys: list[str],
        figures: list[str]) -> str:
    meta = table.meta
    versions = sorted({r["netfeat_version"] for r in rows + failed})
    lines = [
        "# Sweep report", "",
        f"Table `{table.path}`: {len(rows)} trials ok, {len(failed)} failed "
        f"(config hash `{meta['config_hash'][:12]}`, netfeat {', '.join(versions) or '-'}).",
        "Groups: " + ", ".join(f"`{k}`" for k in keys) + "; the seeds of a group are its samples. "
        "95% CI: mean +- t(0.975, n-1) sd / sqrt(n).", "",
    ]
    for metric in MD_METRICS:
        recs = [r for r in summary if r["metric"] == metric]
        if not recs:
            continue
        lines += [f"## {metric}", "", "| " + " | ".join(keys) + " | n | mean | std | 95% CI |",
                  "|" + "---|" * (len(keys) + 4)]
        for r in recs:
            ci = f"[{_fmt(r['ci95_low'])}, {_fmt(r['ci95_high'])}]" if r["n"] > 1 else ""
            lines.append("| " + " | ".join(str(r[k]) for k in keys) + f" | {r['n']} | {_fmt(r['mean'])} | "
                         f"{_fmt(r['std'])} | {ci} |")
        lines.append("")
    if failed:
        lines += ["## Failed trials", "", "| trial | " + " | ".join(keys) + " | seed | error |",
                  "|" + "---|" * (len(keys) + 3)]
        for r in failed:
            err = (r["error"] or "").replace("|", "\\|")
            lines.append(f"| `{r['trial_id']}` | " + " | ".join(str(r[k]) for k in keys) + f" | {r['seed']} | {err} |")
        lines.append("")
    if figures:
        lines += ["## Figures", ""] + [f"![{f}](figures/{f}.png)" for f in figures] + [""]
    return "\n".join(lines)


# --------------------------------------------------------------------------- figures


def plot_ci_band_on_axes(ax, t: np.ndarray, runs: np.ndarray, label: str, color: str | None = None) -> None:
    """Mean over runs (rows of ``runs``, (R, T)) with its 95% Student-t confidence band across runs."""
    runs = np.atleast_2d(runs)
    mean = runs.mean(axis=0)
    ax.plot(t, mean, label=label, color=color, lw=1.6)
    R = runs.shape[0]
    if R > 1:
        half = stats.t.ppf(0.975, R - 1) * runs.std(axis=0, ddof=1) / np.sqrt(R)
        ax.fill_between(t, mean - half, mean + half, color=color, alpha=0.2, lw=0)


def _label(keys: list[str], g: tuple, drop: Sequence[str]) -> str:
    parts = [str(v) if k == "method" else f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
             for k, v in zip(keys, g) if k not in drop]
    return ", ".join(parts) or "all"


def _stack(members: list[dict], name: str) -> np.ndarray:
    series = [r["series"][name] for r in members if r.get("series")]
    T = min(len(s) for s in series)
    return np.array([s[:T] for s in series])


def _save(fig, folder: Path, stem: str) -> None:
    for ext in ("png", "pdf"):
        atomic_write(folder / f"{stem}.{ext}", lambda fh, ext=ext: fig.savefig(fh, format=ext, dpi=150))


def _time_figure(groups, keys, panel_key: str, name: str, ylabel: str, title: str, constant: Sequence[str] = ()):
    from ..plotting.figures import new_figure

    panels = sorted({g[keys.index(panel_key)] for g in groups}, key=_sort_key)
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
            color = _COLORS.get(method, f"C{k % 10}") if shown == ["method"] else f"C{k % 10}"
            plot_ci_band_on_axes(ax, np.arange(runs.shape[1]), runs, _label(keys, g, [panel_key, *constant]), color)
            k += 1
        ax.set_xlabel(r"time step $t$")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize="small")
        pv_s = f"{pv:g}" if isinstance(pv, float) else str(pv)
        ax.set_title(f"{title} ({panel_key} = {pv_s})", fontsize="medium")
    return fig


def _histogram_figure(rows: list[dict]):
    from ..plotting.figures import new_figure

    by_beta: dict[float, np.ndarray] = {}
    for r in rows:
        if r.get("pi_hist") is not None:
            by_beta[r["beta"]] = by_beta.get(r["beta"], 0) + np.asarray(r["pi_hist"], dtype=float)
    betas = sorted(by_beta)
    fig, axes = new_figure(width=3.2 * len(betas), height=3.2, ncols=len(betas))
    axes = np.atleast_1d(axes)
    for ax, b in zip(axes, betas):
        counts = by_beta[b]
        freq = counts / max(counts.sum(), 1.0)
        centres = 0.5 * (PI_BINS[:-1] + PI_BINS[1:])
        ax.bar(PI_BINS[:-1], freq, width=np.diff(PI_BINS), align="edge", color="C0", alpha=0.8)
        ax.set_xlim(PI_BINS[0], PI_BINS[-1])
        ax.set_xlabel(r"leverage score $\pi_f = r_f / n$")
        ax.set_ylabel("frequency")
        ax.set_title(rf"$\beta = {b:g}$: mean {float(freq @ centres):.4f}", fontsize="medium")
        ax.grid(alpha=0.3)
    return fig


def _by_parameter_figure(rows: list[dict], keys: list[str], param: str):
    from ..plotting.figures import new_figure

    values = sorted({r[param] for r in rows}, key=_sort_key)
    x = np.arange(len(values), dtype=float)
    others = [k for k in keys if k != param]
    lines = _groups(rows, others) if others else {(): rows}
    metrics = [("mean_theta", r"mean $\theta_t$"), ("mean_psi", r"mean $\psi(H_t)$"),
               ("mean_spectral", r"mean $\rho_\lambda(H_t)$")]
    fig, axes = new_figure(width=12.0, height=3.8, ncols=len(metrics))
    width = 0.8 / max(len(lines), 1)
    for ax, (metric, ylabel) in zip(axes, metrics):
        for k, (g, members) in enumerate(lines.items()):
            cis = [mean_ci([r[metric] for r in members if r[param] == v]) for v in values]
            mean = np.array([c[1] for c in cis])
            err = np.array([[c[1] - c[3], c[4] - c[1]] for c in cis]).T
            err = np.nan_to_num(err)
            label = _label(others, g, []) if others else param
            color = _COLORS.get(g[0], f"C{k % 10}") if others == ["method"] else f"C{k % 10}"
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


@dataclass(frozen=True)
class RegimeMap:
    """Spread ratio of the leverage scores over an (alpha, sigma_vision) grid (see :func:`regime_map`)."""

    alphas: np.ndarray
    sigmas: np.ndarray
    betas: tuple[float, float]
    ratio: np.ndarray  # (len(sigmas), len(alphas)); NaN where a cell lacks trials at either beta


def regime_map(rows: list[dict]) -> RegimeMap | None:
    """``std(pi | beta_hi) / std(pi | beta_lo)`` per (alpha, sigma_vision), the stds averaged over seeds.

    ``beta_lo``/``beta_hi`` are the smallest and largest beta among the leverage trials.  None unless the
    rows vary alpha, sigma_vision and beta with leverage scores recorded (``examples/regime.toml``).
    """
    lev = [r for r in rows if r.get("pi_std") is not None]
    alphas = np.array(sorted({float(r["alpha"]) for r in lev}))
    sigmas = np.array(sorted({float(r["sigma_vision"]) for r in lev}))
    betas = sorted({float(r["beta"]) for r in lev})
    if len(alphas) < 2 or len(sigmas) < 2 or len(betas) < 2:
        return None
    lo, hi = betas[0], betas[-1]
    ratio = np.full((len(sigmas), len(alphas)), np.nan)
    for i, s in enumerate(sigmas):
        for j, a in enumerate(alphas):
            cell = [r for r in lev if float(r["alpha"]) == a and float(r["sigma_vision"]) == s]
            std_lo = [r["pi_std"] for r in cell if float(r["beta"]) == lo]
            std_hi = [r["pi_std"] for r in cell if float(r["beta"]) == hi]
            if std_lo and std_hi:
                ratio[i, j] = float(np.mean(std_hi) / np.mean(std_lo))
    return RegimeMap(alphas, sigmas, (lo, hi), ratio)


def _regime_figure(rm: RegimeMap):
    from ..data import paper_histograms
    from ..plotting.figures import new_figure, plot_regime_map_on_axes
    from ..scenarios.paper import PaperScenario

    default = PaperScenario()
    paper = paper_histograms()
    paper_ratio = paper[rm.betas[1]].std / paper[rm.betas[0]].std if set(rm.betas) <= set(paper) else None
    fig, ax = new_figure(width=7.0, height=4.2)
    plot_regime_map_on_axes(ax, rm.alphas, rm.sigmas, rm.ratio, mark=(default.alpha, default.sigma_vision),
                            betas=rm.betas, paper_ratio=paper_ratio)
    return fig


def _figures(folder: Path, rows: list[dict], keys: list[str], varied: list[str]) -> list[str]:
    made = []
    groups = _groups(rows, keys)
    if not groups:
        return made
    # Parameters with one value among the ok trials only lengthen the legends.
    constant = [k for k in keys if k != "method" and len({r[k] for r in rows}) == 1]
    specs = [("estimation_error", "beta", "theta", r"$\theta_t = \|x_t - \mu_t\|_2$", "Localization error"),
             ("covariance_ratio", "beta", "psi", r"$\psi(H_t)$", "Covariance ratio"),
             ("connectivity_covariance", "method", "spectral", r"$\rho_\lambda(H_t) = \lambda_{\max}(H_t^{-1})$",
              "Spectral measure")]
    for stem, panel, name, ylabel, title in specs:
        _save(_time_figure(groups, keys, panel, name, ylabel, title, constant), folder, stem)
        made.append(stem)
    if any(r.get("pi_hist") is not None for r in rows):
        _save(_histogram_figure(rows), folder, "histogram_pi")
        made.append("histogram_pi")
    rm = regime_map(rows)
    if rm is not None:
        _save(_regime_figure(rm), folder, "regime_map")
        made.append("regime_map")
    for param in varied:
        if len({r[param] for r in rows}) > 1:
            _save(_by_parameter_figure(rows, keys, param), folder, f"by_{param}")
            made.append(f"by_{param}")
    return made


class SweepReport:
    """Where :func:`write_report` wrote and what it aggregated."""

    def __init__(self, folder: Path, summary: list[dict], ok: int, failed: int, figures: list[str]):
        self.folder, self.summary, self.ok, self.failed, self.figures = folder, summary, ok, failed, figures

    def __repr__(self) -> str:
        return f"SweepReport({self.folder}, ok={self.ok}, failed={self.failed}, figures={len(self.figures)})"


def write_report(folder: str | os.PathLike, figures: bool = True) -> SweepReport:
    """Aggregate ``folder/results.sqlite`` into summary.csv, summary.md and figures/ (see module docstring)."""
    folder = Path(folder)
    with ResultsTable(folder) as table:
        config = table.config()
        rows = table.rows("ok")
        failed = table.rows("failed")
        keys = group_keys(config)
        varied = [k for k in keys if k in config.get("grid", {})]
        summary = summarize_rows(rows, keys)
        atomic_write(folder / "summary.csv", lambda fh: fh.write(_csv(summary, keys)), mode="w")
        made: list[str] = []
        if figures and rows:
            fig_dir = folder / "figures"
            fig_dir.mkdir(exist_ok=True)
            made = _figures(fig_dir, rows, keys, varied)
        text = _md(table, rows, failed, summary, keys, made)
        atomic_write(folder / "summary.md", lambda fh: fh.write(text), mode="w")
    return SweepReport(folder, summary, len(rows), len(failed), made)

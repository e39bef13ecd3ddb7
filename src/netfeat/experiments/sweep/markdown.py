"""The sweep's markdown: ``summary.md`` of a :class:`~netfeat.experiments.sweep.report.SweepReport` and ``claims.md`` of its claims.

Pure text from typed results; :mod:`~netfeat.experiments.sweep.writer` writes it.
"""

from __future__ import annotations

import math
from typing import Any

from .claims import SweepClaims
from .report import SweepReport

__all__ = ["summary_markdown", "claims_markdown", "MD_METRICS"]

#: Metrics shown in summary.md (summary.csv has all of METRICS and TIMING_METRICS).
MD_METRICS = ("mean_theta", "final_theta", "mean_psi", "mean_spectral", "nees_mean", "pi_std", "selection_ms")


def _fmt(x: float) -> str:
    return "" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.6g}"


def summary_markdown(report: SweepReport) -> str:
    """``summary.md``: the tables per metric, the failed trials and the figures' links."""
    meta, rows, failed, summary = report.meta, report.rows, report.failed_rows, report.summary
    keys, figures = report.keys, report.figures
    versions = sorted({r["netfeat_version"] for r in rows + failed})
    lines = [
        "# Sweep report", "",
        f"Table `{report.table_path}`: {len(rows)} trials ok, {len(failed)} failed "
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


def _value(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def claims_markdown(claims: SweepClaims, figure: str | None = None) -> str:
    """``claims.md``: one table row per cell, pair and metric, with the rule and (optionally) a figure."""
    cells = claims.cells
    keys = list(cells[0].params)
    lines = ["# Paired claims of the sweep", "", f"Rule: {claims.rule}.", "",
             "| " + " | ".join(keys) + " | pair | metric | ratio | 95% interval | seeds | verdict |",
             "|" + "---|" * (len(keys) + 6)]
    counts = {"supported": 0, "contradicted": 0, "not shown": 0}
    for cell in cells:
        head = "| " + " | ".join(_value(cell.params[k]) for k in keys)
        for pair, row in cell.paired_ratios.items():
            for metric, c in row.items():
                iv = c.interval_95
                ci = "-" if iv is None else f"[{iv[0]:.3f}, {iv[1]:.3f}]"
                counts[c.verdict] += 1
                lines.append(f"{head} | {pair} | {metric} | {c.ratio:.3f} | {ci} | {c.seeds} | {c.verdict} |")
    lines += ["", "Verdicts: " + ", ".join(f"{n} {v}" for v, n in counts.items()) + ".", ""]
    if figure:
        lines += [f"![{figure}](figures/{figure}.png)", ""]
    return "\n".join(lines)

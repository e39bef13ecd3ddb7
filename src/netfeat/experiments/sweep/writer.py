"""The sweep report's folder: ``summary.csv``, ``figures/``, ``claims.json``, ``claims.md`` and ``summary.md``.

Writes what :func:`~netfeat.experiments.sweep.report.sweep_report` computed (the text is :mod:`~netfeat.experiments.sweep.markdown`'s), all at once (see
:func:`write_sweep_report`).
"""

from __future__ import annotations

import csv
import dataclasses
import os
from io import StringIO  # the standard library's, not netfeat.io
from pathlib import Path

from ...io import atomic_write
from .claims import claims_json, sweep_claims
from .markdown import claims_markdown, summary_markdown
from .report import RegimeMap, SweepReport, sweep_report

__all__ = ["write_sweep_report", "write_report"]

def _csv(summary: list[dict], keys: list[str]) -> str:
    buf = StringIO()
    w = csv.writer(buf, lineterminator="\n")
    cols = keys + ["metric", "n", "mean", "std", "ci95_low", "ci95_high"]
    w.writerow(cols)
    for rec in summary:
        w.writerow([rec[c] if c in keys or c in ("metric", "n") else repr(float(rec[c])) for c in cols])
    return buf.getvalue()


def _regime_figure(folder: Path, rm: RegimeMap) -> str:
    from ...data import paper_histograms
    from ...plotting.figures import save_figure
    from ...plotting.sweep import regime_figure
    from ...scenarios.paper import PaperScenario

    default = PaperScenario()
    paper = paper_histograms()
    paper_ratio = paper[rm.betas[1]].std / paper[rm.betas[0]].std if set(rm.betas) <= set(paper) else None
    save_figure(regime_figure(rm.alphas, rm.sigmas, rm.ratio, mark=(default.alpha, default.sigma_vision),
                              betas=rm.betas, paper_ratio=paper_ratio), folder / "regime_map")
    return "regime_map"


def write_sweep_report(report: SweepReport, figures: bool = True) -> SweepReport:
    """Write summary.csv, the figures (unless ``figures`` is false) and summary.md into ``report.folder``.

    All at once: everything is written into a staging folder inside it and moved into place when
    complete, ``summary.md`` last (:class:`netfeat._outputs.StagedOutputs`; ``figures/`` is
    replaced whole), so an interrupted report leaves the previous one as it was.
    """
    from ..._outputs import StagedOutputs

    with StagedOutputs(report.folder, what="--report folder", lock_name=".report.lock") as out:
        report = _write_into(out.stage, report, figures)
        out.commit(last=["summary.md"])
    return report


def _write_into(folder: Path, report: SweepReport, figures: bool) -> SweepReport:
    """The files of :func:`write_sweep_report`, written into ``folder`` (the stage)."""
    from ...plotting.sweep import sweep_figures

    atomic_write(folder / "summary.csv", lambda fh: fh.write(_csv(report.summary, report.keys)), mode="w")
    made: list[str] = []
    if figures and report.rows:
        fig_dir = folder / "figures"
        fig_dir.mkdir(exist_ok=True)
        made = sweep_figures(fig_dir, report.rows, report.keys, report.varied)
        if report.regime is not None:
            made.append(_regime_figure(fig_dir, report.regime))
    claims = sweep_claims(report.rows, report.keys)
    if claims is not None:
        figure = None
        if figures and {"budget", "alpha"} <= set(report.varied):
            from ...plotting.figures import save_figure
            from ...plotting.sweep import selection_map_figure

            save_figure(selection_map_figure(claims.to_dict()["cells"]), folder / "figures" / "selection_map")
            made.append(figure := "selection_map")
        atomic_write(folder / "claims.json", lambda fh: fh.write(claims_json(claims)), mode="w")
        atomic_write(folder / "claims.md", lambda fh: fh.write(claims_markdown(claims, figure)), mode="w")
    report = dataclasses.replace(report, figures=made)
    text = summary_markdown(report)
    atomic_write(folder / "summary.md", lambda fh: fh.write(text), mode="w")
    return report


def write_report(folder: str | os.PathLike, figures: bool = True, skip_bad: bool = False) -> SweepReport:
    """:func:`sweep_report` of ``folder``, then :func:`write_sweep_report`.

    Parameters
    ----------
    folder : str or os.PathLike
        The sweep's out folder.
    figures : bool
        Draw the figures.
    skip_bad : bool
        Leave unreadable rows out instead of refusing.

    Returns
    -------
    SweepReport
        The report, with the figures drawn.
    """
    return write_sweep_report(sweep_report(folder, skip_bad=skip_bad), figures)

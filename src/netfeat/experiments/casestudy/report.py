"""Figures, trajectories, 3-D view and ``report.md`` of a case-study run (writes only; the text is :mod:`~netfeat.experiments.casestudy.markdown`'s)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ...data import paper_histograms
from ...plotting import figures as F
from ...simulation.results import TrialResult
from .config import RunConfig
from .markdown import decentral_section, report_markdown
from .results import CaseStudy, group_results

__all__ = ["write_artifacts"]


def _runs(results: list[TrialResult], method: str, beta: float, attr: str) -> np.ndarray:
    return np.array([getattr(r, attr) for r in group_results(results, method, beta)])


def _figures(folder: Path, config: RunConfig, results: list[TrialResult]) -> None:
    beta0 = float(config.scenario.beta)
    t = np.arange(config.scenario.steps + 1)
    theta = {m: _runs(results, m, beta0, "theta") for m in config.methods}
    psi = {m: _runs(results, m, beta0, "psi") for m in config.methods}
    fig, ax = F.new_figure()
    F.plot_estimation_error_on_axes(ax, t, theta, beta0)
    F.save_figure(fig, folder / "estimation_error")
    fig, ax = F.new_figure()
    F.plot_covariance_ratio_on_axes(ax, t, psi, beta0)
    F.save_figure(fig, folder / "covariance_ratio")
    cm = config.connectivity_method
    betas = sorted(float(b) for b in config.betas)
    fig, ax = F.new_figure()
    F.plot_connectivity_on_axes(ax, t, {b: _runs(results, cm, b, "spectral") for b in betas}, cm)
    F.save_figure(fig, folder / "connectivity_covariance")
    paper = paper_histograms()
    fig, axes = F.new_figure(width=3.2 * len(betas), height=3.4, ncols=len(betas))
    axes = np.atleast_1d(axes)
    for ax, b in zip(axes, betas):
        pis = [np.concatenate(r.pi) for r in group_results(results, cm, b) if r.pi]
        F.plot_histogram_on_axes(ax, np.concatenate(pis) if pis else np.zeros(0), b, paper=paper.get(b))
    F.save_figure(fig, folder / "histogram_pi")
    fig, ax = F.new_figure()
    F.plot_selection_time_on_axes(ax, {m: _runs(results, m, beta0, "selection_seconds") for m in config.methods})
    F.save_figure(fig, folder / "selection_time")


def _trajectories(folder: Path, config: RunConfig, results: list[TrialResult]) -> dict[str, Any]:
    from ...simulation.trajectories import write_team_trajectories

    beta0 = float(config.scenario.beta)
    seed = config.scenario.seed
    first = [r for r in results if r.scenario.seed == seed and float(r.scenario.beta) == beta0 and r.scenario.method in config.methods]
    if not first:
        return {}
    t = np.arange(config.scenario.steps + 1, dtype=float)
    paths = write_team_trajectories(folder / "trajectories", t, {r.scenario.method: r.truth for r in first},
                                    {r.scenario.method: r.estimate for r in first})
    return {"seed": seed, "files": sum(len(v) for v in paths.values())}


def _scene_view(folder: Path, study: CaseStudy) -> dict[str, Any]:
    """3-D view of the planning step in the middle of the first leverage trial (``study.scene``)."""
    from ...plotting.scene3d import scene_html, scene_png

    shot = study.scene
    if shot is None or shot.problem.m == 0:
        return {}
    beta0 = float(study.config.scenario.beta)
    seed = study.config.scenario.seed
    run = next((r for r in group_results(study.results, "leverage", beta0) if r.scenario.seed == seed), None)
    scene = shot.problem.scene or {}
    positions = run.truth if run is not None else scene["positions"]
    estimated = run.estimate if run is not None else None
    title = f"Step {shot.step}: candidates coloured by pi_f = r_f / n, {len(shot.picks)} leverage picks marked"
    lm = scene["landmarks"]
    scene_png(folder / "scene.png", positions, lm, shot.pi, shot.picks, estimated=estimated, title=title,
              score_label="pi_f")
    scene_html(folder / "scene.html", positions, lm, shot.pi, shot.picks, estimated=estimated, title=title,
               score_label="pi_f")
    return {"step": shot.step, "png": "scene.png", "html": "scene.html"}


def write_artifacts(folder: Path, study: CaseStudy) -> None:
    """Figures, trajectories, scene view and ``report.md`` of a computed run into ``folder``."""
    config, results = study.config, study.results
    _figures(folder, config, results)
    extras = {"trajectories": _trajectories(folder, config, results), "scene": _scene_view(folder, study)}
    text = report_markdown(config, study.summary, study.timing, extras) + "\n"
    if study.decentral is not None:  # error against hops, bytes against N
        from ...plotting.decentralized import decentral_figure

        merit = study.decentral
        F.save_figure(decentral_figure(merit.errors, merit.costs), folder / "decentral")
        bm = study.summary.by_method["decentralized-leverage"]
        text += "\n" + "\n".join(decentral_section(config.scenario, bm.messages, merit))
    (folder / "report.md").write_text(text)

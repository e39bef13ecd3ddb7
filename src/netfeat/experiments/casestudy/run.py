"""``netfeat run``: all trials of the case study (:func:`run_case_study`), then its folder (:func:`write_run`).

:func:`run_case_study` computes a :class:`CaseStudy` (the trials, their
:class:`~netfeat.experiments.casestudy.results.RunSummary` and timings) and writes nothing;
:func:`write_run` writes it.

The output folder ``<out>/run-NNN`` is claimed before the trials run, as ``<out>/.run-NNN.partial``
(an exclusive mkdir: two runs never take one number), and renamed when everything is written, so
an interrupted run leaves nothing that looks complete and never touches an earlier run.  It holds:

* ``summary.json`` (:class:`~netfeat.experiments.casestudy.results.RunSummary`, with its ``schema_version``): per method (at the comparison beta) and per beta (connectivity
  method): mean and final theta, mean psi, spectral measure, histogram mean/std of pi,
  NEES and its 95% interval, the claims' verdicts.  Deterministic: the same config gives
  byte-identical files.
* ``timing.json``: selection, build and filter times per step, and the elapsed time; with
  ``run.worlds``, ``estimators``: the estimator's ms per step per ``"world/estimator"``
  (timings differ between runs, so they are kept out of ``summary.json``).
* ``config.toml``: every parameter; ``netfeat run --config config.toml`` reproduces the run.
* figures as PNG and PDF, ``report.md``, the trajectories in TUM format (``trajectories/``)
  and a 3-D view of one planning step (``scene.html`` with plotly, ``scene.png``).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ..._version import __version__
from ...errors import ConfigError, InputError
from ...scenarios.paper import PaperScenario
from ...simulation.results import Snapshot, TrialResult
from ...simulation.trial import first_step_candidates, problem_at, simulate, snapshot
from ..executor import run_local
from .claims import claims_of, corollary
from .config import RunConfig, dump_config
from .results import CaseStudy, RunSummary, group_results, summarize_groups
from .timing import EstimatorTiming, MethodTiming, RunTiming
from .verdicts import WorldClaims, pooled_nees

__all__ = ["run_trials", "summarize", "worlds_claims", "run_timing", "estimator_timing", "write_run", "run_case_study",
           "new_run_folder", "RunOutput", "check_budget_fits", "stale_partials", "scene_scenario"]


def _simulate(args):
    sc, planned_every, snapshot_at = args
    return simulate(sc, planned_every=planned_every, snapshot_at=snapshot_at)


def scene_scenario(config: RunConfig) -> PaperScenario:
    """The trial whose middle planning step the report's scene view draws: the first seed's leverage
    trial at the comparison beta (a :class:`~netfeat.simulation.results.Snapshot` at ``steps // 2``)."""
    return config.scenario.replace(method="leverage", beta=float(config.scenario.beta))


def run_trials(config: RunConfig, progress: Callable[[int, int], None] | None = None,
               workers: int | None = None, scenarios: list | None = None) -> list[TrialResult]:
    """Simulate every trial of ``config`` (or ``scenarios``), in ``workers`` processes; results in trial order.

    The trial of :func:`scene_scenario`, when among them, also records its snapshot at ``steps // 2``.
    """
    shot, step = scene_scenario(config), config.scenario.steps // 2
    jobs = [(sc, config.planned_every, step if sc == shot else None)
            for sc in (config.trials() if scenarios is None else scenarios)]
    results: list[TrialResult | None] = [None] * len(jobs)
    for done, (i, value, error) in enumerate(run_local(_simulate, jobs, config.workers if workers is None else workers), 1):
        if error is not None:
            raise error
        results[i] = value
        if progress:
            progress(done, len(jobs))
    return results  # type: ignore[return-value]


def worlds_claims(config: RunConfig, results: list[TrialResult], extra: list[TrialResult]
                  ) -> dict[str, WorldClaims] | None:
    """``summary.json``'s ``worlds``: :func:`~netfeat.experiments.casestudy.nonlinear.nonlinear_claims` of the main world/estimator and of
    ``run.worlds`` on the same trial set (methods at the comparison beta, the connectivity method at the
    betas); None when ``run.worlds`` is empty."""
    if not config.worlds:
        return None
    from .nonlinear import nonlinear_claims

    beta0 = float(config.scenario.beta)
    wanted = {(m, beta0) for m in config.methods} | {(config.connectivity_method, float(b)) for b in config.betas}
    same = [r for r in results if (r.scenario.method, float(r.scenario.beta)) in wanted]
    return nonlinear_claims(same + list(extra), beta=beta0, connectivity_method=config.connectivity_method)


def summarize(config: RunConfig, results: list[TrialResult], extra: list[TrialResult] | None = None) -> RunSummary:
    """The deterministic summary of a run, with the claims' verdicts (``extra``: the trials of ``run.worlds``)."""
    beta0 = float(config.scenario.beta)
    by_method, by_beta = summarize_groups(results, config.methods, beta0, config.connectivity_method, config.betas)
    pooled = pooled_nees(results)
    claims = claims_of(by_method, by_beta, pooled, paper=True,
                       corollary_claim=corollary(config, results) if config.corollary_betas else None)
    return RunSummary(netfeat_version=__version__, comparison_beta=beta0, connectivity_method=config.connectivity_method,
                      by_method=by_method, by_beta=by_beta, nees_pooled=pooled, claims=claims,
                      worlds=worlds_claims(config, results, extra or []), planner=config.scenario.planner_model)


def run_timing(config: RunConfig, results: list[TrialResult], elapsed: float,
               extra: list[TrialResult] | None = None) -> RunTiming:
    """Times per step (milliseconds) per method, the elapsed wall time and, with ``run.worlds``, each
    estimator's time over every trial (``extra``: the worlds' trials)."""
    beta0 = float(config.scenario.beta)
    per = {}
    for m in config.methods:
        g = group_results(results, m, beta0)
        sel = np.concatenate([r.selection_seconds for r in g]) * 1e3
        per[m] = MethodTiming(
            selection_ms_mean=float(sel.mean()),
            selection_ms_median=float(np.median(sel)),
            build_ms_mean=float(np.concatenate([r.build_seconds for r in g]).mean() * 1e3),
            filter_ms_mean=float(np.concatenate([r.filter_seconds for r in g]).mean() * 1e3),
        )
    estimators = estimator_timing(results + (extra or [])) if config.worlds else None
    return RunTiming(elapsed, per, config.workers, estimators)


def estimator_timing(results: list[TrialResult]) -> dict[str, EstimatorTiming]:
    """Estimator ms per step (fusion, motion step, team marginal) per ``"world/estimator"``, over all its trials."""
    out: dict[str, EstimatorTiming] = {}
    for label in sorted({f"{r.scenario.world}/{r.scenario.estimator}" for r in results}):
        ms = np.concatenate([r.filter_seconds for r in results
                             if f"{r.scenario.world}/{r.scenario.estimator}" == label]) * 1e3
        out[label] = EstimatorTiming(ms_mean=float(ms.mean()), ms_median=float(np.median(ms)), steps=int(ms.size))
    return out


#: File in a ``.run-NNN.partial`` folder naming the process that writes it (removed before the rename).
OWNER_FILE = ".owner-pid"


def stale_partials(out: str | os.PathLike, remove: bool = True) -> list[str]:
    """Find (and remove) ``.run-NNN.partial`` folders under ``out`` left by a killed run.

    A partial folder whose owner process (:data:`OWNER_FILE`) is gone is removed (when
    ``remove``); one without an owner file (an older netfeat) is only reported.  Returns one
    line per folder, for the command line to print.
    """
    out = Path(out)
    notes: list[str] = []
    if not out.is_dir():
        return notes
    for p in sorted(out.iterdir()):
        if not re.fullmatch(r"\.run-\d+\.partial", p.name) or not p.is_dir():
            continue
        try:
            pid = int((p / OWNER_FILE).read_text().strip())
        except (OSError, ValueError):
            notes.append(f"'{p}' is left from an interrupted run (owner unknown); remove it if no run is writing it.")
            continue
        try:
            os.kill(pid, 0)
            continue  # its run is still writing
        except ProcessLookupError:
            pass
        except PermissionError:
            continue  # alive, another user's
        if remove:
            shutil.rmtree(p, ignore_errors=True)
            notes.append(f"removed '{p}', left by run process {pid}, which was killed.")
        else:
            notes.append(f"'{p}' was left by run process {pid}, which was killed.")
    return notes


def new_run_folder(out: str | os.PathLike) -> tuple[Path, Path]:
    """``(partial, final)`` paths of the next ``run-NNN`` folder under ``out`` (created if missing)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out '{out}' exists and is not a folder.")
    out.mkdir(parents=True, exist_ok=True)
    taken = [int(m.group(1)) for p in out.iterdir() if (m := re.fullmatch(r"\.?run-(\d+)(\.partial)?", p.name))]
    k = max(taken, default=0) + 1
    while True:
        final = out / f"run-{k:03d}"
        partial = out / f".run-{k:03d}.partial"
        try:
            partial.mkdir()
        except FileExistsError:
            k += 1
            continue
        if final.exists():
            partial.rmdir()
            k += 1
            continue
        (partial / OWNER_FILE).write_text(f"{os.getpid()}\n")  # lets the next run tell a killed run's leftover
        return partial, final


@dataclass
class RunOutput:
    """Where a run was written and what it found."""

    folder: Path
    summary: RunSummary
    timing: RunTiming
    results: list[TrialResult]


#: Memory per trial of a run, kept until the summary: its planned scenario (about 0.3 KiB) and its
#: TrialResult (pickled 33 KiB at 40 steps, so about 0.85 KiB a step).  An upper estimate, used
#: only to refuse a plan too large to hold.
TRIAL_BYTES = 4096
TRIAL_BYTES_PER_STEP = 1024


def planned_trials_bound(config: RunConfig) -> int:
    """An upper bound on ``len(config.trials()) + len(config.world_trials())``, counted without planning."""
    per_seed = len(config.methods) + len(config.betas) + (4 if config.corollary else 0)
    worlds = sum(1 for w in config.worlds if w != config.world_label)
    return config.seeds * (per_seed + worlds * (len(config.methods) + len(config.betas)))


def check_plan_fits(config: RunConfig) -> None:
    """Refuse a run whose planned trials and their results cannot be held in memory, before planning them."""
    from ..._memory import check_fits

    trials = planned_trials_bound(config)
    per = TRIAL_BYTES + TRIAL_BYTES_PER_STEP * config.scenario.steps
    check_fits(trials * per, f"A run of up to {trials} trials ({config.seeds} seeds x {len(config.methods)} methods "
               f"and {len(config.betas)} betas, {config.scenario.steps} steps each, all results kept for the summary)",
               "Lower 'seeds' (--seeds) or the 'run.betas' list, or use 'netfeat sweep', which keeps its results on disk.")


def check_budget_fits(sc: PaperScenario, candidates: int | None = None, subject: str | None = None) -> None:
    """Refuse a budget larger than the candidates of a trial's first planning step (``netfeat run``
    and ``netfeat sweep``).

    ``candidates``: the count when already known, else
    :func:`~netfeat.simulation.trial.first_step_candidates` (no estimator is run).  ``subject``
    names the budget in the message (default: ``scenario.budget``).
    """
    m = first_step_candidates(sc) if candidates is None else int(candidates)
    if sc.budget > m:
        what = f"The 'scenario.budget' parameter ({sc.budget})" if subject is None else subject
        raise ConfigError(f"{what} is larger than the {m} candidate features at the first step; lower it or add "
                          "landmarks.")


def _scene_snapshot(config: RunConfig, results: list[TrialResult]) -> Snapshot | None:
    """The snapshot recorded by the trial of :func:`scene_scenario`; computed apart (up to its step)
    when that trial is not part of the run."""
    want = scene_scenario(config)
    got = next((r for r in results if r.scenario == want), None)
    if got is not None and got.snapshot is not None:
        return got.snapshot
    if config.scenario.steps < 1:
        return None
    step = config.scenario.steps // 2
    return snapshot(want, step, problem_at(want, step))


def run_case_study(config: RunConfig, progress: Callable[[int, int], None] | None = None) -> CaseStudy:
    """Simulate every trial of ``config`` and summarize them; writes nothing.

    ``progress(done, total)`` is called as trials finish.

    Parameters
    ----------
    config : RunConfig
        What to run.
    progress : callable, optional
        ``progress(done, total)``, called as trials finish.

    Returns
    -------
    CaseStudy
        The trials and their summary.
    """
    check_plan_fits(config)
    check_budget_fits(config.scenario)
    t0 = time.perf_counter()
    main = config.trials()
    every = run_trials(config, progress, scenarios=main + config.world_trials())
    results, extra = every[:len(main)], every[len(main):]
    summary = summarize(config, results, extra)
    tim = run_timing(config, results, time.perf_counter() - t0, extra)
    scene = _scene_snapshot(config, results)
    decentral = None
    if "decentralized-leverage" in config.methods:  # error against hops, bytes against N, for the report
        from .decentralized import report_figures_of_merit

        # The first seed's leverage trial at steps 0 and T/2: its snapshot is the second (no trial is run again).
        problems = None if scene is None else [problem_at(scene_scenario(config), 0), scene.problem]
        decentral = report_figures_of_merit(config.scenario, problems=problems)
    return CaseStudy(config, results, summary, tim, extra, scene=scene, decentral=decentral)


def write_run(study: CaseStudy, out: str | os.PathLike, claimed: tuple[Path, Path] | None = None) -> RunOutput:
    """Write a computed run (:func:`run_case_study`) into a new ``run-NNN`` folder under ``out``,
    atomically (see module docstring).  Only writes: nothing is simulated here.

    ``claimed``: the ``(partial, final)`` pair of :func:`new_run_folder`, claimed by the caller
    before the trials ran (``netfeat run`` does); by default one is claimed here.

    Parameters
    ----------
    study : CaseStudy
        A computed run.
    out : str or os.PathLike
        The folder that receives ``run-NNN``.
    claimed : tuple of (Path, Path), optional
        The ``(partial, final)`` pair of :func:`new_run_folder`, claimed by the caller before the
        trials ran; by default one is claimed here.

    Returns
    -------
    RunOutput
        The run folder and the files written.
    """
    from . import report

    t0 = time.perf_counter()
    partial, final = new_run_folder(out) if claimed is None else claimed
    try:
        (partial / "config.toml").write_text(dump_config(study.config))
        report.write_artifacts(partial, study)
        tim = study.timing.plus_seconds(time.perf_counter() - t0)
        (partial / "timing.json").write_text(json.dumps(tim.to_dict(), indent=2) + "\n")
        # summary.json last: its presence marks a complete folder even before the rename.
        (partial / "summary.json").write_text(study.summary.to_json())
        (partial / OWNER_FILE).unlink(missing_ok=True)
        os.replace(partial, final)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    return RunOutput(final, study.summary, tim, study.results)

"""``netfeat run``: all trials of the case study, their summary, figures and report.

The output folder ``<out>/run-NNN`` is built as ``<out>/.run-NNN.partial`` and renamed
when everything is written, so an interrupted run leaves nothing that looks complete and
never touches an earlier run.  It holds:

* ``summary.json``: per method (at the comparison beta) and per beta (connectivity
  method): mean and final theta, mean psi, spectral measure, histogram mean/std of pi,
  NEES and its 95% interval, the claims' verdicts.  Deterministic: the same config gives
  byte-identical files.
* ``timing.json``: selection, build and filter times per step, and the elapsed time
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
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
from scipy import stats

from .. import __version__
from ..errors import ConfigError, InputError
from .casestudy import TrialResult, simulate
from .config import RunConfig, dump_config

__all__ = ["run_trials", "summarize", "nees_interval", "write_run", "new_run_folder", "RunOutput", "check_budget_fits",
           "group_results"]


def _worker_init() -> None:
    # One BLAS thread per process: the pool already uses every core.
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        pass


def _simulate(args):
    sc, planned_every = args
    return simulate(sc, planned_every=planned_every)


def run_trials(config: RunConfig, progress: Callable[[int, int], None] | None = None,
               workers: int | None = None) -> list[TrialResult]:
    """Simulate every trial of ``config`` (in ``workers`` processes); results in trial order."""
    trials = config.trials()
    workers = config.workers if workers is None else workers
    jobs = [(sc, config.planned_every) for sc in trials]
    results: list[TrialResult | None] = [None] * len(jobs)
    done = 0
    if workers <= 1 or len(jobs) == 1:
        for i, job in enumerate(jobs):
            results[i] = _simulate(job)
            done += 1
            if progress:
                progress(done, len(jobs))
    else:
        import multiprocessing as mp

        with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                                 initializer=_worker_init) as pool:
            futures = {pool.submit(_simulate, job): i for i, job in enumerate(jobs)}
            from concurrent.futures import as_completed

            for fut in as_completed(futures):
                results[futures[fut]] = fut.result()
                done += 1
                if progress:
                    progress(done, len(jobs))
    return results  # type: ignore[return-value]


def nees_interval(dof: int, runs: int, level: float = 0.95) -> tuple[float, float]:
    """Two-sided ``level`` interval of the average NEES of ``runs`` consistent runs: chi2(runs dof) / runs."""
    a = (1 - level) / 2
    return float(stats.chi2.ppf(a, runs * dof) / runs), float(stats.chi2.ppf(1 - a, runs * dof) / runs)


def group_results(results: list[TrialResult], method: str, beta: float) -> list[TrialResult]:
    """The trials of one method at one beta, in trial order."""
    return [r for r in results if r.scenario.method == method and float(r.scenario.beta) == float(beta)]


def _stats(group: list[TrialResult]) -> dict[str, Any]:
    theta = np.array([r.theta for r in group])
    psi = np.array([r.psi for r in group])
    spec = np.array([r.spectral for r in group])
    nees = np.array([r.nees[1:] for r in group])  # step 0 is the prior, consistent by construction
    dof = 3 * group[0].scenario.robots
    lo, hi = nees_interval(dof, len(group))
    anees = nees.mean(axis=0)  # average over runs at each step
    pi = np.concatenate([np.concatenate(r.pi) for r in group if r.pi]) if any(r.pi for r in group) else np.zeros(0)
    planned = {}
    if group[0].planned_steps.size:
        for key in group[0].planned:
            planned[key] = float(np.mean([r.planned[key].mean() for r in group]))
    out = {
        "seeds": [int(r.scenario.seed) for r in group],
        "mean_theta": float(theta[:, 1:].mean()),
        "final_theta": float(theta[:, -1].mean()),
        "mean_psi": float(psi[:, 1:].mean()),
        "final_psi": float(psi[:, -1].mean()),
        "mean_spectral": float(spec[:, 1:].mean()),
        "final_spectral": float(spec[:, -1].mean()),
        "mean_candidates": float(np.mean([r.candidates.mean() for r in group])),
        # The runs are independent, so the average NEES at one step over R runs is chi2(R dof) / R
        # exactly; the verdict uses the final step.  NEES is strongly autocorrelated in time (the
        # team's drift persists), so the time average is reported but not tested against that interval.
        "nees": {
            "dof": dof,
            "mean": float(anees.mean()),
            "final": float(anees[-1]),
            "interval_95": [lo, hi],
            "consistent": bool(lo <= anees[-1] <= hi),
            "fraction_of_steps_inside": float(np.mean((anees >= lo) & (anees <= hi))),
        },
    }
    if planned:
        out["planned_window"] = planned
    if pi.size:
        out["histogram"] = {"mean": float(pi.mean()), "std": float(pi.std()), "count": int(pi.size)}
    return out


def summarize(config: RunConfig, results: list[TrialResult]) -> dict[str, Any]:
    """The deterministic summary of a run (see module docstring), with the claims' verdicts."""
    beta0 = float(config.scenario.beta)
    by_method = {m: _stats(group_results(results, m, beta0)) for m in config.methods}
    cm = config.connectivity_method
    by_beta = {f"{float(b):g}": _stats(group_results(results, cm, b)) for b in sorted(config.betas)}
    claims = _claims(config, by_method, by_beta)
    pooled = _pooled_nees(results)
    claims["estimator_consistent"] = pooled["consistent"]
    return {
        "nees_pooled": pooled,
        "netfeat_version": __version__,
        "comparison_beta": beta0,
        "connectivity_method": cm,
        "by_method": by_method,
        "by_beta": by_beta,
        "claims": claims,
    }


def _increasing(values: list[float]) -> bool:
    return all(a < b for a, b in zip(values, values[1:]))


def _claims(config: RunConfig, by_method: dict, by_beta: dict) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if {"leverage", "greedy", "uniform"} <= set(by_method):
        L, G, U = by_method["leverage"], by_method["greedy"], by_method["uniform"]
        for key, name in (("mean_theta", "estimation_error"), ("mean_psi", "covariance_ratio")):
            out[name] = {
                "leverage_beats_uniform": L[key] < U[key],
                "greedy_beats_uniform": G[key] < U[key],
                "greedy_over_leverage": G[key] / L[key],
                "leverage_over_uniform": L[key] / U[key],
            }
    betas = list(by_beta)
    spec = [by_beta[b]["mean_spectral"] for b in betas]
    out["connectivity_monotone"] = {
        "betas": [float(b) for b in betas],
        "mean_spectral": spec,
        "spectral_increases_with_beta": _increasing(spec),
    }
    if all("planned_window" in by_beta[b] for b in betas):
        for key in ("spectral", "trace_inverse"):
            vals = [by_beta[b]["planned_window"][key] for b in betas]
            out["connectivity_monotone"][f"planned_{key}"] = vals
            out["connectivity_monotone"][f"planned_{key}_increases_with_beta"] = _increasing(vals)
    if all("histogram" in by_beta[b] for b in betas):
        stds = [by_beta[b]["histogram"]["std"] for b in betas]
        out["histogram_spread"] = {"std": stds, "std_increases_with_beta": _increasing(stds)}
    return out


def _pooled_nees(results: list[TrialResult]) -> dict[str, Any]:
    """Final-step NEES of every trial pooled: R independent runs give chi2(R dof) / R exactly."""
    final = np.array([r.nees[-1] for r in results])
    dof = 3 * results[0].scenario.robots
    lo, hi = nees_interval(dof, len(final))
    return {"runs": int(len(final)), "dof": dof, "final_mean": float(final.mean()), "interval_95": [lo, hi],
            "consistent": bool(lo <= final.mean() <= hi)}


def timing(config: RunConfig, results: list[TrialResult], elapsed: float) -> dict[str, Any]:
    """Times per step (milliseconds) per method, and the elapsed wall time."""
    beta0 = float(config.scenario.beta)
    per = {}
    for m in config.methods:
        g = group_results(results, m, beta0)
        sel = np.concatenate([r.selection_seconds for r in g]) * 1e3
        per[m] = {
            "selection_ms_mean": float(sel.mean()),
            "selection_ms_median": float(np.median(sel)),
            "build_ms_mean": float(np.concatenate([r.build_seconds for r in g]).mean() * 1e3),
            "filter_ms_mean": float(np.concatenate([r.filter_seconds for r in g]).mean() * 1e3),
        }
    return {"elapsed_seconds": elapsed, "per_method": per, "workers": config.workers}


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
        return partial, final


@dataclass
class RunOutput:
    """Where a run was written and what it found."""

    folder: Path
    summary: dict[str, Any]
    timing: dict[str, Any]
    results: list[TrialResult]


def check_budget_fits(config: RunConfig) -> None:
    """Refuse a budget larger than the candidates of the first planning step."""
    from .casestudy import problem_at

    sc = config.scenario
    m = problem_at(sc.replace(method="uniform"), 0).m
    if sc.budget > m:
        raise ConfigError(
            f"The 'scenario.budget' parameter ({sc.budget}) is larger than the {m} candidate features at the "
            "first step; lower it or add landmarks."
        )


def write_run(config: RunConfig, out: str | os.PathLike, progress: Callable[[int, int], None] | None = None) -> RunOutput:
    """Run everything and write the run folder atomically (see module docstring)."""
    from .report import write_artifacts

    check_budget_fits(config)
    t0 = time.perf_counter()
    partial, final = new_run_folder(out)
    try:
        results = run_trials(config, progress)
        summary = summarize(config, results)
        elapsed = time.perf_counter() - t0
        tim = timing(config, results, elapsed)
        (partial / "config.toml").write_text(dump_config(config))
        write_artifacts(partial, config, results, summary, tim)
        tim["elapsed_seconds"] = time.perf_counter() - t0
        (partial / "timing.json").write_text(json.dumps(tim, indent=2) + "\n")
        # summary.json last: its presence marks a complete folder even before the rename.
        (partial / "summary.json").write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")
        os.replace(partial, final)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    return RunOutput(final, summary, tim, results)

"""Sub-commands of the case study: ``netfeat run`` and ``netfeat problem export``.

Each is a pair ``add_*_arguments(parser)`` and ``*_command(args) -> exit status``, listed by
:mod:`netfeat.cli`; this module imports nothing of the CLI.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import time
from pathlib import Path


def add_run_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", default=None, help="TOML config ([scenario] and [run] tables); default: the paper scenario")
    p.add_argument("--out", default="netfeat-runs", help="folder under which a new run-NNN folder is made (default netfeat-runs)")
    p.add_argument("--seeds", type=int, default=None, help="number of seeds (overrides run.seeds)")
    p.add_argument("--workers", type=int, default=None, help="processes (overrides run.workers)")
    p.add_argument("--quick", action="store_true", help="the reduced configuration (6 robots, 40 steps, 2 seeds)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    from ...estimation.registry import describe_estimators

    p.formatter_class = argparse.RawDescriptionHelpFormatter  # the listing below keeps its lines
    p.epilog = ("estimators ([scenario] estimator = NAME, estimator_options = {OPTION = VALUE, ...}):\n  "
                + "\n  ".join(describe_estimators()))


def run_command(a: argparse.Namespace) -> int:
    import dataclasses

    from ..._outputs import check_output_folder
    from .config import load_config
    from .run import check_plan_fits, new_run_folder, stale_partials

    check_output_folder(a.out)  # before the trials run, not after
    from ...kernels import check_backend

    check_backend()  # a bogus NETFEAT_KERNELS: one line before any trial
    for note in stale_partials(a.out):
        print(f"netfeat: {note}", file=sys.stderr)
    cfg = load_config(a.config, quick=a.quick)
    over = {}
    if a.seeds is not None:
        over["seeds"] = a.seeds
    if a.workers is not None:
        over["workers"] = a.workers
    if over:
        cfg = dataclasses.replace(cfg, **over)
    check_plan_fits(cfg)  # before the plan below is made
    made = not os.path.lexists(a.out)
    claimed = new_run_folder(a.out)  # claimed before the trials run: a hidden .run-NNN.partial, our pid in it
    try:
        out, n_trials, el = _run_into(a, cfg, claimed)
    except BaseException:
        shutil.rmtree(claimed[0], ignore_errors=True)
        if made and not any(Path(a.out).iterdir()):
            Path(a.out).rmdir()  # the folder this run made, still empty: nothing is left behind
        raise
    s = out.summary
    print(f"wrote {out.folder} ({n_trials} trials) in {el:.1f} s")
    for m, v in s.by_method.items():
        print(f"  {m:<18} mean theta {v.mean_theta:.4f}  mean psi {v.mean_psi:.3f}  "
              f"selection {out.timing.per_method[m].selection_ms_mean:.2f} ms/step")
    for b, v in s.by_beta.items():
        std = v.histogram.std if v.histogram is not None else float("nan")
        print(f"  beta = {b:<4} mean rho_lambda {v.mean_spectral:.5f}  pi std {std:.4f}")
    print(f"report: {out.folder / 'report.md'}")
    print(f"elapsed: {el:.1f} s")
    return 0


def _run_into(a: argparse.Namespace, cfg, claimed):
    """The trials of ``cfg`` (with a progress bar) written into the claimed folder: (output, trials, seconds)."""
    from .run import run_case_study, write_run

    t0 = time.perf_counter()
    n_trials = len(cfg.trials()) + len(cfg.world_trials())  # run.worlds adds trials
    bar = None
    if not a.no_progress:
        from tqdm import tqdm

        bar = tqdm(total=n_trials, desc="netfeat run", unit="trial", file=sys.stderr, dynamic_ncols=True)

    def progress(done, total):
        if bar is not None:
            bar.update(done - bar.n)

    try:
        study = run_case_study(cfg, progress)
    finally:
        if bar is not None:
            bar.close()
    out = write_run(study, a.out, claimed=claimed)
    return out, n_trials, time.perf_counter() - t0


def add_export_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="paper", choices=["paper"], help="built-in scenario (paper)")
    p.add_argument("--config", default=None, help="TOML config whose [scenario] overrides the defaults")
    p.add_argument("--time", type=int, required=True, help="time step T of the planning problem")
    p.add_argument("--beta", type=float, default=None, help="network decay beta (default: the scenario's)")
    p.add_argument("--seed", type=int, default=None, help="trial seed (default: the scenario's)")
    p.add_argument("--method", default=None, help="selector driving the run up to T (default: the scenario's)")
    p.add_argument("-o", "--output", required=True, help="output .npz file")


def export_command(a: argparse.Namespace) -> int:
    from ..._outputs import check_output_file
    from ...io import save_problem
    from ...simulation.trial import problem_at
    from .config import load_config

    check_output_file(a.output, "-o")
    sc = load_config(a.config).scenario
    changes = {k: v for k, v in (("beta", a.beta), ("seed", a.seed), ("method", a.method)) if v is not None}
    if changes:
        sc = sc.replace(**changes)
    problem = problem_at(sc, a.time)
    save_problem(a.output, problem)
    print(f"wrote {a.output}: paper scenario at t = {a.time} (beta = {sc.beta:g}, seed {sc.seed}): "
          f"n = {problem.n}, m = {problem.m} candidates")
    return 0

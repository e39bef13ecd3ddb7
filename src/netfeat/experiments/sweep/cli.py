"""``netfeat sweep``: run or resume a Monte Carlo sweep, or report on one.

``netfeat sweep --config sweep.toml [--out DIR] [--workers K | --scheduler tcp://HOST:PORT]``
runs every trial not yet finished in ``DIR/results.sqlite`` (see :mod:`netfeat.experiments.sweep.compute`).
``netfeat sweep --report DIR`` writes ``DIR/summary.csv``, ``DIR/summary.md``, ``DIR/figures/`` and,
when the sweep compares methods, ``DIR/claims.md`` and ``DIR/claims.json``
(see :mod:`netfeat.experiments.sweep.report`).

Exit status: 0 when every trial of the sweep finished, 1 when some trials failed (their rows hold
the error; rerunning the command retries them), 2 for bad input (config, out folder, options),
130 when interrupted.
"""

from __future__ import annotations

import argparse
import sys


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.epilog = ("Exit status: 0 when every trial finished, 1 when some failed (rerun to retry them), "
                "2 for bad input, 130 when interrupted. Finished trials are kept in OUT/results.sqlite; "
                "rerunning the same command resumes.")
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--config", help="sweep TOML: base, seeds, [scenario] overrides and [grid] lists")
    what.add_argument("--report", metavar="DIR", help="aggregate the table in DIR into summary.csv/.md and figures")
    p.add_argument("--out", default="netfeat-sweep", help="out folder of the results table (default netfeat-sweep)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, help="local processes (default: all cores)")
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="run on the Dask cluster of this scheduler (tcp://HOST:PORT); needs netfeat[distributed]")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-figures", action="store_true", help="--report: tables only")
    p.add_argument("--skip-bad", action="store_true", help="--report: leave out unreadable rows (after saying how many)")


def run_command(a: argparse.Namespace) -> int:
    if a.report is not None:
        from pathlib import Path

        from .compute import table_errors
        from .table import RESULTS_FILE
        from .writer import write_report

        with table_errors(Path(a.report) / RESULTS_FILE, reading=True):
            rep = write_report(a.report, figures=not a.no_figures, skip_bad=a.skip_bad)
        if rep.skipped:
            print(f"netfeat: skipped {len(rep.skipped)} unreadable row(s): "
                  + ", ".join(f"trial {t} ({c})" for t, c, _ in rep.skipped[:5])
                  + (" ..." if len(rep.skipped) > 5 else ""), file=sys.stderr)
        claims = " and claims.md/.json" if (rep.folder / "claims.json").exists() else ""
        print(f"wrote {rep.folder / 'summary.csv'}, {rep.folder / 'summary.md'}{claims}"
              + (f" and {len(rep.figures)} figures in {rep.folder / 'figures'}" if rep.figures else "")
              + f" ({rep.ok} trials ok, {rep.failed} failed)")
        return 0
    from ..._outputs import check_output_folder
    from .compute import sweep
    from .table import ResultsTable

    check_output_folder(a.out)
    from ...kernels import check_backend

    check_backend()  # a bogus NETFEAT_KERNELS is refused here, not in every worker's trial
    out = sweep(a.config, out=a.out, workers=a.workers, scheduler=a.scheduler, progress=not a.no_progress)
    print(f"{out.folder / 'results.sqlite'}: {out.total} trials, {out.skipped} already done, ran {out.ran}, "
          f"{out.failed} failed, in {out.elapsed:.1f} s")
    if out.failed:
        with ResultsTable(out.folder) as t:
            bad = t.rows("failed")
        for r in bad[:5]:
            print(f"  failed {r['trial_id']} (method {r['method']}, beta {r['beta']:g}, seed {r['seed']}): {r['error']}",
                  file=sys.stderr)
        if len(bad) > 5:
            print(f"  ... and {len(bad) - 5} more; rerun the command to retry them", file=sys.stderr)
        return 1
    print(f"report: netfeat sweep --report {out.folder}")
    return 0

"""Benchmark: ``netfeat bench [--quick] [--json FILE] [--plot FILE]`` or ``python -m netfeat.bench``.

It times, on seeded random scenes (median of several repeats, ``time.perf_counter``):

building every ``H^f`` (a, :func:`~netfeat.models.vision.feature_information`), all leverage
scores (b), leverage selection in budget mode (c), greedy log det (d), lazy greedy log det (e),
greedy trace of the inverse (f), and one whole step of the case-study loop (g,
``netfeat.simulation.timing.time_one_step``); the ``estimators`` section (:mod:`~netfeat.bench.estimators`)
times the filter, GTSAM's iSAM2 and the fixed-lag smoother, ms per step, beside the 3x aim (40 and
100 steps in the full run); the ``streams`` section (:mod:`~netfeat.bench.streams`) times selection and the stream
estimators per frame on the shipped KITTI and EuRoC frames;

at the sizes of :data:`netfeat.bench.targets.TARGETS`: *paper* (N = 10 robots, M = 20, n = 630) with 62 and 2,500 candidates,
budgets 20 and 100; *large* (N = 100, M = 20, n = 6,300) with 25,000 candidates, budget 200
(full run only; greedy (d) and (f) there with ``--large-greedy-budget``, 20 by default, since
200 picks take about 4 and 9 minutes).  ``--only`` runs some sections (:data:`SECTIONS`).  Peak memory is the ``tracemalloc`` peak of the allocations made during one
extra, untimed call (numpy reports its buffers to tracemalloc; BLAS workspaces are not
counted); the process's peak resident size (``resource.getrusage``) is printed at the end.

It also runs the naive dense reference of :mod:`netfeat.bench.naive`: every ``H^f`` as a dense ``n x n``
matrix from the paper's stacked model (eq. Hf_mat), leverage as ``Tr(H(Theta)^-1 H~^f)``
with dense matrices, and greedy selection that recomputes the measure from scratch for every
candidate.  It checks that the fast and naive paths give the same ``H^f`` and scores (to
``netfeat.bench.naive.CHECK_RTOL`` relative to the largest entry) and identical picks before it prints the
speed-up of each fast path; with ``--plot FILE`` it draws a log-log plot of time against the number of
candidates (N = 10) and against N (250 candidates per robot): the size scans.

Scenes: :mod:`netfeat.bench.scenes`.  The command line's default camera (90 degrees, range 8) makes
every landmark visible to most robots (``s_f`` about 110 at N = 10): the full run reports that
scene too, as a reference, without targets.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import time
from typing import Any, Callable

import numpy as np

from . import text
from .estimators import estimators_section
from .harness import Plan, Rows, casestudy_section, naive_section, ops_on, problem_of, size_scans
from .result import BenchResult, LargeRun, Machine
from .scenes import PAPER_SIZES, BenchSizes, bench_scene, scene_stats
from .targets import targets_table

__all__ = ["run_benchmark", "compute_benchmark", "print_summary", "write_plot", "write_json", "add_arguments",
           "run_command", "main", "SECTIONS", "matrix_bytes"]

#: The benchmark's sections, in the order they run (``--only`` picks some).
SECTIONS = ("paper", "naive", "casestudy", "estimators", "streams", "large", "sizes", "floors")


def run_benchmark(quick: bool = False, seed: int = 0, json_path: str | None = None, plot_path: str | None = None,
                  large: bool | None = None, large_greedy_budget: int = 20, only: "set[str] | None" = None) -> int:
    """Run the benchmark, print its text and write its files; returns 0, or 1 when a fast/naive check failed.

    :func:`compute_benchmark` measures (its ``say`` prints each section as it ends), :func:`print_summary`
    prints the targets table, :func:`write_plot` and :func:`write_json` write the files.

    Parameters
    ----------
    quick : bool
        The quick sizes (``--quick``).
    seed : int
        The scenes' seed.
    json_path, plot_path : str, optional
        Where to write the JSON record and the plot.
    large : bool, optional
        Run the N = 100 size (default: not ``quick``).
    large_greedy_budget : int
        Greedy's budget at the N = 100 size.
    only : set of str, optional
        Run only these of :data:`SECTIONS`.

    Returns
    -------
    int
        The exit status: 0, or 1 when a fast/naive check failed.
    """
    result = compute_benchmark(quick=quick, seed=seed, large=large, large_greedy_budget=large_greedy_budget, only=only,
                               say=text.say)
    print_summary(result)
    if plot_path:
        write_plot(result, plot_path)
    if json_path:
        write_json(result, json_path)
    return 0 if result.ok else 1


def compute_benchmark(quick: bool = False, seed: int = 0, large: bool | None = None, large_greedy_budget: int = 20,
                      only: "set[str] | None" = None, say: Callable[[str], None] | None = None,
                      sizes: BenchSizes = PAPER_SIZES) -> BenchResult:
    """Measure the sections of :data:`SECTIONS`; returns what they measured.

    ``large`` (default: not ``quick``) runs the N = 100 size: (a), (b), (c) and (e) with budget
    200, (d) and (f) with ``large_greedy_budget`` (20 by default: with 200 they take about 4
    and 9 minutes).  ``only`` restricts the run to some of :data:`SECTIONS`.  ``say``, when given,
    receives the lines of :mod:`netfeat.bench.text` of each section as it ends (the text of
    :func:`~netfeat.bench.text.result_lines`, less the summary).  ``sizes`` (:class:`~netfeat.bench.scenes.BenchSizes`):
    the paper's by default; :data:`~netfeat.bench.scenes.TEST_SIZES` runs every path small (the tests).

    Parameters
    ----------
    quick : bool
        The quick sizes.
    seed : int
        The scenes' seed.
    large : bool, optional
        Run the N = 100 size (default: not ``quick``).
    large_greedy_budget : int
        Greedy's budget at the N = 100 size.
    only : set of str, optional
        Run only these of :data:`SECTIONS`.
    say : callable, optional
        Receives each section's lines as it ends.
    sizes : BenchSizes
        The sizes to run.

    Returns
    -------
    BenchResult
        What the run measured.
    """
    t_start = time.perf_counter()
    emit = (lambda lines: [say(line) for line in lines]) if say is not None else (lambda lines: None)
    large = (not quick) if large is None else large
    only = set(SECTIONS) if only is None else set(only)
    if not large:
        only.discard("large")
    rows = Rows()
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    result = BenchResult(quick=quick, seed=seed, rows=rows.rows,
                         machine=Machine(cpus=os.cpu_count(), platform=platform.platform(), numpy=np.__version__,
                                         load_average=(load[0], load[1], load[2]), arch=platform.machine()))
    emit(text.header_lines(result))
    scenes = {}
    for label, m in (("paper-62", sizes.small_m), ("paper-2500", sizes.paper_m)):
        sc = bench_scene(sizes.robots, m, seed)
        p = problem_of(sc)
        scenes[label] = (sc, p)
        result.scenes[label] = scene_stats(p)
    failed = _paper_sections(result, rows, scenes, quick, seed, only, emit, sizes)
    if "naive" in only:
        k_logdet, k_trace, k_big = sizes.naive_k
        result.naive = naive_section(rows, scenes["paper-62"], scenes["paper-2500"], k_logdet=5 if quick else k_logdet,
                                     k_trace=3 if quick else k_trace, seed=seed, repeats=5, k_big=0 if quick else k_big)
        failed |= not result.naive.ok
        emit(text.naive_lines(result))
    if "casestudy" in only:
        result.casestudy = casestudy_section(rows, quick, seed, sizes.scenario_kw, sizes.warm_steps)
        emit(text.casestudy_lines(result))
    if "estimators" in only:
        result.estimators = estimators_section(quick, seed, steps=None if quick else sizes.estimator_steps,
                                               scenario=sizes.scenario_kw,
                                               long_steps=0 if quick else sizes.estimator_long_steps)
        emit(text.estimators_lines(result))
    if "streams" in only:
        from .streams import streams_section

        result.streams = streams_section(quick, seed, dict(sizes.stream_frames) or None)
        emit(text.streams_lines(result))
    large_pair = None
    if "large" in only:
        large_pair, large_failed = _large_section(result, rows, seed, large_greedy_budget, sizes)
        failed |= large_failed
        emit(text.large_lines(result))
    if "sizes" in only:
        built = {(sizes.robots, sizes.small_m): scenes["paper-62"], (sizes.robots, sizes.paper_m): scenes["paper-2500"]}
        if large_pair is not None:
            built[(sizes.large_robots, sizes.large_m)] = large_pair
        quick_scan = quick or not large
        result.size_scans = size_scans(seed, built, sizes.robots, sizes.scan_m[:4] if quick_scan else sizes.scan_m,
                                       sizes.scan_N[:3] if quick_scan else sizes.scan_N, k=sizes.budgets[0],
                                       per_robot=sizes.scan_per_robot)
        emit(text.sizes_lines(result))
    if "floors" in only:  # the paper size against its floor, each ratio beside its target
        from .floors import floor_ratios

        result.floors = floor_ratios(seed, repeats=1 if quick else 7, warm_steps=min(3, sizes.warm_steps) if quick
                                     else sizes.warm_steps, sizes=sizes)
        emit(text.floors_lines(result))
    result.targets = targets_table(rows.rows, result.naive, None if result.large is None else result.large.memory_bytes,
                                   result.estimators, result.streams)
    result.max_rss_bytes = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # ru_maxrss is in KiB on Linux
    result.seconds = time.perf_counter() - t_start
    result.ok = not failed
    return result


def _paper_sections(result: BenchResult, rows: Rows, scenes: dict[str, Any], quick: bool, seed: int,
                    only: set[str], emit: Callable[[list[str]], Any], sizes: BenchSizes) -> bool:
    """The paper-size operations on ``scenes`` (and, in the full run, the wide-camera reference); True on a failed check."""
    failed = False
    k1, k2 = sizes.budgets
    for label, (sc, p) in scenes.items():
        if label == "paper-62":
            plan = Plan(repeats=5, leverage_k=(k1,), greedy_k=(k1,), lazy_k=(k1,), trace_k=(k1,), greedy_repeats=3)
        elif quick:
            plan = Plan(repeats=5, leverage_k=(k1, k2), greedy_k=(k2,), lazy_k=(k2,), trace_k=(k1,),
                        greedy_repeats=1, lazy_repeats=3, greedy_memory=False)
        else:
            plan = Plan(repeats=7, leverage_k=(k1, k2), greedy_k=(k1, k2), lazy_k=(k1, k2), trace_k=(k1, k2),
                        greedy_repeats=3, lazy_repeats=5)
        if "paper" in only:
            failed |= ops_on(rows, label, sc, p, plan, seed)
        emit(text.paper_lines(result, label))
    if not quick and "paper" in only:
        sc = bench_scene(sizes.robots, sizes.paper_m, seed, fov_deg=90.0, max_range=8.0)
        p = problem_of(sc)
        result.scenes["paper-2500-wide"] = scene_stats(p)
        ops_on(rows, "paper-2500-wide", sc, p, Plan(repeats=3, leverage_k=(k2,), lazy_k=(k2,), lazy_repeats=1,
                                                    greedy_memory=False), seed)
        emit(text.wide_lines(result))
    return failed


def _large_section(result: BenchResult, rows: Rows, seed: int, large_greedy_budget: int,
                   sizes: BenchSizes) -> tuple[Any, bool]:
    """The N = 100 size (its facts in ``result.large``); returns its (scene, problem) and whether a check failed."""
    t0 = time.perf_counter()
    sc = bench_scene(sizes.large_robots, sizes.large_m, seed)
    p = problem_of(sc)
    result.scenes["large-25000"] = scene_stats(p)
    build_s = time.perf_counter() - t0
    plan = Plan(repeats=3, build_repeats=5, leverage_k=(sizes.large_k,), greedy_k=(large_greedy_budget,),
                lazy_k=(sizes.large_k,),
                trace_k=(large_greedy_budget,), greedy_repeats=1, lazy_repeats=1, greedy_memory=False)
    failed = ops_on(rows, "large-25000", sc, p, plan, seed)
    lev = rows.find("b", "large-25000")
    assert lev is not None and lev.peak_bytes is not None  # measured just above
    problem_bytes = sum(matrix_bytes(a) for a in (p.prior, p.dynamics, p.network) if a is not None) \
        + p.features.block.nbytes + sum(g.block.nbytes + g.index.nbytes for g in p.features.groups)
    # A Johnson-Lindenstrauss estimate is not needed: the exact dense path meets the target.
    result.large = LargeRun(build_s=build_s, problem_bytes=int(problem_bytes), memory_bytes=lev.peak_bytes + problem_bytes)
    return (sc, p), failed


def matrix_bytes(a: Any) -> int:
    """Bytes a dense array or a scipy.sparse matrix holds (a sparse one: its data and index arrays).

    scipy's sparse matrices have no ``nbytes`` (scipy 1.17): a CSR/CSC/BSR matrix is counted as
    ``data + indices + indptr``, a COO one as ``data + row + col``, any other format through its CSR form.
    """
    import scipy.sparse as sp

    if not sp.issparse(a):
        return int(np.asarray(a).nbytes)
    if a.format in ("csr", "csc", "bsr"):
        return int(a.data.nbytes + a.indices.nbytes + a.indptr.nbytes)
    if a.format == "coo":
        return int(a.data.nbytes + a.row.nbytes + a.col.nbytes)
    return matrix_bytes(a.tocsr())


def print_summary(result: BenchResult) -> None:
    """Print the targets table and the run's peak memory, time and check verdict."""
    for line in text.summary_lines(result):
        text.say(line)


def write_plot(result: BenchResult, path: str) -> None:
    """The log-log plot of the size scans (nothing when the ``sizes`` section did not run)."""
    if result.size_scans is None:
        return
    from ..plotting.bench import plot_size_scans

    plot_size_scans(result.to_dict()["size_scans"], path)
    text.say(f"wrote {path}")


def write_json(result: BenchResult, path: str) -> None:
    """Write :meth:`BenchResult.to_dict` as JSON, atomically."""
    from ..io import atomic_write

    atomic_write(path, lambda fh: json.dump(_jsonable(result.to_dict()), fh, indent=1, allow_nan=True), mode="w")
    text.say(f"wrote {path}")


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k) if not isinstance(k, tuple) else "/".join(map(str, k)): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quick", action="store_true", help="small run for CI (under a minute): no large size")
    p.add_argument("--json", metavar="FILE", default=None, help="also write all numbers as JSON")
    p.add_argument("--plot", metavar="FILE", default=None,
                   help="also draw the size scans as a log-log plot into FILE (default: no plot)")
    p.add_argument("--seed", type=int, default=0, help="scene seed (default 0)")
    p.add_argument("--no-large", action="store_true", help="skip the large size (N = 100, 25,000 candidates)")
    p.add_argument("--large-greedy-budget", type=int, default=20, metavar="K",
                   help="budget of greedy log det and trace at the large size (default 20; 200 takes ~13 min)")
    p.add_argument("--only", default=None, metavar="SECTIONS",
                   help=f"comma-separated subset of: {', '.join(SECTIONS)} (default all)")
    p.add_argument("--scaling", action="store_true",
                   help="time dense/sparse/sketch scores and lazy greedy for N in 10..1000 instead (writes --scaling-plot)")
    p.add_argument("--scaling-sizes", default="10,30,100,300,1000", metavar="N,N,...", help="team sizes of --scaling")
    p.add_argument("--scaling-plot", default=None, metavar="FILE",
                   help="figure of --scaling (default: netfeat-scaling.png in the --out folder)")
    p.add_argument("--out", default="netfeat-bench", metavar="DIR",
                   help="output folder of --scaling: its figure goes there (default netfeat-bench)")


def run_command(a: argparse.Namespace) -> int:
    from ..errors import InputError

    only = None
    if a.only:
        only = {x.strip() for x in a.only.split(",") if x.strip()}
        bad = only - set(SECTIONS)
        if bad:
            raise InputError(f"Unknown section(s) {', '.join(sorted(bad))} for --only; choose from: {', '.join(SECTIONS)}.")
    if a.large_greedy_budget < 1:
        raise InputError(f"--large-greedy-budget must be at least 1; got {a.large_greedy_budget}.")
    from .._outputs import check_output_file

    for flag, path in (("--json", a.json), ("--plot", a.plot)):
        if path:
            check_output_file(path, flag)  # before the benchmark runs, not after
    if a.scaling:
        if a.scaling_plot is None:
            from .._outputs import check_output_folder

            check_output_folder(a.out)
        else:
            check_output_file(a.scaling_plot, "--scaling-plot")
        return _run_scaling(a)
    return run_benchmark(quick=a.quick, seed=a.seed, json_path=a.json, plot_path=a.plot,
                         large=False if a.no_large else None, large_greedy_budget=a.large_greedy_budget, only=only)


def _run_scaling(a: argparse.Namespace) -> int:
    """``netfeat bench --scaling``: :func:`netfeat.bench.scaling.run_scaling` and its figure."""
    from ..errors import InputError
    from ..plotting.scaling import save_scaling_figure
    from .scaling import format_slopes, run_scaling

    try:
        sizes = [int(x) for x in a.scaling_sizes.split(",") if x.strip()]
    except ValueError:
        raise InputError(f"--scaling-sizes must be comma-separated integers; got {a.scaling_sizes!r}.") from None
    if not sizes or min(sizes) < 2:
        raise InputError(f"--scaling-sizes needs team sizes of at least 2; got {a.scaling_sizes!r}.")
    text.say(f"netfeat bench --scaling, seed {a.seed}: N in {sizes}, M = 10, 10 landmarks per robot; each measurement in a "
        "fresh process (time.perf_counter, peak RSS from getrusage)")
    res = run_scaling(sizes, seed=a.seed, progress=text.say)
    text.say("fitted log-log slopes against N:")
    for line in format_slopes(res):
        text.say(line)
    plot = a.scaling_plot
    if plot is None:  # into the output folder, never the working directory
        os.makedirs(a.out, exist_ok=True)
        plot = os.path.join(a.out, "netfeat-scaling.png")
    path = save_scaling_figure(res, plot)
    text.say(f"wrote {path}")
    if a.json:
        from ..io import atomic_write

        atomic_write(a.json, lambda fh: json.dump(_jsonable(res.to_dict()), fh, indent=1, allow_nan=True), mode="w")
        text.say(f"wrote {a.json}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m netfeat.bench [--quick] [--json FILE]``.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (``sys.argv[1:]`` by default).

    Returns
    -------
    int
        The exit status.
    """
    p = argparse.ArgumentParser(prog="python -m netfeat.bench", description="netfeat benchmark")
    add_arguments(p)
    return run_command(p.parse_args(argv))

"""Benchmark: ``netfeat bench [--quick] [--json FILE] [--plot FILE]`` or ``python -m netfeat.bench``.

It times, on seeded random scenes (median of several repeats, ``time.perf_counter``):

building every ``H^f`` (a, :func:`~netfeat.models.vision.feature_information`), all leverage
scores (b), leverage selection in budget mode (c), greedy log det (d), lazy greedy log det (e),
greedy trace of the inverse (f), and one whole step of the case-study loop (g,
``netfeat.simulation.timing.time_one_step``); the ``estimators`` section (:mod:`.estimators`)
times GTSAM's iSAM2 against the filter, ms per step, beside its 3x aim;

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
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .estimators import estimators_section
from .harness import Rows, casestudy_section, naive_section, ops_on, problem_of, say, size_scans, fmt_s
from .scenes import FOV_DEG, MAX_RANGE, bench_scene, scene_stats
from .targets import targets_lines, targets_table

__all__ = ["BenchResult", "run_benchmark", "compute_benchmark", "print_summary", "write_plot", "write_json",
           "add_arguments", "run_command", "main", "SECTIONS"]

#: The benchmark's sections, in the order they run (``--only`` picks some).
SECTIONS = ("paper", "naive", "casestudy", "estimators", "large", "sizes", "floors")


@dataclass
class BenchResult:
    """What one benchmark run measured; :meth:`BenchResult.to_dict` is the ``--json`` file.

    ``sections`` holds the results of the sections that ran, by JSON key and in run order
    (``naive``, ``casestudy``, ``estimators``, ``size_scans``, ``floors``); ``targets`` the rows of
    :func:`~netfeat.bench.targets.targets_table`; ``rows`` every timing row.
    """

    quick: bool
    seed: int
    machine: dict[str, Any]
    scenes: dict[str, dict[str, Any]] = field(default_factory=dict)
    sections: dict[str, Any] = field(default_factory=dict)
    targets: list[dict[str, Any]] = field(default_factory=list)
    rows: list[dict[str, Any]] = field(default_factory=list)
    max_rss_bytes: int = 0
    seconds: float = 0.0
    ok: bool = True

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of ``netfeat bench --json`` (keys in the order they have always had)."""
        return {"quick": self.quick, "seed": self.seed, "machine": self.machine, "scenes": self.scenes,
                **self.sections, "targets": self.targets, "max_rss_bytes": self.max_rss_bytes, "rows": self.rows,
                "seconds": self.seconds, "ok": self.ok}


def run_benchmark(quick: bool = False, seed: int = 0, json_path: str | None = None, plot_path: str | None = None,
                  large: bool | None = None, large_greedy_budget: int = 20, only: "set[str] | None" = None) -> int:
    """Run the benchmark, print its table and write its files; returns 0, or 1 when a fast/naive check failed.

    :func:`compute_benchmark` measures (printing each section as it runs), :func:`print_summary`
    prints the targets table, :func:`write_plot` and :func:`write_json` write the files.
    """
    result = compute_benchmark(quick=quick, seed=seed, large=large, large_greedy_budget=large_greedy_budget, only=only)
    print_summary(result)
    if plot_path:
        write_plot(result, plot_path)
    if json_path:
        write_json(result, json_path)
    return 0 if result.ok else 1


def compute_benchmark(quick: bool = False, seed: int = 0, large: bool | None = None, large_greedy_budget: int = 20,
                      only: "set[str] | None" = None) -> BenchResult:
    """Measure the sections of :data:`SECTIONS`, printing each as it runs.

    ``large`` (default: not ``quick``) runs the N = 100 size: (a), (b), (c) and (e) with budget
    200, (d) and (f) with ``large_greedy_budget`` (20 by default: with 200 they take about 4
    and 9 minutes here).  ``only`` restricts the run to some of :data:`SECTIONS`.
    """
    t_start = time.perf_counter()
    large = (not quick) if large is None else large
    only = set(SECTIONS) if only is None else set(only)
    if not large:
        only.discard("large")
    rows = Rows()
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    say(f"netfeat bench ({'quick' if quick else 'full'}), seed {seed}: {platform.machine()}, {os.cpu_count()} cores, "
         f"numpy {np.__version__}, load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} at start")
    say(f"scenes: random_scene trajectories, camera fov {FOV_DEG:g} deg, range {MAX_RANGE:g}; times are medians "
         "(time.perf_counter); peak = tracemalloc peak of one more call")
    result = BenchResult(quick=quick, seed=seed, machine={"cpus": os.cpu_count(), "platform": platform.platform(),
                                                          "numpy": np.__version__, "load_average": load})
    scenes = {}
    for label, m in (("paper-62", 62), ("paper-2500", 2500)):
        sc = bench_scene(10, m, seed)
        p = problem_of(sc)
        scenes[label] = (sc, p)
        result.scenes[label] = scene_stats(p)
    failed = _paper_sections(result, rows, scenes, quick, seed, only)
    naive = None
    if "naive" in only:
        say("")
        naive = naive_section(rows, scenes["paper-62"], scenes["paper-2500"], k_logdet=5 if quick else 20,
                              k_trace=3 if quick else 10, seed=seed, repeats=5, k_big=0 if quick else 2)
        failed |= not naive["ok"]
        result.sections["naive"] = naive
    if "casestudy" in only:
        say("")
        result.sections["casestudy"] = casestudy_section(rows, quick, seed)
    if "estimators" in only:
        say("")
        result.sections["estimators"] = estimators_section(quick, seed)
    large_pair, large_mem = None, None
    if "large" in only:
        large_pair, large_mem, large_failed = _large_section(result, rows, seed, large_greedy_budget)
        failed |= large_failed
    if "sizes" in only:
        _sizes_section(result, scenes, large_pair, quick or not large, seed)
    if "floors" in only:  # the paper size against its floor, each ratio beside its target
        from .floors import floor_ratios

        say("")
        say("paper size against the floor (one single-thread 630 x 630 dpotrf + dpotri, measured in this run):")
        result.sections["floors"] = floor_ratios(seed, repeats=1 if quick else 7, say=say, warm_steps=3 if quick else 20)
        say(f"  floor = {result.sections['floors']['floor_s'] * 1e3:.2f} ms")
    result.targets = targets_table(rows, naive, large_mem)
    result.max_rss_bytes = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # ru_maxrss is in KiB on Linux
    result.rows = rows.rows
    result.seconds = time.perf_counter() - t_start
    result.ok = not failed
    return result


def _paper_sections(result: BenchResult, rows: Rows, scenes: dict[str, Any], quick: bool, seed: int,
                    only: set[str]) -> bool:
    """The paper-size operations on ``scenes`` (and, in the full run, the wide-camera reference); True on a failed check."""
    failed = False
    for label, (sc, p) in scenes.items():
        st = result.scenes[label]
        say(f"{label}: n = {st['n']}, m = {st['m']}, mean support {st['mean_support']:.1f} states (max {st['max_support']}), "
             f"H^f blocks {st['block_MiB']:.1f} MiB")
        if label == "paper-62":
            plan = {"repeats": 5, "leverage_k": [20], "greedy_k": [20], "lazy_k": [20], "trace_k": [20], "greedy_repeats": 3}
        elif quick:
            plan = {"repeats": 5, "leverage_k": [20, 100], "greedy_k": [100], "lazy_k": [100], "trace_k": [20],
                    "greedy_repeats": 1, "lazy_repeats": 3, "greedy_memory": False}
        else:
            plan = {"repeats": 7, "leverage_k": [20, 100], "greedy_k": [20, 100], "lazy_k": [20, 100], "trace_k": [20, 100],
                    "greedy_repeats": 3, "lazy_repeats": 5}
        if "paper" in only:
            sel = ops_on(rows, label, sc, p, plan, seed)
            failed |= bool(sel.get("failed"))
    if not quick and "paper" in only:
        say("")
        sc = bench_scene(10, 2500, seed, fov_deg=90.0, max_range=8.0)
        p = problem_of(sc)
        st = result.scenes["paper-2500-wide"] = scene_stats(p)
        say(f"paper-2500-wide (reference, no targets: camera fov 90 deg, range 8, the CLI's default): n = {st['n']}, "
             f"m = {st['m']}, mean support {st['mean_support']:.1f} states (max {st['max_support']}), "
             f"H^f blocks {st['block_MiB']:.1f} MiB")
        ops_on(rows, "paper-2500-wide", sc, p, {"repeats": 3, "leverage_k": [100], "lazy_k": [100], "lazy_repeats": 1,
                                                 "greedy_memory": False}, seed)
    return failed


def _large_section(result: BenchResult, rows: Rows, seed: int, large_greedy_budget: int) -> tuple[Any, float, bool]:
    """The N = 100 size; returns its (scene, problem), the leverage call's memory and whether a check failed."""
    say("")
    t0 = time.perf_counter()
    sc = bench_scene(100, 25_000, seed)
    p = problem_of(sc)
    st = result.scenes["large-25000"] = scene_stats(p)
    say(f"large-25000: n = {st['n']}, m = {st['m']}, mean support {st['mean_support']:.1f} states (max {st['max_support']}), "
         f"H^f blocks {st['block_MiB']:.1f} MiB (scene built in {time.perf_counter() - t0:.1f} s)")
    plan = {"repeats": 3, "build_repeats": 5, "leverage_k": [200], "greedy_k": [large_greedy_budget], "lazy_k": [200],
            "trace_k": [large_greedy_budget], "greedy_repeats": 1, "lazy_repeats": 1, "greedy_memory": False}
    sel = ops_on(rows, "large-25000", sc, p, plan, seed)
    lev = rows.find("b", "large-25000")
    assert lev is not None  # measured just above
    problem_bytes = p.prior.nbytes + sum(a.nbytes for a in (p.dynamics, p.network) if a is not None) \
        + p.features.block.nbytes + sum(g.block.nbytes + g.index.nbytes for g in p.features.groups)
    large_mem = lev["peak_bytes"] + problem_bytes
    say(f"      leverage at the large size: {lev['peak_bytes'] / 2**20:.0f} MiB allocated during the call "
         f"+ {problem_bytes / 2**20:.0f} MiB of problem data = {large_mem / 2**30:.2f} GiB")
    # A Johnson-Lindenstrauss estimate is not needed: the exact dense path meets the target.
    return (sc, p), large_mem, bool(sel.get("failed"))


def _sizes_section(result: BenchResult, scenes: dict[str, Any], large_pair: Any, small: bool, seed: int) -> None:
    """The size scans of the plot (k = 20), reusing the scenes already built."""
    say("")
    say("size scans for the plot (k = 20):")
    built = {(10, 62): scenes["paper-62"], (10, 2500): scenes["paper-2500"]}
    if large_pair is not None:
        built[(100, 25_000)] = large_pair
    scans = size_scans(small, seed, built)
    for key in ("vs_m", "vs_N"):
        for pt in scans[key]:
            say(f"  N = {pt['N']:>3}, m = {pt['m']:>6}: (a) {fmt_s(pt['a']):>9}  (b) {fmt_s(pt['b']):>9}  "
                 f"(d) {fmt_s(pt['d']):>9}  (e) {fmt_s(pt['e']):>9}")
    result.sections["size_scans"] = scans


def print_summary(result: BenchResult) -> None:
    """Print the targets table and the run's peak memory, time and check verdict."""
    say("")
    for line in targets_lines(result.targets):
        say(line)
    say("")
    say(f"process peak resident memory (getrusage ru_maxrss): {result.max_rss_bytes / 2**30:.2f} GiB; "
         f"benchmark took {result.seconds:.1f} s; {'all fast/naive checks passed' if result.ok else 'A CHECK FAILED'}")


def write_plot(result: BenchResult, path: str) -> None:
    """The log-log plot of the size scans (nothing when the ``sizes`` section did not run)."""
    scans = result.sections.get("size_scans")
    if scans is None:
        return
    from ..plotting.bench import plot_size_scans

    plot_size_scans(scans, path)
    say(f"wrote {path}")


def write_json(result: BenchResult, path: str) -> None:
    """Write :meth:`BenchResult.to_dict` as JSON, atomically."""
    from ..io import atomic_write

    atomic_write(path, lambda fh: json.dump(_jsonable(result.to_dict()), fh, indent=1, allow_nan=True), mode="w")
    say(f"wrote {path}")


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
    p.add_argument("--scaling-plot", default="netfeat-scaling.png", metavar="FILE", help="figure of --scaling")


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
    say(f"netfeat bench --scaling, seed {a.seed}: N in {sizes}, M = 10, 10 landmarks per robot; each measurement in a "
        "fresh process (time.perf_counter, peak RSS from getrusage)")
    res = run_scaling(sizes, seed=a.seed, progress=say)
    say("fitted log-log slopes against N:")
    for line in format_slopes(res):
        say(line)
    path = save_scaling_figure(res, a.scaling_plot)
    say(f"wrote {path}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(_jsonable(res.to_dict()), fh, indent=1, allow_nan=True)
        say(f"wrote {a.json}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m netfeat.bench [--quick] [--json FILE]``."""
    p = argparse.ArgumentParser(prog="python -m netfeat.bench", description="netfeat benchmark")
    add_arguments(p)
    return run_command(p.parse_args(argv))

"""The benchmark's printed text, made from a :class:`~netfeat.bench.result.BenchResult`; computes nothing.

Each ``*_lines`` function gives the lines of one section, in the order ``netfeat bench`` prints
them while it runs (:func:`netfeat.bench.cli.compute_benchmark` passes them to its ``say`` as
each section ends); :func:`result_lines` gives the whole text of a finished run.
"""

from __future__ import annotations

from .result import BenchResult, FloorsSection, Row, SceneStats, TargetRow

__all__ = ["say", "fmt_s", "status", "row_lines", "header_lines", "paper_lines", "wide_lines", "naive_lines",
           "casestudy_lines", "estimators_lines", "streams_lines", "large_lines", "sizes_lines", "floors_lines",
           "floors_body_lines", "targets_lines", "summary_lines", "result_lines", "print_result"]


def say(line: str = "") -> None:
    """Print one line of the benchmark's output at once."""
    print(line, flush=True)


def fmt_s(t: float | None) -> str:
    """Seconds as ``us``, ``ms`` or ``s`` with three or four significant figures (``-`` for None)."""
    if t is None:
        return "-"
    if t < 1e-3:
        return f"{t * 1e6:.0f} us"
    if t < 1.0:
        return f"{t * 1e3:.1f} ms"
    return f"{t:.2f} s"


def status(value: float | None, limit: float, unit: str) -> tuple[str, str]:
    """``(limit shown, verdict)`` of a measured ``value`` against ``limit`` (``unit``: "s", "x" (at least), "ratio"
    (at most) or "B")."""
    if value is None:
        return "-", "not run"
    if unit == "x":
        return f">= {limit:.0f}x", ("PASS" if value >= limit else f"MISS ({value / limit:.2f} of the target)")
    if unit == "ratio":  # a ratio that must stay at most the limit (an estimator against the filter, an ATE ratio)
        return f"<= {limit:g}x", ("PASS" if value <= limit else f"MISS ({value / limit:.2f}x the limit)")
    verdict = "PASS" if value <= limit else f"MISS ({value / limit:.2f}x the limit)"
    if unit == "B":
        return f"<= {limit / 2**30:.0f} GiB", verdict
    return f"<= {fmt_s(limit)}", verdict


def row_lines(row: Row) -> list[str]:
    """One timing row (and, for lazy greedy beside greedy, whether their picks agree)."""
    k = "" if row.k is None else f"k={row.k}"
    lines = [f"  {row.op:<3} {row.size:<14} {k:<6} median {fmt_s(row.median_s):>9}  min {fmt_s(row.min_s):>9}"
             f"  x{row.repeats}" + ("" if row.peak_bytes is None else f"  peak {row.peak_bytes / 2**20:8.1f} MiB")
             + (f"  {row.note}" if row.note else "")]
    if row.same_picks_as_greedy is not None:
        lines.append(f"      lazy greedy picks {'identical to' if row.same_picks_as_greedy else 'DIFFER from'} "
                     f"greedy's (k = {row.k})")
    return lines


def _rows_of(result: BenchResult, size: str) -> list[str]:
    return [line for r in result.rows if r.size == size for line in row_lines(r)]


def _scene(st: SceneStats) -> str:
    return f"mean support {st.mean_support:.1f} states (max {st.max_support}), H^f blocks {st.block_MiB:.1f} MiB"


def header_lines(result: BenchResult) -> list[str]:
    """The run, the machine and how times and memory are measured."""
    from .scenes import FOV_DEG, MAX_RANGE

    m, load = result.machine, result.machine.load_average
    return [f"netfeat bench ({'quick' if result.quick else 'full'}), seed {result.seed}: {m.arch}, {m.cpus} cores, "
            f"numpy {m.numpy}, load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} at start",
            f"scenes: random_scene trajectories, camera fov {FOV_DEG:g} deg, range {MAX_RANGE:g}; times are medians "
            "(time.perf_counter); peak = tracemalloc peak of one more call"]


def paper_lines(result: BenchResult, label: str) -> list[str]:
    """One paper-size scene and the rows measured on it."""
    st = result.scenes[label]
    return [f"{label}: n = {st.n}, m = {st.m}, {_scene(st)}"] + _rows_of(result, label)


def wide_lines(result: BenchResult) -> list[str]:
    """The wide-camera reference scene of the full run and its rows (nothing when it did not run)."""
    st = result.scenes.get("paper-2500-wide")
    if st is None:
        return []
    return ["", f"paper-2500-wide (reference, no targets: camera fov 90 deg, range 8, the CLI's default): n = {st.n}, "
                f"m = {st.m}, {_scene(st)}"] + _rows_of(result, "paper-2500-wide")


def naive_lines(result: BenchResult) -> list[str]:
    """The fast paths' rows, then the checks against the naive dense reference and the speed-ups."""
    from .naive import CHECK_RTOL

    nv = result.naive
    if nv is None:
        return []
    lines = [""] + [line for r in result.rows if r.size.startswith("naive/") for line in row_lines(r)]
    lines.append(f"  naive dense reference, n = {nv.n}: H^f, greedy log det (k = {nv.k_logdet}) and trace "
                 f"(k = {nv.k_trace}) on m = {nv.m}; leverage scores and selection (k = {nv.k_logdet}) on m = {nv.m_scores}")
    for key, v in nv.checks.items():
        if isinstance(v, bool):
            lines.append(f"      check {key:<14} {'identical picks' if v else 'DIFFERENT PICKS'}")
        else:
            lines.append(f"      check {key:<14} max|fast - naive| / max|naive| = {v:.2e}  "
                         f"{'ok' if v <= CHECK_RTOL else 'FAIL'} (<= {CHECK_RTOL:g})")
    # (e) is compared with naive greedy (same picks, same k); (c) is naive scores + the same draws.
    ref = {"a": "a", "b": "b", "c": "c", "d": "d", "D": "D", "e": "d", "f": "f"}
    m_of = {"a": nv.m, "b": nv.m_scores, "c": nv.m_scores, "d": nv.m, "D": nv.m_scores, "e": nv.m, "f": nv.m}
    k_of = {"c": nv.k_logdet, "d": nv.k_logdet, "e": nv.k_logdet, "f": nv.k_trace, "D": nv.k_big}
    for op in ["a", "b", "c", "d"] + (["D"] if nv.k_big else []) + ["e", "f"]:
        if not nv.ok:
            lines.append(f"      ({op}) speed-up not reported: a check failed")
            continue
        kk = k_of.get(op)
        lines.append(f"      ({'d' if op == 'D' else op}) {'m = ' + str(m_of[op]):<9} {'' if kk is None else 'k=' + str(kk):<5} "
                     f"naive {fmt_s(nv.naive_s[ref[op]]):>9}  fast {fmt_s(nv.fast_s[op]):>9}  "
                     f"speed-up {nv.speedup[op]:8.0f}x")
    return lines


def casestudy_lines(result: BenchResult) -> list[str]:
    """One line per selection method: a whole case-study step and its parts."""
    if result.casestudy is None:
        return []
    lines = [""]
    for method, parts in result.casestudy.items():
        row = result.find("g", f"case-study/{method}")
        median, note = (parts.total, "") if row is None else (row.median_s, row.note)
        wall = "" if parts.wall_s is None else f"; {parts.wall_s:.1f} s with warm-up"
        lines.append(f"  g   {'case-study':<14} {method:<6} median {fmt_s(median):>9}  ({note}{wall})")
    return lines


def estimators_lines(result: BenchResult) -> list[str]:
    """iSAM2 against the filter in each world, beside the aim (or why the section was skipped)."""
    est = result.estimators
    if est is None:
        return []
    lines = ["", "estimators (paper size N = 10, M = 20; leverage, seed %d): ms per step of the estimator, "
                 "isam2 vs filter" % result.seed]
    if est.skipped is not None:
        return lines + ['  skipped: gtsam is not installed (pip install ".[gtsam]")']
    for r in (est.linear, est.nonlinear):
        if r is None:
            continue
        conv = ""
        if r.lm_graph_error is not None and r.isam2_graph_error is not None:
            gap = (r.isam2_graph_error - r.lm_graph_error) / max(r.lm_graph_error, 1e-300)
            conv = f"; converged: {r.isam2_iterations_mean:.1f} updates/step, graph error {gap:+.1e} of LM's"
        wall = "" if r.wall_s is None else f", {r.wall_s:.1f} s"
        lines.append(f"  {r.world:<9}: filter {r.filter_ms:7.1f} ms, isam2 {r.isam2_ms:7.1f} ms (median "
                     f"{r.isam2_ms_median:.1f}), ratio {r.ratio:.2f}x, aim <= {est.aim:g}x: "
                     f"{'met' if r.meets_aim else 'MISSED'} ({est.steps} steps{wall}{conv})")
    for steps, worlds in (est.by_steps or {}).items():
        for world, per in worlds.items():
            parts = [f"{name} {t.ms_mean:.1f} ms ({t.ratio_to_filter:.2f}x"
                     + ("" if t.meets_aim is None else f", {'met' if t.meets_aim else 'MISSED'}") + ")"
                     for name, t in per.items()]
            lines.append(f"  {world:<9} {steps:>3} steps: " + ", ".join(parts))
    return lines


def _ms(d) -> str:
    return "-" if d.get("median") is None else f"{d['median']:.1f} (p95 {d['p95']:.1f})"


def streams_lines(result: BenchResult) -> list[str]:
    """Per stream: each method's selection and planning ms per frame, each estimator's ms per frame."""
    st = result.streams
    if st is None:
        return []
    lines = ["", "streams (the shipped frames; ms per frame, median and p95, wall; first frame left out)"]
    if "skipped" in st:
        return lines + [f"  skipped: {st['skipped']}"]
    for name, s in st.items():
        lines.append(f"  {name}: first {s['frames']} frames, budget {s['budget']}, horizon {s['horizon']}")
        for m, v in s.items():
            if isinstance(v, dict) and "selection_ms_per_frame" in v:
                lines.append(f"    {m:<12} selection {_ms(v['selection_ms_per_frame'])}, planning "
                             f"{_ms(v['planning_ms_per_frame'])}, selection CPU {_ms(v['selection_cpu_ms_per_frame'])}")
        for e, v in s.get("estimators", {}).items():
            ate = "" if v.get("ate_m") is None else f", ATE {v['ate_m']:.4f} m"
            lines.append(f"    {e:<17} {_ms(v['ms_per_frame'])} ms, CPU {_ms(v['cpu_ms_per_frame'])} "
                         f"({v['method']}{'' if v['budget'] is None else ', k = %d' % v['budget']}{ate})")
    return lines


def large_lines(result: BenchResult) -> list[str]:
    """The N = 100 size: its scene, its rows and the leverage call's memory (nothing when it did not run)."""
    st = result.scenes.get("large-25000")
    if st is None:
        return []
    built = "" if result.large is None else f" (scene built in {result.large.build_s:.1f} s)"
    lines = ["", f"large-25000: n = {st.n}, m = {st.m}, {_scene(st)}{built}"] + _rows_of(result, "large-25000")
    lev = result.find("b", "large-25000")
    if result.large is not None and lev is not None and lev.peak_bytes is not None:
        lines.append(f"      leverage at the large size: {lev.peak_bytes / 2**20:.0f} MiB allocated during the call "
                     f"+ {result.large.problem_bytes / 2**20:.0f} MiB of problem data = "
                     f"{result.large.memory_bytes / 2**30:.2f} GiB")
    return lines


def sizes_lines(result: BenchResult) -> list[str]:
    """The size scans of the plot, one line per point."""
    scans = result.size_scans
    if scans is None:
        return []
    lines = ["", f"size scans for the plot (k = {scans.k}):"]
    for pt in scans.vs_m + scans.vs_N:
        lines.append(f"  N = {pt.N:>3}, m = {pt.m:>6}: (a) {fmt_s(pt.a):>9}  (b) {fmt_s(pt.b):>9}  "
                     f"(d) {fmt_s(pt.d):>9}  (e) {fmt_s(pt.e):>9}")
    return lines


def floors_body_lines(section: FloorsSection) -> list[str]:
    """The kernels' first call and one line per operation and backend, in floors beside the target."""
    lines = []
    if section.kernels is not None:
        k = section.kernels
        lines.append(f"  kernels: {k.backend}, first call {k.seconds:.2f} s (compile or cache load"
                     f"{', cached on disk' if k.cached else ', no writable cache'}), not in the timings below")
    for r in section.rows:
        target = "-" if r.target_floors is None else f"<= {r.target_floors:g}"
        lines.append(f"  {r.name:<26} {r.backend:<6} {r.seconds * 1e3:9.2f} ms = {r.floors:6.2f} floors   "
                     f"target {target:<7} {r.status}")
    return lines


def floors_lines(result: BenchResult) -> list[str]:
    """The paper size against its floor (nothing when the section did not run)."""
    if result.floors is None:
        return []
    return (["", "paper size against the floor (one single-thread 630 x 630 dpotrf + dpotri, measured in this run):"]
            + floors_body_lines(result.floors) + [f"  floor = {result.floors.floor_s * 1e3:.2f} ms"])


def targets_lines(table: list[TargetRow]) -> list[str]:
    """The printed table of the targets: a header, then one line per target."""
    lines = [f"{'target':<66} {'measured':>12} {'target':>10}  status"]
    for row in table:
        v, unit = row.measured, row.unit
        tgt, st = status(v, row.limit, unit)
        shown = "-" if v is None else (f"{v:.0f}x" if unit == "x" else f"{v:.2f}x" if unit == "ratio"
                                       else f"{v / 2**30:.2f} GiB" if unit == "B" else fmt_s(v))
        lines.append(f"{row.description:<66} {shown:>12} {tgt:>10}  {st}")
    return lines


def summary_lines(result: BenchResult) -> list[str]:
    """The targets table and the run's peak memory, time and check verdict."""
    return ([""] + targets_lines(result.targets) + [""]
            + [f"process peak resident memory (getrusage ru_maxrss): {result.max_rss_bytes / 2**30:.2f} GiB; "
               f"benchmark took {result.seconds:.1f} s; "
               f"{'all fast/naive checks passed' if result.ok else 'A CHECK FAILED'}"])


def result_lines(result: BenchResult) -> list[str]:
    """The whole printed text of a run, in the order ``netfeat bench`` prints it."""
    lines = header_lines(result)
    for label in ("paper-62", "paper-2500"):
        if label in result.scenes:
            lines += paper_lines(result, label)
    for part in (wide_lines, naive_lines, casestudy_lines, estimators_lines, streams_lines, large_lines, sizes_lines,
                 floors_lines, summary_lines):
        lines += part(result)
    return lines


def print_result(result: BenchResult) -> None:
    """Print :func:`result_lines`."""
    for line in result_lines(result):
        say(line)

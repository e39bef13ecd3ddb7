"""The benchmark's speed and memory targets, and their table."""

from __future__ import annotations

from typing import Any

from .result import EstimatorsSection, NaiveSection, Row, TargetRow
from .text import status

__all__ = ["TARGETS", "targets_table"]


#: Speed and memory targets on a 2-core machine: key -> (description, limit, unit).
TARGETS: dict[str, tuple[str, float, str]] = {
    "a@paper-2500": ("all H^f, paper size, 2,500 candidates", 0.050, "s"),
    "b@paper-2500": ("all leverage scores, paper size, 2,500 candidates", 0.030, "s"),
    "d@paper-2500/k100": ("greedy log det, 2,500 candidates, k = 100", 5.0, "s"),
    "e@paper-2500/k100": ("lazy greedy log det, 2,500 candidates, k = 100", 1.0, "s"),
    "g/leverage": ("one case-study step with leverage selection", 0.020, "s"),
    "g/uniform": ("one case-study step with uniform selection", 0.020, "s"),
    "g/greedy": ("one case-study step with greedy selection", 0.100, "s"),
    "speedup/b": ("leverage scores vs naive dense, paper size", 100.0, "x"),
    "speedup/d": ("greedy log det vs naive dense, paper size", 100.0, "x"),
    "b@large": ("all leverage scores, N = 100, 25,000 candidates", 10.0, "s"),
    "b@large/mem": ("peak memory of the leverage scores, large size", 4.0 * 2**30, "B"),
    # issue 30 (real time): the estimators section's long trial and the streams section, wall-time medians
    "fixed-lag@100": ("fixed-lag ms per step / the filter's, nonlinear world, 100 steps", 3.0, "ratio"),
    "kitti/leverage": ("KITTI: leverage selection a frame (the selector; median)", 0.005, "s"),
    "kitti/lazy-greedy": ("KITTI: lazy greedy selection a frame (the selector; median)", 0.050, "s"),
    "kitti/fixed-lag": ("KITTI: stereo fixed-lag update a frame at k = 50 (median)", 0.010, "s"),
    "kitti/fixed-lag/ate": ("KITTI: stereo fixed-lag ATE / stereo iSAM2's, same frames", 1.05, "ratio"),
    "euroc/leverage": ("EuRoC: leverage selection a keyframe (the selector; median)", 0.002, "s"),
    "euroc/vio-isam2": ("EuRoC: vio-isam2 update a keyframe, all features (median)", 0.010, "s"),
}


def _stream_values(estimators: EstimatorsSection | None, streams: dict[str, Any] | None) -> dict[str, float | None]:
    """The measured values of the issue-30 targets (None where the section or its part did not run)."""
    def med(stream: str, *path: str) -> float | None:
        node: Any = (streams or {}).get(stream)
        for key in path:
            node = node.get(key) if isinstance(node, dict) else None
        return None if not isinstance(node, dict) or node.get("median") is None else node["median"] / 1e3

    est = (streams or {}).get("kitti", {}).get("estimators", {}) if isinstance(streams, dict) else {}
    ate = None
    if {"stereo-isam2", "stereo-fixed-lag"} <= set(est) and est["stereo-isam2"]["ate_m"]:
        ate = est["stereo-fixed-lag"]["ate_m"] / est["stereo-isam2"]["ate_m"]
    long: dict[str, Any] = {}  # the longest trial, when longer than the section's steps (the full run's 100 steps)
    if estimators is not None and estimators.by_steps and estimators.steps is not None:
        n = max(estimators.by_steps, key=int)
        long = estimators.by_steps[n].get("nonlinear", {}) if int(n) > estimators.steps else {}
    return {
        "fixed-lag@100": long["fixed-lag"].ratio_to_filter if "fixed-lag" in long else None,
        "kitti/leverage": med("kitti", "leverage", "selection_ms_per_frame"),
        "kitti/lazy-greedy": med("kitti", "lazy-greedy", "selection_ms_per_frame"),
        "kitti/fixed-lag": med("kitti", "estimators", "stereo-fixed-lag", "ms_per_frame"),
        "kitti/fixed-lag/ate": ate,
        "euroc/leverage": med("euroc", "leverage", "selection_ms_per_frame"),
        "euroc/vio-isam2": med("euroc", "estimators", "vio-isam2", "ms_per_frame"),
    }

def targets_table(rows: list[Row], naive: NaiveSection | None, large_mem: float | None,
                  estimators: EstimatorsSection | None = None, streams: dict[str, Any] | None = None) -> list[TargetRow]:
    """One row per target of :data:`TARGETS`: measured value, limit, unit and status (nothing printed)."""
    def med(op, size, k=None):
        return next((r.median_s for r in rows if r.op == op and r.size == size and r.k == k), None)

    ok = naive is not None and naive.ok
    values = {
        "a@paper-2500": med("a", "paper-2500"),
        "b@paper-2500": med("b", "paper-2500"),
        "d@paper-2500/k100": med("d", "paper-2500", 100),
        "e@paper-2500/k100": med("e", "paper-2500", 100),
        "g/leverage": med("g", "case-study/leverage"),
        "g/uniform": med("g", "case-study/uniform"),
        "g/greedy": med("g", "case-study/greedy"),
        "speedup/b": naive.speedup["b"] if naive is not None and ok else None,
        "speedup/d": naive.speedup.get("D", naive.speedup["d"]) if naive is not None and ok else None,
        "b@large": med("b", "large-25000"),
        "b@large/mem": large_mem,
        **_stream_values(estimators, streams),
    }
    where = {}
    if naive is not None and ok:
        where["speedup/b"] = f" (m = {naive.m_scores})"
        where["speedup/d"] = (f" (m = {naive.m_scores}, k = {naive.k_big})" if "D" in naive.speedup
                              else f" (m = {naive.m}, k = {naive.k_logdet})")
    out = []
    for key, v in values.items():
        desc, limit, unit = TARGETS[key]
        out.append(TargetRow(target=key, description=desc + where.get(key, ""), measured=v, limit=limit, unit=unit,
                             status=status(v, limit, unit)[1]))
    return out

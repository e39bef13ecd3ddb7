"""The benchmark's speed and memory targets, and their table."""

from __future__ import annotations

from .result import NaiveSection, Row, TargetRow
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
}

def targets_table(rows: list[Row], naive: NaiveSection | None, large_mem: float | None) -> list[TargetRow]:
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

"""The benchmark's speed and memory targets, and their table."""

from __future__ import annotations

from typing import Any

from .harness import Rows, fmt_s

__all__ = ["TARGETS", "status", "targets_table", "targets_lines"]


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

def status(key: str, value: float | None) -> tuple[str, str]:
    desc, limit, unit = TARGETS[key]
    if value is None:
        return "-", "not run"
    if unit == "x":
        ok = value >= limit
        return f">= {limit:.0f}x", ("PASS" if ok else f"MISS ({value / limit:.2f} of the target)")
    if unit == "B":
        ok = value <= limit
        return f"<= {limit / 2**30:.0f} GiB", ("PASS" if ok else f"MISS ({value / limit:.2f}x the limit)")
    ok = value <= limit
    return f"<= {fmt_s(limit)}", ("PASS" if ok else f"MISS ({value / limit:.2f}x the limit)")


def targets_table(rows: Rows, naive: dict[str, Any] | None, large_mem: float | None) -> list[dict[str, Any]]:
    """One row per target of :data:`TARGETS`: measured value, limit, unit and status (nothing printed)."""
    def med(op, size, k=None):
        r = rows.find(op, size, k)
        return None if r is None else r["median_s"]

    values = {
        "a@paper-2500": med("a", "paper-2500"),
        "b@paper-2500": med("b", "paper-2500"),
        "d@paper-2500/k100": med("d", "paper-2500", 100),
        "e@paper-2500/k100": med("e", "paper-2500", 100),
        "g/leverage": med("g", "case-study/leverage"),
        "g/uniform": med("g", "case-study/uniform"),
        "g/greedy": med("g", "case-study/greedy"),
        "speedup/b": None if not naive or not naive.get("ok") else naive["speedup"]["b"],
        "speedup/d": None if not naive or not naive.get("ok") else naive["speedup"].get("D", naive["speedup"]["d"]),
        "b@large": med("b", "large-25000"),
        "b@large/mem": large_mem,
    }
    where = {}
    if naive and naive.get("ok"):
        where["speedup/b"] = f" (m = {naive['m_scores']})"
        where["speedup/d"] = (f" (m = {naive['m_scores']}, k = {naive['k_big']})" if "D" in naive["speedup"]
                              else f" (m = {naive['m']}, k = {naive['k_logdet']})")
    out = []
    for key, v in values.items():
        desc, limit, unit = TARGETS[key]
        out.append({"target": key, "description": desc + where.get(key, ""), "measured": v, "limit": limit,
                    "unit": unit, "status": status(key, v)[1]})
    return out


def targets_lines(table: list[dict[str, Any]]) -> list[str]:
    """The printed table of :func:`targets_table`'s rows: a header, then one line per target."""
    lines = [f"{'target':<66} {'measured':>12} {'target':>10}  status"]
    for row in table:
        v, unit = row["measured"], row["unit"]
        tgt, st = status(row["target"], v)
        shown = "-" if v is None else (f"{v:.0f}x" if unit == "x" else f"{v / 2**30:.2f} GiB" if unit == "B" else fmt_s(v))
        lines.append(f"{row['description']:<66} {shown:>12} {tgt:>10}  {st}")
    return lines


#: The benchmark's sections, in the order they run (``--only`` picks some).

"""The tables of docs/nonlinear.md's planner study, from a sweep folder of examples/planner_claims.toml.

    python docs/studies/planner_tables.py FOLDER [--seeds N]

Reads FOLDER/results.sqlite (a consistent copy through SQLite's backup, so a running sweep may go on) and prints,
as markdown: the paired per-seed ratio of each pair of methods within each planner, and of planner camera/paper per
method, for ``mean_theta`` and ``mean_psi`` (Student-t 95% intervals of :func:`netfeat.stats.paired_ratio`; bold
where the interval excludes 1), over the seeds that every trial of the table finished; then each method's mean
NEES per dof (``nees_mean / 3N``) and candidates per step.  With ``--seeds N`` only the first N such seeds.
"""

from __future__ import annotations

import argparse
import sqlite3
import sys

import numpy as np

from netfeat.stats import paired_ratio

METHODS = ("leverage", "greedy", "uniform")
PAIRS = (("leverage", "uniform"), ("greedy", "uniform"), ("leverage", "greedy"))
PLANNERS = ("camera", "paper")
METRICS = ("mean_theta", "mean_psi")


def _rows(folder: str) -> list[dict]:
    src = sqlite3.connect(f"file:{folder}/results.sqlite?mode=ro", uri=True)
    db = sqlite3.connect(":memory:")
    src.backup(db)
    db.row_factory = sqlite3.Row
    return [dict(r) for r in db.execute("select * from trials where status = 'ok'")]


def _cell(a: np.ndarray, b: np.ndarray) -> str:
    iv = paired_ratio(a, b)
    text = f"{iv.mean:.3f} [{iv.low:.3f}, {iv.high:.3f}]"
    return f"**{text}**" if iv.high < 1 or iv.low > 1 else text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder")
    ap.add_argument("--seeds", type=int, default=None)
    a = ap.parse_args(argv)
    rows = _rows(a.folder)
    by = {(r["planner"], r["method"], r["seed"]): r for r in rows}
    seeds = sorted(s for s in {r["seed"] for r in rows}
                   if all((p, m, s) in by for p in PLANNERS for m in METHODS))[: a.seeds]
    if len(seeds) < 2:
        print(f"{a.folder}: {len(seeds)} complete seeds; a paired interval needs 2", file=sys.stderr)
        return 2

    def col(p: str, m: str, k: str) -> np.ndarray:
        return np.array([by[(p, m, s)][k] for s in seeds], dtype=float)

    print(f"{len(seeds)} seeds ({seeds[0]}-{seeds[-1]}{', not consecutive' if seeds[-1] - seeds[0] + 1 != len(seeds) else ''})\n")
    print("| planner | pair | theta | psi |\n|---|---|---|---|")
    for p in PLANNERS:
        for x, y in PAIRS:
            print(f"| {p} | {x}/{y} | " + " | ".join(_cell(col(p, x, k), col(p, y, k)) for k in METRICS) + " |")
    print("\n| method | camera/paper theta | camera/paper psi | mean NEES per dof camera, paper | candidates camera, paper |")
    print("|---|---|---|---|---|")
    for m in METHODS:
        nees = ", ".join(f"{np.mean(col(p, m, 'nees_mean') / (3 * col(p, m, 'robots'))):.3f}" for p in PLANNERS)
        cands = ", ".join(f"{np.mean(col(p, m, 'mean_candidates')):.2f}" for p in PLANNERS)
        cells = " | ".join(_cell(col("camera", m, k), col("paper", m, k)) for k in METRICS)
        print(f"| {m} | {cells} | {nees} | {cands} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())

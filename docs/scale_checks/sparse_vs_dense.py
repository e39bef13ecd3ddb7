"""Sparse against dense leverage scores on one problem file, interleaved in one process (N = 100).

    netfeat problem random --robots 100 --horizon 10 --landmarks-per-robot 10 -o p100.npz
    python docs/scale_checks/sparse_vs_dense.py p100.npz 7

Each round times ``leverage_scores(p, solver="dense")``, then the band ordering alone, then
``solver="sparse"`` with the ordering recomputed (it is cached on the problem otherwise).
Prints the times, the best-against-best and median ratios, and the largest score difference.
"""

import sys
import time

import numpy as np

from netfeat.io import load_problem
from netfeat.scores import leverage_scores

p = load_problem(sys.argv[1])
rounds = int(sys.argv[2]) if len(sys.argv) > 2 else 5
td, ts, to = [], [], []
for _ in range(rounds):
    t = time.perf_counter()
    d = leverage_scores(p, solver="dense")
    td.append(time.perf_counter() - t)
    p.__dict__.pop("ordering", None)  # the cached Problem.ordering
    t = time.perf_counter()
    p.ordering
    to.append(time.perf_counter() - t)
    p.__dict__.pop("ordering", None)  # the cached Problem.ordering
    t = time.perf_counter()
    s = leverage_scores(p, solver="sparse")
    ts.append(time.perf_counter() - t)
print("dense  ", np.round(td, 3))
print("sparse ", np.round(ts, 3), "(ordering", np.round(to, 3), ")")
print(f"best against best {min(ts) / min(td):.2f}, median ratio {np.median(np.array(ts) / np.array(td)):.2f}, "
      f"max |r_sparse - r_dense| = {np.abs(d.r - s.r).max():.2e}")

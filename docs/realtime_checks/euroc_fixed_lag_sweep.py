# EuRoC V1_01 shipped 30 s: vio-isam2 against vio-fixed-lag (1, 3, 6 s), seed 0. Usage: PYTHONPATH=src python docs/realtime_checks/euroc_fixed_lag_sweep.py
import sys, time, numpy as np
from netfeat.datasets import load_euroc_v1_01
from netfeat.streams.vio import run_vio
from netfeat.experiments.vio.study import score_run
s = load_euroc_v1_01()
for method, k in [("all", None), ("leverage", 20)]:
    for est, opts in [("vio-isam2", {}), ("vio-fixed-lag", {"lag_seconds": 1.0}), ("vio-fixed-lag", {"lag_seconds": 3.0}), ("vio-fixed-lag", {"lag_seconds": 6.0})]:
        t0 = time.perf_counter()
        r = run_vio(s, method, k, 0, 10, estimator=est, estimator_options=opts)
        sc = score_run(r, s)
        kf = r.keyframe
        print(method, k, est, opts, "failed", r.failed, r.failure[:80], {a: (round(b, 4) if b else b) for a, b in sc.items()}, "est cpu ms med kf %.2f p95 %.2f" % (1e3*np.median(r.estimator_cpu_s[kf]), 1e3*np.percentile(r.estimator_cpu_s[kf], 95)), "wall %.0f" % (time.perf_counter()-t0), flush=True)

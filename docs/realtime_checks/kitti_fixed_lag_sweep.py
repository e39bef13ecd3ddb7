# KITTI 00 shipped frames: stereo iSAM2 against stereo fixed-lag (lag 5, 10), seed 0. Usage: PYTHONPATH=src python docs/realtime_checks/kitti_fixed_lag_sweep.py 0-153
import sys, time, numpy as np
from netfeat.datasets import load_kitti00
from netfeat.streams.stereo import run_stream, StreamPlanner
from netfeat.experiments.stereo.study import score
s = load_kitti00(sys.argv[1])
pl = StreamPlanner(s, 10)
for method, k in [("leverage", 20), ("leverage", 50), ("uniform", 50)]:
    for est, opts in [("stereo-isam2", {}), ("stereo-fixed-lag", {"lag": 5}), ("stereo-fixed-lag", {"lag": 10})]:
        r = run_stream(s, method, k, 0, 10, planner=pl, estimator=est, estimator_options=opts)
        sc = score(r, s)
        print(sys.argv[1], method, k, est, opts.get("lag"), "ate %.4f" % sc.metrics["ate_m"], "est cpu ms med %.2f p95 %.2f wall med %.2f" % (1e3*np.median(r.estimator_cpu_s), 1e3*np.percentile(r.estimator_cpu_s, 95), 1e3*np.median(r.estimator_s)), "sel cpu ms med %.1f" % (1e3*np.median(r.selection_cpu_s)), flush=True)

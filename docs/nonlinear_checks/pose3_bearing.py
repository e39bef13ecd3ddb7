"""iSAM2 with GTSAM's own bearing factor: robots as ``Pose3`` with their known attitude held by a tight prior.

    python docs/nonlinear_checks/pose3_bearing.py 40

:class:`netfeat.estimation.isam2.TeamISAM2` keeps each robot as a ``Point3`` and its nonlinear
bearings as a Python ``CustomFactor``; :class:`netfeat.estimation.isam2_pose3.TeamISAM2Pose3` (the
case study's nonlinear back end) makes every robot a ``Pose3`` of known attitude and uses GTSAM's
``BearingFactor3D``.  This check runs the paper's size in the
nonlinear world, interleaved with the shipped back end and the filter in one process, each iSAM2 with
Gauss-Newton and with dogleg steps, and prints ms per step of each (the estimator's share) and iSAM2's
graph error against batch LM's on its own graph.
"""

import sys
import time

import numpy as np

from netfeat._linalg import blas_threads
from netfeat.estimation.isam2 import TeamISAM2
from netfeat.estimation.isam2_pose3 import TeamISAM2Pose3
from netfeat.simulation import loop as casestudy
from netfeat.scenarios.paper import PaperScenario

def _run(sc: PaperScenario, steps: int, pose3: bool, dogleg: bool = False):
    original = casestudy.estimator_for
    if sc.estimator == "isam2":
        def make(s, mean, cov):
            cls = TeamISAM2Pose3 if pose3 else TeamISAM2
            return cls(mean, cov, relinearize_threshold=s.relinearize_threshold, relinearize_skip=s.isam2_relinearize_skip,
                       max_iterations=s.isam2_max_iterations, landmark_prior_std=s.max_range, landmark_init="planner",
                       dogleg=dogleg)
        casestudy.estimator_for = make
    try:
        lp = casestudy.TrialLoop(sc)
    finally:
        casestudy.estimator_for = original
    ms, nees = [], []
    for _ in range(steps):
        _, ids = lp.select(lp.plan())
        t0 = time.perf_counter()
        lp.advance(ids)
        mu, _, H = lp.filter.estimate()
        ms.append(time.perf_counter() - t0)
        e = (lp.x - mu).ravel()
        nees.append(float(e @ H @ e))
    ms = np.array(ms[1:]) * 1e3
    gap = ""
    if sc.estimator == "isam2":
        a, b = lp.filter.graph_errors()
        gap = f", graph error {(a - b) / b:+.1e} of LM's, {np.mean(lp.filter.iterations[1:]):.1f} updates/step"
    return f"mean {ms.mean():6.1f} ms, median {np.median(ms):6.1f}, last quarter {ms[3 * len(ms) // 4:].mean():6.1f}; final NEES/dof {nees[-1] / (3 * sc.robots):.2f}{gap}"


if __name__ == "__main__":
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 40
    base = PaperScenario(world="nonlinear", steps=steps)
    with blas_threads(1):
        for rnd in range(int(sys.argv[2]) if len(sys.argv) > 2 else 2):
            print("filter                     ", _run(base, steps, False), flush=True)
            for dogleg in (False, True):
                step = "dogleg      " if dogleg else "Gauss-Newton"
                print(f"isam2 Point3+Custom {step}", _run(base.replace(estimator="isam2"), steps, False, dogleg), flush=True)
                print(f"isam2 Pose3+Bearing {step}", _run(base.replace(estimator="isam2"), steps, True, dogleg), flush=True)

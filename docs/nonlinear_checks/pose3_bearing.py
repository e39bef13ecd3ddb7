"""iSAM2 with GTSAM's own bearing factor: robots as ``Pose3`` with their known attitude held by a tight prior.

    python docs/nonlinear_checks/pose3_bearing.py 40

The shipped back end (:class:`netfeat.estimation.isam2.TeamISAM2`) keeps each robot as a ``Point3`` and
its nonlinear bearings as a Python ``CustomFactor``, because GTSAM's ``BearingFactor3D`` needs a
``Pose3``.  This check builds the exact alternative the GTSAM wheel offers: every robot state is a
``Pose3`` whose rotation is the planned camera rotation, held by the motion and link factors' rotation
part with standard deviation ``ROT_SIGMA``; motion and links are ``BetweenFactorPose3`` (their
translation noise rotated into the body frame, where a ``Pose3``'s local coordinates put it); the
bearings are ``BearingFactor3D`` with a ``Unit3`` measurement (error: the measurement's local
coordinates, the same tangent-plane model to first order, in C++).  It runs the paper's size in the
nonlinear world, interleaved with the shipped back end and the filter in one process, and prints ms
per step of each (the estimator's share) and iSAM2's graph error against batch LM's on its own graph.
"""

import sys
import time

import gtsam
import numpy as np

from netfeat._linalg import blas_threads
from netfeat.estimation.isam2 import TeamISAM2
from netfeat.experiments import casestudy
from netfeat.scenarios.paper import PaperScenario

#: Standard deviation (rad) of the rotation part of the motion, link and prior factors: the known
#: attitude, 1e-4 of a bearing's noise (0.012 rad) and still far from GTSAM's indeterminate range.
ROT_SIGMA = 1e-6


def _noise(cov3: np.ndarray, R: np.ndarray):
    """6x6 ``Pose3`` noise: tight rotation, translation covariance ``R^T cov3 R`` (body frame)."""
    C = np.zeros((6, 6))
    C[:3, :3] = ROT_SIGMA**2 * np.eye(3)
    C[3:, 3:] = R.T @ cov3 @ R
    return gtsam.noiseModel.Gaussian.Covariance(C)


class Pose3ISAM2(TeamISAM2):
    """The shipped back end with ``Pose3`` robots and ``BearingFactor3D`` bearings (zero camera offset)."""

    def __init__(self, mean, covariance, **kw):
        self._rot: dict[int, np.ndarray] = {}  # robot key -> Pose3 rotation
        self._motion: list = []
        self._links: list = []
        self._bearings_pending: list = []  # bearings of landmarks already in the graph, added at commit
        self._start = (np.asarray(mean, dtype=float).copy(), np.asarray(covariance, dtype=float))
        super().__init__(mean, covariance, **kw)

    def predict(self, control, process_noise, transition=None):
        self._motion = [(np.asarray(control, dtype=float)[i], process_noise[3 * i:3 * i + 3, 3 * i:3 * i + 3])
                        for i in range(self.N)]
        self._mu = self._mu + np.asarray(control, dtype=float)
        self.k += 1

    def update_relative(self, weights, measurements):
        self._links = [(i, j, np.asarray(xi, dtype=float), float(weights[i, j])) for (i, j), xi in measurements.items()]

    def update_unit_bearings(self, observations, sigma_angle, map_points, camera_offset=None):
        self.sigma_angle = float(sigma_angle)
        noise = gtsam.noiseModel.Isotropic.Sigma(2, sigma_angle)
        for i, l, R, m in observations:
            xk = self._x(self.k, int(i))
            self._rot[xk] = np.asarray(R, dtype=float)
            key = self._track_key(int(l))
            tr = self._add_bearing(int(l), gtsam.BearingFactor3D(xk, key, gtsam.Unit3(np.asarray(m, dtype=float)), noise))
            if tr is not None:
                tr.rays.append((xk, np.zeros(3), R @ m))
                tr.sigma_angle = float(sigma_angle)
                if tr.map_point is None:
                    tr.map_point = np.asarray(map_points[l], dtype=float)

    def _build_step(self):
        """The step's Pose3 values, motion and link factors (rotations known now from the bearings)."""
        self._graph = gtsam.NonlinearFactorGraph()  # drops the Point3 prior the base class made at k = 0
        self._values = gtsam.Values()
        keys = [self._x(self.k, i) for i in range(self.N)]
        for i, key in enumerate(keys):
            prev = self._x(self.k - 1, i) if self.k else None
            R = self._rot.setdefault(key, self._rot.get(prev, np.eye(3)) if prev is not None else np.eye(3))
            self._values.insert(key, gtsam.Pose3(gtsam.Rot3(R), self._mu[i]))
            if self.k == 0:
                mu0, cov = self._start
                self._graph.add(gtsam.PriorFactorPose3(key, gtsam.Pose3(gtsam.Rot3(R), mu0[i]), _noise(cov[3 * i:3 * i + 3, 3 * i:3 * i + 3], R)))
            else:
                u, Q = self._motion[i]
                Rp = self._rot[prev]
                rel = gtsam.Pose3(gtsam.Rot3(Rp.T @ R), Rp.T @ u)
                self._graph.add(gtsam.BetweenFactorPose3(prev, key, rel, _noise(Q, R)))
        for i, j, xi, w in self._links:
            Ri, Rj = self._rot[keys[i]], self._rot[keys[j]]
            rel = gtsam.Pose3(gtsam.Rot3(Rj.T @ Ri), Rj.T @ xi)
            self._graph.add(gtsam.BetweenFactorPose3(keys[j], keys[i], rel, _noise(np.eye(3) / w, Ri)))
        for f in self._bearings_pending:
            self._graph.add(f)
        self._links, self._bearings_pending = [], []

    def _add_bearing(self, landmark, factor):
        self._track_key(landmark)
        if landmark in self._pending:
            self._pending[landmark].factors.append(factor)
            return self._pending[landmark]
        self._bearings_pending.append(factor)
        return None

    def commit(self):
        self._build_step()
        super().commit()

    def _point(self, key):
        if self._values.exists(key):
            return self._values.atPose3(key).translation()
        return self.isam.calculateEstimatePose3(key).translation()

    def _position(self, values, key):
        return values.atPose3(key).translation()

    def estimate(self):
        if self._cache is None:
            keys = [self._x(self.k, i) for i in range(self.N)]
            jm = self.isam.jointMarginalCovariance(keys)
            rot = [self._rot[k] for k in keys]
            cov = np.block([[rot[a] @ jm.at(ka, kb)[3:, 3:] @ rot[b].T for b, kb in enumerate(keys)] for a, ka in enumerate(keys)])
            cov = 0.5 * (cov + cov.T)
            H = np.linalg.inv(cov)
            self._cache = (self._mu.copy(), cov, 0.5 * (H + H.T))
        mu, cov, H = self._cache
        return mu.copy(), cov.copy(), H.copy()


def _run(sc: PaperScenario, steps: int, pose3: bool):
    original = casestudy.make_estimator
    if pose3:
        def make(s, mean, cov):
            return Pose3ISAM2(mean, cov, relinearize_threshold=s.relinearize_threshold, relinearize_skip=s.isam2_relinearize_skip,
                              max_iterations=s.isam2_max_iterations, landmark_prior_std=s.max_range, landmark_init="planner")
        casestudy.make_estimator = make
    try:
        lp = casestudy._Loop(sc)
    finally:
        casestudy.make_estimator = original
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
        for rnd in range(2):
            print("filter             ", _run(base, steps, False), flush=True)
            print("isam2 Point3+Custom", _run(base.replace(estimator="isam2"), steps, False), flush=True)
            print("isam2 Pose3+Bearing", _run(base.replace(estimator="isam2"), steps, True), flush=True)

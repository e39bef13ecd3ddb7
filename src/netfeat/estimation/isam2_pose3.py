"""iSAM2 with GTSAM's own bearing factor: each robot a ``Pose3`` whose attitude is the known one.

:class:`TeamISAM2Pose3` is :class:`~netfeat.estimation.isam2.TeamISAM2` (same tracks, landmark rule,
iterations and interface) with every robot state a ``Pose3``.  Its rotation is the camera's
world-from-camera rotation ``R`` at that step (known: eq. Euler_angles), held by the rotation part
of the prior, motion and link factors with standard deviation :data:`ROT_SIGMA`; their translation
part is the model of the ``Point3`` graph in the body frame, where a ``Pose3``'s local coordinates
put it:

* prior and motion: ``PriorFactorPose3``, ``BetweenFactorPose3(x(k), x(k+1), (R_k^T R_k+1, R_k^T u))``
  with translation covariance ``R^T Lambda R`` (eq. robot_dynamics_team);
* links ``x_i - x_j = xi_ij`` (eq. relative_meas): ``BetweenFactorPose3(x_j, x_i, (R_j^T R_i, R_j^T xi))``,
  covariance ``I_3 / w_ij``;
* bearings: ``BearingFactor3D(x, y, Unit3(m))``, noise ``sigma_angle I_2``: the bearing ``R^T (y - t) /
  ||y - t||`` against the measured unit vector in the measurement's tangent plane, in C++.

The bearing error is GTSAM's ``Unit3`` local coordinates where the ``Point3`` back end uses
``B_m h``: the same to first order in the noise, with the same information.  In C++ it makes the
nonlinear error evaluations that a dogleg step needs cheap (a Python ``CustomFactor`` is called for
every factor of the graph at each such evaluation; docs/nonlinear.md measures both).  The camera
must sit at the robot (zero camera offset, as in the case study).
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from .isam2 import TeamISAM2, check_transition

__all__ = ["TeamISAM2Pose3", "ROT_SIGMA"]

#: Standard deviation (rad) of the rotation part of the prior, motion and link factors: the known
#: attitude.  A thirtieth of the smallest angular noise tested (0.003 rad; 1/120 of the default
#: 0.012), so a rotation takes up at most about 1/900 of a bearing's information.  1e-6 made GTSAM's
#: elimination indeterminate (at sigma_angle 0.003, beta 5, step 36), which 1e-4 does not.
ROT_SIGMA = 1e-4


class TeamISAM2Pose3(TeamISAM2):
    """:class:`~netfeat.estimation.isam2.TeamISAM2` with ``Pose3`` robots and ``BearingFactor3D`` bearings.

    Same parameters; the nonlinear world only (unit bearings with a zero camera offset).  A robot
    that sees nothing at a step keeps its last rotation (any fixed rotation is exact there).
    """

    def __init__(self, mean: np.ndarray, covariance: np.ndarray, **kwargs):
        self._rot: dict[int, np.ndarray] = {}  # robot key -> its Pose3 rotation
        self._motion: list[tuple[np.ndarray, np.ndarray]] = []
        self._links: list[tuple[int, int, np.ndarray, float]] = []
        self._bearings: list = []  # bearings of landmarks already in the graph, added at commit
        cov = np.asarray(covariance, dtype=float)
        N = np.asarray(mean).shape[0]
        if np.any(cov[np.kron(np.eye(N), np.ones((3, 3))) == 0]):
            raise ConfigError("The Pose3 iSAM2 back end needs a block-diagonal initial covariance.")
        self._start = (np.array(mean, dtype=float), cov)
        super().__init__(mean, covariance, **kwargs)

    def _noise(self, cov3: np.ndarray, R: np.ndarray):
        """6x6 ``Pose3`` noise: rotation ``ROT_SIGMA``, translation covariance ``R^T cov3 R`` (body frame)."""
        C = np.zeros((6, 6))
        C[:3, :3] = ROT_SIGMA**2 * np.eye(3)
        C[3:, 3:] = R.T @ cov3 @ R
        return self._g.noiseModel.Gaussian.Covariance(C)

    def predict(self, control: np.ndarray, process_noise: np.ndarray, transition: np.ndarray | None = None) -> None:
        """Motion step (factors made at :meth:`commit`, once this step's rotations are known)."""
        check_transition(transition)
        u = np.asarray(control, dtype=float)
        self._motion = [(u[i], process_noise[3 * i:3 * i + 3, 3 * i:3 * i + 3]) for i in range(self.N)]
        self._mu = self._mu + u
        self.k += 1

    def update_relative(self, weights: np.ndarray, measurements: dict[tuple[int, int], np.ndarray]) -> None:
        """Links ``x_i - x_j = xi_ij`` with information ``w_ij I_3`` (factors made at :meth:`commit`)."""
        self._links = [(i, j, np.asarray(xi, dtype=float), float(weights[i, j])) for (i, j), xi in measurements.items()]

    def update_bearing(self, robot: int, landmark: int, jacobian: np.ndarray, z: np.ndarray, sigma: float) -> None:
        """Refused: linear bearings belong to the ``Point3`` back end."""
        raise ConfigError("The Pose3 iSAM2 back end takes unit bearings (the nonlinear world) only.")

    def update_unit_bearings(self, observations, sigma_angle: float, map_points: dict[int, np.ndarray],
                             camera_offset: np.ndarray | None = None) -> None:
        """One ``BearingFactor3D`` per ``(robot, landmark, R, m)``; the robot's rotation at this step is ``R``.

        The tracks as :meth:`TeamISAM2.update_unit_bearings`; a bearing of a landmark already in
        the graph waits for :meth:`commit`, which adds the step's ``Pose3`` values first.
        """
        if camera_offset is not None and np.any(np.asarray(camera_offset) != 0):
            raise ConfigError("The Pose3 iSAM2 back end needs the camera at the robot (zero camera_offset).")
        self._bearing_noise = self._g.noiseModel.Isotropic.Sigma(2, sigma_angle)
        for i, _, R, _ in observations:
            self._rot[self._x(self.k, int(i))] = np.asarray(R, dtype=float)
        super().update_unit_bearings(observations, sigma_angle, map_points, None)

    def _unit_bearing_factor(self, x_key: int, y_key: int, rotation: np.ndarray, measured: np.ndarray,
                             sigma_angle: float, camera_offset: np.ndarray):
        """GTSAM's ``BearingFactor3D`` of the ``Pose3`` robot (its rotation is the camera's)."""
        return self._g.BearingFactor3D(x_key, y_key, self._g.Unit3(np.asarray(measured, dtype=float)),
                                       self._bearing_noise)

    def _add_bearing(self, landmark: int, factor):
        """A pending track buffers ``factor``; one in the graph waits for :meth:`commit`."""
        self._track_key(landmark)
        if landmark in self._pending:
            self._pending[landmark].factors.append(factor)
            return self._pending[landmark]
        self._bearings.append(factor)
        return None

    def _build_step(self) -> None:
        """This step's ``Pose3`` values, its prior or motion factors, links and bearings."""
        g = self._g
        self._graph = g.NonlinearFactorGraph()  # drops the Point3 prior of the base class at k = 0
        self._values = g.Values()
        keys = [self._x(self.k, i) for i in range(self.N)]
        for i, key in enumerate(keys):
            prev = self._x(self.k - 1, i) if self.k else None
            R = self._rot.setdefault(key, self._rot[prev] if prev is not None else np.eye(3))
            self._values.insert(key, g.Pose3(g.Rot3(R), self._mu[i]))
            if prev is None:
                mu0, cov = self._start
                self._graph.add(g.PriorFactorPose3(key, g.Pose3(g.Rot3(R), mu0[i]),
                                                   self._noise(cov[3 * i:3 * i + 3, 3 * i:3 * i + 3], R)))
            else:
                u, Q = self._motion[i]
                Rp = self._rot[prev]
                self._graph.add(g.BetweenFactorPose3(prev, key, g.Pose3(g.Rot3(Rp.T @ R), Rp.T @ u), self._noise(Q, R)))
        for i, j, xi, w in self._links:
            Ri, Rj = self._rot[keys[i]], self._rot[keys[j]]
            self._graph.add(g.BetweenFactorPose3(keys[j], keys[i], g.Pose3(g.Rot3(Rj.T @ Ri), Rj.T @ xi),
                                                 self._noise(np.eye(3) / w, Ri)))
        for f in self._bearings:
            self._graph.add(f)
        self._links, self._bearings = [], []

    def commit(self) -> None:
        """:meth:`TeamISAM2.commit` after building the step's ``Pose3`` factors."""
        self._build_step()
        super().commit()

    def _estimate_of(self, key: int) -> np.ndarray:
        return self.isam.calculateEstimatePose3(key).translation()

    def _position(self, values, key: int) -> np.ndarray:
        return values.atPose3(key).translation()

    def _team_covariance(self, keys: list[int], joint) -> np.ndarray:
        """The translation part of each ``Pose3``, rotated to the world frame: ``R_a Sigma_ab R_b^T``."""
        R = [self._rot[k] for k in keys]
        return np.block([[R[a] @ joint.at(ka, kb)[3:, 3:] @ R[b].T for b, kb in enumerate(keys)]
                         for a, ka in enumerate(keys)])

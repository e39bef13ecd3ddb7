"""GTSAM's iSAM2 as the case study's back end, beside the information filter.

The factor graph holds every team position ``x(k, i)`` (a ``Point3`` per robot and step) and one
``Point3`` per landmark *track* (a landmark selected again after a gap starts a new track, as in
:class:`~netfeat.estimation.TeamFilter`):

* the initial prior ``N(mu_0, Sigma_0)``: ``PriorFactorPoint3`` per robot (``Sigma_0`` block
  diagonal), otherwise one linear ``CustomFactor`` over the whole team;
* motion ``x(k+1, i) - x(k, i) = u_i + delta`` (eq. robot_dynamics_team): ``BetweenFactorPoint3``;
* relative measurements ``x_i - x_j = xi_ij + zeta``, information ``w_ij I_3`` (eq. relative_meas):
  ``BetweenFactorPoint3``;
* bearings.  Linear world (eq. noisy_vision_model_ith_alt): ``z = J (x - y) + eta`` with
  ``J = U R^T`` of rank 2; the factor keeps the two rows ``Q^T J`` with ``Q`` (3, 2) an orthonormal
  basis of ``range(J)`` and the noise ``sigma I_2`` (the dropped row ``u^T z`` is pure noise, so
  the information is exactly ``J^T J / sigma^2``), as GTSAM's own ``JacobianFactor`` in a
  ``LinearContainerFactor``.  Nonlinear world: the tangent-plane residual
  ``B_m h(x + R x_c, y)`` of :func:`~netfeat.estimation.measurements.bearing_residual` with its
  analytic Jacobians, noise ``sigma_angle I_2``, as a ``CustomFactor`` (GTSAM's
  ``BearingFactor3D`` needs a ``Pose3``, and the robot states here are positions).  The case
  study's nonlinear back end is :class:`~netfeat.estimation.isam2_pose3.TeamISAM2Pose3`, with
  ``Pose3`` robots of known attitude and GTSAM's ``BearingFactor3D``, which a dogleg step's error
  evaluations make 3.5x cheaper (docs/nonlinear.md).

A landmark enters the graph (with its buffered bearing factors) only once they determine it:
its information block ``sum_o A_o^T A_o`` has ``lambda_min > TRIANGULATION_RTOL * lambda_max``
(linear world), or its rays have parallax beyond the noise and meet in front of the cameras
(:func:`~netfeat.estimation.measurements.initial_point`, nonlinear world); its
initial value is the least-squares point of those factors at the current robot estimates (the
ray triangulation in the nonlinear world).  A track that ends before that is dropped: a single
bearing of an unknown landmark carries no information about the robots, which is also what the
filter's flat-prior Schur complement gives.  Linear world: one ``ISAM2.update`` per time step,
without relinearization (exact); nonlinear world: updates until converged
(:meth:`TeamISAM2.commit`).  The team's joint marginal covariance comes from
``ISAM2.jointMarginalCovariance``.

gtsam is imported when a :class:`TeamISAM2` is made, so that netfeat works without it;
:func:`require_gtsam` raises a one-line :class:`~netfeat.errors.ConfigError` when it is missing.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import ConfigError
from .filter import DEPTH_RTOL
from .gtsam_support import EstimationError, bearing_factor, linear_bearing_factor, require_gtsam
from .measurements import bearing_residual, initial_point

__all__ = ["TeamISAM2", "check_transition"]

#: Dogleg's wildfire threshold: back-substitution stops where the update changes by less than this.
#: GTSAM's dogleg default, 1e-5, re-solves far more of the tree than its Gauss-Newton default, 1e-3,
#: which is used here for both.
DOGLEG_WILDFIRE = 1e-3


#: Admission of a landmark in the linear world: the same rule as the planner's triangulability
#: test (``netfeat.models.vision.TRIANGULATION_RTOL``).
TRIANGULATION_RTOL = 1e-6


class _Track:
    """A landmark track not yet in the graph: its buffered factors and what admits it."""

    def __init__(self, key: int):
        self.key = key
        self.factors: list[Any] = []
        self.info = np.zeros((3, 3))  # linear world: sum A^T A / sigma^2
        self.rhs: list[tuple[int, np.ndarray, np.ndarray, float]] = []  # (robot key, A, b, sigma)
        # Nonlinear world: (robot key, camera shift R x_c, world direction R m) per view; the camera
        # centres are taken from the estimate when the track is tried (after the step's corrections).
        self.rays: list[tuple[int, np.ndarray, np.ndarray]] = []
        self.sigma_angle = 0.0
        self.map_point: np.ndarray | None = None  # the planner's point (its distance from the first view)

    def add_ray(self, robot_key: int, shift: np.ndarray, direction: np.ndarray, sigma_angle: float,
                map_point: np.ndarray) -> None:
        """One more view: the camera shift ``R x_c`` and world direction ``R m`` from robot ``robot_key``."""
        self.rays.append((robot_key, shift, direction))
        self.sigma_angle = float(sigma_angle)
        if self.map_point is None:
            self.map_point = np.asarray(map_point, dtype=float)


def check_transition(transition: np.ndarray | None) -> None:
    """Refuse a motion model other than ``x(k+1) = x(k) + u`` (the iSAM2 back ends' only one)."""
    if transition is not None and not np.array_equal(transition, np.eye(3)):
        raise ConfigError("The iSAM2 back end supports the transition A = I only.")


class TeamISAM2:
    """The iSAM2 smoother over the team positions and the selected landmarks, with the filter's interface.

    Parameters
    ----------
    mean : (N, 3) float array
        Initial estimate ``mu_0``.
    covariance : (3N, 3N) float array
        Initial covariance ``Sigma_0``.
    relinearize_threshold : float or None
        ``ISAM2Params.relinearizeThreshold`` (GTSAM's default 0.1); None disables
        relinearization (``enableRelinearization = False``), which is exact for the linear
        world, where every factor is linear, and spares re-eliminating the relinearized part
        of the tree.
    relinearize_skip : int
        ``ISAM2Params.relinearizeSkip``: check for relinearization every that many updates
        (GTSAM's default 10).
    landmark_prior_std : float, optional
        Nonlinear world only: a ``PriorFactorPoint3`` of this standard deviation at the
        triangulated point of each landmark entering the graph.  The case study passes the
        camera range (a landmark that was seen lies within ``max_range`` of the camera): without
        it a landmark seen from two nearby views only can drift to infinity when the robot
        estimates move (its depth is then unobservable and Gauss-Newton diverges; GTSAM reports
        an indeterminate system).  Its information, ``1 / max_range^2`` (0.03 for range 6), is
        small beside a bearing's ``1 / (sigma_angle d)^2`` (about 70).
    landmark_init : {"triangulate", "planner"}
        Nonlinear world: where a landmark enters the graph when its views do not fix its depth:
        not yet (``"triangulate"``), or on its first ray at the depth of the robots' own map point
        (``"planner"``, which needs ``landmark_prior_std``).
    max_iterations : int
        Cap on ``ISAM2.update`` calls per time step (:meth:`commit`).  With relinearization on,
        a step iterates until no variable's update exceeds ``relinearize_threshold`` (after which
        a further update would relinearize nothing) or the cap is reached; 1 is GTSAM's usual one
        update (one Gauss-Newton iteration) per step.
    dogleg : bool
        With relinearization on, each update takes a dogleg step (``ISAM2DoglegParams``, a trust
        region) rather than GTSAM's Gauss-Newton step.  Robust where a variable is weakly held,
        but at the paper's size about 9x the time per step (docs/nonlinear.md); the case study
        keeps Gauss-Newton and admits only landmarks whose depth is known instead.
    """

    def __init__(self, mean: np.ndarray, covariance: np.ndarray, relinearize_threshold: float | None = 0.1,
                 relinearize_skip: int = 10, landmark_prior_std: float | None = None,
                 landmark_init: str = "triangulate", max_iterations: int = 1, dogleg: bool = False):
        gtsam = require_gtsam()
        self._g = gtsam
        mean = np.asarray(mean, dtype=float)
        self.N = mean.shape[0]
        self.d = 3 * self.N
        params = gtsam.ISAM2Params()
        self.relinearize_threshold = relinearize_threshold
        self.max_iterations = int(max_iterations)
        self.iterations: list[int] = []  # ISAM2.update calls of each commit
        self.sigma_angle: float | None = None
        if relinearize_threshold is None:
            params.enableRelinearization = False
        else:
            params.setRelinearizeThreshold(relinearize_threshold)
            params.relinearizeSkip = int(relinearize_skip)
            if dogleg:  # Powell's dogleg (a trust region) instead of GTSAM's Gauss-Newton step
                dl = gtsam.ISAM2DoglegParams()
                dl.setWildfireThreshold(DOGLEG_WILDFIRE)
                params.setOptimizationParams(dl)
        self.isam = self._solver(params)
        self.landmark_prior_std = landmark_prior_std
        if landmark_init not in ("triangulate", "planner") or (landmark_init == "planner" and landmark_prior_std is None):
            raise ConfigError("landmark_init must be 'triangulate', or 'planner' together with a landmark_prior_std.")
        self.landmark_init = landmark_init
        self.k = 0
        self.landmarks: list[int] = []  # ids of the tracked landmarks (pending or in the graph)
        self._track: dict[int, int] = {}  # landmark id -> key of its current track
        self._pending: dict[int, _Track] = {}
        self._in_graph: set[int] = set()
        self._next_track = 0
        self._graph = gtsam.NonlinearFactorGraph()
        self._values = gtsam.Values()
        self._cache: tuple | None = None
        self._mu = mean.copy()
        cov = np.asarray(covariance, dtype=float)
        keys = [self._x(0, i) for i in range(self.N)]
        for i, key in enumerate(keys):
            self._values.insert(key, mean[i])
        mask = np.kron(np.eye(self.N), np.ones((3, 3))) == 0
        if not np.any(cov[mask]):
            for i, key in enumerate(keys):
                self._graph.add(gtsam.PriorFactorPoint3(key, mean[i], gtsam.noiseModel.Gaussian.Covariance(cov[3 * i:3 * i + 3, 3 * i:3 * i + 3])))
        else:
            mu0 = mean.ravel()

            def prior(this, values, H):
                if H is not None:
                    for j in range(self.N):
                        Hj = np.zeros((self.d, 3))
                        Hj[3 * j:3 * j + 3] = np.eye(3)
                        H[j] = Hj
                return np.concatenate([values.atPoint3(k) for k in keys]) - mu0

            self._graph.add(gtsam.CustomFactor(gtsam.noiseModel.Gaussian.Covariance(cov), keys, prior))
        self.commit()

    def _solver(self, params):
        """The incremental solver: ``gtsam.ISAM2(params)`` (a fixed-lag smoother puts its own here)."""
        return self._g.ISAM2(params)

    # -- keys ------------------------------------------------------------------
    def _x(self, k: int, i: int) -> int:
        return self._g.symbol("x", self.N * k + i)

    def _track_key(self, landmark: int) -> int:
        if landmark not in self._track:
            self._track[landmark] = self._g.symbol("l", self._next_track)
            self._next_track += 1
            self._pending[landmark] = _Track(self._track[landmark])
            self.landmarks.append(int(landmark))
        return self._track[landmark]

    def _add_bearing(self, landmark: int, factor) -> _Track | None:
        key = self._track_key(landmark)
        if landmark in self._pending:
            self._pending[landmark].factors.append(factor)
            return self._pending[landmark]
        self._graph.add(factor)
        assert key in self._in_graph
        return None

    # -- the filter's interface ------------------------------------------------
    def marginalize_landmarks(self, keep) -> None:
        """End the track of every landmark not in ``keep`` (its variable stays in the smoother).

        Parameters
        ----------
        keep : iterable of int
            Ids of the landmarks to go on tracking; a later bearing of another landmark starts a
            new track (a new key).
        """
        keep = set(int(k) for k in keep)
        for l in [l for l in self.landmarks if l not in keep]:
            self._pending.pop(l, None)
            del self._track[l]
        self.landmarks = [l for l in self.landmarks if l in keep]

    def predict(self, control: np.ndarray, process_noise: np.ndarray, transition: np.ndarray | None = None) -> None:
        """Motion step: ``BetweenFactorPoint3`` ``x(k+1, i) - x(k, i) = u_i`` with covariance ``Lambda_i``.

        Parameters
        ----------
        control : (N, 3) float array
            ``u``: each robot's commanded displacement over the step.
        process_noise : (3N, 3N) float array
            The team's process-noise covariance; robot ``i``'s diagonal (3, 3) block is ``Lambda_i``
            (blocks between robots are not read).
        transition : (3, 3) float array, optional
            Must be None or the identity.

        Raises
        ------
        ConfigError
            When ``transition`` is not the identity (this back end's motion factors have ``A = I``).
        """
        check_transition(transition)
        g = self._g
        u = np.asarray(control, dtype=float)
        for i in range(self.N):
            noise = g.noiseModel.Gaussian.Covariance(process_noise[3 * i:3 * i + 3, 3 * i:3 * i + 3])
            self._graph.add(g.BetweenFactorPoint3(self._x(self.k, i), self._x(self.k + 1, i), u[i], noise))
            self._values.insert(self._x(self.k + 1, i), self._mu[i] + u[i])
        self._mu = self._mu + u
        self.k += 1

    def update_relative(self, weights: np.ndarray, measurements: dict[tuple[int, int], np.ndarray]) -> None:
        """``x_i - x_j = xi_ij`` with information ``w_ij I_3``: ``BetweenFactorPoint3(x_j, x_i, xi_ij)``.

        Parameters
        ----------
        weights : (N, N) float array
            ``w_ij``: each measured pair's information weight (noise sigma ``w_ij^-1/2``).
        measurements : dict of (int, int) to (3,) float array
            ``{(i, j): xi_ij}``, the measured ``x_i - x_j`` of each linked pair this step.
        """
        g = self._g
        for (i, j), xi in measurements.items():
            noise = g.noiseModel.Isotropic.Sigma(3, float(weights[i, j]) ** -0.5)
            self._graph.add(g.BetweenFactorPoint3(self._x(self.k, j), self._x(self.k, i), np.asarray(xi, dtype=float), noise))

    def update_bearing(self, robot: int, landmark: int, jacobian: np.ndarray, z: np.ndarray, sigma: float) -> None:
        """Linear bearing ``z = J (x - y) + eta``: the two rows of ``range(J)``, noise ``sigma I_2``.

        Parameters
        ----------
        robot : int
            The observing robot, ``0 <= robot < N``.
        landmark : int
            The observed landmark's id (a new one starts a track).
        jacobian : (3, 3) float array
            ``J``, of rank 2; its range's orthonormal basis ``Q`` (3, 2) projects the factor to ``Q^T J``.
        z : (3,) float array
            The measured bearing (projected to ``Q^T z``).
        sigma : float
            The noise's standard deviation per component.
        """
        U, sv, _ = np.linalg.svd(jacobian)
        Q = U[:, :2]  # range(J): J = U R^T has rank 2
        A, b = Q.T @ jacobian, Q.T @ z
        xk = self._x(self.k, int(robot))
        key = self._track_key(int(landmark))
        tr = self._add_bearing(int(landmark), linear_bearing_factor(self._g, xk, key, A, b, sigma))
        if tr is not None:
            tr.info += A.T @ A / sigma**2
            tr.rhs.append((xk, A, b, sigma))

    def update_unit_bearings(self, observations, sigma_angle: float, map_points: dict[int, np.ndarray],
                             camera_offset: np.ndarray | None = None) -> None:
        """Nonlinear bearings: one factor (``_unit_bearing_factor``) per ``(robot, landmark, R, m)``.

        A new track's factors wait (pending) until its views determine the landmark; then they enter the graph.

        Parameters
        ----------
        observations : iterable of (int, int, (3, 3) float array, (3,) float array)
            ``(robot, landmark, R, m)``: world-from-camera rotation and measured unit bearing (camera frame).
        sigma_angle : float
            Angular noise (radians) per tangent-plane axis.
        map_points : dict of int to (3,) float array
            The robots' own point of each observed landmark (never the truth): its distance from the
            first view places a new track's initial value when ``landmark_init`` is ``"planner"``.
        camera_offset : (N, 3) float array, optional
            Camera positions relative to the robots, in the camera frame; zero by default.
        """
        off = np.zeros((self.N, 3)) if camera_offset is None else np.asarray(camera_offset, dtype=float)
        self.sigma_angle = float(sigma_angle)
        for i, l, R, m in observations:
            xk = self._x(self.k, int(i))
            key = self._track_key(int(l))
            tr = self._add_bearing(int(l), self._unit_bearing_factor(xk, key, R, m, sigma_angle, off[int(i)]))
            if tr is not None:
                tr.add_ray(xk, R @ off[int(i)], R @ m, sigma_angle, map_points[l])

    def _unit_bearing_factor(self, x_key: int, y_key: int, rotation: np.ndarray, measured: np.ndarray,
                             sigma_angle: float, camera_offset: np.ndarray):
        """The factor of one unit bearing: :func:`~netfeat.estimation.gtsam_support.bearing_factor` on ``Point3`` robots."""
        return bearing_factor(self._g, x_key, y_key, rotation, measured, sigma_angle, camera_offset)

    def _initial_value(self, tr: _Track, estimate) -> np.ndarray | None:
        """Where a pending track enters the graph, or None while its factors do not determine it.

        Linear world: the least-squares point of its factors once their information has
        ``lambda_min > TRIANGULATION_RTOL lambda_max``.  Nonlinear world, with two views or more:
        the rule of :meth:`~netfeat.estimation.TeamFilter.linearization_point` from the camera
        centres of ``estimate`` (the corrected estimate of this step, as the filter's
        ``joint_mean``): the triangulation when the rays have parallax beyond the noise and
        (``landmark_init = "triangulate"``) the views' own information gives its depth from the
        last view to ``DEPTH_RTOL``, else (``landmark_init = "planner"``) the point on the first
        ray at the distance of the robots' own map point (never the truth: the loop's estimate, or
        a first bearing at the prior depth).
        """
        if tr.rhs:
            ev = np.linalg.eigvalsh(tr.info)
            if ev[-1] > 0 and ev[0] > TRIANGULATION_RTOL * ev[-1]:
                rhs = sum(A.T @ (A @ estimate(xk) - b) / s**2 for xk, A, b, s in tr.rhs)
                return np.linalg.solve(tr.info, rhs)
            return None
        if len(tr.rays) < 2:
            return None
        centres = np.array([estimate(xk) + shift for xk, shift, _ in tr.rays])
        dirs = np.array([b for _, _, b in tr.rays])
        y0 = initial_point(centres, dirs, tr.sigma_angle)
        if y0 is not None:
            # The factors linearised there must determine the point, as GTSAM will need.
            info = sum(Hy.T @ Hy for Hy in (bearing_residual(c, np.eye(3), y0, b)[2] for c, b in zip(centres, dirs)))
            ev = np.linalg.eigvalsh(info)
            if not ev[0] > TRIANGULATION_RTOL * ev[-1]:
                y0 = None
            elif self.landmark_init == "triangulate":
                # Its depth from the last view, by the views' own information, within DEPTH_RTOL.
                w = y0 - centres[-1]
                b = w / np.linalg.norm(w)
                if b @ np.linalg.solve(info, b) * tr.sigma_angle**2 > (DEPTH_RTOL * float(np.linalg.norm(w))) ** 2:
                    y0 = None
        if y0 is None and self.landmark_init == "planner" and tr.map_point is not None:
            y0 = centres[0] + dirs[0] * float(np.linalg.norm(tr.map_point - centres[0]))
        return y0

    def _admit(self, estimate) -> None:
        """Move every pending track that its factors now determine into the graph."""
        for l, tr in list(self._pending.items()):
            y0 = self._initial_value(tr, estimate)
            if y0 is None:
                continue
            if not tr.rhs and self.landmark_prior_std is not None:
                tr.factors.append(self._g.PriorFactorPoint3(
                    tr.key, y0, self._g.noiseModel.Isotropic.Sigma(3, float(self.landmark_prior_std))))
            for f in tr.factors:
                self._graph.add(f)
            self._values.insert(tr.key, y0)
            self._in_graph.add(tr.key)
            del self._pending[l]

    def _point(self, key: int) -> np.ndarray:
        """A variable's position: its value if added this step, else iSAM2's estimate."""
        if self._values.exists(key):
            return self._position(self._values, key)
        return self._estimate_of(key)

    def _estimate_of(self, key: int) -> np.ndarray:
        """iSAM2's estimate of one position variable (a ``Point3`` here)."""
        return self.isam.calculateEstimatePoint3(key)

    def commit(self) -> None:
        """The step's ``ISAM2.update`` calls, with every factor and variable added since the last step.

        Linear world (no relinearization): one update, which is exact.  Nonlinear world: one
        update with the step's motion, links and the bearings of landmarks already in the graph;
        then the pending tracks are tried at that corrected estimate (:meth:`_initial_value`) and
        enter in a second update (the first is skipped when no pending track has two views); then updates without new factors until the largest change of
        any variable in the last update is at most the relinearization threshold, or
        ``max_iterations`` updates in all.  The number made is appended to ``iterations``.
        """
        if self.relinearize_threshold is None:
            self._admit(self._point)
            self._update()
            n = 1
        else:
            n = 0
            if any(len(tr.rays) >= 2 for tr in self._pending.values()):  # a track may enter: correct first
                self._update()
                n = 1
            self._admit(self._point)
            if n == 0 or self._graph.size() or self._values.size():
                self._update()
                n += 1
            while n < self.max_iterations and self._largest_delta() > self.relinearize_threshold:
                self._update()
                n += 1
        self.iterations.append(n)
        self._cache = None
        est = self.isam.calculateBestEstimate()
        self._mu = np.array([self._position(est, self._x(self.k, i)) for i in range(self.N)])

    def _position(self, values, key: int) -> np.ndarray:
        """A robot's position in ``values`` (a ``Point3`` here)."""
        return values.atPoint3(key)

    def _update(self) -> None:
        """One ``ISAM2.update`` with the buffered factors and values; GTSAM's failures as one line."""
        try:
            self.isam.update(self._graph, self._values)
        except RuntimeError as exc:  # GTSAM's IndeterminateSystemException and the like
            first = " ".join(str(exc).split()).split(". ")[0].rstrip(".") or "no message"  # GTSAM's first sentence
            noise = "" if self.sigma_angle is None else f" (sigma_angle = {self.sigma_angle:g})"
            raise EstimationError(
                f"iSAM2 could not solve its factor graph at step {self.k}{noise}: {first[:200]}. The noise levels "
                "are too far apart for GTSAM's elimination; use a larger sigma_angle or estimator = \"filter\".") from None
        self._graph = self._g.NonlinearFactorGraph()
        self._values = self._g.Values()

    def _largest_delta(self) -> float:
        """Largest coordinate of iSAM2's current update ``delta`` (what its relinearization check compares)."""
        v = self.isam.getDelta().vector()
        return float(np.abs(v).max()) if v.size else 0.0

    def graph_errors(self, max_iterations: int = 100) -> tuple[float, float]:
        """``(iSAM2's error, batch LM's error)`` of the whole factor graph (``getFactorsUnsafe``).

        The first at iSAM2's estimate (``calculateBestEstimate``); the second after
        Levenberg-Marquardt on the same graph started there (tolerances 1e-12).  A converged
        iSAM2 has the two equal up to the optimiser's tolerance.

        Parameters
        ----------
        max_iterations : int, optional
            Levenberg-Marquardt's iteration limit.

        Returns
        -------
        isam2_error : float
            The graph's error (half the sum of squared whitened residuals) at iSAM2's estimate.
        batch_error : float
            The same after batch Levenberg-Marquardt.
        """
        g = self._g
        graph = self.isam.getFactorsUnsafe()
        start = self.isam.calculateBestEstimate()
        params = g.LevenbergMarquardtParams()
        params.setRelativeErrorTol(1e-12)
        params.setAbsoluteErrorTol(1e-12)
        params.setMaxIterations(int(max_iterations))
        return float(graph.error(start)), float(graph.error(g.LevenbergMarquardtOptimizer(graph, start, params).optimize()))

    def landmark_estimates(self, sigma_angle: float = 0.0) -> dict[int, tuple[np.ndarray | None, np.ndarray]]:
        """What the smoother knows of each tracked landmark: ``{landmark: (point or None, Lambda_f (3, 3))}``.

        A track in the graph: iSAM2's estimate and the inverse of its marginal covariance
        (``jointMarginalCovariance`` of its key; a fixed-lag window that no longer holds it: flat); a pending track (its factors do not determine it yet): no
        point and zero information (a flat prior, as the smoother has not used its factors).

        Parameters
        ----------
        sigma_angle : float, optional
            Not used (the filter's signature: the smoother's points are its own estimates).

        Returns
        -------
        dict of int to ((3,) float array or None, (3, 3) float array)
            ``{landmark: (point, Lambda_f)}`` for every tracked landmark.
        """
        del sigma_angle  # the filter's signature; the smoother's points are its own estimates
        out: dict[int, tuple[np.ndarray | None, np.ndarray]] = {}
        for l in self.landmarks:
            key = self._track[l]
            out[l] = (None, np.zeros((3, 3)))
            if key in self._in_graph and l not in self._pending:
                try:  # jointMarginalCovariance: what ISAM2 and the fixed-lag smoother's window both answer
                    cov = np.asarray(self.isam.jointMarginalCovariance([key]).at(key, key), dtype=float)
                    point = np.asarray(self.isam.calculateEstimatePoint3(key), dtype=float)
                except (RuntimeError, IndexError):  # a fixed-lag window that no longer holds the track: flat
                    continue
                info = np.linalg.inv(0.5 * (cov + cov.T))
                out[l] = (point, 0.5 * (info + info.T))
        return out

    def estimate(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(mu_t (N, 3), Sigma_t (3N, 3N), H_t (3N, 3N))``: the current team's iSAM2 marginal.

        Returns
        -------
        mu_t : (N, 3) float array
            The team's current positions.
        Sigma_t : (3N, 3N) float array
            Their joint marginal covariance (``jointMarginalCovariance``, symmetrised).
        H_t : (3N, 3N) float array
            ``Sigma_t^-1``.  The three are copies, cached until the next update.
        """
        if self._cache is None:
            keys = [self._x(self.k, i) for i in range(self.N)]
            cov = self._team_covariance(keys, self.isam.jointMarginalCovariance(keys))
            cov = 0.5 * (cov + cov.T)
            H = np.linalg.inv(cov)
            self._cache = (self._mu.copy(), cov, 0.5 * (H + H.T))
        mu, cov, H = self._cache
        return mu.copy(), cov.copy(), H.copy()

    def _team_covariance(self, keys: list[int], joint) -> np.ndarray:
        """The team's ``(3N, 3N)`` position covariance from GTSAM's joint marginal of ``keys``."""
        return np.block([[joint.at(a, b) for b in keys] for a in keys])

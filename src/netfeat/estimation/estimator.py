"""The estimator contract of the trial loop: :class:`Estimator`.

The loop (:class:`netfeat.simulation.TrialLoop`) asks its estimator for the team's marginal,
moves it forward, fuses the step's measurements and closes the step, in this order each step::

    mu, Sigma, H = est.estimate()           # plan with Sigma_t
    est.marginalize_landmarks(chosen)       # stop tracking landmarks not chosen again
    est.predict(u, Q)                       # eq. robot_dynamics_team
    est.update_relative(W, links)           # eq. relative_meas
    est.update_bearing(...)                 # linear world, per robot that sees a chosen landmark
    est.update_unit_bearings(...)           # nonlinear world, all of the step's unit bearings
    est.commit()                            # the step's estimate is ready

:class:`~netfeat.estimation.TeamFilter` (the information filter, extended in the nonlinear world),
:class:`~netfeat.estimation.TeamISAM2` and
:class:`~netfeat.estimation.isam2_pose3.TeamISAM2Pose3` implement it.
"""

from __future__ import annotations

from typing import Any, Iterable, Protocol, runtime_checkable

import numpy as np

__all__ = ["Estimator"]


@runtime_checkable
class Estimator(Protocol):
    """What the trial loop needs of an estimator of the team positions (and the tracked landmarks).

    Attributes
    ----------
    N : int
        Robots in the team; the state is their ``(N, 3)`` positions.
    landmarks : list of int
        Ids of the landmarks tracked now.
    """

    N: int
    landmarks: list[int]

    def estimate(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(mu_t (N, 3), Sigma_t (3N, 3N), H_t (3N, 3N))``: the team's marginal now, ``H_t = Sigma_t^-1``."""
        ...

    def predict(self, control: np.ndarray, process_noise: np.ndarray, transition: np.ndarray | None = None) -> None:
        """Motion step ``x(t+1) = A x(t) + u + delta`` with ``u`` (N, 3) and ``delta ~ N(0, Q (3N, 3N))``.

        Parameters
        ----------
        control : (N, 3) float array
            ``u``: each robot's commanded displacement over the step (``B u`` of eq. robot_dynamics_team).
        process_noise : (3N, 3N) float array
            ``Q``: the team's process-noise covariance (a covariance, not an information matrix).
        transition : (3, 3) float array, optional
            ``A`` of one robot (the same for every robot); None for the identity.
        """
        ...

    def update_relative(self, weights: np.ndarray, measurements: dict[tuple[int, int], np.ndarray]) -> None:
        """Links ``x_i - x_j = xi_ij`` with information ``w_ij I_3`` (``weights`` (N, N)).

        Parameters
        ----------
        weights : (N, N) float array
            ``w_ij``: the information weight of each pair's relative measurement (eq. relative_meas).
        measurements : dict of (int, int) to (3,) float array
            ``{(i, j): xi_ij}``: the measured ``x_i - x_j`` of each linked pair this step.
        """
        ...

    def update_bearing(self, robot: int, landmark: int, jacobian: np.ndarray, z: np.ndarray, sigma: float) -> None:
        """Linear world: ``z = J (x_robot - y_landmark) + eta``, ``J`` (3, 3) of rank 2, noise ``sigma``.

        Parameters
        ----------
        robot : int
            The observing robot, ``0 <= robot < N``.
        landmark : int
            The observed landmark's id (tracked from its first bearing on).
        jacobian : (3, 3) float array
            ``J``: the linear bearing model, of rank 2.
        z : (3,) float array
            The measured bearing.
        sigma : float
            Standard deviation of each component of ``eta`` (``eta ~ N(0, sigma^2 I_3)``).
        """
        ...

    def update_unit_bearings(self, observations: Iterable[Any], sigma_angle: float,
                             map_points: dict[int, np.ndarray], camera_offset: np.ndarray | None = None) -> None:
        """Nonlinear world: fuse the step's unit bearings, each ``(robot, landmark, R (3, 3), m (3,))``.

        Parameters
        ----------
        observations : iterable of (int, int, (3, 3) float array, (3,) float array)
            ``(robot, landmark, R, m)``: the camera's world-from-camera rotation ``R`` and the
            measured unit bearing ``m`` in the camera frame, one per observation of the step.
        sigma_angle : float
            Angular noise (radians) per tangent-plane axis.
        map_points : dict of int to (3,) float array
            The robots' own point of each observed landmark (the planner's; never the truth).
        camera_offset : (N, 3) float array, optional
            Each robot's camera position relative to the robot, in the camera frame; zero by default.
        """
        ...

    def marginalize_landmarks(self, keep: Iterable[int]) -> None:
        """Stop tracking every landmark not in ``keep``.

        Parameters
        ----------
        keep : iterable of int
            Ids of the landmarks to go on tracking (the step's chosen ones); the others leave
            ``landmarks``.
        """
        ...

    def commit(self) -> None:
        """Close the step: every measurement given since the last commit is in the estimate."""
        ...

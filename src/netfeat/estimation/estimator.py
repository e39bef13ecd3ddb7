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
        """Motion step ``x(t+1) = A x(t) + u + delta`` with ``u`` (N, 3) and ``delta ~ N(0, Q (3N, 3N))``."""
        ...

    def update_relative(self, weights: np.ndarray, measurements: dict[tuple[int, int], np.ndarray]) -> None:
        """Links ``x_i - x_j = xi_ij`` with information ``w_ij I_3`` (``weights`` (N, N))."""
        ...

    def update_bearing(self, robot: int, landmark: int, jacobian: np.ndarray, z: np.ndarray, sigma: float) -> None:
        """Linear world: ``z = J (x_robot - y_landmark) + eta``, ``J`` (3, 3) of rank 2, noise ``sigma``."""
        ...

    def update_unit_bearings(self, observations: Iterable[Any], sigma_angle: float,
                             map_points: dict[int, np.ndarray], camera_offset: np.ndarray | None = None) -> None:
        """Nonlinear world: the step's unit bearings ``(robot, landmark, R (3, 3), m (3,))`` with angular noise
        ``sigma_angle``; ``map_points`` holds the planner's point of each landmark."""
        ...

    def marginalize_landmarks(self, keep: Iterable[int]) -> None:
        """Stop tracking every landmark not in ``keep``."""
        ...

    def commit(self) -> None:
        """Close the step: every measurement given since the last commit is in the estimate."""
        ...

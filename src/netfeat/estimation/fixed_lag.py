"""GTSAM's ``IncrementalFixedLagSmoother`` as the case study's back end: iSAM2 over a window of the last steps.

:class:`TeamFixedLag` (linear world, ``Point3`` robots) and :class:`TeamFixedLagPose3` (nonlinear
world, ``Pose3`` robots of known attitude with GTSAM's ``BearingFactor3D``) are the iSAM2 back ends
(:class:`~netfeat.estimation.TeamISAM2`, :class:`~netfeat.estimation.isam2_pose3.TeamISAM2Pose3`:
same factors, tracks, landmark rule, iterations and interface) on a smoother that marginalizes
every variable whose time stamp is older than the lag.  A step's cost is then bounded by the
window, where iSAM2's grows with the whole history.

Time stamps (``FixedLagSmootherKeyTimestampMap``): a robot state ``x(k, i)`` is stamped ``k dt``
when it enters (``dt`` the duration of a step); a landmark is stamped anew at every step that adds a
factor on it, so a landmark that is still seen stays in the window.  At time ``t`` the smoother
marginalizes the keys stamped before ``t - lag``: the window holds the last ``lag / dt + 1`` steps'
robot states and the landmarks seen in them.  Marginalizing leaves GTSAM's linear marginal factor
(a ``LinearContainerFactor``) on the variables that remain: exact in the linear world, the usual
fixed-lag approximation (linearized at the marginalization point) in the nonlinear one.

Two consequences for the tracks:

* a landmark that leaves the window while its track goes on (selected, but not seen for longer than
  the lag) ends that track; a later bearing starts a new one, as a landmark selected again after a
  gap does;
* a pending track (not yet determined by its views) drops the buffered bearings whose robot state
  has left the window: they can no longer enter the graph.

gtsam is imported when an estimator is made (:func:`~netfeat.estimation.gtsam_support.require_gtsam`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .isam2 import TeamISAM2
from .isam2_pose3 import TeamISAM2Pose3

__all__ = ["TeamFixedLag", "TeamFixedLagPose3", "SmootherAsISAM2"]


class SmootherAsISAM2:
    """An ``IncrementalFixedLagSmoother`` behind the few ``ISAM2`` calls the iSAM2 back ends make.

    ``now`` is the time stamp of the next :meth:`update`: every new value's key gets it, and so does
    every landmark (symbol ``l``) that a new factor touches.  The case study's back ends and the
    stream smoothers (:mod:`netfeat.estimation.stream_fixed_lag`) share it.

    Parameters
    ----------
    gtsam : module
        The imported ``gtsam``.
    lag_seconds : float
        The smoother's lag, in the unit of the stamps.
    params : gtsam.ISAM2Params
    """

    def __init__(self, gtsam: Any, lag_seconds: float, params: Any):
        self._g = gtsam
        self.smoother = gtsam.IncrementalFixedLagSmoother(float(lag_seconds), params)
        self.now = 0.0
        self._landmark_chr = ord("l")

    def update(self, graph: Any, values: Any) -> None:
        g = self._g
        stamps = g.FixedLagSmootherKeyTimestampMap()
        for key in values.keys():
            stamps.insert((key, self.now))
        for key in graph.keyVector():
            if g.Symbol(key).chr() == self._landmark_chr:
                stamps.insert((key, self.now))  # a landmark seen again stays in the window
        self.smoother.update(graph, values, stamps)

    def alive(self) -> set[int]:
        """Keys still in the window (not marginalized)."""
        return set(self.smoother.timestamps())

    def calculateBestEstimate(self):  # noqa: N802 - ISAM2's spelling
        return self.smoother.calculateEstimate()

    def calculateEstimatePoint3(self, key: int):  # noqa: N802
        return self.smoother.calculateEstimatePoint3(key)

    def calculateEstimatePose3(self, key: int):  # noqa: N802
        return self.smoother.calculateEstimatePose3(key)

    def calculateEstimateVector(self, key: int):  # noqa: N802
        return self.smoother.calculateEstimateVector(key)

    def calculateEstimateConstantBias(self, key: int):  # noqa: N802
        return self.smoother.calculateEstimateConstantBias(key)

    def calculateEstimate(self):  # noqa: N802
        return self.smoother.calculateEstimate()

    def getDelta(self):  # noqa: N802
        return self.smoother.getDelta()

    def marginalCovariance(self, key: int):  # noqa: N802
        return self.smoother.marginalCovariance(key)

    def jointMarginalCovariance(self, keys: list[int]):  # noqa: N802
        return self.smoother.getISAM2().jointMarginalCovariance(keys)

    def getFactorsUnsafe(self):  # noqa: N802 - the window's factors, marginal factors included
        return self.smoother.getFactors()


class _Window:
    """What a fixed lag changes in an iSAM2 back end (a mixin, first in the bases): the solver, the time
    stamps, and the tracks whose variables leave the window."""

    isam: SmootherAsISAM2
    _g: Any
    k: int
    landmarks: list[int]
    _track: dict[int, int]
    _pending: dict[int, Any]
    _in_graph: set[int]
    _values: Any
    _graph: Any

    def _setup_window(self, lag_seconds: float, step_seconds: float) -> None:
        if not (np.isfinite(lag_seconds) and lag_seconds >= 0 and np.isfinite(step_seconds) and step_seconds > 0):
            raise ValueError(f"lag_seconds must be >= 0 and step_seconds > 0; got {lag_seconds!r}, {step_seconds!r}.")
        self.lag_seconds = float(lag_seconds)
        self.step_seconds = float(step_seconds)
        self._idle = False  # the last update had no new factor or value

    def _solver(self, params):
        return SmootherAsISAM2(self._g, self.lag_seconds, params)

    def _update(self) -> None:
        self.isam.now = self.k * self.step_seconds
        self._idle = self._graph.size() == 0 and self._values.size() == 0
        super()._update()  # type: ignore[misc]

    def _largest_delta(self) -> float:
        """iSAM2's largest update, or 0 once an update without new factors relinearized nothing.

        Variables on a marginal factor keep their linearization point (GTSAM's ``fixedVariables_``: the
        marginal is linear about it), so their update can stay above the threshold for good; a
        further update would then change nothing, and the step's iterations stop there.
        """
        if self._idle and self.isam.smoother.getISAM2Result().getVariablesRelinearized() == 0:
            return 0.0
        return super()._largest_delta()  # type: ignore[misc]

    def _admit(self, estimate) -> None:
        """Drop the buffered bearings of robot states that left the window, then admit as iSAM2 does."""
        alive = self.isam.alive() | set(self._values.keys())  # in the window, or entering it with this update
        for tr in self._pending.values():
            keep = [i for i, f in enumerate(tr.factors) if _robot_key(f) in alive]
            if len(keep) == len(tr.factors):
                continue
            tr.factors = [tr.factors[i] for i in keep]
            if tr.rays:
                tr.rays = [tr.rays[i] for i in keep]
            if tr.rhs:
                tr.rhs = [tr.rhs[i] for i in keep]
                tr.info = sum((A.T @ A / s**2 for _, A, _, s in tr.rhs), np.zeros((3, 3)))
        super()._admit(estimate)  # type: ignore[misc]

    def commit(self) -> None:
        """iSAM2's commit on the window; then end the tracks whose landmark left it."""
        super().commit()  # type: ignore[misc]
        alive = self.isam.alive()
        gone = [l for l, key in self._track.items() if key in self._in_graph and key not in alive]
        for l in gone:
            del self._track[l]
        self._in_graph &= alive  # ended tracks' variables leave too
        if gone:
            self.landmarks = [l for l in self.landmarks if l not in set(gone)]

    def window_keys(self) -> set[int]:
        """The keys in the window now."""
        return self.isam.alive()


def _robot_key(factor) -> int:
    """The robot key of a buffered bearing factor (its first key: robot, then landmark)."""
    return int(factor.keys()[0])


class TeamFixedLag(_Window, TeamISAM2):
    """:class:`~netfeat.estimation.TeamISAM2` on GTSAM's ``IncrementalFixedLagSmoother`` (linear world).

    Parameters
    ----------
    mean : (N, 3) float array
        Initial estimate ``mu_0``.
    covariance : (3N, 3N) float array
        Initial covariance ``Sigma_0``.
    lag_seconds : float
        The smoother's lag: variables stamped before ``now - lag_seconds`` are marginalized.
    step_seconds : float
        Duration of one step (the stamp of step ``k`` is ``k * step_seconds``).
    **kwargs
        :class:`~netfeat.estimation.TeamISAM2`'s (relinearization, iterations, landmark rule).
    """

    def __init__(self, mean: np.ndarray, covariance: np.ndarray, lag_seconds: float, step_seconds: float = 1.0,
                 **kwargs: Any):
        self._setup_window(lag_seconds, step_seconds)
        super().__init__(mean, covariance, **kwargs)


class TeamFixedLagPose3(_Window, TeamISAM2Pose3):
    """:class:`~netfeat.estimation.isam2_pose3.TeamISAM2Pose3` on GTSAM's ``IncrementalFixedLagSmoother``
    (nonlinear world); parameters as :class:`TeamFixedLag`."""

    def __init__(self, mean: np.ndarray, covariance: np.ndarray, lag_seconds: float, step_seconds: float = 1.0,
                 **kwargs: Any):
        self._setup_window(lag_seconds, step_seconds)
        super().__init__(mean, covariance, **kwargs)

"""Estimation: the case study's information filter (extended in the nonlinear world) and its
iSAM2 back ends (GTSAM, imported only when a :class:`TeamISAM2` is made), each an :class:`Estimator`;
and the estimators of real streams (:mod:`netfeat.estimation.stream`: the :class:`StreamEstimator` contract and its registry,
:mod:`netfeat.estimation.stereo`: :class:`StereoISAM2`; :mod:`netfeat.estimation.vio`: the visual-inertial one)."""

from .estimator import Estimator
from .filter import TeamFilter
from .isam2 import TeamISAM2
from .stereo import StereoISAM2
from .stream import STREAM_ESTIMATORS, StreamEstimator, make_stream_estimator

__all__ = ["Estimator", "TeamFilter", "TeamISAM2", "StreamEstimator", "STREAM_ESTIMATORS", "make_stream_estimator",
           "StereoISAM2"]

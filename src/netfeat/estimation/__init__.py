"""Estimation: the case study's information filter (extended in the nonlinear world) and its
iSAM2 back ends (GTSAM, imported only when a :class:`TeamISAM2` is made), each an :class:`Estimator`."""

from .estimator import Estimator
from .filter import TeamFilter
from .isam2 import TeamISAM2

__all__ = ["Estimator", "TeamFilter", "TeamISAM2"]

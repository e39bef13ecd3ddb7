"""Estimation: the case study's information filter (extended in the nonlinear world) and its
iSAM2 back end (GTSAM, imported only when a :class:`TeamISAM2` is made)."""

from .filter import TeamFilter
from .isam2 import TeamISAM2

__all__ = ["TeamFilter", "TeamISAM2"]

"""Estimation: the information filter that the case study runs."""

from .filter import TeamFilter

__all__ = ["TeamFilter"]

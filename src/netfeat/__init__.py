"""netfeat: scalable networked visual feature selection for teams of robots.

A faithful, fast implementation of leverage-score feature selection for a team of
robots that localize together (motion prior + inter-robot Laplacian + per-feature
Schur complements), with greedy and uniform baselines, problem files, the paper's
case study and its figures.

The public API:

* models: :func:`motion_information`, :func:`network_information`, :func:`feature_information`
* data: :class:`FeatureSet`, :class:`Problem`, :class:`Scene`, :func:`random_problem`,
  :func:`save_problem`, :func:`load_problem`
* scores and measures: :func:`leverage_scores`, :func:`sample_count`, :func:`certificate`,
  :func:`logdet`, :func:`trace_inverse`, :func:`spectral`
* selection: :func:`select`, :func:`get_selector`, :data:`SELECTORS`, :class:`Selection`
* experiments (loaded on first use, not by ``import netfeat``): :func:`sweep`; the case study
  and its reports are in :mod:`netfeat.experiments`.
"""

from typing import Any

from .errors import ConfigError, InputError, NetfeatError, NotPositiveDefiniteError, ProblemFileError
from .features import FeatureSet
from .io import load_problem, save_problem
from .measures import MEASURES, Objective, all_measures, logdet, spectral, trace_inverse
from .models import feature_information, motion_information, network_information
from .problem import Problem
from .scenarios import Scene, random_problem, random_scene
from .scores import LeverageScores, certificate, leverage_scores, sample_count
from .selection import SELECTORS, Selection, Selector, get_selector, select
from ._version import __version__


def __getattr__(name: str) -> Any:
    # The experiments layer (sqlite3, process pools, scenarios) loads only when asked for.
    if name == "sweep":
        from .experiments.sweep import sweep

        return sweep
    raise AttributeError(f"module 'netfeat' has no attribute {name!r}")

__all__ = [
    "__version__",
    "NetfeatError", "InputError", "NotPositiveDefiniteError", "ProblemFileError", "ConfigError",
    "FeatureSet", "Problem", "Scene", "random_scene", "random_problem", "save_problem", "load_problem",
    "motion_information", "network_information", "feature_information",
    "leverage_scores", "LeverageScores", "sample_count", "certificate",
    "logdet", "trace_inverse", "spectral", "all_measures", "MEASURES", "Objective",
    "select", "get_selector", "SELECTORS", "Selection", "Selector",
    "sweep",
]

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

import importlib
from typing import TYPE_CHECKING, Any

from ._version import __version__
from .errors import ConfigError, InputError, NetfeatError, NotPositiveDefiniteError, ProblemFileError

#: Each public name and the module that defines it, imported on first use: ``import netfeat``
#: loads no numpy, so a Ctrl-C while the command line starts reaches its handler (exit 130, one
#: line) instead of interrupting this import with a traceback.
_LAZY = {
    "FeatureSet": ".features", "load_problem": ".io", "save_problem": ".io",
    "MEASURES": ".measures", "Objective": ".measures", "all_measures": ".measures", "logdet": ".measures",
    "spectral": ".measures", "trace_inverse": ".measures",
    "feature_information": ".models", "motion_information": ".models", "network_information": ".models",
    "Problem": ".problem", "Scene": ".scenarios", "random_problem": ".scenarios", "random_scene": ".scenarios",
    "LeverageScores": ".scores", "certificate": ".scores", "leverage_scores": ".scores", "sample_count": ".scores",
    "SELECTORS": ".selection", "Selection": ".selection", "Selector": ".selection", "get_selector": ".selection",
    "select": ".selection",
    "sweep": ".experiments.sweep",  # the experiments layer (sqlite3, process pools) too
}

if TYPE_CHECKING:  # what the names are, for type checkers and readers; at run time they load on first use
    from .experiments.sweep import sweep
    from .features import FeatureSet
    from .io import load_problem, save_problem
    from .measures import MEASURES, Objective, all_measures, logdet, spectral, trace_inverse
    from .models import feature_information, motion_information, network_information
    from .problem import Problem
    from .scenarios import Scene, random_problem, random_scene
    from .scores import LeverageScores, certificate, leverage_scores, sample_count
    from .selection import SELECTORS, Selection, Selector, get_selector, select


def __getattr__(name: str) -> Any:
    where = _LAZY.get(name)
    if where is not None:
        value = getattr(importlib.import_module(where, __name__), name)
        globals()[name] = value  # later lookups skip this function
        return value
    if not name.startswith("_"):  # a submodule not imported yet (``netfeat.scores``)
        try:
            return importlib.import_module(f".{name}", __name__)
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{name}":
                raise
    raise AttributeError(f"module 'netfeat' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))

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

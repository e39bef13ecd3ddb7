"""The case study's estimators by name: :data:`~netfeat.estimation.registry.ESTIMATORS` and :func:`~netfeat.estimation.registry.make_estimator`.

Beside :data:`netfeat.selection.SELECTORS`: a name (``PaperScenario.estimator``, the TOML key
``[scenario] estimator``) maps to a class that declares its options (:class:`EstimatorOption`:
name, default, bounds, meaning; validated by :func:`check_estimator_options`, listed by
:func:`describe_estimators`) and builds the estimator for a world (:meth:`FilterEstimator.build`).
Adding an estimator is one class here (or in its own module) and one line of :data:`ESTIMATORS`.

Every estimator is an :class:`~netfeat.estimation.Estimator` started at ``N(mean, covariance)``;
what the scenario tells all of them (the world, the bearing noise, the camera range and the
typical camera-landmark distance) is an :class:`EstimatorSetting`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, Mapping

import numpy as np

from ..errors import ConfigError, InputError
from ..validation import check_option_value, option_pairs
from .estimator import Estimator

__all__ = ["EstimatorOption", "EstimatorSetting", "EstimatorEntry", "FilterEstimator", "ISAM2Estimator", "FixedLagEstimator",
           "FIXED_LAG_STEPS", "ESTIMATORS",
           "ISAM2_THRESHOLD_FRACTION", "ISAM2_MAX_ITERATIONS_CAP", "fitted_relinearize_threshold",
           "check_estimator_options", "estimator_option_defaults", "estimator_option_pairs", "make_estimator",
           "describe_estimators"]

#: The noise-fitted iSAM2 relinearization threshold as a fraction of a bearing's standard deviation
#: at the typical distance, ``sigma_angle * D_TYP``.  Measured (docs/nonlinear.md): at a quarter,
#: iSAM2's graph error is within 2e-6 of batch Levenberg-Marquardt's on its own graph; a fortieth
#: gives the same NEES at 1.7x the time.
ISAM2_THRESHOLD_FRACTION = 0.25
#: Upper bound of the ``max_iterations`` option (each iteration is a full ``ISAM2.update``).
ISAM2_MAX_ITERATIONS_CAP = 1000


def fitted_relinearize_threshold(sigma_angle: float, typical_distance: float) -> float:
    """``ISAM2_THRESHOLD_FRACTION * sigma_angle * D_TYP``: a quarter of a bearing's std at the typical distance."""
    return ISAM2_THRESHOLD_FRACTION * float(sigma_angle) * float(typical_distance)


@dataclass(frozen=True)
class EstimatorOption:
    """One declared option of an estimator: its name, default, kind, bounds and meaning.

    ``kind`` is ``"int"`` or ``"float"``; ``none`` allows None (the default meaning says what
    None stands for); ``low`` / ``high`` bound the value (``low_open``: strictly above ``low``).
    """

    name: str
    kind: str
    default: Any
    doc: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    none: bool = False

    def check(self, value: Any, estimator: str) -> Any:
        """``value`` validated (an int or a float, or None where allowed); a ConfigError naming the option."""
        try:
            return check_option_value(value, f"estimator_options.{self.name}", self.kind, low=self.low, high=self.high,
                                      low_open=self.low_open, none=self.none)
        except InputError as exc:
            raise ConfigError(f"Estimator '{estimator}': {exc}") from None

    def line(self) -> str:
        """``name (kind, default): meaning`` for listings."""
        return f"{self.name} ({self.kind}{' or none' if self.none else ''}, default {self.default!r}): {self.doc}"


@dataclass(frozen=True)
class EstimatorSetting:
    """What the scenario tells every estimator (:class:`~netfeat.scenarios.paper.PaperScenario`'s fields).

    Attributes
    ----------
    world : str
        ``"linear"`` (the planner's linear bearings) or ``"nonlinear"`` (unit bearings in the camera frame).
    sigma_angle : float
        Angular noise of the nonlinear world's bearings, radians (0.012).
    max_range : float
        The camera's range (6): a weak prior on each landmark that was seen (it lies within range).
    typical_distance : float
        ``D_TYP``, the camera-landmark distance at which both worlds' bearings carry the same
        information (3.4; :data:`netfeat.scenarios.paper.TYPICAL_DISTANCE`).
    step_seconds : float
        Duration of one step (1: the case study's time unit), for options given in seconds.
    """

    world: str = "linear"
    sigma_angle: float = 0.012
    max_range: float = 6.0
    typical_distance: float = 3.4
    step_seconds: float = 1.0


class EstimatorEntry:
    """What an entry of :data:`ESTIMATORS` declares: its name, whether it needs GTSAM, its options, and
    ``build(mean, covariance, setting, **options)`` (the subclasses below)."""

    name: ClassVar[str]
    needs_gtsam: ClassVar[bool] = False
    options: ClassVar[tuple[EstimatorOption, ...]] = ()

    @classmethod
    def build(cls, mean: np.ndarray, covariance: np.ndarray, setting: EstimatorSetting, **options: Any) -> Estimator:
        """The estimator at ``N(mean (N, 3), covariance (3N, 3N))`` with the checked ``options``."""
        raise NotImplementedError(f"{cls.__name__} does not say how to build its estimator")


class FilterEstimator(EstimatorEntry):
    """The team information filter (:class:`~netfeat.estimation.TeamFilter`; extended in the nonlinear
    world).  No options."""

    name: ClassVar[str] = "filter"
    needs_gtsam: ClassVar[bool] = False
    options: ClassVar[tuple[EstimatorOption, ...]] = ()

    @classmethod
    def build(cls, mean: np.ndarray, covariance: np.ndarray, setting: EstimatorSetting, **options: Any) -> Estimator:
        """The filter at ``N(mean (N, 3), covariance (3N, 3N))``."""
        from .filter import TeamFilter

        return TeamFilter(mean, covariance)


#: iSAM2's options, shared by the smoothers built on it.
_ISAM2_OPTIONS = (
    EstimatorOption("relinearize_threshold", "float", None, "nonlinear world: a variable is relinearized when its "
                    "update moves it by more than this (distance units), and each step iterates until none does; "
                    "none: a quarter of a bearing's standard deviation at the typical distance "
                    "(ISAM2_THRESHOLD_FRACTION * sigma_angle * D_TYP)", low=0.0, low_open=True, none=True),
    EstimatorOption("relinearize_skip", "int", 1, "check for relinearization every that many ISAM2.update calls "
                    "(GTSAM's default is 10)", low=1),
    EstimatorOption("max_iterations", "int", 10, "cap on ISAM2.update calls per step (fewer once no variable moves "
                    "by more than the threshold)", low=1, high=ISAM2_MAX_ITERATIONS_CAP),
)


class ISAM2Estimator(EstimatorEntry):
    """GTSAM's iSAM2 smoother over the whole history (:class:`~netfeat.estimation.TeamISAM2`).

    Linear world: ``Point3`` robots and linear factors, one update per step without
    relinearization (exact).  Nonlinear world: :class:`~netfeat.estimation.isam2_pose3.TeamISAM2Pose3`
    (``Pose3`` robots of known attitude, GTSAM's ``BearingFactor3D``), the filter's landmark rule
    from a track's second view, held by a weak prior of the camera range, relinearization fitted to
    the bearing noise and dogleg updates until converged (docs/nonlinear.md).
    """

    name: ClassVar[str] = "isam2"
    needs_gtsam: ClassVar[bool] = True
    options: ClassVar[tuple[EstimatorOption, ...]] = _ISAM2_OPTIONS

    @classmethod
    def build(cls, mean: np.ndarray, covariance: np.ndarray, setting: EstimatorSetting, **options: Any) -> Estimator:
        """iSAM2 for ``setting.world`` at ``N(mean (N, 3), covariance (3N, 3N))`` with the checked ``options``."""
        from .isam2 import TeamISAM2

        if setting.world == "linear":  # every factor is linear: nothing to relinearize
            return TeamISAM2(mean, covariance, relinearize_threshold=None)
        from .isam2_pose3 import TeamISAM2Pose3

        return TeamISAM2Pose3(mean, covariance, **_isam2_nonlinear_kwargs(setting, options))


def _isam2_nonlinear_kwargs(setting: EstimatorSetting, options: Mapping[str, Any]) -> dict[str, Any]:
    """The keyword arguments of the nonlinear-world iSAM2 back ends from the setting and the iSAM2 options."""
    threshold = options["relinearize_threshold"]
    if threshold is None:
        threshold = fitted_relinearize_threshold(setting.sigma_angle, setting.typical_distance)
    return dict(relinearize_threshold=float(threshold), relinearize_skip=options["relinearize_skip"],
                max_iterations=options["max_iterations"], landmark_prior_std=setting.max_range,
                landmark_init="planner", dogleg=True)


#: Default lag of ``fixed-lag``, in steps (see :class:`FixedLagEstimator`).
FIXED_LAG_STEPS = 10


class FixedLagEstimator(EstimatorEntry):
    """GTSAM's IncrementalFixedLagSmoother: iSAM2 over the last steps, older ones marginalized
    (:mod:`netfeat.estimation.fixed_lag`).

    The same factors, landmark rule and iterations as ``isam2`` in each world, on a window that holds
    the last ``lag + 1`` steps' robot states and the landmarks seen in them; the lag is given in steps
    (``lag``) or in seconds (``lag_seconds``, with the setting's ``step_seconds``), not both.
    """

    name: ClassVar[str] = "fixed-lag"
    needs_gtsam: ClassVar[bool] = True
    options: ClassVar[tuple[EstimatorOption, ...]] = (
        EstimatorOption("lag", "int", None, f"the window in steps: robot states older than this many steps (and "
                        f"landmarks not seen since) are marginalized; none: {FIXED_LAG_STEPS}, or lag_seconds", low=0,
                        none=True),
        EstimatorOption("lag_seconds", "float", None, "the window in seconds (a step lasts step_seconds, 1 in the "
                        "case study); none: lag", low=0.0, none=True),
    ) + _ISAM2_OPTIONS

    @staticmethod
    def check_options(options: dict[str, Any]) -> None:
        """The lag is given once: in steps or in seconds."""
        if options["lag"] is not None and options["lag_seconds"] is not None:
            raise ConfigError("Estimator 'fixed-lag': give its lag once, as 'lag' (steps) or 'lag_seconds'; got both.")

    @staticmethod
    def lag_seconds(options: Mapping[str, Any], setting: EstimatorSetting) -> float:
        """The smoother's lag in seconds: ``lag_seconds``, or ``lag`` (default :data:`FIXED_LAG_STEPS`) steps."""
        if options["lag_seconds"] is not None:
            return float(options["lag_seconds"])
        steps = FIXED_LAG_STEPS if options["lag"] is None else options["lag"]
        return steps * setting.step_seconds

    @classmethod
    def build(cls, mean: np.ndarray, covariance: np.ndarray, setting: EstimatorSetting, **options: Any) -> Estimator:
        """The fixed-lag smoother for ``setting.world`` at ``N(mean (N, 3), covariance (3N, 3N))``."""
        from .fixed_lag import TeamFixedLag, TeamFixedLagPose3

        lag = cls.lag_seconds(options, setting)
        if setting.world == "linear":
            return TeamFixedLag(mean, covariance, lag, setting.step_seconds, relinearize_threshold=None)
        return TeamFixedLagPose3(mean, covariance, lag, setting.step_seconds,
                                 **_isam2_nonlinear_kwargs(setting, options))


#: Estimator name -> class (its ``options``, its ``build``).
ESTIMATORS: dict[str, type[EstimatorEntry]] = {
    "filter": FilterEstimator,
    "isam2": ISAM2Estimator,
    "fixed-lag": FixedLagEstimator,
}


def _estimator_class(name: Any) -> type[EstimatorEntry]:
    if not isinstance(name, str) or name not in ESTIMATORS:
        raise ConfigError(f"The 'estimator' parameter must be one of {', '.join(ESTIMATORS)}; got {name!r}.")
    return ESTIMATORS[name]


def estimator_option_defaults(name: str) -> dict[str, Any]:
    """Every option of estimator ``name`` at its default."""
    return {o.name: o.default for o in _estimator_class(name).options}


def check_estimator_options(name: str, options: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Every option of estimator ``name``: ``options`` validated, the rest at their defaults.

    Raises
    ------
    ConfigError
        ``name`` is not in :data:`ESTIMATORS`, an option is unknown to it, or a value is out of range.
    """
    cls = _estimator_class(name)
    declared = {o.name: o for o in cls.options}
    given = dict(options or {})
    unknown = sorted(set(given) - set(declared))
    if unknown:
        known = ", ".join(declared) or "none"
        raise ConfigError(f"Unknown option(s) {', '.join(map(repr, unknown))} of estimator '{name}'; its options: {known}.")
    out = {k: o.default for k, o in declared.items()}
    out.update({k: declared[k].check(v, name) for k, v in given.items()})
    check = getattr(cls, "check_options", None)
    if check is not None:  # a rule between options (one of two alternatives, ...)
        check(out)
    return out


def estimator_option_pairs(options: Any) -> tuple[tuple[str, Any], ...]:
    """Options (a mapping, or ``(name, value)`` pairs) as sorted pairs: hashable, for a frozen scenario."""
    return option_pairs(options, "estimator_options")


def make_estimator(name: str, mean: np.ndarray, covariance: np.ndarray, setting: EstimatorSetting | None = None,
                   **options: Any) -> Estimator:
    """The estimator ``name`` of :data:`ESTIMATORS` started at ``N(mean (N, 3), covariance (3N, 3N))``.

    Parameters
    ----------
    name : str
        ``"filter"``, ``"isam2"``, ... (:data:`ESTIMATORS`).
    mean : (N, 3) float array
        Initial team estimate ``mu_0``.
    covariance : (3N, 3N) float array
        Initial covariance ``Sigma_0``.
    setting : EstimatorSetting, optional
        The world and its noise (the linear world by default).
    **options
        The estimator's declared options (:func:`check_estimator_options`).

    Raises
    ------
    ConfigError
        Unknown name or option, a bad value, or GTSAM missing for an estimator that needs it.
    """
    cls = _estimator_class(name)
    checked = check_estimator_options(name, options)
    if cls.needs_gtsam:
        from .gtsam_support import require_gtsam

        require_gtsam()
    setting = EstimatorSetting() if setting is None else setting
    if setting.world not in ("linear", "nonlinear"):
        raise ConfigError(f"The estimator's world must be 'linear' or 'nonlinear'; got {setting.world!r}.")
    if not math.isfinite(setting.step_seconds) or setting.step_seconds <= 0:
        raise ConfigError(f"The estimator's step_seconds must be a positive number; got {setting.step_seconds!r}.")
    return cls.build(mean, covariance, setting, **checked)


def describe_estimators() -> list[str]:
    """One line per estimator and one per option: the listing of ``netfeat run --help`` and the docs."""
    lines = []
    for name, cls in ESTIMATORS.items():
        doc = " ".join((cls.__doc__ or "").strip().split("\n\n")[0].split())
        for role in (":class:", ":data:", ":func:", ":mod:"):  # the listing is plain text
            doc = doc.replace(role, "")
        lines.append(f"{name}: {doc.replace('`~', '').replace('``', '').replace('`', '')}")
        lines += [f"    {o.line()}" for o in cls.options]
    return lines

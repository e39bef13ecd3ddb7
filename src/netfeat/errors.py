"""One exception hierarchy for netfeat.

Every error that bad input can cause is a :class:`NetfeatError`, and every such
error is also a :class:`ValueError`, so ``except ValueError`` keeps working for
callers who do not know netfeat.  The command line maps all of them to exit
status 2 and prints the message on one line.
"""

from __future__ import annotations

__all__ = [
    "NetfeatError",
    "InputError",
    "NotPositiveDefiniteError",
    "ProblemFileError",
    "ConfigError",
    "ResultsTableError",
    "EstimatorError",
]


class NetfeatError(ValueError):
    """Base class of every error netfeat raises on purpose."""


class InputError(NetfeatError):
    """An argument has the wrong shape, type, range or value."""


class NotPositiveDefiniteError(InputError):
    """A matrix that must be symmetric positive definite is not."""


class ProblemFileError(InputError):
    """A ``netfeat-problem-v1`` file is missing, truncated, foreign or inconsistent."""


class ConfigError(InputError):
    """A scenario, run or sweep configuration is invalid."""


class ResultsTableError(InputError):
    """A sweep's SQLite results table cannot be written (a full disk) or read (a damaged page)."""


class EstimatorError(InputError):
    """A stream estimator cannot solve what it was given (GTSAM's indeterminate or ill-posed systems): the
    calibration or the observations are inconsistent."""

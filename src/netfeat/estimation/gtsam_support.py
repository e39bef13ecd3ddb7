"""Whether GTSAM (the optional ``gtsam`` extra) imports, and the estimators' one-line error.

gtsam is imported only when an estimator that needs it is made, so that netfeat works without it;
:func:`require_gtsam` raises a one-line :class:`~netfeat.errors.ConfigError` when it is missing or
broken.
"""

from __future__ import annotations

import importlib
import importlib.util

from ..errors import ConfigError

__all__ = ["EstimationError", "gtsam_available", "require_gtsam"]


class EstimationError(ConfigError):
    """The estimator cannot go on with the given noise levels (a :class:`~netfeat.errors.NetfeatError`)."""


#: Why the last ``import gtsam`` failed (one line), or None.
_GTSAM_ERROR: str | None = None


def gtsam_available() -> bool:
    """Whether the optional ``gtsam`` package imports: tried, not only found, so that a broken install
    (a missing shared library, a mismatched numpy) counts as unavailable instead of raising later."""
    global _GTSAM_ERROR
    if importlib.util.find_spec("gtsam") is None:
        _GTSAM_ERROR = None
        return False
    try:
        importlib.import_module("gtsam")
    except Exception as exc:  # noqa: BLE001 - a broken install raises ImportError, OSError, AttributeError, ...
        _GTSAM_ERROR = f"{type(exc).__name__}: {' '.join(str(exc).split())}"
        return False
    _GTSAM_ERROR = None
    return True


def require_gtsam():
    """Import and return ``gtsam``, or raise a one-line ConfigError saying what to install."""
    if not gtsam_available():
        broken = f" The installed gtsam does not import ({_GTSAM_ERROR}); reinstall it." if _GTSAM_ERROR else ""
        raise ConfigError(f"estimator = \"isam2\" needs GTSAM: pip install \".[gtsam]\" (or pip install gtsam).{broken}")
    import gtsam

    return gtsam

"""Whether GTSAM (the optional ``gtsam`` extra) imports, the estimators' one-line error, and the
bearing factors of the ``Point3`` iSAM2 back end (:func:`linear_bearing_factor`, :func:`bearing_factor`).

gtsam is imported only when an estimator that needs it is made, so that netfeat works without it;
:func:`require_gtsam` raises a one-line :class:`~netfeat.errors.ConfigError` when it is missing or
broken.
"""

from __future__ import annotations

import importlib
import importlib.util

import numpy as np

from ..errors import ConfigError
from .measurements import tangent_basis

__all__ = ["EstimationError", "gtsam_available", "require_gtsam", "linear_bearing_factor", "bearing_factor"]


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


def require_gtsam(what: str = 'estimator = "isam2"'):
    """Import and return ``gtsam``, or raise a one-line ConfigError saying what to install.

    Parameters
    ----------
    what : str
        What needs GTSAM, as the message names it (default: the case study's ``estimator = "isam2"``).

    Returns
    -------
    module
        ``gtsam``.

    Raises
    ------
    ConfigError
        When GTSAM is not installed or does not import.
    """
    if not gtsam_available():
        broken = f" The installed gtsam does not import ({_GTSAM_ERROR}); reinstall it." if _GTSAM_ERROR else ""
        raise ConfigError(f"{what} needs GTSAM: pip install \".[gtsam]\" (or pip install gtsam).{broken}")
    import gtsam

    return gtsam


def linear_bearing_factor(gtsam, x_key: int, y_key: int, A: np.ndarray, b: np.ndarray, sigma: float):
    """GTSAM's own linear factor with error ``A (x - y) - b`` (2,), noise ``sigma I_2``.

    A ``JacobianFactor`` ``[A, -A] [x; y] = b`` inside a ``LinearContainerFactor`` linearised at
    ``x = y = 0``: its error at any point is the linear factor's at that point, exactly (a
    ``Point3``'s local coordinates at 0 are the point), and GTSAM evaluates it in C++.
    """
    A = np.array(A, dtype=float)
    jf = gtsam.JacobianFactor(x_key, A, y_key, -A, np.array(b, dtype=float), gtsam.noiseModel.Isotropic.Sigma(2, sigma))
    origin = gtsam.Values()
    origin.insert(x_key, np.zeros(3))
    origin.insert(y_key, np.zeros(3))
    return gtsam.LinearContainerFactor(jf, origin)


def bearing_factor(gtsam, x_key: int, y_key: int, rotation: np.ndarray, measured: np.ndarray, sigma_angle: float,
                   offset: np.ndarray | None = None):
    """``CustomFactor`` with the tangent-plane residual ``B_m h(x + R x_c, y)`` (2,) and its analytic Jacobians.

    The residual of :func:`~netfeat.estimation.measurements.bearing_residual` with its constant
    part ``M = B_m R^T`` (2, 3) computed once: ``e = M b``, ``de/dy = (M - e b^T) / d``
    (``= M (I - b b^T) / d``), ``de/dx = -de/dy``, ``b = (y - c) / d``.
    """
    R = np.array(rotation, dtype=float)
    M = tangent_basis(np.asarray(measured, dtype=float)) @ R.T
    shift = np.zeros(3) if offset is None else R @ np.asarray(offset, dtype=float)

    def error(this, values, H):
        w = values.atPoint3(y_key) - values.atPoint3(x_key) - shift
        d = float(np.sqrt(w @ w))
        b = w / d
        e = M @ b
        if H is not None:
            Hy = (M - np.outer(e, b)) / d
            H[0] = -Hy
            H[1] = Hy
        return e

    return gtsam.CustomFactor(gtsam.noiseModel.Isotropic.Sigma(2, sigma_angle), [x_key, y_key], error)

"""The three performance measures of Table I as functions of a dense information matrix ``H``.

Re-exported by :mod:`netfeat.measures` (which also holds their greedy objectives); see its
docstring for the measures and the choice of ``lambda_max(H^-1)`` for the spectral one.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from .._linalg import spd_inverse, spd_logdet
from ..errors import InputError
from ..validation import check_array

__all__ = ["logdet", "trace_inverse", "spectral", "all_measures"]


def _matrix(information) -> np.ndarray:
    """A square finite float matrix, or an InputError (text, complex, NaN or a wrong shape)."""
    H = check_array(information, "information", ndim=2)
    if H.shape[0] != H.shape[1]:
        raise InputError(f"'information' must be square; got shape {H.shape} instead.")
    return H


def logdet(information: np.ndarray) -> float:
    """``log det H`` (higher is better; the paper's entropy measure is its negative).

    Parameters
    ----------
    information : (n, n) float array
        ``H``, symmetric positive definite.

    Returns
    -------
    float
        ``log det H``.

    Raises
    ------
    NotPositiveDefiniteError
        When ``H`` is not positive definite.
    """
    return spd_logdet(_matrix(information))


def trace_inverse(information: np.ndarray) -> float:
    """``Tr(H^-1)``, the total error variance (lower is better).

    Parameters
    ----------
    information : (n, n) float array
        ``H``, symmetric positive definite.

    Returns
    -------
    float
        ``Tr(H^-1)``.

    Raises
    ------
    NotPositiveDefiniteError
        When ``H`` is not positive definite.
    """
    return float(np.trace(spd_inverse(_matrix(information))))


def _lambda_min(H: np.ndarray) -> float:
    return float(scipy.linalg.eigh(H, eigvals_only=True, subset_by_index=[0, 0], check_finite=False)[0])


def spectral(information: np.ndarray) -> float:
    """``lambda_max(H^-1) = 1 / lambda_min(H)``, the spectral norm of the covariance (lower is better).

    Parameters
    ----------
    information : (n, n) float array
        ``H``, symmetric positive definite.

    Returns
    -------
    float
        ``1 / lambda_min(H)``.

    Raises
    ------
    InputError
        When ``H`` is not positive definite (or not square).
    """
    lam = _lambda_min(_matrix(information))
    if lam <= 0:
        raise InputError("The information matrix is not positive definite; its spectral measure is undefined.")
    return 1.0 / lam


def all_measures(information: np.ndarray) -> dict[str, float]:
    """The three measures as ``{"logdet", "trace_inverse", "spectral"}``.

    Parameters
    ----------
    information : (n, n) float array
        ``H``, symmetric positive definite.

    Returns
    -------
    dict of str to float
        ``{"logdet", "trace_inverse", "spectral"}``.
    """
    H = _matrix(information)
    return {"logdet": logdet(H), "trace_inverse": trace_inverse(H), "spectral": spectral(H)}

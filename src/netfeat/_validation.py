"""Validation helpers used once, at the public boundary.

Inner numerics trust data that passed through here.  Messages say what is wrong
and how to fix it.
"""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np

from .errors import InputError, NotPositiveDefiniteError

#: Relative tolerance for symmetry and positive semi-definiteness checks:
#: ``|A - A^T| <= SYM_RTOL * max|A|`` and ``lambda_min >= -PSD_RTOL * lambda_max``.
#: 1e-9 leaves room for the rounding of float64 Schur complements (about 1e-13
#: relative) while still rejecting matrices that are wrong by construction.
SYM_RTOL = 1e-9
PSD_RTOL = 1e-9

RandomLike = None | int | np.random.Generator


def check_random_state(rng: RandomLike) -> np.random.Generator:
    """Normalise ``rng`` (None, int seed or Generator) to a ``numpy.random.Generator``.

    Examples
    --------
    >>> g = check_random_state(3)
    >>> bool(g.integers(10) == check_random_state(3).integers(10))
    True
    """
    if rng is None or isinstance(rng, (numbers.Integral, np.integer)):
        if rng is not None and int(rng) < 0:
            raise InputError(f"The seed must be a non-negative integer. Got {rng} instead.")
        return np.random.default_rng(None if rng is None else int(rng))
    if isinstance(rng, np.random.Generator):
        return rng
    raise InputError(
        "rng must be None, a non-negative int seed or a numpy.random.Generator; "
        f"got {type(rng).__name__} instead."
    )


def check_int(value: Any, name: str, low: int | None = None, high: int | None = None) -> int:
    """Check that ``value`` is an integer in ``[low, high]`` and return it as ``int``."""
    if isinstance(value, bool) or not isinstance(value, (numbers.Integral, np.integer)):
        raise InputError(f"The '{name}' parameter must be an int; got {value!r} instead.")
    value = int(value)
    lo = "-inf" if low is None else str(low)
    hi = "inf)" if high is None else f"{high}]"
    if (low is not None and value < low) or (high is not None and value > high):
        raise InputError(
            f"The '{name}' parameter must be an int in the range [{lo}, {hi}. Got {value} instead."
        )
    return value


def check_float(
    value: Any,
    name: str,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """Check that ``value`` is a finite real number within the stated bounds."""
    if isinstance(value, bool) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        raise InputError(f"The '{name}' parameter must be a real number; got {value!r} instead.")
    value = float(value)
    if not np.isfinite(value):
        raise InputError(f"The '{name}' parameter must be finite; got {value} instead.")
    bad = (
        (low is not None and (value < low or (low_open and value == low)))
        or (high is not None and (value > high or (high_open and value == high)))
    )
    if bad:
        lb = "(" if low_open else "["
        hb = ")" if high_open else "]"
        lo = "-inf" if low is None else f"{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        raise InputError(
            f"The '{name}' parameter must be in the range {lb}{lo}, {hi}{hb}. Got {value:g} instead."
        )
    return value


def check_array(
    value: Any,
    name: str,
    ndim: int | None = None,
    shape: tuple[int | None, ...] | None = None,
    dtype: type = np.float64,
    finite: bool = True,
) -> np.ndarray:
    """Convert to an array of ``dtype`` and check its dimension, shape and finiteness."""
    try:
        arr = np.asarray(value)
    except Exception as exc:  # noqa: BLE001 - any conversion failure is bad input
        raise InputError(f"'{name}' could not be converted to an array: {exc}") from None
    if dtype is np.float64:
        if arr.dtype.kind not in "fiub":
            raise InputError(f"'{name}' must hold real numbers; got dtype {arr.dtype} instead.")
        arr = arr.astype(np.float64, copy=False)
    elif dtype is np.int64:
        if arr.size and arr.dtype.kind not in "iu":
            raise InputError(f"'{name}' must hold integers; got dtype {arr.dtype} instead.")
        arr = arr.astype(np.int64, copy=False)
    elif dtype is bool:
        if arr.size and arr.dtype.kind != "b":
            raise InputError(f"'{name}' must hold booleans; got dtype {arr.dtype} instead.")
        arr = arr.astype(bool, copy=False)
    if ndim is not None and arr.ndim != ndim:
        raise InputError(
            f"Expected a {ndim}-D array for '{name}', got a {arr.ndim}-D array of shape "
            f"{arr.shape} instead."
        )
    if shape is not None:
        if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
            want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
            raise InputError(f"'{name}' must have shape {want}; got {arr.shape} instead.")
    if finite and arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        bad = int(np.count_nonzero(~np.isfinite(arr)))
        raise InputError(f"'{name}' contains {bad} non-finite value(s) (NaN or inf); replace them.")
    return arr


def check_symmetric(a: np.ndarray, name: str, rtol: float = SYM_RTOL) -> np.ndarray:
    """Check that the last two axes of ``a`` are symmetric to ``rtol`` and return the symmetrised array."""
    if a.shape[-1] != a.shape[-2]:
        raise InputError(f"'{name}' must be square; got shape {a.shape} instead.")
    scale = max(float(np.max(np.abs(a))) if a.size else 0.0, np.finfo(float).tiny)
    asym = float(np.max(np.abs(a - np.swapaxes(a, -1, -2)))) if a.size else 0.0
    if asym > rtol * scale:
        raise InputError(
            f"'{name}' is not symmetric: max |A - A^T| = {asym:.3g} exceeds {rtol:g} x max|A| "
            f"= {rtol * scale:.3g}."
        )
    return 0.5 * (a + np.swapaxes(a, -1, -2))


def check_positive_definite(a: np.ndarray, name: str) -> np.ndarray:
    """Check that ``a`` is symmetric positive definite; return its lower Cholesky factor."""
    a = check_symmetric(a, name)
    try:
        return np.linalg.cholesky(a)
    except np.linalg.LinAlgError:
        raise NotPositiveDefiniteError(
            f"'{name}' is not positive definite (Cholesky failed); add prior information "
            "so that every state is observable."
        ) from None

"""Validation helpers used once, at the public boundary.

Inner numerics trust data that passed through here.  Messages say what is wrong
and how to fix it.
"""

from __future__ import annotations

import numbers
import os
import weakref
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp

from ._linalg import blas_threads
from .errors import ConfigError, InputError, NetfeatError, NotPositiveDefiniteError

#: Relative tolerance for symmetry and positive semi-definiteness checks:
#: ``|A - A^T| <= SYM_RTOL * max|A|`` and ``lambda_min >= -PSD_RTOL * lambda_max``.
#: 1e-9 leaves room for the rounding of float64 Schur complements (about 1e-13
#: relative) while still rejecting matrices that are wrong by construction.
SYM_RTOL = 1e-9
PSD_RTOL = 1e-9

RandomLike = None | int | np.random.Generator

_INT64_MAX = int(np.iinfo(np.int64).max)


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


def check_path(value: Any, what: str = "path") -> Path:
    """``value`` as a ``pathlib.Path``: a ``str``, ``bytes`` (decoded as the file system does) or
    ``os.PathLike``; anything else (an open file, an int, None, a generator) is one :class:`InputError`.

    ``what`` names the argument in the message (``"problem file"``, ``"-o"``).
    """
    if isinstance(value, bytes):
        value = os.fsdecode(value)
    if isinstance(value, os.PathLike):
        value = os.fspath(value)
        if isinstance(value, bytes):
            value = os.fsdecode(value)
    if not isinstance(value, str):
        hint = " (pass the file's path, not the open file)" if hasattr(value, "read") or hasattr(value, "write") else ""
        raise InputError(f"The {what} must be a path (str or os.PathLike); got {type(value).__name__} instead{hint}.")
    if value == "":
        raise InputError(f"The {what} is empty; name a file.")
    if "\0" in value:
        raise InputError(f"The {what} {value!r} holds a NUL character; no file has such a name.")
    return Path(value)


def check_list(value: Any, name: str) -> list:
    """``value`` as a list of its items: a list, tuple, array or other iterable (a generator), never text."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
        raise InputError(f"'{name}' must be a list of arrays (one per feature); got {type(value).__name__} instead.")
    return list(value)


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



def check_option_value(value: Any, label: str, kind: str, *, low: float | None = None, high: float | None = None,
                       low_open: bool = False, high_open: bool = False, choices: tuple[str, ...] = (),
                       none: bool = False) -> Any:
    """``value`` of a declared option (a selector's or an estimator's), validated against its declaration.

    Parameters
    ----------
    value : object
        The option's value.
    label : str
        The name the error gives (``draws``, ``estimator_options.lag``).
    kind : {"int", "float", "bool", "choice"}
        The declared type; ``"choice"`` is one of ``choices``.
    low, high : float, optional
        Bounds of a number (inclusive unless ``low_open`` / ``high_open``).
    low_open, high_open : bool
        Strict bounds.
    choices : tuple of str
        The values of a ``"choice"``.
    none : bool
        None is allowed.

    Returns
    -------
    object
        ``value`` as an int, float, bool or str (or None where allowed).

    Raises
    ------
    InputError
        One line naming ``label``: a wrong type, out of bounds, not one of the choices.
    """
    if value is None and none:
        return None
    if kind == "int":
        return check_int(value, label, low=None if low is None else int(low), high=None if high is None else int(high))
    if kind == "float":
        return check_float(value, label, low=low, high=high, low_open=low_open, high_open=high_open)
    if kind == "bool":
        if not isinstance(value, (bool, np.bool_)):
            raise InputError(f"The '{label}' parameter must be true or false; got {value!r} instead.")
        return bool(value)
    if not isinstance(value, str) or value not in choices:
        raise InputError(f"The '{label}' parameter must be one of {', '.join(choices)}; got {value!r} instead.")
    return value


def name_value_options(items: list[str], flag: str = "--selector-option", example: str = "epsilon=0.2") -> dict[str, Any]:
    """``NAME=VALUE`` items of a repeated flag (``--selector-option``, ``--estimator-option``) as a dict.

    A value is read as a TOML value where it is one (``0.2``, ``10``, ``true``), else as a string
    (``trace``); a ``-`` in a name is read as ``_`` (``sketch-size=8`` is ``sketch_size``).

    Parameters
    ----------
    items : list of str
        The flag's values, in the order given (a later one wins).
    flag : str
        The flag, for the message.
    example : str
        An example item, for the message.

    Returns
    -------
    dict
        Name -> value.

    Raises
    ------
    ConfigError
        An item without ``=`` or without a name.

    Examples
    --------
    >>> name_value_options(["epsilon=0.2", "measure=trace", "reweight=true"])
    {'epsilon': 0.2, 'measure': 'trace', 'reweight': True}
    """
    import tomllib

    out: dict[str, Any] = {}
    for item in items:
        name, eq, text = item.partition("=")
        if not eq or not name.strip():
            raise ConfigError(f"{flag} takes NAME=VALUE (e.g. {example}); got {item!r}.")
        try:
            value = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = text.strip()
        out[name.strip().replace("-", "_")] = value
    return out


def option_pairs(options: Any, key: str, scalar: bool = False) -> tuple[tuple[str, Any], ...]:
    """Options (a mapping, or ``(name, value)`` pairs) as sorted pairs: hashable, for a frozen record.

    Parameters
    ----------
    options : mapping or sequence of pairs
        ``{name: value}`` or ``[(name, value), ...]``.
    key : str
        The setting's name (``selector_options``), for the message.
    scalar : bool
        Refuse a value that is not a number, a bool or a string (a TOML array or table).

    Returns
    -------
    tuple of (str, object) pairs
        Sorted by name.

    Raises
    ------
    ConfigError
        Not a table of ``option = value``, a name given twice or not a string, or (``scalar``) a value
        that is a list or a table.
    """
    from collections.abc import Mapping

    if isinstance(options, Mapping):
        items = list(options.items())
    elif isinstance(options, (tuple, list)) and all(isinstance(p, (tuple, list)) and len(p) == 2 for p in options):
        items = [tuple(p) for p in options]
    else:
        raise ConfigError(f"'{key}' must be a table of option = value; got {options!r}.")
    if not all(isinstance(k, str) for k, _ in items) or len({k for k, _ in items}) != len(items):
        raise ConfigError(f"'{key}' must name each option once, by a string; got {options!r}.")
    if scalar:
        for k, v in items:
            if not isinstance(v, (str, numbers.Real, np.bool_)) or isinstance(v, np.ndarray):
                raise ConfigError(f"'{key}.{k}' must be a number, true/false or a string; got {v!r}.")
    return tuple(sorted((k, v) for k, v in items))


def _refuse_past_int64(a: np.ndarray, label: str, what: str) -> None:
    """Refuse an unsigned array holding a value past 2**63 - 1, which a cast to int64 would wrap to a negative."""
    if a.size and a.dtype.kind == "u" and int(a.max()) > _INT64_MAX:
        raise InputError(f"'{label}' holds {int(a.max())}, beyond the int64 range{what}.")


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
        _refuse_past_int64(arr, name, " (at most 2**63 - 1)")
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


# --- feature blocks -------------------------------------------------------------------------
def _psd_by_cholesky(blk: np.ndarray) -> bool:
    """True when every ``blk + delta I`` has a Cholesky factor, ``delta = PSD_RTOL max|B|`` per block.

    ``max|B_ab| <= lambda_max(B)`` for a PSD ``B``, so success proves ``lambda_min > -delta >=
    -PSD_RTOL lambda_max``: the eigenvalue test of :func:`check_psd_blocks` passes, at about a
    tenth of its cost.  On failure the caller runs the eigenvalue test (and its message).
    """
    sym = 0.5 * blk + 0.5 * np.swapaxes(blk, 1, 2)  # 0.5 (B + B^T) without overflowing near float64's largest
    delta = PSD_RTOL * np.max(np.abs(sym), axis=(1, 2))
    i = np.arange(sym.shape[1])
    sym[:, i, i] += np.maximum(delta, np.finfo(float).tiny)[:, None]
    try:
        with blas_threads(1):
            np.linalg.cholesky(sym)
    except np.linalg.LinAlgError:
        return False
    return True


def check_psd_blocks(positions: np.ndarray, blk: np.ndarray, psd: bool = True) -> None:
    """Refuse an asymmetric block of ``blk`` (g, s, s), or (``psd``) an indefinite one, naming its feature.

    ``positions`` (g,) are the blocks' positions in their FeatureSet, which the message names.
    """
    if not blk.size:
        return
    asym = np.max(np.abs(blk - np.swapaxes(blk, 1, 2)), axis=(1, 2))
    scale = np.maximum(np.max(np.abs(blk), axis=(1, 2)), np.finfo(float).tiny)
    if np.any(asym > SYM_RTOL * scale):
        f = int(positions[np.argmax(asym > SYM_RTOL * scale)])
        raise InputError(f"Feature {f}: its block is not symmetric (max |H - H^T| = {asym.max():.3g}).")
    if not psd or _psd_by_cholesky(blk):
        return
    with blas_threads(1):  # batched small problems: threads cost more than they save
        w = np.linalg.eigvalsh(0.5 * (blk + np.swapaxes(blk, 1, 2)))
    bad = w[:, 0] < -PSD_RTOL * np.maximum(np.abs(w[:, -1]), np.finfo(float).tiny)
    if np.any(bad):
        f = int(positions[np.argmax(bad)])
        raise NotPositiveDefiniteError(
            f"Feature {f}: its block is indefinite (smallest eigenvalue {w[np.argmax(bad), 0]:.3g}); "
            "an information matrix H^f must be PSD."
        )


# --- CSR structure -----------------------------------------------------------------------------
# scipy trusts the structure of a CSR matrix it is handed: an ``indptr`` that is not monotone or
# points past the data, or a column index past n, reads or writes out of bounds in its C++ kernels
# (a segfault, not an exception).  Every CSR that reaches scipy from a file or a caller passes
# :func:`check_csr_arrays` first, which works on copies and never hands scipy an unchecked array.



def _index_array(a: Any, label: str) -> np.ndarray:
    """A 1-D integer array as a fresh int64 copy; a uint64 entry past 2**63 - 1 is refused, not wrapped."""
    a = np.asarray(a)
    if a.ndim != 1:
        raise InputError(f"'{label}' must be a 1-D array; got shape {a.shape} instead.")
    if a.size and a.dtype.kind not in "iu":
        raise InputError(f"'{label}' must hold integers (int64 or int32); got dtype {a.dtype} instead.")
    _refuse_past_int64(a, label, " of an index")
    return a.astype(np.int64, copy=True)


def _real_data(a: Any, label: str) -> np.ndarray:
    """The values of a sparse matrix as a fresh 1-D finite float64 copy (complex and text refused)."""
    a = np.asarray(a)
    if a.ndim != 1:
        raise InputError(f"'{label}' must be a 1-D array; got shape {a.shape} instead.")
    if a.size and a.dtype.kind not in "fiub":
        raise InputError(f"'{label}' must hold real numbers; got dtype {a.dtype} instead.")
    a = a.astype(np.float64, copy=True)
    if not np.all(np.isfinite(a)):
        bad = int(np.count_nonzero(~np.isfinite(a)))
        raise InputError(f"'{label}' contains {bad} non-finite value(s) (NaN or inf); replace them.")
    return a


def _shape_pair(shape: Any, label: str) -> tuple[int, int]:
    s = np.asarray(shape)
    if s.shape != (2,) or (s.size and s.dtype.kind not in "iu"):
        raise InputError(f"'{label}' must be two non-negative integers (rows, columns); got {s.tolist()!r}.")
    rows, cols = (int(v) for v in s)
    if min(rows, cols) < 0 or max(rows, cols) > _INT64_MAX:
        raise InputError(f"'{label}' must be two non-negative integers below 2**63; got {(rows, cols)}.")
    return rows, cols


def check_csr_arrays(data: Any, indices: Any, indptr: Any, shape: Any, name: str,
                     label: str = "{name}.{part}") -> sp.csr_matrix:
    """A canonical float64 CSR matrix built from checked copies of its three arrays.

    Checks, in order: integer ``indices`` and ``indptr`` (int64, int32 or unsigned, cast to int64
    with a range check, so a uint64 entry cannot wrap); ``len(indptr) == rows + 1``;
    ``indptr[0] == 0``; ``indptr`` non-decreasing; ``indptr[-1] == len(indices) == len(data)``;
    ``0 <= indices < columns``; finite real ``data``.  Column indices that are unsorted or
    repeated within a row are canonicalised (repeats summed, as scipy does) on the copy.  The
    caller's arrays are never modified nor shared.

    Parameters
    ----------
    data : (nnz,) real array
    indices : (nnz,) integer array
        Column of each entry.
    indptr : (rows + 1,) integer array
        Row ``i`` holds entries ``indptr[i]:indptr[i+1]``.
    shape : (2,) integers
        ``(rows, columns)``.
    name : str
        The matrix, for messages.
    label : str
        How a part is named in messages: ``"{name}.{part}"`` (API) or ``"{name}_{part}"`` (files).

    Raises
    ------
    InputError
        Naming the array and what is wrong with it.
    """
    def lab(part: str) -> str:
        return label.format(name=name, part=part)

    rows, cols = _shape_pair(shape, lab("shape"))
    ptr = _index_array(indptr, lab("indptr"))
    idx = _index_array(indices, lab("indices"))
    val = _real_data(data, lab("data"))
    nnz = len(idx)
    _check_indptr(ptr, rows, nnz, lab)
    if len(val) != nnz:
        raise InputError(f"'{lab('data')}' must have as many entries as '{lab('indices')}' ({nnz}); got {len(val)}.")
    if nnz and (int(idx.min()) < 0 or int(idx.max()) >= cols):
        raise InputError(f"'{lab('indices')}' holds column indices outside [0, {cols - 1}].")
    A = sp.csr_matrix((val, idx, ptr), shape=(rows, cols))
    if not _canonical(idx, ptr):
        A.sum_duplicates()  # sorts too; on our copy only
    A.has_canonical_format = True
    return A


def _check_indptr(ptr: np.ndarray, rows: int, nnz: int, lab) -> None:
    """``indptr`` of ``rows + 1`` entries rising from 0 to ``nnz`` (its int64 copy, so no wrap-around)."""
    where = lab("indptr")
    if len(ptr) != rows + 1:
        raise InputError(f"'{where}' must have rows + 1 = {rows + 1} entries; got {len(ptr)}.")
    if ptr[0] != 0:
        raise InputError(f"'{where}' must start at 0; got {int(ptr[0])}.")
    drops = np.flatnonzero(ptr[1:] < ptr[:-1])
    if len(drops):
        k = int(drops[0]) + 1
        raise InputError(f"'{where}' must be non-decreasing; entry {k} ({int(ptr[k])}) is below entry {k - 1} "
                         f"({int(ptr[k - 1])}).")
    if ptr[-1] != nnz:
        raise InputError(f"'{where}' must end at len('{lab('indices')}') = {nnz}; got {int(ptr[-1])}.")


def _canonical(indices: np.ndarray, indptr: np.ndarray) -> bool:
    """True when the column indices increase strictly within every row."""
    if len(indices) < 2:
        return True
    same_row = np.ones(len(indices) - 1, dtype=bool)
    starts = indptr[1:-1]
    starts = starts[(starts > 0) & (starts < len(indices))]
    same_row[starts - 1] = False
    return bool(np.all(np.diff(indices)[same_row] > 0))


#: Matrices fresh from :func:`check_csr_arrays` that their maker handed on (:func:`mark_checked`),
#: by ``id``; weak, so an entry goes with its matrix.
_HANDED_ON: weakref.WeakValueDictionary[int, Any] = weakref.WeakValueDictionary()


def mark_checked(A: sp.csr_matrix) -> None:
    """Let the next :func:`check_sparse_matrix` of ``A`` return it as it is, once.

    For a matrix just made by :func:`check_csr_arrays` that no one else holds (a file loader's),
    so that it is checked and copied once, not again by :class:`~netfeat.Problem`.
    """
    _HANDED_ON[id(A)] = A


def check_sparse_matrix(value: Any, name: str) -> sp.csr_matrix:
    """Any scipy.sparse matrix or array as a checked canonical float64 CSR copy (see :func:`check_csr_arrays`).

    CSR and CSC arrays are checked before scipy touches them; COO triplets are checked and
    sorted here; other formats (BSR, DIA, LIL, DOK) go through scipy's conversion to COO first,
    whose errors become an :class:`InputError`.  A matrix passed to :func:`mark_checked` is
    returned as it is (once).
    """
    if _HANDED_ON.get(id(value)) is value:
        del _HANDED_ON[id(value)]
        return value
    fmt = getattr(value, "format", None)
    try:
        if fmt == "csr":
            return check_csr_arrays(value.data, value.indices, value.indptr, value.shape, name)
        if fmt == "csc":
            At = check_csr_arrays(value.data, value.indices, value.indptr, value.shape[::-1], name)
            return sp.csr_matrix(At.T)
        coo = value if fmt == "coo" else value.tocoo()
        return _coo_to_csr(coo.data, coo.row, coo.col, coo.shape, name)
    except NetfeatError:
        raise
    except (ValueError, TypeError, IndexError, AttributeError, OverflowError) as exc:
        raise InputError(f"'{name}' is not a usable sparse matrix ({type(exc).__name__}: {exc}).") from None


def _coo_to_csr(data: Any, row: Any, col: Any, shape: Any, name: str) -> sp.csr_matrix:
    rows, cols = _shape_pair(shape, f"{name}.shape")
    r, c = _index_array(row, f"{name}.row"), _index_array(col, f"{name}.col")
    val = _real_data(data, f"{name}.data")
    if not len(r) == len(c) == len(val):
        raise InputError(f"'{name}.row', '.col' and '.data' must have the same length; "
                         f"got {len(r)}, {len(c)} and {len(val)}.")
    for a, hi, part in ((r, rows, "row"), (c, cols, "col")):
        if len(a) and (int(a.min()) < 0 or int(a.max()) >= hi):
            raise InputError(f"'{name}.{part}' holds indices outside [0, {hi - 1}].")
    order = np.lexsort((c, r))
    ptr = np.zeros(rows + 1, dtype=np.int64)
    np.cumsum(np.bincount(r, minlength=rows), out=ptr[1:])
    return check_csr_arrays(val[order], c[order], ptr, (rows, cols), name)

"""Dense linear-algebra kernels shared by scores, measures and selectors.

Speed notes (see :mod:`netfeat.bench` for the measurements):

* :func:`spd_inverse` factors and inverts in place (LAPACK ``potrf`` + ``potri`` on the
  Fortran view of a C-ordered symmetric matrix, which is the matrix itself), then mirrors
  the triangle block by block: no Fortran copy and no ``n^2``-sized index arrays.
* Support blocks ``A[S_f, S_f]`` are gathered with one ``take`` on flat positions
  (:func:`flat_block_index`), several times faster than two broadcast fancy indices.
* :func:`blas_threads` runs BLAS/LAPACK on one thread around batches of small matrices.
  OpenBLAS threads every call above a size threshold; for thousands of ``s x s`` problems
  (``s`` of a few tens) the thread start and join of each call cost more than the flops, and
  on a busy machine a batched solve was measured 10 to 100 times slower than on one thread.
"""

from __future__ import annotations

import functools
from contextlib import contextmanager
from typing import Iterator

import numpy as np
import scipy.linalg
from scipy.linalg import blas, lapack

from .errors import NotPositiveDefiniteError
from .kernels import score_kernels

__all__ = ["spd_inverse", "spd_logdet", "gather_blocks", "flat_block_index", "take_blocks", "blas_threads",
           "subtract_outer", "THREADED_MIN_N"]

#: Dense factorizations of matrices smaller than this run BLAS on one thread (:func:`blas_threads`).
#: OpenBLAS synchronises its threads several times per call; at n = 630 two threads gave 7 ms
#: against 11 ms on one thread on an idle 2-core machine, but 100 ms to 2.6 s while another
#: process kept a core busy.  From a few thousand on, the flops amortise the synchronisation.
THREADED_MIN_N = 2000

#: Side of the square tiles in which :func:`spd_inverse` mirrors the computed triangle:
#: 256 x 256 doubles (512 KiB) keep a tile and its transpose within the L2 cache.
_MIRROR_TILE = 256


#: Up to this size :func:`_mirror_lower` copies through a cached strict-upper mask in one
#: ``np.copyto`` (0.9 ms against 1.9 ms for the tiles at n = 630; the mask is n^2 bytes).
_MIRROR_MASK_MAX_N = 2048


@functools.lru_cache(maxsize=4)
def _strict_upper_mask(n: int) -> np.ndarray:
    mask = np.triu(np.ones((n, n), dtype=bool), 1)
    mask.setflags(write=False)
    return mask


def _mirror_lower(A: np.ndarray) -> None:
    """Copy the lower triangle of the square C-ordered ``A`` onto its upper triangle, in place."""
    n = A.shape[0]
    kern = score_kernels()
    if kern is not None:  # tiles in L1: about 2.5x the masked copy at n = 630
        kern.mirror_lower(A)
        return
    if n <= _MIRROR_MASK_MAX_N:
        np.copyto(A, A.T, where=_strict_upper_mask(n))
        return
    for j0 in range(0, n, _MIRROR_TILE):
        j1 = min(j0 + _MIRROR_TILE, n)
        D = A[j0:j1, j0:j1]
        iu = np.triu_indices(j1 - j0, k=1)
        D[iu] = D.T[iu]
        if j1 < n:
            A[j0:j1, j1:] = A[j1:, j0:j1].T


def spd_inverse(H: np.ndarray, name: str = "information matrix", overwrite: bool = False) -> np.ndarray:
    """Inverse of a symmetric positive definite matrix by Cholesky (LAPACK potrf + potri).

    Parameters
    ----------
    H : (n, n) float array
        Symmetric positive definite (only its lower triangle, in C order, is read).
    name : str
        What ``H`` is, for the error message.
    overwrite : bool
        Reuse the memory of ``H`` (a C-contiguous float64 array) for the result; ``H`` is
        destroyed.  Saves one ``n x n`` copy (317 MB at n = 6,300).

    Returns
    -------
    (n, n) float array, exactly symmetric.
    """
    if overwrite and isinstance(H, np.ndarray) and H.dtype == np.float64 and H.flags.c_contiguous:
        A = H
    else:
        A = np.array(H, dtype=np.float64, order="C", copy=True)
    # A C-ordered array read in Fortran order is its transpose, which equals A for symmetric A;
    # LAPACK works on that F-contiguous view in place, on its upper (our lower) triangle.
    with blas_threads(1 if A.shape[0] < THREADED_MIN_N else None):
        c, info = lapack.dpotrf(A.T, lower=False, clean=False, overwrite_a=True)
        if info != 0:
            raise NotPositiveDefiniteError(
                f"The {name} is not positive definite (Cholesky failed at pivot {info}); "
                "every state needs prior information."
            )
        inv, info = lapack.dpotri(c, lower=False, overwrite_c=True)
    if info != 0:  # pragma: no cover - potri fails only on a singular factor, caught above
        raise NotPositiveDefiniteError(f"The {name} is singular.")
    out = inv.T  # C-ordered again (the memory of A when LAPACK worked in place)
    _mirror_lower(out)
    return out


def spd_logdet(H: np.ndarray, name: str = "information matrix") -> float:
    """``log det H`` of a symmetric positive definite matrix by Cholesky."""
    try:
        c = scipy.linalg.cholesky(H, lower=False, check_finite=False)
    except np.linalg.LinAlgError:
        raise NotPositiveDefiniteError(f"The {name} is not positive definite.") from None
    return float(2.0 * np.sum(np.log(np.diag(c))))


def gather_blocks(A: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``A[S_f, S_f]`` for each row ``S_f`` of ``index`` (g, s): a (g, s, s) array."""
    return A[index[:, :, None], index[:, None, :]]


def flat_block_index(index: np.ndarray, n: int) -> np.ndarray:
    """Positions of ``A[S_f, S_f]`` in ``A.ravel()`` for an ``(n, n)`` C-ordered ``A``: (g, s, s) int array.

    ``index`` is (g, s), one support per row.
    """
    index = np.asarray(index, dtype=np.intp)
    return index[:, :, None] * n + index[:, None, :]


def take_blocks(A: np.ndarray, flat: np.ndarray) -> np.ndarray:
    """``A[S_f, S_f]`` for flat positions from :func:`flat_block_index`; same result as :func:`gather_blocks`."""
    return A.reshape(-1).take(flat)


def subtract_outer(A: np.ndarray, X: np.ndarray, Y: np.ndarray | None = None) -> None:
    """``A <- A - X Y^T`` in place, for a C-contiguous (n, n) ``A`` and ``X``, ``Y`` (n, r).

    With ``Y`` None (``X X^T``) below ``THREADED_MIN_N``, numpy's ``X @ X.T`` (syrk) keeps
    ``A`` exactly symmetric.  From ``THREADED_MIN_N`` on, one BLAS ``dgemm`` with
    ``beta = 1`` writes into ``A`` directly (no ``n x n`` temporary: 317 MB at n = 6,300).  It
    works on ``A.T``, which is ``A`` read in Fortran order, so it needs ``X Y^T`` symmetric
    (true for the Woodbury downdates that use it).
    """
    n = A.shape[0]
    if n < THREADED_MIN_N:
        A -= X @ (X if Y is None else Y).T
        return
    out = blas.dgemm(-1.0, X, X if Y is None else Y, beta=1.0, c=A.T, trans_b=1, overwrite_c=1)
    if not np.shares_memory(out, A):  # pragma: no cover - scipy copied c: write back
        A[...] = out.T


# -- BLAS threads ----------------------------------------------------------------------
_BLAS: list | None = None  # threadpoolctl controllers of the loaded BLAS libraries (numpy's, scipy's)


def _blas_controllers() -> list:
    global _BLAS
    if _BLAS is None:
        from threadpoolctl import ThreadpoolController

        _BLAS = [lc for lc in ThreadpoolController().lib_controllers if lc.user_api == "blas"]
    return _BLAS


@contextmanager
def blas_threads(limit: int | None = 1) -> Iterator[None]:
    """Run BLAS/LAPACK on at most ``limit`` threads inside the block (``None``: leave as is).

    Costs about a microsecond per library on entry and exit (threadpoolctl).

    Examples
    --------
    >>> import numpy as np
    >>> with blas_threads(1):
    ...     float(np.linalg.det(np.eye(3)))
    1.0
    """
    libs = _blas_controllers() if limit is not None else []
    before = [lc.get_num_threads() for lc in libs]
    for lc, b in zip(libs, before):
        if b is not None and b > limit:
            lc.set_num_threads(limit)
    try:
        yield
    finally:
        for lc, b in zip(libs, before):
            if b is not None and b > limit:
                lc.set_num_threads(b)

"""Dense linear-algebra kernels shared by scores, measures and selectors."""

from __future__ import annotations

import numpy as np
import scipy.linalg
from scipy.linalg import lapack

from .errors import NotPositiveDefiniteError

__all__ = ["spd_inverse", "spd_logdet", "gather_blocks"]


def spd_inverse(H: np.ndarray, name: str = "information matrix") -> np.ndarray:
    """Inverse of a symmetric positive definite matrix by Cholesky (LAPACK potrf + potri)."""
    c, info = lapack.dpotrf(H, lower=False, clean=False, overwrite_a=False)
    if info != 0:
        raise NotPositiveDefiniteError(
            f"The {name} is not positive definite (Cholesky failed at pivot {info}); "
            "every state needs prior information."
        )
    inv, info = lapack.dpotri(c, lower=False, overwrite_c=True)
    if info != 0:  # pragma: no cover - potri fails only on a singular factor, caught above
        raise NotPositiveDefiniteError(f"The {name} is singular.")
    iu = np.triu_indices_from(inv, k=1)
    inv[(iu[1], iu[0])] = inv[iu]
    return inv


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

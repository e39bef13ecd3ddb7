"""Small batched kernels of the greedy objectives (:mod:`netfeat.measures`)."""

from __future__ import annotations

import numpy as np

def _add_identity(A: np.ndarray) -> np.ndarray:
    """``A + I`` in place for a stack of square matrices (g, r, r)."""
    d = np.arange(A.shape[-1])
    A[:, d, d] += 1.0
    return A


def _project(X: np.ndarray, T: np.ndarray) -> np.ndarray:
    """``T^T X T`` for ``X`` (g, 3q, 3q) and ``T = blkdiag(T_1, ..., T_q)`` given as (g, q, 3, 2): (g, 2q, 2q)."""
    g, q = T.shape[:2]
    Y = np.matmul(np.swapaxes(T, 2, 3), X.reshape(g, q, 3, 3 * q))  # rows: T_o^T X[o, :]
    Y = Y.reshape(g, 2 * q, q, 3).transpose(0, 2, 1, 3)  # (g, q_p, 2q, 3)
    Z = np.matmul(Y, T)  # columns: X[:, p] T_p
    return Z.transpose(0, 2, 1, 3).reshape(g, 2 * q, 2 * q)


def _upper_flat_index(index: np.ndarray, n: int) -> np.ndarray:
    """Like :func:`~netfeat._linalg.flat_block_index`, but every position in the upper triangle
    (row <= column) of the C-ordered ``(n, n)`` matrix: ``A[S, S]`` of a symmetric ``A`` of which
    only the upper triangle is kept; (g, s, s) int array."""
    index = np.asarray(index, dtype=np.intp)
    a, b = index[:, :, None], index[:, None, :]
    return np.minimum(a, b) * n + np.maximum(a, b)

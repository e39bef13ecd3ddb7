"""Small batched kernels of the greedy objectives (:mod:`netfeat.measures`) and the bearing structure of vision blocks."""

from __future__ import annotations

import numpy as np

from ..kernels.protocols import GreedyKernels

#: A block ``B_f`` has the bearing structure when, for every 3 x 3 diagonal block ``o`` of its
#: support, the null direction ``u_o`` of that block satisfies ``|B_f u_o| <= STRUCTURE_RTOL
#: max|B_f|``.  Vision blocks satisfy it exactly in exact arithmetic (``u_o`` is the bearing
#: ``b_o``: docs/paper-notes.md, note 8) and to 1e-16 .. 1e-13 in floating point; 1e-12 keeps every gain within
#: about 1e-12 of its generic value (far inside the 1e-10 greedy tie tolerance).
STRUCTURE_RTOL = 1e-12


def add_identity(A: np.ndarray) -> np.ndarray:
    """``A + I`` in place for a stack of square matrices (g, r, r)."""
    d = np.arange(A.shape[-1])
    A[:, d, d] += 1.0
    return A


def project(X: np.ndarray, T: np.ndarray) -> np.ndarray:
    """``T^T X T`` for ``X`` (g, 3q, 3q) and ``T = blkdiag(T_1, ..., T_q)`` given as (g, q, 3, 2): (g, 2q, 2q)."""
    g, q = T.shape[:2]
    Y = np.matmul(np.swapaxes(T, 2, 3), X.reshape(g, q, 3, 3 * q))  # rows: T_o^T X[o, :]
    Y = Y.reshape(g, 2 * q, q, 3).transpose(0, 2, 1, 3)  # (g, q_p, 2q, 3)
    Z = np.matmul(Y, T)  # columns: X[:, p] T_p
    return Z.transpose(0, 2, 1, 3).reshape(g, 2 * q, 2 * q)


def upper_flat_index(index: np.ndarray, n: int) -> np.ndarray:
    """Like :func:`~netfeat._linalg.flat_block_index`, but every position in the upper triangle
    (row <= column) of the C-ordered ``(n, n)`` matrix: ``A[S, S]`` of a symmetric ``A`` of which
    only the upper triangle is kept; (g, s, s) int array."""
    index = np.asarray(index, dtype=np.intp)
    a, b = index[:, :, None], index[:, None, :]
    return np.minimum(a, b) * n + np.maximum(a, b)


class Structure:
    """Bearing structure of a group's blocks: ``B_f = T_f Bt_f T_f^T`` (see :data:`STRUCTURE_RTOL`).

    ``T_f = blkdiag(T_o)`` spans, in each 3 x 3 diagonal block ``o`` of the support, the plane
    orthogonal to the null direction ``u_o`` of ``B_f[o, o]`` (the bearing of observation
    ``o`` for vision features), and ``Bt_f = T_f^T B_f T_f`` is ``2 s/3 x 2 s/3``.

    Attributes: ``slot`` (g,) row -> index into ``T``/``Bt`` or -1 (generic row); ``T``
    (k, q, 3, 2); ``Bt`` (k, 2q, 2q); ``all`` whether every row has the structure.
    """

    def __init__(self, block: np.ndarray):
        G, s = block.shape[:2]
        self.slot = np.full(G, -1, dtype=np.int64)
        self.T = self.Bt = None
        self.all = False
        if s % 3 or G == 0:
            return
        q = s // 3
        e = block.itemsize
        diag = np.lib.stride_tricks.as_strided(block, (G, q, 3, 3), (s * s * e, (3 * s + 3) * e, s * e, e))
        w, V = np.linalg.eigh(diag)  # ascending: V[..., 0] is the null direction u_o
        u = V[..., 0]
        resid = np.abs(np.einsum("gsoc,goc->gso", block.reshape(G, s, q, 3), u)).max(axis=(1, 2))
        ok = resid <= STRUCTURE_RTOL * np.abs(block).max(axis=(1, 2))
        if not np.any(ok):
            return
        rows = np.flatnonzero(ok)
        self.slot[rows] = np.arange(len(rows))
        self.T = np.ascontiguousarray(V[rows][..., 1:])
        Bt = project(block[rows], self.T)
        self.Bt = 0.5 * (Bt + Bt.transpose(0, 2, 1))
        self.all = len(rows) == G


def slogdet_stack(A: np.ndarray):
    """``np.linalg.slogdet`` of a stack of float64 matrices: its gufunc without the wrapper's checks
    (bitwise the same numbers; numpy's own when the private module is missing)."""
    return _SLOGDET(A, signature="d->dd") if _SLOGDET is not None else np.linalg.slogdet(A)


_SLOGDET = getattr(getattr(np.linalg, "_umath_linalg", None), "slogdet", None)


class Packed:
    """Every candidate's log det gain data in flat arrays, for the compiled kernels (``kernels._greedy``).

    For feature ``f``: ``kind[f]`` is 0 (empty support: gain 0), 1 (bearing structure) or 2
    (generic); its support is ``index[ptr[f]:ptr[f+1]]`` (the feature set's own arrays);
    ``T[tptr[f]:tptr[f] + q]`` is its ``T_f`` (q, 3, 2) when structured; ``M[mptr[f]:]`` holds
    ``Bt_f`` (2q x 2q, structured) or the block ``p_f H^f`` (s x s, generic), row-major.  The
    structure is the one :class:`Structure` finds (:data:`STRUCTURE_RTOL`), from the kernels'
    own 3 x 3 eigen-solve.

    Parameters
    ----------
    kernels : module
        The compiled greedy kernels (:func:`netfeat.kernels.greedy_kernels`).
    features : FeatureSet
    """

    def __init__(self, kernels: GreedyKernels, features):
        self.ptr = np.ascontiguousarray(features.ptr, dtype=np.int64)
        self.index = np.ascontiguousarray(features.index, dtype=np.int64)
        self.kind, self.tptr, self.T, self.mptr, self.M = kernels.pack_features(
            self.ptr, self.index, np.ascontiguousarray(features.block_ptr, dtype=np.int64),
            np.ascontiguousarray(features.block, dtype=np.float64),
            np.ascontiguousarray(features.weights, dtype=np.float64), STRUCTURE_RTOL)

    def arrays(self) -> tuple:
        """``(kind, ptr, index, tptr, T, mptr, M)``: the kernels' trailing arguments."""
        return self.kind, self.ptr, self.index, self.tptr, self.T, self.mptr, self.M

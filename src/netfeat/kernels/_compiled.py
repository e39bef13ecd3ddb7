"""The numba kernels (nopython, cached on disk); imported only through :mod:`netfeat.kernels`.

The score pipeline's scatter and gather (:func:`netfeat.scores.leverage_scores`, dense solver):
:func:`scatter_group` adds a group's blocks into ``H`` in ``np.add.at``'s order (bitwise its
sums), into the lower triangle only when that is all the reader reads; :func:`gather_group`
copies ``Sigma_SS`` without the flat positions ``take`` needs (bitwise its values).  The traces
stay numpy's ``einsum``, whose order of summation a kernel would not reproduce.

The vision information ``H^f`` of a window (:func:`netfeat.models.vision.feature_information`):
:func:`vision_blocks` forms each landmark's block from its observations' ``w_o P_o`` and ``S^-1``
in one pass, without the stacked small matrix products.  Its length-3 inner products are the FMA
chains of an FMA ``dgemm`` kernel (OpenBLAS's on x86-64 with FMA), so the blocks are bitwise the
numpy path's where numpy's BLAS forms them so, and equal to 1e-12 elsewhere.

The greedy log det kernels live in ``_greedy`` (:func:`netfeat.kernels.greedy_kernels`).
"""

from __future__ import annotations

import numpy as np

from ._jit import Jit, as_index as _u, dot3 as _dot3

__all__ = ["JIT", "scatter_group", "gather_group", "vision_blocks", "warm_up"]

JIT = Jit(contract=True)


@JIT
def scatter_group(H, idx, blk, lower):
    """``H[S_f, S_f] += B_f`` for every row ``f`` of a group: ``idx`` (g, s), ``blk`` (g, s, s).

    The additions run row by row, entry by entry, as ``np.add.at`` on the raveled flat positions
    does: the same sums in the same order, hence bitwise the same ``H``.  With ``lower`` only the
    entries on and below the diagonal (``S_a >= S_b``; supports are sorted) are added: half the
    work, for a reader of the lower triangle only (:func:`netfeat._linalg.spd_inverse`).
    """
    for r in range(idx.shape[0]):
        S = idx[r]
        B = blk[r]
        for a in range(S.shape[0]):
            row = H[_u(S[a])]
            Ba = B[a]
            for b in range(a + 1 if lower else S.shape[0]):
                row[_u(S[b])] += Ba[b]


@JIT
def gather_group(sigma, idx):
    """``Sigma[S_f, S_f]`` for every row of ``idx`` (g, s): (g, s, s), the values ``take`` reads."""
    g, s = idx.shape
    out = np.empty((g, s, s))
    for r in range(g):
        S = idx[r]
        for a in range(s):
            row = sigma[_u(S[a])]
            o = out[r, a]
            for b in range(s):
                o[b] = row[_u(S[b])]
    return out


@JIT
def vision_blocks(G, start, no, Sinv):
    """``H^f`` (equation Hf_mat) of landmarks seen ``no`` times: ``blkdiag(G_o) - C S^-1 C^T``, exactly symmetric.

    ``G`` (n_obs, 3, 3) holds ``w_o P_o`` per observation, landmark ``r``'s at ``start[r] ..
    start[r] + no - 1``; ``Sinv`` (g, 3, 3) is ``S^-1``; ``C = [G_1; ...; G_no]``.  As the numpy
    path: ``X = C (-S^-1 C^T / 2)``, ``X[o, o] += G_o / 2``, ``H^f = X + X^T``; (g, 3 no, 3 no).
    """
    g = start.shape[0]
    s = 3 * no
    out = np.empty((g, s, s))
    M = np.empty((3, s))
    X = np.empty((s, s))
    for r in range(g):
        st = start[r]
        Si = Sinv[r]
        for p in range(no):  # M = -S^-1 C^T / 2, column block p: -S^-1 G_p^T / 2
            Gp = G[st + p]
            for c in range(3):
                for j in range(3):
                    M[c, 3 * p + j] = -0.5 * _dot3(Si[c, 0], Si[c, 1], Si[c, 2], Gp[j, 0], Gp[j, 1], Gp[j, 2])
        for o in range(no):
            Go = G[st + o]
            for a in range(3):
                g0, g1, g2 = Go[a, 0], Go[a, 1], Go[a, 2]
                Xa = X[3 * o + a]
                for b in range(s):
                    Xa[b] = _dot3(g0, g1, g2, M[0, b], M[1, b], M[2, b])
                for b in range(3):
                    Xa[3 * o + b] += 0.5 * Go[a, b]
        H = out[r]
        for a in range(s):
            for b in range(a, s):
                v = X[a, b] + X[b, a]
                H[a, b] = v
                H[b, a] = v
    return out


def warm_up() -> None:
    """Run every kernel once on a tiny instance (compiles, or loads the cache)."""
    sigma = np.eye(6)
    idx = np.arange(3, dtype=np.int64).reshape(1, 3)
    blk = np.eye(3).reshape(1, 3, 3)
    scatter_group(sigma, idx, blk, True)
    gather_group(sigma, idx)
    vision_blocks(np.eye(3)[None].repeat(2, 0), np.zeros(1, dtype=np.int64), 2, np.eye(3)[None])

"""numba kernel of the vision information ``H^f`` of a whole window; imported through :mod:`netfeat.kernels`.

:func:`window_blocks` forms every kept landmark's ``H^f`` (eq. Hf_mat) and its support in one
call, straight into the flat layout of :class:`~netfeat.features.FeatureSet` (``ptr``, ``index``,
``block_ptr``, ``block``): no per-support-size Python loop, no stacked temporaries, no second
copy into the flat layout.  With ``C = [G_1; ...; G_no]`` (``G_o = w_o P_o``) and
``Mt = -S^-1 C^T / 2``, the numpy path forms ``X = C Mt``, adds ``G_o / 2`` to the diagonal
blocks and returns ``X + X^T``; the kernel writes each row ``X[a, :] + X[:, a]`` directly, every
entry of ``X`` formed with the numpy path's roundings.  The length-3 products are the FMA chains
of an FMA ``dgemm`` kernel (OpenBLAS's on x86-64 with FMA; :func:`dot3`), so the blocks are
bitwise those of :func:`netfeat.kernels._compiled.vision_blocks` everywhere, and the numpy
path's where numpy's BLAS forms its products so (equal to 1e-12 elsewhere).
"""

from __future__ import annotations

import numpy as np

from ._jit import Jit, dot3

__all__ = ["JIT", "window_blocks", "warm_up"]

JIT = Jit()


@JIT
def _landmark_block(G, st, no, Si, Mt, CT, out):
    """``H^f`` of one landmark (observations ``st .. st + no - 1`` of ``G``), row-major into ``out`` (s^2,).

    Row ``a`` is ``X[a, :] + X[:, a]`` with ``X = C Mt`` (plus ``G_o / 2`` on the diagonal block),
    both halves formed as length-3 products from the contiguous rows of ``Mt`` and ``C^T``: no
    ``X`` is stored and nothing is read across its rows.  ``Mt`` and ``CT`` (3, >= s) are scratch.
    """
    s = 3 * no
    for p in range(no):  # Mt = -S^-1 C^T / 2, column block p: -S^-1 G_p^T / 2 (the scaling is exact)
        Gp = G[st + p]
        for c in range(3):
            for j in range(3):
                Mt[c, 3 * p + j] = -0.5 * dot3(Si[c, 0], Si[c, 1], Si[c, 2], Gp[j, 0], Gp[j, 1], Gp[j, 2])
                CT[c, 3 * p + j] = Gp[j, c]  # C^T: column 3 p + j is row j of G_p
    m0, m1, m2 = Mt[0, :s], Mt[1, :s], Mt[2, :s]
    c0, c1, c2 = CT[0, :s], CT[1, :s], CT[2, :s]
    for a in range(s):
        g0, g1, g2 = c0[a], c1[a], c2[a]  # C[a]
        n0, n1, n2 = m0[a], m1[a], m2[a]  # Mt[:, a]
        row = out[a * s:(a + 1) * s]
        for b in range(s):  # X[a, b] + X[b, a]: exactly symmetric (the sum commutes)
            row[b] = dot3(g0, g1, g2, m0[b], m1[b], m2[b]) + dot3(c0[b], c1[b], c2[b], n0, n1, n2)
        o, ra = a // 3, a % 3
        for rb in range(3):  # the diagonal block o: X[o, o] += G_o / 2, in both terms
            b = 3 * o + rb
            xab = dot3(g0, g1, g2, m0[b], m1[b], m2[b]) + 0.5 * G[st + o, ra, rb]
            xba = dot3(c0[b], c1[b], c2[b], n0, n1, n2) + 0.5 * G[st + o, rb, ra]
            row[b] = xab + xba


@JIT
def window_blocks(G, start, count, kept, Sinv, state):
    """``(ptr, index, block_ptr, block)`` of the landmarks ``kept`` (m,), in that order.

    ``G`` (n_obs, 3, 3) holds ``w_o P_o`` per observation, grouped by landmark: landmark
    ``l``'s ``count[l]`` observations start at ``start[l]``; ``state[o]`` is the first state
    index of observation ``o``'s (robot, step) pair; ``Sinv`` (m, 3, 3) is ``S^-1`` of each kept
    landmark.  Supports ``[state[o] + 0, + 1, + 2 for each o]`` come out sorted when the
    observations are sorted by (step, robot) within each landmark.
    """
    m = kept.shape[0]
    ptr = np.zeros(m + 1, dtype=np.int64)
    bptr = np.zeros(m + 1, dtype=np.int64)
    smax = 0
    for f in range(m):
        s = 3 * count[kept[f]]
        smax = max(smax, s)
        ptr[f + 1] = ptr[f] + s
        bptr[f + 1] = bptr[f] + s * s
    index = np.empty(ptr[m], dtype=np.int64)
    block = np.empty(bptr[m])
    Mt = np.empty((3, smax))
    CT = np.empty((3, smax))
    for f in range(m):
        lm = kept[f]
        no = count[lm]
        st = start[lm]
        for o in range(no):
            for a in range(3):
                index[ptr[f] + 3 * o + a] = state[st + o] + a
        _landmark_block(G, st, no, Sinv[f], Mt, CT, block[bptr[f]:bptr[f + 1]])
    return ptr, index, bptr, block


def warm_up() -> None:
    """Run every kernel once on a tiny instance (compiles, or loads the cache)."""
    G = np.eye(3)[None].repeat(2, 0)
    window_blocks(G, np.zeros(1, dtype=np.int64), np.array([2], dtype=np.int64), np.zeros(1, dtype=np.int64),
                  np.eye(3)[None], np.array([0, 3], dtype=np.int64))

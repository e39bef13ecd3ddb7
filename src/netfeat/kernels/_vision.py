"""numba kernel of the vision information ``H^f`` of a whole window; imported through :mod:`netfeat.kernels`.

:func:`window_blocks` forms every kept landmark's ``H^f`` (eq. Hf_mat) and its support in one
call, straight into the flat layout of :class:`~netfeat.features.FeatureSet` (``ptr``, ``index``,
``block_ptr``, ``block``): no per-support-size Python loop, no stacked temporaries, no second
copy into the flat layout.  With ``C = [G_1; ...; G_no]`` (``G_o = w_o P_o``) and
``Mt = -S^-1 C^T / 2``, it forms ``X = C Mt``, adds ``G_o / 2`` to the diagonal blocks and
writes ``X + X^T``, as the numpy path does and with the same roundings: the length-3 products are the FMA chains of an FMA ``dgemm``
kernel (OpenBLAS's on x86-64 with FMA; :func:`dot3`), so the blocks are bitwise the numpy
path's where numpy's BLAS forms them so, and equal to 1e-12 elsewhere.
"""

from __future__ import annotations

import llvmlite.ir as llvm_ir
import numba
import numpy as np
from numba.core import cgutils, types
from numba.extending import intrinsic

__all__ = ["CACHED", "window_blocks", "dot3", "warm_up"]

CACHED = True


def _jit(fn):
    """``numba.njit(cache=True)``, or without the cache when no cache folder is writable."""
    global CACHED
    try:
        return numba.njit(cache=True, nogil=True, error_model="numpy")(fn)
    except RuntimeError:  # numba: "cannot cache function ...: no locator available"
        CACHED = False
        return numba.njit(cache=False, nogil=True, error_model="numpy")(fn)


@intrinsic
def _fma(typingctx, a, b, c):
    """``a * b + c`` rounded once (LLVM's ``llvm.fma``): the step of BLAS's FMA micro-kernels."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        d = llvm_ir.DoubleType()
        fn = cgutils.get_or_insert_function(builder.module, llvm_ir.FunctionType(d, [d, d, d]), "llvm.fma.f64")
        return builder.call(fn, args)

    return sig, codegen


@_jit
def dot3(a0, a1, a2, b0, b1, b2):
    """``a . b`` of 3-vectors as an FMA ``dgemm`` kernel forms it: ``fma(a2, b2, fma(a1, b1, a0 b0))``."""
    return _fma(a2, b2, _fma(a1, b1, a0 * b0))


@_jit
def _landmark_block(G, st, no, Si, Mt, X, out):
    """``H^f`` of one landmark (observations ``st .. st + no - 1`` of ``G``), row-major into ``out`` (s^2,).

    ``Mt`` (3, >= s) and ``X`` (>= s, >= s) are scratch.
    """
    s = 3 * no
    for p in range(no):  # Mt = -S^-1 C^T / 2, column block p: -S^-1 G_p^T / 2 (the scaling is exact)
        Gp = G[st + p]
        for c in range(3):
            for j in range(3):
                Mt[c, 3 * p + j] = -0.5 * dot3(Si[c, 0], Si[c, 1], Si[c, 2], Gp[j, 0], Gp[j, 1], Gp[j, 2])
    m0, m1, m2 = Mt[0, :s], Mt[1, :s], Mt[2, :s]
    for o in range(no):  # X = C Mt, then X[o, o] += G_o / 2
        Go = G[st + o]
        for a in range(3):
            g0, g1, g2 = Go[a, 0], Go[a, 1], Go[a, 2]
            Xa = X[3 * o + a, :s]
            for b in range(s):
                Xa[b] = dot3(g0, g1, g2, m0[b], m1[b], m2[b])
            for b in range(3):
                Xa[3 * o + b] += 0.5 * Go[a, b]
    for a in range(s):  # X + X^T: exactly symmetric
        for b in range(a, s):
            v = X[a, b] + X[b, a]
            out[a * s + b] = v
            out[b * s + a] = v


@_jit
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
    X = np.empty((smax, smax))
    for f in range(m):
        lm = kept[f]
        no = count[lm]
        st = start[lm]
        for o in range(no):
            for a in range(3):
                index[ptr[f] + 3 * o + a] = state[st + o] + a
        _landmark_block(G, st, no, Sinv[f], Mt, X, block[bptr[f]:bptr[f + 1]])
    return ptr, index, bptr, block


def warm_up() -> None:
    """Run every kernel once on a tiny instance (compiles, or loads the cache)."""
    G = np.eye(3)[None].repeat(2, 0)
    window_blocks(G, np.zeros(1, dtype=np.int64), np.array([2], dtype=np.int64), np.zeros(1, dtype=np.int64),
                  np.eye(3)[None], np.array([0, 3], dtype=np.int64))

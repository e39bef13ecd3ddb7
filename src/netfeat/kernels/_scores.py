"""numba kernels of the dense leverage-score pipeline over a whole feature set; imported through :mod:`netfeat.kernels`.

They read :class:`~netfeat.features.FeatureSet`'s flat layout (``ptr``, ``index``, ``block_ptr``,
``block``) in one call each, where the per-size kernels of :mod:`netfeat.kernels._compiled` take
one call per support size (a window of the case study has about one feature per size):

* :func:`scatter_lower` adds every ``p_f B_f`` into the lower triangle of ``H``, feature by
  feature in a given order, entry by entry as ``np.add.at`` does: given the numpy path's order
  (its groups, one after the other) the sums are bitwise its sums;
* :func:`traces` forms every ``Tr(Sigma_SS p_f B_f)`` with numpy's ``einsum("gab,gab->g")``
  order of summation at its SSE baseline (two lanes, blocks of four pairs taken from the last,
  separate multiply and add: :func:`einsum_dot`; a single block in buffers:
  :func:`einsum_dot_single`), so bitwise the numpy path's traces on a numpy that sums so.
  :mod:`netfeat.scores` checks that once per process against ``einsum`` itself and keeps
  ``einsum`` where it does not;
* :func:`mirror_lower` completes the inverse's triangle (for :func:`netfeat._linalg.spd_inverse`).
"""

from __future__ import annotations

from functools import lru_cache

import numba
import numpy as np

__all__ = ["CACHED", "scatter_lower", "traces", "einsum_dot", "einsum_dot_single", "einsum_order_holds", "mirror_lower",
           "warm_up"]

CACHED = True


def _jit(fn):
    """``numba.njit(cache=True)`` (no fastmath: a contracted multiply-add would change the sums)."""
    global CACHED
    try:
        return numba.njit(cache=True, nogil=True, error_model="numpy")(fn)
    except RuntimeError:  # numba: "cannot cache function ...: no locator available"
        CACHED = False
        return numba.njit(cache=False, nogil=True, error_model="numpy")(fn)


@_jit
def scatter_lower(H, order, ptr, index, bptr, block, weight, scaled):
    """``H[S_f, S_f] += w_f B_f`` on and below the diagonal, for ``f`` in ``order``.

    ``w_f B_f`` is formed first (one rounding, as ``block * p_f``) when ``scaled``; supports
    are sorted, so ``b <= a`` is the lower triangle.
    """
    for f in order:
        S = index[ptr[f]:ptr[f + 1]]
        s = S.shape[0]
        B = block[bptr[f]:bptr[f + 1]]
        w = weight[f]
        for a in range(s):
            row = H[S[a]]
            Ba = B[a * s:a * s + a + 1]
            if scaled:
                for b in range(a + 1):
                    row[S[b]] += Ba[b] * w
            else:
                for b in range(a + 1):
                    row[S[b]] += Ba[b]


@_jit
def einsum_dot(x, y):
    """``sum_i x_i y_i`` in the order of numpy's ``einsum`` contiguous two-operand reduction (SSE).

    Two lanes (even and odd positions); blocks of eight entries, each block's four pairs added
    from the last to the first; a last odd entry pairs with zero; then ``0 + (lane0 + lane1)``.
    """
    n = x.shape[0]
    l0 = 0.0
    l1 = 0.0
    i = 0
    while n - i >= 8:
        l0 = x[i + 6] * y[i + 6] + l0
        l1 = x[i + 7] * y[i + 7] + l1
        l0 = x[i + 4] * y[i + 4] + l0
        l1 = x[i + 5] * y[i + 5] + l1
        l0 = x[i + 2] * y[i + 2] + l0
        l1 = x[i + 3] * y[i + 3] + l1
        l0 = x[i] * y[i] + l0
        l1 = x[i + 1] * y[i + 1] + l1
        i += 8
    while i < n:
        l0 = x[i] * y[i] + l0
        if i + 1 < n:
            l1 = x[i + 1] * y[i + 1] + l1
        else:
            l1 = 0.0 * 0.0 + l1
        i += 2
    return 0.0 + (l0 + l1)


@_jit
def einsum_dot_single(x, y, bufsize):
    """:func:`einsum_dot` as ``einsum`` forms it for a single block (``g = 1``): the iterator
    then hands the reduction over in buffers of ``bufsize`` entries (``np.getbufsize()``),
    each summed as :func:`einsum_dot` and added to the output in turn."""
    n = x.shape[0]
    out = einsum_dot(x[:min(n, bufsize)], y[:min(n, bufsize)])
    for a in range(bufsize, n, bufsize):
        out = einsum_dot(x[a:a + bufsize], y[a:a + bufsize]) + out
    return out


@_jit
def traces(sigma, order, ptr, index, bptr, block, weight, scaled, chunk_entries, bufsize):
    """``Tr(Sigma_SS w_f B_f)`` of every feature, (m,), as the numpy path's ``einsum`` calls form them.

    ``order`` lists the features group by group (runs of one support size, as
    :attr:`~netfeat.features.FeatureSet.groups`); the numpy path calls ``einsum`` on chunks of
    ``max(1, chunk_entries // s^2)`` rows of a group, and a chunk of one row sums as
    :func:`einsum_dot_single`, the others as :func:`einsum_dot`.  The traces are then formed in
    storage order (the blocks read as one stream), ``Sigma_SS`` gathered row-major from
    ``sigma``; features of size 0 get 0.
    """
    m = ptr.shape[0] - 1
    single = np.zeros(m, dtype=np.bool_)
    i = 0
    while i < order.shape[0]:  # the numpy path's chunks: which features are alone in theirs
        s = ptr[order[i] + 1] - ptr[order[i]]
        j = i
        while j < order.shape[0] and ptr[order[j] + 1] - ptr[order[j]] == s:
            j += 1
        step = max(1, chunk_entries // max(1, s * s))
        for r in range(j - i):
            first = (r // step) * step
            single[order[i + r]] = min(step, j - i - first) == 1
        i = j
    out = np.zeros(m)
    smax = 0
    for f in range(m):
        smax = max(smax, ptr[f + 1] - ptr[f])
    x = np.empty(smax * smax)
    y = np.empty(smax * smax)
    for f in range(m):
        S = index[ptr[f]:ptr[f + 1]]
        s = S.shape[0]
        if s == 0:
            continue
        B = block[bptr[f]:bptr[f + 1]]
        for a in range(s):
            row = sigma[S[a]]
            xa = x[a * s:(a + 1) * s]
            for b in range(s):
                xa[b] = row[S[b]]
        if scaled:
            w = weight[f]
            for k in range(s * s):
                y[k] = B[k] * w
            B = y[:s * s]
        if single[f]:
            out[f] = einsum_dot_single(x[:s * s], B, bufsize)
        else:
            out[f] = einsum_dot(x[:s * s], B)
    return out


@lru_cache(maxsize=None)
def einsum_order_holds(bufsize: int) -> bool:
    """Whether this numpy's ``einsum("gab,gab->g")`` sums as :func:`traces` does (checked once per buffer size).

    The kernels follow numpy's SSE-baseline reduction loop; a numpy built for other SIMD (or a
    changed loop) sums in another order, and :mod:`netfeat.scores` then keeps ``einsum``.
    """
    gen = np.random.default_rng(0)
    for s in (*range(1, 13), 33, 91, 130):
        for g in (1, 2):
            X, Y = gen.standard_normal((2, g, s, s))
            if g == 1:
                got = [einsum_dot_single(X[0].ravel(), Y[0].ravel(), bufsize)]
            else:
                got = [einsum_dot(X[r].ravel(), Y[r].ravel()) for r in range(g)]
            if not np.array_equal(np.einsum("gab,gab->g", X, Y), got):
                return False
    return True


#: Side of the square tiles of :func:`mirror_lower` (32 x 32 doubles: a tile and its mirror in L1).
MIRROR_TILE = 32


@_jit
def mirror_lower(A):
    """Copy the lower triangle of the square ``A`` onto its upper triangle, in place, tile by tile."""
    n = A.shape[0]
    for i0 in range(0, n, MIRROR_TILE):
        for j0 in range(0, i0 + 1, MIRROR_TILE):
            for i in range(i0, min(i0 + MIRROR_TILE, n)):
                for j in range(j0, min(j0 + MIRROR_TILE, i)):
                    A[j, i] = A[i, j]


def warm_up() -> None:
    """Run every kernel once on a tiny instance (compiles, or loads the cache)."""
    H = np.eye(3)
    ptr = np.array([0, 3], dtype=np.int64)
    bptr = np.array([0, 9], dtype=np.int64)
    index = np.arange(3, dtype=np.int64)
    blk = np.eye(3).ravel()
    w = np.ones(1)
    scatter_lower(H, np.zeros(1, dtype=np.int64), ptr, index, bptr, blk, w, False)
    mirror_lower(H)
    einsum_order_holds(int(np.getbufsize()))
    traces(H, np.zeros(1, dtype=np.int64), ptr, index, bptr, blk, w, True, 1 << 22, 8192)

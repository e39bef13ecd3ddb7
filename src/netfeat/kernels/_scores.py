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

import numpy as np

from ._jit import Jit, as_index as _u

__all__ = ["JIT", "scatter_lower", "traces", "einsum_dot", "einsum_dot4", "einsum_dot_single", "einsum_order_holds",
           "mirror_lower", "warm_up"]

#: No fastmath: a contracted multiply-add would change the sums.
JIT = Jit()


@JIT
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
            row = H[_u(S[a])]
            Ba = B[a * s:a * s + a + 1]
            if scaled:
                for b in range(a + 1):
                    row[_u(S[b])] += Ba[b] * w
            else:
                for b in range(a + 1):
                    row[_u(S[b])] += Ba[b]


@JIT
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
    return _lanes_tail(x, y, i, l0, l1)


@JIT
def einsum_dot_single(x, y, bufsize):
    """:func:`einsum_dot` as ``einsum`` forms it for a single block (``g = 1``): the iterator
    then hands the reduction over in buffers of ``bufsize`` entries (``np.getbufsize()``),
    each summed as :func:`einsum_dot` and added to the output in turn."""
    n = x.shape[0]
    out = einsum_dot(x[:min(n, bufsize)], y[:min(n, bufsize)])
    for a in range(bufsize, n, bufsize):
        out = einsum_dot(x[a:a + bufsize], y[a:a + bufsize]) + out
    return out


@JIT
def _lanes_tail(x, y, i, l0, l1):
    """The end of :func:`einsum_dot` from entry ``i`` (fewer than eight left) with its two lanes."""
    n = x.shape[0]
    while i < n:
        l0 = x[i] * y[i] + l0
        if i + 1 < n:
            l1 = x[i + 1] * y[i + 1] + l1
        else:
            l1 = 0.0 * 0.0 + l1
        i += 2
    return 0.0 + (l0 + l1)


@JIT
def einsum_dot4(x0, y0, x1, y1, x2, y2, x3, y3):
    """:func:`einsum_dot` of four pairs of equal length at once, each bitwise its own :func:`einsum_dot`.

    The same additions in the same order per pair; the four pairs' eight lanes interleaved, so
    the adds of one pair wait on the previous ones less (the reduction is latency bound).
    """
    n = x0.shape[0]
    a0 = a1 = b0 = b1 = c0 = c1 = d0 = d1 = 0.0
    i = 0
    while n - i >= 8:
        for j in (6, 4, 2, 0):
            e, o = _u(i + j), _u(i + j + 1)
            a0 = x0[e] * y0[e] + a0
            a1 = x0[o] * y0[o] + a1
            b0 = x1[e] * y1[e] + b0
            b1 = x1[o] * y1[o] + b1
            c0 = x2[e] * y2[e] + c0
            c1 = x2[o] * y2[o] + c1
            d0 = x3[e] * y3[e] + d0
            d1 = x3[o] * y3[o] + d1
        i += 8
    return (_lanes_tail(x0, y0, i, a0, a1), _lanes_tail(x1, y1, i, b0, b1),
            _lanes_tail(x2, y2, i, c0, c1), _lanes_tail(x3, y3, i, d0, d1))


@JIT
def _single_chunks(order, ptr, chunk_entries):
    """Which features the numpy path's ``einsum`` calls see alone in their chunk, (m,) bool.

    ``order`` lists the features group by group (runs of one support size); the numpy path calls
    ``einsum`` on chunks of ``max(1, chunk_entries // s^2)`` rows of a group.
    """
    m = ptr.shape[0] - 1
    single = np.zeros(m, dtype=np.bool_)
    i = 0
    while i < order.shape[0]:
        s = ptr[order[i] + 1] - ptr[order[i]]
        j = i
        while j < order.shape[0] and ptr[order[j] + 1] - ptr[order[j]] == s:
            j += 1
        step = max(1, chunk_entries // max(1, s * s))
        for r in range(j - i):
            first = (r // step) * step
            single[order[i + r]] = min(step, j - i - first) == 1
        i = j
    return single


@JIT
def _gather_scaled(sigma, index, ptr, bptr, block, weight, scaled, f, x, y):
    """``Sigma_SS`` of feature ``f`` row-major into ``x``; its ``w_f B_f`` (a view, or a copy in ``y``)."""
    S = index[ptr[f]:ptr[f + 1]]
    s = S.shape[0]
    for a in range(s):
        row = sigma[_u(S[a])]
        xa = x[a * s:(a + 1) * s]
        for b in range(s):
            xa[b] = row[_u(S[b])]
    B = block[bptr[f]:bptr[f + 1]]
    if scaled:
        w = weight[f]
        for k in range(s * s):
            y[k] = B[k] * w
        return y[:s * s]
    return B


@JIT
def traces(sigma, order, ptr, index, bptr, block, weight, scaled, chunk_entries, bufsize):
    """``Tr(Sigma_SS w_f B_f)`` of every feature, (m,), as the numpy path's ``einsum`` calls form them.

    ``order`` lists the features group by group (runs of one support size, as
    :attr:`~netfeat.features.FeatureSet.groups`); a feature alone in the numpy path's chunk
    (:func:`_single_chunks`) sums as :func:`einsum_dot_single`, the others as :func:`einsum_dot`,
    four of one size at a time (:func:`einsum_dot4`, bitwise the same).  ``Sigma_SS`` is gathered
    row-major from ``sigma``; features of size 0 get 0.
    """
    m = ptr.shape[0] - 1
    single = _single_chunks(order, ptr, chunk_entries)
    out = np.zeros(m)
    smax = 0
    for f in range(m):
        smax = max(smax, ptr[f + 1] - ptr[f])
    X = np.empty((4, smax * smax))
    Y = np.empty((4, smax * smax))
    batch = np.empty(4, dtype=np.int64)
    k = 0  # features in the batch, all of size s
    s = -1
    for i in range(order.shape[0] + 1):
        f = order[i] if i < order.shape[0] else -1
        sf = ptr[f + 1] - ptr[f] if f >= 0 else -1
        if k > 0 and (sf != s or k == 4):  # flush the batch
            L = s * s
            if k == 4:
                y0 = _gather_scaled(sigma, index, ptr, bptr, block, weight, scaled, batch[0], X[0], Y[0])
                y1 = _gather_scaled(sigma, index, ptr, bptr, block, weight, scaled, batch[1], X[1], Y[1])
                y2 = _gather_scaled(sigma, index, ptr, bptr, block, weight, scaled, batch[2], X[2], Y[2])
                y3 = _gather_scaled(sigma, index, ptr, bptr, block, weight, scaled, batch[3], X[3], Y[3])
                t0, t1, t2, t3 = einsum_dot4(X[0, :L], y0, X[1, :L], y1, X[2, :L], y2, X[3, :L], y3)
                out[batch[0]], out[batch[1]], out[batch[2]], out[batch[3]] = t0, t1, t2, t3
            else:
                for r in range(k):
                    y = _gather_scaled(sigma, index, ptr, bptr, block, weight, scaled, batch[r], X[0], Y[0])
                    out[batch[r]] = einsum_dot(X[0, :L], y)
            k = 0
        if f < 0 or sf == 0:
            continue
        if single[f]:
            y = _gather_scaled(sigma, index, ptr, bptr, block, weight, scaled, f, X[0], Y[0])
            out[f] = einsum_dot_single(X[0, :sf * sf], y, bufsize)
            continue
        batch[k] = f
        k += 1
        s = sf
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


@JIT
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

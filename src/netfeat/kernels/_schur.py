"""Greedy log det gains of features in factor form (:class:`netfeat.scores.SchurFactors`), compiled.

A feature of ``n_f`` observations, each ``q`` rows ``G_o`` (q, d) on state block ``k_o``, with the
point's directions ``V_f`` (q n_f, r) and ``Q_f = I - V_f^T V_f``, has
``H^f = G_f^T (I - V_f V_f^T) G_f``.  With ``N = I + G_f Sigma_SS G_f^T = C C^T`` (q n_f square) and
``W = C^-1 V_f``, its log det gain is (Sylvester's identity twice, and ``Y N^-1 = I - N^-1``)::

    log det(I + Sigma_SS H^f) = log det N + log det(Q_f + W^T W),

a ``q n_f``-dimensional Cholesky instead of the ``d n_f``-dimensional determinant of the block form:
for a stereo landmark (q = 3 pixel rows, d = 6 pose states) half the size and an eighth of the flops,
and no block is formed.  :func:`gains_of` loops over candidates; :func:`refresh_tops` is lazy
greedy's refresh loop (:meth:`netfeat.selection.LazyGreedy._rounds`) on the same kernel, so a gain is
bitwise the same whichever of them computed it; :func:`commit` is the pick's update.  Imported only through :mod:`netfeat.kernels`.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import Jit

__all__ = ["JIT", "gain_one", "gains_of", "refresh_tops", "commit", "warm_up"]

JIT = Jit(contract=True, reassoc=True)  # FMA and vectorised sums: these kernels follow no numpy rounding


@JIT
def _fill_n(sigma, a, no, obs_block, G, N):
    """``N = I + G_f Sigma_SS G_f^T`` (q no, q no) into the top-left of ``N``: block ``(o, p)`` is
    ``G_o Sigma[k_o, k_p] G_p^T``, computed for ``p >= o`` and mirrored (exactly symmetric)."""
    q, d = G.shape[1], G.shape[2]
    if q == 3 and d == 6:  # a stereo landmark on 6-DoF poses: literal sizes, which the compiler unrolls
        _fill_blocks(sigma, a, no, obs_block, G, N, 3, 6)
    else:
        _fill_blocks(sigma, a, no, obs_block, G, N, q, d)
    for i in range(no * q):
        N[i, i] += 1.0


@JIT
def _fill_blocks(sigma, a, no, obs_block, G, N, q, d):
    tmp = np.empty((q, d))
    for o in range(no):
        ko = obs_block[a + o] * d
        Go = G[a + o]
        for p in range(o, no):
            kp = obs_block[a + p] * d
            Gp = G[a + p]
            for x in range(q):  # tmp = G_o Sigma[k_o, k_p], reading Sigma's rows
                for c in range(d):
                    tmp[x, c] = 0.0
            for e in range(d):
                for x in range(q):
                    g = Go[x, e]
                    for c in range(d):
                        tmp[x, c] += g * sigma[ko + e, kp + c]
            for x in range(q):
                for y in range(q if p > o else x + 1):
                    s = 0.0
                    for c in range(d):
                        s += tmp[x, c] * Gp[y, c]
                    N[o * q + x, p * q + y] = s
                    N[p * q + y, o * q + x] = s


@JIT
def _cholesky_logdet(N, size, inv):
    """Cholesky ``N = C C^T`` in place (lower triangle of the top-left ``size`` square, ``inv[j] = 1 / C_jj``);
    ``log det N``, NaN when ``N`` is not positive definite."""
    ld, prod = 0.0, 1.0
    for j in range(size):
        s = N[j, j]
        for k in range(j):
            s -= N[j, k] * N[j, k]
        if not s > 0.0:
            return np.nan
        c = math.sqrt(s)
        N[j, j] = c
        inv[j] = 1.0 / c
        prod *= s  # log det N = sum_j log C_jj^2, one log per 1e100 of product (no overflow, no underflow)
        if prod > 1e100 or prod < 1e-100:
            ld += math.log(prod)
            prod = 1.0
        for i in range(j + 1, size):
            s = N[i, j]
            for k in range(j):
                s -= N[i, k] * N[j, k]
            N[i, j] = s * inv[j]
    return ld + math.log(prod)


@JIT
def gain_one(sigma, f, optr, obs_block, G, V, Q, N, W, M):
    """``log det(I + Sigma_SS H^f)`` of feature ``f`` (module docstring); ``N``, ``W``, ``M`` are scratch
    of at least (q n_f, q n_f), (q n_f, r + 1) and (r, r)."""
    a, no = optr[f], optr[f + 1] - optr[f]
    if no == 0:
        return 0.0
    q, r = G.shape[1], V.shape[2]
    nq = no * q
    _fill_n(sigma, a, no, obs_block, G, N)
    inv = W[:, r]  # scratch column: 1 / C_jj
    ld = _cholesky_logdet(N, nq, inv)
    return ld + _point_term(N, nq, inv, a, f, V, Q, W, M, inv)


@JIT
def _point_term(N, nq, inv, a, f, V, Q, W, M, invm):
    """``W = C^-1 V_f`` (C the Cholesky factor in ``N``, ``inv`` its inverse diagonal), ``M = Q_f + W^T W``
    factored in place (``invm``); returns ``log det M`` (NaN when not positive definite)."""
    q, r = V.shape[1], V.shape[2]
    for i in range(nq):  # W = C^-1 V_f, forward substitution, row by row
        for c in range(r):
            s = V[a + i // q, i % q, c]
            for k in range(i):
                s -= N[i, k] * W[k, c]
            W[i, c] = s * inv[i]
    for x in range(r):  # M = Q_f + W^T W
        for y in range(r):
            s = Q[f, x, y]
            for i in range(nq):
                s += W[i, x] * W[i, y]
            M[x, y] = s
    return _cholesky_logdet(M, r, invm)


@JIT
def _scratch(optr, q, r):
    big = 1
    for f in range(optr.shape[0] - 1):
        big = max(big, (optr[f + 1] - optr[f]) * q)
    return np.empty((big, big)), np.empty((big, r + 1)), np.empty((r, r))


@JIT
def gains_of(sigma, cand, optr, obs_block, G, V, Q):
    """The gains (len(cand),) of the candidates ``cand``, one :func:`gain_one` each."""
    N, W, M = _scratch(optr, G.shape[1], V.shape[2])
    out = np.empty(cand.shape[0])
    for i in range(cand.shape[0]):
        out[i] = gain_one(sigma, cand[i], optr, obs_block, G, V, Q, N, W, M)
    return out


@JIT
def refresh_tops(sigma, bound, stamp, rnd, cand, optr, obs_block, G, V, Q):
    """Refresh stale tops until the top bound is fresh: ``(top, refreshes)``.

    ``bound[i]`` is the gain bound of candidate ``cand[i]``, computed at round ``stamp[i]``; while
    the first maximum of ``bound`` (``np.argmax``'s) is stale its gain is recomputed and stamped,
    the loop of :meth:`netfeat.selection.LazyGreedy._rounds`.
    """
    N, W, M = _scratch(optr, G.shape[1], V.shape[2])
    evals = 0
    top = np.argmax(bound)
    while stamp[top] != rnd:
        bound[top] = gain_one(sigma, cand[top], optr, obs_block, G, V, Q, N, W, M)
        stamp[top] = rnd
        evals += 1
        top = np.argmax(bound)
    return top, evals


@JIT
def commit(sigma, f, optr, obs_block, G, V, Q):
    """``Sigma <- (Sigma^-1 + H^f)^-1`` in place, exactly symmetric; False when ``N`` or ``M`` is not
    positive definite (``Sigma`` then unchanged).

    Woodbury for ``G_f^T G_f``, then for ``-U_f U_f^T``: with ``Z = Sigma_:S G_f^T``, ``N = I + G_f Z_S
    = C C^T``, ``X = Z C^-T``, ``W = C^-1 V_f``, ``M = Q_f + W^T W = L L^T`` and ``Y = X W L^-T``,
    ``Sigma <- Sigma - X X^T + Y Y^T`` (``netfeat.measures._schur``).
    """
    n, q, d, r = sigma.shape[0], G.shape[1], G.shape[2], V.shape[2]
    a, no = optr[f], optr[f + 1] - optr[f]
    nq = no * q
    Z = np.empty((n, nq))
    for o in range(no):
        ko = obs_block[a + o] * d
        for i in range(n):
            for x in range(q):
                s = 0.0
                for e in range(d):
                    s += sigma[i, ko + e] * G[a + o, x, e]
                Z[i, o * q + x] = s
    N = np.empty((nq, nq))
    for o in range(no):
        ko = obs_block[a + o] * d
        for x in range(q):
            for j in range(nq):
                s = 0.0
                for e in range(d):
                    s += G[a + o, x, e] * Z[ko + e, j]
                N[o * q + x, j] = s
    for i in range(nq):
        for j in range(i):
            N[i, j] = N[j, i] = 0.5 * (N[i, j] + N[j, i])
        N[i, i] += 1.0
    inv = np.empty(nq)
    if not np.isfinite(_cholesky_logdet(N, nq, inv)):
        return False
    X = np.empty((n, nq))  # X C^T = Z, row by row
    for i in range(n):
        for j in range(nq):
            s = Z[i, j]
            for k in range(j):
                s -= N[j, k] * X[i, k]
            X[i, j] = s * inv[j]
    W, M, invm = np.empty((nq, r)), np.empty((r, r)), np.empty(r)
    if not np.isfinite(_point_term(N, nq, inv, a, f, V, Q, W, M, invm)):
        return False
    Y = np.empty((n, r))  # Y L^T = X W, row by row
    for i in range(n):
        for c in range(r):
            s = 0.0
            for j in range(nq):
                s += X[i, j] * W[j, c]
            for k in range(c):
                s -= M[c, k] * Y[i, k]
            Y[i, c] = s * invm[c]
    for i in range(n):
        for j in range(i, n):
            s = 0.0
            for k in range(nq):
                s += X[i, k] * X[j, k]
            t = 0.0
            for k in range(r):
                t += Y[i, k] * Y[j, k]
            v = sigma[i, j] - s + t
            sigma[i, j] = v
            sigma[j, i] = v
    return True


def warm_up() -> None:
    """Run every kernel once on a tiny instance (compiles, or loads the cache)."""
    sigma = np.eye(4)
    optr, obs_block = np.array([0, 2, 3], dtype=np.int64), np.array([0, 1, 1], dtype=np.int64)
    G, V, Q = np.ones((3, 1, 2)), np.full((3, 1, 1), 0.5), np.full((2, 1, 1), 0.25)
    cand = np.arange(2, dtype=np.int64)
    gains_of(sigma, cand, optr, obs_block, G, V, Q)
    refresh_tops(sigma, np.array([1.0, 2.0]), np.zeros(2, dtype=np.int64), 1, cand, optr, obs_block, G, V, Q)
    commit(sigma, 0, optr, obs_block, G, V, Q)

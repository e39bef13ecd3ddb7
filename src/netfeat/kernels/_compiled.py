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

Lazy greedy's one-candidate refreshes (:meth:`netfeat.measures.LogDetObjective.refresh_tops`):
the log det gain ``log det(I + Sigma_SS B_f)`` of a candidate (matrix determinant lemma), in the
bearing-structured form ``log det(I + St Bt)``, ``St = T^T Sigma_SS T`` (Sylvester) when the
block has it, read from the upper triangle of ``Sigma`` (the triangle the greedy downdate keeps)
and finished by an LU factorization with partial pivoting, as ``slogdet`` does.  The order of
summation is not BLAS's, so gains equal the numpy path's to about 1e-15 relative, not bitwise.
"""

from __future__ import annotations

import math

import llvmlite.ir as llvm_ir
import numba
import numpy as np
from numba.core import cgutils, types
from numba.extending import intrinsic

__all__ = ["CACHED", "refresh_tops", "gain_one", "scatter_group", "gather_group", "vision_blocks", "warm_up"]

CACHED = True
#: Above this size the log det of ``I + St Bt`` comes from LAPACK (blocked ``getrf``, as numpy's
#: ``slogdet``) instead of the unblocked LU loop, which runs at about 8 GFlop/s on one core.
LU_MAX_N = 64


def _jit(fn):
    """``numba.njit(cache=True)``, or without the cache when no cache folder is writable."""
    global CACHED
    try:
        return numba.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})(fn)
    except RuntimeError:  # numba: "cannot cache function ...: no locator available"
        CACHED = False
        return numba.njit(cache=False, nogil=True, error_model="numpy", fastmath={"contract"})(fn)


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
def _dot3(a0, a1, a2, b0, b1, b2):
    """``a . b`` of 3-vectors as an FMA ``dgemm`` kernel forms it: ``fma(a2, b2, fma(a1, b1, a0 b0))``."""
    return _fma(a2, b2, _fma(a1, b1, a0 * b0))


@_jit
def _argmax_first(x):
    """``np.argmax``: the first maximum, or the first NaN if there is one."""
    best = 0
    bv = x[0]
    if bv != bv:
        return 0
    for i in range(1, x.shape[0]):
        v = x[i]
        if v != v:
            return i
        if v > bv:
            bv = v
            best = i
    return best


@_jit
def _lu_logabsdet(A):
    """``log |det A|`` of a square ``A`` (overwritten) by LU with partial pivoting (``dgetf2``'s steps)."""
    n = A.shape[0]
    out = 0.0
    for k in range(n):
        p = k
        mx = abs(A[k, k])
        for i in range(k + 1, n):
            v = abs(A[i, k])
            if v > mx:
                mx = v
                p = i
        if mx == 0.0:
            return -math.inf
        if p != k:  # the columns left of k are no longer read
            for j in range(k, n):
                t = A[k, j]
                A[k, j] = A[p, j]
                A[p, j] = t
        piv = A[k, k]
        out += math.log(abs(piv))
        inv = 1.0 / piv  # dgetf2 scales by the reciprocal too
        rowk = A[k, k + 1:]
        for i in range(k + 1, n):
            lik = A[i, k] * inv
            rowi = A[i, k + 1:]
            for j in range(rowk.shape[0]):
                rowi[j] -= lik * rowk[j]
    return out


@_jit
def _support_block(sigma, sup):
    """``Sigma[S, S]`` (s, s) from the upper triangle of ``sigma`` (``S`` sorted increasing)."""
    s = sup.shape[0]
    X = np.empty((s, s))
    for a in range(s):
        ia = sup[a]
        for b in range(a, s):
            v = sigma[ia, sup[b]]
            X[a, b] = v
            X[b, a] = v
    return X


@_jit
def _gain_structured(X, T, Bt):
    """``log det(I + (T^T X T) Bt)`` for ``X`` (3q, 3q), ``T`` (q, 3, 2), ``Bt`` (2q, 2q)."""
    q = T.shape[0]
    s, r = 3 * q, 2 * q
    Y = np.empty((r, s))  # rows 2o + i: T_o^T X[o, :]
    for o in range(q):
        for i in range(2):
            t0, t1, t2 = T[o, 0, i], T[o, 1, i], T[o, 2, i]
            for b in range(s):
                Y[2 * o + i, b] = t0 * X[3 * o, b] + t1 * X[3 * o + 1, b] + t2 * X[3 * o + 2, b]
    St = np.empty((r, r))  # columns 2p + j: Y[:, p] T_p
    for a in range(r):
        for p in range(q):
            y0, y1, y2 = Y[a, 3 * p], Y[a, 3 * p + 1], Y[a, 3 * p + 2]
            for j in range(2):
                St[a, 2 * p + j] = y0 * T[p, 0, j] + y1 * T[p, 1, j] + y2 * T[p, 2, j]
    return _gain_generic(St, Bt)


@_jit
def _gain_generic(X, B):
    """``log det(I + X B)`` for square ``X`` and ``B`` of one size (the product by BLAS ``dgemm``)."""
    A = np.dot(X, B)
    for a in range(A.shape[0]):
        A[a, a] += 1.0
    if A.shape[0] > LU_MAX_N:  # LAPACK's blocked getrf (numba's slogdet) beats the unblocked loop
        return np.linalg.slogdet(A)[1]
    return _lu_logabsdet(A)


@_jit
def gain_one(sigma, f, kind, ptr, index, tptr, T, mptr, M):
    """Log det gain of feature ``f`` from the packed layout of :class:`netfeat.measures._greedy_kernels.Packed`."""
    k = kind[f]
    if k == 0:
        return 0.0
    X = _support_block(sigma, index[ptr[f]:ptr[f + 1]])
    s = ptr[f + 1] - ptr[f]
    if k == 1:
        q = s // 3
        Tf = T[tptr[f]:tptr[f] + q]
        Bt = M[mptr[f]:mptr[f] + 4 * q * q].reshape(2 * q, 2 * q)
        return _gain_structured(X, Tf, Bt)
    return _gain_generic(X, M[mptr[f]:mptr[f] + s * s].reshape(s, s))


@_jit
def refresh_tops(sigma, bound, stamp, rnd, cand, kind, ptr, index, tptr, T, mptr, M):
    """Refresh stale tops until the top bound is fresh: ``(top, refreshes)``.

    ``bound[i]`` is the gain bound of candidate ``cand[i]``, computed at round ``stamp[i]``;
    while the first maximum of ``bound`` is stale (``stamp != rnd``) its gain is recomputed
    and stamped, exactly the loop of :meth:`netfeat.selection.LazyGreedy._rounds`.
    """
    evals = 0
    top = _argmax_first(bound)
    while stamp[top] != rnd:
        bound[top] = gain_one(sigma, cand[top], kind, ptr, index, tptr, T, mptr, M)
        stamp[top] = rnd
        evals += 1
        top = _argmax_first(bound)
    return top, evals


@_jit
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
            row = H[S[a]]
            Ba = B[a]
            for b in range(a + 1 if lower else S.shape[0]):
                row[S[b]] += Ba[b]


@_jit
def gather_group(sigma, idx):
    """``Sigma[S_f, S_f]`` for every row of ``idx`` (g, s): (g, s, s), the values ``take`` reads."""
    g, s = idx.shape
    out = np.empty((g, s, s))
    for r in range(g):
        S = idx[r]
        for a in range(s):
            row = sigma[S[a]]
            o = out[r, a]
            for b in range(s):
                o[b] = row[S[b]]
    return out


@_jit
def vision_blocks(G, start, no, Sinv):
    """``H^f`` (eq. Hf_mat) of landmarks seen ``no`` times: ``blkdiag(G_o) - C S^-1 C^T``, exactly symmetric.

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
    kind = np.array([1, 2, 0], dtype=np.int64)
    ptr = np.array([0, 3, 6, 6], dtype=np.int64)
    index = np.arange(6, dtype=np.int64)
    T = np.zeros((1, 3, 2))
    T[0, 0, 0] = T[0, 1, 1] = 1.0
    M = np.concatenate([np.eye(2).ravel(), np.eye(3).ravel()])
    mptr = np.array([0, 4, 13], dtype=np.int64)
    tptr = np.zeros(3, dtype=np.int64)
    bound = np.array([1.0, 2.0, 0.5])
    stamp = np.zeros(3, dtype=np.int64)
    refresh_tops(sigma, bound, stamp, 1, np.arange(3, dtype=np.int64), kind, ptr, index, tptr, T, mptr, M)
    idx = index[:3].reshape(1, 3)
    blk = np.eye(3).reshape(1, 3, 3)
    scatter_group(sigma, idx, blk, True)
    gather_group(sigma, idx)
    vision_blocks(np.eye(3)[None].repeat(2, 0), np.zeros(1, dtype=np.int64), 2, np.eye(3)[None])

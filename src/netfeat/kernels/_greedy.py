"""The numba kernels of greedy log det selection (nopython, cached on disk); imported only through :mod:`netfeat.kernels`.

They serve :class:`netfeat.measures.LogDetObjective` on the compiled backend, from one packed
layout of every candidate (:func:`pack_features`):

* the bearing structure ``B_f = T_f Bt_f T_f^T`` of each block, from a Jacobi eigen-solve of each
  3 x 3 diagonal block (``_eigh3``: LAPACK's eigenvalues to 1e-15, its eigenvectors up to sign and
  in-plane basis, which leave every gain unchanged in exact arithmetic);
* the log det gain ``log det(I + Sigma_SS B_f)`` of a candidate (matrix determinant lemma, see
  :mod:`netfeat.measures`), as ``log det(I + St Bt)`` with ``St = T^T Sigma_SS T`` (Sylvester) where the
  block has the structure, read from the upper triangle of ``Sigma`` and finished by an LU factorization
  with partial pivoting, as ``slogdet`` does (:func:`gain_one`, :func:`gains_of`, :func:`refresh_tops`);
* the factor ``V`` of a pick's Woodbury downdate ``Sigma <- Sigma - V V^T`` (:func:`commit_factor`),
  ``V = Sigma_:S T C L^-T`` with ``C C^T = Bt`` and ``L L^T = I + C^T St C``.

Sums run in another order than numpy's: gains and downdates equal the numpy path's to about 1e-15 relative,
not bitwise; the picks are the same (tested).  Support indices are read as ``uint64``.
"""

from __future__ import annotations

import math

import numpy as np

from . import _eigh3
from ._eigh3 import JIT, eigh3_into
from ._jit import as_index as _u

__all__ = ["pack_features", "gain_one", "gains_of", "refresh_tops", "commit_factor", "warm_up"]

#: Above this size log det(I + St Bt) comes from LAPACK (blocked getrf, as slogdet), not the LU loop (8 GFlop/s).
LU_MAX_N = 64


@JIT
def _structure_of(B, rtol, Tout):
    """Whether the ``(3q, 3q)`` block ``B`` has the bearing structure; fills ``Tout`` (q, 3, 2) with ``T_o``.

    The null direction ``u_o`` of each diagonal block must satisfy ``|B[:, o] u_o| <= rtol max|B|``
    (:data:`netfeat.measures._greedy_kernels.STRUCTURE_RTOL`).
    """
    s = B.shape[0]
    q = s // 3
    scale = 0.0
    for a in range(s):
        for b in range(s):
            scale = max(scale, abs(B[a, b]))
    a3 = np.empty((3, 3))
    V = np.empty((3, 3))
    w = np.empty(3)
    resid = 0.0
    for o in range(q):
        for i in range(3):
            for j in range(3):
                a3[i, j] = B[3 * o + i, 3 * o + j]
        eigh3_into(a3, V, w)
        u0, u1, u2 = V[0, 0], V[1, 0], V[2, 0]
        for a in range(s):
            resid = max(resid, abs(B[a, 3 * o] * u0 + B[a, 3 * o + 1] * u1 + B[a, 3 * o + 2] * u2))
        for i in range(3):
            Tout[o, i, 0] = V[i, 1]
            Tout[o, i, 1] = V[i, 2]
    return resid <= rtol * scale


@JIT
def _project(X, T):
    """``T^T X T`` for ``X`` (3q, 3q) and ``T = blkdiag(T_o)`` given as (q, 3, 2): (2q, 2q)."""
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
    return St


@JIT
def _scaled_block(block, start, s, w):
    """``w * block[start:start + s*s]`` as an (s, s) array (the products ``p_f H^f`` the numpy path forms)."""
    B = np.empty((s, s))
    for a in range(s):
        for b in range(s):
            B[a, b] = block[start + a * s + b] * w
    return B


@JIT
def pack_features(ptr, index, block_ptr, block, weight, rtol):
    """Every candidate's log det data in flat arrays: ``(kind, tptr, T, mptr, M)``.

    For feature ``f`` (support ``index[ptr[f]:ptr[f+1]]``, block ``weight[f] * block[block_ptr[f]:]``
    row-major): ``kind[f]`` is 0 (empty support: gain 0), 1 (bearing structure) or 2 (generic);
    ``T[tptr[f]:tptr[f] + q]`` is ``T_f`` (q, 3, 2) when structured; ``M[mptr[f]:]`` holds
    ``Bt_f = T^T B_f T`` symmetrized (2q x 2q, structured) or the block ``p_f H^f`` (s x s, generic).
    """
    m = ptr.shape[0] - 1
    kind = np.zeros(m, dtype=np.int64)
    tptr = np.zeros(m, dtype=np.int64)
    mptr = np.zeros(m + 1, dtype=np.int64)
    nT = 0
    for f in range(m):
        s = ptr[f + 1] - ptr[f]
        if s % 3 == 0:
            tptr[f] = nT
            nT += s // 3
    T = np.zeros((nT, 3, 2))
    for f in range(m):
        s = ptr[f + 1] - ptr[f]
        mptr[f + 1] = mptr[f]
        if s == 0:
            continue
        kind[f] = 2
        if s % 3 == 0:
            B = _scaled_block(block, block_ptr[f], s, weight[f])
            if _structure_of(B, rtol, T[tptr[f]:tptr[f] + s // 3]):
                kind[f] = 1
        mptr[f + 1] += 4 * (s // 3) ** 2 if kind[f] == 1 else s * s
    M = np.empty(mptr[m])
    for f in range(m):
        s = ptr[f + 1] - ptr[f]
        if kind[f] == 0:
            continue
        B = _scaled_block(block, block_ptr[f], s, weight[f])
        out = M[mptr[f]:mptr[f + 1]]
        if kind[f] == 2:
            for a in range(s):
                for b in range(s):
                    out[a * s + b] = B[a, b]
            continue
        r = 2 * (s // 3)
        Bt = _project(B, T[tptr[f]:tptr[f] + s // 3])
        for a in range(r):
            for b in range(r):
                out[a * r + b] = 0.5 * (Bt[a, b] + Bt[b, a])
    return kind, tptr, T, mptr[:m], M


@JIT
def _projected_block(sigma, sup, Tf):
    """``St = T^T Sigma_SS T`` (2q, 2q), exactly symmetric, from the upper triangle of ``sigma``.

    Block by 3 x 3 block: ``St[o, p] = T_o^T Sigma[S_o, S_p] T_p`` for ``o <= p``, mirrored; the
    same products as :func:`_project` of the gathered ``Sigma_SS``, without the gather.
    """
    q = Tf.shape[0]
    St = np.empty((2 * q, 2 * q))
    X = np.empty((3, 3))
    for o in range(q):
        for p in range(o, q):
            for c in range(3):
                a = sup[3 * o + c]
                if o < p:  # S_o before S_p (sorted support): the upper triangle holds the block
                    row = sigma[_u(a)]
                    for e in range(3):
                        X[c, e] = row[_u(sup[3 * p + e])]
                else:
                    for e in range(3):
                        b = sup[3 * p + e]
                        X[c, e] = sigma[_u(a), _u(b)] if a <= b else sigma[_u(b), _u(a)]
            for i in range(2):
                y0 = Tf[o, 0, i] * X[0, 0] + Tf[o, 1, i] * X[1, 0] + Tf[o, 2, i] * X[2, 0]
                y1 = Tf[o, 0, i] * X[0, 1] + Tf[o, 1, i] * X[1, 1] + Tf[o, 2, i] * X[2, 1]
                y2 = Tf[o, 0, i] * X[0, 2] + Tf[o, 1, i] * X[1, 2] + Tf[o, 2, i] * X[2, 2]
                for j in range(2):
                    v = y0 * Tf[p, 0, j] + y1 * Tf[p, 1, j] + y2 * Tf[p, 2, j]
                    St[2 * o + i, 2 * p + j] = v
                    St[2 * p + j, 2 * o + i] = v
    return St


@JIT
def _better(x, a, b):
    """Of positions ``a < b`` (-1: none), the one ``np.argmax`` prefers: the first NaN, else the first maximum."""
    if a < 0:
        return b
    if b < 0:
        return a
    va, vb = x[a], x[b]
    if va != va:
        return a
    if vb != vb or vb > va:
        return b
    return a


@JIT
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


@JIT
def _support_block(sigma, sup):
    """``Sigma[S, S]`` (s, s) from the upper triangle of ``sigma`` (``S`` sorted increasing)."""
    s = sup.shape[0]
    X = np.empty((s, s))
    for a in range(s):
        ia = _u(sup[a])
        for b in range(a, s):
            X[a, b] = X[b, a] = sigma[ia, _u(sup[b])]
    return X


@JIT
def _gain_generic(X, B):
    """``log det(I + X B)`` for square ``X`` and ``B`` of one size (the product by BLAS ``dgemm``)."""
    A = np.dot(X, B)
    for a in range(A.shape[0]):
        A[a, a] += 1.0
    if A.shape[0] > LU_MAX_N:  # LAPACK's blocked getrf (numba's slogdet) beats the unblocked loop
        return np.linalg.slogdet(A)[1]
    return _lu_logabsdet(A)


@JIT
def gain_one(sigma, f, kind, ptr, index, tptr, T, mptr, M):
    """Log det gain of feature ``f`` from the packed layout of :func:`pack_features`."""
    k = kind[f]
    if k == 0:
        return 0.0
    sup = index[ptr[f]:ptr[f + 1]]
    s = sup.shape[0]
    if k == 1:
        q = s // 3
        Bt = M[mptr[f]:mptr[f] + 4 * q * q].reshape(2 * q, 2 * q)
        return _gain_generic(_projected_block(sigma, sup, T[tptr[f]:tptr[f] + q]), Bt)
    return _gain_generic(_support_block(sigma, sup), M[mptr[f]:mptr[f] + s * s].reshape(s, s))


@JIT
def gains_of(sigma, cand, kind, ptr, index, tptr, T, mptr, M):
    """:func:`gain_one` of every position in ``cand``: (len(cand),)."""
    out = np.empty(cand.shape[0])
    for i in range(cand.shape[0]):
        out[i] = gain_one(sigma, cand[i], kind, ptr, index, tptr, T, mptr, M)
    return out


@JIT
def refresh_tops(sigma, bound, stamp, rnd, cand, kind, ptr, index, tptr, T, mptr, M):
    """Refresh stale tops until the top bound is fresh: ``(top, refreshes)``.

    ``bound[i]`` is the gain bound of candidate ``cand[i]``, computed at round ``stamp[i]``;
    while the first maximum of ``bound`` is stale (``stamp != rnd``) its gain is recomputed
    and stamped, exactly the loop of :meth:`netfeat.selection.LazyGreedy._rounds`.  The first
    maximum (``np.argmax``'s) is kept in a tournament tree: ``log2 m`` steps a refresh, not ``m``.
    """
    m = bound.shape[0]
    size = 1
    while size < m:
        size *= 2
    tree = np.full(2 * size, -1, dtype=np.int64)  # a tournament: node -> the argmax of its leaves
    for i in range(m):
        tree[size + i] = i
    for node in range(size - 1, 0, -1):
        tree[node] = _better(bound, tree[2 * node], tree[2 * node + 1])
    evals = 0
    top = tree[1]
    while stamp[top] != rnd:
        bound[top] = gain_one(sigma, cand[top], kind, ptr, index, tptr, T, mptr, M)
        stamp[top] = rnd
        evals += 1
        node = (size + top) // 2
        while node >= 1:
            tree[node] = _better(bound, tree[2 * node], tree[2 * node + 1])
            node //= 2
        top = tree[1]
    return top, evals


@JIT
def _columns(sigma, sup, Tf, structured):
    """``U = Sigma[:, S] T`` (n, 2q) when ``structured``, else ``Sigma[:, S]`` (n, s); from the upper triangle."""
    n, s = sigma.shape[0], sup.shape[0]
    q = s // 3
    U = np.empty((n, 2 * q if structured else s))
    x = np.empty(s)
    for i in range(n):
        for a in range(s):
            c = sup[a]
            x[a] = sigma[i, _u(c)] if i <= c else sigma[_u(c), i]
        if structured:
            for o in range(q):
                x0, x1, x2 = x[3 * o], x[3 * o + 1], x[3 * o + 2]
                for j in range(2):
                    U[i, 2 * o + j] = x0 * Tf[o, 0, j] + x1 * Tf[o, 1, j] + x2 * Tf[o, 2, j]
        else:
            for a in range(s):
                U[i, a] = x[a]
    return U


@JIT
def _psd_factor(A, rtol):
    """``X`` (r, d) with ``X^T X = A`` for a symmetric PSD ``A`` (d, d): Cholesky with diagonal pivoting.

    Each step takes the largest remaining diagonal entry as pivot and stops once it is at most
    ``rtol`` times the largest diagonal entry of ``A``: what is left (PSD, its trace at most
    ``d rtol max A_ii``) is the rounding of exact zeros (a vision block has rank ``2 n_f - 3``),
    as the eigenvalues the numpy path leaves out.  About ``d^2 r / 2`` flops, a third of an ``eigh``.
    """
    d = A.shape[0]
    W = A.copy()
    diag = np.empty(d)
    top = 0.0
    for i in range(d):
        diag[i] = W[i, i]
        top = max(top, diag[i])
    tol = rtol * top
    used = np.zeros(d, dtype=np.bool_)
    X = np.zeros((d, d))
    r = 0
    for _ in range(d):
        p = -1
        best = tol
        for i in range(d):
            if not used[i] and diag[i] > best:
                best = diag[i]
                p = i
        if p < 0:
            break
        used[p] = True
        inv = 1.0 / math.sqrt(best)
        x = X[r]
        wp = W[p]
        for i in range(d):
            x[i] = 0.0 if used[i] else wp[i] * inv
        x[p] = math.sqrt(best)
        for i in range(d):
            if not used[i]:
                xi = x[i]
                wi = W[i]
                for j in range(d):
                    wi[j] -= xi * x[j]
                diag[i] = wi[i]
        r += 1
    return X[:r]


@JIT
def commit_factor(sigma, f, rtol, kind, ptr, index, tptr, T, mptr, M):
    """``V`` (n, r) of the Woodbury downdate ``Sigma <- Sigma - V V^T`` that adds feature ``f``.

    With ``B = C C^T`` (:func:`_psd_factor`, ``rtol`` the rank cut: the rounding of exact zeros,
    :data:`netfeat.measures._covariance.COMMIT_RTOL`), ``U = Sigma_:S T`` and
    ``L L^T = I + C^T St C``, ``V = U C L^-T`` (``T = I`` and ``St = Sigma_SS`` for a generic block).
    """
    n = sigma.shape[0]
    k = kind[f]
    if k == 0:
        return np.zeros((n, 0))
    sup = index[ptr[f]:ptr[f + 1]]
    s = sup.shape[0]
    q = s // 3
    d = 2 * q if k == 1 else s
    U = _columns(sigma, sup, T[tptr[f]:tptr[f] + q], k == 1)
    St = np.empty((d, d))  # T^T Sigma_SS T = T^T U[S]
    if k == 1:
        for a in range(d):
            for p in range(q):
                for j in range(2):
                    St[2 * p + j, a] = (T[tptr[f] + p, 0, j] * U[sup[3 * p], a] + T[tptr[f] + p, 1, j] * U[sup[3 * p + 1], a]
                                        + T[tptr[f] + p, 2, j] * U[sup[3 * p + 2], a])
    else:
        for a in range(d):
            for b in range(d):
                St[a, b] = U[sup[a], b]
    X = _psd_factor(M[mptr[f]:mptr[f] + d * d].reshape(d, d), rtol)  # (r, d): X^T X = B
    r = X.shape[0]
    if r == 0:
        return np.zeros((n, 0))
    P = np.dot(X, np.dot(St, X.T))
    for a in range(r):
        for b in range(a + 1, r):
            P[a, b] = P[b, a] = 0.5 * (P[a, b] + P[b, a])
        P[a, a] += 1.0
    L = np.linalg.cholesky(P)
    # X <- L^-1 X (forward substitution by rows): then X^T = C L^-T with C = X^T
    for j in range(r):
        xj = X[j]
        inv = 1.0 / L[j, j]
        for a in range(d):
            xj[a] *= inv
        for i in range(j + 1, r):
            lij = L[i, j]
            xi = X[i]
            for a in range(d):
                xi[a] -= lij * xj[a]
    return np.dot(U, X.T)


def warm_up() -> None:
    """Run every kernel once on a tiny instance (compiles, or loads the cache)."""
    sigma, ptr, index = np.eye(9), np.array([0, 6, 9, 9], dtype=np.int64), np.arange(9, dtype=np.int64)
    b = np.zeros((6, 6))
    b[:3, :3] = b[3:, 3:] = np.diag([0.0, 1.0, 1.0])
    block, block_ptr = np.concatenate([b.ravel(), np.eye(3).ravel()]), np.array([0, 36, 45, 45], dtype=np.int64)
    packed = pack_features(ptr, index, block_ptr, block, np.ones(3), 1e-12)
    cand = np.arange(3, dtype=np.int64)
    refresh_tops(sigma, np.array([1.0, 2.0, 0.5]), np.zeros(3, dtype=np.int64), 1, cand, packed[0], ptr, index, *packed[1:])
    gains_of(sigma, cand, packed[0], ptr, index, *packed[1:])
    for f in range(3):
        commit_factor(sigma, f, 1e-13, packed[0], ptr, index, *packed[1:])
    _eigh3.eigh3(np.eye(3)[None])

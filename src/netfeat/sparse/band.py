"""Sparse information matrices: a banded block-tridiagonal Cholesky, its selected inverse and a sketch.

The information ``H(Theta) = H_tilde + sum_f H^f`` (eq. max_info_mat) of a team is sparse:
robots far apart neither talk nor see the same landmarks, the motion prior is block
tridiagonal in time, and each ``H^f`` touches only the (robot, step) pairs that see ``f``.
Ordered by reverse Cuthill-McKee on the (robot, step) graph, the matrix is banded with a
half-bandwidth ``b`` that stays constant as a formation of fixed spacing grows.  Cut into
blocks of ``b`` states, a banded matrix is **block tridiagonal**, so with dense ``b x b``
blocks (LAPACK through numpy/scipy only)

* the Cholesky factor ``H = L L^T`` is block lower bidiagonal: ``L_k L_k^T = A_k - C_{k-1} C_{k-1}^T``,
  ``C_k = B_k L_k^-T`` (``A_k`` diagonal blocks, ``B_k = H[k+1, k]``);
* the **selected inverse** (Takahashi's recurrences on the factor's pattern, which here is the
  band) gives every entry of ``Sigma = H^-1`` inside the band, from the last block backwards
  with ``X_k = C_k L_k^-1``:

      Sigma[k+1, k] = -Sigma[k+1, k+1] X_k,
      Sigma[k, k]   = (L_k L_k^T)^-1 + X_k^T Sigma[k+1, k+1] X_k;

* a **sketch** ``W^T = L^-T Q^T`` with a ``k x n`` Gaussian ``Q`` (``E[Q^T Q] = I``) gives
  ``Sigma ~ W^T W``, so ``Tr(Sigma_SS B_f) ~ ||W_S G_f||^2`` for ``B_f = G_f G_f^T`` (a
  Hutchinson estimate with relative standard deviation at most ``sqrt(2/k)``).

Every support block ``Sigma_SS`` and every entry of the prior lies within the band, hence
in a diagonal or first sub-diagonal block: the scores need nothing else.  Cost
``O(n b^2)`` flops and ``O(n b)`` memory, against ``O(n^3)`` and ``O(n^2)`` dense.

Why not a general sparse direct solver: scikit-sparse (CHOLMOD) needs the SuiteSparse
headers and library of the system and does not build with ``pip install .`` alone; QDLDL and
cholespy solve but do not expose the factor, which the selected inverse needs; scipy's
``splu`` is an LU without a symmetric mode for the recurrences.  The band structure is what a
team of robots gives, and dense BLAS-3 blocks run at the floor's speed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse as sp
from scipy.linalg import lapack
from scipy.sparse.csgraph import reverse_cuthill_mckee

from .._linalg import blas_threads
from ..errors import NotPositiveDefiniteError
from ._bandindex import discard_slots, node_entry_positions, node_inverse, node_supports

__all__ = ["BandOrdering", "BlockTridiagonal", "band_ordering", "assemble", "node_graph_from_features", "sketch_traces"]

#: Entries scattered or gathered at once (keeps each temporary at about 32 MB).
_CHUNK_ENTRIES = 1 << 22

#: BLAS threads of the block recurrences.  One: OpenBLAS's threaded Cholesky of a 1,848 block
#: took 6.8 s against 0.32 s on one thread on this (busy, 2-core) machine, and the blocks
#: already run at one core's peak (see :data:`netfeat._linalg.THREADED_MIN_N`).
_THREADS = 1


@dataclass(frozen=True)
class BandOrdering:
    """A symmetric permutation and a block size that make a matrix block tridiagonal.

    Parameters
    ----------
    perm : (n,) int array
        ``H[perm][:, perm]`` is banded; state ``perm[p]`` goes to position ``p``.
    inv : (n,) int array
        Position of each state: ``inv[perm] = arange(n)``.
    b : int
        Block size (at least the half-bandwidth plus one, so entries lie in adjacent blocks).
    nb : int
        Number of blocks; positions ``n .. nb b - 1`` are padding (identity).
    """

    perm: np.ndarray
    inv: np.ndarray
    b: int
    nb: int

    @property
    def n(self) -> int:
        """The number of states (positions ``n .. nb b - 1`` are padding)."""
        return len(self.perm)

    def positions(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """Flat positions of ``H[i, j]`` in the storage of :class:`BlockTridiagonal` (same shapes).

        Entries above the diagonal blocks map to their mirror below (the matrix is symmetric).

        Parameters
        ----------
        i, j : int arrays of one shape
            Row and column states, in the original order; each pair must lie in the band.

        Returns
        -------
        int array of the same shape
            Positions in ``BlockTridiagonal.flat`` (``data.reshape(-1)``).
        """
        b, bb = self.b, self.b * self.b
        p = self.inv[i]
        q = self.inv[j]
        P, Q = p // b, q // b
        up = Q > P
        p, q = np.where(up, q, p), np.where(up, p, q)
        P, Q = np.where(up, Q, P), np.where(up, P, Q)
        if np.any(P - Q > 1):
            raise ValueError("an entry lies outside the band of the ordering")  # pragma: no cover - by construction
        base = np.where(P == Q, P * bb, (self.nb + Q) * bb)
        return base + (p % b) * b + (q % b)


def node_graph_from_features(features, nodes: int, block: int = 3) -> sp.csr_matrix:
    """Pattern (nodes, nodes) of ``sum_f H^f`` on groups of ``block`` states (one (robot, step) pair).

    The union of the supports' cliques is ``F F^T`` for the (nodes, features) incidence ``F``:
    one sparse product, never the list of every feature's pairs.

    Parameters
    ----------
    features : FeatureSet
        The candidates.
    nodes : int
        Number of nodes, ``n / block``.
    block : int
        States per node.

    Returns
    -------
    (nodes, nodes) scipy.sparse.csr_matrix
        The pattern (non-zero where two nodes share a feature).
    """
    rows, cols = [], []
    col0 = 0
    for g in features.support_groups():
        nd = node_supports(g, block)
        if nd is None:  # supports not made of whole nodes: every index's node (duplicates are harmless)
            nd = g.index // block
        rows.append(nd.ravel())
        cols.append(np.repeat(np.arange(col0, col0 + len(nd)), nd.shape[1]))
        col0 += len(nd)
    if not rows:
        return sp.csr_matrix((nodes, nodes))
    F = sp.csr_matrix((np.ones(sum(len(r) for r in rows)), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(nodes, col0))
    return (F @ F.T).tocsr()


def _half_bandwidth(G: sp.coo_matrix, node_inv: np.ndarray) -> int:
    return int(np.max(np.abs(node_inv[G.row] - node_inv[G.col]))) if G.nnz else 0


def band_ordering(prior: sp.spmatrix, features, block: int = 3, robots: int | None = None) -> BandOrdering:
    """A banding order of ``H(Theta)``'s pattern, on (robot, step) nodes of ``block`` states.

    Two orders are tried and the one with the smaller half-bandwidth is kept: reverse
    Cuthill-McKee, and (with ``robots`` given) robot-major order, all the steps of robot 0,
    then of robot 1, ... (nodes are ``k N + i`` for step k, robot i).  For a formation whose
    robots are numbered along it, as in :func:`~netfeat.scenarios.random_scene`, the second is
    about twice narrower: RCM's level sets hold every step of the robots within reach.

    Parameters
    ----------
    prior : (n, n) sparse matrix
        ``H_tilde``.
    features : FeatureSet or None
        The candidates whose supports join the pattern.
    block : int
        States per node (3 for a position); ``n`` must be a multiple of it, else 1 is used.
    robots : int, optional
        N, when the states are ordered by (step, robot, axis).

    Returns
    -------
    BandOrdering
        The node permutation and its block size ``b``.
    """
    n = prior.shape[0]
    if n % block:
        block = 1
    nodes = n // block
    pc = sp.coo_matrix(prior)
    G = sp.csr_matrix((np.ones(pc.nnz), (pc.row // block, pc.col // block)), shape=(nodes, nodes))
    if features is not None:
        G = G + node_graph_from_features(features, nodes, block)
    G = (G + G.T).tocsr()
    G.data[:] = 1.0
    Gc = G.tocoo()
    candidates = [reverse_cuthill_mckee(G, symmetric_mode=True).astype(np.int64)]
    if robots is not None and block == 3 and robots > 0 and nodes % robots == 0:
        K = nodes // robots
        candidates.append((np.arange(K)[None, :] * robots + np.arange(robots)[:, None]).ravel())
    best: tuple[int, np.ndarray] | None = None
    for node_perm in candidates:
        node_inv = np.empty(nodes, dtype=np.int64)
        node_inv[node_perm] = np.arange(nodes)
        half = _half_bandwidth(Gc, node_inv)
        if best is None or half < best[0]:
            best = (half, node_perm)
    assert best is not None  # candidates always holds the RCM ordering
    half, node_perm = best
    perm = (node_perm[:, None] * block + np.arange(block)[None, :]).ravel()
    inv = np.empty(n, dtype=np.int64)
    inv[perm] = np.arange(n)
    b = min(n, block * (half + 1))
    nb = -(-n // b)
    return BandOrdering(perm, inv, b, nb)


class BlockTridiagonal:
    """A symmetric positive definite matrix stored as ``nb`` diagonal and ``nb - 1`` sub-diagonal blocks.

    ``data[:nb]`` are the diagonal blocks ``A_k`` (full), ``data[nb:]`` the blocks ``H[k+1, k]``,
    in the positions of a :class:`BandOrdering`.  :meth:`factor` overwrites them with the
    Cholesky factor; :meth:`selected_inverse` then with ``Sigma`` on the same blocks.

    Parameters
    ----------
    order : BandOrdering
        The ordering of the blocks.
    data : (2 nb - 1, b, b) float array
        The diagonal blocks, then the sub-diagonal blocks.
    buffer : (2 nb - 1, b, b) float array, optional
        Storage to reuse for the factor (same shape as ``data``).
    """

    def __init__(self, order: BandOrdering, data: np.ndarray, buffer: np.ndarray | None = None):
        self.order = order
        self.data = data  # (2 nb - 1, b, b)
        self._buffer = buffer  # data's storage followed by zeros (from assemble), for node_blocks
        self.doubled = False
        self.state = "matrix"
        self.logdet: float | None = None

    @property
    def flat(self) -> np.ndarray:
        """The storage ``data`` as one flat view, ``((2 nb - 1) b b,)``, addressed by :meth:`BandOrdering.positions`."""
        return self.data.reshape(-1)

    def factor(self, name: str = "full information matrix H(Theta)") -> "BlockTridiagonal":
        """``H = L L^T`` in place: diagonal blocks become ``L_k`` (lower), sub-diagonal ones ``C_k``.

        Also sets :attr:`logdet` to ``log det H`` (``2 sum log diag L_k``).

        Parameters
        ----------
        name : str, optional
            What the matrix is, for the error message.

        Returns
        -------
        BlockTridiagonal
            ``self``, now holding the factor.

        Raises
        ------
        NotPositiveDefiniteError
            When a block's Cholesky fails (the matrix is not positive definite).
        """
        nb = self.order.nb
        D, O = self.data[:nb], self.data[nb:]
        logdet = 0.0
        with blas_threads(_THREADS):
            logdet = self._factor(D, O, nb, name)
        self.state = "factor"
        self.logdet = logdet
        return self

    def _factor(self, D, O, nb, name) -> float:
        logdet = 0.0
        for k in range(nb):
            if k > 0:
                C = O[k - 1]
                D[k] -= C @ C.T
            c, info = lapack.dpotrf(D[k], lower=True, clean=True, overwrite_a=False)
            if info != 0:
                raise NotPositiveDefiniteError(
                    f"The {name} is not positive definite (block Cholesky failed in block {k}); "
                    "every state needs prior information."
                )
            D[k] = c
            logdet += 2.0 * float(np.sum(np.log(np.diag(c))))
            if k < nb - 1:
                # C_k = B_k L_k^-T: solve C_k L_k^T = B_k.
                O[k] = scipy.linalg.solve_triangular(c, O[k].T, lower=True, check_finite=False).T
        return logdet

    def selected_inverse(self) -> "BlockTridiagonal":
        """``Sigma = H^-1`` on the stored blocks, from the factor, in place (Takahashi's recurrences).

        Factors first when the matrix is not factored yet.

        Returns
        -------
        BlockTridiagonal
            ``self``, now holding ``Sigma``'s diagonal and sub-diagonal blocks.

        Raises
        ------
        NotPositiveDefiniteError
            When the matrix is not positive definite.
        """
        if self.state != "factor":
            self.factor()
        with blas_threads(_THREADS):
            self._selected_inverse()
        self.state = "inverse"
        return self

    def _selected_inverse(self) -> None:
        nb = self.order.nb
        D, O = self.data[:nb], self.data[nb:]
        S_next = None
        for k in range(nb - 1, -1, -1):
            Lk = D[k]
            inv, info = lapack.dpotri(Lk, lower=True)
            if info != 0:  # pragma: no cover - potri fails only on a singular factor, caught in factor()
                raise NotPositiveDefiniteError("The information matrix is singular.")
            inv = np.tril(inv) + np.tril(inv, -1).T  # (L_k L_k^T)^-1, full
            if k < nb - 1:
                # X_k = C_k L_k^-1: solve X_k L_k = C_k, i.e. L_k^T X_k^T = C_k^T.
                X = scipy.linalg.solve_triangular(Lk, O[k].T, lower=True, trans="T", check_finite=False).T
                off = -(S_next @ X)  # Sigma[k+1, k]
                inv -= X.T @ off  # + X^T Sigma[k+1, k+1] X
                inv = 0.5 * (inv + inv.T)
                O[k] = off
            D[k] = inv
            S_next = D[k]

    def solve_transposed_factor(self, Z: np.ndarray) -> np.ndarray:
        """``L^-T Z`` for ``Z`` (nb b, k) in block positions (block back substitution on the factor).

        Parameters
        ----------
        Z : (nb b, k) float array
            Right-hand sides, rows in block positions (padding rows included); not overwritten.

        Returns
        -------
        (nb b, k) float array
            ``L^-T Z``, in block positions.
        """
        if self.state != "factor":
            raise RuntimeError("solve_transposed_factor needs the factor (call factor() first)")  # pragma: no cover
        nb, b = self.order.nb, self.order.b
        D, O = self.data[:nb], self.data[nb:]
        X = np.array(Z, dtype=float, copy=True).reshape(nb, b, -1)
        with blas_threads(_THREADS):
            for k in range(nb - 1, -1, -1):
                if k < nb - 1:
                    X[k] -= O[k].T @ X[k + 1]  # z_k - C_k^T x_{k+1}
                X[k] = scipy.linalg.solve_triangular(D[k], X[k], lower=True, trans="T", check_finite=False)
        return X.reshape(nb * b, -1)

    def solve_factor(self, Y: np.ndarray) -> np.ndarray:
        """``L^-1 Y`` for ``Y`` (nb b, k) in block positions (block forward substitution).

        Parameters
        ----------
        Y : (nb b, k) float array
            Right-hand sides, rows in block positions (padding rows included); not overwritten.

        Returns
        -------
        (nb b, k) float array
            ``L^-1 Y``, in block positions.
        """
        nb, b = self.order.nb, self.order.b
        D, O = self.data[:nb], self.data[nb:]
        X = np.array(Y, dtype=float, copy=True).reshape(nb, b, -1)
        with blas_threads(_THREADS):
            for k in range(nb):
                if k > 0:
                    X[k] -= O[k - 1] @ X[k - 1]
                X[k] = scipy.linalg.solve_triangular(D[k], X[k], lower=True, check_finite=False)
        return X.reshape(nb * b, -1)

    def solve(self, y: np.ndarray) -> np.ndarray:
        """``H^-1 y`` for ``y`` (n,) or (n, r) in the original state order, from the factor.

        Parameters
        ----------
        y : (n,) or (n, r) float array
            Right-hand side(s), in the original state order.

        Returns
        -------
        (n,) or (n, r) float array
            ``H^-1 y``, of ``y``'s shape and order.
        """
        if self.state != "factor":
            raise RuntimeError("solve needs the factor (call factor() first)")  # pragma: no cover
        o = self.order
        nb, b = o.nb, o.b
        D, O = self.data[:nb], self.data[nb:]
        y2 = y.reshape(o.n, -1)
        X: np.ndarray = np.zeros((nb * b, y2.shape[1]))
        X[:o.n] = y2[o.perm]
        X = X.reshape(nb, b, -1)
        with blas_threads(_THREADS):
            for k in range(nb):  # forward: L x = y
                if k > 0:
                    X[k] -= O[k - 1] @ X[k - 1]
                X[k] = scipy.linalg.solve_triangular(D[k], X[k], lower=True, check_finite=False)
        X = self.solve_transposed_factor(X.reshape(nb * b, -1))
        out = X[o.inv]
        return out.reshape(y.shape)

    def gather(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """Stored entries ``M[i, j]`` (any shapes, broadcast together).

        Parameters
        ----------
        i, j : int arrays
            Row and column states in the original order, within the band; broadcast together.

        Returns
        -------
        float array of the broadcast shape
            The entries of the matrix as stored now (``H``, its factor or ``Sigma``).

        Raises
        ------
        RuntimeError
            After :meth:`double_subdiagonal` (the sub-diagonal blocks hold twice the entries).
        """
        if self.doubled:  # the sub-diagonal blocks hold 2 M[i, j] now (see double_subdiagonal)
            raise RuntimeError("gather after double_subdiagonal() would read doubled entries")
        i, j = np.broadcast_arrays(np.asarray(i, dtype=np.int64), np.asarray(j, dtype=np.int64))
        return self.flat.take(self.order.positions(i.ravel(), j.ravel())).reshape(i.shape)

    def node_blocks(self, node_inv: np.ndarray, nd: np.ndarray) -> np.ndarray:
        """Stored entries of the node supports ``nd`` (g, w), (g, 3w, 3w), pairs above the diagonal blocks read as 0.

        With the sub-diagonal blocks doubled first (:meth:`double_subdiagonal`), ``sum(M_SS * B)``
        is the full ``Tr(M_SS B)`` of a symmetric ``B``.  Needs storage from :func:`assemble`
        (zeros past its end).

        Parameters
        ----------
        node_inv : (n / 3,) int array
            The node position of each 3-state node (``netfeat.sparse._bandindex.node_inverse``).
        nd : (g, w) int array
            The ``w`` nodes of each of ``g`` supports (support index ``3 I + a`` is state ``3 nd[I] + a``).

        Returns
        -------
        (g, 3w, 3w) float array
            Each support's block ``M_SS``, pairs above the diagonal blocks read as 0.

        Raises
        ------
        ValueError
            Without :func:`assemble`'s storage or before :meth:`double_subdiagonal`.
        """
        if not self.doubled or self._buffer is None:
            raise ValueError("node_blocks needs storage from assemble() with its sub-diagonal blocks doubled")
        g, w = nd.shape
        return self._buffer.take(node_entry_positions(self.order, node_inv, nd)).reshape(g, 3 * w, 3 * w)

    def double_subdiagonal(self) -> None:
        """Multiply the stored sub-diagonal blocks by 2, in place (exact); for :meth:`node_blocks` traces."""
        self.data[self.order.nb:] *= 2.0
        self.doubled = True

    def support_traces(self, features) -> np.ndarray:
        """``Tr(M_SS B_f)`` for every feature of ``features`` (a :class:`~netfeat.FeatureSet`), (m,).

        Entry by entry first; then the supports made of whole 3-state nodes (:mod:`._bandindex`),
        which read the sub-diagonal blocks doubled (:meth:`double_subdiagonal`: after them,
        :meth:`gather` is refused).  With ``M = Sigma`` (:meth:`selected_inverse`) these are the
        leverage scores' feature terms (eq. lever_score), all inside the band.

        Parameters
        ----------
        features : FeatureSet
            The features; their blocks ``B_f = p_f H^f`` are read group by group.

        Returns
        -------
        (m,) float array
            ``Tr(M[S_f, S_f] B_f)`` per feature.
        """
        t = np.zeros(len(features))
        node_inv = node_inverse(self.order)
        groups = [(g, node_supports(g, 3) if node_inv is not None else None) for g in features.groups]
        for g, nd in sorted(groups, key=lambda gn: gn[1] is not None):
            if nd is not None and not self.doubled:
                self.double_subdiagonal()
            s = g.size
            step = max(1, _CHUNK_ENTRIES // (s * s))
            for a in range(0, len(g.positions), step):
                if nd is not None:  # positions per node pair
                    assert node_inv is not None  # nd is only found with it
                    sig_SS = self.node_blocks(node_inv, nd[a:a + step])
                else:
                    idx = g.index[a:a + step]
                    sig_SS = self.gather(idx[:, :, None], idx[:, None, :])  # (g, s, s)
                t[g.positions[a:a + step]] = np.einsum("gab,gab->g", sig_SS, g.block[a:a + step])
        return t

    def diagonal(self) -> np.ndarray:
        """The diagonal of the stored matrix, (n,) in the original order.

        Returns
        -------
        (n,) float array
            ``M[i, i]`` of each state (``diag(Sigma)`` after :meth:`selected_inverse`).
        """
        idx = np.arange(self.order.n)
        return self.gather(idx, idx)


def assemble(prior: sp.spmatrix, features, order: BandOrdering | None = None, with_features: bool = True) -> BlockTridiagonal:
    """``H(Theta) = H_tilde + sum_f p_f H^f`` (equation max_info_mat) in block-tridiagonal storage.

    ``with_features=False`` stores ``H_tilde`` alone (in the same ordering).

    Parameters
    ----------
    prior : (n, n) sparse matrix
        ``H_tilde``.
    features : FeatureSet
        The candidates.
    order : BandOrdering, optional
        The ordering (found by :func:`band_ordering` when omitted).
    with_features : bool
        Add the candidates' ``p_f H^f`` (default); False stores ``H_tilde`` alone.

    Returns
    -------
    BlockTridiagonal
        The matrix, not factored.
    """
    if order is None:
        order = band_ordering(prior, features)
    nb, b = order.nb, order.b
    size = (2 * nb - 1) * b * b
    flat = np.zeros(size + discard_slots(order))  # the slots past ``size`` take what is thrown away
    # Entries are added chunk by chunk with ``np.add.at`` (numpy >= 2's unbuffered add: 0.3 s for
    # 16M entries into a 46M-entry storage, against 9 s for a bincount, which allocates and
    # faults in the whole storage each time).

    def push(i: np.ndarray, j: np.ndarray, v: np.ndarray) -> None:
        keep = order.inv[i] // b >= order.inv[j] // b  # the mirror above the diagonal blocks is not stored
        np.add.at(flat, order.positions(i[keep], j[keep]), v[keep])

    pc = sp.coo_matrix(prior)
    push(pc.row.astype(np.int64), pc.col.astype(np.int64), pc.data)
    node_inv = node_inverse(order)
    if with_features and features is not None:
        # Chunk by chunk, in the order of features.groups; a factored set builds each chunk's
        # blocks G_f^T G_f as it comes (FeatureSet.block_chunks), never all of them at once.
        for g in features.block_chunks(_CHUNK_ENTRIES):
            nd = node_supports(g, 3) if node_inv is not None else None
            if nd is not None:  # whole nodes: positions per node pair, in the block's own order
                assert node_inv is not None  # nd is only found with it
                np.add.at(flat, node_entry_positions(order, node_inv, nd).ravel(), g.block.ravel())
                continue
            s, idx = g.size, g.index
            push(np.broadcast_to(idx[:, :, None], (len(idx), s, s)).ravel(),
                 np.broadcast_to(idx[:, None, :], (len(idx), s, s)).ravel(), g.block.ravel())
    flat[size:] = 0.0  # zeros from here on: gathers of node positions read them (netfeat._bandindex)
    data = flat[:size].reshape(2 * nb - 1, b, b)
    # Padding beyond n: identity, decoupled from the real states.
    pad = np.arange(order.n, nb * b)
    if len(pad):
        data[nb - 1, pad - (nb - 1) * b, pad - (nb - 1) * b] = 1.0
    # Diagonal blocks hold both triangles; make them exactly symmetric.
    D = data[:nb]
    D[...] = 0.5 * (D + D.transpose(0, 2, 1))
    return BlockTridiagonal(order, data, buffer=flat)


def sketch_traces(WT: np.ndarray, features) -> np.ndarray:
    """``Tr(W_S p_f H^f W_S^T)`` of every feature, (m,), for the sketch ``W^T`` (n, k) in state order.

    From a factor, ``p_f ||G_f W_S^T||^2`` (``r_f s_f k`` flops, and no block is built); from a
    whole block, ``sum((B_f W_S^T) * W_S^T)``.  Batched products on one BLAS thread, which runs
    them at one core's peak (OpenBLAS's threads made them several times slower on a busy machine).

    Parameters
    ----------
    WT : (n, k) float array
        The sketch ``W_S^T`` in state order.
    features : FeatureSet
        The candidates.

    Returns
    -------
    (m,) float array
        The traces.
    """
    from ..features._lowrank import FactorGroup

    t = np.zeros(len(features))
    with blas_threads(1):
        for g in features.factor_chunks(_CHUNK_ENTRIES, WT.shape[1]):
            Y = WT[g.index]  # (g, s, k) = W_S^T
            if isinstance(g, FactorGroup):
                P = g.factor @ Y  # (g, r, k) = G_f W_S^T
                t[g.positions] = g.weight * np.einsum("grk,grk->g", P, P)
            else:  # Tr(W_S B_f W_S^T) = sum_{a,r} (B_f W_S^T)[a, r] W_S^T[a, r]
                t[g.positions] = np.einsum("gar,gar->g", g.block @ Y, Y)
    return t

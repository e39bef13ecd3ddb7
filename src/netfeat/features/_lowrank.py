"""Feature blocks stored as low-rank factors: ``H^f = G_f^T G_f`` with ``G_f`` (``r_f x s_f``).

A vision block of ``n_f`` observations has rank ``2 n_f - 3`` against ``s_f = 3 n_f``, so its
factor has about two thirds of the block's entries, and products with ``H^f`` cost two thirds
of the block's: ``H^f y = G_f^T (G_f y)`` and ``y^T H^f y = ||G_f y||^2``.  Such a block is PSD
by construction.  :class:`BlockFactors` holds the factors of a :class:`~netfeat.FeatureSet` in
the layout of ``netfeat-problem-v3`` (docs/formats.md): a factor where it is smaller and exact,
the whole block elsewhere.  Whole blocks are rebuilt from it only on request, chunk by chunk.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

import numpy as np

from .._linalg import blas_threads, flat_block_index
from ..errors import InputError

__all__ = ["FACTOR_RTOL", "FACTOR_EXACT_RTOL", "INFORMATION_MAX", "BlockFactors", "FeatureGroup", "FactorGroup",
           "factor_blocks", "gram", "block_chunks", "factor_chunks", "information_diagonal", "check_information_diagonal",
           "check_full_information", "add_blocks", "sum_sparse", "flatten_groups"]

#: Eigenvalues of a block at most this fraction of its largest are left out of its factor: the
#: rounding of exact zeros (a vision block of ``n_f`` observations has rank ``2 n_f - 3``).
FACTOR_RTOL = 1e-13
#: A factor is kept only when ``G_f^T G_f`` reproduces the block to this fraction of its largest
#: entry; otherwise the block is kept whole (and PSD-checked on validation).
FACTOR_EXACT_RTOL = 1e-12
#: Largest diagonal entry the information matrices may reach: ``diag(sum_f p_f H^f)`` and
#: ``diag(H(Theta))``.  For a PSD matrix ``|A_ab| <= sqrt(A_aa A_bb)``, so this bounds every
#: entry, of ``G_f^T G_f`` too; it is float64's largest number over ``2**10``, which leaves room
#: for the few such entries the kernels add at a time (``A + A^T`` when symmetrising, the band
#: solver's doubled sub-diagonal blocks, the prior plus the features).  Factors of ``1e200``
#: are finite but their products (``1e400``) are not: refused, as are sums that overflow.
INFORMATION_MAX = float(np.finfo(np.float64).max) / 2**10


@dataclass(frozen=True)
class FeatureGroup:
    """Features of one support size ``s``, stacked for batched kernels.

    Attributes
    ----------
    positions : (g,) int array
        Positions of these features in the :class:`~netfeat.FeatureSet`.
    index : (g, s) int array
        Sorted state indices of each support.
    block : (g, s, s) float array
        ``p_f H^f`` on the support (scaled by the survival probability if any).
    """

    positions: np.ndarray
    index: np.ndarray
    block: np.ndarray

    @property
    def size(self) -> int:
        return self.index.shape[1]


@dataclass(frozen=True)
class FactorGroup:
    """Factored features of one support size ``s`` and rank ``r``: ``H^f = G_f^T G_f``.

    Attributes
    ----------
    positions : (g,) int array
        Positions of these features in the :class:`~netfeat.FeatureSet`.
    index : (g, s) int array
        Sorted state indices of each support.
    factor : (g, r, s) float array
        ``G_f`` (not scaled by the survival probability).
    weight : (g,) float array
        ``p_f`` (ones without probabilities): the expected information is ``p_f G_f^T G_f``.
    """

    positions: np.ndarray
    index: np.ndarray
    factor: np.ndarray
    weight: np.ndarray

    @property
    def size(self) -> int:
        return self.index.shape[1]


def gram(G: np.ndarray) -> np.ndarray:
    """``G^T G`` of a stack ``G`` (g, r, s), made exactly symmetric: (g, s, s).

    One BLAS thread: a batch of small products runs at one core's peak, and OpenBLAS's threads
    slowed it several times on a busy 2-core machine.
    """
    with blas_threads(1):
        B = np.matmul(np.swapaxes(G, 1, 2), G)
    out = B + np.swapaxes(B, 1, 2)
    out *= 0.5  # 0.5 (B + B^T), bitwise
    return out


def _slices(data: np.ndarray, starts: np.ndarray, length: int) -> np.ndarray:
    """``data[a:a + length]`` for each ``a`` in ``starts``, stacked (g, length): slice copies, no index array."""
    out = np.empty((len(starts), length))
    for i, a in enumerate(starts.tolist()):
        out[i] = data[a:a + length]
    return out


def _ptr(counts: np.ndarray) -> np.ndarray:
    out = np.zeros(len(counts) + 1, dtype=np.int64)
    np.cumsum(counts, out=out[1:])
    return out


@dataclass(frozen=True, eq=False)
class BlockFactors:
    """The blocks of ``m`` features, each as a factor ``G_f`` or whole (``netfeat-problem-v3`` layout).

    Parameters
    ----------
    rows : (m,) int64 array
        ``r_f``, the rows of ``G_f``; -1 where the block is stored whole.
    ptr : (m+1,) int64 array
        ``data[ptr[f]:ptr[f+1]]`` is ``G_f``, row-major ``r_f x s_f`` (no entries for a whole block).
    data : (sum r_f s_f,) float64 array
        The factors, feature after feature.
    whole_ptr : (m+1,) int64 array
        ``whole[whole_ptr[f]:whole_ptr[f+1]]`` is a whole block, row-major ``s_f x s_f``
        (no entries for a factored one).
    whole : (sum of s_f^2 over whole blocks,) float64 array
        The whole blocks, feature after feature.
    """

    rows: np.ndarray
    ptr: np.ndarray
    data: np.ndarray
    whole_ptr: np.ndarray
    whole: np.ndarray

    def check(self, sizes: np.ndarray) -> None:
        """Refuse a layout inconsistent with the support sizes ``sizes`` (m,) (one :class:`InputError`).

        Parameters
        ----------
        sizes : (m,) int array
            ``s_f``, each feature's support size.

        Raises
        ------
        InputError
            When ``rows``, ``ptr`` or ``whole_ptr`` do not match ``sizes`` (``r_f s_f`` entries a
            factor, ``s_f^2`` a whole block, ``-1 <= r_f <= s_f``).
        """
        m = len(sizes)
        if self.rows.shape != (m,):
            raise InputError(f"'feature_factor_rows' must have m = {m} entries; got shape {self.rows.shape}.")
        if np.any(self.rows < -1) or np.any(self.rows > sizes):
            raise InputError("'feature_factor_rows' must hold -1 (a whole block) or 0 <= r_f <= s_f.")
        whole = self.rows < 0
        for name, p, want, total in (("feature_factor_ptr", self.ptr, np.where(whole, 0, self.rows * sizes), len(self.data)),
                                     ("feature_block_ptr", self.whole_ptr, np.where(whole, sizes * sizes, 0), len(self.whole))):
            if p.shape != (m + 1,) or p[0] != 0 or p[-1] != total or not np.array_equal(np.diff(p), want):
                raise InputError(
                    f"'{name}' must have m + 1 = {m + 1} entries from 0 to {total}, each feature's count "
                    "matching 'feature_factor_rows' (r_f s_f entries for a factor, s_f^2 for a whole block).")

    @property
    def is_whole(self) -> np.ndarray:
        """(m,) bool: the blocks stored whole."""
        return self.rows < 0

    def stack(self, positions: np.ndarray, s: int, r: int) -> np.ndarray:
        """The factors (g, r, s) of the features at ``positions``, all of support ``s`` and rank ``r``.

        Parameters
        ----------
        positions : (g,) int array
            Features stored as factors, each with ``r`` rows and support size ``s``.
        s : int
            Their support size.
        r : int
            Their factors' rows.

        Returns
        -------
        (g, r, s) float array
            The factors ``G_f`` (copies).
        """
        return _slices(self.data, self.ptr[positions], r * s).reshape(len(positions), r, s)

    def whole_stack(self, positions: np.ndarray, s: int) -> np.ndarray:
        """The whole blocks (g, s, s) of the features at ``positions``, all stored whole, of support ``s``.

        Parameters
        ----------
        positions : (g,) int array
            Features stored whole, each of support size ``s``.
        s : int
            Their support size.

        Returns
        -------
        (g, s, s) float array
            Their blocks ``H^f`` (copies).
        """
        return _slices(self.whole, self.whole_ptr[positions], s * s).reshape(len(positions), s, s)

    def blocks(self, positions: np.ndarray, s: int) -> np.ndarray:
        """The blocks ``H^f`` (g, s, s) of the features at ``positions``, all of support ``s``.

        A factored block is ``gram`` of its factor, so exactly symmetric; a whole one is copied.

        Parameters
        ----------
        positions : (g,) int array
            Features of support size ``s``, factored or whole.
        s : int
            Their support size.

        Returns
        -------
        (g, s, s) float array
            ``H^f = G_f^T G_f`` or the stored block, in the order of ``positions``.
        """
        rows = self.rows[positions]
        if len(rows) and np.all(rows == rows[0]):  # one kind: no copy into a shared stack
            r = int(rows[0])
            return self.whole_stack(positions, s) if r < 0 else gram(self.stack(positions, s, r))
        out = np.empty((len(positions), s, s))
        for r in np.unique(rows).tolist():
            sel = np.flatnonzero(rows == r)
            out[sel] = self.whole_stack(positions[sel], s) if r < 0 else gram(self.stack(positions[sel], s, r))
        return out

    def flat_blocks(self, sizes: np.ndarray, chunk_entries: int) -> tuple[np.ndarray, np.ndarray]:
        """Every block in the flat layout of :class:`~netfeat.FeatureSet`: ``(block_ptr (m+1,), block (sum s_f^2,))``.

        Parameters
        ----------
        sizes : (m,) int array
            ``s_f``, each feature's support size.
        chunk_entries : int
            The most block entries built at once (bounds the temporaries' memory).

        Returns
        -------
        block_ptr : (m+1,) int64 array
            Feature ``f``'s block is ``block[block_ptr[f]:block_ptr[f+1]]``, row-major ``s_f x s_f``.
        block : (sum s_f^2,) float array
            The dense blocks, feature after feature.
        """
        bptr = _ptr(sizes * sizes)
        out = np.empty(int(bptr[-1]))
        for s in np.unique(sizes[sizes > 0]).tolist():
            pos = np.flatnonzero(sizes == s)
            step = max(1, chunk_entries // (s * s))
            for a in range(0, len(pos), step):
                p = pos[a:a + step]
                out[bptr[p][:, None] + np.arange(s * s)[None, :]] = self.blocks(p, s).reshape(len(p), -1)
        return bptr, out

    def subset(self, positions: np.ndarray, sizes: np.ndarray) -> "BlockFactors":
        """The factors of the features at ``positions`` (``sizes`` their support sizes), in that order.

        Parameters
        ----------
        positions : (g,) int array
            The features to keep.
        sizes : (g,) int array
            Their support sizes.

        Returns
        -------
        BlockFactors
            A layout of ``g`` features (copies of their factors and whole blocks).
        """
        rows = self.rows[positions]
        whole = rows < 0
        take = [self.data[self.ptr[f]:self.ptr[f + 1]] for f in positions.tolist()]
        take_w = [self.whole[self.whole_ptr[f]:self.whole_ptr[f + 1]] for f in positions.tolist()]
        cat = lambda parts: np.concatenate(parts) if parts else np.zeros(0)  # noqa: E731
        return BlockFactors(rows.copy(), _ptr(np.where(whole, 0, rows * sizes)), cat(take),
                            _ptr(np.where(whole, sizes * sizes, 0)), cat(take_w))


def factor_blocks(sizes: np.ndarray, block_ptr: np.ndarray, block: np.ndarray) -> BlockFactors:
    """Factors of whole blocks: ``G_f`` where smaller and exact to ``FACTOR_EXACT_RTOL``, the block elsewhere.

    ``G_f = (Q_+ sqrt(Lambda_+))^T`` from the eigendecomposition, keeping eigenvalues above
    ``FACTOR_RTOL`` of the largest; an indefinite or full-rank block stays whole.

    Parameters
    ----------
    sizes : (m,) int array
        ``s_f``, each feature's support size.
    block_ptr : (m+1,) int array
        ``block[block_ptr[f]:block_ptr[f+1]]`` is ``H^f`` on its support, row-major ``s_f x s_f``.
    block : (sum s_f^2,) float array
        The whole blocks, feature after feature.

    Returns
    -------
    BlockFactors
        Each block as its factor where that is smaller and exact, else whole.
    """
    m = len(sizes)
    rows = np.full(m, -1, dtype=np.int64)
    factors: list[np.ndarray] = [np.zeros(0)] * m
    whole: list[np.ndarray] = [np.zeros(0)] * m
    for s in np.unique(sizes[sizes > 0]).tolist():
        pos = np.flatnonzero(sizes == s)
        raw = block[block_ptr[pos][:, None] + np.arange(s * s)[None, :]].reshape(-1, s, s)
        with blas_threads(1):
            w, Q = np.linalg.eigh(raw)
        for i, f in enumerate(pos.tolist()):
            keep = w[i] > FACTOR_RTOL * max(float(w[i, -1]), 0.0)
            G = (Q[i][:, keep] * np.sqrt(w[i][keep])).T  # (r, s)
            err = np.max(np.abs(gram(G[None])[0] - raw[i]))
            if G.shape[0] < s and err <= FACTOR_EXACT_RTOL * max(float(np.max(np.abs(raw[i]))), np.finfo(float).tiny):
                rows[f], factors[f] = G.shape[0], np.ascontiguousarray(G).ravel()
            else:
                whole[f] = raw[i].ravel()
    return BlockFactors(rows, _ptr(np.array([len(p) for p in factors], dtype=np.int64)), np.concatenate(factors) if m else np.zeros(0),
                        _ptr(np.array([len(p) for p in whole], dtype=np.int64)), np.concatenate(whole) if m else np.zeros(0))


def _support_index(fs, positions: np.ndarray, s: int) -> np.ndarray:
    return fs.index[fs.ptr[positions][:, None] + np.arange(s)[None, :]]


def block_chunks(fs, chunk_entries: int, from_groups: bool) -> Iterator[FeatureGroup]:
    """:meth:`FeatureSet.block_chunks <netfeat.FeatureSet.block_chunks>` of ``fs`` (slices of its groups when ``from_groups``)."""
    if fs.factors is None or from_groups:
        for g in fs.groups:
            step = max(1, chunk_entries // (g.size * g.size))
            for a in range(0, len(g.positions), step):
                yield FeatureGroup(g.positions[a:a + step], g.index[a:a + step], g.block[a:a + step])
        return
    sizes = fs.sizes
    for s in np.unique(sizes[sizes > 0]).tolist():
        pos = np.flatnonzero(sizes == s)
        step = max(1, chunk_entries // (s * s))
        for a in range(0, len(pos), step):
            p = pos[a:a + step]
            blk = fs.factors.blocks(p, s)
            if fs.probability is not None:  # as FeatureSet.groups scales them
                blk = blk * fs.probability[p][:, None, None]
            yield FeatureGroup(p, _support_index(fs, p, s), blk)


def factor_chunks(fs, chunk_entries: int, width: int) -> Iterator[FactorGroup | FeatureGroup]:
    """:meth:`FeatureSet.factor_chunks <netfeat.FeatureSet.factor_chunks>` of ``fs``."""
    fac = fs.factors
    if fac is None:
        for g in fs.groups:
            step = max(1, chunk_entries // (g.size * max(g.size, width)))
            for a in range(0, len(g.positions), step):
                yield FeatureGroup(g.positions[a:a + step], g.index[a:a + step], g.block[a:a + step])
        return
    sizes, weights = fs.sizes, fs.weights
    for s in np.unique(sizes[sizes > 0]).tolist():
        step = max(1, chunk_entries // (s * max(s, width)))
        for r in np.unique(fac.rows[sizes == s]).tolist():
            pos = np.flatnonzero((sizes == s) & (fac.rows == r))
            for a in range(0, len(pos), step):
                p = pos[a:a + step]
                if r < 0:
                    yield FeatureGroup(p, _support_index(fs, p, s), fac.whole_stack(p, s) * weights[p][:, None, None])
                else:
                    yield FactorGroup(p, _support_index(fs, p, s), fac.stack(p, s, r), weights[p])


def information_diagonal(fs, chunk_entries: int = 1 << 22) -> np.ndarray:
    """``diag(sum_f p_f H^f)`` (n,) of a :class:`~netfeat.FeatureSet`, from its factors where stored so.

    ``diag(G_f^T G_f)`` is the column sums of squares of ``G_f``; no block is built.  An entry
    that overflows float64 is ``inf`` (no warning): :func:`check_information_diagonal` says so.
    """
    if fs.factors is None:  # blocks stored flat: read their diagonals in place (no stacks built for the check)
        return _flat_block_diagonal(fs)
    out = np.zeros(fs.n)
    with np.errstate(over="ignore", invalid="ignore"):
        for g in factor_chunks(fs, chunk_entries, 0):
            if isinstance(g, FactorGroup):
                d = np.einsum("grs,grs->gs", g.factor, g.factor) * g.weight[:, None]
            else:
                d = np.diagonal(g.block, axis1=1, axis2=2)
            np.add.at(out, g.index.ravel(), d.ravel())
    return out


def _flat_block_diagonal(fs) -> np.ndarray:
    """``diag(sum_f p_f H^f)`` of a block-stored set: entry ``i`` of ``H^f``'s row-major ``s x s`` block sits at
    ``block_ptr[f] + i (s + 1)``; inf on overflow (no warning)."""
    sizes = np.diff(fs.ptr)
    feature = np.repeat(np.arange(len(sizes)), sizes)
    local = np.arange(len(fs.index)) - np.repeat(fs.ptr[:-1], sizes)
    d = fs.block[fs.block_ptr[feature] + local * (sizes[feature] + 1)]
    with np.errstate(over="ignore", invalid="ignore"):
        if fs.probability is not None:
            d = d * fs.probability[feature]
        return np.bincount(fs.index, weights=d, minlength=fs.n).astype(np.float64, copy=False)


def check_information_diagonal(diagonal: np.ndarray, what: str) -> None:
    """Refuse a diagonal of an information matrix that is not finite or exceeds ``INFORMATION_MAX``."""
    bad = ~(np.abs(diagonal) <= INFORMATION_MAX)  # NaN and inf fail the comparison
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise InputError(
            f"{what} overflows float64: its diagonal entry {i} is {diagonal[i]:.3g} (at most {INFORMATION_MAX:.3g} "
            "leaves room for the sums and products the scores form). Rescale the prior and the H^f (e.g. divide "
            "by their largest entry).")


def check_full_information(prior, fs) -> None:
    """Refuse a problem whose ``H(Theta) = H_tilde + sum_f p_f H^f`` (equation max_info_mat) overflows float64.

    ``prior`` (n, n), dense or sparse; ``fs`` its :class:`~netfeat.FeatureSet`.  The diagonal bounds
    every entry (PSD), so checking ``diag(H_tilde) + diag(sum_f p_f H^f)`` covers every product the
    solvers form: finite factors of 1e200 square to inf, and finite blocks can sum to inf.  The
    scores check it even for a problem built with ``validate=False``.
    """
    with np.errstate(over="ignore", invalid="ignore"):
        total = np.asarray(prior.diagonal(), dtype=np.float64).ravel() + fs.information_diagonal
    check_information_diagonal(total, "The full information H(Theta)")


def add_blocks(fs, out: np.ndarray, coef: np.ndarray, chunk_entries: int) -> np.ndarray:
    """:meth:`FeatureSet.add_to <netfeat.FeatureSet.add_to>`: ``out += sum_f c_f p_f H^f`` (``coef`` the ``c_f``), in place."""
    flat_out = out.reshape(-1)
    for g in fs.groups:
        c = coef[g.positions]
        if np.all(c == 1.0):
            idx, blk = g.index, g.block
        else:
            keep = np.flatnonzero(c)
            if not len(keep):
                continue
            idx, blk = g.index[keep], g.block[keep] * c[keep][:, None, None]
        step = max(1, chunk_entries // (g.size * g.size))
        for a in range(0, len(idx), step):
            np.add.at(flat_out, flat_block_index(idx[a:a + step], fs.n).ravel(), blk[a:a + step].ravel())
    return out


def sum_sparse(fs, coef: np.ndarray):
    """:meth:`FeatureSet.sum_sparse <netfeat.FeatureSet.sum_sparse>`: ``sum_f c_f p_f H^f`` as a CSR (n, n) matrix."""
    import scipy.sparse as sp

    rows, cols, vals = [], [], []
    for g in fs.groups:
        c = coef[g.positions]
        keep = np.flatnonzero(c)
        if not len(keep):
            continue
        idx, blk = g.index[keep], g.block[keep] * c[keep][:, None, None]
        s = g.size
        rows.append(np.broadcast_to(idx[:, :, None], (len(idx), s, s)).ravel())
        cols.append(np.broadcast_to(idx[:, None, :], (len(idx), s, s)).ravel())
        vals.append(blk.ravel())
    if not rows:
        return sp.csr_matrix((fs.n, fs.n))
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(fs.n, fs.n))


def flatten_groups(m: int, groups) -> tuple[np.ndarray, np.ndarray]:
    """``(block_ptr (m+1,), block)``: the stacked ``(positions, index, block)`` groups in the flat layout."""
    sizes = np.zeros(m, dtype=np.int64)
    for pos, idx, _ in groups:
        sizes[pos] = idx.shape[1]
    bptr = np.concatenate([[0], np.cumsum(sizes * sizes)]).astype(np.int64)
    pieces: list = [None] * m
    for pos, idx, blk in groups:
        s = idx.shape[1]
        flat = blk.reshape(len(pos), s * s)
        for r, f in enumerate(pos.tolist()):
            pieces[f] = flat[r]
    block = np.concatenate(pieces) if m else np.zeros(0)
    return bptr, block

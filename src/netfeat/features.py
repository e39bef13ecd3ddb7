"""Sparse storage of the per-feature information matrices ``H^f``.

Each ``H^f`` touches only the ``s_f = 3 n_f`` states of the (robot, step) pairs
that see feature ``f``.  We store the sorted support indices CSR-style
(``ptr``/``index``) and the dense ``s_f x s_f`` block on that support, row-major
(``block_ptr``/``block``): exactly the layout of the ``netfeat-problem-v1`` file.
Nothing here ever forms a dense ``n x n`` matrix per feature, except
:meth:`FeatureSet.dense`, which exists for tests and small examples.

Numerical kernels work on *groups*: features with the same support size are
stacked into ``(g, s)`` index and ``(g, s, s)`` block arrays so that one batched
numpy call handles all of them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ._linalg import blas_threads, flat_block_index
from ._validation import PSD_RTOL, SYM_RTOL, check_array
from .errors import InputError, NotPositiveDefiniteError

__all__ = ["FeatureSet", "FeatureGroup"]

#: Entries scattered per ``np.add.at`` call in :meth:`FeatureSet.add_to`: 4M entries keep the
#: temporary flat positions at 32 MB whatever the problem size.
_CHUNK_ENTRIES = 1 << 22


def _psd_by_cholesky(blk: np.ndarray) -> bool:
    """True when every ``blk + delta I`` has a Cholesky factor, ``delta = PSD_RTOL max|B|`` per block.

    ``max|B_ab| <= lambda_max(B)`` for a PSD ``B``, so success proves ``lambda_min > -delta >=
    -PSD_RTOL lambda_max``: the eigenvalue test of :meth:`FeatureSet._validate` passes, at about a
    tenth of its cost.  On failure the caller runs the eigenvalue test (and its message).
    """
    sym = 0.5 * (blk + np.swapaxes(blk, 1, 2))
    delta = PSD_RTOL * np.max(np.abs(sym), axis=(1, 2))
    i = np.arange(sym.shape[1])
    sym[:, i, i] += np.maximum(delta, np.finfo(float).tiny)[:, None]
    try:
        with blas_threads(1):
            np.linalg.cholesky(sym)
    except np.linalg.LinAlgError:
        return False
    return True


@dataclass(frozen=True)
class FeatureGroup:
    """Features of one support size ``s``, stacked for batched kernels.

    Attributes
    ----------
    positions : (g,) int array
        Positions of these features in the :class:`FeatureSet`.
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


@dataclass(frozen=True, eq=False)
class FeatureSet:
    """The candidate features' information matrices on their supports.

    Parameters
    ----------
    n : int
        State dimension ``3 N (M + 1)``.
    ptr : (m+1,) int array
        ``index[ptr[f]:ptr[f+1]]`` are the sorted state indices that ``H^f`` touches.
    index : (sum s_f,) int array
    block_ptr : (m+1,) int array
        ``block[block_ptr[f]:block_ptr[f+1]]`` is ``H^f`` on its support, row-major ``s_f x s_f``.
    block : (sum s_f^2,) float array
    ids : (m,) int array, optional
        User-facing feature ids (default ``0..m-1``), e.g. landmark numbers.
    probability : (m,) float array, optional
        Survival probability ``p_f`` in [0, 1]: the expected information ``p_f H^f`` is used
        everywhere (by scores, selectors and measures). ``None`` means ``p_f = 1``.
    validate : bool
        Check the layout, symmetry and positive semi-definiteness (default True).
    """

    n: int
    ptr: np.ndarray
    index: np.ndarray
    block_ptr: np.ndarray
    block: np.ndarray
    ids: np.ndarray | None = None
    probability: np.ndarray | None = None
    validate: bool = field(default=True, repr=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "ptr", check_array(self.ptr, "feature_ptr", ndim=1, dtype=np.int64))
        set_(self, "index", check_array(self.index, "feature_index", ndim=1, dtype=np.int64))
        set_(self, "block_ptr", check_array(self.block_ptr, "feature_block_ptr", ndim=1, dtype=np.int64))
        set_(self, "block", check_array(self.block, "feature_block", ndim=1))
        m = len(self.ptr) - 1
        if self.ids is None:
            set_(self, "ids", np.arange(m, dtype=np.int64))
        else:
            set_(self, "ids", check_array(self.ids, "feature_id", shape=(m,), dtype=np.int64))
        if self.probability is not None:
            p = check_array(self.probability, "feature_probability", shape=(m,))
            if np.any((p < 0) | (p > 1)):
                raise InputError("'feature_probability' must lie in [0, 1] (a survival probability).")
            set_(self, "probability", p)
        if self.validate:
            self._validate()

    # -- layout -----------------------------------------------------------------
    def validate_layout(self) -> None:
        """The checks of ``validate=True`` but the PSD one: for blocks PSD by construction (``G^T G``)."""
        self._validate(psd=False)

    def _validate(self, psd: bool = True) -> None:
        m, n = len(self), self.n
        if m < 0 or len(self.block_ptr) != m + 1:
            raise InputError(
                f"'feature_ptr' has {len(self.ptr)} entries and 'feature_block_ptr' {len(self.block_ptr)}; "
                "both must have m + 1 entries."
            )
        for name, p, total in (("feature_ptr", self.ptr, len(self.index)), ("feature_block_ptr", self.block_ptr, len(self.block))):
            if p[0] != 0 or p[-1] != total or np.any(np.diff(p) < 0):
                raise InputError(
                    f"'{name}' must start at 0, be non-decreasing and end at {total} (the length of its data); "
                    f"got start {p[0]}, end {p[-1]}."
                )
        s = np.diff(self.ptr)
        if not np.array_equal(np.diff(self.block_ptr), s * s):
            f = int(np.flatnonzero(np.diff(self.block_ptr) != s * s)[0])
            raise InputError(f"Feature {f}: its block has {np.diff(self.block_ptr)[f]} entries but its support has {s[f]} indices (need s^2).")
        if self.index.size and (self.index.min() < 0 or self.index.max() >= n):
            raise InputError(f"'feature_index' holds indices outside [0, {n - 1}] (the state dimension is {n}).")
        d = np.diff(self.index)
        starts = self.ptr[1:-1]
        inside = np.ones(len(d), dtype=bool)
        inside[starts[(starts > 0) & (starts <= len(d))] - 1] = False
        if np.any(inside & (d <= 0)):
            k = int(np.flatnonzero(inside & (d <= 0))[0])
            f = int(np.searchsorted(self.ptr, k, side="right") - 1)
            raise InputError(f"Feature {f}: its support indices must be sorted and unique (check 'feature_index').")
        for g in self.groups:
            blk = g.block if self.probability is None else self._raw_blocks(g)
            asym = np.max(np.abs(blk - np.swapaxes(blk, 1, 2)), axis=(1, 2)) if blk.size else np.zeros(0)
            scale = np.maximum(np.max(np.abs(blk), axis=(1, 2)), np.finfo(float).tiny) if blk.size else np.zeros(0)
            if np.any(asym > SYM_RTOL * scale):
                f = int(g.positions[np.argmax(asym > SYM_RTOL * scale)])
                raise InputError(f"Feature {f}: its block is not symmetric (max |H - H^T| = {asym.max():.3g}).")
            if not psd or (blk.size and _psd_by_cholesky(blk)):
                continue
            if blk.size:
                with blas_threads(1):  # batched small problems: threads cost more than they save
                    w = np.linalg.eigvalsh(0.5 * (blk + np.swapaxes(blk, 1, 2)))
                bad = w[:, 0] < -PSD_RTOL * np.maximum(np.abs(w[:, -1]), np.finfo(float).tiny)
                if np.any(bad):
                    f = int(g.positions[np.argmax(bad)])
                    raise NotPositiveDefiniteError(
                        f"Feature {f}: its block is indefinite (smallest eigenvalue {w[np.argmax(bad), 0]:.3g}); "
                        "an information matrix H^f must be PSD."
                    )

    def _raw_blocks(self, g: FeatureGroup) -> np.ndarray:
        s = g.size
        starts = self.block_ptr[g.positions]
        return self.block[starts[:, None] + np.arange(s * s)[None, :]].reshape(-1, s, s)

    def __len__(self) -> int:
        return len(self.ptr) - 1

    @property
    def sizes(self) -> np.ndarray:
        """Support size ``s_f`` of each feature, (m,) int array."""
        return np.diff(self.ptr)

    @property
    def weights(self) -> np.ndarray:
        """Multiplier of each ``H^f``: the probability ``p_f``, or ones."""
        return np.ones(len(self)) if self.probability is None else self.probability

    def support(self, f: int) -> np.ndarray:
        """Sorted state indices that ``H^f`` touches."""
        return self.index[self.ptr[f]:self.ptr[f + 1]]

    def block_of(self, f: int) -> np.ndarray:
        """``p_f H^f`` on its support, an ``(s_f, s_f)`` array."""
        s = self.ptr[f + 1] - self.ptr[f]
        blk = self.block[self.block_ptr[f]:self.block_ptr[f + 1]].reshape(s, s)
        return blk * self.weights[f]

    def dense(self, f: int) -> np.ndarray:
        """``p_f H^f`` as a dense ``(n, n)`` array; for tests and small examples only."""
        H = np.zeros((self.n, self.n))
        S = self.support(f)
        H[np.ix_(S, S)] = self.block_of(f)
        return H

    @cached_property
    def groups(self) -> tuple[FeatureGroup, ...]:
        """Features grouped by support size, for batched kernels (empty supports are skipped)."""
        sizes = self.sizes
        out = []
        for s in np.unique(sizes):
            if s == 0:
                continue
            pos = np.flatnonzero(sizes == s)
            idx = self.index[self.ptr[pos][:, None] + np.arange(s)[None, :]]
            blk = np.empty((len(pos), s, s))  # block by block: slices, no (g, s^2) index array
            flat = blk.reshape(len(pos), s * s)
            for r, b in enumerate(self.block_ptr[pos].tolist()):
                flat[r] = self.block[b:b + s * s]
            if self.probability is not None:
                blk = blk * self.probability[pos][:, None, None]
            out.append(FeatureGroup(pos, idx, blk))
        return tuple(out)

    def subset(self, positions: np.ndarray) -> "FeatureSet":
        """A new FeatureSet holding the features at ``positions`` (in that order)."""
        positions = np.asarray(positions, dtype=np.int64)
        sizes = self.sizes[positions]
        ptr = np.concatenate([[0], np.cumsum(sizes)])
        bptr = np.concatenate([[0], np.cumsum(sizes * sizes)])
        index = np.concatenate([self.support(f) for f in positions]) if len(positions) else np.zeros(0, np.int64)
        block = (
            np.concatenate([self.block[self.block_ptr[f]:self.block_ptr[f + 1]] for f in positions])
            if len(positions) else np.zeros(0)
        )
        prob = None if self.probability is None else self.probability[positions]
        assert self.ids is not None  # __post_init__ always sets ids
        return FeatureSet(self.n, ptr, index, bptr, block, ids=self.ids[positions], probability=prob, validate=False)

    def with_probability(self, probability: np.ndarray | None) -> "FeatureSet":
        """The same features with survival probabilities ``p_f`` (``None`` removes them)."""
        return FeatureSet(self.n, self.ptr, self.index, self.block_ptr, self.block, ids=self.ids,
                          probability=probability, validate=False)

    def _coefficients(self, positions, weights) -> np.ndarray:
        """``c_f`` of each feature for :meth:`sum`: ones, or the (summed) weights at ``positions``."""
        coef = np.zeros(len(self))
        if positions is None:
            coef[:] = 1.0
        else:
            positions = np.asarray(positions, dtype=np.int64)
            np.add.at(coef, positions, 1.0 if weights is None else np.asarray(weights, float))
        return coef

    def add_to(self, out: np.ndarray, positions: np.ndarray | None = None, weights: np.ndarray | None = None) -> np.ndarray:
        """``out += sum_f c_f p_f H^f`` in place and return ``out``, a C-contiguous (n, n) float array.

        ``positions`` (all by default) may repeat; ``weights`` are the ``c_f`` of each entry
        (default 1).  Each group is scattered with one ``np.add.at`` on flat positions, in
        chunks of at most :data:`_CHUNK_ENTRIES` entries: no per-feature dense matrix and no
        COO copy of the data.
        """
        if out.shape != (self.n, self.n) or not out.flags.c_contiguous or out.dtype != np.float64:
            raise InputError(f"'out' must be a C-contiguous float64 array of shape ({self.n}, {self.n}).")
        coef = self._coefficients(positions, weights)
        flat_out = out.reshape(-1)
        for g in self.groups:
            c = coef[g.positions]
            if np.all(c == 1.0):
                idx, blk = g.index, g.block
            else:
                keep = np.flatnonzero(c)
                if not len(keep):
                    continue
                idx, blk = g.index[keep], g.block[keep] * c[keep][:, None, None]
            step = max(1, _CHUNK_ENTRIES // (g.size * g.size))
            for a in range(0, len(idx), step):
                np.add.at(flat_out, flat_block_index(idx[a:a + step], self.n).ravel(), blk[a:a + step].ravel())
        return out

    def sum(self, positions: np.ndarray | None = None, weights: np.ndarray | None = None) -> np.ndarray:
        """Dense ``sum_f c_f p_f H^f`` over ``positions`` (all by default), an ``(n, n)`` array.

        Scattered straight into the dense result (:meth:`add_to`), never through per-feature
        dense matrices.
        """
        return self.add_to(np.zeros((self.n, self.n)), positions, weights)

    def sum_sparse(self, positions: np.ndarray | None = None, weights: np.ndarray | None = None):
        """``sum_f c_f p_f H^f`` over ``positions`` (all by default) as a scipy.sparse CSR (n, n) matrix."""
        import scipy.sparse as sp

        coef = self._coefficients(positions, weights)
        rows, cols, vals = [], [], []
        for g in self.groups:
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
            return sp.csr_matrix((self.n, self.n))
        return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(self.n, self.n))

    @classmethod
    def from_groups(cls, n: int, m: int, groups: list[tuple[np.ndarray, np.ndarray, np.ndarray]], ids=None) -> "FeatureSet":
        """Build from blocks already stacked by support size, without validation.

        ``groups`` holds ``(positions (g,), index (g, s), block (g, s, s))`` per support size;
        every position in ``0..m-1`` appears in exactly one group, with ``s > 0``.  The stacks
        become :attr:`groups` as they are (no second copy is gathered from the flat layout).
        """
        groups = sorted(groups, key=lambda t: t[1].shape[1])
        sizes = np.zeros(m, dtype=np.int64)
        for pos, idx, _ in groups:
            sizes[pos] = idx.shape[1]
        ptr = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        bptr = np.concatenate([[0], np.cumsum(sizes * sizes)]).astype(np.int64)
        index = np.empty(ptr[-1], dtype=np.int64)
        pieces: list = [None] * m
        for pos, idx, blk in groups:
            s = idx.shape[1]
            index[ptr[pos][:, None] + np.arange(s)[None, :]] = idx
            flat = blk.reshape(len(pos), s * s)
            for r, f in enumerate(pos.tolist()):
                pieces[f] = flat[r]
        block = np.concatenate(pieces) if m else np.zeros(0)
        fs = cls(int(n), ptr, index, bptr, block, ids=ids, validate=False)
        fs.__dict__["groups"] = tuple(FeatureGroup(np.asarray(p, dtype=np.int64), i, b) for p, i, b in groups)
        return fs

    @classmethod
    def from_blocks(cls, n: int, supports: list[np.ndarray], blocks: list[np.ndarray], ids=None, probability=None) -> "FeatureSet":
        """Build from lists of supports and ``(s_f, s_f)`` blocks (validated)."""
        if len(supports) != len(blocks):
            raise InputError(f"{len(supports)} supports but {len(blocks)} blocks; give one block per support.")
        sizes = np.array([len(s) for s in supports], dtype=np.int64)
        for f, (s, b) in enumerate(zip(supports, blocks)):
            b = np.asarray(b)
            if b.shape != (len(s), len(s)):
                raise InputError(f"Feature {f}: block of shape {b.shape} does not match its support of {len(s)} indices.")
        ptr = np.concatenate([[0], np.cumsum(sizes)])
        bptr = np.concatenate([[0], np.cumsum(sizes * sizes)])
        index = np.concatenate([np.asarray(s, dtype=np.int64) for s in supports]) if supports else np.zeros(0, np.int64)
        block = np.concatenate([np.asarray(b, dtype=float).ravel() for b in blocks]) if blocks else np.zeros(0)
        return cls(int(n), ptr, index, bptr, block, ids=ids, probability=probability)

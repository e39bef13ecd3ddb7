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
import scipy.sparse as sp

from ._validation import PSD_RTOL, SYM_RTOL, check_array
from .errors import InputError, NotPositiveDefiniteError

__all__ = ["FeatureSet", "FeatureGroup"]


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
    def _validate(self) -> None:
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
            if blk.size:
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
            blk = self.block[self.block_ptr[pos][:, None] + np.arange(s * s)[None, :]].reshape(-1, s, s)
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
        return FeatureSet(self.n, ptr, index, bptr, block, ids=self.ids[positions], probability=prob, validate=False)

    def with_probability(self, probability: np.ndarray | None) -> "FeatureSet":
        """The same features with survival probabilities ``p_f`` (``None`` removes them)."""
        return FeatureSet(self.n, self.ptr, self.index, self.block_ptr, self.block, ids=self.ids,
                          probability=probability, validate=False)

    def sum(self, positions: np.ndarray | None = None, weights: np.ndarray | None = None) -> np.ndarray:
        """Dense ``sum_f c_f p_f H^f`` over ``positions`` (all by default), an ``(n, n)`` array.

        Assembled through a sparse COO sum, never through per-feature dense matrices.
        """
        m = len(self)
        coef = np.zeros(m)
        if positions is None:
            coef[:] = 1.0
        else:
            positions = np.asarray(positions, dtype=np.int64)
            np.add.at(coef, positions, 1.0 if weights is None else np.asarray(weights, float))
        rows, cols, vals = [], [], []
        for g in self.groups:
            c = coef[g.positions]
            keep = c != 0
            if not np.any(keep):
                continue
            idx = g.index[keep]
            s = g.size
            rows.append(np.repeat(idx, s, axis=1).ravel())
            cols.append(np.tile(idx, (1, s)).ravel())
            vals.append((g.block[keep] * c[keep][:, None, None]).ravel())
        if not rows:
            return np.zeros((self.n, self.n))
        M = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(self.n, self.n))
        return M.toarray()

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

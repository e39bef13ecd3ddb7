"""The FeatureSet: sparse storage of the per-feature information matrices ``H^f``.

Each ``H^f`` touches only the ``s_f = 3 n_f`` states of the (robot, step) pairs
that see feature ``f``.  We store the sorted support indices CSR-style
(``ptr``/``index``) and the dense ``s_f x s_f`` block on that support, row-major
(``block_ptr``/``block``): exactly the layout of the ``netfeat-problem-v1`` file.
Nothing here ever forms a dense ``n x n`` matrix per feature, except
:meth:`FeatureSet.dense`, which exists for tests and small examples.

Numerical kernels work on *groups*: features with the same support size are
stacked into ``(g, s)`` index and ``(g, s, s)`` block arrays so that one batched
numpy call handles all of them.

A set may instead hold each block as a low-rank factor ``H^f = G_f^T G_f``
(:meth:`FeatureSet.from_factors`, the layout of ``netfeat-problem-v3``): the blocks are then
built from the factors only when first asked for, and :meth:`FeatureSet.factor_chunks` and
:meth:`FeatureSet.block_chunks` serve the solvers without building them all.
"""

from __future__ import annotations

from dataclasses import FrozenInstanceError
from functools import cached_property
from typing import Any, Iterator

import numpy as np

from ..errors import InputError
from ..validation import check_array, check_int, check_list, check_psd_blocks
from ._lowrank import (
    BlockFactors,
    FactorGroup,
    FeatureGroup,
    add_blocks,
    block_chunks,
    check_information_diagonal,
    factor_chunks,
    flatten_groups,
    information_diagonal,
    sum_sparse,
)

__all__ = ["FeatureSet"]

#: Entries scattered per ``np.add.at`` call in :meth:`FeatureSet.add_to`: 4M entries keep the
#: temporary flat positions at 32 MB whatever the problem size.
_CHUNK_ENTRIES = 1 << 22


class FeatureSet:
    """The candidate features' information matrices on their supports (immutable).

    Parameters
    ----------
    n : int
        State dimension ``3 N (M + 1)``.
    ptr : (m+1,) int array
        ``index[ptr[f]:ptr[f+1]]`` are the sorted state indices that ``H^f`` touches.
    index : (sum s_f,) int array
        The supports, feature after feature.
    block_ptr : (m+1,) int array
        ``block[block_ptr[f]:block_ptr[f+1]]`` is ``H^f`` on its support, row-major ``s_f x s_f``.
        None with ``factors`` (the blocks are then built from them when first asked for).
    block : (sum s_f^2,) float array, or None with ``factors``
        The blocks, feature after feature.
    ids : (m,) int array, optional
        User-facing feature ids (default ``0..m-1``), e.g. landmark numbers.
    probability : (m,) float array, optional
        Survival probability ``p_f`` in [0, 1]: the expected information ``p_f H^f`` is used
        everywhere (by scores, selectors and measures). ``None`` means ``p_f = 1``.
    validate : bool
        Check the layout, symmetry and positive semi-definiteness (default True); factored
        blocks are PSD and symmetric by construction, so only their layout is checked.
    copy : bool
        Copy the arrays (default True), so that changing them later leaves the FeatureSet as it
        was; False shares them (for arrays made for it, or read-only ones).
    factors : BlockFactors, optional
        The blocks as low-rank factors ``H^f = G_f^T G_f`` where smaller (:mod:`netfeat.features._lowrank`,
        the layout of ``netfeat-problem-v3``); see :meth:`from_factors`.
    form : SchurFactors, optional
        The blocks in factor form (:class:`netfeat.scores.SchurFactors`), kept as :attr:`form`
        for the kernels that work on it; without ``block_ptr`` and ``block`` they are built from it
        only when first asked for (see ``from_form``).
    """

    n: int
    ptr: np.ndarray
    index: np.ndarray
    ids: np.ndarray | None
    probability: np.ndarray | None
    validate: bool
    factors: BlockFactors | None
    form: Any  # a netfeat.scores.SchurFactors, or None (typed loosely: scores imports this module)
    _block_ptr: np.ndarray | None
    _block: np.ndarray | None

    def __init__(self, n: int, ptr, index, block_ptr, block, ids=None, probability=None, validate: bool = True,
                 *, copy: bool = True, factors: BlockFactors | None = None, form: Any = None) -> None:
        set_ = object.__setattr__
        set_(self, "form", form)

        def own(value, name: str, **kw) -> np.ndarray:
            a = check_array(value, name, **kw)
            return a.copy() if copy and isinstance(value, np.ndarray) and np.may_share_memory(a, value) else a

        set_(self, "n", check_int(n, "n", low=0))  # a float n is refused, never truncated
        set_(self, "validate", validate)
        set_(self, "ptr", own(ptr, "feature_ptr", ndim=1, dtype=np.int64))
        set_(self, "index", own(index, "feature_index", ndim=1, dtype=np.int64))
        m = len(self.ptr) - 1
        if factors is None and form is not None and (block_ptr is None or block is None):
            set_(self, "_block_ptr", None)  # built from the form on first use
            set_(self, "_block", None)
        elif factors is None:
            if block_ptr is None or block is None:
                raise InputError("Give 'block_ptr' and 'block', or 'factors' (FeatureSet.from_factors).")
            set_(self, "_block_ptr", own(block_ptr, "feature_block_ptr", ndim=1, dtype=np.int64))
            set_(self, "_block", own(block, "feature_block", ndim=1))
        else:
            i8 = {"ndim": 1, "dtype": np.int64}
            factors = BlockFactors(own(factors.rows, "feature_factor_rows", **i8), own(factors.ptr, "feature_factor_ptr", **i8),
                                   own(factors.data, "feature_factor", ndim=1),
                                   own(factors.whole_ptr, "feature_block_ptr", **i8), own(factors.whole, "feature_block", ndim=1))
            p = self.ptr
            if m < 0 or p[0] != 0 or p[-1] != len(self.index) or np.any(np.diff(p) < 0):
                raise InputError(f"'feature_ptr' must rise from 0 to len('feature_index') = {len(self.index)}.")
            factors.check(np.diff(self.ptr))  # always: the lazy blocks index by it
            built = block_ptr is not None and block is not None  # blocks already built from these factors
            set_(self, "_block_ptr", own(block_ptr, "feature_block_ptr", ndim=1, dtype=np.int64) if built else None)
            set_(self, "_block", own(block, "feature_block", ndim=1) if built else None)
        set_(self, "factors", factors)
        set_(self, "ids", np.arange(m, dtype=np.int64) if ids is None else own(ids, "feature_id", shape=(m,), dtype=np.int64))
        set_(self, "probability", None)
        if probability is not None:
            p = own(probability, "feature_probability", shape=(m,))
            if np.any((p < 0) | (p > 1)):
                raise InputError("'feature_probability' must lie in [0, 1] (a survival probability).")
            set_(self, "probability", p)
        if validate:
            self._validate()

    @classmethod
    def from_factors(cls, n: int, ptr, index, factors: BlockFactors, ids=None, probability=None,
                     validate: bool = True, copy: bool = True) -> "FeatureSet":
        """Features whose blocks are stored as factors (:class:`~netfeat.features.BlockFactors`).

        Scores and assembly use the factors directly; :attr:`block`, :attr:`block_ptr` and
        :attr:`groups` are built from them only when first asked for.

        Parameters
        ----------
        n : int
            State dimension.
        ptr : (m+1,) int array
            ``index[ptr[f]:ptr[f+1]]`` is the support of feature ``f``.
        index : (sum s_f,) int array
            The supports, feature after feature.
        factors : BlockFactors
            Each feature's block as a factor ``G_f`` with ``H^f = G_f^T G_f``.
        ids : (m,) int array, optional
            User-facing feature ids (default ``0..m-1``).
        probability : (m,) float array, optional
            Survival probabilities ``p_f`` (None: 1).
        validate : bool
            Check the layout.
        copy : bool
            Copy the arrays (False shares them).

        Returns
        -------
        FeatureSet
            The features, blocks built on demand.
        """
        return cls(n, ptr, index, None, None, ids=ids, probability=probability, validate=validate, copy=copy,
                   factors=factors)

    @classmethod
    def from_form(cls, form: Any, ids=None) -> "FeatureSet":
        """Features in factor form (:class:`netfeat.scores.SchurFactors`), not validated (PSD by construction).

        The blocks are built (:meth:`~netfeat.scores.SchurFactors.block_groups`) only when asked for; the
        leverage scores and the greedy log det work on the form itself.

        Parameters
        ----------
        form : netfeat.scores.SchurFactors
            The features' factor form (its ``n``, supports and observation factors).
        ids : (m,) int array, optional
            Caller's identifiers of the features (default ``0..m-1``).

        Returns
        -------
        FeatureSet
            The features, holding ``form`` and no blocks yet.
        """
        ptr, index = form.support()
        return cls(form.n, ptr, index, None, None, ids=ids, validate=False, copy=False, form=form)

    def __setattr__(self, name: str, value) -> None:
        raise FrozenInstanceError(f"cannot assign to field {name!r}: a FeatureSet is immutable")

    def __delattr__(self, name: str) -> None:
        raise FrozenInstanceError(f"cannot delete field {name!r}: a FeatureSet is immutable")

    def __repr__(self) -> str:
        kind = "factored" if self.factors is not None else "blocks"
        return f"FeatureSet(n={self.n}, m={len(self)}, {kind}, probability={self.probability is not None})"

    @property
    def stacked(self) -> bool:
        """Whether :attr:`groups` (the blocks stacked by support size) is built already: a cache, never built by asking this."""
        return "groups" in self.__dict__

    @property
    def has_blocks(self) -> bool:
        """Whether the whole blocks exist (always without factors; with them, once one was asked for)."""
        return self._block is not None or "groups" in self.__dict__

    @property
    def block_ptr(self) -> np.ndarray:
        """(m+1,) int64 array: ``block[block_ptr[f]:block_ptr[f+1]]`` is ``H^f``."""
        if self._block_ptr is None:
            self._build_blocks()
        assert self._block_ptr is not None  # built
        return self._block_ptr

    @property
    def block(self) -> np.ndarray:
        """(sum s_f^2,) float64 array: every ``H^f`` on its support, row-major (built from factors on first use)."""
        if self._block is None:
            self._build_blocks()
        assert self._block is not None  # built
        return self._block

    def _build_blocks(self) -> None:
        if self.factors is None:  # blocks are missing only with factors or a form
            assert self.form is not None
            groups = self.form.block_groups()
            bptr, block = flatten_groups(len(self), groups)
            self.__dict__["groups"] = tuple(FeatureGroup(np.asarray(p, dtype=np.int64), i, b) for p, i, b in groups)
            object.__setattr__(self, "_block_ptr", bptr)
            object.__setattr__(self, "_block", block)
            return
        bptr, block = self.factors.flat_blocks(self.sizes, _CHUNK_ENTRIES)
        object.__setattr__(self, "_block_ptr", bptr)
        object.__setattr__(self, "_block", block)

    # -- layout -----------------------------------------------------------------
    def validate_layout(self) -> None:
        """The checks of ``validate=True`` but the PSD one: for blocks PSD by construction (``G^T G``)."""
        self._validate(psd=False)

    def _validate(self, psd: bool = True) -> None:
        m, n = len(self), self.n
        pairs = [("feature_ptr", self.ptr, len(self.index))]
        if self.factors is None:
            if len(self.block_ptr) != m + 1:
                raise InputError(
                    f"'feature_ptr' has {len(self.ptr)} entries and 'feature_block_ptr' {len(self.block_ptr)}; "
                    "both must have m + 1 entries."
                )
            pairs.append(("feature_block_ptr", self.block_ptr, len(self.block)))
        for name, p, total in pairs:
            if p[0] != 0 or p[-1] != total or np.any(np.diff(p) < 0):
                raise InputError(
                    f"'{name}' must start at 0, be non-decreasing and end at {total} (the length of its data); "
                    f"got start {p[0]}, end {p[-1]}."
                )
        s = np.diff(self.ptr)
        if self.factors is None and not np.array_equal(np.diff(self.block_ptr), s * s):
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
        check_information_diagonal(self.information_diagonal, "The sum of the features' H^f")  # before any sum of blocks
        for positions, blk in self._stored_blocks():
            check_psd_blocks(positions, blk, psd)

    @cached_property
    def information_diagonal(self) -> np.ndarray:
        """``diag(sum_f p_f H^f)`` (n,), from the factors where stored so: bounds every entry (PSD); inf on overflow."""
        if self.form is not None and self.probability is None:
            return self.form.information_diagonal()
        return information_diagonal(self, _CHUNK_ENTRIES)

    def _stored_blocks(self):
        """``(positions (g,), blocks (g, s, s))`` of every block stored whole, unscaled, by support size."""
        if self.factors is None:
            for g in self.groups:
                yield g.positions, (g.block if self.probability is None else self._raw_blocks(g))
            return
        whole, sizes = self.factors.is_whole, self.sizes
        for s in np.unique(sizes[whole & (sizes > 0)]).tolist():
            pos = np.flatnonzero(whole & (sizes == s))
            yield pos, self.factors.whole_stack(pos, s)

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
        """Sorted state indices that ``H^f`` touches.

        Parameters
        ----------
        f : int
            A feature position in ``0..m-1``.

        Returns
        -------
        (s_f,) int array
            The state indices.
        """
        return self.index[self.ptr[f]:self.ptr[f + 1]]

    def block_of(self, f: int) -> np.ndarray:
        """``p_f H^f`` on its support, an ``(s_f, s_f)`` array (from its factor when the blocks are not built).

        Parameters
        ----------
        f : int
            A feature position in ``0..m-1``.

        Returns
        -------
        (s_f, s_f) float array
            ``p_f H^f`` on the support.
        """
        s = int(self.ptr[f + 1] - self.ptr[f])
        if self._block is None and self.factors is None:
            self._build_blocks()
        if self._block is None:
            assert self.factors is not None  # blocks are missing only with factors
            return self.factors.blocks(np.array([f]), s)[0] * self.weights[f]
        blk = self.block[self.block_ptr[f]:self.block_ptr[f + 1]].reshape(s, s)
        return blk * self.weights[f]

    def dense(self, f: int) -> np.ndarray:
        """``p_f H^f`` as a dense ``(n, n)`` array; for tests and small examples only.

        Parameters
        ----------
        f : int
            A feature position in ``0..m-1``.

        Returns
        -------
        (n, n) float array
            ``p_f H^f``.
        """
        H = np.zeros((self.n, self.n))
        S = self.support(f)
        H[np.ix_(S, S)] = self.block_of(f)
        return H

    @cached_property
    def groups(self) -> tuple[FeatureGroup, ...]:
        """Features grouped by support size, for batched kernels (empty supports are skipped)."""
        if self._block is None and self.factors is None:  # a form: build its blocks (and groups) once
            self._build_blocks()
            return self.__dict__["groups"]
        sizes = self.sizes
        out = []
        for s in np.unique(sizes):
            if s == 0:
                continue
            pos = np.flatnonzero(sizes == s)
            idx = self.index[self.ptr[pos][:, None] + np.arange(s)[None, :]]
            if self._block is None:
                assert self.factors is not None  # blocks are missing only with factors
                blk = self.factors.blocks(pos, int(s))
            else:
                blk = np.empty((len(pos), s, s))  # block by block: slices, no (g, s^2) index array
                flat = blk.reshape(len(pos), s * s)
                for r, b in enumerate(self.block_ptr[pos].tolist()):
                    flat[r] = self.block[b:b + s * s]
            if self.probability is not None:
                blk = blk * self.probability[pos][:, None, None]
            out.append(FeatureGroup(pos, idx, blk))
        return tuple(out)

    def support_groups(self) -> Iterator[FeatureGroup]:
        """Groups by support size whose ``index`` (g, s) and ``positions`` are those of :attr:`groups`.

        Without building a block: for a factored set before its :attr:`groups` exist, each
        group's ``block`` is an empty (0, s, s) array.
        """
        if self.factors is None or "groups" in self.__dict__:
            yield from self.groups
            return
        sizes = self.sizes
        for s in np.unique(sizes[sizes > 0]).tolist():
            pos = np.flatnonzero(sizes == s)
            yield FeatureGroup(pos, self.index[self.ptr[pos][:, None] + np.arange(s)[None, :]], np.zeros((0, s, s)))

    def block_chunks(self, chunk_entries: int) -> Iterator[FeatureGroup]:
        """The features as :attr:`groups` hold them, in chunks of at most ``chunk_entries // s^2`` (at least 1).

        The same blocks in the same order as slices of :attr:`groups`; for a factored set each
        chunk's blocks are built from the factors as it comes, never all at once.

        Parameters
        ----------
        chunk_entries : int
            Upper bound on the block entries of a chunk.

        Returns
        -------
        iterator of FeatureGroup
            Features of one support size ``s``: positions (g,), supports (g, s), blocks (g, s, s).
        """
        return block_chunks(self, chunk_entries, "groups" in self.__dict__)

    def factor_chunks(self, chunk_entries: int, width: int = 0) -> Iterator[FactorGroup | FeatureGroup]:
        """Every feature once, factored ones as ``FactorGroup``, the others as ``FeatureGroup``.

        A chunk holds at most ``chunk_entries // (s max(s, width))`` features (at least 1): room
        for an ``(s, width)`` product per feature.

        Parameters
        ----------
        chunk_entries : int
            Upper bound on the entries of a chunk's ``(s, width)`` products.
        width : int
            Columns of the product the caller forms per feature (0: the blocks alone).

        Returns
        -------
        iterator of FactorGroup or FeatureGroup
            Features of one support size, as factors where they are stored so, else as blocks.
        """
        return factor_chunks(self, chunk_entries, width)

    def subset(self, positions: np.ndarray) -> "FeatureSet":
        """A new FeatureSet holding the features at ``positions`` (in that order); factored stays factored.

        Parameters
        ----------
        positions : (k,) int array
            Feature positions, in the order wanted.

        Returns
        -------
        FeatureSet
            The k features.
        """
        positions = np.asarray(positions, dtype=np.int64)
        sizes = self.sizes[positions]
        ptr = np.concatenate([[0], np.cumsum(sizes)])
        index = np.concatenate([self.support(f) for f in positions]) if len(positions) else np.zeros(0, np.int64)
        prob = None if self.probability is None else self.probability[positions]
        assert self.ids is not None  # __init__ always sets ids
        if self.factors is not None and self._block is None:
            return FeatureSet.from_factors(self.n, ptr, index, self.factors.subset(positions, sizes), ids=self.ids[positions],
                                           probability=prob, validate=False, copy=False)
        bptr = np.concatenate([[0], np.cumsum(sizes * sizes)])
        block = (
            np.concatenate([self.block[self.block_ptr[f]:self.block_ptr[f + 1]] for f in positions])
            if len(positions) else np.zeros(0)
        )
        return FeatureSet(self.n, ptr, index, bptr, block, ids=self.ids[positions], probability=prob, validate=False,
                          copy=False)

    def with_probability(self, probability: np.ndarray | None) -> "FeatureSet":
        """The same features with survival probabilities ``p_f`` (``None`` removes them); the arrays are shared.

        Parameters
        ----------
        probability : (m,) float array or None
            Survival probabilities ``p_f`` in [0, 1]; None removes them.

        Returns
        -------
        FeatureSet
            The same features.
        """
        prob = None if probability is None else np.array(probability)  # the caller's copy stays the caller's
        if self._block is None and self.factors is None and prob is not None:
            self._build_blocks()  # the form's kernels take no probabilities: the new set holds the blocks
        return FeatureSet(self.n, self.ptr, self.index, self._block_ptr, self._block, ids=self.ids, probability=prob,
                          validate=False, copy=False, factors=self.factors, form=self.form)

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

        Parameters
        ----------
        out : (n, n) float array
            C-contiguous accumulator, changed in place.
        positions : (k,) int array, optional
            Feature positions (all by default); they may repeat.
        weights : (k,) float array, optional
            ``c_f`` of each entry of ``positions`` (default 1).

        Returns
        -------
        (n, n) float array
            ``out``.
        """
        if out.shape != (self.n, self.n) or not out.flags.c_contiguous or out.dtype != np.float64:
            raise InputError(f"'out' must be a C-contiguous float64 array of shape ({self.n}, {self.n}).")
        return add_blocks(self, out, self._coefficients(positions, weights), _CHUNK_ENTRIES)

    def sum(self, positions: np.ndarray | None = None, weights: np.ndarray | None = None) -> np.ndarray:
        """Dense ``sum_f c_f p_f H^f`` over ``positions`` (all by default), an ``(n, n)`` array.

        Scattered straight into the dense result (:meth:`add_to`), never through per-feature
        dense matrices.

        Parameters
        ----------
        positions : (k,) int array, optional
            Feature positions (all by default); they may repeat.
        weights : (k,) float array, optional
            ``c_f`` of each entry of ``positions`` (default 1).

        Returns
        -------
        (n, n) float array
            The sum.
        """
        return self.add_to(np.zeros((self.n, self.n)), positions, weights)

    def sum_sparse(self, positions: np.ndarray | None = None, weights: np.ndarray | None = None):
        """``sum_f c_f p_f H^f`` over ``positions`` (all by default) as a scipy.sparse CSR (n, n) matrix.

        Parameters
        ----------
        positions : (k,) int array, optional
            Feature positions (all by default); they may repeat.
        weights : (k,) float array, optional
            ``c_f`` of each entry of ``positions`` (default 1).

        Returns
        -------
        (n, n) scipy.sparse.csr_matrix
            The sum.
        """
        return sum_sparse(self, self._coefficients(positions, weights))

    @classmethod
    def from_groups(cls, n: int, m: int, groups: list[tuple[np.ndarray, np.ndarray, np.ndarray]], ids=None) -> "FeatureSet":
        """Build from blocks already stacked by support size, without validation.

        ``groups`` holds ``(positions (g,), index (g, s), block (g, s, s))`` per support size;
        every position in ``0..m-1`` appears in exactly one group, with ``s > 0``.  The stacks
        become :attr:`groups` as they are (no second copy is gathered from the flat layout).

        Parameters
        ----------
        n : int
            State dimension.
        m : int
            Number of features.
        groups : list of (positions (g,), index (g, s), block (g, s, s)) arrays
            The features stacked by support size ``s``.
        ids : (m,) int array, optional
            User-facing feature ids (default ``0..m-1``).

        Returns
        -------
        FeatureSet
            The features.
        """
        groups = sorted(groups, key=lambda t: t[1].shape[1])
        sizes = np.zeros(m, dtype=np.int64)
        for pos, idx, _ in groups:
            sizes[pos] = idx.shape[1]
        ptr = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        index = np.empty(ptr[-1], dtype=np.int64)
        for pos, idx, _ in groups:
            index[ptr[pos][:, None] + np.arange(idx.shape[1])[None, :]] = idx
        bptr, block = flatten_groups(m, groups)
        fs = cls(int(n), ptr, index, bptr, block, ids=ids, validate=False, copy=False)
        fs.__dict__["groups"] = tuple(FeatureGroup(np.asarray(p, dtype=np.int64), i, b) for p, i, b in groups)
        return fs

    @classmethod
    def from_blocks(cls, n: int, supports, blocks, ids=None, probability=None) -> "FeatureSet":
        """Build from lists (or any iterables) of supports and ``(s_f, s_f)`` blocks (validated): integer
        supports and real blocks only (a float support or a complex block is refused, never cut).

        Parameters
        ----------
        n : int
            State dimension.
        supports : iterable of (s_f,) int arrays
            Each feature's sorted state indices.
        blocks : iterable of (s_f, s_f) float arrays
            Each feature's ``H^f`` on its support: symmetric positive semi-definite.
        ids : (m,) int array, optional
            User-facing feature ids (default ``0..m-1``).
        probability : (m,) float array, optional
            Survival probabilities ``p_f`` (None: 1).

        Returns
        -------
        FeatureSet
            The features.

        Raises
        ------
        InputError
            For a bad support, a block of the wrong shape, not symmetric or not PSD.
        """
        supports, blocks = check_list(supports, "supports"), check_list(blocks, "blocks")
        if len(supports) != len(blocks):
            raise InputError(f"{len(supports)} supports but {len(blocks)} blocks; give one block per support.")
        sup = [check_array(s, f"supports[{f}]", ndim=1, dtype=np.int64) for f, s in enumerate(supports)]
        blk = [check_array(b, f"blocks[{f}]") for f, b in enumerate(blocks)]
        for f, (s, b) in enumerate(zip(sup, blk)):
            if b.shape != (len(s), len(s)):
                raise InputError(f"Feature {f}: block of shape {b.shape} does not match its support of {len(s)} indices.")
        sizes = np.array([len(s) for s in sup], dtype=np.int64)
        ptr, bptr = (np.concatenate([[0], np.cumsum(c)]).astype(np.int64) for c in (sizes, sizes * sizes))
        index = np.concatenate(sup) if sup else np.zeros(0, np.int64)
        block = np.concatenate([b.ravel() for b in blk]) if blk else np.zeros(0)
        return cls(n, ptr, index, bptr, block, ids=ids, probability=probability)


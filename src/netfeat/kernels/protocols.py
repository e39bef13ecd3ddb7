"""What each compiled kernel module offers its callers, as typed protocols.

The accessors of :mod:`netfeat.kernels` (:func:`~netfeat.kernels.vision_kernels`,
:func:`~netfeat.kernels.score_kernels`, :func:`~netfeat.kernels.stacked_kernels`,
:func:`~netfeat.kernels.greedy_kernels`, :func:`~netfeat.kernels.schur_kernels`) return one of
these, or None on the numpy path, in place of a module looked up by a name string: a caller's
attribute is checked by mypy against the protocol, and the module against the protocol where
the accessor returns it.  Arrays are float64 unless said; index arrays are int64.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

__all__ = ["VisionKernels", "ScoreKernels", "StackedKernels", "GreedyKernels", "SchurKernels"]


class VisionKernels(Protocol):
    """``netfeat.kernels._vision``: a case-study window's vision blocks in one pass."""

    def window_blocks(self, G: np.ndarray, start: np.ndarray, count: np.ndarray, kept: np.ndarray,
                      Sinv: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(ptr, index, block_ptr, block)`` of the landmarks ``kept`` (m,), in that order."""
        ...


class ScoreKernels(Protocol):
    """``netfeat.kernels._scores``: the dense scores' scatter and traces over the flat layout."""

    def scatter_lower(self, H: np.ndarray, order: np.ndarray, ptr: np.ndarray, index: np.ndarray, bptr: np.ndarray,
                      block: np.ndarray, weight: np.ndarray, scaled: bool) -> None:
        """``H[S_f, S_f] += w_f B_f`` on and below the diagonal, for ``f`` in ``order``; in place."""
        ...

    def traces(self, sigma: np.ndarray, order: np.ndarray, ptr: np.ndarray, index: np.ndarray, bptr: np.ndarray,
               block: np.ndarray, weight: np.ndarray, scaled: bool, chunk_entries: int, bufsize: int) -> np.ndarray:
        """``Tr(Sigma_SS w_f B_f)`` of every feature, (m,)."""
        ...

    def einsum_order_holds(self, bufsize: int) -> bool:
        """Whether this numpy's ``einsum`` sums in the order :meth:`traces` reproduces."""
        ...

    def mirror_lower(self, A: np.ndarray) -> None:
        """Copy the lower triangle of the square ``A`` onto its upper triangle, in place."""
        ...


class StackedKernels(Protocol):
    """``netfeat.kernels._compiled``: the per-size kernels over blocks stacked by support size."""

    def scatter_group(self, H: np.ndarray, idx: np.ndarray, blk: np.ndarray, lower: bool) -> None:
        """``H[S_f, S_f] += B_f`` for every row of a group: ``idx`` (g, s), ``blk`` (g, s, s); in place."""
        ...

    def gather_group(self, sigma: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """``Sigma[S_f, S_f]`` for every row of ``idx`` (g, s): (g, s, s)."""
        ...

    def vision_blocks(self, G: np.ndarray, start: np.ndarray, no: int, Sinv: np.ndarray) -> np.ndarray:
        """``H^f`` (eq. Hf_mat) of landmarks seen ``no`` times: (g, 3 no, 3 no)."""
        ...


class GreedyKernels(Protocol):
    """``netfeat.kernels._greedy``: greedy log det over the packed layout of ``pack_features``."""

    def pack_features(self, ptr: np.ndarray, index: np.ndarray, block_ptr: np.ndarray, block: np.ndarray,
                      weight: np.ndarray, rtol: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Every candidate's log det data in flat arrays: ``(kind, tptr, T, mptr, M)``."""
        ...

    def gains_of(self, sigma: np.ndarray, cand: np.ndarray, kind: np.ndarray, ptr: np.ndarray, index: np.ndarray,
                 tptr: np.ndarray, T: np.ndarray, mptr: np.ndarray, M: np.ndarray) -> np.ndarray:
        """The log det gains of the positions ``cand``: (len(cand),)."""
        ...

    def refresh_tops(self, sigma: np.ndarray, bound: np.ndarray, stamp: np.ndarray, rnd: int, cand: np.ndarray,
                     kind: np.ndarray, ptr: np.ndarray, index: np.ndarray, tptr: np.ndarray, T: np.ndarray,
                     mptr: np.ndarray, M: np.ndarray) -> tuple[int, int]:
        """Refresh stale tops until the top bound is fresh: ``(top, refreshes)``."""
        ...

    def commit_factor(self, sigma: np.ndarray, f: int, rtol: float, kind: np.ndarray, ptr: np.ndarray,
                      index: np.ndarray, tptr: np.ndarray, T: np.ndarray, mptr: np.ndarray,
                      M: np.ndarray) -> np.ndarray:
        """``V`` (n, r) of the Woodbury downdate ``Sigma <- Sigma - V V^T`` that adds feature ``f``."""
        ...


class SchurKernels(Protocol):
    """``netfeat.kernels._schur``: greedy log det of features in factor form."""

    def gains_of(self, sigma: np.ndarray, cand: np.ndarray, optr: np.ndarray, obs_block: np.ndarray, G: np.ndarray,
                 V: np.ndarray, Q: np.ndarray) -> np.ndarray:
        """The gains (len(cand),) of the candidates ``cand``."""
        ...

    def refresh_tops(self, sigma: np.ndarray, bound: np.ndarray, stamp: np.ndarray, rnd: int, cand: np.ndarray,
                     optr: np.ndarray, obs_block: np.ndarray, G: np.ndarray, V: np.ndarray,
                     Q: np.ndarray) -> tuple[int, int]:
        """Refresh stale tops until the top bound is fresh: ``(top, refreshes)``."""
        ...

    def commit(self, sigma: np.ndarray, f: int, optr: np.ndarray, obs_block: np.ndarray, G: np.ndarray, V: np.ndarray,
               Q: np.ndarray) -> bool:
        """``Sigma <- (Sigma^-1 + H^f)^-1`` in place; False when a factor is not positive definite."""
        ...

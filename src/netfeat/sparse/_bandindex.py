"""Flat positions of whole (robot, step) nodes in block-tridiagonal storage: the fast paths of :mod:`netfeat.sparse.band`.

A support made of whole 3-state nodes, in an ordering that keeps each node's three states
consecutive inside one block (:func:`node_inverse`), maps onto 3 x 3 tiles of the storage:
the position of entry ``(3 I + a, 3 J + c)`` of a feature's block is ``base(I, J) + a b + c``
with one ``base`` per node pair.  So the index arithmetic is done once per node pair
(``w^2`` per feature, against ``9 w^2`` entry by entry), and the positions come out in the
order of the feature's block (g, 3w, 3w): neither the block nor its positions is transposed
or masked.  Pairs above the diagonal blocks are not stored; they go to discard slots past the
storage (:func:`node_entry_positions`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["node_supports", "node_inverse", "node_entry_positions", "discard_slots"]


def node_inverse(order) -> np.ndarray | None:
    """Node position of each node, ``(n / 3,)``, when ``order`` keeps the 3-state nodes whole, else None.

    ``order`` is a :class:`~netfeat.sparse.BandOrdering`.
    """
    if order.n % 3 or order.b % 3:
        return None
    node_inv = order.inv[::3] // 3
    if not np.array_equal(order.inv, (node_inv[:, None] * 3 + np.arange(3)).ravel()):
        return None  # the ordering splits nodes: callers use the entry-wise path
    return node_inv


def discard_slots(order) -> int:
    """Slots after the storage that :func:`node_entry_positions` may point at (``2 b + 3``)."""
    return 2 * order.b + 3


def node_entry_positions(order, node_inv: np.ndarray, nd: np.ndarray) -> np.ndarray:
    """Flat storage positions of the blocks of features with node supports ``nd``, (g, w, 3, w, 3).

    Parameters
    ----------
    order : BandOrdering
    node_inv : (n / 3,) int array
        From :func:`node_inverse`.
    nd : (g, w) int array
        The nodes of each feature's support (support index ``3 I + a`` is state ``3 nd[I] + a``).

    Entries of node pairs above the diagonal blocks (not stored: their mirrors are the pairs
    below) get positions in ``[size, size + discard_slots)`` past the storage's ``size``
    entries: the assembly adds them there and throws them away, a gather reads zeros there
    and counts each pair below the diagonal blocks twice instead (the blocks are symmetric).
    Positions are int32 while the storage allows (half the memory traffic of int64).
    """
    b, bb, nb = order.b, order.b * order.b, order.nb
    size = (2 * nb - 1) * bb
    itype = np.int32 if size + discard_slots(order) < np.iinfo(np.int32).max else np.int64
    p0 = (3 * node_inv[nd]).astype(itype)  # (g, w) position of each node's first state
    blk, off = p0 // b, p0 % b
    BI, BJ = blk[:, :, None], blk[:, None, :]
    base = np.where(BI == BJ, BI * bb, (nb + BJ) * bb) + off[:, :, None] * b + off[:, None, :]
    base[BI < BJ] = size  # above the diagonal blocks: the discard slots
    a = np.arange(3, dtype=itype)
    direct = (a[:, None] * b + a[None, :])[None, None, :, None, :]  # entry (a, c) -> a b + c
    return base[:, :, None, :, None] + direct


def node_supports(g, block: int = 3):
    """``(g, w)`` node indices of a group whose supports are whole nodes of ``block`` states, else None."""
    if g.size % block:
        return None
    nd = g.index[:, ::block] // block
    if not np.array_equal(g.index, (nd[:, :, None] * block + np.arange(block)).reshape(len(nd), -1)):
        return None
    return nd

"""The per-landmark ``H^f`` blocks of :mod:`netfeat.models.vision` stacked by size (the numpy path and the
per-size compiled kernel), and the reasons a landmark has none."""

from __future__ import annotations

import numpy as np

from .._linalg import blas_threads
from ..features import FeatureSet
from ..kernels import stacked_kernels

__all__ = ["grouped_features", "rejection_reasons", "group_blocks"]


def grouped_features(n: int, G: np.ndarray, start: np.ndarray, count: np.ndarray, kept: np.ndarray,
                      Sinv: np.ndarray, state: np.ndarray) -> FeatureSet:
    """The kept landmarks' blocks stacked by size (:meth:`~netfeat.features.featureset.FeatureSet.from_groups`), each stack by
    the compiled per-size kernel or by the numpy path."""
    pos_of = np.full(len(count), -1)
    pos_of[kept] = np.arange(len(kept))
    groups = []
    kern = stacked_kernels()
    with blas_threads(1):
        for no in np.unique(count[kept]):
            sel = kept[count[kept] == no]  # landmarks with `no` observations
            g, s = len(sel), 3 * no
            obs = start[sel][:, None] + np.arange(no)[None, :]  # (g, no)
            idx = (state[obs][:, :, None] + np.arange(3)[None, None, :]).reshape(g, s)
            if kern is not None:  # the same blocks in one compiled pass (equal to 1e-12)
                blocks = kern.vision_blocks(G, start[sel], int(no), Sinv[pos_of[sel]]).view(np.float64)
            else:
                blocks = group_blocks(G[obs].reshape(g, s, 3), Sinv[pos_of[sel]], int(no))
            groups.append((pos_of[sel], idx, blocks))
    return FeatureSet.from_groups(n, len(kept), groups, ids=kept.astype(np.int64))


def rejection_reasons(count: np.ndarray, ev: np.ndarray, ok: np.ndarray, rtol: float,
                       need: np.ndarray) -> dict[int, str]:
    """Why each landmark that is not ``ok`` has no ``H^f`` (keyed by landmark); ``need`` is the number
    of observations each needs (2 for a new landmark, 1 for one with prior information)."""
    rejected: dict[int, str] = {}
    for l in np.flatnonzero(~ok).tolist():
        if count[l] == 0:
            rejected[l] = "not visible from any camera over the horizon"
        elif count[l] < need[l]:
            rejected[l] = "seen in a single frame: a single bearing cannot triangulate it"
        else:
            rejected[l] = (
                f"not triangulable: its {count[l]} bearings are (nearly) parallel "
                f"(lambda_min/lambda_max of E^T E = {ev[l, 0] / ev[l, 2]:.2g} <= {rtol:g})"
            )
    return rejected


def group_blocks(C: np.ndarray, Sinv: np.ndarray, no: int) -> np.ndarray:
    """``H^f`` of ``g`` landmarks with ``no`` observations each (numpy path), (g, s, s), s = 3 no.

    ``C`` is (g, s, 3), ``[G_1; ...; G_no]`` with rows (o, a); ``Sinv`` is (g, 3, 3).
    """
    g, s = C.shape[0], 3 * no
    # H^f = blkdiag(G_o) - C S^-1 C^T  (eq. Hf_mat with F^T F = blkdiag(G_o), F^T E = -C),
    # made exactly symmetric as (X + X^T) / 2.  The sign and the 1/2 go on the small
    # (g, 3, s) factor: scaling by -1/2 is exact, so X / 2 comes out bitwise as if X were
    # formed, negated and halved (two passes over the (g, s, s) blocks fewer).
    X = C @ (-0.5 * (Sinv @ C.transpose(0, 2, 1)))  # -G_o (S^-1 G_p) / 2, (g, s, s)
    # The diagonal 3 x 3 blocks X[o, o] as a writable (g, no, 3, 3) view: += G_o / 2.
    e = X.itemsize
    np.lib.stride_tricks.as_strided(X, (g, no, 3, 3), (s * s * e, (3 * s + 3) * e, s * e, e))[...] += 0.5 * C.reshape(g, no, 3, 3)
    return np.add(X, X.transpose(0, 2, 1))  # exactly symmetric

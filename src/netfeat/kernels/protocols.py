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
        """``(ptr, index, block_ptr, block)`` of the landmarks ``kept`` (m,), in that order.

        Parameters
        ----------
        G : (n_obs, 3, 3) float array
            ``w_o P_o`` of each observation, grouped by landmark.
        start, count : (L,) int arrays
            Landmark ``l``'s ``count[l]`` observations start at row ``start[l]`` of ``G``.
        kept : (m,) int array
            The landmarks to form ``H^f`` of (eq. Hf_mat).
        Sinv : (m, 3, 3) float array
            ``S^-1`` of each kept landmark.
        state : (n_obs,) int array
            The first state index of each observation's (robot, step) pair.

        Returns
        -------
        ptr : (m+1,) int array
            Support pointers of the flat layout of :class:`~netfeat.features.FeatureSet`.
        index : (sum s_f,) int array
            The supports (``3`` states per observation).
        block_ptr : (m+1,) int array
            Block pointers.
        block : (sum s_f^2,) float array
            The blocks ``H^f``, row-major.
        """
        ...


class ScoreKernels(Protocol):
    """``netfeat.kernels._scores``: the dense scores' scatter and traces over the flat layout."""

    def scatter_lower(self, H: np.ndarray, order: np.ndarray, ptr: np.ndarray, index: np.ndarray, bptr: np.ndarray,
                      block: np.ndarray, weight: np.ndarray, scaled: bool) -> None:
        """``H[S_f, S_f] += w_f B_f`` on and below the diagonal, for ``f`` in ``order``; in place.

        Parameters
        ----------
        H : (n, n) float array
            The matrix added to (its lower triangle).
        order : (m,) int array
            The features, in the order their terms are added (the numpy path's groups).
        ptr : (m+1,) int array
            Feature ``f``'s support is ``index[ptr[f]:ptr[f+1]]``.
        index : (sum s_f,) int array
            The supports, sorted within each feature.
        bptr : (m+1,) int array
            Feature ``f``'s block ``B_f`` is ``block[bptr[f]:bptr[f+1]]``, row-major ``s_f x s_f``.
        block : (sum s_f^2,) float array
            The blocks.
        weight : (m,) float array
            ``w_f`` (the survival probabilities ``p_f``).
        scaled : bool
            Form ``w_f B_f`` first (one rounding, as ``block * p_f``); False: ``B_f`` as stored.
        """
        ...

    def traces(self, sigma: np.ndarray, order: np.ndarray, ptr: np.ndarray, index: np.ndarray, bptr: np.ndarray,
               block: np.ndarray, weight: np.ndarray, scaled: bool, chunk_entries: int, bufsize: int) -> np.ndarray:
        """``Tr(Sigma_SS w_f B_f)`` of every feature, (m,).

        Parameters
        ----------
        sigma : (n, n) float array
            ``Sigma``.
        order : (m,) int array
            The features group by group (runs of one support size, as ``FeatureSet.groups``).
        ptr : (m+1,) int array
            Feature ``f``'s support is ``index[ptr[f]:ptr[f+1]]``.
        index : (sum s_f,) int array
            The supports, sorted within each feature.
        bptr : (m+1,) int array
            Feature ``f``'s block ``B_f`` is ``block[bptr[f]:bptr[f+1]]``, row-major ``s_f x s_f``.
        block : (sum s_f^2,) float array
            The blocks.
        weight : (m,) float array
            ``w_f`` (the survival probabilities ``p_f``).
        scaled : bool
            Form ``w_f B_f`` first (one rounding, as ``block * p_f``); False: ``B_f`` as stored.
        chunk_entries : int
            The numpy path's chunk: it calls ``einsum`` on ``max(1, chunk_entries // s^2)`` rows of a group.
        bufsize : int
            numpy's buffer size (``np.getbufsize()``), for a feature alone in its chunk.

        Returns
        -------
        (m,) float array
            The traces, summed in the numpy path's ``einsum`` order (0 for an empty support).
        """
        ...

    def einsum_order_holds(self, bufsize: int) -> bool:
        """Whether this numpy's ``einsum`` sums in the order :meth:`traces` reproduces.

        Parameters
        ----------
        bufsize : int
            numpy's buffer size (``np.getbufsize()``).

        Returns
        -------
        bool
            True when ``einsum`` gives bitwise the kernels' sums on a set of test sizes.
        """
        ...

    def mirror_lower(self, A: np.ndarray) -> None:
        """Copy the lower triangle of the square ``A`` onto its upper triangle, in place.

        Parameters
        ----------
        A : (n, n) float array
            The matrix, made symmetric in place.
        """
        ...


class StackedKernels(Protocol):
    """``netfeat.kernels._compiled``: the per-size kernels over blocks stacked by support size."""

    def scatter_group(self, H: np.ndarray, idx: np.ndarray, blk: np.ndarray, lower: bool) -> None:
        """``H[S_f, S_f] += B_f`` for every row of a group: ``idx`` (g, s), ``blk`` (g, s, s); in place.

        Parameters
        ----------
        H : (n, n) float array
            The matrix added to.
        idx : (g, s) int array
            The group's supports (sorted).
        blk : (g, s, s) float array
            Their blocks.
        lower : bool
            Add only the entries on and below the diagonal.
        """
        ...

    def gather_group(self, sigma: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """``Sigma[S_f, S_f]`` for every row of ``idx`` (g, s): (g, s, s).

        Parameters
        ----------
        sigma : (n, n) float array
            ``Sigma``.
        idx : (g, s) int array
            The group's supports.

        Returns
        -------
        (g, s, s) float array
            The support blocks, the values ``take`` reads.
        """
        ...

    def vision_blocks(self, G: np.ndarray, start: np.ndarray, no: int, Sinv: np.ndarray) -> np.ndarray:
        """``H^f`` (eq. Hf_mat) of landmarks seen ``no`` times: (g, 3 no, 3 no).

        Parameters
        ----------
        G : (n_obs, 3, 3) float array
            ``w_o P_o`` of each observation.
        start : (g,) int array
            Landmark ``r``'s observations are rows ``start[r] .. start[r] + no - 1`` of ``G``.
        no : int
            The observations of each landmark of the group.
        Sinv : (g, 3, 3) float array
            ``S^-1`` of each landmark.

        Returns
        -------
        (g, 3 no, 3 no) float array
            ``blkdiag(G_o) - C S^-1 C^T``, exactly symmetric.
        """
        ...


class GreedyKernels(Protocol):
    """``netfeat.kernels._greedy``: greedy log det over the packed layout of ``pack_features``."""

    def pack_features(self, ptr: np.ndarray, index: np.ndarray, block_ptr: np.ndarray, block: np.ndarray,
                      weight: np.ndarray, rtol: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Every candidate's log det data in flat arrays: ``(kind, tptr, T, mptr, M)``.

        Parameters
        ----------
        ptr : (m+1,) int array
            Feature ``f``'s support is ``index[ptr[f]:ptr[f+1]]``.
        index : (sum s_f,) int array
            The supports, sorted within each feature.
        block_ptr : (m+1,) int array
            Feature ``f``'s block ``H^f`` is ``block[block_ptr[f]:block_ptr[f+1]]``, row-major.
        block : (sum s_f^2,) float array
            The blocks.
        weight : (m,) float array
            ``p_f``, each block's weight.
        rtol : float
            The bearing-structure test's tolerance, relative to the block's largest entry.

        Returns
        -------
        kind : (m,) int array
            0 (empty support), 1 (bearing structure) or 2 (generic).
        tptr : (m+1,) int array
            Pointers into ``T``.
        T : (sum q_f, 3, 2) float array
            ``T_f`` of each structured feature.
        mptr : (m+1,) int array
            Pointers into ``M``.
        M : float array
            ``Bt_f = T^T B_f T`` (structured) or ``p_f H^f`` (generic), row-major.
        """
        ...

    def gains_of(self, sigma: np.ndarray, cand: np.ndarray, kind: np.ndarray, ptr: np.ndarray, index: np.ndarray,
                 tptr: np.ndarray, T: np.ndarray, mptr: np.ndarray, M: np.ndarray) -> np.ndarray:
        """The log det gains of the positions ``cand``: (len(cand),).

        Parameters
        ----------
        sigma : (n, n) float array
            ``Sigma = H(Phi)^-1``; only its upper triangle is read.
        cand : (c,) int array
            Candidate positions.
        kind : (m,) int array
            Each feature's kind in the packed layout: 0 empty, 1 bearing structure, 2 generic.
        ptr : (m+1,) int array
            Feature ``f``'s support is ``index[ptr[f]:ptr[f+1]]``.
        index : (sum s_f,) int array
            The supports, sorted within each feature.
        tptr : (m+1,) int array
            ``T[tptr[f]:]`` starts ``T_f`` of a structured feature.
        T : (sum q_f, 3, 2) float array
            The tangent bases ``T_o`` of the structured features' observations.
        mptr : (m+1,) int array
            ``M[mptr[f]:]`` starts feature ``f``'s packed block.
        M : float array
            ``Bt_f`` (2q x 2q) of a structured feature, ``p_f H^f`` (s x s) of a generic one, row-major.

        Returns
        -------
        (c,) float array
            ``log det(I + Sigma_SS B_f)`` of each.
        """
        ...

    def refresh_tops(self, sigma: np.ndarray, bound: np.ndarray, stamp: np.ndarray, rnd: int, cand: np.ndarray,
                     kind: np.ndarray, ptr: np.ndarray, index: np.ndarray, tptr: np.ndarray, T: np.ndarray,
                     mptr: np.ndarray, M: np.ndarray) -> tuple[int, int]:
        """Refresh stale tops until the top bound is fresh: ``(top, refreshes)``.

        Parameters
        ----------
        sigma : (n, n) float array
            ``Sigma = H(Phi)^-1``; only its upper triangle is read.
        bound : (c,) float array
            Each candidate's gain bound; updated in place.
        stamp : (c,) int array
            The round each bound was computed in; updated in place.
        rnd : int
            The current round.
        cand : (c,) int array
            The candidates' positions.
        kind : (m,) int array
            Each feature's kind in the packed layout: 0 empty, 1 bearing structure, 2 generic.
        ptr : (m+1,) int array
            Feature ``f``'s support is ``index[ptr[f]:ptr[f+1]]``.
        index : (sum s_f,) int array
            The supports, sorted within each feature.
        tptr : (m+1,) int array
            ``T[tptr[f]:]`` starts ``T_f`` of a structured feature.
        T : (sum q_f, 3, 2) float array
            The tangent bases ``T_o`` of the structured features' observations.
        mptr : (m+1,) int array
            ``M[mptr[f]:]`` starts feature ``f``'s packed block.
        M : float array
            ``Bt_f`` (2q x 2q) of a structured feature, ``p_f H^f`` (s x s) of a generic one, row-major.

        Returns
        -------
        (int, int)
            ``(top, refreshes)``: the index in ``cand`` of the fresh top, and how many gains were recomputed.
        """
        ...

    def commit_factor(self, sigma: np.ndarray, f: int, rtol: float, kind: np.ndarray, ptr: np.ndarray,
                      index: np.ndarray, tptr: np.ndarray, T: np.ndarray, mptr: np.ndarray,
                      M: np.ndarray) -> np.ndarray:
        """``V`` (n, r) of the Woodbury downdate ``Sigma <- Sigma - V V^T`` that adds feature ``f``.

        Parameters
        ----------
        sigma : (n, n) float array
            ``Sigma = H(Phi)^-1``; only its upper triangle is read.
        f : int
            The picked feature's position.
        rtol : float
            The rank cut of ``B_f = C C^T``, relative to its largest eigenvalue (the rounding of exact zeros).
        kind : (m,) int array
            Each feature's kind in the packed layout: 0 empty, 1 bearing structure, 2 generic.
        ptr : (m+1,) int array
            Feature ``f``'s support is ``index[ptr[f]:ptr[f+1]]``.
        index : (sum s_f,) int array
            The supports, sorted within each feature.
        tptr : (m+1,) int array
            ``T[tptr[f]:]`` starts ``T_f`` of a structured feature.
        T : (sum q_f, 3, 2) float array
            The tangent bases ``T_o`` of the structured features' observations.
        mptr : (m+1,) int array
            ``M[mptr[f]:]`` starts feature ``f``'s packed block.
        M : float array
            ``Bt_f`` (2q x 2q) of a structured feature, ``p_f H^f`` (s x s) of a generic one, row-major.

        Returns
        -------
        (n, r) float array
            ``V``, with ``r`` the rank kept (0 columns for an empty support).
        """
        ...


class SchurKernels(Protocol):
    """``netfeat.kernels._schur``: greedy log det of features in factor form."""

    def gains_of(self, sigma: np.ndarray, cand: np.ndarray, optr: np.ndarray, obs_block: np.ndarray, G: np.ndarray,
                 V: np.ndarray, Q: np.ndarray) -> np.ndarray:
        """The gains (len(cand),) of the candidates ``cand``.

        Parameters
        ----------
        sigma : (n, n) float array
            ``Sigma = H(Phi)^-1`` (symmetric).
        cand : (c,) int array
            Candidate positions.
        optr : (m+1,) int array
            Feature ``f``'s observations are rows ``optr[f]:optr[f+1]`` of ``obs_block``, ``G`` and ``V``.
        obs_block : (n_obs,) int array
            The state block ``k_o`` of each observation.
        G : (n_obs, q, d) float array
            ``G_o = F_o / sigma``, each observation's rows on its block.
        V : (n_obs, q, r) float array
            ``V_o = E_o L_f / sigma``, the point's directions.
        Q : (m, r, r) float array
            ``Q_f = I - V_f^T V_f``.

        Returns
        -------
        (c,) float array
            ``log det(I + Sigma_SS H^f)`` of each.
        """
        ...

    def refresh_tops(self, sigma: np.ndarray, bound: np.ndarray, stamp: np.ndarray, rnd: int, cand: np.ndarray,
                     optr: np.ndarray, obs_block: np.ndarray, G: np.ndarray, V: np.ndarray,
                     Q: np.ndarray) -> tuple[int, int]:
        """Refresh stale tops until the top bound is fresh: ``(top, refreshes)``.

        Parameters
        ----------
        sigma : (n, n) float array
            ``Sigma = H(Phi)^-1`` (symmetric).
        bound : (c,) float array
            Each candidate's gain bound; updated in place.
        stamp : (c,) int array
            The round each bound was computed in; updated in place.
        rnd : int
            The current round.
        cand : (c,) int array
            The candidates' positions.
        optr : (m+1,) int array
            Feature ``f``'s observations are rows ``optr[f]:optr[f+1]`` of ``obs_block``, ``G`` and ``V``.
        obs_block : (n_obs,) int array
            The state block ``k_o`` of each observation.
        G : (n_obs, q, d) float array
            ``G_o = F_o / sigma``, each observation's rows on its block.
        V : (n_obs, q, r) float array
            ``V_o = E_o L_f / sigma``, the point's directions.
        Q : (m, r, r) float array
            ``Q_f = I - V_f^T V_f``.

        Returns
        -------
        (int, int)
            ``(top, refreshes)``: the index in ``cand`` of the fresh top, and how many gains were recomputed.
        """
        ...

    def commit(self, sigma: np.ndarray, f: int, optr: np.ndarray, obs_block: np.ndarray, G: np.ndarray, V: np.ndarray,
               Q: np.ndarray) -> bool:
        """``Sigma <- (Sigma^-1 + H^f)^-1`` in place; False when a factor is not positive definite.

        Parameters
        ----------
        sigma : (n, n) float array
            ``Sigma = H(Phi)^-1`` (symmetric).
        f : int
            The picked feature's position.
        optr : (m+1,) int array
            Feature ``f``'s observations are rows ``optr[f]:optr[f+1]`` of ``obs_block``, ``G`` and ``V``.
        obs_block : (n_obs,) int array
            The state block ``k_o`` of each observation.
        G : (n_obs, q, d) float array
            ``G_o = F_o / sigma``, each observation's rows on its block.
        V : (n_obs, q, r) float array
            ``V_o = E_o L_f / sigma``, the point's directions.
        Q : (m, r, r) float array
            ``Q_f = I - V_f^T V_f``.

        Returns
        -------
        bool
            True when updated; False (``Sigma`` unchanged) when ``N`` or ``M`` is not positive definite.
        """
        ...

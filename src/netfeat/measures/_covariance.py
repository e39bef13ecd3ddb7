"""The covariance objectives' shared state: ``Sigma = H(Phi)^-1`` kept by Woodbury downdates (see :mod:`netfeat.measures`)."""

from __future__ import annotations

from typing import cast

import numpy as np
import scipy.linalg
from scipy.linalg import blas

from .._linalg import THREADED_MIN_N, blas_threads, flat_block_index, spd_inverse, subtract_outer
from ..errors import InputError
from ..problem import Problem
from ._greedy_kernels import Structure, add_identity, upper_flat_index

__all__ = ["GREEDY_MAX_N", "COMMIT_RTOL", "CovarianceObjective", "check_greedy_size"]


#: Greedy selectors keep the dense covariance ``Sigma`` (n x n) and downdate it at each pick
#: (``O(n^2 s)`` flops).  Above this n they are refused up front: at n = 12,000 ``Sigma`` alone
#: is 1.15 GB and each pick of a 135-state feature about 4e10 flops (10 to 20 s here), so k = 300
#: picks would take more than an hour; at N = 1,000, M = 10 (n = 33,000) ``Sigma`` is 8.7 GB.
GREEDY_MAX_N = 12_000

#: Eigenvalues of a picked ``B_f`` at most this fraction of its largest are left out of the
#: factor ``B_f = C C^T`` of its Woodbury update: they are the rounding of exact zeros (vision
#: blocks have rank ``2 n_f - 3``), and leaving them out changes ``Sigma`` by about 1e-14
#: relative while keeping the update's rank, and its cost ``n^2 r``, at the true rank.
COMMIT_RTOL = 1e-13


def check_greedy_size(problem: Problem) -> None:
    """Refuse a problem above :data:`GREEDY_MAX_N` states (its dense covariance), with one InputError."""
    if problem.n > GREEDY_MAX_N:
        raise InputError(
            f"Greedy selection keeps a dense {problem.n} x {problem.n} covariance ({8 * problem.n ** 2 / 2 ** 30:.1f} GiB) "
            f"and downdates it at every pick; it is refused above n = {GREEDY_MAX_N} states. "
            "Use --method leverage (or uniform) with --solver sparse or sketch."
        )


class CovarianceObjective:
    """Shared state: the covariance ``Sigma = H(Phi)^-1`` kept up to date by Woodbury updates.

    Candidates are scored per support-size group with one batched call: ``Sigma_SS`` of every
    candidate comes from one ``take`` on flat positions (computed once per group).  Blocks
    with the bearing structure of vision features (``_greedy_kernels.Structure``, found once per group)
    are scored in the ``2 s/3``-dimensional space ``T_f``: with ``St = T^T Sigma_SS T``,
    ``log det(I + Sigma_SS B) = log det(I + St Bt)`` (Sylvester), about a third of the flops
    of the ``s x s`` form, which is kept for other blocks.  Batched kernels run BLAS on one
    thread (:func:`~netfeat._linalg.blas_threads`).
    """

    name = "base"
    submodular = False
    #: Keep only the upper triangle of ``Sigma`` (C order) up to date (below THREADED_MIN_N):
    #: the downdate is one in-place ``syrk`` on that triangle, with no ``n x n`` temporary and
    #: no mirror, and ``Sigma_SS`` is gathered from it (``_greedy_kernels.upper_flat_index``).  Only for
    #: objectives that read ``Sigma`` through support blocks and columns (log det).
    upper_only = False

    def initialize(self, problem: Problem) -> None:
        """Start from ``H = H_tilde``: ``Sigma = H_tilde^-1``, nothing chosen, the candidates grouped by support size.

        Parameters
        ----------
        problem : Problem
            The problem whose candidates the gains are of.

        Raises
        ------
        InputError
            When ``problem.n`` exceeds :data:`GREEDY_MAX_N`.
        NotPositiveDefiniteError
            When the prior is not positive definite.
        """
        check_greedy_size(problem)
        self.problem = problem
        self.sigma = spd_inverse(problem.dense_prior, "prior")
        self._upper = self.upper_only and problem.n < THREADED_MIN_N
        self.chosen: list[int] = []
        fs = problem.features
        self._groups = fs.groups
        # Where each feature sits in the groups (group -1: empty support, gain 0).
        self._group_of = np.full(len(fs), -1, dtype=np.int64)
        self._row_of = np.zeros(len(fs), dtype=np.int64)
        for gi, g in enumerate(self._groups):
            self._group_of[g.positions] = gi
            self._row_of[g.positions] = np.arange(len(g.positions))
        self._flat: list[np.ndarray | None] = [None] * len(self._groups)
        self._struct: list[Structure | None] = [None] * len(self._groups)
        self._version = 0

    def gains(self, candidates: np.ndarray) -> np.ndarray:
        """The measure's improvement for each candidate, scored group by group (higher is better).

        Parameters
        ----------
        candidates : (c,) int array
            Candidate positions.

        Returns
        -------
        (c,) float array
            The gain of adding each of them to the chosen set (0 for an empty support).
        """
        cand = np.asarray(candidates, dtype=np.int64).reshape(-1)
        out = np.zeros(len(cand))
        gid = self._group_of[cand]
        with blas_threads(1):
            if len(cand) == 1:
                if gid[0] >= 0:
                    out[0] = self._score(int(gid[0]), self._row_of[cand])[0]
                return out
            order = np.argsort(gid, kind="stable")
            cuts = np.flatnonzero(np.diff(gid[order])) + 1
            for seg in np.split(order, cuts):
                gi = int(gid[seg[0]]) if len(seg) else -1
                if gi < 0:
                    continue
                rows = self._row_of[cand[seg]]
                size = len(self._groups[gi].positions)
                if len(rows) == size and np.array_equal(np.sort(rows), np.arange(size)):
                    out[seg[np.argsort(rows)]] = self._score(gi, None)
                else:
                    out[seg] = self._score(gi, rows)
        return out

    def _score(self, gi: int, rows: np.ndarray | None) -> np.ndarray:
        """Gains of the group's ``rows`` (all of them, in group order, when None)."""
        g = self._groups[gi]
        flat, st = self._group_state(gi)
        T, Bt = cast(np.ndarray, st.T), cast(np.ndarray, st.Bt)  # None only if no slot >= 0: then unused
        if rows is None and st.all:
            return self._gain_structured(flat, T, Bt)
        if rows is not None and len(rows) == 1:  # one candidate (lazy greedy): views, no copies
            r = int(rows[0])
            k = int(st.slot[r])
            if k >= 0:
                return self._gain_structured(flat[r:r + 1], T[k:k + 1], Bt[k:k + 1])
            return self._gain_batch(flat[r:r + 1], g.block[r:r + 1])
        if rows is None:
            rows = np.arange(len(g.positions))
        slot = st.slot[rows]
        ok = slot >= 0
        out = np.empty(len(rows))
        if np.any(ok):
            out[ok] = self._gain_structured(flat[rows[ok]], T[slot[ok]], Bt[slot[ok]])
        if not np.all(ok):
            out[~ok] = self._gain_batch(flat[rows[~ok]], g.block[rows[~ok]])
        return out

    def _gain_batch(self, flat: np.ndarray, blk: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _gain_structured(self, flat: np.ndarray, T: np.ndarray, Bt: np.ndarray) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def _group_state(self, gi: int) -> tuple[np.ndarray, "Structure"]:
        """Flat positions and bearing structure of group ``gi``, made on first use."""
        flat, struct = self._flat[gi], self._struct[gi]
        if flat is None or struct is None:  # both are set together, on first use
            g = self._groups[gi]
            index = upper_flat_index if self._upper else flat_block_index
            flat = self._flat[gi] = index(g.index, self.problem.n)
            struct = self._struct[gi] = Structure(g.block)
        return flat, struct

    def _factor_of(self, f: int) -> np.ndarray:
        """``C`` (s, r) with ``C C^T = p_f H^f`` but for eigenvalues below :data:`COMMIT_RTOL` of the largest."""
        gi = int(self._group_of[f])
        _, st = self._group_state(gi)
        slot = st.slot[self._row_of[f]]
        with blas_threads(1):
            if slot >= 0:  # B = T Bt T^T: factor the 2s/3 x 2s/3 Bt
                assert st.T is not None and st.Bt is not None  # a slot >= 0 implies T and Bt are set
                w, Q = np.linalg.eigh(st.Bt[slot])
                keep = w > COMMIT_RTOL * max(float(w[-1]), 0.0)
                T = st.T[slot]  # (q, 3, 2)
                q = T.shape[0]
                return (T @ (Q[:, keep] * np.sqrt(w[keep])).reshape(q, 2, -1)).reshape(3 * q, -1)
            w, Q = np.linalg.eigh(self.problem.features.block_of(f))
            keep = w > COMMIT_RTOL * max(float(w[-1]), 0.0)
            return Q[:, keep] * np.sqrt(w[keep])

    def commit(self, f: int) -> None:
        """Add feature ``f``: ``Sigma <- Sigma - V V^T``, ``V = Sigma_:S C L^-T`` (Woodbury, ``B_f = C C^T``).

        Parameters
        ----------
        f : int
            The position of the chosen candidate.
        """
        fs = self.problem.features
        S = fs.support(f)
        n = self.problem.n
        if len(S) and self._group_of[f] >= 0:
            # B = C C^T.  With P = I + C^T Sigma_SS C = L L^T the Woodbury update
            #   Sigma <- Sigma - Sigma_:S (I + B Sigma_SS)^-1 B Sigma_S:
            # is Sigma <- Sigma - V V^T with V = Sigma_:S C L^-T: exactly symmetric.
            C = self._factor_of(f)
            if C.shape[1]:
                with blas_threads(1 if n < THREADED_MIN_N else None):
                    UC = self._columns(S) @ C  # (n, r)
                    P = add_identity((C.T @ UC[S])[None])[0]
                    with blas_threads(1):
                        L = np.linalg.cholesky(0.5 * (P + P.T))
                        V = scipy.linalg.solve_triangular(L, UC.T, lower=True, check_finite=False)
                    self._downdate(np.ascontiguousarray(V.T))
        self.chosen.append(int(f))
        self._version += 1

    def _columns(self, S: np.ndarray) -> np.ndarray:
        """``Sigma[:, S]`` as an F-ordered (n, s) array, the layout numpy's ``sigma[:, S]`` has (and hence
        the same products), from the upper triangle when only it is kept."""
        if not self._upper:
            return self.sigma[:, S]
        # Column S_a holds Sigma[i, S_a] for i <= S_a (upper) and Sigma[S_a, i] below.
        rows = self.sigma[S]  # (s, n): valid right of the diagonal
        above = np.arange(self.sigma.shape[0])[None, :] <= S[:, None]
        return np.where(above, self.sigma[:, S].T, rows).T

    def _downdate(self, V: np.ndarray) -> None:
        """``Sigma <- Sigma - V V^T``, in place (exactly symmetric at n < THREADED_MIN_N).

        With :attr:`upper_only` (below THREADED_MIN_N) one BLAS ``syrk`` updates the upper
        triangle in place: the same call, hence the same numbers, as numpy's ``V @ V.T``, whose
        upper triangle it mirrors.
        """
        if self._upper:
            out = blas.dsyrk(-1.0, V.T, beta=1.0, c=self.sigma.T, lower=1, trans=1, overwrite_c=1)
            if not np.shares_memory(out, self.sigma):  # pragma: no cover - scipy copied c: write back
                self.sigma[...] = out.T
            return
        subtract_outer(self.sigma, V)

"""Performance measures (Table I) and their low-rank gain oracles for greedy selection.

The paper's measures are monotonically decreasing maps of the information
matrix ``H`` (lower is better):

* variance of the error ``rho_v = Tr(H^-1)``                 -> :func:`trace_inverse`
* differential entropy ``rho_e = -log det H``                -> :func:`logdet` returns ``log det H``
* spectral variance ``rho_lambda = lambda_max(H^-1) = 1/lambda_min(H)`` -> :func:`spectral`

Table I prints ``lambda_min(H^-1)`` for the spectral measure; that is not decreasing in
``H`` as Theorem 1 requires and the covariance-ratio figure uses the spectral norm of the
covariance, so we implement ``lambda_max(H^-1)`` (PAPER-NOTES 4).

Objectives
----------
An *objective* is the greedy side of a measure, with a three-method contract
(:class:`Objective`): ``initialize(problem)``, ``gains(candidates)`` (the improvement
each candidate would bring now, higher is better) and ``commit(f)``.  All three
implementations keep the covariance ``Sigma = H(Phi)^-1`` and update it with the
Woodbury identity after each pick,

    Sigma <- Sigma - Sigma[:, S] (I + B Sigma[S, S])^-1 B Sigma[S, :],

so that evaluating a candidate costs work on its ``s x s`` support only:

* log det:  ``gain_f = log det(I + Sigma_SS B_f)``  (matrix determinant lemma)
* trace:    ``gain_f = Tr((I + B_f Sigma_SS)^-1 B_f (Sigma^2)_SS)``  (Woodbury)
* spectral: ``gain_f = lambda_max(Sigma) - lambda_max(Sigma - Z K Z^T)`` in the eigenbasis of
  ``Sigma`` (``Z`` is n x s), found with a Lanczos solver whose products cost O(n s).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
import scipy.linalg
import scipy.sparse.linalg as spla

from ._linalg import THREADED_MIN_N, blas_threads, flat_block_index, spd_inverse, spd_logdet
from .errors import InputError
from .problem import Problem

__all__ = [
    "logdet",
    "trace_inverse",
    "spectral",
    "all_measures",
    "Objective",
    "LogDetObjective",
    "TraceInverseObjective",
    "SpectralObjective",
    "MEASURES",
    "get_objective",
]


def logdet(information: np.ndarray) -> float:
    """``log det H`` (higher is better; the paper's entropy measure is its negative)."""
    return spd_logdet(np.asarray(information, dtype=float))


def trace_inverse(information: np.ndarray) -> float:
    """``Tr(H^-1)``, the total error variance (lower is better)."""
    return float(np.trace(spd_inverse(np.asarray(information, dtype=float))))


def _lambda_min(H: np.ndarray) -> float:
    return float(scipy.linalg.eigh(H, eigvals_only=True, subset_by_index=[0, 0], check_finite=False)[0])


def spectral(information: np.ndarray) -> float:
    """``lambda_max(H^-1) = 1 / lambda_min(H)``, the spectral norm of the covariance (lower is better)."""
    lam = _lambda_min(np.asarray(information, dtype=float))
    if lam <= 0:
        raise InputError("The information matrix is not positive definite; its spectral measure is undefined.")
    return 1.0 / lam


def all_measures(information: np.ndarray) -> dict[str, float]:
    """The three measures as ``{"logdet", "trace_inverse", "spectral"}``."""
    H = np.asarray(information, dtype=float)
    return {"logdet": logdet(H), "trace_inverse": trace_inverse(H), "spectral": spectral(H)}


@runtime_checkable
class Objective(Protocol):
    """Greedy contract between a measure and a selector (see module docstring)."""

    name: str

    def initialize(self, problem: Problem) -> None:
        """Start from ``H = H_tilde`` (no feature chosen)."""

    def gains(self, candidates: np.ndarray) -> np.ndarray:
        """Improvement of the measure for each candidate position (higher is better)."""

    def commit(self, f: int) -> None:
        """Add feature ``f`` to the chosen set."""


#: Eigenvalues of ``B_f`` at most this fraction of its largest are dropped from the factor
#: ``B_f = C_f C_f^T`` used to score a group.  Vision blocks have rank ``2 n_f - 3`` of
#: ``3 n_f`` (PAPER-NOTES 8); their null eigenvalues come out at 1e-16 to 1e-11 of the largest.
#: Dropping eigenvalues below 1e-12 moves a gain by at most ``1e-12 lambda_max(B_f) ||Sigma_SS||``.
RANK_RTOL = 1e-12


def _psd_factor(block: np.ndarray, rtol: float = RANK_RTOL) -> np.ndarray:
    """``C`` (g, s, r) with ``C C^T = block`` (g, s, s) but for eigenvalues ``<= rtol lambda_max``.

    ``r`` is the largest numerical rank in the stack; lower-rank blocks get zero columns.
    """
    w, V = np.linalg.eigh(block)  # ascending
    keep = w > rtol * np.maximum(w[:, -1:], 0.0)
    r = max(1, int(keep.sum(axis=1).max()))
    w_r = np.where(keep[:, -r:], w[:, -r:], 0.0)
    return V[:, :, -r:] * np.sqrt(w_r)[:, None, :]


def _add_identity(A: np.ndarray) -> np.ndarray:
    """``A + I`` in place for a stack of square matrices (g, r, r)."""
    d = np.arange(A.shape[-1])
    A[:, d, d] += 1.0
    return A


class _CovarianceObjective:
    """Shared state: the covariance ``Sigma = H(Phi)^-1`` kept up to date by Woodbury updates.

    Candidates are scored per support-size group with one batched call: ``Sigma_SS`` of every
    candidate comes from one ``take`` on flat positions (computed once per group).  A group
    that is scored in full more than :attr:`FACTOR_AFTER` times (plain greedy scores every
    remaining candidate at every step) gets its blocks factored once, ``B_f = C_f C_f^T``
    (:func:`_psd_factor`), so that each later score works in the rank ``r < s`` of ``B_f``
    with a Cholesky factorisation of a symmetric positive definite ``r x r`` matrix instead of
    an LU factorisation of ``s x s``.  Batched kernels run BLAS on one thread
    (:func:`~netfeat._linalg.blas_threads`).
    """

    name = "base"
    submodular = False
    #: Full scorings of a group before its blocks are factored.  The eigendecompositions cost
    #: about as much as five full scorings, and save about 40% of each later one; lazy greedy
    #: scores every group in full only once and never pays for them.
    FACTOR_AFTER = 1

    def initialize(self, problem: Problem) -> None:
        self.problem = problem
        self.sigma = spd_inverse(problem.prior, "prior")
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
        self._factor: list[np.ndarray | None] = [None] * len(self._groups)
        self._full_scorings = [0] * len(self._groups)
        self._version = 0

    def gains(self, candidates: np.ndarray) -> np.ndarray:
        cand = np.asarray(candidates, dtype=np.int64).reshape(-1)
        out = np.zeros(len(cand))
        gid = self._group_of[cand]
        with blas_threads(1):
            if len(cand) == 1:
                if gid[0] >= 0:
                    out[0] = self._score(int(gid[0]), self._row_of[cand], full=False)[0]
                return out
            order = np.argsort(gid, kind="stable")
            cuts = np.flatnonzero(np.diff(gid[order])) + 1
            for seg in np.split(order, cuts):
                gi = int(gid[seg[0]]) if len(seg) else -1
                if gi < 0:
                    continue
                rows = self._row_of[cand[seg]]
                size = len(self._groups[gi].positions)
                full = len(rows) == size and np.array_equal(np.sort(rows), np.arange(size))
                if full:
                    out[seg[np.argsort(rows)]] = self._score(gi, None, full=True)
                else:
                    out[seg] = self._score(gi, rows, full=False)
        return out

    def _score(self, gi: int, rows: np.ndarray | None, full: bool) -> np.ndarray:
        """Gains of the group's rows (all of them, in group order, when ``full``)."""
        g = self._groups[gi]
        if full:
            self._full_scorings[gi] += 1
            if self._flat[gi] is None:
                self._flat[gi] = flat_block_index(g.index, self.problem.n)
            if self._factor[gi] is None and self._full_scorings[gi] > self.FACTOR_AFTER:
                self._factor[gi] = _psd_factor(g.block)
            flat, blk, fac = self._flat[gi], g.block, self._factor[gi]
        else:
            flat = self._flat[gi][rows] if self._flat[gi] is not None else flat_block_index(g.index[rows], self.problem.n)
            blk = g.block[rows]
            fac = None if self._factor[gi] is None else self._factor[gi][rows]
        return self._gain_batch(flat, blk, fac)

    def _gain_batch(self, flat: np.ndarray, blk: np.ndarray, fac: np.ndarray | None) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def commit(self, f: int) -> None:
        fs = self.problem.features
        S = fs.support(f)
        n = self.problem.n
        if len(S):
            # B = C C^T (exact: only eigenvalues <= 0, i.e. rounding, are dropped).  With
            # P = I + C^T Sigma_SS C = L L^T the Woodbury update
            #   Sigma <- Sigma - Sigma_:S (I + B Sigma_SS)^-1 B Sigma_S:
            # is Sigma <- Sigma - V V^T with V = Sigma_:S C L^-T: exactly symmetric.
            with blas_threads(1):
                w, Q = np.linalg.eigh(fs.block_of(f))
            pos = w > 0
            if np.any(pos):
                with blas_threads(1 if n < THREADED_MIN_N else None):
                    C = Q[:, pos] * np.sqrt(w[pos])
                    UC = self.sigma[:, S] @ C  # (n, r)
                    P = _add_identity((C.T @ UC[S])[None])[0]
                    with blas_threads(1):
                        L = np.linalg.cholesky(0.5 * (P + P.T))
                        V = scipy.linalg.solve_triangular(L, UC.T, lower=True, check_finite=False)
                    self._downdate(np.ascontiguousarray(V.T))
        self.chosen.append(int(f))
        self._version += 1

    def _downdate(self, V: np.ndarray) -> None:
        """``Sigma <- Sigma - V V^T``."""
        self.sigma -= V @ V.T  # numpy computes V V^T by syrk: exactly symmetric


class LogDetObjective(_CovarianceObjective):
    """``log det H(Phi)``: gain ``log det(I + Sigma_SS B_f)`` (matrix determinant lemma); submodular.

    With a factor ``B_f = C_f C_f^T`` the gain is ``log det(I_r + C_f^T Sigma_SS C_f)``
    (Sylvester's determinant identity), by Cholesky.
    """

    name = "logdet"
    submodular = True

    def _gain_batch(self, flat, blk, fac):
        sig_SS = self.sigma.reshape(-1).take(flat)
        if fac is not None:
            P = _add_identity(np.swapaxes(fac, 1, 2) @ (sig_SS @ fac))
            L = np.linalg.cholesky(P)
            return 2.0 * np.log(np.diagonal(L, axis1=1, axis2=2)).sum(axis=1)
        sign, ld = np.linalg.slogdet(_add_identity(sig_SS @ blk))
        return ld

    def value(self) -> float:
        return logdet(self.problem.information(self.chosen))


class TraceInverseObjective(_CovarianceObjective):
    """``Tr(H(Phi)^-1)``: gain ``Tr((I + B Sigma_SS)^-1 B (Sigma^2)_SS)`` (Woodbury).

    ``Sigma^2`` is kept up to date by the same low-rank downdate as ``Sigma`` (three
    ``n x n x r`` products per pick instead of one ``n^3`` product).  With a factor the gain is
    ``Tr((I_r + C^T Sigma_SS C)^-1 C^T (Sigma^2)_SS C)`` (push-through identity).
    """

    name = "trace"

    def initialize(self, problem: Problem) -> None:
        super().initialize(problem)
        n = problem.n
        with blas_threads(1 if n < THREADED_MIN_N else None):
            self._sigma2 = self.sigma @ self.sigma.T  # Sigma^2 (Sigma is symmetric), by syrk

    def _downdate(self, V: np.ndarray) -> None:
        # (Sigma - V V^T)^2 = Sigma^2 - Y V^T - V Y^T  with  Y = Sigma V - V (V^T V) / 2.
        Y = self.sigma @ V - 0.5 * V @ (V.T @ V)
        self._sigma2 -= np.hstack([Y, V]) @ np.hstack([V, Y]).T
        super()._downdate(V)

    def _gain_batch(self, flat, blk, fac):
        sig_SS = self.sigma.reshape(-1).take(flat)
        sig2_SS = self._sigma2.reshape(-1).take(flat)
        if fac is not None:
            fac_T = np.swapaxes(fac, 1, 2)
            P = _add_identity(fac_T @ (sig_SS @ fac))
            Y = fac_T @ (sig2_SS @ fac)
            return np.trace(np.linalg.solve(P, Y), axis1=1, axis2=2)
        K = np.linalg.solve(_add_identity(blk @ sig_SS), blk)
        return np.einsum("gab,gba->g", K, sig2_SS)

    def value(self) -> float:
        return trace_inverse(self.problem.information(self.chosen))


class SpectralObjective(_CovarianceObjective):
    """``lambda_max(H(Phi)^-1)``: gain = decrease of the covariance's largest eigenvalue.

    One dense eigendecomposition ``Sigma = Q diag(e) Q^T`` per greedy step; for each
    candidate the new largest eigenvalue of ``diag(e) - Z K Z^T`` (``Z = diag(e) Q[S]^T``,
    n x s) comes from ARPACK's Lanczos iteration started at the current top eigenvector,
    with products that cost O(n s).  Converged to ``ARPACK_TOL`` relative.
    """

    name = "spectral"
    #: Relative accuracy asked of ARPACK (eigsh ``tol``); far below the greedy tie tolerance.
    ARPACK_TOL = 1e-13

    def initialize(self, problem: Problem) -> None:
        super().initialize(problem)
        self._eig_version = -1

    def _score(self, gi, rows, full):
        g = self._groups[gi]
        sel = slice(None) if full else rows
        return self._gain_batch(g.index[sel], g.block[sel])

    def _refresh(self):
        if self._eig_version != self._version:
            e, Q = np.linalg.eigh(self.sigma)
            self._e, self._Q = e[::-1].copy(), Q[:, ::-1].copy()
            self._eig_version = self._version

    def _gain_batch(self, idx, blk):
        self._refresh()
        e, Q = self._e, self._Q
        n = len(e)
        out = np.empty(len(idx))
        v0 = np.zeros(n)
        v0[0] = 1.0
        for r in range(len(idx)):
            S, B = idx[r], blk[r]
            K = np.linalg.solve(np.eye(len(S)) + B @ self.sigma[np.ix_(S, S)], B)
            K = 0.5 * (K + K.T)
            Z = e[:, None] * Q[S].T  # (n, s) = Q^T Sigma[:, S]
            if n <= 64:
                M = np.diag(e) - Z @ K @ Z.T
                top = float(np.linalg.eigvalsh(M)[-1])
            else:
                op = spla.LinearOperator((n, n), matvec=lambda x, Z=Z, K=K: e * x - Z @ (K @ (Z.T @ x)), dtype=float)
                top = float(spla.eigsh(op, k=1, which="LA", v0=v0 + 1e-3, tol=self.ARPACK_TOL, return_eigenvectors=False)[0])
            out[r] = e[0] - top
        return out

    def value(self) -> float:
        return spectral(self.problem.information(self.chosen))


#: Measure name -> objective class; the CLI's ``--measure`` choices.
MEASURES: dict[str, type[_CovarianceObjective]] = {
    "logdet": LogDetObjective,
    "trace": TraceInverseObjective,
    "spectral": SpectralObjective,
}


def get_objective(measure: "str | Objective") -> Objective:
    """An objective instance from a name in :data:`MEASURES` or an object following :class:`Objective`."""
    if isinstance(measure, str):
        try:
            return MEASURES[measure]()
        except KeyError:
            raise InputError(
                f"Unknown measure '{measure}'; choose one of: {', '.join(MEASURES)}."
            ) from None
    if isinstance(measure, Objective):
        return measure
    raise InputError(f"measure must be a name ({', '.join(MEASURES)}) or an Objective; got {type(measure).__name__}.")

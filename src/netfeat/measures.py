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

from ._linalg import gather_blocks, spd_inverse, spd_logdet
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


class _CovarianceObjective:
    """Shared state: the covariance ``Sigma = H(Phi)^-1`` kept up to date by Woodbury updates."""

    name = "base"
    submodular = False

    def initialize(self, problem: Problem) -> None:
        self.problem = problem
        self.sigma = spd_inverse(problem.prior, "prior")
        self.chosen: list[int] = []
        fs = problem.features
        # Where each feature sits in the groups, for batched evaluation of any candidate subset.
        self._group_of = np.empty(len(fs), dtype=np.int64)
        self._row_of = np.empty(len(fs), dtype=np.int64)
        for gi, g in enumerate(fs.groups):
            self._group_of[g.positions] = gi
            self._row_of[g.positions] = np.arange(len(g.positions))
        sizes = fs.sizes
        self._empty = sizes == 0
        self._version = 0

    def _batches(self, candidates: np.ndarray):
        """Yield ``(where, index (g, s), block (g, s, s))`` for the candidates, grouped by size."""
        groups = self.problem.features.groups
        cand = np.asarray(candidates, dtype=np.int64)
        live = ~self._empty[cand]
        gid = self._group_of[cand]
        for gi in np.unique(gid[live]):
            where = np.flatnonzero(live & (gid == gi))
            rows = self._row_of[cand[where]]
            g = groups[gi]
            yield where, g.index[rows], g.block[rows]

    def gains(self, candidates: np.ndarray) -> np.ndarray:
        cand = np.asarray(candidates, dtype=np.int64)
        out = np.zeros(len(cand))
        for where, idx, blk in self._batches(cand):
            out[where] = self._gain_batch(idx, blk)
        return out

    def _gain_batch(self, idx: np.ndarray, blk: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def commit(self, f: int) -> None:
        fs = self.problem.features
        S = fs.support(f)
        if len(S):
            B = fs.block_of(f)
            sig_S = self.sigma[:, S]  # (n, s)
            # (I + B Sigma_SS)^-1 B is symmetric: (B^-1 + Sigma_SS)^-1 when B is invertible.
            K = np.linalg.solve(np.eye(len(S)) + B @ sig_S[S], B)
            K = 0.5 * (K + K.T)
            self.sigma -= sig_S @ K @ sig_S.T
            self.sigma = 0.5 * (self.sigma + self.sigma.T)
        self.chosen.append(int(f))
        self._version += 1


class LogDetObjective(_CovarianceObjective):
    """``log det H(Phi)``: gain ``log det(I + Sigma_SS B_f)`` (matrix determinant lemma); submodular."""

    name = "logdet"
    submodular = True

    def _gain_batch(self, idx, blk):
        s = idx.shape[1]
        M = np.eye(s) + gather_blocks(self.sigma, idx) @ blk
        sign, ld = np.linalg.slogdet(M)
        return ld

    def value(self) -> float:
        return logdet(self.problem.information(self.chosen))


class TraceInverseObjective(_CovarianceObjective):
    """``Tr(H(Phi)^-1)``: gain ``Tr((I + B Sigma_SS)^-1 B (Sigma^2)_SS)`` (Woodbury)."""

    name = "trace"

    def initialize(self, problem: Problem) -> None:
        super().initialize(problem)
        self._sigma2 = None
        self._sigma2_version = -1

    def _gain_batch(self, idx, blk):
        if self._sigma2_version != self._version:
            self._sigma2 = self.sigma @ self.sigma
            self._sigma2_version = self._version
        s = idx.shape[1]
        K = np.linalg.solve(np.eye(s) + blk @ gather_blocks(self.sigma, idx), blk)
        return np.einsum("gab,gba->g", K, gather_blocks(self._sigma2, idx))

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

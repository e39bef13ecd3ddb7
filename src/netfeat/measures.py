"""Performance measures (Table I) and their low-rank gain oracles for greedy selection.

The paper's measures are monotonically decreasing maps of the information
matrix ``H`` (lower is better):

* variance of the error ``rho_v = Tr(H^-1)``                 -> :func:`trace_inverse`
* differential entropy ``rho_e = -log det H``                -> :func:`logdet` returns ``log det H``
* spectral variance ``rho_lambda = lambda_max(H^-1) = 1/lambda_min(H)`` -> :func:`spectral`

Table I prints ``lambda_min(H^-1)`` for the spectral measure; that is not decreasing in
``H`` as Theorem 1 requires and the covariance-ratio figure uses the spectral norm of the
covariance, so we implement ``lambda_max(H^-1)`` (docs/paper-notes.md, note 4).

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

from typing import Protocol, cast, runtime_checkable

import numpy as np
import scipy.linalg
from scipy.linalg import blas
import scipy.sparse.linalg as spla

from ._linalg import THREADED_MIN_N, blas_threads, flat_block_index, spd_inverse, subtract_outer
from ._greedy_kernels import Packed, _add_identity, _project, slogdet_stack, _Structure, _upper_flat_index
from ._measure_values import all_measures, logdet, spectral, trace_inverse  # re-exported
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
    "GREEDY_MAX_N",
    "get_objective",
]


#: Greedy selectors keep the dense covariance ``Sigma`` (n x n) and downdate it at each pick
#: (``O(n^2 s)`` flops).  Above this n they are refused up front: at n = 12,000 ``Sigma`` alone
#: is 1.15 GB and each pick of a 135-state feature about 4e10 flops (10 to 20 s here), so k = 300
#: picks would take more than an hour; at N = 1,000, M = 10 (n = 33,000) ``Sigma`` is 8.7 GB.
GREEDY_MAX_N = 12_000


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


#: Eigenvalues of a picked ``B_f`` at most this fraction of its largest are left out of the
#: factor ``B_f = C C^T`` of its Woodbury update: they are the rounding of exact zeros (vision
#: blocks have rank ``2 n_f - 3``), and leaving them out changes ``Sigma`` by about 1e-14
#: relative while keeping the update's rank, and its cost ``n^2 r``, at the true rank.
COMMIT_RTOL = 1e-13


class _CovarianceObjective:
    """Shared state: the covariance ``Sigma = H(Phi)^-1`` kept up to date by Woodbury updates.

    Candidates are scored per support-size group with one batched call: ``Sigma_SS`` of every
    candidate comes from one ``take`` on flat positions (computed once per group).  Blocks
    with the bearing structure of vision features (:class:`_Structure`, found once per group)
    are scored in the ``2 s/3``-dimensional space ``T_f``: with ``St = T^T Sigma_SS T``,
    ``log det(I + Sigma_SS B) = log det(I + St Bt)`` (Sylvester), about a third of the flops
    of the ``s x s`` form, which is kept for other blocks.  Batched kernels run BLAS on one
    thread (:func:`~netfeat._linalg.blas_threads`).
    """

    name = "base"
    submodular = False
    #: Keep only the upper triangle of ``Sigma`` (C order) up to date (below THREADED_MIN_N):
    #: the downdate is one in-place ``syrk`` on that triangle, with no ``n x n`` temporary and
    #: no mirror, and ``Sigma_SS`` is gathered from it (:func:`_upper_flat_index`).  Only for
    #: objectives that read ``Sigma`` through support blocks and columns (log det).
    upper_only = False

    def initialize(self, problem: Problem) -> None:
        if problem.n > GREEDY_MAX_N:
            raise InputError(
                f"Greedy selection keeps a dense {problem.n} x {problem.n} covariance ({8 * problem.n ** 2 / 2 ** 30:.1f} GiB) "
                f"and downdates it at every pick; it is refused above n = {GREEDY_MAX_N} states. "
                "Use --method leverage (or uniform) with --solver sparse or sketch."
            )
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
        self._struct: list[_Structure | None] = [None] * len(self._groups)
        self._version = 0

    def gains(self, candidates: np.ndarray) -> np.ndarray:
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

    def _group_state(self, gi: int) -> tuple[np.ndarray, "_Structure"]:
        """Flat positions and bearing structure of group ``gi``, made on first use."""
        flat, struct = self._flat[gi], self._struct[gi]
        if flat is None or struct is None:  # both are set together, on first use
            g = self._groups[gi]
            index = _upper_flat_index if self._upper else flat_block_index
            flat = self._flat[gi] = index(g.index, self.problem.n)
            struct = self._struct[gi] = _Structure(g.block)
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
                    P = _add_identity((C.T @ UC[S])[None])[0]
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


class LogDetObjective(_CovarianceObjective):
    """``log det H(Phi)``: gain ``log det(I + Sigma_SS B_f)`` (matrix determinant lemma); submodular.

    With the bearing structure ``B_f = T Bt T^T`` the gain is ``log det(I + St Bt)``,
    ``St = T^T Sigma_SS T`` (Sylvester's determinant identity).
    """

    name = "logdet"
    submodular = True
    upper_only = True

    def initialize(self, problem: Problem) -> None:
        super().initialize(problem)
        self._one: dict[int, tuple] = {}  # position -> views of gain_of, made on first use
        self._packed: Packed | None = None  # the compiled kernel's layout, made on first use

    def refresh_tops(self, bound: np.ndarray, stamp: np.ndarray, rnd: int, cand: np.ndarray) -> tuple[int, int] | None:
        """Lazy greedy's refreshes of stale tops in the compiled kernel: ``(top, refreshes)``, or
        None on the numpy path (:mod:`netfeat.kernels`); gains equal :meth:`gain_of`'s to ~1e-15."""
        from .kernels import numba_kernels
        kern = numba_kernels()
        if kern is None:
            return None
        if self._packed is None:
            self._packed = Packed(self.problem.features, self._groups,
                                  [self._group_state(gi)[1] for gi in range(len(self._groups))])
        with blas_threads(1):  # the kernel's products call BLAS: one thread, as gains() runs
            top, evals = kern.refresh_tops(self.sigma, bound, stamp, rnd, cand, *self._packed.arrays())
        return int(top), int(evals)

    def _gain_batch(self, flat, blk):
        sign, ld = np.linalg.slogdet(_add_identity(self.sigma.reshape(-1).take(flat) @ blk))
        return ld

    def _gain_structured(self, flat, T, Bt):
        St = _project(self.sigma.reshape(-1).take(flat), T)
        sign, ld = np.linalg.slogdet(_add_identity(St @ Bt))
        return ld

    def gain_of(self, f: int) -> float:
        """``gains([f])[0]`` (bitwise) with fewer numpy calls: lazy greedy's refresh of one candidate.

        Call it with BLAS on one thread (inside :func:`~netfeat._linalg.blas_threads`), as
        ``gains`` runs.  The views ``(flat, T^T, T, Bt)`` of ``f`` are kept after first
        use, and the steps of :meth:`_gain_structured` (the projection of :func:`_project`,
        ``+ I``, slogdet) run on them with the same operands and strides, hence the same numbers.
        """
        v = self._one.get(f)
        if v is None:
            v = self._one[f] = self._views(f)
        if not v:  # empty support
            return 0.0
        if len(v) == 2:  # no bearing structure: the s x s form
            return float(self._gain_batch(*v)[0])
        flat, Tsw, T, Bt = v
        q = T.shape[1]
        X = self.sigma.reshape(-1).take(flat).reshape(1, q, 3, 3 * q)
        Y = np.matmul(Tsw, X).reshape(1, 2 * q, q, 3).transpose(0, 2, 1, 3)
        A = np.matmul(Y, T).transpose(0, 2, 1, 3).reshape(1, 2 * q, 2 * q) @ Bt  # St Bt
        A.reshape(-1)[:: 2 * q + 1] += 1.0
        return float(slogdet_stack(A)[1][0])

    def _views(self, f: int) -> tuple:
        gi = int(self._group_of[f])
        if gi < 0:
            return ()
        r = int(self._row_of[f])
        flat, st = self._group_state(gi)
        k = int(st.slot[r])
        if k < 0:
            return flat[r:r + 1], self._groups[gi].block[r:r + 1]
        T = cast(np.ndarray, st.T)[k:k + 1]
        return flat[r:r + 1], np.swapaxes(T, 2, 3), T, cast(np.ndarray, st.Bt)[k:k + 1]

    def value(self) -> float:
        return logdet(self.problem.information(self.chosen))


class TraceInverseObjective(_CovarianceObjective):
    """``Tr(H(Phi)^-1)``: gain ``Tr((I + B Sigma_SS)^-1 B (Sigma^2)_SS)`` (Woodbury).

    ``Sigma^2`` is kept up to date by the same low-rank downdate as ``Sigma`` (three
    ``n x n x r`` products per pick instead of one ``n^3`` product).  With the bearing
    structure the gain is ``Tr((I + Bt St)^-1 Bt St2)``, ``St2 = T^T (Sigma^2)_SS T``
    (push-through identity).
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
        subtract_outer(self._sigma2, np.hstack([Y, V]), np.hstack([V, Y]))
        super()._downdate(V)

    def _gain_batch(self, flat, blk):
        sig_SS = self.sigma.reshape(-1).take(flat)
        sig2_SS = self._sigma2.reshape(-1).take(flat)
        K = np.linalg.solve(_add_identity(blk @ sig_SS), blk)
        return np.einsum("gab,gba->g", K, sig2_SS)

    def _gain_structured(self, flat, T, Bt):
        St = _project(self.sigma.reshape(-1).take(flat), T)
        St2 = _project(self._sigma2.reshape(-1).take(flat), T)
        K = np.linalg.solve(_add_identity(Bt @ St), Bt)
        return np.einsum("gab,gba->g", K, St2)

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

    def _score(self, gi, rows):
        g = self._groups[gi]
        sel = slice(None) if rows is None else rows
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

"""The three greedy objectives of Table I's measures: log det, trace of the inverse, spectral (see :mod:`netfeat.measures`)."""

from __future__ import annotations

from typing import cast

import numpy as np
import scipy.sparse.linalg as spla

from .._linalg import THREADED_MIN_N, blas_threads, subtract_outer
from ..problem import Problem
from ._covariance import COMMIT_RTOL, CovarianceObjective, check_greedy_size
from ._greedy_kernels import Packed, add_identity, project, slogdet_stack
from ._measure_values import logdet, spectral, trace_inverse
from ._schur import FormLogDet, on_form

__all__ = ["LogDetObjective", "TraceInverseObjective", "SpectralObjective"]


class LogDetObjective(CovarianceObjective):
    """``log det H(Phi)``: gain ``log det(I + Sigma_SS B_f)`` (matrix determinant lemma); submodular.

    With the bearing structure ``B_f = T Bt T^T`` the gain is ``log det(I + St Bt)``,
    ``St = T^T Sigma_SS T`` (Sylvester's determinant identity).

    On the compiled backend (:mod:`netfeat.kernels`, as chosen when :meth:`initialize` runs)
    the gains, lazy greedy's refreshes and the pick's downdate factor run in its kernels from
    one packed layout of every candidate; they equal the numpy path's to about 1e-15 relative.

    Features in factor form (``FeatureSet.form`` with its observation factors, as a
    stream's frame holds them) are scored and committed on the form itself
    (``netfeat.measures._schur.FormLogDet``): no block is built, and the gains work in the
    ``q n_f`` observation rows instead of the ``d n_f`` states; the same numbers to rounding.
    """

    name = "logdet"
    submodular = True
    upper_only = True

    def initialize(self, problem: Problem) -> None:
        """Start from ``H = H_tilde``: ``Sigma = H_tilde^-1``, or the factor form's own state.

        The backend (compiled kernels or numpy, :mod:`netfeat.kernels`) is chosen here.

        Parameters
        ----------
        problem : Problem
            The problem whose candidates the gains are of; its dense prior is inverted to
            ``Sigma``, so above :data:`~netfeat.measures.GREEDY_MAX_N` states it is refused.

        Raises
        ------
        InputError
            When ``problem.n`` exceeds :data:`~netfeat.measures.GREEDY_MAX_N`.
        """
        from ..kernels import greedy_kernels, schur_kernels

        self._form: FormLogDet | None = None
        if on_form(problem):  # the factor form: Sigma and the gains without blocks
            check_greedy_size(problem)
            with blas_threads(1):
                self._form = FormLogDet(problem, schur_kernels())
            self.problem, self.sigma, self.chosen, self._version = problem, self._form.sigma, [], 0
            return
        super().initialize(problem)
        self._one: dict[int, tuple] = {}  # position -> views of gain_of, made on first use
        self._kern = greedy_kernels()  # the compiled kernels, or None (the numpy path)
        self._packed: Packed | None = None  # their layout, made on first use

    def _layout(self) -> tuple:
        if self._packed is None:
            assert self._kern is not None  # the packed layout serves the compiled kernels only
            self._packed = Packed(self._kern, self.problem.features)
        return self._packed.arrays()

    def gains(self, candidates: np.ndarray) -> np.ndarray:
        """Log det gain ``log det(I + Sigma_SS B_f)`` of each candidate (the matrix determinant lemma).

        Parameters
        ----------
        candidates : (c,) int array
            Candidate positions.

        Returns
        -------
        (c,) float array
            ``log det H(Phi + f) - log det H(Phi)`` for each (0 for an empty support).
        """
        if self._form is not None:
            with blas_threads(1):
                return self._form.gains(candidates)
        if self._kern is None:
            return super().gains(candidates)
        cand = np.ascontiguousarray(candidates, dtype=np.int64).reshape(-1)
        with blas_threads(1):  # the kernel's products call BLAS: one thread, as the numpy path's batches
            return self._kern.gains_of(self.sigma, cand, *self._layout())

    def refresh_tops(self, bound: np.ndarray, stamp: np.ndarray, rnd: int, cand: np.ndarray) -> tuple[int, int] | None:
        """Lazy greedy's refreshes of stale tops in the compiled kernel: ``(top, refreshes)``, or
        None on the numpy path (:mod:`netfeat.kernels`); gains equal :meth:`gain_of`'s to ~1e-15.

        While the first maximum of ``bound`` was computed in an earlier round (``stamp != rnd``)
        its gain is recomputed and stamped; ``bound`` and ``stamp`` are updated in place.

        Parameters
        ----------
        bound : (c,) float array
            The gain bound of each candidate of ``cand`` (its gain when last computed).
        stamp : (c,) int array
            The round each bound was computed in.
        rnd : int
            The current round (the number of picks so far in this pool).
        cand : (c,) int array
            The candidates' positions.

        Returns
        -------
        (int, int) or None
            ``(top, refreshes)``: the index in ``cand`` of the fresh top and how many gains were
            recomputed; None on the numpy path (the selector refreshes itself).
        """
        if self._form is not None:
            return self._form.refresh_tops(bound, stamp, rnd, cand)
        if self._kern is None:
            return None
        with blas_threads(1):
            top, evals = self._kern.refresh_tops(self.sigma, bound, stamp, rnd, cand, *self._layout())
        return int(top), int(evals)

    def commit(self, f: int) -> None:
        """Add feature ``f`` to the chosen set: ``Sigma <- Sigma - V V^T`` (Woodbury, rank of ``B_f``).

        Parameters
        ----------
        f : int
            The position of the chosen candidate.

        Returns
        -------
        None
            Nothing (the numpy path returns what :meth:`CovarianceObjective.commit` returns, None).
        """
        if self._form is not None:
            self._form.commit(int(f))
            self.chosen.append(int(f))
            self._version += 1
            return
        if self._kern is None:
            return super().commit(f)
        with blas_threads(1 if self.problem.n < THREADED_MIN_N else None):
            V = self._kern.commit_factor(self.sigma, int(f), COMMIT_RTOL, *self._layout())
            if V.shape[1]:
                self._downdate(V)
        self.chosen.append(int(f))
        self._version += 1

    def _gain_batch(self, flat, blk):
        sign, ld = np.linalg.slogdet(add_identity(self.sigma.reshape(-1).take(flat) @ blk))
        return ld

    def _gain_structured(self, flat, T, Bt):
        St = project(self.sigma.reshape(-1).take(flat), T)
        sign, ld = np.linalg.slogdet(add_identity(St @ Bt))
        return ld

    def gain_of(self, f: int) -> float:
        """``gains([f])[0]`` (bitwise) with fewer numpy calls: lazy greedy's refresh of one candidate.

        Call it with BLAS on one thread (inside :func:`~netfeat._linalg.blas_threads`), as
        ``gains`` runs.  The views ``(flat, T^T, T, Bt)`` of ``f`` are kept after first
        use, and the steps of :meth:`_gain_structured` (the projection of :func:`project`,
        ``+ I``, slogdet) run on them with the same operands and strides, hence the same numbers.

        Parameters
        ----------
        f : int
            A candidate's position.

        Returns
        -------
        float
            Its log det gain (0 for an empty support).
        """
        if self._form is not None:
            return self._form.gain_of(f)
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
        """``log det H(Phi)`` of the features chosen so far.

        Returns
        -------
        float
            The measure of ``H(Phi) = H_tilde + sum of H^f`` over the chosen features, from the
            dense matrix (a check on the downdated state, not used by the selection).
        """
        return logdet(self.problem.information(self.chosen))


class TraceInverseObjective(CovarianceObjective):
    """``Tr(H(Phi)^-1)``: gain ``Tr((I + B Sigma_SS)^-1 B (Sigma^2)_SS)`` (Woodbury).

    ``Sigma^2`` is kept up to date by the same low-rank downdate as ``Sigma`` (three
    ``n x n x r`` products per pick instead of one ``n^3`` product).  With the bearing
    structure the gain is ``Tr((I + Bt St)^-1 Bt St2)``, ``St2 = T^T (Sigma^2)_SS T``
    (push-through identity).
    """

    name = "trace"

    def initialize(self, problem: Problem) -> None:
        """Start from ``H = H_tilde``: ``Sigma = H_tilde^-1`` and ``Sigma^2``.

        Parameters
        ----------
        problem : Problem
            The problem whose candidates the gains are of; its dense prior is inverted to
            ``Sigma``, so above :data:`~netfeat.measures.GREEDY_MAX_N` states it is refused.

        Raises
        ------
        InputError
            When ``problem.n`` exceeds :data:`~netfeat.measures.GREEDY_MAX_N`.
        """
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
        K = np.linalg.solve(add_identity(blk @ sig_SS), blk)
        return np.einsum("gab,gba->g", K, sig2_SS)

    def _gain_structured(self, flat, T, Bt):
        St = project(self.sigma.reshape(-1).take(flat), T)
        St2 = project(self._sigma2.reshape(-1).take(flat), T)
        K = np.linalg.solve(add_identity(Bt @ St), Bt)
        return np.einsum("gab,gba->g", K, St2)

    def value(self) -> float:
        """``Tr(H(Phi)^-1)`` of the features chosen so far.

        Returns
        -------
        float
            The measure of ``H(Phi) = H_tilde + sum of H^f`` over the chosen features, from the
            dense matrix (a check on the downdated state, not used by the selection).
        """
        return trace_inverse(self.problem.information(self.chosen))


class SpectralObjective(CovarianceObjective):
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
        """Start from ``H = H_tilde``: ``Sigma = H_tilde^-1`` (its eigendecomposition made on first use).

        Parameters
        ----------
        problem : Problem
            The problem whose candidates the gains are of; its dense prior is inverted to
            ``Sigma``, so above :data:`~netfeat.measures.GREEDY_MAX_N` states it is refused.

        Raises
        ------
        InputError
            When ``problem.n`` exceeds :data:`~netfeat.measures.GREEDY_MAX_N`.
        """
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
        """``lambda_max(H(Phi)^-1)`` of the features chosen so far.

        Returns
        -------
        float
            The measure of ``H(Phi) = H_tilde + sum of H^f`` over the chosen features, from the
            dense matrix (a check on the downdated state, not used by the selection).
        """
        return spectral(self.problem.information(self.chosen))

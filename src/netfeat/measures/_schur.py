"""Greedy log det on features in factor form (:class:`netfeat.scores.SchurFactors`), without their blocks.

For ``H^f = G_f^T (I - V_f V_f^T) G_f`` (``G_f = blkdiag_o(G_o)``, (q n_f, d n_f); ``Q_f = I - V_f^T V_f``),
with ``N = I + G_f Sigma_SS G_f^T = C C^T`` and ``W = C^-1 V_f``:

* the gain is ``log det(I + Sigma_SS H^f) = log det N + log det(Q_f + W^T W)`` (``netfeat.kernels._schur``);
* the pick's update ``Sigma <- (Sigma^-1 + H^f)^-1`` is, by Woodbury for ``G_f^T G_f`` (the point
  known) and then for ``-U_f U_f^T`` (``U_f = G_f^T V_f``: the point marginalised),
  ``Sigma - X X^T + Y Y^T`` with ``X = Sigma_:S G_f^T C^-T`` (n, q n_f) and ``Y = X W L^-T`` (n, r),
  ``L L^T = Q_f + W^T W``: ranks ``q n_f`` and ``r`` against the block form's ``d n_f``.

Both are the numbers of the block form to rounding (tested against dense brute force at 1e-10).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from .._linalg import blas_threads, spd_inverse, subtract_outer
from ..errors import NotPositiveDefiniteError
from ..kernels.protocols import SchurKernels
from ..problem import Problem

__all__ = ["on_form", "FormLogDet"]


def on_form(problem: Problem) -> bool:
    """Whether the greedy log det runs on ``problem``'s factor form: its features hold one with the
    observation factors (:attr:`netfeat.scores.SchurFactors.has_observation_factors`), without
    survival probabilities, and the prior is dense."""
    fs = problem.features
    form = fs.form
    return form is not None and form.has_observation_factors and fs.probability is None and not problem.is_sparse


class FormLogDet:
    """``Sigma = H(Phi)^-1`` (full, exactly symmetric) and the log det gains of a problem's factor form.

    ``kernels`` is the compiled module ``netfeat.kernels._schur``, or None for the numpy path
    (the same formulas, batched by observation count).
    """

    def __init__(self, problem: Problem, kernels: SchurKernels | None):
        form = problem.features.form
        assert form is not None and form.has_observation_factors  # on_form(problem)
        self.form, self.kern = form, kernels
        self.sigma = spd_inverse(problem.dense_prior, "prior")
        self.optr = form.observation_ptr()
        self.obs_block = np.ascontiguousarray(form.obs_block, dtype=np.int64)
        self.G = np.ascontiguousarray(form.G, dtype=np.float64)
        self.V = np.ascontiguousarray(form.V, dtype=np.float64)
        self.Q = np.ascontiguousarray(form.Q, dtype=np.float64)
        self.count = np.diff(self.optr)

    def _arrays(self) -> tuple:
        return self.optr, self.obs_block, self.G, self.V, self.Q

    def gains(self, cand: np.ndarray) -> np.ndarray:
        """``log det(I + Sigma_SS H^f)`` of each candidate (len(cand),)."""
        cand = np.ascontiguousarray(cand, dtype=np.int64).reshape(-1)
        if self.kern is not None:
            return self.kern.gains_of(self.sigma, cand, *self._arrays())
        out = np.zeros(len(cand))
        no = self.count[cand]
        for c in np.unique(no[no > 0]).tolist():
            sel = np.flatnonzero(no == c)
            out[sel] = self._gains_numpy(cand[sel], c)
        return out

    def _gains_numpy(self, cand: np.ndarray, no: int) -> np.ndarray:
        """The gains of candidates of ``no`` observations each, batched."""
        G, d = self.G, self.G.shape[2]
        g, q = len(cand), G.shape[1]
        obs = self.optr[cand][:, None] + np.arange(no)[None, :]  # (g, no)
        st = d * self.obs_block[obs][:, :, None] + np.arange(d)  # (g, no, d) states
        S = st.reshape(g, no * d)
        sig = self.sigma[S[:, :, None], S[:, None, :]].reshape(g, no, d, no, d)
        Go = G[obs]  # (g, no, q, d)
        Y = np.einsum("goxa,goapb,gpyb->goxpy", Go, sig, Go, optimize=True).reshape(g, no * q, no * q)
        N = 0.5 * (Y + np.swapaxes(Y, 1, 2))
        N[:, np.arange(no * q), np.arange(no * q)] += 1.0  # N = I + G Sigma_SS G^T
        C = np.linalg.cholesky(N)
        ld = 2.0 * np.log(np.diagonal(C, axis1=1, axis2=2)).sum(axis=1)
        Vf = self.V[obs].reshape(g, no * q, -1)
        W = np.linalg.solve(C, Vf)  # C^-1 V_f (a triangular system, solved generally: small)
        M = self.Q[cand] + np.swapaxes(W, 1, 2) @ W
        return ld + np.linalg.slogdet(M)[1]

    def gain_of(self, f: int) -> float:
        """The gain of one candidate (lazy greedy's refresh)."""
        return float(self.gains(np.array([f], dtype=np.int64))[0])

    def refresh_tops(self, bound, stamp, rnd, cand) -> tuple[int, int] | None:
        """Lazy greedy's refreshes of stale tops in the compiled kernel: ``(top, refreshes)``; None on numpy."""
        if self.kern is None:
            return None
        top, evals = self.kern.refresh_tops(self.sigma, bound, stamp, rnd, cand, *self._arrays())
        return int(top), int(evals)

    def commit(self, f: int) -> None:
        """``Sigma <- (Sigma^-1 + H^f)^-1`` in place, exactly symmetric (module docstring)."""
        if self.kern is not None:
            if not self.kern.commit(self.sigma, int(f), *self._arrays()):
                raise NotPositiveDefiniteError("The information of a picked feature made H(Phi) lose positive definiteness.")
            return
        a, b = int(self.optr[f]), int(self.optr[f + 1])
        G, d, q = self.G, self.G.shape[2], self.G.shape[1]
        n, no = self.sigma.shape[0], b - a
        with blas_threads(1):
            Z = np.empty((n, no * q))  # Sigma_:S G_f^T
            for o in range(no):
                k = d * int(self.obs_block[a + o])
                Z[:, o * q:(o + 1) * q] = self.sigma[:, k:k + d] @ G[a + o].T
            N = np.empty((no * q, no * q))  # G_f Sigma_SS G_f^T, from Z's rows on the support
            for o in range(no):
                k = d * int(self.obs_block[a + o])
                N[o * q:(o + 1) * q] = G[a + o] @ Z[k:k + d]
            C = np.linalg.cholesky(0.5 * (N + N.T) + np.eye(no * q))  # N = C C^T
            X = scipy.linalg.solve_triangular(C, Z.T, lower=True, check_finite=False).T  # Z C^-T
            W = scipy.linalg.solve_triangular(C, self.V[a:b].reshape(no * q, -1), lower=True, check_finite=False)
            L = np.linalg.cholesky(self.Q[f] + W.T @ W)  # M = Q_f + W^T W = L L^T
            Y = scipy.linalg.solve_triangular(L, (X @ W).T, lower=True, check_finite=False).T  # X W L^-T
            subtract_outer(self.sigma, np.ascontiguousarray(X))  # Sigma - X X^T: the point known
            self.sigma += Y @ Y.T  # + Y Y^T: the point marginalised (exactly symmetric: syrk)

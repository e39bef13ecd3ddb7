"""The numerics of features in factor form (:class:`netfeat.scores.SchurFactors`): their blocks, diagonal and
leverage scores, without the class (which :mod:`netfeat.scores` holds)."""

from __future__ import annotations

import numpy as np
from scipy.linalg import blas, lapack

from .._linalg import spd_inverse
from ..errors import NotPositiveDefiniteError

__all__ = ["form_block_groups", "form_information_diagonal", "form_scores", "form_support_index", "scores_on_form"]


def form_block_groups(form) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """:meth:`SchurFactors.block_groups <netfeat.scores.SchurFactors.block_groups>` of ``form``."""
    d = form.block_dim
    count = np.bincount(form.obs_feature, minlength=form.m)
    start = np.concatenate([[0], np.cumsum(count)])
    groups = []
    for no in np.unique(count):
        sel = np.flatnonzero(count == no)
        g, s = len(sel), d * no
        obs = start[sel][:, None] + np.arange(no)[None, :]  # (g, no)
        Uf = form.U[obs].reshape(g, s, form.U.shape[2])
        H = -(Uf @ Uf.transpose(0, 2, 1))  # -U_o U_p^T, (g, s, s)
        on = np.arange(no)
        Hv = H.reshape(g, no, d, no, d)
        Hv[:, on, :, on, :] += form.A[obs].transpose(1, 0, 2, 3)  # + delta_op A_o
        H = 0.5 * (H + H.transpose(0, 2, 1))  # exactly symmetric
        idx = (d * form.obs_block[obs][:, :, None] + np.arange(d)[None, None, :]).reshape(g, s)
        groups.append((sel, idx, H))
    return groups


def form_information_diagonal(form) -> np.ndarray:
    """:meth:`SchurFactors.information_diagonal <netfeat.scores.SchurFactors.information_diagonal>` of ``form``."""
    d = form.block_dim
    with np.errstate(over="ignore", invalid="ignore"):
        per = np.diagonal(form.A, axis1=1, axis2=2) - np.einsum("oar,oar->oa", form.U, form.U)
        idx = d * np.asarray(form.obs_block, dtype=np.int64)[:, None] + np.arange(d)[None, :]
        return np.bincount(idx.ravel(), weights=per.ravel(), minlength=form.n).astype(np.float64, copy=False)


def form_scores(prior: np.ndarray, factors) -> np.ndarray:
    """:func:`netfeat.scores.schur_leverage_scores`' numbers (m,), BLAS as the caller set it."""
    K, d, m, n = factors.blocks, factors.block_dim, factors.m, factors.n
    r = factors.U.shape[2]
    Ud = np.zeros((m, K, d, r))
    Ud[factors.obs_feature, factors.obs_block] = factors.U
    Uflat = Ud.reshape(m, n, r).transpose(1, 0, 2).reshape(n, r * m)  # U (n, r m), column r f + i
    blk = (factors.obs_block * d * d)[:, None] + np.arange(d * d)[None, :]
    Ad = np.bincount(blk.ravel(), weights=factors.A.reshape(-1), minlength=K * d * d).reshape(K, d, d)
    H = np.array(prior, dtype=float)
    Hv = H.reshape(K, d, K, d)
    kk = np.arange(K)
    Hv[kk, :, kk, :] += Ad  # + sum_o scatter(A_o)
    H -= Uflat @ Uflat.T  # - U U^T: H(Theta) (eq. max_info_mat)
    C, info = lapack.dpotrf(H.T, lower=False, clean=True, overwrite_a=False)  # H = C^T C (C upper, F order)
    if info != 0:
        raise NotPositiveDefiniteError(f"The full information matrix H(Theta) is not positive definite (Cholesky failed "
                                       f"at pivot {info}); every state needs prior information.")
    X = blas.dtrsm(1.0, C, Uflat, lower=False, trans_a=1)  # C^-T U: U_f^T Sigma U_f = ||(C^-T U)_f||^2
    Sigma = spd_inverse(H, "full information matrix H(Theta)", overwrite=True)
    Sdiag = Sigma.reshape(K, d, K, d)[kk, :, kk, :]  # (K, d, d)
    # Tr(Sigma_SS H^f) = sum_o Tr(Sigma_{k_o k_o} A_o) - Tr(U_f^T Sigma U_f)  (eq. lever_score)
    tA = np.einsum("oab,oab->o", Sdiag[factors.obs_block], factors.A)
    t = np.bincount(factors.obs_feature, weights=tA, minlength=m)
    t -= np.einsum("nfi,nfi->f", X.reshape(n, m, r), X.reshape(n, m, r))
    return t + float(np.vdot(Sigma, prior)) / m  # + Tr(Sigma H_tilde) / |Theta|


def scores_on_form(problem, solver: str, dense_max_n: int) -> bool:
    """Whether :func:`netfeat.scores.leverage_scores` scores ``problem`` on its factor form: its features hold
    one (``FeatureSet.form``; blocks built or not, so the numbers never depend on what was asked
    before), without probabilities, on a dense prior, and the solver is the dense one (``"dense"``, or
    ``"auto"`` below ``dense_max_n``)."""
    fs = problem.features
    if fs.form is None or fs.probability is not None or problem.is_sparse:
        return False
    return solver == "dense" or (solver == "auto" and problem.n < dense_max_n)


def form_support_index(form) -> np.ndarray:
    """The supports' state indices (sum s_f,) of ``form``, feature after feature: ``d k_o + j``, sorted."""
    d = form.block_dim
    return (d * np.asarray(form.obs_block, dtype=np.int64)[:, None] + np.arange(d)[None, :]).reshape(-1)

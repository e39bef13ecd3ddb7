"""Measures and the certificate of a sparse problem, from block-tridiagonal factors (never a dense matrix).

Every extreme eigenvalue here is the **largest** eigenvalue of a symmetric positive operator
built from a factor, found by Lanczos (ARPACK through :func:`scipy.sparse.linalg.eigsh`):

* ``spectral = 1 / lambda_min(H)``: by shift and invert, ``lambda_min(H) = sigma + 1 / lambda_max((H - sigma I)^-1)``
  with a shift ``sigma`` just below ``lambda_min`` (see :func:`lambda_min_band`);
* ``certificate = lambda_min(H(Theta)^-1/2 H(Phi) H(Theta)^-1/2) = 1 / lambda_max(L_P^-1 H(Theta) L_P^-T)``
  with ``H(Phi) = L_P L_P^T``: the pencil's eigenvalues are the same, inverted.

Why the second form.  The certificate is usually small (a selection keeps a small fraction of the
information in its worst direction), so ``lambda_min(L_T^-1 H(Phi) L_T^-T)`` is an eigenvalue at
the crowded low end of a spectrum in ``(0, 1]`` and Lanczos needs thousands of products for it:
2,831 solves at N = 300 robots (n = 9,900) with 100 features kept, against 31 for the inverted
pencil, whose largest eigenvalue ``1 / certificate`` stands out (both agree to 1e-14).  ``H(Phi)``
is positive definite (it holds the prior), and its pattern lies inside that of ``H(Theta)``, so
the band ordering of ``H(Theta)`` serves both factors.

Why shift and invert for the spectral measure.  The lowest eigenvalues of a team's prior crowd
together (the common drift and the slow modes of the network Laplacian along the formation: at
N = 300 the top of ``spec(H^-1)`` is 0.208717, 0.208708, 0.208680, ...), so Lanczos on ``H^-1``
needs 391 solves for ``tol = 1e-10``, and about three times more at N = 1,000.  A shift within
0.1 % below ``lambda_min`` spreads that cluster apart: 21 solves for a rough upper bound, one or
two factorizations of ``H - sigma I`` (each proves ``sigma < lambda_min`` by succeeding), and 21
solves after the shift, with the same value to 1e-14.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..errors import NetfeatError, NotPositiveDefiniteError
from ..sparse.band import BandOrdering, BlockTridiagonal, assemble

__all__ = ["sparse_measures", "sparse_certificate", "band_matmul", "largest_eigenvalue", "lambda_min_band"]

#: Relative tolerance of the Lanczos runs (ARPACK's ``tol``: Ritz estimate over the eigenvalue).
EIG_TOL = 1e-10


def band_matmul(bt: BlockTridiagonal, X: np.ndarray) -> np.ndarray:
    """``H X`` for a matrix stored (not factored) in :class:`~netfeat.sparse.BlockTridiagonal`.

    ``X`` is ``(nb b, k)`` in block positions; padding rows multiply the identity.

    Parameters
    ----------
    bt : BlockTridiagonal
        ``H``, stored and not factored.
    X : (nb b, k) float array
        The right-hand side in block positions.

    Returns
    -------
    (nb b, k) float array
        ``H X``.
    """
    if bt.state != "matrix":
        raise RuntimeError("band_matmul needs the stored matrix, not its factor")  # pragma: no cover
    nb, b = bt.order.nb, bt.order.b
    D, O = bt.data[:nb], bt.data[nb:]
    Xb = np.asarray(X, dtype=float).reshape(nb, b, -1)
    Y = np.empty_like(Xb)
    # One BLAS product per block (np.matmul on the stack of transposed blocks falls back to a slow loop).
    for k in range(nb):
        Y[k] = D[k] @ Xb[k]  # diagonal blocks (full, symmetric)
        if k > 0:
            Y[k] += O[k - 1] @ Xb[k - 1]  # H[k, k-1] x_{k-1}
        if k < nb - 1:
            Y[k] += O[k].T @ Xb[k + 1]  # H[k, k+1] x_{k+1}
    return Y.reshape(nb * b, -1)


#: Relative tolerance of the first, rough Lanczos run of :func:`lambda_min_band` (an upper bound only).
ROUGH_TOL = 1e-2

#: Relative distances below the rough upper bound tried as shifts, nearest first (1: a zero shift).
SHIFTS = (1e-3, 1e-2, 1e-1, 1.0)


def largest_eigenvalue(apply, size: int, tol: float = EIG_TOL) -> float:
    """Largest eigenvalue of the symmetric operator ``x -> apply(x)`` on ``R^size`` (``apply`` takes (size, k)).

    Lanczos (ARPACK) from a fixed generic start vector, relative tolerance ``tol``.

    Parameters
    ----------
    apply : callable
        ``x -> H x`` on (size, k) arrays.
    size : int
        The dimension.
    tol : float
        Relative tolerance of ARPACK.

    Returns
    -------
    float
        ``lambda_max``.
    """
    import scipy.sparse.linalg as spla

    if size <= 2:
        M = apply(np.eye(size))
        return float(np.linalg.eigvalsh(0.5 * (M + M.T))[-1])

    def mv(x):
        x = np.asarray(x, dtype=float)
        return apply(x.reshape(size, -1)).reshape(x.shape)

    op = spla.LinearOperator((size, size), matvec=mv, matmat=mv, dtype=float)
    v0 = np.random.default_rng(0).standard_normal(size)  # a fixed generic start: the same problem, the same run
    try:
        return float(spla.eigsh(op, k=1, which="LA", tol=tol, v0=v0, return_eigenvectors=False)[0])
    except spla.ArpackNoConvergence as exc:  # pragma: no cover - not seen on information matrices
        raise NetfeatError(f"Lanczos did not converge for an extreme eigenvalue of a {size}-state problem "
                           f"({exc}); the matrix is too ill-conditioned for the spectral measure.") from None


def lambda_min_band(stored: np.ndarray, factor: BlockTridiagonal) -> float:
    """``lambda_min(H)`` of an SPD band matrix, by shift and invert with a proven shift.

    Parameters
    ----------
    stored : (2 nb - 1, b, b) float array
        The blocks of ``H`` (a copy of ``BlockTridiagonal.data`` before factoring).
    factor : BlockTridiagonal
        ``H``'s Cholesky factor, in the same ordering.

    Returns
    -------
    float
        ``lambda_min(H)``.
    """
    o = factor.order
    n = o.n
    if n <= 2:
        return 1.0 / largest_eigenvalue(factor.solve, n)
    upper = 1.0 / largest_eigenvalue(factor.solve, n, tol=ROUGH_TOL)
    diag = o.positions(np.arange(n), np.arange(n))  # padding keeps its identity
    for eta in SHIFTS:
        sigma = upper * (1.0 - eta) if eta < 1.0 else 0.0
        shifted = BlockTridiagonal(o, stored.copy())
        shifted.flat[diag] -= sigma
        try:
            shifted.factor("shifted information matrix")
        except NotPositiveDefiniteError:
            continue
        return sigma + 1.0 / largest_eigenvalue(shifted.solve, n)
    raise NotPositiveDefiniteError("The information matrix is not positive definite.")  # pragma: no cover - eta = 1


def sparse_measures(information, order: BandOrdering | None = None) -> dict[str, float]:
    """:func:`netfeat.measures.all_measures` of a sparse ``H`` (scipy.sparse), from its block-tridiagonal factor.

    ``logdet`` from the factor, ``spectral = 1 / lambda_min(H)`` by shift and invert
    (:func:`lambda_min_band`; relative tolerance :data:`EIG_TOL`), ``trace_inverse``
    from the diagonal of the selected inverse.  ``order`` (a band ordering whose band holds the
    pattern of ``H``, e.g. that of ``H(Theta)``) is found by RCM when omitted.

    Parameters
    ----------
    information : (n, n) scipy.sparse matrix
        ``H``, symmetric positive definite.
    order : BandOrdering, optional
        A band ordering whose band holds the pattern of ``H``.

    Returns
    -------
    dict of str to float
        ``{"logdet", "trace_inverse", "spectral"}``.
    """
    H = sp.csr_matrix(information)
    bt = assemble(H, None, order)
    stored = bt.data.copy()
    bt.factor("information matrix")
    lam_max_inv = 1.0 / lambda_min_band(stored, bt)
    del stored
    assert bt.logdet is not None  # factor() sets it
    logdet_ = float(bt.logdet)
    trace = float(np.sum(bt.selected_inverse().diagonal()))
    return {"logdet": logdet_, "trace_inverse": trace, "spectral": lam_max_inv}


def sparse_certificate(prior, features, selected_information, order: BandOrdering) -> float:
    """``lambda_min(H(Theta)^-1/2 H(Phi) H(Theta)^-1/2)`` of a sparse problem, as ``1 / lambda_max(L_P^-1 H(Theta) L_P^-T)``.

    Parameters
    ----------
    prior : (n, n) sparse matrix
        ``H_tilde``.
    features : FeatureSet
        All candidates (``H(Theta) = H_tilde + sum_f H^f``).
    selected_information : (n, n) sparse matrix
        ``H(Phi)``.
    order : BandOrdering
        The band ordering of ``H(Theta)`` (it holds the pattern of ``H(Phi)`` too).

    Returns
    -------
    float
        The certificate, in [0, 1] up to the eigenvalue tolerance.
    """
    full = assemble(sp.csr_matrix(prior), features, order)  # H(Theta), stored for products
    part = assemble(sp.csr_matrix(selected_information), None, order).factor("information matrix of the selection")
    o = order
    nbb = o.nb * o.b
    pad = np.arange(o.n, nbb)

    def apply(X):
        Z = part.solve_transposed_factor(X)  # L_P^-T x
        Z[pad] = 0.0  # the padding of H(Theta)'s storage is the identity: keep it out of the operator
        Y = part.solve_factor(band_matmul(full, Z))
        Y[pad] = 0.0
        return Y

    mu = largest_eigenvalue(apply, nbb)
    return 1.0 / mu

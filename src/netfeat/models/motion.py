"""Motion prior over the horizon (paper section IV-A).

Robot ``i`` follows ``x_tau = A x_{tau-1} + B u_tau + delta_tau`` with
``delta ~ N(0, Lambda)`` (eq. robot_dynamics_lin_ith) and the team starts from
``x_t ~ N(mu_t, Sigma_t)``.  The paper stacks the covariance of
``x_{t:t+M}`` (eq. team_cov_mat_Sigma_tT) and inverts it (eq.
team_initial_info_mat).  The inverse of a Gauss-Markov chain is block
tridiagonal, so we build it directly:

    H_bar[0, 0]   = Sigma_t^-1 + A^T Q^-1 A
    H_bar[k, k]   = Q^-1 + A^T Q^-1 A        (0 < k < M)
    H_bar[M, M]   = Q^-1
    H_bar[k, k+1] = -A^T Q^-1,   H_bar[k+1, k] = -Q^-1 A

with team matrices ``A = I_N (x) A`` and ``Q = I_N (x) Lambda`` (or a full
3N x 3N process covariance).  This is the information form of the joint
density p(x_t) prod_k p(x_{t+k} | x_{t+k-1}).
"""

from __future__ import annotations

from typing import Literal, overload

import numpy as np
import scipy.linalg
import scipy.sparse as sp

from ..errors import InputError
from ..validation import check_array, check_int, check_positive_definite, check_symmetric

__all__ = ["team_process_noise", "motion_information", "stacked_covariance"]


def team_process_noise(process_noise: np.ndarray, robots: int) -> np.ndarray:
    """Team process covariance: ``I_N (x) Lambda`` for a (3, 3) Lambda, or a (3N, 3N) one as is.

    Parameters
    ----------
    process_noise : (3, 3) or (3N, 3N) float array
        Per-robot process covariance ``Lambda``, or the team's.
    robots : int
        Number of robots ``N``.

    Returns
    -------
    (3N, 3N) float array
        The team process covariance.
    """
    lam = check_array(process_noise, "process_noise", ndim=2)
    if lam.shape == (3, 3):
        return np.kron(np.eye(robots), lam)
    if lam.shape == (3 * robots, 3 * robots):
        return lam
    raise InputError(
        f"'process_noise' must have shape (3, 3) or (3N, 3N) = ({3 * robots}, {3 * robots}); "
        f"got {lam.shape} instead."
    )


def _checked(transition, initial_covariance, process_noise, robots, horizon):
    robots = check_int(robots, "robots", low=1)
    horizon = check_int(horizon, "horizon", low=0)
    A = check_array(transition, "transition", shape=(3, 3))
    d = 3 * robots
    S0 = check_array(initial_covariance, "initial_covariance", shape=(d, d))
    check_positive_definite(S0, "initial_covariance")
    Q = team_process_noise(process_noise, robots)
    check_positive_definite(Q, "process_noise")
    return robots, horizon, np.kron(np.eye(robots), A), check_symmetric(S0, "initial_covariance"), check_symmetric(Q, "process_noise")


@overload
def motion_information(transition: np.ndarray, initial_covariance: np.ndarray, process_noise: np.ndarray, robots: int,
                       horizon: int, dense: Literal[False] = False) -> sp.csr_matrix: ...
@overload
def motion_information(transition: np.ndarray, initial_covariance: np.ndarray, process_noise: np.ndarray, robots: int,
                       horizon: int, dense: Literal[True] = ...) -> np.ndarray: ...
def motion_information(
    transition: np.ndarray,
    initial_covariance: np.ndarray,
    process_noise: np.ndarray,
    robots: int,
    horizon: int,
    dense: bool = False,
) -> sp.csr_matrix | np.ndarray:
    """Information matrix ``H_bar`` of ``x_{t:t+M}`` under the motion model, sparse block tridiagonal.

    Parameters
    ----------
    transition : (3, 3) float array
        Per-robot state transition ``A``.
    initial_covariance : (3N, 3N) float array
        Covariance ``Sigma_t`` of the team state at the first step of the horizon.
    process_noise : (3, 3) or (3N, 3N) float array
        Process covariance ``Lambda`` (per robot) or the full team process covariance.
    robots, horizon : int
        ``N`` and ``M``; the result is ``n x n`` with ``n = 3N(M+1)``.
    dense : bool
        Return a dense array with the same entries (no sparse assembly), for small teams.

    Returns
    -------
    (n, n) scipy.sparse.csr_matrix, or (n, n) float array with ``dense``
        ``H_bar``, the inverse of the stacked covariance of ``x_{t:t+M}``.

    Examples
    --------
    >>> import numpy as np
    >>> H = motion_information(np.eye(3), np.eye(3), 0.1 * np.eye(3), robots=1, horizon=2)
    >>> H.shape
    (9, 9)
    >>> np.allclose(np.linalg.inv(H.toarray()), stacked_covariance(np.eye(3), np.eye(3), 0.1 * np.eye(3), 1, 2))
    True
    """
    N, M, A, S0, Q = _checked(transition, initial_covariance, process_noise, robots, horizon)
    d = 3 * N
    if d >= SPARSE_MOTION_MIN_DIM:
        H = _motion_information_sparse(A, S0, Q, N, M)
        return H.toarray() if dense else H
    Qi = scipy.linalg.inv(Q)
    Qi = 0.5 * (Qi + Qi.T)
    S0i = scipy.linalg.inv(S0)
    S0i = 0.5 * (S0i + S0i.T)
    AtQiA = A.T @ Qi @ A
    diag = np.broadcast_to(Qi, (M + 1, d, d)).copy()
    diag[0] = S0i
    diag[:M] += AtQiA
    off = np.broadcast_to(-A.T @ Qi, (M, d, d))  # block (k, k+1); its transpose is (k+1, k)
    if dense:
        return _block_tridiagonal(diag, off)
    # One COO assembly of the block tridiagonal pattern (much faster than sparse.bmat).
    r = np.arange(d)[:, None]
    c = np.arange(d)[None, :]
    k = np.arange(M + 1)[:, None, None] * d
    ko = np.arange(M)[:, None, None] * d
    rows = np.concatenate([np.broadcast_to(k + r, diag.shape).ravel(), np.broadcast_to(ko + r, off.shape).ravel(),
                           np.broadcast_to(ko + d + c, off.shape).ravel()])
    cols = np.concatenate([np.broadcast_to(k + c, diag.shape).ravel(), np.broadcast_to(ko + d + c, off.shape).ravel(),
                           np.broadcast_to(ko + r, off.shape).ravel()])
    vals = np.concatenate([diag.ravel(), off.ravel(), off.ravel()])
    keep = vals != 0
    n = d * (M + 1)
    return sp.csr_matrix((vals[keep], (rows[keep], cols[keep])), shape=(n, n))


def _block_tridiagonal(diag: np.ndarray, off: np.ndarray) -> np.ndarray:
    """Dense ``[D_0 O_0; O_0^T D_1 O_1; ...]`` from (K, d, d) ``diag`` and (K - 1, d, d) ``off``.

    The entries of the sparse assembly's ``toarray()``, bitwise: it drops zeros, so a ``-0.0``
    becomes ``+0.0`` (``x + 0.0`` does that and changes nothing else).
    """
    K, d = diag.shape[0], diag.shape[1]
    diag, off = diag + 0.0, off + 0.0
    H = np.zeros((K * d, K * d))
    for k in range(K):
        H[k * d:(k + 1) * d, k * d:(k + 1) * d] = diag[k]
    for k in range(K - 1):
        H[k * d:(k + 1) * d, (k + 1) * d:(k + 2) * d] = off[k]
        H[(k + 1) * d:(k + 2) * d, k * d:(k + 1) * d] = off[k].T
    return H


#: From this team dimension 3N on, :func:`motion_information` is assembled with sparse
#: products (block-diagonal inverses of ``Sigma_t`` and ``Q`` when they are block diagonal):
#: the dense (3N, 3N) products would cost O(N^3) flops and the COO assembly O(M N^2) memory
#: (3 GB at N = 1,000).  Smaller teams keep the dense assembly, whose numbers are the reference.
SPARSE_MOTION_MIN_DIM = 600


def _block_diagonal_inverse(S: np.ndarray, robots: int) -> sp.csr_matrix:
    """Inverse of a (3N, 3N) matrix as CSR: per 3 x 3 block when it is block diagonal, else dense."""
    d = 3 * robots
    B = S.reshape(robots, 3, robots, 3)
    idx = np.arange(robots)
    diag = B[idx, :, idx, :].copy()  # (N, 3, 3)
    off = np.abs(S).sum() - np.abs(diag).sum()
    if off == 0:
        inv = np.linalg.inv(diag)
        inv = 0.5 * (inv + np.swapaxes(inv, 1, 2))
        return sp.block_diag(list(inv), format="csr")
    inv = scipy.linalg.inv(S)
    inv = 0.5 * (inv + inv.T)
    out = sp.csr_matrix(inv)
    out.eliminate_zeros()
    assert out.shape == (d, d)
    return out


def _motion_information_sparse(A, S0, Q, N, M) -> sp.csr_matrix:
    """The same block tridiagonal ``H_bar`` as :func:`motion_information`, from sparse products."""
    As = sp.csr_matrix(A)
    As.eliminate_zeros()
    Qi = _block_diagonal_inverse(Q, N)
    S0i = _block_diagonal_inverse(S0, N)
    AtQiA = (As.T @ Qi @ As).tocsr()
    off = (-(As.T @ Qi)).tocsr()  # block (k, k+1); its transpose is block (k+1, k)
    K = M + 1
    first = sp.csr_matrix(([1.0], ([0], [0])), shape=(K, K))
    head = sp.diags(np.r_[np.ones(M), 0.0], format="csr")  # A^T Q^-1 A on blocks 0..M-1
    tail = sp.diags(np.r_[0.0, np.ones(M)], format="csr")  # Q^-1 on blocks 1..M
    up = sp.diags(np.ones(M), 1, shape=(K, K), format="csr")
    H = sp.kron(first, S0i) + sp.kron(head, AtQiA) + sp.kron(tail, Qi) + sp.kron(up, off) + sp.kron(up.T, off.T)
    H = H.tocsr()
    H.eliminate_zeros()
    return H


def stacked_covariance(
    transition: np.ndarray,
    initial_covariance: np.ndarray,
    process_noise: np.ndarray,
    robots: int,
    horizon: int,
) -> np.ndarray:
    """The paper's stacked covariance (equation team_cov_mat_Sigma_tT), dense; a reference for tests.

    ``Sigma_tau = A Sigma_{tau-1} A^T + Q`` on the diagonal and, for tau1 < tau2,
    ``Cov(x_tau1, x_tau2) = Sigma_tau1 (A^T)^(tau2 - tau1)`` (docs/paper-notes.md, note 5: the paper
    writes ``A^(tau2-tau1) Sigma_tau1``, equal only for symmetric A).

    Parameters
    ----------
    transition : (3, 3) float array
        Per-robot state transition ``A``.
    initial_covariance : (3N, 3N) float array
        Covariance ``Sigma_t`` of the team state at the first step.
    process_noise : (3, 3) or (3N, 3N) float array
        Process covariance ``Lambda`` per robot, or the team's.
    robots, horizon : int
        ``N`` and ``M``.

    Returns
    -------
    (n, n) float array
        The covariance of ``x_{t:t+M}``, ``n = 3 N (M + 1)``.
    """
    N, M, A, S0, Q = _checked(transition, initial_covariance, process_noise, robots, horizon)
    d = 3 * N
    sig = [S0]
    for _ in range(M):
        sig.append(A @ sig[-1] @ A.T + Q)
    C = np.zeros((d * (M + 1), d * (M + 1)))
    for k1 in range(M + 1):
        Ak = np.eye(d)
        for k2 in range(k1, M + 1):
            blk = sig[k1] @ Ak.T
            C[k1 * d:(k1 + 1) * d, k2 * d:(k2 + 1) * d] = blk
            C[k2 * d:(k2 + 1) * d, k1 * d:(k1 + 1) * d] = blk.T
            Ak = A @ Ak
    return C

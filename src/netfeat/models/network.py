"""Relative-measurement network (paper section IV-B).

Robots ``i`` and ``j`` measure ``xi = x_i - x_j + zeta`` with
``zeta ~ N(0, P)`` (eq. relative_meas).  Choosing ``P^-1 = W (x) I_3`` makes the
information of all relative measurements at one step ``L (x) I_3`` with
``L = C W C^T`` (eq. team_relative_meas_info_mat): the edge weights *are*
information, so a weak link is a noisy one (docs/paper-notes.md, note 10).  Over the horizon
the term is ``blkdiag(L_t (x) I_3, ..., L_{t+M} (x) I_3)``
(eq. team_relative_meas_info_mat_t_M).
"""

from __future__ import annotations

from typing import Any, Literal, overload

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from ..validation import check_array, check_float

__all__ = [
    "exponential_weights",
    "edges_from_weights",
    "incidence_matrix",
    "laplacian",
    "weights_from_graph",
    "network_information",
    "link_mask",
    "check_comm_range",
    "sparse_network_information",
    "link_cutoff_distance",
    "DEFAULT_MIN_LINK_WEIGHT",
]

#: Links weaker than ``DEFAULT_MIN_LINK_WEIGHT * alpha`` are dropped from the network term.
#: A link of weight ``w`` is a relative measurement of information ``w`` per axis (PAPER-NOTES
#: 10); dropping every link below ``1e-9 alpha`` changes ``H`` by a PSD matrix of norm at most
#: ``2 x 1e-9 alpha`` per dropped link, about ``1e-10`` of one step of motion information
#: (``1 / 0.05^2 = 400`` for :func:`~netfeat.scenarios.random_scene`) and far below what any
#: selection measure resolves.  With ``w = alpha exp(-beta d)`` it keeps links up to
#: ``d = ln(1e9) / beta = 20.7 / beta``: every link of the paper's case study (10 robots, 9
#: units across) at ``beta <= 2``, and at ``beta = 5`` all but the pairs more than 4.1 apart
#: (weights below ``1e-9``, which change its scores by less than ``1e-9`` relative).  It is what
#: makes the network term of a large formation sparse: at spacing 1 and ``beta = 1`` each robot
#: keeps about 41 neighbours whatever N.
DEFAULT_MIN_LINK_WEIGHT = 1e-9


def link_cutoff_distance(alpha: float, beta: float, radius: float | None = None,
                         min_link_weight: float = DEFAULT_MIN_LINK_WEIGHT) -> float:
    """Distance beyond which no link is kept: ``min(radius, ln(1 / min_link_weight) / beta)`` (may be inf)."""
    d = np.inf if radius is None else float(radius)
    if min_link_weight > 0 and beta > 0:
        with np.errstate(over="ignore"):  # a subnormal beta: the quotient is inf, no cut-off (not a warning)
            d = min(d, float(np.log(1.0 / min_link_weight) / beta)) if min_link_weight < 1 else 0.0
    return d


def exponential_weights(
    positions: np.ndarray, alpha: float = 1.0, beta: float = 1.0, radius: float | None = None,
    min_link_weight: float = 0.0,
    comm_range: float = np.inf,
) -> np.ndarray:
    """Weights ``w_ij = alpha exp(-beta ||x_i - x_j||)`` (equation exponential_weight_decay).

    Parameters
    ----------
    positions : (N, 3) or (K, N, 3) float array
        Robot positions at one step or at each of K steps.
    alpha, beta : float
        Link strength and decay rate, ``alpha >= 0``, ``beta >= 0``.
    radius : float, optional
        Cut-off distance: pairs farther apart than ``radius`` get weight 0.
    min_link_weight : float
        Relative to ``alpha``: weights below ``min_link_weight * alpha`` become 0 (default 0
        here; scenes use :data:`DEFAULT_MIN_LINK_WEIGHT`).
    comm_range : float
        Communication range: a link exists only where ``d < comm_range`` (:func:`link_mask`);
        ``inf`` (the default) keeps every pair.

    Returns
    -------
    (N, N) or (K, N, N) float array
        The weights, symmetric with zero diagonal.

    Examples
    --------
    >>> import numpy as np
    >>> w = exponential_weights(np.array([[0.0, 0, 0], [1.0, 0, 0]]), alpha=2.0, beta=1.0)
    >>> bool(round(float(w[0, 1]), 6) == round(2 * np.exp(-1), 6))
    True
    """
    alpha = check_float(alpha, "alpha", low=0.0)
    beta = check_float(beta, "beta", low=0.0)
    x = check_array(positions, "positions")
    if x.shape[-1] != 3 or x.ndim not in (2, 3):
        raise InputError(f"'positions' must have shape (N, 3) or (K, N, 3); got {x.shape} instead.")
    dist = np.linalg.norm(x[..., :, None, :] - x[..., None, :, :], axis=-1)
    w = alpha * np.exp(-beta * dist)
    if radius is not None:
        radius = check_float(radius, "radius", low=0.0)
        w = np.where(dist <= radius, w, 0.0)
    mlw = check_float(min_link_weight, "min_link_weight", low=0.0)
    if mlw > 0:
        w = np.where(w >= mlw * alpha, w, 0.0)
    if comm_range != np.inf:
        w = np.where(link_mask(x, comm_range), w, 0.0)
    idx = np.arange(x.shape[-2])
    w[..., idx, idx] = 0.0
    return w


def edges_from_weights(weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Edge list ``(edges (E, 2) int array with i < j, w (E,))`` of the positive entries of a weight matrix.

    Parameters
    ----------
    weights : (N, N) float array
        Symmetric weight matrix.

    Returns
    -------
    edges : (E, 2) int array
        The pairs ``(i, j)`` with ``i < j`` and a positive weight.
    w : (E,) float array
        Their weights.
    """
    i, j = np.nonzero(np.triu(weights, k=1) > 0)
    return np.stack([i, j], axis=1).astype(np.int64), weights[i, j]


def incidence_matrix(edges: np.ndarray, robots: int) -> np.ndarray:
    """Incidence matrix ``C`` (N x E): -1 where edge ``e = (i, j)`` leaves ``i``, +1 where it enters ``j``.

    Parameters
    ----------
    edges : (E, 2) int array
        The edges ``(i, j)``.
    robots : int
        Number of robots ``N``.

    Returns
    -------
    (N, E) float array
        ``C``.
    """
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    C = np.zeros((robots, len(edges)))
    e = np.arange(len(edges))
    C[edges[:, 0], e] = -1.0
    C[edges[:, 1], e] = 1.0
    return C


def laplacian(edges: np.ndarray, weights: np.ndarray, robots: int) -> np.ndarray:
    """Graph Laplacian ``L = C W C^T`` of a weighted edge list.

    Parameters
    ----------
    edges : (E, 2) int array
        The edges ``(i, j)``.
    weights : (E,) float array
        Non-negative edge weights (the diagonal of ``W``).
    robots : int
        Number of robots ``N``.

    Returns
    -------
    (N, N) float array
        ``L``, symmetric positive semi-definite with rows summing to zero.
    """
    edges = check_array(edges, "edges", dtype=np.int64).reshape(-1, 2)
    w = check_array(weights, "edge weights", ndim=1)
    if len(w) != len(edges):
        raise InputError(f"{len(edges)} edges but {len(w)} edge weights; give one weight per edge.")
    if np.any(w < 0):
        raise InputError("Edge weights must be non-negative (they are information).")
    if edges.size and (edges.min() < 0 or edges.max() >= robots):
        raise InputError(f"Edge endpoints must be robot indices in [0, {robots - 1}].")
    C = incidence_matrix(edges, robots)
    return (C * w) @ C.T


def weights_from_graph(graph: Any, robots: int, weight: str = "weight") -> np.ndarray:
    """Weight matrix (N, N) from a networkx graph whose nodes are ``0..N-1`` (edge attribute ``weight``).

    Parameters
    ----------
    graph : networkx.Graph
        Undirected graph on the nodes ``0..N-1``.
    robots : int
        Number of robots ``N``.
    weight : str
        The edge attribute that holds the weight (1 where an edge lacks it).

    Returns
    -------
    (N, N) float array
        Symmetric weight matrix with zero diagonal.
    """
    W = np.zeros((robots, robots))
    for i, j, data in graph.edges(data=True):
        if not (0 <= i < robots and 0 <= j < robots):
            raise InputError(f"Graph node {i if not 0 <= i < robots else j} is not a robot index in [0, {robots - 1}].")
        w = float(data.get(weight, 1.0))
        if w < 0 or not np.isfinite(w):
            raise InputError(f"Edge ({i}, {j}) has invalid weight {w}; weights must be finite and >= 0.")
        W[i, j] = W[j, i] = w
    np.fill_diagonal(W, 0.0)
    return W


@overload
def network_information(weights: np.ndarray, dense: Literal[False] = False) -> sp.csr_matrix: ...
@overload
def network_information(weights: np.ndarray, dense: Literal[True] = ...) -> np.ndarray: ...
def network_information(weights: np.ndarray, dense: bool = False) -> sp.csr_matrix | np.ndarray:
    """Horizon network term ``blkdiag(L_k (x) I_3)`` from per-step weight matrices.

    Parameters
    ----------
    weights : (K, N, N) float array
        Symmetric, non-negative weight matrix of each of the K = M + 1 horizon steps.
    dense : bool
        Return a dense array with the same entries (no sparse assembly), for small teams.

    Returns
    -------
    (3NK, 3NK) scipy.sparse.csr_matrix, or (3NK, 3NK) float array with ``dense``
        The network term of the horizon's information matrix.
    """
    W = check_array(weights, "weights", ndim=3)
    K, N, _ = W.shape
    if W.shape[2] != N:
        raise InputError(f"'weights' must have shape (K, N, N); got {W.shape} instead.")
    if np.any(W < 0):
        raise InputError("Network weights must be non-negative (they are information).")
    if not np.allclose(W, np.swapaxes(W, 1, 2)):
        raise InputError("Network weights must be symmetric (w_ij = w_ji).")
    # L = C W C^T equals diag(W 1) - W for a symmetric weight matrix with zero diagonal.
    Wz = W.copy()
    idx = np.arange(N)
    Wz[:, idx, idx] = 0.0
    L = -Wz
    L[:, idx, idx] = Wz.sum(axis=2)
    if dense:  # the sparse assembly's entries; it drops zeros, so -0.0 becomes +0.0 (x + 0.0)
        H = np.zeros((K, 3 * N, K, 3 * N))
        step = np.arange(K)
        kron = (L[:, :, None, :, None] * np.eye(3)[:, None, :]).reshape(K, 3 * N, 3 * N)  # L_k (x) I_3
        H[step, :, step, :] = kron + 0.0
        return H.reshape(3 * N * K, 3 * N * K)
    # blkdiag_k(L_k (x) I_3): entry (k, i, j) of L gives the three entries (3(kN+i)+a, 3(kN+j)+a).
    k, i, j = np.nonzero(L)
    a = np.arange(3)
    rows = (3 * (k * N + i))[:, None] + a
    cols = (3 * (k * N + j))[:, None] + a
    vals = np.repeat(L[k, i, j][:, None], 3, axis=1)
    n = 3 * N * K
    return sp.csr_matrix((vals.ravel(), (rows.ravel(), cols.ravel())), shape=(n, n))


def link_mask(positions: np.ndarray, comm_range: float) -> np.ndarray:
    """Links within communication range: ``d_ij < comm_range``, zero diagonal.

    Parameters
    ----------
    positions : (N, 3) or (K, N, 3) float array
    comm_range : float
        ``> 0``; ``inf`` links every pair.

    Returns
    -------
    (N, N) or (K, N, N) bool array, symmetric.

    Examples
    --------
    >>> import numpy as np
    >>> link_mask(np.array([[0.0, 0, 0], [1.0, 0, 0], [3.0, 0, 0]]), 2.0).astype(int)
    array([[0, 1, 0],
           [1, 0, 0],
           [0, 0, 0]])
    """
    r = check_comm_range(comm_range)
    x = check_array(positions, "positions")
    if x.shape[-1] != 3 or x.ndim not in (2, 3):
        raise InputError(f"'positions' must have shape (N, 3) or (K, N, 3); got {x.shape} instead.")
    mask = np.linalg.norm(x[..., :, None, :] - x[..., None, :, :], axis=-1) < r
    idx = np.arange(x.shape[-2])
    mask[..., idx, idx] = False
    return mask


def check_comm_range(value, name: str = "comm_range") -> float:
    """A communication range: a real number ``> 0``, or ``inf`` (no limit)."""
    if not isinstance(value, bool) and isinstance(value, (int, float, np.floating, np.integer)) and value == np.inf:
        return float("inf")
    return check_float(value, name, low=0.0, low_open=True)
def sparse_network_information(
    positions: np.ndarray, alpha: float = 1.0, beta: float = 1.0, radius: float | None = None,
    min_link_weight: float = DEFAULT_MIN_LINK_WEIGHT, comm_range: float = np.inf,
) -> sp.csr_matrix:
    """``blkdiag(L_k (x) I_3)`` (equation team_relative_meas_info_mat_t_M) for exponential weights, never dense.

    The same matrix as ``network_information(exponential_weights(positions, alpha, beta, radius,
    min_link_weight))`` up to rounding, with the pairs within :func:`link_cutoff_distance` found
    by a ``scipy.spatial.cKDTree`` at each step: memory O(links), not O(K N^2).

    Parameters
    ----------
    positions : (K, N, 3) float array
    alpha, beta, radius, min_link_weight, comm_range
        As in :func:`exponential_weights` (links only where ``d < comm_range``).

    Returns
    -------
    (3NK, 3NK) scipy.sparse.csr_matrix
    """
    from scipy.spatial import cKDTree

    alpha = check_float(alpha, "alpha", low=0.0)
    beta = check_float(beta, "beta", low=0.0)
    mlw = check_float(min_link_weight, "min_link_weight", low=0.0)
    if radius is not None:
        radius = check_float(radius, "radius", low=0.0)
    x = check_array(positions, "positions", ndim=3)
    K, N, _ = x.shape
    n = 3 * N * K
    r_comm = check_comm_range(comm_range)
    cut = min(link_cutoff_distance(alpha, beta, radius, mlw), r_comm)
    rows, cols, vals = [], [], []
    a3 = np.arange(3)
    for k in range(K):
        if np.isinf(cut):
            i, j = np.triu_indices(N, k=1)
            pairs = np.stack([i, j], axis=1)
        else:
            pairs = cKDTree(x[k]).query_pairs(cut, output_type="ndarray")
        if not len(pairs):
            continue
        i, j = pairs[:, 0], pairs[:, 1]
        d = np.linalg.norm(x[k, i] - x[k, j], axis=1)
        w = alpha * np.exp(-beta * d)
        ok = (w > 0) & (w >= mlw * alpha) & (d < r_comm)
        if radius is not None:
            ok &= d <= radius
        i, j, w = i[ok], j[ok], w[ok]
        deg = np.bincount(i, w, N) + np.bincount(j, w, N)
        base = 3 * k * N
        for r, c, v in ((i, j, -w), (j, i, -w), (np.arange(N), np.arange(N), deg)):
            rows.append((base + 3 * r[:, None] + a3).ravel())
            cols.append((base + 3 * c[:, None] + a3).ravel())
            vals.append(np.repeat(v, 3))
    if not rows:
        return sp.csr_matrix((n, n))
    out = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
    out.eliminate_zeros()
    return out

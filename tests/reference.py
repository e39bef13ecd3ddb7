"""Dense brute-force reference implementations for the netfeat tests.

Everything here is written from the paper's equations with plain numpy/scipy and dense
``n x n`` matrices, independently of the library's sparse and low-rank code, so that
comparing the two can fail.  Only small instances (N <= 3 robots, M <= 4) are meant.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

import netfeat as nf

#: The library's tie rule (netfeat.selection.base.pick_best): gains within
#: 1e-10 x |best| of the best are ties, broken by the lowest position.
TIE_RTOL = 1e-10


# --------------------------------------------------------------------------- random data
def random_spd(rng: np.random.Generator, d: int, low: float = 1.0, high: float = 10.0) -> np.ndarray:
    """A random symmetric positive definite matrix with eigenvalues in [low, high]."""
    Q, _ = np.linalg.qr(rng.normal(size=(d, d)))
    return (Q * rng.uniform(low, high, d)) @ Q.T


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A random rotation matrix (det +1)."""
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q * np.sign(np.diag(R))
    if np.linalg.det(Q) < 0:
        Q[:, 0] = -Q[:, 0]
    return Q


def random_laplacian_term(rng: np.random.Generator, robots: int, steps: int, density: float = 0.7) -> np.ndarray:
    """A random ``blkdiag(L_k (x) I_3)`` with non-negative weights, dense."""
    W = rng.uniform(0.0, 2.0, (steps, robots, robots)) * (rng.uniform(size=(steps, robots, robots)) < density)
    W = np.triu(W, 1)
    W = W + np.swapaxes(W, 1, 2)
    return dense_network(W)


def synthetic_problem(rng: np.random.Generator, n: int = 18, m: int = 9, smax: int = 9) -> nf.Problem:
    """Random PSD, rank-deficient blocks on random sorted supports over a random SPD prior."""
    supports, blocks = [], []
    for _ in range(m):
        s = int(rng.integers(2, smax + 1))
        S = np.sort(rng.choice(n, size=s, replace=False))
        G = rng.normal(size=(s, max(1, s - 2)))
        supports.append(S)
        blocks.append(G @ G.T)
    fs = nf.FeatureSet.from_blocks(n, supports, blocks)
    return nf.Problem(random_spd(rng, n, 0.5, 3.0), fs)


# --------------------------------------------------------------------------- features, dense
def dense_blocks(features: nf.FeatureSet) -> list[np.ndarray]:
    """Every ``H^f`` as a dense (n, n) matrix, read straight from the CSR arrays of the file format."""
    out = []
    for f in range(len(features.ptr) - 1):
        S = features.index[features.ptr[f]:features.ptr[f + 1]]
        s = len(S)
        B = features.block[features.block_ptr[f]:features.block_ptr[f + 1]].reshape(s, s)
        H = np.zeros((features.n, features.n))
        H[np.ix_(S, S)] = B
        out.append(H)
    return out


# --------------------------------------------------------------------------- measures
def bf_logdet(H: np.ndarray) -> float:
    sign, ld = np.linalg.slogdet(H)
    assert sign > 0
    return float(ld)


def bf_trace_inverse(H: np.ndarray) -> float:
    return float(np.trace(np.linalg.inv(H)))


def bf_spectral(H: np.ndarray) -> float:
    """``lambda_max(H^-1)`` from the eigenvalues of the explicit inverse."""
    return float(np.linalg.eigvalsh(np.linalg.inv(H))[-1])


#: measure name -> (value, sign): the gain of adding ``Hf`` to ``H`` is
#: ``sign * (value(H + Hf) - value(H))``, positive when the measure improves.
BF_MEASURES = {
    "logdet": (bf_logdet, +1.0),
    "trace": (bf_trace_inverse, -1.0),
    "spectral": (bf_spectral, -1.0),
}


def bf_pick(gains: np.ndarray, positions: np.ndarray) -> int:
    """Index of the best gain; gains within TIE_RTOL x |best| tie, lowest position wins."""
    gains = np.asarray(gains, dtype=float)
    best = gains.max()
    tie = np.flatnonzero(gains >= best - TIE_RTOL * max(abs(best), np.finfo(float).tiny))
    return int(tie[np.argmin(np.asarray(positions)[tie])])


def brute_greedy(prior: np.ndarray, Hfs: list[np.ndarray], k: int, measure: str):
    """Greedy that recomputes the measure from scratch with dense matrices for every candidate."""
    value, sign = BF_MEASURES[measure]
    H = np.array(prior, dtype=float)
    remaining = list(range(len(Hfs)))
    picks, gains = [], []
    for _ in range(k):
        v0 = value(H)
        g = np.array([sign * (value(H + Hfs[f]) - v0) for f in remaining])
        j = bf_pick(g, np.array(remaining))
        f = remaining.pop(j)
        H = H + Hfs[f]
        picks.append(f)
        gains.append(float(g[j]))
    return picks, np.array(gains)


def bf_scores(prior: np.ndarray, Hfs: list[np.ndarray]) -> np.ndarray:
    """``r_f = Tr(H(Theta)^-1 (H_tilde / m + H^f))`` (eq. lever_score), dense."""
    m = len(Hfs)
    HT = prior + sum(Hfs)
    HTi = np.linalg.inv(HT)
    return np.array([np.trace(HTi @ (prior / m + Hf)) for Hf in Hfs])


def inv_sqrt(H: np.ndarray) -> np.ndarray:
    w, V = np.linalg.eigh(H)
    return (V / np.sqrt(w)) @ V.T


def bf_certificate(H_full: np.ndarray, H_sel: np.ndarray) -> float:
    """``lambda_min(H(Theta)^-1/2 H(Phi) H(Theta)^-1/2)`` with an explicit inverse square root."""
    R = inv_sqrt(H_full)
    return float(np.linalg.eigvalsh(R @ H_sel @ R)[0])


# --------------------------------------------------------------------------- network
def incidence(W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Incidence matrix C (N x E) and edge weights (E,) of the edges i < j with w_ij > 0."""
    N = W.shape[0]
    cols, w = [], []
    for i in range(N):
        for j in range(i + 1, N):
            if W[i, j] > 0:
                c = np.zeros(N)
                c[i], c[j] = 1.0, -1.0
                cols.append(c)
                w.append(W[i, j])
    C = np.array(cols).T if cols else np.zeros((N, 0))
    return C, np.array(w)


def dense_network(W: np.ndarray) -> np.ndarray:
    """``blkdiag(C_k W_k C_k^T (x) I_3)`` over the steps of a (K, N, N) weight stack."""
    blocks = []
    for Wk in W:
        C, w = incidence(Wk)
        L = C @ np.diag(w) @ C.T
        blocks.append(np.kron(L, np.eye(3)))
    return scipy.linalg.block_diag(*blocks)


# --------------------------------------------------------------------------- motion
def joint_covariance(A: np.ndarray, S0: np.ndarray, Q: np.ndarray, robots: int, horizon: int) -> np.ndarray:
    """Covariance of ``x_{t:t+M}`` as ``T blkdiag(S0, Q, ..., Q) T^T`` with ``x = T [x_t; delta_1; ...]``.

    ``T`` is block lower triangular with ``(I_N (x) A)^(k - j)`` blocks: a construction that
    does not go through the paper's recursion for Sigma_tau at all.
    """
    d = 3 * robots
    At = np.kron(np.eye(robots), A)
    K = horizon + 1
    T = np.zeros((d * K, d * K))
    for k in range(K):
        for j in range(k + 1):
            T[k * d:(k + 1) * d, j * d:(j + 1) * d] = np.linalg.matrix_power(At, k - j)
    D = scipy.linalg.block_diag(S0, *([Q] * horizon))
    return T @ D @ T.T


# --------------------------------------------------------------------------- vision
def skew_by_cross(u: np.ndarray) -> np.ndarray:
    """``U`` with ``U v = u x v``, column by column from np.cross."""
    return np.stack([np.cross(u, e) for e in np.eye(3)], axis=1)


def literal_F_E(positions, camera_rotation, camera_offset, landmark, visible, sigma):
    """The stacked F (3 n_f, n), E (3 n_f, 3) and row sigmas of eq. camera_model_forward."""
    K, N = positions.shape[:2]
    n = 3 * N * K
    sig = np.broadcast_to(np.asarray(sigma, dtype=float), (N,))
    F, E, s = [], [], []
    for k in range(K):
        for i in range(N):
            if not visible[k, i]:
                continue
            R = camera_rotation[k, i]
            centre = positions[k, i] + R @ camera_offset[i]
            u = R.T @ (landmark - centre)
            u /= np.linalg.norm(u)
            J = skew_by_cross(u) @ R.T
            Fk = np.zeros((3, n))
            Fk[:, 3 * (N * k + i):3 * (N * k + i) + 3] = J
            F.append(Fk)
            E.append(-J)
            s.extend([sig[i]] * 3)
    return np.vstack(F), np.vstack(E), np.array(s)


def schur_information(F: np.ndarray, E: np.ndarray, row_sigma: np.ndarray) -> np.ndarray:
    """eq. Hf_mat with a per-row noise: ``F'DF - F'DE (E'DE)^-1 E'DF``, ``D = diag(sigma^-2)``."""
    D = np.diag(row_sigma ** -2.0)
    return F.T @ D @ F - F.T @ D @ E @ np.linalg.inv(E.T @ D @ E) @ E.T @ D @ F


def random_small_scene(rng: np.random.Generator, robots: int, steps: int, landmarks: int, min_views: int = 2):
    """Random positions, rotations, camera offsets, landmarks, visibility (>= min_views each), sigmas."""
    positions = rng.normal(scale=2.0, size=(steps, robots, 3))
    rotations = np.array([[random_rotation(rng) for _ in range(robots)] for _ in range(steps)])
    offsets = rng.normal(scale=0.3, size=(robots, 3))
    lms = rng.normal(scale=2.0, size=(landmarks, 3)) + np.array([0.0, 0.0, 6.0])
    visible = rng.uniform(size=(landmarks, steps, robots)) < 0.6
    for l in range(landmarks):
        if visible[l].sum() < min_views:
            cells = rng.choice(steps * robots, size=min(min_views, steps * robots), replace=False)
            visible[l].flat[cells] = True
    sigma = rng.uniform(0.02, 0.2, robots)
    return positions, rotations, offsets, lms, visible, sigma


def dense_schur_block(fac, f: int) -> np.ndarray:
    """``H^f`` of a :class:`netfeat.scores.SchurFactors` feature by brute force on all ``n`` states:
    ``sum_o scatter(A_o) - U_f U_f^T`` with ``U_f`` (n, r) scattered (eq. Hf_mat's factor form)."""
    n, d = fac.n, fac.block_dim
    H, Uf = np.zeros((n, n)), np.zeros((n, fac.U.shape[2]))
    for o in np.flatnonzero(fac.obs_feature == f):
        k = fac.obs_block[o]
        H[d * k:d * k + d, d * k:d * k + d] += fac.A[o]
        Uf[d * k:d * k + d] = fac.U[o]
    return H - Uf @ Uf.T

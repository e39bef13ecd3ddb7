"""Leverage scores, sampling probabilities, Theorem 2's sample count and the certificate (section V).

With the maximal information ``H(Theta) = H_tilde + sum_f H^f`` (eq. max_info_mat)
split as ``H_tilde^f = H_tilde / |Theta| + H^f`` (eq. indiv_info_mat), the leverage
score of ``f`` is (Definition 1, eq. lever_score)

    r_f = Tr(H(Theta)^-1 H_tilde^f) = Tr(H(Theta)^-1 H_tilde) / |Theta| + Tr(Sigma_SS B_f),

and ``pi_f = r_f / n`` (Remark 1, eq. ind_prob).  Since the ``H_tilde^f`` sum to
``H(Theta)``, ``sum_f r_f = Tr(I_n) = n``.  We compute one inverse ``Sigma`` of
``H(Theta)`` and then only the support blocks ``Sigma_SS``: no dense n x n work
per candidate.  ``H(Theta)`` is assembled by scattering every block into one copy of the
prior (``np.add.at`` on flat positions), inverted in place by Cholesky, and the blocks
``Sigma_SS`` are gathered with one ``take`` per support-size group.  At n = 6,300 the one dense
inverse is about 2 to 3 s on 2 cores, so no sparse or randomized estimate is needed there
(``netfeat bench`` measures it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ._linalg import flat_block_index, spd_inverse
from ._validation import check_float, check_int
from .errors import InputError
from .problem import Problem

__all__ = ["LeverageScores", "leverage_scores", "sample_count", "certificate"]

#: Support-block entries scattered or gathered at once in :func:`leverage_scores`: 4M entries
#: keep each temporary (flat positions, gathered values) at 32 MB at any problem size.
_CHUNK_ENTRIES = 1 << 22


@dataclass(frozen=True)
class LeverageScores:
    """Leverage scores ``r`` (m,) and probabilities ``pi = r / n`` (m,) of a problem's candidates."""

    r: np.ndarray
    pi: np.ndarray
    n: int


def leverage_scores(problem: Problem) -> LeverageScores:
    """Leverage score of every candidate (eq. lever_score) and ``pi_f = r_f / n`` (eq. ind_prob).

    Examples
    --------
    >>> from netfeat.scenarios import random_problem
    >>> p = random_problem(robots=2, horizon=3, landmarks=15, rng=0)
    >>> s = leverage_scores(p)
    >>> bool(abs(s.r.sum() - p.n) < 1e-8 * p.n)
    True
    """
    m = problem.m
    if m == 0:
        raise InputError("The problem has no candidate features; there is nothing to score.")
    fs = problem.features
    n = problem.n
    # Chunks of at most _CHUNK_ENTRIES block entries; their flat positions are computed in the
    # scatter and again in the gather (cheaper than keeping them: fresh memory costs page faults).
    chunks = []
    for g in fs.groups:
        step = max(1, _CHUNK_ENTRIES // (g.size * g.size))
        chunks += [(g, slice(a, a + step)) for a in range(0, len(g.positions), step)]
    # H(Theta) = H_tilde + sum_f H^f (eq. max_info_mat), scattered into one dense copy of the prior.
    H = np.array(problem.prior, dtype=np.float64, order="C", copy=True)
    H_flat = H.reshape(-1)
    for g, rows in chunks:
        np.add.at(H_flat, flat_block_index(g.index[rows], n).ravel(), g.block[rows].ravel())
    sigma = spd_inverse(H, "full information matrix H(Theta)", overwrite=True)
    # Definition 1 spreads Tr(Sigma H_tilde) equally, 1 / |Theta| to each candidate.  With survival
    # probabilities it goes in proportion to p_f instead (p_f / sum_g p_g; the same when all p_f are
    # equal), so a feature with p_f = 0 has r_f = 0 and is never drawn; sum_f r_f = n still holds.
    pw = fs.weights
    tr = float(np.vdot(sigma, problem.prior))
    shared = tr * pw / pw.sum() if pw.sum() > 0 else np.zeros(m)  # (tr * 1) / m: bitwise Definition 1 when p is None
    t = np.zeros(m)
    sigma_flat = sigma.reshape(-1)
    for g, rows in chunks:
        # Tr(Sigma_SS B_f) = sum_ab Sigma_SS[a, b] B_f[a, b]  (both symmetric)
        sig_SS = sigma_flat.take(flat_block_index(g.index[rows], n))
        t[g.positions[rows]] = np.einsum("gab,gab->g", sig_SS, g.block[rows])
    r = shared + t
    return LeverageScores(r=r, pi=r / problem.n, n=problem.n)


def sample_count(n: int, epsilon: float, delta: float) -> int:
    """Theorem 2's number of draws ``q = 2 n ln(n / delta) / epsilon^2``, rounded up.

    Examples
    --------
    >>> sample_count(630, 0.5, 0.5)
    35980
    """
    n = check_int(n, "n", low=1)
    eps = check_float(epsilon, "epsilon", low=0.0, high=1.0, low_open=True, high_open=True)
    dlt = check_float(delta, "delta", low=0.0, high=0.75, low_open=True, high_open=True)
    return int(np.ceil(2.0 * n * np.log(n / dlt) / eps**2))


def certificate(problem: Problem, selected, weights=None, full_information: np.ndarray | None = None) -> float:
    """``lambda_min(H(Theta)^-1/2 H(Phi) H(Theta)^-1/2)``: the worst-direction fraction of information kept.

    It is the smallest generalized eigenvalue of the pencil ``(H(Phi), H(Theta))``; 1 means the
    selection keeps all the information of the candidates in every direction.
    """
    HT = problem.information(None) if full_information is None else full_information
    HP = problem.information(selected, weights)
    return float(scipy.linalg.eigh(HP, HT, eigvals_only=True, subset_by_index=[0, 0], check_finite=False)[0])

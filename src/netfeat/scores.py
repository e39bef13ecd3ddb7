"""Leverage scores, sampling probabilities, Theorem 2's sample count and the certificate (section V).

With the maximal information ``H(Theta) = H_tilde + sum_f H^f`` (eq. max_info_mat)
split as ``H_tilde^f = H_tilde / |Theta| + H^f`` (eq. indiv_info_mat), the leverage
score of ``f`` is (Definition 1, eq. lever_score)::

    r_f = Tr(H(Theta)^-1 H_tilde^f) = Tr(H(Theta)^-1 H_tilde) / |Theta| + Tr(Sigma_SS B_f),

and ``pi_f = r_f / n`` (Remark 1, eq. ind_prob).  Since the ``H_tilde^f`` sum to
``H(Theta)``, ``sum_f r_f = Tr(I_n) = n``.  We compute one inverse ``Sigma`` of
``H(Theta)`` and then only the support blocks ``Sigma_SS``: no dense n x n work
per candidate.  ``H(Theta)`` is assembled by scattering every block into one copy of the
prior (``np.add.at`` on flat positions), inverted in place by Cholesky, and the blocks
``Sigma_SS`` are gathered with one ``take`` per support-size group.  At n = 6,300 the one dense
inverse is about 2 to 3 s on 2 cores, so no sparse or randomized estimate is needed there
(``netfeat bench`` measures it).

Features given in **factor form** (:class:`SchurFactors`: few states, many candidates, each
``H^f = sum_o scatter(A_o) - U_f U_f^T``, the Schur complement of a landmark marginalised out of
per-frame blocks, as a real stereo stream's are) are scored by :func:`schur_leverage_scores` from the
factors alone (also :func:`leverage_scores` of a set holding them, ``FeatureSet.form``), without
forming any ``H^f``: the numbers of the dense path on the blocks to rounding (tested at 1e-12).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse as sp

from ._linalg import blas_threads, flat_block_index, spd_inverse
from ._memory import check_scores_memory
from .errors import InputError
from .features._factor_form import (
    form_block_groups,
    form_information_diagonal,
    form_scores,
    form_support_index,
    scores_on_form,
)
from .features._lowrank import check_full_information
from .kernels import STACKED_MIN_PER_SIZE, score_kernels, stacked_kernels
from .problem import Problem, check_problem
from .validation import RandomLike, check_float, check_int, check_random_state

__all__ = ["LeverageScores", "leverage_scores", "choose_solver", "SOLVERS", "DEFAULT_SKETCH_SIZE", "sample_count", "certificate",
           "SchurFactors", "schur_leverage_scores"]

#: Support-block entries scattered or gathered at once in :func:`leverage_scores`: 4M entries
#: keep each temporary (flat positions, gathered values) at 32 MB at any problem size.
_CHUNK_ENTRIES = 1 << 22

#: Solvers of :func:`leverage_scores`.
SOLVERS = ("auto", "dense", "sparse", "sketch")

#: Below this state dimension ``solver="auto"`` always uses the dense inverse: at the paper's
#: size (n = 630) it is a few milliseconds, and its numbers are the reference.
AUTO_DENSE_MAX_N = 2000

#: ``solver="auto"`` takes the exact sparse path when its block size ``b`` is at most this
#: fraction of ``n``: the block recurrences cost about ``8 n b^2`` flops against ``n^3`` for
#: the dense inverse, so ``b <= n / 4`` is at least twice as fast.
AUTO_SPARSE_MAX_BAND = 0.25

#: Memory (bytes) ``solver="auto"`` allows the exact paths: the dense inverse needs ``8 n^2``
#: bytes; the sparse one ``2 x 8 (2 nb - 1) b^2`` (the blocks and a gather).  Beyond, the sketch.
AUTO_MEMORY_BYTES = 4 << 30

#: Default probes ``k`` of the sketch.  The estimate of ``Tr(Sigma_SS B_f)`` has relative
#: standard deviation at most ``sqrt(2 / k)`` (18 % at 64), and the score ``r_f`` adds the
#: shared term, estimated from all ``n`` states at once: measured median relative errors of
#: ``r_f`` at N = 300 (M = 10, 10 landmarks per robot) were 2.2 % (k = 16), 1.6 % (32) and
#: 1.1 % (64), within the 5 % target with room; the cost grows with k only in the solves.
DEFAULT_SKETCH_SIZE = 64


@dataclass(frozen=True)
class LeverageScores:
    """Leverage scores ``r`` (m,) and probabilities ``pi = r / n`` (m,) of a problem's candidates.

    ``solver`` is the method that computed them ("dense", "sparse" or "sketch") and
    ``sketch_size`` the number of probes of the sketch (None otherwise).

    Parameters
    ----------
    r : (m,) float array
        Leverage scores ``r_f``.
    pi : (m,) float array
        Probabilities ``pi_f = r_f / n``.
    n : int
        State dimension (``sum_f r_f = n``).
    solver : str
        The method that computed them: ``"dense"``, ``"sparse"``, ``"sketch"`` or ``"factor"``.
    sketch_size : int or None
        The number of probes of the sketch (None otherwise).
    """

    r: np.ndarray
    pi: np.ndarray
    n: int
    solver: str = "dense"
    sketch_size: int | None = None


def choose_solver(problem: Problem, order=None) -> str:
    """The solver ``solver="auto"`` uses for ``problem``: "dense", "sparse" or "sketch".

    * ``n < AUTO_DENSE_MAX_N`` (2,000): dense.
    * Otherwise the band of the reverse Cuthill-McKee order of ``H(Theta)`` decides: sparse when
      its block size is at most ``AUTO_SPARSE_MAX_BAND n`` and its blocks fit in
      ``AUTO_MEMORY_BYTES``; else dense when ``8 n^2`` bytes fit; else the sketch.

    Parameters
    ----------
    problem : Problem
        The problem whose ``H(Theta)`` the scores need.
    order : BandOrdering, optional
        Its band ordering, when the caller has computed it already.

    Returns
    -------
    str
        ``"dense"``, ``"sparse"`` or ``"sketch"``.
    """
    n = problem.n
    if n < AUTO_DENSE_MAX_N:
        return "dense"
    if order is None:
        order = problem.ordering
    sparse_bytes = 2 * 8 * (2 * order.nb - 1) * order.b * order.b
    if order.b <= AUTO_SPARSE_MAX_BAND * n and sparse_bytes <= AUTO_MEMORY_BYTES:
        return "sparse"
    if 8 * n * n <= AUTO_MEMORY_BYTES:
        return "dense"
    return "sketch"


def leverage_scores(problem: Problem, solver: str = "auto", sketch_size: int | None = None,
                    rng: RandomLike = None) -> LeverageScores:
    """Leverage score of every candidate (equation lever_score) and ``pi_f = r_f / n`` (equation ind_prob).

    Parameters
    ----------
    problem : Problem
        The candidates and the prior ``H_tilde``; ``H(Theta)`` must be positive definite.
    solver : {"auto", "dense", "sparse", "sketch"}
        * ``"dense"``: one dense Cholesky inverse of ``H(Theta)``; exact.  Features holding a factor
          form (``FeatureSet.form``, without probabilities) are scored on it
          (:func:`schur_leverage_scores`, ``solver`` then ``"factor"``), also under ``"auto"``.
        * ``"sparse"``: block-tridiagonal Cholesky of the banded ``H(Theta)`` and its selected
          inverse (:mod:`netfeat.sparse`); exact, ``O(n b^2)``.
        * ``"sketch"``: ``Tr(Sigma B_f) ~ ||Q L^-1 G_f||^2`` with a ``k x n`` Gaussian ``Q``;
          the shared term ``Tr(Sigma H_tilde)`` with the same probes.  Unbiased; relative
          standard deviation at most ``sqrt(2 / k)`` per score.
        * ``"auto"``: see :func:`choose_solver`.
    sketch_size : int, optional
        ``k`` for the sketch (default :data:`DEFAULT_SKETCH_SIZE`); only with ``solver="sketch"``
        or ``"auto"``.
    rng : None, int or numpy.random.Generator
        Randomness of the sketch.

    Returns
    -------
    LeverageScores
        ``r`` (m,) and ``pi`` (m,), with the solver that computed them.

    Raises
    ------
    InputError
        For a problem that is not a :class:`Problem`, an unknown solver or a bad sketch size.
    NotPositiveDefiniteError
        When ``H(Theta)`` is not positive definite.

    Examples
    --------
    >>> from netfeat.scenarios import random_problem
    >>> p = random_problem(robots=2, horizon=3, landmarks=15, rng=0)
    >>> s = leverage_scores(p)
    >>> bool(abs(s.r.sum() - p.n) < 1e-8 * p.n)
    True
    >>> bool(abs(leverage_scores(p, solver="sparse").r - s.r).max() < 1e-9)
    True
    """
    check_problem(problem, "leverage_scores")
    if solver not in SOLVERS:
        raise InputError(f"Unknown solver {solver!r}; choose one of {', '.join(SOLVERS)}.")
    if sketch_size is not None:
        sketch_size = check_int(sketch_size, "sketch_size", low=1)
        if solver not in ("sketch", "auto"):
            raise InputError(f"'sketch_size' applies to the sketch solver, not to solver={solver!r}.")
    if problem.m == 0:
        raise InputError("The problem has no candidate features; there is nothing to score.")
    check_full_information(problem.prior, problem.features)  # H(Theta) overflowing float64 is refused
    if scores_on_form(problem, solver, AUTO_DENSE_MAX_N):  # features in factor form: score the factors
        return schur_leverage_scores(problem.dense_prior, problem.features.form)
    order = None
    if solver == "auto":
        if problem.n >= AUTO_DENSE_MAX_N:
            order = problem.ordering
        solver = choose_solver(problem, order)
    check_scores_memory(problem.n, solver, DEFAULT_SKETCH_SIZE if sketch_size is None else sketch_size, problem.is_sparse)
    if solver == "dense":
        r = _dense_scores(problem)
        return LeverageScores(r=r, pi=r / problem.n, n=problem.n, solver="dense")
    if solver == "sparse":
        r = _sparse_scores(problem, order)
        return LeverageScores(r=r, pi=r / problem.n, n=problem.n, solver="sparse")
    k = DEFAULT_SKETCH_SIZE if sketch_size is None else sketch_size
    r = _sketch_scores(problem, k, check_random_state(rng), order)
    return LeverageScores(r=r, pi=r / problem.n, n=problem.n, solver="sketch", sketch_size=k)


def _shared_term(tr: float, problem: Problem) -> np.ndarray:
    """Each candidate's share of ``Tr(Sigma H_tilde)`` (equation indiv_info_mat), (m,).

    Definition 1 spreads it equally, ``1 / |Theta|`` to each candidate.  With survival probabilities
    it goes in proportion to ``p_f`` instead (``p_f / sum_g p_g``; the same when all ``p_f`` are equal),
    so a feature with ``p_f = 0`` has ``r_f = 0`` and is never drawn, and ``sum_f r_f = n`` still holds.
    Without probabilities ``tr * 1 / m`` is bitwise Definition 1's ``tr / m``.
    """
    pw = problem.features.weights
    total = pw.sum()
    return tr * pw / total if total > 0 else np.zeros(problem.m)


def _dense_scores(problem: Problem) -> np.ndarray:
    """Exact scores from one dense inverse (the reference; unchanged numbers)."""
    fs = problem.features
    if score_kernels() is not None and not _stacked(fs):
        return _dense_scores_fused(problem)
    m = problem.m
    n = problem.n
    prior = problem.dense_prior
    # Chunks of at most _CHUNK_ENTRIES block entries; their flat positions are computed in the
    # scatter and again in the gather (cheaper than keeping them: fresh memory costs page faults).
    chunks = []
    for g in fs.groups:
        step = max(1, _CHUNK_ENTRIES // (g.size * g.size))
        chunks += [(g, slice(a, a + step)) for a in range(0, len(g.positions), step)]
    # H(Theta) = H_tilde + sum_f H^f (eq. max_info_mat), scattered into one dense copy of the prior.
    H = np.array(prior, dtype=np.float64, order="C", copy=True)
    kern = stacked_kernels()
    if kern is not None:  # the compiled scatter and gather, one call per size
        for g in fs.groups:  # the lower triangle, all spd_inverse reads: bitwise np.add.at's sums there
            kern.scatter_group(H, g.index, g.block, True)
    else:
        for g, rows in chunks:
            np.add.at(H.reshape(-1), flat_block_index(g.index[rows], n).ravel(), g.block[rows].ravel())
    sigma = spd_inverse(H, "full information matrix H(Theta)", overwrite=True)
    shared = _shared_term(float(np.vdot(sigma, prior)), problem)  # Tr(Sigma H_tilde), spread over Theta
    t = np.zeros(m)
    sigma_flat = sigma.reshape(-1)
    for g, rows in chunks:
        # Tr(Sigma_SS B_f) = sum_ab Sigma_SS[a, b] B_f[a, b]  (both symmetric)
        if kern is not None:  # the same values as take's, without the flat positions
            sig_SS = kern.gather_group(sigma, g.index[rows])
        else:
            sig_SS = sigma_flat.take(flat_block_index(g.index[rows], n))
        t[g.positions[rows]] = np.einsum("gab,gab->g", sig_SS, g.block[rows])
    return shared + t


def _stacked(fs) -> bool:
    """Whether the per-size kernels beat the flat pass: the blocks are stacked by size already
    (:attr:`FeatureSet.groups` built) with at least ``kernels.STACKED_MIN_PER_SIZE`` features a size."""
    return fs.stacked and len(fs) >= STACKED_MIN_PER_SIZE * max(1, len(fs.groups))


def _group_order(fs) -> np.ndarray:
    """The features in the order of :attr:`FeatureSet.groups` (the numpy path's order of addition)."""
    if fs.stacked:  # stacked already (maybe by FeatureSet.from_groups): their order
        return np.concatenate([g.positions for g in fs.groups]) if fs.groups else np.zeros(0, dtype=np.int64)
    return np.argsort(fs.sizes, kind="stable")  # groups by increasing size, positions increasing


def _dense_scores_fused(problem: Problem) -> np.ndarray:
    """:func:`_dense_scores` with the compiled kernels over the whole feature set: bitwise its scores.

    One scatter of every block into the lower triangle (all ``spd_inverse`` reads) in the numpy
    path's order, and one pass of gathers and traces in ``einsum``'s order of summation
    (:mod:`netfeat.kernels._scores`); where this numpy's ``einsum`` sums otherwise, the traces
    stay ``einsum`` on the compiled gathers.
    """
    kern, per_size = score_kernels(), stacked_kernels()
    assert kern is not None and per_size is not None
    fs, prior = problem.features, problem.dense_prior
    order, w, scaled = _group_order(fs), fs.weights, fs.probability is not None
    H = np.array(prior, dtype=np.float64, order="C", copy=True)  # H(Theta) (eq. max_info_mat)
    kern.scatter_lower(H, order, fs.ptr, fs.index, fs.block_ptr, fs.block, w, scaled)
    sigma = spd_inverse(H, "full information matrix H(Theta)", overwrite=True)
    shared = _shared_term(float(np.vdot(sigma, prior)), problem)  # Tr(Sigma H_tilde), spread over Theta
    bufsize = int(np.getbufsize())
    if kern.einsum_order_holds(bufsize):  # Tr(Sigma_SS B_f) (eq. lever_score)
        t = kern.traces(sigma, order, fs.ptr, fs.index, fs.block_ptr, fs.block, w, scaled, _CHUNK_ENTRIES, bufsize)
    else:
        t = np.zeros(problem.m)
        for g in fs.groups:
            step = max(1, _CHUNK_ENTRIES // (g.size * g.size))
            for a in range(0, len(g.positions), step):
                sig_SS = per_size.gather_group(sigma, g.index[a:a + step])
                t[g.positions[a:a + step]] = np.einsum("gab,gab->g", sig_SS, g.block[a:a + step])
    return shared + t.view(np.float64)


def _sparse_scores(problem: Problem, order=None) -> np.ndarray:
    """Exact scores from the selected inverse of the block-tridiagonal ``H(Theta)``."""
    from .sparse import assemble

    prior = sp.csr_matrix(problem.prior)
    bt = assemble(prior, problem.features, order if order is not None else problem.ordering)
    bt.selected_inverse()
    pc = prior.tocoo()
    # Tr(Sigma H_tilde) = sum over the prior's entries of Sigma_ij H_ij (all inside the band).
    shared = _shared_term(float(np.dot(bt.gather(pc.row, pc.col), pc.data)), problem)
    t = bt.support_traces(problem.features)  # Tr(Sigma_SS B_f) (eq. lever_score)
    return shared + t


def _sketch_scores(problem: Problem, k: int, gen: np.random.Generator, order=None) -> np.ndarray:
    """Sketched scores: ``Sigma ~ W^T W`` with ``W^T = L^-T Q^T`` and ``E[Q^T Q] = I``.

    Parameters
    ----------
    problem : Problem
        The problem (its prior is made CSR; the banded Cholesky of ``H(1)`` gives ``L``).
    k : int
        Sketch size: the number of Gaussian probes (columns of ``Q^T``).
    gen : numpy.random.Generator
        Draws the probes.
    order : optional
        State ordering of the banded factor (default ``problem.ordering``).

    Returns
    -------
    (m,) float array
        ``r_f ~ Tr(W H^f W^T)`` plus the prior's share, the same probes for every feature.
    """
    from .sparse import assemble, sketch_traces

    prior = sp.csr_matrix(problem.prior)
    bt = assemble(prior, problem.features, order if order is not None else problem.ordering).factor()
    o = bt.order
    Qt = gen.standard_normal((problem.n, k)) / np.sqrt(k)  # Q^T in state order: E[Q^T Q] = I_n
    Z = np.zeros((o.nb * o.b, k))
    Z[o.inv] = Qt
    del Qt
    WT = bt.solve_transposed_factor(Z)[o.inv]  # (n, k), rows in state order
    del Z, bt
    # Tr(Sigma H_tilde) ~ Tr(W H_tilde W^T), with the same probes.
    shared = _shared_term(float(np.sum(WT * (prior @ WT))), problem)
    return shared + sketch_traces(WT, problem.features)  # Tr(W_S B_f W_S^T), from factors where stored so


@dataclass(frozen=True)
class SchurFactors:
    """Features in factor form on ``blocks`` state blocks of ``block_dim`` states each.

    Feature ``f`` is observed ``o = 1..n_f`` times, each observation on one state block ``k_o``,
    and ``H^f = blkdiag_o(A_o) - U_f U_f^T`` on its blocks, with ``U_f`` the ``U_o`` stacked: the
    information of observations ``z_o = F_o x_{k_o} + E_o p + noise`` once the unknown ``p`` is
    marginalised, ``A_o = F_o^T F_o / sigma^2``, ``U_o = F_o^T E_o L / sigma^2`` with
    ``L L^T = S^-1`` (eq. Hf_mat; :func:`netfeat.models.stereo.stereo_factors` builds them).

    With the observation factors (optional) ``A_o = G_o^T G_o``, ``U_o = G_o^T V_o``, ``Q_f = I - V_f^T V_f``
    (``G_o = F_o / sigma``, ``V_o = E_o L / sigma``, ``Q_f = L^T P_f L``): ``H^f = G_f^T (I - V_f V_f^T) G_f``,
    ``G_f = blkdiag_o(G_o)``: the greedy log det works in ``q n_f`` rows, not ``d n_f`` states (``LogDetObjective``).

    Parameters
    ----------
    m : int
        Number of features.
    blocks, block_dim : int
        ``K`` state blocks of ``d`` states: ``n = K d`` (state ``d k + j`` is component ``j`` of block ``k``).
    obs_feature, obs_block : (n_obs,) int arrays
        Feature (``0..m-1``) and state block of each observation, grouped by feature (a feature's
        observations contiguous, on distinct blocks in increasing order), every feature observed.
    A : (n_obs, d, d) float array
        ``A_o``, each observation's information on its block.
    U : (n_obs, d, r) float array
        ``U_o``, each observation's share of the low-rank correction ``U_f U_f^T``.
    G, V, Q : (n_obs, q, d), (n_obs, q, r), (m, r, r) float arrays, optional
        The observation factors (above); the factor-form greedy needs all three.
    """

    m: int
    blocks: int
    block_dim: int
    obs_feature: np.ndarray
    obs_block: np.ndarray
    A: np.ndarray
    U: np.ndarray
    G: np.ndarray | None = None
    V: np.ndarray | None = None
    Q: np.ndarray | None = None

    @property
    def n(self) -> int:
        """The state dimension ``K d``."""
        return self.blocks * self.block_dim

    @property
    def has_observation_factors(self) -> bool:
        """Whether ``G``, ``V`` and ``Q`` are given (the factor-form greedy needs them)."""
        return all(x is not None for x in (self.G, self.V, self.Q))

    def observation_ptr(self) -> np.ndarray:
        """(m+1,) int64: the observations of feature ``f`` are rows ``ptr[f]:ptr[f+1]``.

        Returns
        -------
        (m+1,) int64 array
            ``ptr``, with ``ptr[0] = 0`` and ``ptr[m] = n_obs`` (the rows of ``obs_feature``,
            ``A``, ``U``, ...).
        """
        return np.searchsorted(self.obs_feature, np.arange(self.m + 1)).astype(np.int64)

    def support(self) -> tuple[np.ndarray, np.ndarray]:
        """``(ptr (m+1,), index (sum s_f,))`` of the features' supports, in the layout of
        :class:`~netfeat.FeatureSet`: ``s_f = d n_f`` states, sorted (the blocks increase).

        Returns
        -------
        ptr : (m+1,) int64 array
            Feature ``f``'s states are ``index[ptr[f]:ptr[f+1]]`` (``ptr = d`` times :meth:`observation_ptr`).
        index : (sum s_f,) int array
            The states of each observed block ``k_o``, ``d k_o .. d k_o + d - 1``, feature by feature.
        """
        return self.block_dim * self.observation_ptr(), form_support_index(self)

    def block_groups(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """The blocks ``H^f = blkdiag(A_o) - U_f U_f^T`` by observation count, increasing: ``(positions (g,),
        index (g, s), block (g, s, s))`` each (as ``FeatureSet.from_groups`` takes them).

        Returns
        -------
        list of ((g,) int array, (g, s) int array, (g, s, s) float array)
            One group per observation count ``n_f`` (``s = d n_f``): the ``g`` features' positions,
            their supports and their dense blocks ``H^f``.
        """
        return form_block_groups(self)

    def information_diagonal(self) -> np.ndarray:
        """``diag(sum_f H^f)`` (n,) from the factors: ``diag(A_o) - rowsum(U_o^2)``, scattered; inf on overflow.

        Returns
        -------
        (n,) float array
            The diagonal of the features' summed information, state by state (0 on a state no
            feature observes).
        """
        return form_information_diagonal(self)


def schur_leverage_scores(prior: np.ndarray, factors: SchurFactors) -> LeverageScores:
    """Leverage scores ``r_f`` (equation lever_score) of features in factor form, without forming any ``H^f``.

    ``H(Theta) = H_tilde + sum_o scatter(A_o) - U U^T`` with ``U`` (n, r m) the features' ``U_f``
    side by side, so one (n x r m) product builds it; then ``r_f = Tr(Sigma H_tilde) / m +
    sum_o Tr(Sigma_{k_o k_o} A_o) - ||L_Sigma^T U_f||^2``: the numbers of :func:`leverage_scores`
    on ``Problem(prior, schur_feature_set(factors))`` (to rounding), at ``O(n^2 r m)`` instead of
    ``O(sum_f s_f^2)`` memory traffic for the blocks.  BLAS on one thread: at a stream frame's few states
    (n = 66) switching threads on a busy machine cost more than the products.

    Parameters
    ----------
    prior : (n, n) float array
        ``H_tilde``, positive definite.
    factors : SchurFactors
        The features in factor form, on ``n = blocks * block_dim`` states.

    Returns
    -------
    LeverageScores
        ``solver`` is ``"factor"``.
    """
    n, m, prior = factors.n, factors.m, np.asarray(prior, dtype=float)
    if prior.shape != (n, n):
        raise InputError(f"'prior' must have shape ({n}, {n}) (the factors' state dimension); got {prior.shape}.")
    if m == 0:
        raise InputError("The problem has no candidate features; there is nothing to score.")
    with blas_threads(1):
        scores = form_scores(prior, factors)
    return LeverageScores(r=scores, pi=scores / n, n=n, solver="factor")


def sample_count(n: int, epsilon: float, delta: float) -> int:
    """Theorem 2's number of draws ``q = 2 n ln(n / delta) / epsilon^2``, rounded up.

    Parameters
    ----------
    n : int
        State dimension.
    epsilon : float
        Relative accuracy in (0, 1).
    delta : float
        Failure probability in (0, 1).

    Returns
    -------
    int
        ``q``.

    Examples
    --------
    >>> sample_count(630, 0.5, 0.5)
    35980
    """
    n = check_int(n, "n", low=1)
    eps = check_float(epsilon, "epsilon", low=0.0, high=1.0, low_open=True, high_open=True)
    dlt = check_float(delta, "delta", low=0.0, high=0.75, low_open=True, high_open=True)
    return int(np.ceil(2.0 * n * np.log(n / dlt) / eps**2))


def certificate(problem: Problem, selected, weights=None, full_information: np.ndarray | None = None,
                selected_information: sp.spmatrix | None = None) -> float:
    """``lambda_min(H(Theta)^-1/2 H(Phi) H(Theta)^-1/2)``: the worst-direction fraction of information kept.

    It is the smallest generalized eigenvalue of the pencil ``(H(Phi), H(Theta))``; 1 means the
    selection keeps all the information of the candidates in every direction.
    ``selected_information``: ``H(Phi)`` of a sparse problem when the caller has built it already.

    Parameters
    ----------
    problem : Problem
        The problem whose candidates define ``H(Theta)``.
    selected : (k,) int array
        Positions of the chosen candidates.
    weights : (k,) float array, optional
        Multiplier of each chosen ``H^f`` (a sampler's reweighting); 1 when None.
    full_information : (n, n) float array, optional
        ``H(Theta)`` when the caller has built it already.
    selected_information : (n, n) scipy.sparse matrix, optional
        ``H(Phi)`` of a sparse problem when the caller has built it already.

    Returns
    -------
    float
        The certificate, in [0, 1] up to rounding.
    """
    check_problem(problem, "certificate")
    if problem.is_sparse and full_information is None:
        return _sparse_certificate(problem, selected, weights, selected_information)
    HT = problem.information(None) if full_information is None else full_information
    HP = problem.information(selected, weights)
    return float(scipy.linalg.eigh(HP, HT, eigvals_only=True, subset_by_index=[0, 0], check_finite=False)[0])


def _sparse_certificate(problem: Problem, selected, weights=None, selected_information=None) -> float:
    """:func:`certificate` of a sparse problem (:func:`netfeat.measures.sparse.sparse_certificate`), never a dense matrix."""
    from .measures.sparse import sparse_certificate

    HP = problem.information_sparse(selected, weights) if selected_information is None else selected_information
    return sparse_certificate(problem.prior, problem.features, HP, problem.ordering)

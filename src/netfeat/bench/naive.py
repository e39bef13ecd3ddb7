"""The naive dense reference of the fast paths, for the benchmark's speed-ups and for the tests.

Every ``H^f`` as a dense ``n x n`` matrix from the paper's stacked model (eq. Hf_mat, through
:func:`netfeat.models.vision.stacked_model`), leverage scores as ``Tr(H(Theta)^-1 H~^f)`` with
dense matrices (eq. lever_score), and greedy selection that recomputes the measure from
scratch for every candidate (with the library's tie rule,
:func:`netfeat.selection.pick_best`).  ``netfeat bench`` times the fast paths against these,
and ``tests/test_fast_vs_naive.py`` checks that both give the same numbers and picks at the
benchmark's sizes.

The split with ``tests/reference.py``: that file is the *independent* brute force of the
paper's formulas for the unit tests, written with plain numpy/scipy and no library code, on
small instances (N <= 3, M <= 4).  This module may use the library's own building blocks
(the stacked model, the measures, the tie rule) because it checks the fast low-rank paths
against the same model computed densely, at sizes where the brute force would be too slow.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

__all__ = ["naive_feature_information", "naive_leverage_scores", "naive_greedy", "CHECK_RTOL"]

#: Relative agreement required between the fast and the naive paths: ``max |fast - naive|``
#: over ``max |naive|`` for the ``H^f`` blocks, the leverage scores and the greedy gains.
CHECK_RTOL = 1e-9


def naive_feature_information(scene) -> list[np.ndarray]:
    """Every landmark's ``H^f`` as a dense ``(n, n)`` matrix from the stacked model (equation Hf_mat).

    ``H^f = F^T D F - F^T D E (E^T D E)^-1 E^T D F`` with ``D = diag(sigma^-2)`` and the
    literal ``F``, ``E`` of :func:`~netfeat.models.vision.stacked_model`.

    Parameters
    ----------
    scene : Scene
        The scene.

    Returns
    -------
    list of (n, n) float arrays
        ``H^f`` of every landmark of the scene.
    """
    from ..models.vision import stacked_model

    out = []
    for l in range(len(scene.landmarks)):
        F, E, sd = stacked_model(scene.positions, scene.camera_rotation, scene.camera_offset, scene.landmarks[l],
                                 scene.visible[l], scene.sigma_vision)
        D = sd**-2
        FtD = F.T * D
        H = FtD @ F - (FtD @ E) @ np.linalg.solve((E.T * D) @ E, E.T * D @ F)
        out.append(0.5 * (H + H.T))
    return out


def naive_leverage_scores(prior: np.ndarray, dense: "list[np.ndarray] | Callable[[int], np.ndarray]",
                          m: int | None = None, probability: np.ndarray | None = None) -> np.ndarray:
    """``r_f = Tr(H(Theta)^-1 H~^f)`` with ``H~^f = H_tilde / m + H^f`` (equation lever_score), all dense.

    With survival ``probability`` p (the ``H^f`` given already scaled by ``p_f``), the shared term
    is ``H_tilde p_f / sum_g p_g`` instead of ``H_tilde / m``, as in :func:`netfeat.leverage_scores`.

    ``dense`` is the list of dense ``H^f`` or a function ``f -> H^f`` (then ``m`` is needed; the
    matrices are made twice, once for ``H(Theta)`` and once for the traces, so that only one is
    held at a time).  ``H(Theta)^-1`` by ``numpy.linalg.inv``; each trace as ``sum(Sigma * H~^f)``,
    the O(n^2) form of ``Tr(Sigma H~^f)`` for symmetric matrices (cheaper than the product, so
    the speed-ups reported against it are conservative).

    Parameters
    ----------
    prior : (n, n) float array
        ``H_tilde``.
    dense : list of (n, n) float arrays, or callable
        The dense ``H^f``, or ``f -> H^f``.
    m : int, optional
        Number of features (needed with a callable).
    probability : (m,) float array, optional
        Survival probabilities ``p_f``.

    Returns
    -------
    (m,) float array
        ``r_f``.
    """
    get = dense if callable(dense) else dense.__getitem__
    m = len(dense) if m is None and not callable(dense) else m
    assert m is not None, "give m with a function of f"
    H = prior.copy()
    for f in range(m):
        H += get(f)
    sigma = np.linalg.inv(H)
    share = np.full(m, 1.0 / m) if probability is None else np.asarray(probability, float) / np.sum(probability)
    return np.array([float(np.sum(sigma * (prior * share[f] + get(f)))) for f in range(m)])


def naive_greedy(prior: np.ndarray, dense: "list[np.ndarray] | Callable[[int], np.ndarray]", budget: int,
                 measure: str = "logdet", m: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Greedy selection that recomputes the measure from scratch for every candidate.

    ``measure`` is ``"logdet"`` (gain ``log det(H + H^f) - log det H``) or ``"trace"`` (gain
    ``Tr(H^-1) - Tr((H + H^f)^-1)``), each by a dense Cholesky of ``H + H^f``.  ``dense`` is
    the list of dense ``H^f`` or a function ``f -> H^f`` (then ``m`` is needed).  Ties go to
    the lowest position, as in :func:`netfeat.selection.pick_best`.  Returns (picks, gains).

    Parameters
    ----------
    prior : (n, n) float array
        ``H_tilde``.
    dense : list of (n, n) float arrays, or callable
        The dense ``H^f``, or ``f -> H^f``.
    budget : int
        ``k``.
    measure : {"logdet", "trace"}
        The objective.
    m : int, optional
        Number of features (needed with a callable).

    Returns
    -------
    picks : (k,) int array
        The chosen positions, in pick order.
    gains : (k,) float array
        The gain of each pick.
    """
    from ..measures import logdet, trace_inverse
    from ..selection import pick_best

    get = dense if callable(dense) else dense.__getitem__
    m = len(dense) if m is None and not callable(dense) else m
    assert m is not None, "give m with a function of f"
    value = logdet if measure == "logdet" else (lambda H: -trace_inverse(H))
    H = prior.copy()
    remaining = np.arange(m)
    chosen, gains = [], []
    for _ in range(budget):
        now = value(H)
        g = np.array([value(H + get(int(f))) - now for f in remaining])
        j = int(pick_best(g, remaining))
        f = int(remaining[j])
        H = H + get(f)
        chosen.append(f)
        gains.append(float(g[j]))
        remaining = np.delete(remaining, j)
    return np.array(chosen, dtype=np.int64), np.array(gains)

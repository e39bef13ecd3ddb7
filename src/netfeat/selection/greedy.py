"""Greedy selectors: exact greedy, lazy greedy (Minoux) and stochastic greedy (Mirzasoleiman et al.)."""

from __future__ import annotations

import math

import numpy as np

from .._linalg import blas_threads
from ..errors import InputError
from ..measures import MEASURES, Objective, get_objective
from ..problem import Problem
from ..validation import check_float, check_random_state
from .base import TIE_RTOL, Selection, SelectorOption, Timer, check_budget, linalg_refused, pick_best

__all__ = ["Greedy", "LazyGreedy", "StochasticGreedy"]

#: The greedy selectors' objective (a name of :data:`netfeat.measures.MEASURES`; Table I).
MEASURE = SelectorOption("measure", "choice", "logdet", "the objective: log det H(Phi), trace of H(Phi)^-1 or "
                         "lambda_max(H(Phi)^-1) (Table I)", choices=tuple(MEASURES))


def _measure_name(objective) -> str:
    return getattr(objective, "name", type(objective).__name__)


def _pools(problem: Problem) -> list[np.ndarray]:
    """Candidate positions in order of consideration: informative ones, then those without information.

    A feature with survival probability ``p_f = 0`` (or an empty support) adds nothing to
    ``H(Phi)``: its gain is zero, up to the rounding of the spectral oracle, so it could win a
    tie against an informative feature whose gain is also (nearly) zero, and a stochastic-greedy
    subset could hold nothing else.  The greedy selectors take such features only once every
    informative candidate is chosen.  Without probabilities the first pool holds everything.
    """
    fs = problem.features
    live = (fs.weights > 0) & (fs.sizes > 0)
    return [pool for pool in (np.flatnonzero(live), np.flatnonzero(~live)) if len(pool)]


class Greedy:
    """Pick, ``budget`` times, the candidate with the largest gain of the objective.

    The set is exactly the one a from-scratch recomputation of the measure would pick;
    gains come from low-rank updates on the supports (:mod:`netfeat.measures`).  Ties
    (within :data:`~netfeat.selection.base.TIE_RTOL`) go to the lowest position.  Candidates
    without expected information (survival probability ``p_f = 0``) are taken only after every
    informative one, here and in the other greedy selectors.

    Parameters
    ----------
    measure : {"logdet", "trace", "spectral"} or Objective
    """

    name = "greedy"
    options: tuple[SelectorOption, ...] = (MEASURE,)

    def __init__(self, measure: "str | Objective" = "logdet"):
        self.objective = get_objective(measure)

    def _considered(self, remaining: np.ndarray, gen: np.random.Generator) -> np.ndarray:
        """The candidates evaluated at one step (all remaining ones; sorted)."""
        return remaining

    def _params(self, problem: Problem, k: int) -> dict:
        return {"measure": _measure_name(self.objective), "budget": k}

    @linalg_refused
    def select(self, problem: Problem, budget: int | None = None, rng=None) -> Selection:
        """Pick ``budget`` candidates one by one, each with the largest gain given those before it.

        Stops early (and says so in ``params["stopped_early"]``) when no considered candidate
        has a positive gain.

        Parameters
        ----------
        problem : Problem
            The candidates and the prior.
        budget : int
            ``k``, the number of picks.
        rng : None, int or numpy.random.Generator
            The randomness of the candidates considered (stochastic greedy's subsets; unused by
            exact greedy).

        Returns
        -------
        Selection
            The picks in pick order, with their gains and ``params`` (measure, budget).

        Raises
        ------
        InputError
            On a bad budget, or non-finite gains.
        NotPositiveDefiniteError
            When a factorization of ``H(Phi)`` fails in float64 (:func:`~netfeat.selection.base.linalg_refused`).
        """
        k = check_budget(budget, problem)
        gen = check_random_state(rng)
        obj = self.objective
        params = self._params(problem, k)
        with Timer() as t:
            obj.initialize(problem)
            pools = _pools(problem)
            chosen: list[int] = []
            gains: list[float] = []
            for _ in range(k):
                remaining = pools[0]
                cand = self._considered(remaining, gen)
                g = obj.gains(cand)
                j = pick_best(g, cand)
                if not g[j] > 0:  # a zero-gain pick adds nothing: stop early and say so
                    params["stopped_early"] = f"after {len(chosen)} of {k} picks: no considered candidate adds information"
                    break
                f = int(cand[j])
                obj.commit(f)
                chosen.append(f)
                gains.append(float(g[j]))
                pools[0] = remaining[remaining != f]
                if not len(pools[0]):
                    pools.pop(0)
        return Selection(self.name, np.array(chosen, dtype=np.int64), problem, gains=np.array(gains),
                         seconds=t.seconds, params=params)


class LazyGreedy:
    """Minoux's lazy greedy for a submodular objective (log det): the same picks as :class:`Greedy`.

    Stale gains are upper bounds (diminishing returns), so a candidate whose fresh gain
    beats every other bound is the greedy choice; candidates within the tie tolerance are
    all refreshed so the lowest position wins ties exactly as in :class:`Greedy`.

    Parameters
    ----------
    measure : str or Objective
        Only ``"logdet"`` (or its objective), whose gains are submodular.
    """

    name = "lazy-greedy"
    options: tuple[SelectorOption, ...] = (
        SelectorOption("measure", "choice", "logdet", "the objective: logdet only (its gains are submodular)",
                       choices=("logdet",)),)

    def __init__(self, measure: "str | Objective" = "logdet"):
        self.objective = get_objective(measure)
        if not getattr(self.objective, "submodular", False):
            raise InputError(
                f"lazy-greedy needs a submodular measure (logdet); '{_measure_name(self.objective)}' is not. "
                "Use --method greedy for it."
            )

    @linalg_refused
    def select(self, problem: Problem, budget: int | None = None, rng=None) -> Selection:
        """Greedy's picks with lazy refreshes: the same set as :meth:`Greedy.select`, fewer gains computed.

        Parameters
        ----------
        problem : Problem
            The candidates and the prior.
        budget : int
            ``k``, the number of picks.
        rng : None, int or numpy.random.Generator
            Not used (lazy greedy is deterministic); the :class:`~netfeat.selection.Selector` signature.

        Returns
        -------
        Selection
            The picks in pick order, with their gains and ``params`` (measure, budget, and the
            number of gain ``evaluations``).

        Raises
        ------
        InputError
            On a bad budget, or non-finite gains.
        NotPositiveDefiniteError
            When a factorization of ``H(Phi)`` fails in float64 (:func:`~netfeat.selection.base.linalg_refused`).
        """
        k = check_budget(budget, problem)
        obj = self.objective
        with Timer() as t:
            obj.initialize(problem)
            first = obj.gains(np.arange(problem.m))
            pick_best(first, np.arange(problem.m))  # refuses non-finite gains
            chosen, gains, evaluations, stopped = self._rounds(obj, problem, first, k)
        return Selection(self.name, np.array(chosen, dtype=np.int64), problem, gains=np.array(gains),
                         seconds=t.seconds,
                         params={"measure": _measure_name(obj), "budget": k, "evaluations": evaluations,
                                 **({"stopped_early": stopped} if stopped else {})})

    @staticmethod
    def _rounds(obj, problem: Problem, first: np.ndarray, k: int) -> tuple[list[int], list[float], int, str | None]:
        """The lazy rounds: ``(chosen, gains, evaluations, stopped_early or None)``.

        The live candidates are kept in increasing position (``cand``) beside their bounds
        (``bound``) and the round at which each bound was computed (``stamp``): the top of a
        max-heap ordered by (bound, lowest position) is ``argmax(bound)`` (first maximum), so
        the refresh sequence and the picks are those of a heap, without the O(m) Python scans
        of heap entries per refresh.  Candidates without information wait in a reserve until
        the informative ones are all chosen.
        """
        pools = _pools(problem)
        cand = pools.pop(0)
        bound = first[cand].astype(float)
        stamp = np.zeros(len(cand), dtype=np.int64)
        chosen: list[int] = []
        gains: list[float] = []
        evaluations = problem.m
        one = np.zeros(1, dtype=np.int64)
        gain_of = getattr(obj, "gain_of", None)  # a one-candidate fast path (log det), if the objective has one
        compiled = getattr(obj, "refresh_tops", None)  # the refresh loop compiled (log det), if available
        for rnd in range(k):
            if not len(cand):
                cand = pools.pop(0)  # stale bounds (round 0): refreshed below
                bound = first[cand].astype(float)
                stamp = np.zeros(len(cand), dtype=np.int64)
            while True:
                done = compiled(bound, stamp, rnd, cand) if compiled is not None else None
                if done is None:  # the numpy path: refreshes below
                    compiled = None
                    top = int(np.argmax(bound))
                else:  # the stale tops were refreshed in the kernel: the top is fresh
                    top, refreshed = done
                    evaluations += refreshed
                if stamp[top] != rnd:  # stale bound on top: refresh it (and the next stale tops)
                    with blas_threads(1):  # as gains() runs
                        while stamp[top] != rnd:
                            if gain_of is not None:
                                bound[top] = gain_of(int(cand[top]))
                            else:
                                one[0] = cand[top]
                                bound[top] = float(obj.gains(one)[0])
                            stamp[top] = rnd
                            evaluations += 1
                            top = int(np.argmax(bound))
                    continue
                best = float(bound[top])
                tol = TIE_RTOL * max(abs(best), np.finfo(float).tiny)
                # A stale bound that could still tie with `best` must be refreshed too.
                stale = np.flatnonzero((stamp != rnd) & (bound >= best - tol))
                if not len(stale):
                    break
                bound[stale] = obj.gains(cand[stale])
                stamp[stale] = rnd
                evaluations += len(stale)
            if not np.isfinite(best):
                pick_best(np.array([best]), np.array([0]))  # raises the non-finite-gain error
            if not best > 0:  # a zero-gain pick adds nothing: stop early and say so
                return chosen, gains, evaluations, f"after {len(chosen)} of {k} picks: no candidate adds information"
            j = int(np.flatnonzero((stamp == rnd) & (bound >= best - tol))[0])  # lowest position within the tie
            f, g = int(cand[j]), float(bound[j])
            cand, bound, stamp = np.delete(cand, j), np.delete(bound, j), np.delete(stamp, j)
            obj.commit(f)
            chosen.append(f)
            gains.append(g)
        return chosen, gains, evaluations, None


class StochasticGreedy(Greedy):
    """Stochastic greedy (Mirzasoleiman et al., AAAI 2015).

    Each step evaluates a random subset of ``ceil((m / k) ln(1 / epsilon))`` remaining
    candidates (without replacement) and takes the best.  For a monotone submodular
    objective the result is within ``1 - 1/e - epsilon`` of optimal in expectation.

    Parameters
    ----------
    measure : {"logdet", "trace", "spectral"} or Objective
    epsilon : float in (0, 1)
        Accuracy parameter (default 0.1: subsets of about 2.3 m / k).
    """

    name = "stochastic-greedy"
    options: tuple[SelectorOption, ...] = (
        MEASURE,
        SelectorOption("epsilon", "float", 0.1, "accuracy: each step evaluates ceil((m / k) ln(1 / epsilon)) random "
                       "candidates", low=0.0, high=1.0, low_open=True, high_open=True),
    )

    def __init__(self, measure: "str | Objective" = "logdet", epsilon: float = 0.1):
        super().__init__(measure)
        self.epsilon = check_float(epsilon, "epsilon", low=0.0, high=1.0, low_open=True, high_open=True)

    def subset_size(self, m: int, k: int) -> int:
        """``ceil((m / k) ln(1 / epsilon))``, at least 1.

        Parameters
        ----------
        m : int
            The number of candidates.
        k : int
            The budget.

        Returns
        -------
        int
            How many candidates each round draws at random and evaluates.
        """
        return max(1, math.ceil(m / k * math.log(1.0 / self.epsilon)))

    def _params(self, problem: Problem, k: int) -> dict:
        self._size = self.subset_size(problem.m, k)
        return {**super()._params(problem, k), "epsilon": self.epsilon, "subset_size": self._size}

    def _considered(self, remaining: np.ndarray, gen: np.random.Generator) -> np.ndarray:
        return np.sort(gen.choice(remaining, size=min(self._size, len(remaining)), replace=False))

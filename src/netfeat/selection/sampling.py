"""Randomized samplers: leverage-score sampling (Algorithm 1) and the uniform baseline."""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..problem import Problem
from ..scores import SOLVERS, leverage_scores
from ..validation import check_int, check_random_state
from .base import Selection, SelectorOption, Timer, check_budget

__all__ = ["race_keys", "LeverageSampler", "UniformSampler", "draw_distinct", "MAX_DRAWS"]

#: At most this many draws (``draws=q``): Theorem 2's ``q = 2 n ln(n / delta) / epsilon^2`` at the
#: largest problem netfeat handles (n = 33,000, N = 1,000 robots) is 7.3e7 for epsilon = 0.1 and
#: delta = 0.5; 10**8 draws take about a minute, while 10**12 ran on for days.
MAX_DRAWS = 10**8
#: Draws made per vectorised batch in budget mode; any value gives the same picks
#: for a given seed because batches are consumed in order.
_CHUNK = 64


def race_keys(p: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """The exponential race's values ``key_f / p_f``, ``inf`` where ``p_f = 0``; the features with the
    ``k`` smallest values (a stable sort) are the race's ``k`` picks.

    Parameters
    ----------
    p : (m,) float array
        Sampling probabilities (or any non-negative weights).
    keys : (m,) float array
        Positive Exp(1) keys, one per candidate.
    """
    with np.errstate(divide="ignore"):
        return np.where(p > 0, keys / np.where(p > 0, p, 1.0), np.inf)


def draw_distinct(p: np.ndarray, rng: np.random.Generator, budget: int | None, draws: int | None):
    """I.i.d. draws from ``p`` with replacement, keeping first occurrences (docs/paper-notes.md, note 6).

    * ``draws=q``: exactly ``q`` draws (Algorithm 1), stopping early once ``budget`` distinct
      features are held (if a budget is given).
    * ``draws=None``: draw until ``budget`` distinct features are held.

    Returns ``(chosen positions in first-draw order, number of draws, counts per chosen)``.

    Parameters
    ----------
    p : (m,) float array
        Sampling probabilities, summing to 1.
    rng : numpy.random.Generator
        The draws' randomness.
    budget : int or None
        Stop once this many distinct features are held.
    draws : int or None
        The number of draws ``q``; None draws until ``budget``.

    Returns
    -------
    chosen : (k,) int array
        Positions in first-draw order.
    draws : int
        Number of draws made.
    counts : (k,) int array
        How many times each chosen position was drawn.
    """
    p = np.asarray(p, dtype=float)
    support = int(np.count_nonzero(p > 0))
    if support == 0:
        raise InputError("No candidate has non-zero probability (every p_f = 0?); there is nothing to draw.")
    if budget is not None and draws is None and budget > support:
        raise InputError(
            f"Cannot draw {budget} distinct features: only {support} candidates have non-zero probability."
        )
    p = p / p.sum()
    chosen: list[int] = []
    seen: dict[int, int] = {}
    made = 0
    limit = np.inf if draws is None else draws
    while made < limit and (budget is None or len(chosen) < budget):
        batch = int(min(_CHUNK, limit - made))
        for f in rng.choice(len(p), size=batch, p=p):
            made += 1
            f = int(f)
            if f in seen:
                seen[f] += 1
            else:
                seen[f] = 1
                chosen.append(f)
                if budget is not None and len(chosen) >= budget:
                    break
    counts = np.array([seen[f] for f in chosen], dtype=float)
    return np.array(chosen, dtype=np.int64), made, counts


class _Sampler:
    name = "sampler"
    options: tuple[SelectorOption, ...] = (
        SelectorOption("draws", "int", None, "exactly q draws (Algorithm 1), stopping at the budget's distinct "
                       "features when a budget is given too; none: draw until the budget", low=1, high=MAX_DRAWS,
                       none=True),
        SelectorOption("reweight", "bool", False, "Spielman-Srivastava weights: each pick's H^f counted "
                       "count_f / (q pi_f) times"),
        SelectorOption("solver", "choice", "auto", "how leverage scores are computed (auto: by size and sparsity)",
                       choices=SOLVERS, auto="auto"),
        SelectorOption("sketch_size", "int", None, "probes of the sketch solver; none: 64", low=1, none=True),
    )

    def __init__(self, draws: int | None = None, reweight: bool = False, solver: str = "auto",
                 sketch_size: int | None = None):
        self.draws = None if draws is None else check_int(draws, "draws", low=1, high=MAX_DRAWS)
        self.reweight = bool(reweight)
        if solver not in SOLVERS:
            raise InputError(f"Unknown solver {solver!r}; choose one of {', '.join(SOLVERS)}.")
        self.solver = solver
        self.sketch_size = None if sketch_size is None else check_int(sketch_size, "sketch_size", low=1)
        self._rng: np.random.Generator | None = None

    def _probabilities(self, problem: Problem) -> tuple[np.ndarray, np.ndarray | None]:  # pragma: no cover
        """``(sampling weights, leverage scores or None)``."""
        raise NotImplementedError

    def select(self, problem: Problem, budget: int | None = None, rng=None, keys: np.ndarray | None = None) -> Selection:
        """Sample features; see the class docstring for the two modes.

        With ``keys``, budget mode runs an exponential race instead of draws.  With ``keys[f] ~ Exp(1)``
        i.i.d., taking the ``budget`` smallest ``keys[f] / p_f`` is distributed exactly like drawing
        with replacement until ``budget`` distinct features are held (both are successive sampling
        without replacement, in the same order).  Holding the keys of the same landmarks fixed from
        one planning step to the next keeps the samples coherent over time; the case study uses this
        (see :mod:`netfeat.simulation.loop`).

        Parameters
        ----------
        problem : Problem
            The candidates and the prior.
        budget : int, optional
            ``k``, the distinct features to hold; None only with ``draws`` (then every draw is made).
        rng : None, int or numpy.random.Generator
            The draws' randomness (not used by a race on ``keys``).
        keys : (m,) float array, optional
            Positive finite race keys, one per candidate (budget mode only, without ``draws`` or
            ``reweight``).

        Returns
        -------
        Selection
            The picks in first-draw (or race) order, with ``draws``, the ``weights`` of
            ``reweight`` (``counts / (q pi_f)``) and the scores the probabilities came from.

        Raises
        ------
        InputError
            On a bad budget or bad keys, or when fewer than ``budget`` candidates have non-zero
            probability.
        """
        budget = check_budget(budget, problem, allow_none=self.draws is not None)
        gen = check_random_state(rng)
        self._rng = gen
        if keys is not None:
            if self.draws is not None or self.reweight or budget is None:
                raise InputError("keys (exponential race) work in budget mode only, without draws or reweighting.")
            keys = np.asarray(keys, dtype=float)
            if keys.shape != (problem.m,) or np.any(~(keys > 0)) or not np.all(np.isfinite(keys)):
                raise InputError(f"keys must be {problem.m} positive finite numbers, one per candidate.")
        with Timer() as t:
            p, scores = self._probabilities(problem)
            if keys is not None:
                race = race_keys(p, keys)
                order = np.argsort(race, kind="stable")[:budget]
                if not np.all(np.isfinite(race[order])):
                    raise InputError(f"Cannot pick {budget} distinct features: too few have non-zero probability.")
                chosen, made, counts = order.astype(np.int64), None, np.ones(len(order))
            else:
                chosen, made, counts = draw_distinct(p, gen, budget, self.draws)
            weights = None
            if self.reweight:
                # Spielman-Srivastava: each draw adds H^f / (q pi_f); repeats add up.
                pn = p / p.sum()
                weights = counts / (made * pn[chosen])
        return Selection(
            self.name, chosen, problem, seconds=t.seconds, draws=made, weights=weights,
            params=self._params(budget), scores=scores,
        )


    def _params(self, budget) -> dict:
        return {"draws": self.draws, "reweight": self.reweight, "budget": budget}


class LeverageSampler(_Sampler):
    """Algorithm 1: i.i.d. draws from ``pi_f = r_f / n``, duplicates kept once.

    Parameters
    ----------
    draws : int, optional
        ``q``, the number of draws (Algorithm 1).  Without it, draw until ``budget``
        distinct features are held (budget mode).  With both, stop at whichever comes first.
    reweight : bool
        Add each chosen ``H^f`` with weight ``count_f / (q pi_f)`` (Spielman-Srivastava) instead
        of 1.  Off by default, as in the paper's algorithm.
    solver : {"auto", "dense", "sparse", "sketch"}
        How the scores are computed (:func:`~netfeat.scores.leverage_scores`); the sketch draws
        its probes from the selector's ``rng`` before the samples.
    sketch_size : int, optional
        Probes of the sketch.
    """

    name = "leverage"

    def _params(self, budget) -> dict:
        out = super()._params(budget)
        if self.solver != "auto" or self.sketch_size is not None:
            out["solver"] = self.solver
            out["sketch_size"] = self.sketch_size
        return out

    def _probabilities(self, problem):
        sk = self.sketch_size if self.solver in ("auto", "sketch") else None
        r = leverage_scores(problem, solver=self.solver, sketch_size=sk, rng=self._rng).r
        # Scores are non-negative in exact arithmetic; clip rounding below zero.
        return np.maximum(r, 0.0), r


class UniformSampler(_Sampler):
    """Uniform sampling baseline with the same two modes as :class:`LeverageSampler`.

    Parameters
    ----------
    draws : int, optional
        ``q`` draws (Algorithm 1's mode); None draws until the budget is met.
    reweight : bool
        Weight each pick by ``counts / (q p_f)`` (Spielman-Srivastava), as the leverage sampler.
    solver : {"auto", "dense", "sparse", "sketch"}
        How the leverage scores it records are computed (:func:`~netfeat.scores.leverage_scores`).
    sketch_size : int, optional
        Probes of the sketch solver.
    """

    name = "uniform"

    def _probabilities(self, problem):
        return np.ones(problem.m), None

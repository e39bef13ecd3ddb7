"""Decentralized leverage selection: each robot scores and picks its own features,
talking only to the robots within communication range.

The algorithm, per planning step (all rounds synchronous, one message per link and round):

1. **Discovery** (``2 h - 1`` rounds).  Robots flood their neighbour lists, so that each knows
   the link graph up to ``2 h`` hops: its neighbourhood ``N_h(i)`` and, for the blocks it sends,
   ``N_2h(i)``.  The link graph is that of the first step of the window (who is in range now).
2. **Data** (``h`` rounds).  Each robot's package reaches every robot of ``N_h`` exactly once:
   its rows of the prior towards the robots of ``N_2h`` with an id at least its own
   (``outside="condition"``), or its rows of ``Sigma_t``, its process noise and its link weights
   (``outside="marginal"``), and its own observations of every candidate it sees (step, bearing,
   ``1 / sigma_i^2``, ``p_f``; eq. Hf_mat rebuilds ``p_f H^f`` exactly from all observers').
3. **Ownership.**  Robot ``i`` owns a candidate when it has the most observations of it among the
   observers it heard of (ties to the lowest id): the global rule when ``h`` covers the team.
4. **Local scores.**  Robot ``i`` forms the information ``H_i`` of the states ``S`` of
   ``N_h(i)`` (all steps of the window) and factors it once.  Each ``H^f`` is rebuilt from the
   observations of the robots of ``S``; leaving out those of free outside states is exactly the
   Schur complement of ``H^f`` onto ``S``.  The prior:

   * ``outside="condition"``: the prior's sub-block on ``S``: this conditions on the outside
     states (as if they were known), so the local covariance is too small near the boundary.
   * ``outside="marginal"``: the motion prior with ``Sigma_t[S, S]`` and only the links inside
     ``S``.  A Schur complement is monotone, so ``H_i <= (H(Theta)^-1)[S, S]^-1``: the local
     covariance is conservative (never too small), and so is every ``t_f`` whose support lies
     inside ``S`` (tested).

   ``t_f = Tr(Sigma_i B_f)`` for its own candidates (eq. lever_score's second term).
5. **Spanning tree** (about the diameter of the link graph, plus one round).  Robots flood
   ``(leader, depth)`` to build a BFS tree rooted at the lowest id of each connected component
   (:mod:`~netfeat.selection.decentralized.tree`).
6. **Shared term** (twice the tree's depth).  ``r_f = p_f Tr(Sigma H_tilde) / sum_g p_g + t_f`` (eq.
   lever_score, the shared term in proportion to ``p_f`` as :func:`~netfeat.scores.leverage_scores`
   does; ``1 / m`` without survival probabilities) and ``Tr(Sigma H_tilde) = n - sum_f t_f``.  The
   sums ``(robots, sum p_f, sum t_f)`` go up the tree and back down: exact up to rounding.  With
   ``rounds`` set, Metropolis-weighted average consensus on ``(P_i, T_i)`` over that many rounds
   estimates the means instead (``n = 3 K N``; N cancels); exact as ``rounds`` grows (tested).
7. **Budget** (twice the tree's depth).  The central sampler with keys takes the ``k`` smallest
   ``key_f / p_f`` (``p_f = max(r_f, 0)``).  Each robot sends up the ``k`` smallest
   ``(key_f / p_f, position)`` pairs of its subtree (its own merged with its children's); the root
   sends the ``k``-th smallest down as the threshold, and each robot takes its own candidates at
   or below it.  So ``|S| = k`` at every step on a connected link graph, and with the central
   scores (``hops`` at least the diameter, an exact shared term) the picks are exactly
   :class:`~netfeat.selection.LeverageSampler`'s with the same keys (tested).  On a disconnected
   graph each component of ``N_c`` robots takes ``floor(k N_c / N)``: ``|S| <= k``.  Without
   coherent keys each robot draws Exp(1) keys for its own candidates from its own stream: the
   race over the team is then distributed exactly as Algorithm 1's draws until ``k`` distinct
   features are held.  The old rule stays as the option ``budget_rule="share"``: robot ``i``
   takes ``floor(q_i + U_i)`` picks with ``q_i = k R_i / n`` (its score mass) and ``U_i ~ U(0, 1)``
   its own draw, which is ``k`` only in expectation.  The case study passes the trial seed as
   ``rng`` (:attr:`DecentralizedLeverage.holds_draws_for_run`), so each robot's draws are held for
   the run like the keys.

Each robot is a :class:`Robot` built from a :class:`RobotKnowledge` (what it senses by itself)
and holding no reference to the problem, the other robots or the network: it reads only its
``inbox``.  :class:`MessageNetwork` delivers messages along links only and counts the bytes
(8 per float, 4 per integer or index) and messages each robot sends.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...errors import InputError
from ...problem import Problem
from ...validation import check_int
from ..base import Selection, SelectorOption, Timer, check_budget
from .knowledge import OUTSIDE, RobotKnowledge, knowledge_from_problem, payload_bytes, team_layout
from .robot import Robot

#: At most this many rounds of average consensus (``rounds``): Metropolis consensus on a path of
#: 1,000 robots (spectral gap about pi^2 / N^2 = 1e-5) is within 1e-4 of the mean after about
#: 1e6 rounds; a count beyond is a runaway loop, not a plan a team would follow.
MAX_CONSENSUS_ROUNDS = 10**6
from .team import BUDGET_RULES, MessageNetwork, TeamResult, central_message_cost, run_team

__all__ = [
    "DecentralizedLeverage", "DecentralizedSelection", "RobotKnowledge", "Robot", "MessageNetwork",
    "knowledge_from_problem", "run_team", "TeamResult", "team_layout", "central_message_cost", "payload_bytes",
    "OUTSIDE", "BUDGET_RULES",
]


@dataclass(frozen=True, eq=False)
class DecentralizedSelection(Selection):
    """A :class:`Selection` with the communication cost (``messages``) and the team's outcome.

    Parameters
    ----------
    method, selected, problem, gains, seconds, draws, weights, params, scores : as in Selection
        See :class:`~netfeat.selection.Selection`.
    messages : dict
        The communication cost of the step (bytes, messages and rounds, per robot and in total).
    team : TeamResult or None
        The team's outcome (:func:`~netfeat.selection.decentralized.team.run_team`).
    """

    messages: dict = field(default_factory=dict)
    team: TeamResult | None = field(default=None, repr=False)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary: :meth:`Selection.to_dict <netfeat.selection.Selection.to_dict>` and ``messages``.

        Returns
        -------
        dict
            The summary, JSON types only, with the step's communication cost under ``"messages"``.
        """
        out = super().to_dict()
        out["messages"] = dict(self.messages)
        return out


class DecentralizedLeverage:
    """Leverage sampling computed by the robots themselves, each talking to its neighbours only.

    See the package docstring for the algorithm and :func:`run_team` for the simulation.

    Parameters
    ----------
    hops : int
        Neighbourhood radius ``h`` in hops of the link graph (2).  With ``h`` at least the
        graph's diameter the local scores equal the central ones (tested).
    rounds : int or None
        None (default): the shared score term from exact sums over the spanning tree.  An int:
        from that many rounds of average consensus instead (its error falls geometrically with
        ``rounds``; tested).
    outside : {"condition", "marginal"}
        Treatment of the states outside the neighbourhood (package docstring, step 4).
    budget_rule : {"exact", "share"}
        ``"exact"`` (default): exactly ``k`` picks, the team's ``k`` smallest ``key_f / p_f``.
        ``"share"``: each robot ``floor(q_i + U_i)`` picks (``k`` in expectation).
    """

    name = "decentralized-leverage"
    options: tuple[SelectorOption, ...] = (
        SelectorOption("hops", "int", 2, "neighbourhood radius in hops of the link graph (at most the team's size)",
                       low=1),
        SelectorOption("rounds", "int", None, "rounds of average consensus for the shared score term; none: exact "
                       "sums over the spanning tree", low=0, high=MAX_CONSENSUS_ROUNDS, none=True),
        SelectorOption("outside", "choice", "condition", "the states outside a robot's neighbourhood: conditioned "
                       "on or marginalized", choices=OUTSIDE),
        SelectorOption("budget_rule", "choice", "exact", "exact: the team's k smallest key_f / p_f; share: each "
                       "robot floor(q_i + U_i) picks (k in expectation)", choices=BUDGET_RULES),
    )

    #: The case study passes the trial seed (not a per-step stream) to a selector with this
    #: attribute, so each robot's own random draws are held for the whole run, like the keys.
    holds_draws_for_run = True

    def __init__(self, hops: int = 2, rounds: int | None = None, outside: str = "condition",
                 budget_rule: str = "exact"):
        self.hops = check_int(hops, "hops", low=1)
        self.rounds = None if rounds is None else check_int(rounds, "rounds", low=0, high=MAX_CONSENSUS_ROUNDS)
        if outside not in OUTSIDE:
            raise InputError(f"The 'outside' parameter must be one of {', '.join(OUTSIDE)}; got {outside!r}.")
        if budget_rule not in BUDGET_RULES:
            raise InputError(f"The 'budget_rule' parameter must be one of {', '.join(BUDGET_RULES)}; got {budget_rule!r}.")
        self.outside = outside
        self.budget_rule = budget_rule

    def select(self, problem: Problem, budget: int | None = None, rng=None,
               keys: np.ndarray | None = None) -> DecentralizedSelection:
        """Run one decentralized step; ``keys`` as in :class:`~netfeat.selection.sampling.LeverageSampler`'s ``select``.

        Parameters
        ----------
        problem : Problem
            The team's problem (its scene's team layout gives the robots and their links).
        budget : int, optional
            ``k``, the features the team picks (exactly ``k`` with ``budget_rule="exact"``).
        rng : None, int or numpy.random.Generator
            The robots' randomness (each robot draws from its own stream of it).
        keys : (m,) float array, optional
            Positive finite race keys, one per candidate, held fixed across steps for coherent picks.

        Returns
        -------
        DecentralizedSelection
            The team's picks, the robots' scores, and the step's communication cost.

        Raises
        ------
        InputError
            On a bad budget or bad keys, or ``hops`` above the team's size.
        """
        budget = int(check_budget(budget, problem))  # type: ignore[arg-type]
        if keys is not None:
            keys = np.asarray(keys, dtype=float)
            if keys.shape != (problem.m,) or np.any(~(keys > 0)) or not np.all(np.isfinite(keys)):
                raise InputError(f"keys must be {problem.m} positive finite numbers, one per candidate.")
        robots = team_layout(problem)[0]
        if self.hops > max(1, robots):  # the neighbourhood search is linear in hops: bounded where it is read
            raise InputError(f"The 'hops' parameter must be an int in the range [1, {max(1, robots)}]; got {self.hops}. "
                             f"A team of {robots} robots has a link graph of diameter at most {robots - 1}; more "
                             "hops change nothing.")
        knowledge = knowledge_from_problem(problem)
        with Timer() as tm:
            team = run_team(knowledge, problem.m, budget, self.hops, self.rounds, self.outside, rng, keys,
                            self.budget_rule)
        return DecentralizedSelection(
            self.name, team.selected, problem, seconds=tm.seconds,
            params={"hops": self.hops, "rounds": self.rounds, "outside": self.outside,
                    "budget_rule": self.budget_rule, "budget": budget},
            scores=team.scores, messages=team.messages(), team=team,
        )

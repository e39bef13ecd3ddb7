"""Decentralized leverage selection: each robot scores and picks its own features,
talking only to the robots within communication range.

The algorithm, per planning step (all rounds synchronous, one message per link and round):

1. **Ownership.**  Robot ``i`` owns the candidates it observes most in the window (the most
   (step, robot) pairs in the support of ``H^f``); ties go to the lowest robot id.
2. **Discovery** (``2 h - 1`` rounds).  Robots flood their neighbour lists, so that each knows
   the link graph up to ``2 h`` hops: its neighbourhood ``N_h(i)`` and, for the blocks it sends,
   ``N_2h(i)``.  The link graph is that of the first step of the window (who is in range now).
3. **Data** (``h`` rounds).  Each robot floods one package: its rows of the prior restricted to
   the robots of ``N_2h`` (``outside="condition"``), or its rows of ``Sigma_t``, its process
   noise and its link weights (``outside="marginal"``), and ``H^f`` of the candidates it owns
   (as the bearing and weight of each observation, from which eq. Hf_mat rebuilds it).  After ``h`` rounds robot ``i`` holds the packages of ``N_h(i)``.
4. **Local scores.**  Robot ``i`` forms the information ``H_i`` of the states ``S`` of
   ``N_h(i)`` (all steps of the window) and inverts it once:

   * ``outside="condition"``: ``H_i = H(Theta)[S, S]`` from the known terms: the prior's
     sub-block plus each known ``H^f`` on ``S x S``.  This conditions on the outside states
     (as if they were known), so the local covariance is too small near the boundary.
   * ``outside="marginal"``: every term is replaced by its marginal on ``S`` (the motion prior
     with ``Sigma_t[S, S]``, only the links inside ``S``, the Schur complement of each ``H^f``
     onto ``S``), and unknown terms are dropped.  A Schur complement is monotone, so
     ``H_i <= (H(Theta)^-1)[S, S]^-1``: the local covariance is conservative (never too small),
     and so is every ``t_f`` whose support lies inside ``S`` (tested).

   ``t_f = Tr(Sigma_i B_f)`` on the support inside ``S`` (eq. lever_score's second term).
5. **Shared term by consensus** (``rounds`` rounds).  ``r_f = Tr(Sigma H_tilde) / m + t_f`` and
   ``Tr(Sigma H_tilde) = n - sum_f t_f``, so with ``c_i`` the number of candidates robot ``i``
   owns and ``T_i`` their ``t_f`` sum, ``Tr(Sigma H_tilde) / m = (3 K - mean T) / mean c``
   (``n = 3 K N``; N cancels).  Metropolis-weighted average consensus on ``(c_i, T_i)``
   estimates both means.  Exact as ``rounds`` grows on a connected graph (tested).
6. **Budget.**  The scores of all candidates sum to ``n``, so robot ``i``'s share of the budget
   ``k`` is ``q_i = k R_i / n`` with ``R_i`` its score mass (no further messages; ``n = 3 K N`` is
   known to all).  Robot ``i`` takes ``floor(q_i + U_i)`` picks, ``U_i ~ U(0, 1)`` its own draw,
   at most the candidates it owns: the total is ``k`` in expectation (randomized rounding),
   not always exactly ``k``.  It samples them by Algorithm 1 from ``pi_f ~ r_f`` over its own
   candidates, or by the exponential race on the coherent keys the case study holds.  The case
   study passes the trial seed as ``rng``, so each ``U_i`` is held for the whole run like the keys:
   a robot's share then changes only when its score mass does, and its tracks persist (with a
   fresh ``U_i`` per step the shares flicker; seed 2 of the reduced case study: mean theta 1.47
   against 1.15 held, central leverage 1.11).

Each robot is a :class:`Robot` built from a :class:`RobotKnowledge` (what it senses by itself)
and holding no reference to the problem, the other robots or the network: it reads only its
``inbox``.  :class:`MessageNetwork` delivers messages along links only and counts the bytes
(8 per float, 4 per integer or index) and messages each robot sends.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._validation import check_int
from ..errors import InputError
from ..problem import Problem
from .base import Selection, _Timer, check_budget
from ._robots import MessageNetwork, Robot, TeamResult, central_message_cost, run_team
from ._team import OUTSIDE, RobotKnowledge, knowledge_from_problem, payload_bytes, team_layout

__all__ = [
    "DecentralizedLeverage", "DecentralizedSelection", "RobotKnowledge", "Robot", "MessageNetwork",
    "knowledge_from_problem", "run_team", "TeamResult", "team_layout", "central_message_cost", "payload_bytes",
    "OUTSIDE",
]




# --------------------------------------------------------------------------------------------
# The selector
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class DecentralizedSelection(Selection):
    """A :class:`Selection` with the communication cost (``messages``) and the team's outcome."""

    messages: dict = field(default_factory=dict)
    team: TeamResult | None = field(default=None, repr=False)

    def to_dict(self) -> dict[str, Any]:
        out = super().to_dict()
        out["messages"] = dict(self.messages)
        return out


class DecentralizedLeverage:
    """Leverage sampling computed by the robots themselves, each talking to its neighbours only.

    See the module docstring for the algorithm and :func:`run_team` for the simulation.

    Parameters
    ----------
    hops : int
        Neighbourhood radius ``h`` in hops of the link graph (2).  With ``h`` at least the
        graph's diameter the local scores equal the central ones (tested).
    rounds : int
        Rounds of average consensus for the shared score term (50).  Its error falls
        geometrically with ``rounds`` (tested).
    outside : {"condition", "marginal"}
        Treatment of the states outside the neighbourhood (module docstring, step 4).
    """

    name = "decentralized-leverage"

    #: The case study passes the trial seed (not a per-step stream) to a selector with this
    #: attribute, so each robot's own random draws are held for the whole run, like the keys.
    holds_draws_for_run = True

    def __init__(self, hops: int = 2, rounds: int = 50, outside: str = "condition"):
        self.hops = check_int(hops, "hops", low=1)
        self.rounds = check_int(rounds, "rounds", low=0)
        if outside not in OUTSIDE:
            raise InputError(f"The 'outside' parameter must be one of {', '.join(OUTSIDE)}; got {outside!r}.")
        self.outside = outside

    def select(self, problem: Problem, budget: int | None = None, rng=None,
               keys: np.ndarray | None = None) -> DecentralizedSelection:
        """Run one decentralized step; ``keys`` as in :meth:`LeverageSampler.select`."""
        budget = int(check_budget(budget, problem))  # type: ignore[arg-type]
        if keys is not None:
            keys = np.asarray(keys, dtype=float)
            if keys.shape != (problem.m,) or np.any(~(keys > 0)) or not np.all(np.isfinite(keys)):
                raise InputError(f"keys must be {problem.m} positive finite numbers, one per candidate.")
        knowledge = knowledge_from_problem(problem)
        with _Timer() as tm:
            team = run_team(knowledge, problem.m, budget, self.hops, self.rounds, self.outside, rng, keys)
        return DecentralizedSelection(
            self.name, team.selected, problem, seconds=tm.seconds,
            params={"hops": self.hops, "rounds": self.rounds, "outside": self.outside, "budget": budget},
            scores=team.scores, messages=team.messages(), team=team,
        )

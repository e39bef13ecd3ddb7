"""The figures of merit of decentralized selection, typed (computed by :mod:`~netfeat.experiments.casestudy.decentralized`).

:class:`ScoreErrors` (local scores against central ones, per hops), :class:`MessageCosts` (bytes per
robot per step against N) and :class:`DecentralFigures`, the two a run computes for its report
(``CaseStudy.decentral``).  As JSON (``decentral.json``) each is the object of its fields, in order.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..._records import JsonRecord

__all__ = ["ScoreErrors", "MessageCosts", "DecentralFigures"]


@dataclass(frozen=True)
class ScoreErrors(JsonRecord):
    """Relative errors ``|r_f^loc - r_f| / r_f`` of the robots' local scores, one entry per ``hops``.

    Attributes
    ----------
    hops : list of int
    median, p90 : list of float
        Median and 90th percentile over every candidate of every problem (the robots' shared term).
    median_t : list of float
        Median error of the neighbourhood term ``t_f`` alone, with the exact shared term.
    problems : int
        Planning problems with candidates.
    rounds : int or None
        Consensus rounds of the shared term (None: the tree sums).
    outside : str
        What a robot assumes outside its neighbourhood.
    """

    hops: list[int]
    median: list[float]
    p90: list[float]
    median_t: list[float]
    problems: int
    rounds: int | None
    outside: str


@dataclass(frozen=True)
class MessageCosts(JsonRecord):
    """Bytes (and messages) per robot per step against N, decentralized and central, means over seeds.

    Attributes
    ----------
    robots : list of int
        The team sizes N.
    horizon, comm_range, hops
        The scenes' horizon and communication range, the robots' hops.
    decentralized, central, centre_in : list of float
        Bytes per robot per step of decentralized-leverage, of the central method relayed to a centre,
        and the bytes into that centre.
    candidates_per_robot, degree, messages : list of float
        Candidates per robot, mean link degree, decentralized messages per robot per step.
    """

    robots: list[int]
    horizon: int
    comm_range: float
    hops: int
    decentralized: list[float]
    central: list[float]
    centre_in: list[float]
    candidates_per_robot: list[float]
    degree: list[float]
    messages: list[float]


@dataclass(frozen=True)
class DecentralFigures(JsonRecord):
    """The run report's decentralized figures of merit (:func:`~.decentralized.report_figures_of_merit`)."""

    errors: ScoreErrors
    costs: MessageCosts

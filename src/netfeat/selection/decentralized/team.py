"""One planning step of the whole team: the network that carries the robots' messages, the
phases in order, and the cost a central selector would have over the same links
(see :mod:`netfeat.selection.decentralized`)."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ...validation import check_random_state
from .knowledge import INT_BYTES, RobotKnowledge, encode_block, payload_bytes
from .robot import Robot
from .tree import hop_distances, merge_smallest

__all__ = ["MessageNetwork", "TeamResult", "run_team", "central_message_cost", "BUDGET_RULES"]

#: How the team meets the budget: ``"exact"`` (the ``k`` smallest ``key_f / p_f`` of the team, by a
#: threshold found over the spanning tree) or ``"share"`` (each robot ``floor(q_i + U_i)`` picks).
BUDGET_RULES = ("exact", "share")


class MessageNetwork:
    """Synchronous rounds: delivers each robot's outbox to its neighbours' inboxes, counting the cost.

    A message to a robot that is not a neighbour is refused: robots talk over links only.

    Parameters
    ----------
    robots : list of Robot
        The team, in robot order; the links are each robot's ``knowledge.neighbours``.
    """

    def __init__(self, robots: list[Robot]):
        self._robots = {r.id: r for r in robots}
        self.bytes = {r.id: 0 for r in robots}
        self.messages = {r.id: 0 for r in robots}
        self.rounds = 0
        self.phase = "setup"
        self.phase_bytes: dict[str, dict[int, int]] = {}  # phase -> robot -> bytes
        self.phase_rounds: dict[str, int] = {}

    def deliver(self) -> None:
        """One synchronous round: every outbox to its receivers' inboxes, counting bytes and messages.

        Raises
        ------
        RuntimeError
            When a robot addresses a robot that is not its neighbour.
        """
        sizes: dict[int, int] = {}  # the same payload sent to several neighbours is sized once
        for r in self._robots.values():
            for to, payload in r.outbox.items():
                if to not in r.neighbours:
                    raise RuntimeError(f"robot {r.id} tried to message {to}, which is out of range")
                self._robots[to].inbox.append((r.id, payload))
                if id(payload) not in sizes:
                    sizes[id(payload)] = payload_bytes(payload)
                self.bytes[r.id] += sizes[id(payload)]
                per = self.phase_bytes.setdefault(self.phase, {})
                per[r.id] = per.get(r.id, 0) + sizes[id(payload)]
                self.messages[r.id] += 1
            r.outbox = {}
        self.rounds += 1
        self.phase_rounds[self.phase] = self.phase_rounds.get(self.phase, 0) + 1


@dataclass
class TeamResult:
    """Outcome of one decentralized step.

    Parameters
    ----------
    selected : (k',) int array
        Chosen candidate positions.  With the ``"exact"`` rule, in increasing ``key_f / p_f`` (the
        central race's order) and ``k' = k`` on a connected link graph; with ``"share"``, robot by
        robot and ``k' = k`` only in expectation.
    scores : (m,) float array
        Local leverage scores ``r_f`` (by each candidate's owner).
    t : (m,) float array
        Their second term ``Tr(Sigma_i B_f)``.
    owner : (m,) int array
        The robot that owns each candidate (agreed by messages).
    quota : (N,) float array
        Each robot's real budget share ``q_i = k R_i / n`` (``"share"`` rule; zeros otherwise).
    shared : (N,) float array
        Each robot's ``Tr(Sigma H_tilde) / sum_f p_f``.
    bytes_sent, messages_sent : (N,) int arrays
        Per robot, this step.
    rounds : int
        Communication rounds.
    neighbourhood_size : (N,) int array
        ``|N_h(i)|``.
    component_budget : (N,) int array
        The budget of each robot's connected component: ``k`` on a connected graph, else
        ``floor(k N_c / N)`` (``"exact"`` rule; zeros otherwise).
    phase_bytes : dict[str, (N,) int array]
        Bytes per robot by phase: ``"discovery"``, ``"data"``, ``"tree"``, ``"sums"``, ``"consensus"``
        (with ``rounds``) and ``"threshold"`` (``"exact"`` rule); they add up to ``bytes_sent``.
    phase_rounds : dict[str, int]
        Rounds by phase.
    robot_picks : list of int arrays
        What each robot took (a candidate two robots claimed may appear twice; ``selected`` once).
    """

    selected: np.ndarray
    scores: np.ndarray
    t: np.ndarray
    owner: np.ndarray
    quota: np.ndarray
    shared: np.ndarray
    bytes_sent: np.ndarray
    messages_sent: np.ndarray
    rounds: int
    neighbourhood_size: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    component_budget: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    phase_bytes: dict = field(default_factory=dict)
    phase_rounds: dict = field(default_factory=dict)
    robot_picks: list = field(default_factory=list)

    def messages(self) -> dict[str, float]:
        """``{"bytes_per_robot", "messages_per_robot", "rounds"}``: means over robots, this step.

        Returns
        -------
        dict of str to float
            Mean bytes and mean messages a robot sent, and the rounds the step took.
        """
        return {"bytes_per_robot": float(np.mean(self.bytes_sent)),
                "messages_per_robot": float(np.mean(self.messages_sent)),
                "rounds": int(self.rounds)}


class _Rounds:
    """Drives synchronous rounds over a :class:`MessageNetwork`."""

    def __init__(self, robots: list[Robot], net: MessageNetwork):
        self.robots, self.net = robots, net

    def times(self, send, read, count: int, phase: str) -> None:
        """``count`` rounds: every robot sends, the network delivers, every robot reads."""
        self.net.phase = phase
        for _ in range(count):
            for r in self.robots:
                send(r)
            self.net.deliver()
            for r in self.robots:
                read(r)

    def until_quiet(self, send, read, phase: str) -> None:
        """Rounds until one in which no robot has anything to send (that round is not counted)."""
        self.net.phase = phase
        while True:
            for r in self.robots:
                send(r)
            if not any(r.outbox for r in self.robots):
                return
            self.net.deliver()
            for r in self.robots:
                read(r)


def _component_budget(budget: int, N: int) -> Callable[[np.ndarray], np.ndarray]:
    """The root's finish of the first wave: the sums and the component's budget ``k_c``."""
    def finish(sums: np.ndarray) -> np.ndarray:
        count = int(round(sums[0]))
        k_c = budget if count == N else (budget * count) // N
        return np.append(sums, float(k_c))
    return finish


def _exact_picks(robots: list[Robot], drive: _Rounds, budget: int, keys_of, streams) -> None:
    """The second wave: the component's ``k_c`` smallest ``(key_f / p_f, position)``, then the threshold."""
    for r in robots:
        r.set_race(keys_of(r), streams[r.id])
        k_c = int(r.team_sums[3])
        fin = np.isfinite(r.race)
        own = merge_smallest([(r.race[fin], r.own_positions[fin])], k_c)
        r.wave_start(own, functools.partial(merge_smallest, budget=k_c), _threshold)
    drive.until_quiet(Robot.send_wave, Robot.read_wave, "threshold")
    for r in robots:
        r.threshold = r.result
        r.pick_below()


def _threshold(best: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The largest of the ``k_c`` smallest pairs (``(-inf, -1)``: nothing to pick)."""
    race, pos = best
    if len(race) == 0:
        return np.array([-np.inf]), np.array([-1], dtype=np.int32)
    return race[-1:].copy(), pos[-1:].copy()
def run_team(knowledge: list[RobotKnowledge], m: int, budget: int, hops: int = 2, rounds: int | None = None,
             outside: str = "condition", rng=None, keys: np.ndarray | None = None,
             budget_rule: str = "exact") -> TeamResult:
    """Simulate one decentralized selection step over robots that each hold only their knowledge.

    Parameters
    ----------
    knowledge : list of RobotKnowledge
        One per robot (see :func:`~netfeat.selection.decentralized.knowledge.knowledge_from_problem`).
    m : int
        Number of candidates (only to lay out the returned arrays).
    budget : int
        ``k``, the team's budget.
    hops : int
        See :class:`~netfeat.selection.decentralized.DecentralizedLeverage`.
    rounds : int or None
        See :class:`~netfeat.selection.decentralized.DecentralizedLeverage`.
    outside : str
        See :class:`~netfeat.selection.decentralized.DecentralizedLeverage`.
    rng : None, int or Generator
        Each robot gets its own stream spawned from it (its keys without coherent ones, its rounding
        draw and Algorithm 1's draws under the ``"share"`` rule).
    keys : (m,) float array, optional
        Coherent Exp(1) keys per candidate; robot ``i`` uses only those of its own candidates.
    budget_rule : str
        See :class:`~netfeat.selection.decentralized.DecentralizedLeverage`.

    Returns
    -------
    TeamResult
        The picks, the local scores and the communication cost.
    """
    gen = check_random_state(rng)
    base = int(gen.integers(0, 2**62))
    robots = [Robot(k, hops, outside) for k in knowledge]
    net = MessageNetwork(robots)
    drive = _Rounds(robots, net)
    N = len(robots)
    drive.times(Robot.send_discovery, Robot.read_discovery, max(2 * hops - 1, 1), "discovery")
    drive.times(Robot.send_data, Robot.read_data, hops, "data")
    for r in robots:
        r.compute_scores()
    drive.until_quiet(Robot.send_tree, Robot.read_tree, "tree")
    drive.times(Robot.send_parent, Robot.read_parent, 1, "tree")
    for r in robots:  # first wave: (robots, sum p_f, sum t_f) of the component, and its budget
        r.wave_start(np.array([1.0, r.x[0], r.x[1]]), lambda parts: np.sum(parts, axis=0), _component_budget(budget, N))
    drive.until_quiet(Robot.send_wave, Robot.read_wave, "sums")
    for r in robots:
        r.team_sums = r.result
    if rounds is not None:
        drive.times(Robot.send_consensus, Robot.read_consensus, rounds, "consensus")
    for r in robots:
        r.set_scores(consensus=rounds is not None)
    streams = {r.id: np.random.default_rng([base, r.id]) for r in robots}
    all_keys = None if keys is None else np.asarray(keys, dtype=float)

    def keys_of(r: Robot):
        return None if all_keys is None else all_keys[r.own_positions]

    if budget_rule == "exact":
        _exact_picks(robots, drive, budget, keys_of, streams)
    else:
        for r in robots:
            g = streams[r.id]
            r.pick_share(budget, float(g.random()), g, keys_of(r))
    return _result(robots, knowledge, net, m, budget_rule)


def _result(robots: list[Robot], knowledge: list[RobotKnowledge], net: MessageNetwork, m: int,
            budget_rule: str) -> TeamResult:
    """The team's outcome.  A candidate two robots both claimed (observers out of each other's reach)
    is picked once and reported with the claim of smallest ``key_f / p_f`` (``"exact"``; the one the
    threshold saw) or of the lowest id (``"share"``)."""
    scores, t, owner = np.zeros(m), np.zeros(m), np.full(m, -1, dtype=np.int64)
    best = np.full(m, np.inf)
    for r in robots:
        pos = r.own_positions
        if budget_rule == "exact":
            new = (owner[pos] < 0) | (r.race < best[pos])
            best[pos[new]] = r.race[new]
        else:
            new = owner[pos] < 0
        pos = pos[new]
        scores[pos], t[pos], owner[pos] = r.r[new], r.t[new], r.id
    picks = [r.picks for r in robots if len(r.picks)]
    selected = np.concatenate(picks).astype(np.int64) if picks else np.zeros(0, dtype=np.int64)
    if budget_rule == "exact" and picks:  # the central race's order: increasing (key_f / p_f, position)
        race = np.concatenate([r.race[np.searchsorted(r.own_positions, r.picks)] for r in robots if len(r.picks)])
        order = np.lexsort((selected, race))
        selected, race = selected[order], race[order]
    _, first = np.unique(selected, return_index=True)
    selected = selected[np.sort(first)]
    ids = sorted(net.bytes)
    return TeamResult(
        selected=selected, scores=scores, t=t, owner=owner,
        quota=np.array([r.quota for r in robots]), shared=np.array([r.shared for r in robots]),
        bytes_sent=np.array([net.bytes[i] for i in ids], dtype=np.int64),
        messages_sent=np.array([net.messages[i] for i in ids], dtype=np.int64),
        rounds=net.rounds, neighbourhood_size=np.array([len(r.neighbourhood) for r in robots], dtype=np.int64),
        component_budget=np.array([int(r.team_sums[3]) for r in robots], dtype=np.int64),
        phase_bytes={ph: np.array([per.get(i, 0) for i in ids], dtype=np.int64) for ph, per in net.phase_bytes.items()},
        phase_rounds=dict(net.phase_rounds), robot_picks=[r.picks.copy() for r in robots],
    )


def central_message_cost(knowledge: list[RobotKnowledge], budget: int) -> dict[str, float]:
    """Bytes per robot per step of the central method over the same links.

    Every robot sends everything it knows that the centre needs (its non-zero prior blocks and
    its candidates' ``H^f``, in the packages' encodings) to a centre, relayed along shortest
    paths of the link graph; the centre is the robot with the smallest total hop distance, and
    it floods back the ``budget`` chosen ids.  Returns ``{"bytes_per_robot"`` (all transmissions
    over N), ``"centre_bytes_in"``, ``"messages_per_robot"``, ``"rounds"`` (the eccentricity of the
    centre, twice)``}``; ``inf`` bytes when the graph is disconnected (no centre can hear everyone).

    Parameters
    ----------
    knowledge : list of RobotKnowledge
        One per robot.
    budget : int
        ``k``: the number of ids the centre floods back.

    Returns
    -------
    dict of str to float
        ``"bytes_per_robot"``, ``"centre_bytes_in"``, ``"messages_per_robot"`` and ``"rounds"``.
    """
    N = len(knowledge)
    adj = {i: tuple(int(b) for b in k.neighbours) for i, k in enumerate(knowledge)}
    dist = np.full((N, N), -1)  # hop distances, -1 where not connected
    for i in range(N):
        for b, d in hop_distances(adj, i).items():
            dist[i, b] = d
    if np.any(dist < 0):
        return {"bytes_per_robot": float("inf"), "centre_bytes_in": float("inf"),
                "messages_per_robot": float("inf"), "rounds": -1}
    centre = int(np.argmin(dist.sum(axis=1)))
    size_list: list[int] = []
    for k in knowledge:
        prior = {}
        for b, blk in k.prior_blocks.items():
            if b < k.robot:  # the centre mirrors the blocks below the diagonal
                continue
            prior[int(b)] = encode_block(blk)
        pkg = {"robot": int(k.robot), "prior": prior, "features": list(zip((int(f) for f in k.feature_id), k.encodings))}
        size_list.append(payload_bytes(pkg))
    sizes = np.array(size_list, dtype=float)
    hops = dist[centre]
    total = float(np.dot(sizes, hops)) + N * budget * INT_BYTES  # relays in, then the ids flooded out
    msgs = float(hops.sum()) + N
    return {"bytes_per_robot": total / N, "centre_bytes_in": float(sizes.sum() - sizes[centre]),
            "messages_per_robot": msgs / N, "rounds": int(2 * hops.max())}

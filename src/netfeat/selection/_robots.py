"""The robots of a decentralized selection as message-passing objects (see :mod:`netfeat.selection.decentralized`).

A :class:`Robot` reads only its inbox; :class:`MessageNetwork` delivers messages between robots
in range and counts them; :func:`run_team` runs one planning step of the whole team, and
:func:`central_message_cost` counts what a central selector would need sent to it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg

from .._validation import check_random_state
from ..errors import InputError
from ..models.motion import motion_information
from ..models.network import network_information
from ._team import INT_BYTES, RobotKnowledge, _decode_feature, _pack_upper, _unpack_upper, payload_bytes


class Robot:
    """One robot: its own knowledge, an inbox, an outbox; no view of anything else.

    The phases are driven by :func:`run_team`; each ``send_*`` fills ``outbox``
    (``{neighbour: payload}``) and each ``read_*`` consumes ``inbox`` (``[(sender, payload)]``).
    """

    def __init__(self, knowledge: RobotKnowledge, hops: int, outside: str):
        self._k = knowledge
        self.id = knowledge.robot
        self.hops = hops
        self.outside = outside
        self.neighbours = tuple(int(b) for b in knowledge.neighbours)
        self.inbox: list = []
        self.outbox: dict = {}
        self._graph: dict[int, tuple] = {self.id: self.neighbours}
        self._new_records = {self.id: self.neighbours}
        self._packages: dict[int, dict] = {}
        self._new_packages: dict[int, dict] = {}

    # -- phase 1: discovery of the link graph up to 2h hops --------------------------------------
    def send_discovery(self) -> None:
        payload = {int(a): np.array(nb, dtype=np.int32) for a, nb in self._new_records.items()}
        self.outbox = {b: payload for b in self.neighbours} if payload else {}

    def read_discovery(self) -> None:
        new = {}
        for _, payload in self.inbox:
            for a, nb in payload.items():
                if a not in self._graph:
                    self._graph[a] = tuple(int(x) for x in nb)
                    new[a] = self._graph[a]
        self.inbox = []
        self._new_records = new

    def _distances(self) -> dict[int, int]:
        dist = {self.id: 0}
        frontier = [self.id]
        while frontier:
            nxt = []
            for a in frontier:
                for b in self._graph.get(a, ()):
                    if b not in dist:
                        dist[b] = dist[a] + 1
                        nxt.append(b)
            frontier = nxt
        return dist

    @property
    def degree(self) -> int:
        return len(self.neighbours)

    def neighbour_degree(self, b: int) -> int:
        return len(self._graph[b])

    # -- phase 2: flood own package h hops --------------------------------------------------------
    def _own_package(self) -> dict:
        k, h = self._k, self.hops
        dist = self._distances()
        near = sorted(b for b, d in dist.items() if d <= 2 * h)  # receivers' neighbourhoods lie in N_2h
        pkg: dict[str, Any] = {"robot": int(self.id)}
        if self.outside == "condition":
            prior = {}
            for b in near:
                blk = k.prior_blocks.get(b)
                if blk is None:
                    continue
                r, c = np.nonzero(blk)
                prior[int(b)] = (r.astype(np.int32), c.astype(np.int32), blk[r, c])
            pkg["prior"] = prior
        else:
            if k.sigma0 is None or k.process_noise is None or k.transition is None:
                raise InputError("outside='marginal' needs the scene keys 'initial_covariance', 'process_noise' "
                                 "(uncorrelated between robots) and 'transition'.")
            pkg["sigma0"] = {int(b): k.sigma0[:, 3 * b:3 * b + 3].copy() for b in near}
            pkg["process_noise"] = _pack_upper(k.process_noise)
            pkg["transition"] = k.transition.ravel().copy()
            pkg["links"] = {int(b): w for b, w in k.links.items()}
        pkg["features"] = list(zip((int(f) for f in k.feature_id), k.encodings))
        return pkg

    def send_data(self) -> None:
        if not self._packages:
            own = self._own_package()
            self._packages[self.id] = own
            self._new_packages = {self.id: own}
        payload = list(self._new_packages.values())
        self.outbox = {b: payload for b in self.neighbours} if payload else {}

    def read_data(self) -> None:
        new = {}
        for _, payload in self.inbox:
            for pkg in payload:
                a = pkg["robot"]
                if a not in self._packages:
                    self._packages[a] = pkg
                    new[a] = pkg
        self.inbox = []
        self._new_packages = new

    # -- phase 3: local scores --------------------------------------------------------------------
    def compute_scores(self) -> None:
        k = self._k
        N, K = k.robots, k.horizon + 1
        S = np.array(sorted(self._packages), dtype=np.int64)  # the robots of N_h(i)
        s = len(S)
        rank = {int(a): p for p, a in enumerate(S)}
        rank_of = np.full(N, -1, dtype=np.int64)  # robot id -> position in S (-1: outside)
        rank_of[S] = np.arange(s)
        dim = 3 * K * s

        def local(g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            """Local indices of the global state indices ``g`` that lie in S, and which do."""
            step, p, c = g // (3 * N), rank_of[(g // 3) % N], g % 3
            inside = p >= 0
            return 3 * (s * step[inside] + p[inside]) + c[inside], inside

        own_local = (3 * (s * np.arange(K)[:, None]) + np.arange(3)[None, :]).ravel()  # robot-block pattern

        H = np.zeros((dim, dim))
        if self.outside == "condition":
            for a in S:
                ra = own_local + 3 * rank[int(a)]
                for b, (r, c, v) in self._packages[int(a)]["prior"].items():
                    if b in rank:
                        rb = own_local + 3 * rank[b]
                        H[ra[r], rb[c]] += v
        else:
            S0 = np.zeros((3 * s, 3 * s))
            lam = np.zeros((3 * s, 3 * s))
            W = np.zeros((K, s, s))
            A = None
            for a in S:
                pa = self._packages[int(a)]
                p = rank[int(a)]
                for b, blk in pa["sigma0"].items():
                    if b in rank:
                        S0[3 * p:3 * p + 3, 3 * rank[b]:3 * rank[b] + 3] = blk
                lam[3 * p:3 * p + 3, 3 * p:3 * p + 3] = _unpack_upper(pa["process_noise"], 3)
                A = pa["transition"].reshape(3, 3)
                for b, w in pa["links"].items():
                    if b in rank:
                        W[:, p, rank[b]] = w
            S0 = 0.5 * (S0 + S0.T)
            W = np.maximum(W, W.transpose(0, 2, 1))  # both ends report a link; take it once
            assert A is not None  # S holds at least this robot
            H += motion_information(A, S0, lam, s, K - 1).toarray()
            H += network_information(W).toarray()
        own_terms = []
        for a in S:
            for fid, enc in self._packages[int(a)]["features"]:
                sup, B = _decode_feature(enc)
                li, inside = local(sup)
                if not np.any(inside):
                    continue
                if self.outside == "condition":
                    Bin = B[np.ix_(inside, inside)]
                else:
                    out = ~inside
                    Bin = B[np.ix_(inside, inside)]
                    if np.any(out):
                        # Schur complement of H^f onto S: its information on S with the outside free.
                        Bio = B[np.ix_(inside, out)]
                        Bin = Bin - Bio @ np.linalg.pinv(B[np.ix_(out, out)], rcond=1e-12, hermitian=True) @ Bio.T
                        Bin = 0.5 * (Bin + Bin.T)
                H[np.ix_(li, li)] += Bin
                if int(a) == self.id:
                    own_terms.append((li, Bin))
        # Sigma_i only on the columns of the own candidates' supports: one Cholesky factor, few solves.
        cols = np.unique(np.concatenate([li for li, _ in own_terms])) if own_terms else np.zeros(0, np.int64)
        where = np.full(dim, -1, dtype=np.int64)
        where[cols] = np.arange(len(cols))
        if len(cols):
            E = np.zeros((dim, len(cols)))
            E[cols, np.arange(len(cols))] = 1.0
            try:
                sigma_cols = scipy.linalg.cho_solve(scipy.linalg.cho_factor(H, check_finite=False), E, check_finite=False)
            except np.linalg.LinAlgError:
                raise InputError(f"Robot {self.id}: the information of its neighbourhood is not positive definite.") from None
            sig = sigma_cols[cols]  # Sigma_i[cols, cols]
        self.t = np.array([float(np.vdot(sig[np.ix_(where[li], where[li])], Bin)) for li, Bin in own_terms])
        self.neighbourhood = S
        self.x = np.array([float(len(self.t)), float(self.t.sum())])  # consensus state (c_i, T_i)

    # -- phase 4: average consensus on (c_i, T_i) ------------------------------------------------
    def send_consensus(self) -> None:
        self.outbox = {b: self.x.copy() for b in self.neighbours}

    def read_consensus(self) -> None:
        # Metropolis weights 1 / (1 + max(d_i, d_j)): doubly stochastic, so the mean is kept.
        x = self.x.copy()
        for b, xb in self.inbox:
            x += (xb - self.x) / (1.0 + max(self.degree, self.neighbour_degree(b)))
        self.x = x
        self.inbox = []

    # -- phase 5: scores, budget share, own draw --------------------------------------------------
    def finish(self, budget: int, u: float, rng: np.random.Generator, keys: np.ndarray | None) -> None:
        k = self._k
        K = k.horizon + 1
        c_bar, T_bar = self.x
        shared = (3 * K - T_bar) / c_bar if c_bar > 0 else 0.0  # Tr(Sigma H_tilde) / m estimate
        self.shared = shared
        self.r = shared + self.t
        mass = float(np.maximum(self.r, 0.0).sum())
        n_team = 3 * K * k.robots
        self.quota = budget * mass / n_team  # q_i = k R_i / n
        p = np.maximum(self.r, 0.0)
        take = min(int(np.floor(self.quota + u)), int(np.count_nonzero(p > 0)))
        if take <= 0:
            self.picks = np.zeros(0, dtype=np.int64)
            return
        if keys is not None:
            with np.errstate(divide="ignore"):
                race = np.where(p > 0, keys / np.where(p > 0, p, 1.0), np.inf)
            order = np.argsort(race, kind="stable")[:take]
        else:
            from .sampling import draw_distinct

            order, _, _ = draw_distinct(p, rng, take, None)
        self.picks = k.feature_position[order]


class MessageNetwork:
    """Synchronous rounds: delivers each robot's outbox to its neighbours' inboxes, counting the cost.

    A message to a robot that is not a neighbour is refused: robots talk over links only.
    """

    def __init__(self, robots: list[Robot]):
        self._robots = {r.id: r for r in robots}
        self.bytes = {r.id: 0 for r in robots}
        self.messages = {r.id: 0 for r in robots}
        self.rounds = 0

    def deliver(self) -> None:
        sizes: dict[int, int] = {}  # the same payload sent to several neighbours is sized once
        for r in self._robots.values():
            for to, payload in r.outbox.items():
                if to not in r.neighbours:
                    raise RuntimeError(f"robot {r.id} tried to message {to}, which is out of range")
                self._robots[to].inbox.append((r.id, payload))
                if id(payload) not in sizes:
                    sizes[id(payload)] = payload_bytes(payload)
                self.bytes[r.id] += sizes[id(payload)]
                self.messages[r.id] += 1
            r.outbox = {}
        self.rounds += 1


@dataclass
class TeamResult:
    """Outcome of one decentralized step.

    Attributes
    ----------
    selected : (k',) int array
        Chosen candidate positions (robot by robot, each in its draw order); ``k'`` is the budget
        in expectation.
    scores : (m,) float array
        Local leverage scores ``r_f`` (by each candidate's owner).
    t : (m,) float array
        Their second term ``Tr(Sigma_i B_f)``.
    owner : (m,) int array
    quota : (N,) float array
        Each robot's real budget share ``q_i``.
    shared : (N,) float array
        Each robot's estimate of ``Tr(Sigma H_tilde) / m``.
    bytes_sent, messages_sent : (N,) int arrays
        Per robot, this step.
    rounds : int
        Communication rounds.
    neighbourhood_size : (N,) int array
        ``|N_h(i)|``.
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

    def messages(self) -> dict[str, float]:
        """``{"bytes_per_robot", "messages_per_robot", "rounds"}``: means over robots, this step."""
        return {"bytes_per_robot": float(np.mean(self.bytes_sent)),
                "messages_per_robot": float(np.mean(self.messages_sent)),
                "rounds": int(self.rounds)}


def run_team(knowledge: list[RobotKnowledge], m: int, budget: int, hops: int = 2, rounds: int = 50,
             outside: str = "condition", rng=None, keys: np.ndarray | None = None) -> TeamResult:
    """Simulate one decentralized selection step over robots that each hold only their knowledge.

    Parameters
    ----------
    knowledge : list of RobotKnowledge
        One per robot (see :func:`knowledge_from_problem`).
    m : int
        Number of candidates (only to lay out the returned arrays).
    budget : int
        ``k``, the team's budget.
    hops, rounds, outside
        See :class:`DecentralizedLeverage`.
    rng : None, int or Generator
        Each robot gets its own stream spawned from it (its rounding draw and its Algorithm 1 draws).
    keys : (m,) float array, optional
        Coherent Exp(1) keys per candidate; robot ``i`` uses only those of its own candidates.
    """
    gen = check_random_state(rng)
    base = int(gen.integers(0, 2**62))
    robots = [Robot(k, hops, outside) for k in knowledge]
    net = MessageNetwork(robots)
    def exchange(send, read, times: int) -> None:
        # ``times`` synchronous rounds: every robot sends, the network delivers, every robot reads.
        for _ in range(times):
            for r in robots:
                send(r)
            net.deliver()
            for r in robots:
                read(r)

    exchange(Robot.send_discovery, Robot.read_discovery, max(2 * hops - 1, 1))
    exchange(Robot.send_data, Robot.read_data, hops)
    for r in robots:
        r.compute_scores()
    exchange(Robot.send_consensus, Robot.read_consensus, rounds)
    scores = np.zeros(m)
    t = np.zeros(m)
    owner = np.zeros(m, dtype=np.int64)
    picks = []
    for r, kn in zip(robots, knowledge):
        g = np.random.default_rng([base, r.id])
        u = float(g.random())
        rk = None if keys is None else np.asarray(keys, dtype=float)[kn.feature_position]
        r.finish(budget, u, g, rk)
        scores[kn.feature_position] = r.r
        t[kn.feature_position] = r.t
        owner[kn.feature_position] = r.id
        picks.append(r.picks)
    ids = sorted(net.bytes)
    return TeamResult(
        selected=np.concatenate(picks).astype(np.int64) if picks else np.zeros(0, dtype=np.int64),
        scores=scores, t=t, owner=owner,
        quota=np.array([r.quota for r in robots]), shared=np.array([r.shared for r in robots]),
        bytes_sent=np.array([net.bytes[i] for i in ids], dtype=np.int64),
        messages_sent=np.array([net.messages[i] for i in ids], dtype=np.int64),
        rounds=net.rounds, neighbourhood_size=np.array([len(r.neighbourhood) for r in robots], dtype=np.int64),
    )


def central_message_cost(knowledge: list[RobotKnowledge], budget: int) -> dict[str, float]:
    """Bytes per robot per step of the central method over the same links.

    Every robot sends everything it knows that the centre needs (its non-zero prior blocks and
    its candidates' ``H^f``, in the packages' encodings) to a centre, relayed along shortest
    paths of the link graph; the centre is the robot with the smallest total hop distance, and
    it floods back the ``budget`` chosen ids.  Returns ``{"bytes_per_robot"`` (all transmissions
    over N), ``"centre_bytes_in"``, ``"messages_per_robot"``, ``"rounds"`` (the eccentricity of the
    centre, twice)``}``; ``inf`` bytes when the graph is disconnected (no centre can hear everyone).
    """
    N = len(knowledge)
    adj = [tuple(int(b) for b in k.neighbours) for k in knowledge]

    def bfs(src):
        d = np.full(N, -1)
        d[src] = 0
        fr = [src]
        while fr:
            nx = []
            for a in fr:
                for b in adj[a]:
                    if d[b] < 0:
                        d[b] = d[a] + 1
                        nx.append(b)
            fr = nx
        return d

    dist = np.array([bfs(i) for i in range(N)])
    if np.any(dist < 0):
        return {"bytes_per_robot": float("inf"), "centre_bytes_in": float("inf"),
                "messages_per_robot": float("inf"), "rounds": -1}
    centre = int(np.argmin(dist.sum(axis=1)))
    size_list: list[int] = []
    for k in knowledge:
        prior = {}
        for b, blk in k.prior_blocks.items():
            r, c = np.nonzero(blk)
            prior[int(b)] = (r.astype(np.int32), c.astype(np.int32), blk[r, c])
        pkg = {"robot": int(k.robot), "prior": prior, "features": list(zip((int(f) for f in k.feature_id), k.encodings))}
        size_list.append(payload_bytes(pkg))
    sizes = np.array(size_list, dtype=float)
    hops = dist[centre]
    total = float(np.dot(sizes, hops)) + N * budget * INT_BYTES  # relays in, then the ids flooded out
    msgs = float(hops.sum()) + N
    return {"bytes_per_robot": total / N, "centre_bytes_in": float(sizes.sum() - sizes[centre]),
            "messages_per_robot": msgs / N, "rounds": int(2 * hops.max())}

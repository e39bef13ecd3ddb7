"""A robot of a decentralized selection as a message-passing object (see :mod:`netfeat.selection.decentralized`).

A :class:`Robot` reads only its inbox and writes only its outbox; its phases are driven by
:func:`~netfeat.selection.decentralized.team.run_team`.  The team-wide sums and the budget's
threshold go over a spanning tree (:class:`~netfeat.selection.decentralized.tree.TreeMember`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.linalg

from ...errors import InputError
from ...models.motion import motion_information
from ...models.network import network_information
from ..sampling import race_keys
from .knowledge import RobotKnowledge, decode_block, decode_feature, encode_block, pack_upper, unpack_upper
from .tree import TreeMember, hop_distances


def _merge_observations(encs: list[dict]) -> dict:
    """One bearing encoding of ``H^f`` from the observations several robots sent of the same candidate."""
    if len(encs) == 1:
        return encs[0]
    return {"pairs": np.concatenate([e["pairs"] for e in encs]), "angles": np.concatenate([e["angles"] for e in encs]),
            "weight": np.concatenate([np.broadcast_to(e["weight"], len(e["pairs"])) for e in encs]),
            "probability": encs[0].get("probability", 1.0)}


def _probability_of(k: RobotKnowledge, pos: int) -> float:
    """``p_f`` of a candidate the robot sent as a whole block (its own knowledge)."""
    where = np.flatnonzero(k.feature_position == pos)
    return float(k.weights[where[0]]) if len(where) else 1.0


class Robot(TreeMember):
    """One robot: its own knowledge, an inbox, an outbox; no view of anything else.

    The phases are driven by :func:`run_team`; each ``send_*`` fills :attr:`outbox`
    (``{neighbour: payload}``) and each ``read_*`` consumes :attr:`inbox` (``[(sender, payload)]``).

    Parameters
    ----------
    knowledge : RobotKnowledge
        What the robot senses by itself.
    hops : int
        Radius ``h`` of the neighbourhood whose knowledge it gathers.
    outside : str
        How it treats the states beyond its neighbourhood (see
        :class:`~netfeat.selection.decentralized.DecentralizedLeverage`).
    """

    def __init__(self, knowledge: RobotKnowledge, hops: int, outside: str):
        self._k = knowledge
        self.id = knowledge.robot
        self.hops = hops
        self.outside = outside
        self.neighbours = tuple(int(b) for b in knowledge.neighbours)
        self.own_positions = np.zeros(0, dtype=np.int64)  # the candidates it owns (sorted), from the data phase
        self.own_weights = np.zeros(0)  # their p_f
        self.inbox: list = []
        self.outbox: dict = {}
        self._graph: dict[int, tuple] = {self.id: self.neighbours}
        self._new_records = {self.id: self.neighbours}
        self._packages: dict[int, dict] = {}
        self._new_packages: dict[int, dict] = {}
        self._data_round = 0
        self.tree_start()
        # Set by the later phases: local scores, the tree's sums, the race and the picks.
        self.t = self.r = self.race = np.zeros(0)
        self.x = np.zeros(2)
        self.shared, self.quota = 0.0, 0.0
        self.team_sums = np.zeros(4)  # (robots, sum p_f, sum t_f, k_c) of the component
        self.threshold: tuple[np.ndarray, np.ndarray] = (np.array([-np.inf]), np.array([-1], dtype=np.int32))
        self.picks = np.zeros(0, dtype=np.int64)
        self.neighbourhood = np.zeros(0, dtype=np.int64)

    # -- phase 1: discovery of the link graph up to 2h hops --------------------------------------
    def send_discovery(self) -> None:
        """Discovery round: send the neighbour lists learnt last round (its own first) to every neighbour."""
        payload = {int(a): np.array(nb, dtype=np.int32) for a, nb in self._new_records.items()}
        self.outbox = {b: payload for b in self.neighbours} if payload else {}

    def read_discovery(self) -> None:
        """Discovery round: keep the neighbour lists of robots not known before (sent on next round)."""
        new = {}
        for _, payload in self.inbox:
            for a, nb in payload.items():
                if a not in self._graph:
                    self._graph[a] = tuple(int(x) for x in nb)
                    new[a] = self._graph[a]
        self.inbox = []
        self._new_records = new

    def _distances(self, source: int | None = None, limit: int | None = None) -> dict[int, int]:
        """Hop distances from ``source`` (this robot) in the known part of the link graph, up to ``limit``."""
        return hop_distances(self._graph, self.id if source is None else source, limit)

    @property
    def degree(self) -> int:
        """The number of the robot's links (its neighbours)."""
        return len(self.neighbours)

    def neighbour_degree(self, b: int) -> int:
        """The number of links of robot ``b``, from the discovered link graph.

        Parameters
        ----------
        b : int
            A robot whose neighbour list the discovery brought (a neighbour, for consensus).

        Returns
        -------
        int
            ``b``'s degree.
        """
        return len(self._graph[b])

    # -- phase 2: each package to every robot within h hops, once ----------------------------------
    def _own_package(self) -> dict:
        """Its prior rows towards the robots of ``N_2h`` with an id at least its own (the receiver
        mirrors them), or its marginal-mode rows, and its own observations of the candidates it sees."""
        k, h = self._k, self.hops
        dist = self._distances()
        near = sorted(b for b, d in dist.items() if d <= 2 * h)  # receivers' neighbourhoods lie in N_2h
        pkg: dict[str, Any] = {"robot": int(self.id)}
        if self.outside == "condition":
            prior = {}
            for b in near:
                blk = k.prior_blocks.get(b)
                if blk is None or b < self.id:
                    continue
                prior[int(b)] = encode_block(blk)
            pkg["prior"] = prior
        else:
            if k.sigma0 is None or k.process_noise is None or k.transition is None:
                raise InputError("outside='marginal' needs the scene keys 'initial_covariance', 'process_noise' "
                                 "(uncorrelated between robots) and 'transition'.")
            pkg["sigma0"] = {int(b): k.sigma0[:, 3 * b:3 * b + 3].copy() for b in near}
            pkg["process_noise"] = pack_upper(k.process_noise)
            pkg["transition"] = k.transition.ravel().copy()
            pkg["links"] = {int(b): w for b, w in k.links.items()}
        pkg["features"] = list(zip((int(f) for f in k.feature_position), k.encodings))
        return pkg

    def send_data(self) -> None:
        """Round ``r``: the packages that arrived in round ``r - 1`` go on to the neighbours ``b`` at ``r``
        hops from their origin ``a``, only from the lowest-id neighbour of ``b`` at ``r - 1`` hops from
        ``a`` (known from the discovery): each robot of ``N_h(a)`` gets ``a``'s package exactly once."""
        self._data_round += 1
        if self._data_round == 1:
            own = self._own_package()
            self._packages[self.id] = own
            self.outbox = {b: [own] for b in self.neighbours}
            return
        r = self._data_round
        out: dict[int, list] = {}
        for a, pkg in self._new_packages.items():
            dist = self._distances(a, limit=r)
            for b in self.neighbours:
                if dist.get(b) == r and min(c for c in self._graph[b] if dist.get(c) == r - 1) == self.id:
                    out.setdefault(b, []).append(pkg)
        self.outbox = out

    def read_data(self) -> None:
        """Data round: keep the packages of robots not received before (forwarded by :meth:`send_data`)."""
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
    def _layout(self) -> tuple[np.ndarray, dict, np.ndarray]:
        """``(S, rank, rank_of)``: the robots of N_h(i) (sorted), id -> position, and the (N,) map (-1 outside)."""
        S = np.array(sorted(self._packages), dtype=np.int64)
        rank_of = np.full(self._k.robots, -1, dtype=np.int64)
        rank_of[S] = np.arange(len(S))
        return S, {int(a): p for p, a in enumerate(S)}, rank_of

    def _prior_information(self, S: np.ndarray, rank: dict) -> np.ndarray:
        """The known prior terms on the states of ``S`` (module docstring of the package, step 4)."""
        k = self._k
        K, s = k.horizon + 1, len(S)
        own_local = (3 * (s * np.arange(K)[:, None]) + np.arange(3)[None, :]).ravel()  # robot-block pattern
        H = np.zeros((3 * K * s, 3 * K * s))
        if self.outside == "condition":
            for a in S:
                ra = own_local + 3 * rank[int(a)]
                for b, enc in self._packages[int(a)]["prior"].items():
                    if b in rank:
                        r, c, v = decode_block(enc)
                        rb = own_local + 3 * rank[b]
                        H[ra[r], rb[c]] += v
                        if b != a:  # robot a sends the blocks towards ids >= a; the mirror is implied
                            H[rb[c], ra[r]] += v
            return H
        S0, lam, W = np.zeros((3 * s, 3 * s)), np.zeros((3 * s, 3 * s)), np.zeros((K, s, s))
        A = None
        for a in S:
            pa, p = self._packages[int(a)], rank[int(a)]
            for b, blk in pa["sigma0"].items():
                if b in rank:
                    S0[3 * p:3 * p + 3, 3 * rank[b]:3 * rank[b] + 3] = blk
            lam[3 * p:3 * p + 3, 3 * p:3 * p + 3] = unpack_upper(pa["process_noise"], 3)
            A = pa["transition"].reshape(3, 3)
            for b, w in pa["links"].items():
                if b in rank:
                    W[:, p, rank[b]] = w
        W = np.maximum(W, W.transpose(0, 2, 1))  # both ends report a link; take it once
        assert A is not None  # S holds at least this robot
        H += motion_information(A, 0.5 * (S0 + S0.T), lam, s, K - 1).toarray()
        H += network_information(W).toarray()
        return H

    def _known_features(self) -> dict[int, list]:
        """Candidate position -> ``[(observer, encoding), ...]`` from the packages of ``N_h(i)``."""
        known: dict[int, list] = {}
        for a in sorted(self._packages):
            for pos, enc in self._packages[a]["features"]:
                known.setdefault(int(pos), []).append((int(a), enc))
        return known

    def _claims(self, known: dict[int, list]) -> list[tuple[int, int, dict]]:
        """``(position, H^f encoding)`` of the candidates this robot owns: those where it has the most
        observations among the observers it heard of (ties to the lowest id), each with the observations
        of all of them merged; a candidate sent as a whole block belongs to the robot that sent it."""
        out = []
        for pos in sorted(known):
            obs = known[pos]
            if "support" in obs[0][1]:
                owner, enc = obs[0]
            else:
                owner = min(obs, key=lambda o: (-len(o[1]["pairs"]), o[0]))[0]
                enc = _merge_observations([e for _, e in obs])
            out.append((pos, owner, enc))
        return out

    def compute_scores(self) -> None:
        """``t_f = Tr(Sigma_i B_f)`` of the own candidates from the neighbourhood's information ``H_i``."""
        k = self._k
        N = k.robots
        S, rank, rank_of = self._layout()
        s = len(S)
        H = self._prior_information(S, rank)
        own_terms, own_pos, own_w = [], [], []
        for pos, owner, enc in self._claims(self._known_features()):
            sup, B = decode_feature(enc)
            step, p, c = sup // (3 * N), rank_of[(sup // 3) % N], sup % 3
            inside = p >= 0
            if not np.any(inside):
                continue
            li = 3 * (s * step[inside] + p[inside]) + c[inside]  # local indices of the support inside S
            Bin = B[np.ix_(inside, inside)]
            out = ~inside
            if self.outside == "marginal" and np.any(out):
                # Schur complement of H^f onto S: its information on S with the outside free.
                Bio = B[np.ix_(inside, out)]
                Bin = Bin - Bio @ np.linalg.pinv(B[np.ix_(out, out)], rcond=1e-12, hermitian=True) @ Bio.T
                Bin = 0.5 * (Bin + Bin.T)
            H[np.ix_(li, li)] += Bin
            if owner == self.id:
                own_terms.append((li, Bin))
                own_pos.append(pos)
                own_w.append(float(enc.get("probability", 1.0)) if "pairs" in enc else _probability_of(k, pos))
        self.own_positions = np.array(own_pos, dtype=np.int64)
        self.own_weights = np.array(own_w, dtype=float)
        self.t = self._traces(H, own_terms)
        self.neighbourhood = S
        self.x = np.array([float(self.own_weights.sum()), float(self.t.sum())])  # consensus state (P_i, T_i)

    def _traces(self, H: np.ndarray, own_terms: list) -> np.ndarray:
        """``Tr(Sigma_i B_f)`` per own term, with ``Sigma_i`` only on the columns of their supports."""
        if not own_terms:
            return np.zeros(0)
        dim = H.shape[0]
        cols = np.unique(np.concatenate([li for li, _ in own_terms]))
        where = np.full(dim, -1, dtype=np.int64)
        where[cols] = np.arange(len(cols))
        E = np.zeros((dim, len(cols)))
        E[cols, np.arange(len(cols))] = 1.0
        try:
            sigma_cols = scipy.linalg.cho_solve(scipy.linalg.cho_factor(H, check_finite=False), E, check_finite=False)
        except np.linalg.LinAlgError:
            raise InputError(f"Robot {self.id}: the information of its neighbourhood is not positive definite.") from None
        sig = sigma_cols[cols]  # Sigma_i[cols, cols]
        return np.array([float(np.vdot(sig[np.ix_(where[li], where[li])], Bin)) for li, Bin in own_terms])

    # -- phase 4 (option): average consensus on (P_i, T_i) ----------------------------------------
    def send_consensus(self) -> None:
        """Consensus round: send the current estimate ``x`` of the means ``(p, t)`` to every neighbour."""
        self.outbox = {b: self.x.copy() for b in self.neighbours}

    def read_consensus(self) -> None:
        """Consensus round: ``x_i <- x_i + sum_b (x_b - x_i) / (1 + max(d_i, d_b))`` (Metropolis weights)."""
        # Metropolis weights 1 / (1 + max(d_i, d_j)): doubly stochastic, so the mean is kept.
        x = self.x.copy()
        for b, xb in self.inbox:
            x += (xb - self.x) / (1.0 + max(self.degree, self.neighbour_degree(b)))
        self.x = x
        self.inbox = []

    # -- phase 5: scores and the own picks --------------------------------------------------------
    def set_scores(self, consensus: bool) -> None:
        """``r_f = p_f Tr(Sigma H_tilde) / sum_g p_g + t_f`` (equation lever_score with the shared term in
        proportion to ``p_f``, as :func:`~netfeat.scores.leverage_scores`), with
        ``Tr(Sigma H_tilde) = n - sum_f t_f``: from the tree's exact sums over the component, or from
        the consensus estimates of the means (``n = 3 K N`` over ``N``: N cancels).

        Parameters
        ----------
        consensus : bool
            Use the consensus estimates ``x`` of the means instead of the tree's exact sums.
        """
        k = self._k
        K = k.horizon + 1
        if consensus:
            P, T, n = self.x[0], self.x[1], 3.0 * K
        else:
            count, P, T = self.team_sums[:3]
            n = 3.0 * K * count
        self.shared = (n - T) / P if P > 0 else 0.0  # per unit of p_f
        self.r = self.shared * self.own_weights + self.t

    def set_race(self, keys: np.ndarray | None, rng: np.random.Generator) -> None:
        """``key_f / p_f`` of the own candidates (``inf`` where ``p_f = max(r_f, 0) = 0``); without
        coherent keys, fresh Exp(1) keys from the robot's own stream (an exponential race over the
        team is distributed as Algorithm 1's draws until ``k`` distinct features are held).

        Parameters
        ----------
        keys : (c,) float array or None
            Coherent Exp(1) keys of the robot's own candidates; None draws fresh ones from ``rng``.
        rng : numpy.random.Generator
            The robot's own stream.
        """
        p = np.maximum(self.r, 0.0)
        if keys is None:
            keys = rng.exponential(size=len(p))
        self.race = race_keys(p, keys)

    def pick_below(self) -> None:
        """The own candidates at or below the team's threshold ``(race, position)`` (lexicographic)."""
        tau, tau_pos = self.threshold
        pos = self.own_positions
        mine = np.isfinite(self.race) & ((self.race < tau) | ((self.race == tau) & (pos <= tau_pos)))
        order = np.lexsort((pos[mine], self.race[mine]))
        self.picks = pos[mine][order]

    def pick_share(self, budget: int, u: float, rng: np.random.Generator, keys: np.ndarray | None) -> None:
        """The budget-share option: ``floor(q_i + U_i)`` picks, ``q_i = k R_i / n`` (the total is ``k``
        only in expectation), by the race on ``keys`` or by Algorithm 1's draws.

        Parameters
        ----------
        budget : int
            ``k``, the team's budget.
        u : float
            ``U_i``, the robot's uniform draw on [0, 1) that rounds its share.
        rng : numpy.random.Generator
            The robot's own stream (for the draws, without ``keys``).
        keys : (c,) float array or None
            Coherent race keys of the robot's own candidates; None: Algorithm 1's draws.
        """
        k = self._k
        p = np.maximum(self.r, 0.0)
        self.quota = budget * float(p.sum()) / (3 * (k.horizon + 1) * k.robots)
        take = min(int(np.floor(self.quota + u)), int(np.count_nonzero(p > 0)))
        if take <= 0:
            self.picks = np.zeros(0, dtype=np.int64)
            return
        if keys is not None:
            order = np.argsort(race_keys(p, keys), kind="stable")[:take]
        else:
            from ..sampling import draw_distinct

            order, _, _ = draw_distinct(p, rng, take, None)
        self.picks = self.own_positions[order]

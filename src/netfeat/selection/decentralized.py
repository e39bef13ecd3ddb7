"""Decentralized leverage selection (issue 13): each robot scores and picks its own features,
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
from functools import lru_cache
from typing import Any

import numpy as np
import scipy.linalg

from .._validation import check_int, check_random_state
from ..errors import InputError
from ..models.motion import motion_information
from ..models.network import network_information
from ..problem import Problem
from .base import Selection, _Timer, check_budget

__all__ = [
    "DecentralizedLeverage", "DecentralizedSelection", "RobotKnowledge", "Robot", "MessageNetwork",
    "knowledge_from_problem", "run_team", "TeamResult", "team_layout", "central_message_cost", "payload_bytes",
    "OUTSIDE",
]

#: Ways to treat the states outside a robot's neighbourhood (module docstring, step 4).
OUTSIDE = ("condition", "marginal")

#: Bytes of one value on the wire: float64 values, int32 ids and indices.
FLOAT_BYTES, INT_BYTES = 8, 4


def payload_bytes(obj: Any) -> int:
    """Wire size of a message: 8 bytes per float, 4 per integer (ids, indices), summed over containers."""
    if isinstance(obj, np.ndarray):
        per = FLOAT_BYTES if obj.dtype.kind == "f" else INT_BYTES
        return int(obj.size) * per
    if isinstance(obj, dict):
        return sum(payload_bytes(k) + payload_bytes(v) for k, v in obj.items())
    if isinstance(obj, (list, tuple)):
        return sum(payload_bytes(v) for v in obj)
    if isinstance(obj, (bool, int, np.integer)):
        return INT_BYTES
    if isinstance(obj, (float, np.floating)):
        return FLOAT_BYTES
    if obj is None or isinstance(obj, str):
        return 0 if obj is None else 1  # a message tag: one byte
    raise TypeError(f"cannot size a {type(obj).__name__}")


# --------------------------------------------------------------------------------------------
# What each robot knows by itself
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class RobotKnowledge:
    """What robot ``robot`` knows before any message: its own rows, links and candidates.

    Attributes
    ----------
    robot, robots, horizon : int
        Its id ``i``, the team size ``N`` and the horizon ``M`` (``K = M + 1`` steps); N and M
        are team constants.
    neighbours : (d,) int array
        Robots it links to at the first step of the window (in range now).
    prior_blocks : dict[int, (3K, 3K) float array]
        ``H_tilde[rows_i, rows_b]`` for every robot ``b`` with a non-zero block (rows in
        (step, coordinate) order).
    sigma0 : (3, 3N) float array or None
        Its rows of ``Sigma_t`` (marginal mode; None when the problem has no scene keys).
    process_noise, transition : (3, 3) float arrays or None
        Its ``Lambda_i`` and ``A``.
    links : dict[int, (K,) float array]
        Its link weights ``w_ib`` at each step, for every robot it is ever linked to.
    feature_position, feature_id : (c,) int arrays
        Its own candidates: positions in the problem and ids.
    supports : list of (s_f,) int arrays
        Global state indices of each own ``H^f``.
    blocks : list of (s_f, s_f) float arrays
        ``p_f H^f`` on its support.
    encodings : list of dict
        How each own ``H^f`` goes on the wire: ``{"pairs", "bearing", "weight"}`` (the (step, robot)
        pair ``N k + i``, the unit world bearing and ``w_o = p_f / sigma_i^2`` of each observation, from
        which eq. Hf_mat rebuilds ``H^f`` exactly), or ``{"support", "upper"}`` (the dense upper
        triangle) when the scene keys do not reproduce the block.
    """

    robot: int
    robots: int
    horizon: int
    neighbours: np.ndarray
    prior_blocks: dict
    sigma0: np.ndarray | None
    process_noise: np.ndarray | None
    transition: np.ndarray | None
    links: dict
    feature_position: np.ndarray
    feature_id: np.ndarray
    supports: list
    blocks: list
    encodings: list = field(default_factory=list)


def _feature_from_bearings(pairs: np.ndarray, bearing: np.ndarray, weight: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(support, H^f)`` from the observations (eq. Hf_mat, PAPER-NOTES 8):
    ``H^f[o, p] = delta_op w_o P_o - w_o P_o S^-1 w_p P_p`` with ``P_o = I - b_o b_o^T``, ``S = sum_o w_o P_o``."""
    o = len(pairs)
    G = weight[:, None, None] * (np.eye(3) - bearing[:, :, None] * bearing[:, None, :])  # (o, 3, 3)
    Gs = G.reshape(3 * o, 3)
    B = -Gs @ np.linalg.solve(G.sum(axis=0), Gs.T)
    for q in range(o):
        B[3 * q:3 * q + 3, 3 * q:3 * q + 3] += G[q]
    sup = (3 * pairs.astype(np.int64)[:, None] + np.arange(3)[None, :]).ravel()
    return sup, 0.5 * (B + B.T)


def _decode_feature(enc: dict) -> tuple[np.ndarray, np.ndarray]:
    if "pairs" in enc:
        return _feature_from_bearings(enc["pairs"], enc["bearing"], enc["weight"])
    sup = enc["support"].astype(np.int64)
    return sup, _unpack_upper(enc["upper"], len(sup))


def _encodings(problem: Problem, N: int) -> list[dict]:
    """The wire form of every candidate (see :class:`RobotKnowledge`), checked against its block."""
    fs = problem.features
    scene = problem.scene or {}
    need = ("positions", "camera_rotation", "camera_offset", "landmarks", "sigma_vision")
    bearings = None
    if all(k in scene for k in need) and np.asarray(scene["landmarks"]).shape == (problem.m, 3):
        from ..models.vision import world_bearings

        bearings = world_bearings(np.asarray(scene["positions"], float), np.asarray(scene["camera_rotation"], float),
                                  np.asarray(scene["camera_offset"], float), np.asarray(scene["landmarks"], float))
        sig = np.broadcast_to(np.asarray(scene["sigma_vision"], dtype=float), (N,))
    out = []
    for f in range(problem.m):
        sup = fs.support(f)
        B = fs.block_of(f)
        enc = None
        if bearings is not None and len(sup) % 3 == 0 and np.array_equal(sup[0::3] % 3, np.zeros(len(sup) // 3)):
            pairs = sup[0::3] // 3
            if np.array_equal((3 * pairs[:, None] + np.arange(3)).ravel(), sup):
                k, i = pairs // N, pairs % N
                w = fs.weights[f] / sig[i] ** 2
                cand = {"pairs": pairs.astype(np.int32), "bearing": bearings[f, k, i].copy(), "weight": w}
                _, B2 = _feature_from_bearings(cand["pairs"], cand["bearing"], cand["weight"])
                if np.max(np.abs(B2 - B)) <= 1e-9 * max(float(np.max(np.abs(B))), np.finfo(float).tiny):
                    enc = cand
        if enc is None:
            enc = {"support": sup.astype(np.int32), "upper": _pack_upper(B)}
        out.append(enc)
    return out


def team_layout(problem: Problem) -> tuple[int, int]:
    """``(N, M)`` of a problem built from a scene (its ``positions`` key); refuses problems without it."""
    scene = problem.scene or {}
    pos = scene.get("positions")
    if pos is None or problem.network is None:
        raise InputError(
            "decentralized-leverage needs the robots and their links: the problem must carry the scene keys "
            "'positions' and 'network' (problems from 'netfeat problem random' or 'problem export' do)."
        )
    K, N = np.asarray(pos).shape[:2]
    if 3 * N * K != problem.n:
        raise InputError(f"'positions' gives N = {N} robots over {K} steps, so n should be {3 * N * K}; got {problem.n}.")
    return int(N), int(K - 1)


def _robot_rows(N: int, K: int, i: int) -> np.ndarray:
    """Global state indices of robot ``i`` in (step, coordinate) order, (3K,)."""
    return (3 * (N * np.arange(K)[:, None] + i) + np.arange(3)[None, :]).ravel()


def knowledge_from_problem(problem: Problem) -> list[RobotKnowledge]:
    """Split a problem into what each robot senses by itself (the only step that reads it whole).

    Ownership: each candidate goes to the robot with the most (step, robot) pairs in its support
    (the robot that observes it most in the window); ties to the lowest id.
    """
    N, M = team_layout(problem)
    K = M + 1
    prior, net = problem.prior, problem.network
    assert net is not None  # team_layout checked it
    rows = [_robot_rows(N, K, i) for i in range(N)]
    # Link weights w_ib at step k: minus the network term's (3(Nk+i), 3(Nk+b)) entry (L (x) I_3).
    first = 3 * (N * np.arange(K)[:, None] + np.arange(N)[None, :])  # (K, N) first index of each (k, i)
    W = -net[first[:, :, None], first[:, None, :]]  # (K, N, N)
    idx = np.arange(N)
    W[:, idx, idx] = 0.0
    W = np.maximum(W, 0.0)
    scene = problem.scene or {}
    S0 = scene.get("initial_covariance")
    lam = scene.get("process_noise")
    A = scene.get("transition")
    if lam is not None:
        lam = np.asarray(lam, dtype=float)
        if lam.shape == (3, 3):
            lam = np.kron(np.eye(N), lam)
        off = lam - np.kron(np.eye(N), np.ones((3, 3))) * lam
        if np.any(off != 0):
            lam = None  # robots' process noises are correlated: the marginal mode is unavailable
    fs = problem.features
    encodings = _encodings(problem, N)
    owner = np.zeros(problem.m, dtype=np.int64)
    supports: list[list] = [[] for _ in range(N)]
    blocks: list[list] = [[] for _ in range(N)]
    positions: list[list] = [[] for _ in range(N)]
    for f in range(problem.m):
        sup = fs.support(f)
        counts = np.bincount((sup // 3) % N, minlength=N)  # three states per (step, robot) pair
        o = int(np.argmax(counts))  # argmax: ties to the lowest id
        owner[f] = o
        positions[o].append(f)
        supports[o].append(sup.copy())
        blocks[o].append(fs.block_of(f).copy())
    out = []
    for i in range(N):
        pb = {}
        for b in range(N):
            blk = prior[np.ix_(rows[i], rows[b])]
            if b == i or np.any(blk != 0):
                pb[b] = blk.copy()
        links = {int(b): W[:, i, b].copy() for b in range(N) if b != i and np.any(W[:, i, b] > 0)}
        pos = np.array(positions[i], dtype=np.int64)
        out.append(RobotKnowledge(
            robot=i, robots=N, horizon=M,
            neighbours=np.flatnonzero(W[0, i] > 0).astype(np.int64),
            prior_blocks=pb,
            sigma0=None if S0 is None else np.asarray(S0, dtype=float)[3 * i:3 * i + 3].copy(),
            process_noise=None if lam is None else lam[3 * i:3 * i + 3, 3 * i:3 * i + 3].copy(),
            transition=None if A is None else np.asarray(A, dtype=float).copy(),
            links=links, feature_position=pos, feature_id=np.asarray(fs.ids)[pos].copy(),
            supports=supports[i], blocks=blocks[i], encodings=[encodings[f] for f in positions[i]],
        ))
    return out


# --------------------------------------------------------------------------------------------
# The robots and the network that carries their messages
# --------------------------------------------------------------------------------------------
@lru_cache(maxsize=512)
def _triu(s: int) -> tuple[np.ndarray, np.ndarray]:
    return np.triu_indices(s)


def _pack_upper(B: np.ndarray) -> np.ndarray:
    return B[_triu(B.shape[0])]


def _unpack_upper(v: np.ndarray, s: int) -> np.ndarray:
    B = np.zeros((s, s))
    iu = _triu(s)
    B[iu] = v
    B.T[iu] = v
    return B


class Robot:
    """One robot: its own knowledge, an inbox, an outbox; no view of anything else.

    The phases are driven by :func:`run_team`; each ``send_*`` fills :attr:`outbox`
    (``{neighbour: payload}``) and each ``read_*`` consumes :attr:`inbox` (``[(sender, payload)]``).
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
    for _ in range(max(2 * hops - 1, 1)):
        for r in robots:
            r.send_discovery()
        net.deliver()
        for r in robots:
            r.read_discovery()
    for _ in range(hops):
        for r in robots:
            r.send_data()
        net.deliver()
        for r in robots:
            r.read_data()
    for r in robots:
        r.compute_scores()
    for _ in range(rounds):
        for r in robots:
            r.send_consensus()
        net.deliver()
        for r in robots:
            r.read_consensus()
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

"""What each robot of a decentralized selection knows and sends (see :mod:`netfeat.selection.decentralized`).

:class:`RobotKnowledge` is a robot's own share of a problem (its prior rows, its links, the
observations of its candidates), built by :func:`knowledge_from_problem`; :func:`payload_bytes`
counts the bytes of a message.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from ..errors import InputError
from ..problem import Problem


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

"""What each robot of a decentralized selection knows and sends (see :mod:`netfeat.selection.decentralized`).

:class:`RobotKnowledge` is a robot's own share of a problem (its prior rows, its links, the
observations of its candidates), built by :func:`knowledge_from_problem` from a dense or a sparse
(CSR) problem alike; :func:`payload_bytes` counts the bytes of a message.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
import scipy.sparse as sp

from ...errors import InputError
from ...problem import Problem

#: Ways to treat the states outside a robot's neighbourhood (module docstring, step 4).
OUTSIDE = ("condition", "marginal")

#: Bytes of one value on the wire: float64 values, int32 ids and indices.
FLOAT_BYTES, INT_BYTES = 8, 4


def payload_bytes(obj: Any) -> int:
    """Wire size of a message: 8 bytes per float, 4 per integer (ids, indices), summed over containers.

    Parameters
    ----------
    obj : object
        A message: floats, integers, arrays, and lists, tuples or dicts of them.

    Returns
    -------
    int
        Its size in bytes.
    """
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
    """What robot ``robot`` knows before any message: its own rows, links and observations.

    Parameters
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
        The candidates it observes in the window: positions in the problem's candidate list (a
        numbering the team shares, like the landmark ids) and ids.
    encodings : list of dict
        Its own observations of each: ``{"pairs", "angles", "weight", "probability"}`` (the (step,
        robot) pair ``N k + i`` and the world bearing's azimuth and elevation of each of its observations, its
        ``1 / sigma_i^2`` and ``p_f``; the observations of all robots rebuild ``p_f H^f`` exactly by
        eq. Hf_mat).  When the scene keys do not reproduce a block, the robot that observes it most
        holds it whole instead, ``{"support", "upper"}`` (the dense upper triangle of ``p_f H^f``).
    probability : (c,) float array or None
        ``p_f`` of those candidates (None: all 1).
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
    encodings: list = field(default_factory=list)
    probability: np.ndarray | None = None

    @property
    def weights(self) -> np.ndarray:
        """``p_f`` of its own candidates, (c,) float array (ones without survival probabilities)."""
        return np.ones(len(self.feature_position)) if self.probability is None else self.probability


def _feature_from_bearings(pairs: np.ndarray, bearing: np.ndarray, weight: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(support, H^f)`` from the observations (equation Hf_mat, PAPER-NOTES 8):
    ``H^f[o, p] = delta_op w_o P_o - w_o P_o S^-1 w_p P_p`` with ``P_o = I - b_o b_o^T``, ``S = sum_o w_o P_o``
    (``S^+`` when the observations do not triangulate)."""
    o = len(pairs)
    weight = np.broadcast_to(np.asarray(weight, dtype=float), (o,))  # one per observation, or one for all
    G = weight[:, None, None] * (np.eye(3) - bearing[:, :, None] * bearing[:, None, :])  # (o, 3, 3)
    Gs = G.reshape(3 * o, 3)
    # S^+ (pseudo-inverse): a subset of the observations that does not triangulate (one bearing,
    # or parallel ones) leaves the landmark free along some direction, which then carries nothing.
    S = G.sum(axis=0)
    lam, V = np.linalg.eigh(0.5 * (S + S.T))
    keep = lam > 1e-12 * max(float(lam[-1]), np.finfo(float).tiny)
    S_pinv = (V[:, keep] / lam[keep]) @ V[:, keep].T
    B = -Gs @ S_pinv @ Gs.T
    for q in range(o):
        B[3 * q:3 * q + 3, 3 * q:3 * q + 3] += G[q]
    sup = (3 * pairs.astype(np.int64)[:, None] + np.arange(3)[None, :]).ravel()
    return sup, 0.5 * (B + B.T)


def bearing_angles(bearing: np.ndarray) -> np.ndarray:
    """Unit bearings ``(o, 3)`` as ``(azimuth, elevation)`` ``(o, 2)``: two floats on the wire instead of three."""
    b = np.asarray(bearing, dtype=float)
    return np.stack([np.arctan2(b[:, 1], b[:, 0]), np.arctan2(b[:, 2], np.hypot(b[:, 0], b[:, 1]))], axis=1)


def angles_bearing(angles: np.ndarray) -> np.ndarray:
    """The unit bearings of :func:`bearing_angles`, ``(o, 3)`` (to about 1e-16)."""
    az, el = angles[:, 0], angles[:, 1]
    return np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=1)


def decode_feature(enc: dict) -> tuple[np.ndarray, np.ndarray]:
    """``(support, p_f H^f)`` of a wire encoding (see :class:`RobotKnowledge`)."""
    if "pairs" in enc:
        bearing = enc["bearing"] if "bearing" in enc else angles_bearing(enc["angles"])
        sup, B = _feature_from_bearings(enc["pairs"], bearing, enc["weight"])
        return sup, B * float(enc.get("probability", 1.0))
    sup = enc["support"].astype(np.int64)
    return sup, unpack_upper(enc["upper"], len(sup))


def _encodings(problem: Problem, N: int) -> list[dict]:
    """The wire form of every candidate (see :class:`RobotKnowledge`), checked against its block."""
    fs = problem.features
    scene = problem.scene or {}
    need = ("positions", "camera_rotation", "camera_offset", "landmarks", "sigma_vision")
    bearings = None
    if all(k in scene for k in need) and np.asarray(scene["landmarks"]).shape == (problem.m, 3):
        from ...models.vision import world_bearings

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
                cand = {"pairs": pairs.astype(np.int32), "bearing": bearings[f, k, i].copy(),
                        "weight": 1.0 / sig[i] ** 2, "probability": float(fs.weights[f])}
                with np.errstate(all="ignore"):
                    _, B2 = decode_feature(cand)
                if np.all(np.isfinite(B2)) and np.max(np.abs(B2 - B)) <= 1e-9 * max(float(np.max(np.abs(B))), np.finfo(float).tiny):
                    enc = cand
        if enc is None:
            enc = {"support": sup.astype(np.int32), "upper": pack_upper(B)}
        out.append(enc)
    return out


def team_layout(problem: Problem) -> tuple[int, int]:
    """``(N, M)`` of a problem built from a scene (its ``positions`` key); refuses problems without it.

    Parameters
    ----------
    problem : Problem
        A problem built from a scene.

    Returns
    -------
    N, M : int
        Number of robots and the horizon.

    Raises
    ------
    InputError
        When the problem carries no scene ``positions``.
    """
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


def _prior_blocks(prior, N: int, K: int) -> list[dict]:
    """``H_tilde[rows_i, rows_b]`` for every robot pair with a non-zero block (and ``b = i``), from the
    non-zeros of a dense or CSR prior: per robot ``i``, ``{b: (3K, 3K) float array}``."""
    coo = sp.coo_matrix(prior)
    r, c, v = coo.row.astype(np.int64), coo.col.astype(np.int64), coo.data.astype(np.float64)
    keep = v != 0
    r, c, v = r[keep], c[keep], v[keep]
    ri, ci = (r // 3) % N, (c // 3) % N  # robot of each row and column
    lr, lc = 3 * (r // (3 * N)) + r % 3, 3 * (c // (3 * N)) + c % 3  # (step, coordinate) within the robot
    out: list[dict] = [{i: np.zeros((3 * K, 3 * K))} for i in range(N)]
    pair = ri * N + ci
    order = np.argsort(pair, kind="stable")
    cuts = np.flatnonzero(np.diff(pair[order])) + 1
    for grp in np.split(order, cuts):
        if len(grp) == 0:
            continue
        i, b = int(ri[grp[0]]), int(ci[grp[0]])
        blk = out[i].setdefault(b, np.zeros((3 * K, 3 * K)))
        np.add.at(blk, (lr[grp], lc[grp]), v[grp])
    return out


def _link_weights(net, N: int, K: int) -> np.ndarray:
    """Link weights ``w_ib`` at each step, (K, N, N): minus the network term's ``(3(Nk+i), 3(Nk+b))``
    entries (``L (x) I_3``), from a dense or CSR network term."""
    coo = sp.coo_matrix(net)
    r, c, v = coo.row.astype(np.int64), coo.col.astype(np.int64), coo.data
    step = r // (3 * N)
    keep = (r % 3 == 0) & (c % 3 == 0) & (c // (3 * N) == step) & (r != c)
    W = np.zeros((K, N, N))
    np.add.at(W, (step[keep], (r[keep] // 3) % N, (c[keep] // 3) % N), -v[keep])
    return np.maximum(W, 0.0)


def _process_noise(scene: dict, N: int):
    """The (3N, 3N) team process noise, or None when absent or correlated between robots."""
    lam = scene.get("process_noise")
    if lam is None:
        return None
    lam = np.asarray(lam, dtype=float)
    if lam.shape == (3, 3):
        lam = np.kron(np.eye(N), lam)
    off = lam - np.kron(np.eye(N), np.ones((3, 3))) * lam
    return None if np.any(off != 0) else lam  # correlated: the marginal mode is unavailable


def knowledge_from_problem(problem: Problem) -> list[RobotKnowledge]:
    """Split a problem into what each robot senses by itself (the only step that reads it whole).

    Works on dense and sparse (CSR) problems alike (the prior and the network term are read from
    their non-zeros).  Each robot gets its own observations of every candidate it sees; who owns a
    candidate is agreed later by messages (:meth:`Robot._claims`).

    Parameters
    ----------
    problem : Problem
        A problem built from a scene (:func:`team_layout`).

    Returns
    -------
    list of RobotKnowledge
        One per robot, in robot order.
    """
    N, M = team_layout(problem)
    K = M + 1
    net = problem.network
    assert net is not None  # team_layout checked it
    W = _link_weights(net, N, K)
    blocks_of = _prior_blocks(problem.prior, N, K)
    scene = problem.scene or {}
    S0, A = scene.get("initial_covariance"), scene.get("transition")
    lam = _process_noise(scene, N)
    fs = problem.features
    mine: list[list] = [[] for _ in range(N)]  # per robot: (position, encoding of its observations)
    for f, enc in enumerate(_encodings(problem, N)):
        robot_of = (fs.support(f) // 3) % N  # three states per (step, robot) pair
        if "pairs" not in enc:  # whole block: the robot that observes it most (ties to the lowest id)
            mine[int(np.argmax(np.bincount(robot_of, minlength=N)))].append((f, enc))
            continue
        who = enc["pairs"] % N
        for i in np.unique(who):
            sel = who == i
            mine[int(i)].append((f, {"pairs": enc["pairs"][sel].copy(), "angles": bearing_angles(enc["bearing"][sel]),
                                     "weight": float(enc["weight"][sel][0]), "probability": enc["probability"]}))
    out = []
    for i in range(N):
        links = {int(b): W[:, i, b].copy() for b in range(N) if b != i and np.any(W[:, i, b] > 0)}
        pos = np.array([f for f, _ in mine[i]], dtype=np.int64)
        out.append(RobotKnowledge(
            robot=i, robots=N, horizon=M,
            neighbours=np.flatnonzero(W[0, i] > 0).astype(np.int64),
            prior_blocks=blocks_of[i],
            sigma0=None if S0 is None else np.asarray(S0, dtype=float)[3 * i:3 * i + 3].copy(),
            process_noise=None if lam is None else lam[3 * i:3 * i + 3, 3 * i:3 * i + 3].copy(),
            transition=None if A is None else np.asarray(A, dtype=float).copy(),
            links=links, feature_position=pos, feature_id=np.asarray(fs.ids)[pos].copy(),
            encodings=[e for _, e in mine[i]],
            probability=None if fs.probability is None else np.asarray(fs.weights, dtype=float)[pos].copy(),
        ))
    return out


def encode_block(blk: np.ndarray) -> tuple:
    """A prior block on the wire, ``(3K, 3K)`` in (step, coordinate) order: ``("kron", k, l, v)`` when it
    is ``C (x) I_3`` (the isotropic motion and network terms: one value per step pair), else the
    sparse triplets ``(r, c, v)`` of its non-zeros."""
    K = blk.shape[0] // 3
    B4 = blk.reshape(K, 3, K, 3)
    C = B4[:, 0, :, 0]
    if np.array_equal(B4, C[:, None, :, None] * np.eye(3)[None, :, None, :]):
        k, l = np.nonzero(C)
        return ("kron", k.astype(np.int32), l.astype(np.int32), C[k, l])
    r, c = np.nonzero(blk)
    return (r.astype(np.int32), c.astype(np.int32), blk[r, c])


def decode_block(enc: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(r, c, v)`` of the non-zeros of a block encoded by :func:`encode_block`."""
    if len(enc) == 4:
        _, k, l, v = enc
        a = np.arange(3)
        return ((3 * k[:, None] + a).ravel(), (3 * l[:, None] + a).ravel(), np.repeat(v, 3))
    return enc


# --------------------------------------------------------------------------------------------
# The robots and the network that carries their messages
# --------------------------------------------------------------------------------------------
@lru_cache(maxsize=512)
def _triu(s: int) -> tuple[np.ndarray, np.ndarray]:
    return np.triu_indices(s)


def pack_upper(B: np.ndarray) -> np.ndarray:
    return B[_triu(B.shape[0])]


def unpack_upper(v: np.ndarray, s: int) -> np.ndarray:
    B = np.zeros((s, s))
    iu = _triu(s)
    B[iu] = v
    B.T[iu] = v
    return B

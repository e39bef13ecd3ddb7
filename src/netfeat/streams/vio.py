"""One closed-loop visual-inertial run over a stream (:func:`run_vio`): selection and the estimator, frame by frame.

At each frame ``t`` of the stream, :func:`run_vio`:

1. decides whether the image is still from the tracker's flow (every track seen at ``t`` and
   ``t - 1``: the median displacement below :data:`STILL_FLOW`, half a pixel);
2. at a keyframe of the estimator, chooses which observations of ``t`` it receives: ``all``;
   ``floor`` (all but one, drawn uniformly per frame); ``longest-tracked`` (the ``k`` tracks seen
   longest); or a registry selector on the planner's problem (:mod:`.vio_planner`); at other frames the
   estimator takes no observation (it keeps keyframes only);
3. adds the frame to the estimator (:class:`~netfeat.estimation.vio.VisualInertialISAM2`) and
   reads back its causal pose.

The ground truth is read nowhere in the loop; ``netfeat vio``'s study (:mod:`netfeat.experiments.vio.study`)
scores the run afterwards.  The loop lives beside the library (not in the experiments) so that
``netfeat bench`` times it too.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..estimation.stream import make_stream_estimator
from ..estimation.vio import VIOSettings, VisualInertialISAM2
from .vio_planner import VIOPlanner, choose, selection_keys

__all__ = ["BASELINES", "STILL_FLOW", "VIORun", "run_vio", "is_still"]

#: Methods that are not registry selectors: ``all`` (every observation), ``floor`` (all but one random
#: observation a keyframe: the seed-to-seed floor of ``all``) and ``longest-tracked``.
BASELINES = ("all", "floor", "longest-tracked")
#: Median flow (normalized units) below which the image is still: half a pixel of cam0 (fx 458.654).
STILL_FLOW = 0.5 / 458.654


@dataclass
class VIORun:
    """One run: the estimate and what the loop measured.

    Parameters
    ----------
    method : str
        The method (a registry selector, ``all``, ``floor`` or ``longest-tracked``).
    budget : int or None
        Observations a keyframe (None for ``all`` and ``floor``).
    seed : int
        The run's seed.
    causal : tuple of (K, 3, 3), (K, 3) arrays
        Each frame's pose as estimated right after it was added.
    smoothed : tuple of (K, 3, 3), (K, 3) arrays
        The final estimate.
    failed : bool
        Whether the estimator gave up (GTSAM failed).
    failure : str
        Its frame and message ("" when it did not fail).
    selection_s, estimator_s : (K,) float arrays
        Wall time of the selection (the selector on the planner's problem) and of the estimator's
        update, per frame.
    selection_cpu_s, estimator_cpu_s : (K,) float arrays
        The same in CPU time of the process.
    planning_s, planning_cpu_s : (K,) float arrays
        Wall and CPU time of building the planner's problem (prediction, visibility, the H^f, the prior).
    keyframe : (K,) bool array
        The frames where a selection was made (the estimator's keyframes).
    landmarks, dropped : int
        Landmarks the estimator triangulated, and tracks its gate refused.
    chosen : dict[int, int]
        Landmark id -> keyframes it was chosen in.
    visibility : dict[str, int]
        Predicted against realized visibility of the candidates over the horizon (``tp``, ``fp``,
        ``fn``, ``tn``; realized: whether the stream holds the observation), for planned methods.
    """

    method: str
    budget: int | None
    seed: int
    causal: tuple[np.ndarray, np.ndarray]
    smoothed: tuple[np.ndarray, np.ndarray]
    failed: bool
    failure: str
    selection_s: np.ndarray
    estimator_s: np.ndarray
    selection_cpu_s: np.ndarray
    estimator_cpu_s: np.ndarray
    planning_s: np.ndarray
    planning_cpu_s: np.ndarray
    keyframe: np.ndarray
    landmarks: int
    dropped: int
    chosen: dict = field(default_factory=dict)
    visibility: dict = field(default_factory=dict)


def is_still(planner: VIOPlanner, t: int) -> bool:
    """Whether the image is still at frame ``t``: the median flow of the tracks seen at ``t - 1`` and ``t`` below :data:`STILL_FLOW`."""
    if t == 0:
        return True
    a, b = planner.rows(t - 1), planner.rows(t)
    la, lb = planner.landmark[a], planner.landmark[b]
    common, ia, ib = np.intersect1d(la, lb, assume_unique=True, return_indices=True)
    if len(common) == 0:
        return False
    flow = np.linalg.norm(planner.uv[b][ib] - planner.uv[a][ia], axis=1)
    return bool(np.median(flow) < STILL_FLOW)


def _realized(planner: VIOPlanner, ids: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """Whether the stream observes each landmark in each frame: (m, len(frames)) bool (for the diagnostic only)."""
    out = np.zeros((len(ids), len(frames)), dtype=bool)
    for c, f in enumerate(frames.tolist()):
        out[:, c] = np.isin(ids, planner.landmark[planner.rows(f)])
    return out


def _pick(method: str, budget: int | None, t: int, planner: VIOPlanner, est, keys, seed: int, vis_counts: dict,
          clock: np.ndarray):
    """Positions (in frame ``t``'s rows) of the observations handed to the estimator.

    ``clock`` (4,) receives the wall and CPU seconds of planning (the problem) and of the selection.
    """
    rows = planner.rows(t)
    ids = planner.landmark[rows]
    m = len(ids)
    if method == "all":
        return np.arange(m)
    if method == "floor":
        drop = np.random.default_rng(np.random.SeedSequence([seed, t, 0xF1])).integers(m)
        return np.delete(np.arange(m), drop)
    k = int(budget or 0)
    if method == "longest-tracked":
        return np.lexsort((ids, planner.first_seen[ids]))[:k]
    a, ca = time.perf_counter(), time.process_time()
    problem, cand, vis = planner.problem(t, est)
    b, cb = time.perf_counter(), time.process_time()
    rng = np.random.default_rng(np.random.SeedSequence([seed, t, 0x5E1]))
    pos = choose(method, problem, k, keys[cand], rng)
    clock[:] = (b - a, cb - ca, time.perf_counter() - b, time.process_time() - cb)
    hf = planner.horizon_frames(t)
    real = _realized(planner, cand, hf)[:, 1:]
    pred = vis[:, 1:]
    for key, v in (("tp", pred & real), ("fp", pred & ~real), ("fn", ~pred & real), ("tn", ~pred & ~real)):
        vis_counts[key] = vis_counts.get(key, 0) + int(v.sum())
    return pos


def run_vio(stream, method: str, budget: int | None, seed: int = 0, horizon: int = 10,
            settings: VIOSettings | None = None, estimator: str = "vio-isam2",
            estimator_options: dict | None = None) -> VIORun:
    """Run selection and the estimator over the whole stream (see the module docstring).

    Parameters
    ----------
    stream : VisualInertialStream
        The stream (its frames, IMU, calibration; the ground truth is not read).
    method : str
        A registry selector's name, ``all``, ``floor`` or ``longest-tracked``.
    budget : int or None
        Observations handed to the estimator a keyframe (None for ``all`` and ``floor``).
    seed : int
        The run's seed (the selectors' keys and draws).
    horizon : int
        Frames planned ahead.
    settings : VIOSettings, optional
        The estimator's settings (default ``VIOSettings()``).
    estimator : str
        A visual-inertial stream estimator (``vio-isam2``, ``vio-fixed-lag``).
    estimator_options : dict, optional
        Its options (``{"lag_seconds": 3.0}``).

    Returns
    -------
    VIORun
        The run's causal and smoothed trajectories, timings and diagnostics.
    """
    s = settings or VIOSettings()
    est = make_stream_estimator(estimator, stream.times, stream.imu_time, stream.gyro, stream.accel,
                                stream.body_R_camera, stream.body_t_camera, stream.noise, s, **(estimator_options or {}))
    assert isinstance(est, VisualInertialISAM2), estimator  # the loop reads its keyframes and map
    planner = VIOPlanner(stream, horizon, s.pixel_sigma, int(s.keyframe_every))
    keys = selection_keys(seed, int(planner.landmark.max()) + 1)
    K = len(stream.times)
    clock = np.zeros((K, 4))  # planning wall, planning CPU, selection wall, selection CPU
    es, es_cpu = np.zeros(K), np.zeros(K)
    keyframe = np.zeros(K, dtype=bool)
    chosen: dict[int, int] = {}
    vis: dict[str, int] = {}
    for t in range(K):
        rows = planner.rows(t)
        if est.is_keyframe(t) and t > est.init_frame and not est.failed:
            keyframe[t] = True
            pos = np.sort(_pick(method, budget, t, planner, est, keys, int(seed), vis, clock[t]))
        else:
            pos = np.arange(rows.stop - rows.start) if t <= est.init_frame else np.zeros(0, np.int64)
        ids, uv = planner.landmark[rows][pos], planner.uv[rows][pos]
        still = is_still(planner, t)
        b, cb = time.perf_counter(), time.process_time()
        est.add_frame(t, ids, uv, None, still)
        es[t], es_cpu[t] = time.perf_counter() - b, time.process_time() - cb
        if keyframe[t]:
            planner.handed(t, ids, est)
            for j in ids.tolist():
                chosen[j] = chosen.get(j, 0) + 1
    causal = (np.array([est.pose(k)[0] for k in range(K)]), np.array([est.pose(k)[1] for k in range(K)]))
    return VIORun(method, budget, int(seed), causal, est.trajectory(), est.failed, est.failure, clock[:, 2], es,
                  clock[:, 3], es_cpu, clock[:, 0], clock[:, 1], keyframe, est.landmarks, est.dropped, chosen, vis)

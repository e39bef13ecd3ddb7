"""One closed-loop visual-inertial run (:func:`run_vio`), its scores (:func:`score_run`) and the study.

At each frame ``t`` of the stream, :func:`run_vio`:

1. decides whether the image is still from the tracker's flow (every track seen at ``t`` and
   ``t - 1``: the median displacement below :data:`STILL_FLOW`, half a pixel);
2. at a keyframe of the estimator, chooses which observations of ``t`` it receives: ``all``;
   ``floor`` (all but one, drawn uniformly per frame); ``longest-tracked`` (the ``k`` tracks seen
   longest); or a registry selector on the planner's problem (:mod:`.planner`); at other frames the
   estimator takes no observation (it keeps keyframes only);
3. adds the frame to the estimator (:class:`~netfeat.estimation.vio.VisualInertialISAM2`) and
   reads back its causal pose.

The ground truth is read nowhere in the loop; :func:`score_run` uses it afterwards.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ...estimation.metrics import umeyama
from ...estimation.vio import VIOSettings, VisualInertialISAM2
from .planner import VIOPlanner, choose, selection_keys

__all__ = ["BASELINES", "STILL_FLOW", "RPE_FRAMES", "VIORun", "run_vio", "score_run", "align", "ate_sim3",
           "is_still", "DETERMINISTIC", "VIOConfig", "RunResult", "load_stream", "run_job", "study_jobs", "compute_study"]

#: Methods that are not registry selectors: ``all`` (every observation), ``floor`` (all but one random
#: observation a keyframe: the seed-to-seed floor of ``all``) and ``longest-tracked``.
BASELINES = ("all", "floor", "longest-tracked")
#: Median flow (normalized units) below which the image is still: half a pixel of cam0 (fx 458.654).
STILL_FLOW = 0.5 / 458.654
#: Segment length (frames, 1 s at 20 Hz) of the relative translation error.
RPE_FRAMES = 20


@dataclass
class VIORun:
    """One run: the estimate and what the loop measured.

    Attributes
    ----------
    method : str
    budget : int or None
        Observations a keyframe (None for ``all`` and ``floor``).
    seed : int
    causal : tuple of (K, 3, 3), (K, 3) arrays
        Each frame's pose as estimated right after it was added.
    smoothed : tuple of (K, 3, 3), (K, 3) arrays
        The final estimate.
    failed : bool
    failure : str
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
            settings: VIOSettings | None = None) -> VIORun:
    """Run selection and the estimator over the whole stream (see the module docstring)."""
    s = settings or VIOSettings()
    est = VisualInertialISAM2(stream.times, stream.imu_time, stream.gyro, stream.accel, stream.body_R_camera,
                              stream.body_t_camera, stream.noise, s)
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


def align(t: np.ndarray, truth: np.ndarray, scale: bool = False) -> np.ndarray:
    """``t`` (n, 3) aligned onto ``truth`` by least squares: SE(3) (Umeyama), or Sim(3) with ``scale``."""
    if not scale:
        Q, c = umeyama(t, truth)
        return t @ Q.T + c
    mt, mg = t.mean(0), truth.mean(0)
    C = (truth - mg).T @ (t - mt) / len(t)
    U, S, Vt = np.linalg.svd(C)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    Q = U @ D @ Vt
    sc = float(np.trace(np.diag(S) @ D) / ((t - mt) ** 2).sum(1).mean())  # Umeyama's scale
    return sc * (t - mt) @ Q.T + mg


def _rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


def ate_sim3(t: np.ndarray, truth: np.ndarray) -> float:
    """Sim(3)-aligned absolute trajectory error (m)."""
    return _rmse(align(t, truth, scale=True), truth)


def score_run(run: VIORun, stream) -> dict:
    """``ate_m`` (causal, SE(3)-aligned), ``ate_sim3_m``, ``ate_smoothed_m``, ``rpe_translation_m`` on the
    frames with ground truth; all None for a failed run.

    ``rpe_translation_m``: the RMS over every 1-s segment (:data:`RPE_FRAMES`) of the error of the
    causal displacement ``t_{i+20} - t_i`` after the SE(3) alignment (the ground truth has no
    usable attitude, so displacements are compared in the world frame).
    """
    if run.failed:
        return {"ate_m": None, "ate_sim3_m": None, "ate_smoothed_m": None, "rpe_translation_m": None}
    f, truth = stream.truth_frames, stream.truth_position
    ca = align(run.causal[1][f], truth)
    d = RPE_FRAMES
    return {
        "ate_m": _rmse(ca, truth),
        "ate_sim3_m": ate_sim3(run.causal[1][f], truth),
        "ate_smoothed_m": _rmse(align(run.smoothed[1][f], truth), truth),
        "rpe_translation_m": _rmse(ca[d:] - ca[:-d], truth[d:] - truth[:-d]),
    }


# -- the study ---------------------------------------------------------------------------------------

#: Methods whose picks do not depend on the seed: each is run once per budget (seed 0) and that run
#: stands for every seed (its per-seed rows share the trajectory).
DETERMINISTIC = frozenset({"all", "longest-tracked", "greedy", "lazy-greedy"})


@dataclass(frozen=True)
class VIOConfig:
    """What a study runs.

    Attributes
    ----------
    budgets : tuple of int
    methods : tuple of str
    seeds : int
        Seeds ``0..seeds-1`` of every method (paired: common random numbers).
    horizon : int
    floor_seeds : int
        Seeds of the floor (all but one random observation a keyframe); 0 leaves it out.
    workers : int
        Processes (the project's pool, :mod:`netfeat.experiments.executor`).
    data : str or None
        The stream folder (None: the shipped EuRoC V1_01).
    """

    budgets: tuple
    methods: tuple
    seeds: int
    horizon: int
    floor_seeds: int = 10
    workers: int = 1
    data: str | None = None


@dataclass(frozen=True)
class RunResult:
    """A scored run: :class:`VIORun`'s numbers, without its per-frame arrays, and its two trajectories."""

    method: str
    budget: int | None
    seed: int
    scores: dict
    selection_ms_per_frame: float
    planning_ms_per_frame: float
    estimator_ms_per_frame: float
    landmarks: int
    dropped: int
    failed: bool
    failure: str
    chosen_tracks: int
    keyframes_per_chosen_track: float
    visibility: dict
    causal: tuple
    smoothed: tuple


_STREAMS: dict = {}


def load_stream(data: str | None):
    if data not in _STREAMS:
        from ...datasets import load_euroc_v1_01, load_visual_inertial_stream

        _STREAMS[data] = load_euroc_v1_01() if data is None else load_visual_inertial_stream(data)
    return _STREAMS[data]


def run_job(job: tuple) -> RunResult:
    """One ``(data, method, budget, seed, horizon)`` run, scored (a module-level function for the pool)."""
    data, method, budget, seed, horizon = job
    stream = load_stream(data)
    r = run_vio(stream, method, budget, seed, horizon)
    kf = r.keyframe
    ms = (lambda a: float(1e3 * np.median(a[kf])) if kf.any() else 0.0)
    n = max(len(r.chosen), 1)
    return RunResult(method, budget, int(seed), score_run(r, stream), ms(r.selection_cpu_s), ms(r.planning_cpu_s),
                     float(1e3 * np.median(r.estimator_cpu_s[kf])) if kf.any() else 0.0, r.landmarks, r.dropped,
                     r.failed, r.failure, len(r.chosen), float(sum(r.chosen.values()) / n), dict(r.visibility),
                     r.causal, r.smoothed)


def study_jobs(config: VIOConfig) -> list[tuple]:
    """Every run a study makes: ``(data, method, budget, seed, horizon)``; deterministic methods once a budget."""
    jobs = []
    for m in config.methods:
        for k in ([None] if m == "all" else config.budgets):
            for s in ([0] if m in DETERMINISTIC else range(config.seeds)):
                jobs.append((config.data, m, k, s, config.horizon))
    jobs += [(config.data, "floor", None, s, config.horizon) for s in range(config.floor_seeds)]
    return jobs


def compute_study(config: VIOConfig, progress=None) -> list[RunResult]:
    """Run every job of :func:`study_jobs` in the project's pool; results in job order.

    ``progress(done, total)`` is called as runs finish.
    """
    from ..executor import run_local

    jobs = study_jobs(config)
    out: list = [None] * len(jobs)
    done = 0
    for i, value, err in run_local(run_job, jobs, config.workers):
        if err is not None:
            raise err
        out[i] = value
        done += 1
        if progress is not None:
            progress(done, len(jobs))
    return out

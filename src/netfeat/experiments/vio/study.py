"""The ``netfeat vio`` study: each run of :func:`~netfeat.streams.vio.run_vio` scored (:func:`score_run`), and the jobs.

The closed loop itself (selection and the estimator, frame by frame) is :mod:`netfeat.streams.vio`; the
ground truth is read only here, after a run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...estimation.metrics import umeyama
from ...streams.vio import VIORun, run_vio

__all__ = ["RPE_FRAMES", "score_run", "align", "ate_sim3", "DETERMINISTIC", "VIOConfig", "RunResult", "load_stream",
           "run_job", "study_jobs", "compute_study"]

#: Segment length (frames, 1 s at 20 Hz) of the relative translation error.
RPE_FRAMES = 20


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
    estimator : str
        The stream estimator of every run (``vio-isam2``, or ``vio-fixed-lag``).
    estimator_options : tuple of (name, value) pairs
        Its options (``(("lag_seconds", 3.0),)``).
    """

    budgets: tuple
    methods: tuple
    seeds: int
    horizon: int
    floor_seeds: int = 10
    workers: int = 1
    data: str | None = None
    estimator: str = "vio-isam2"
    estimator_options: tuple = ()


@dataclass(frozen=True)
class RunResult:
    """A scored run: :class:`~netfeat.streams.vio.VIORun`'s numbers, without its per-frame arrays, and its two trajectories."""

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
    """One ``(data, method, budget, seed, horizon, estimator, estimator options)`` run, scored (a module-level
    function for the pool)."""
    data, method, budget, seed, horizon, estimator, options = job
    stream = load_stream(data)
    r = run_vio(stream, method, budget, seed, horizon, estimator=estimator, estimator_options=dict(options))
    kf = r.keyframe
    ms = (lambda a: float(1e3 * np.median(a[kf])) if kf.any() else 0.0)
    n = max(len(r.chosen), 1)
    return RunResult(method, budget, int(seed), score_run(r, stream), ms(r.selection_cpu_s), ms(r.planning_cpu_s),
                     float(1e3 * np.median(r.estimator_cpu_s[kf])) if kf.any() else 0.0, r.landmarks, r.dropped,
                     r.failed, r.failure, len(r.chosen), float(sum(r.chosen.values()) / n), dict(r.visibility),
                     r.causal, r.smoothed)


def study_jobs(config: VIOConfig) -> list[tuple]:
    """Every run a study makes: ``(data, method, budget, seed, horizon, estimator, estimator options)``;
    deterministic methods once a budget."""
    jobs = []
    est = (config.estimator, tuple(config.estimator_options))
    for m in config.methods:
        for k in ([None] if m == "all" else config.budgets):
            for s in ([0] if m in DETERMINISTIC else range(config.seeds)):
                jobs.append((config.data, m, k, s, config.horizon, *est))
    jobs += [(config.data, "floor", None, s, config.horizon, *est) for s in range(config.floor_seeds)]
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

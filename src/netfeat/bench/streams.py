"""The ``streams`` section of ``netfeat bench``: selection and the stream estimators, ms per frame, on the shipped streams.

:func:`streams_section` runs the real closed loops of :mod:`netfeat.streams` (the library's, the ones
``netfeat stereo`` and ``netfeat vio`` score) over the first frames of each shipped stream:

* ``kitti``: the first :data:`STREAM_FRAMES` frames of KITTI 00 (about 670 candidates and 66 states a
  frame), each method of :data:`METHODS` at budget :data:`KITTI_BUDGET` with the full-history stereo iSAM2
  (``stereo-isam2``), and leverage again with the stereo fixed-lag smoother (``stereo-fixed-lag``, its default
  lag); each estimator's ATE on those frames (SE(3)-aligned, against the ground truth, after the run) is
  recorded beside its time, for the target "fixed-lag ATE within 5% of iSAM2's";
* ``euroc``: the first frames of EuRoC V1_01 (its static second of initialisation, then keyframes every
  second frame), each method at budget :data:`EUROC_BUDGET` with ``vio-isam2``, and ``all`` (every feature)
  with ``vio-isam2`` and ``vio-fixed-lag`` (its default lag) for the estimators' time, each with its causal
  ATE on those frames.

Per method, ``selection_ms_per_frame`` is the selector's time on the frame's problem and
``planning_ms_per_frame`` the time to build that problem (prediction, visibility, the ``H^f``), each
``{"median", "p95"}`` over the frames where a selection was made, the first one left out (warm-up), in
wall time (``*_cpu_*``: the process's CPU time, the fairer figure on a shared machine).  Per estimator,
``ms_per_frame`` (and ``cpu_ms_per_frame``) is its update per frame (KITTI: every frame with
observations; EuRoC: the keyframes, where it updates), first frame left out.  ``netfeat stereo``'s own
``selection_ms_per_frame`` counts planning and selection together.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np

__all__ = ["streams_section", "STREAM_FRAMES", "METHODS", "KITTI_BUDGET", "EUROC_BUDGET", "median_p95"]

#: Frames of each stream timed: (quick, full).  KITTI's lazy greedy takes about 0.5-1 s a frame
#: (2026-12-22), so the full run's 40 frames cost about a minute; EuRoC's first 20 frames are its
#: static initialisation (no selection), and a keyframe comes every second frame after them.
STREAM_FRAMES = {"kitti": (8, 40), "euroc": (44, 120)}
#: Selection methods timed on each stream (registry selectors).
METHODS = ("leverage", "lazy-greedy", "uniform")
#: Landmarks chosen a frame on KITTI: the largest budget of the fixed-lag target (k <= 50).
KITTI_BUDGET = 50
#: Observations chosen a keyframe on EuRoC: its tracker keeps 12-15 features a frame over the first 200
#: frames (24 over the 30 s), so a larger budget would choose everything and time no selection.
EUROC_BUDGET = 10


def median_p95(seconds: np.ndarray) -> dict[str, float | None]:
    """``{"median", "p95"}`` of per-frame seconds, in milliseconds (None for no frames)."""
    ms = 1e3 * np.asarray(seconds, dtype=float)
    if len(ms) == 0:
        return {"median": None, "p95": None}
    return {"median": float(np.median(ms)), "p95": float(np.percentile(ms, 95))}


def _after_first(mask: np.ndarray) -> np.ndarray:
    """``mask`` without its first True (the warm-up frame)."""
    out = np.asarray(mask, dtype=bool).copy()
    first = np.flatnonzero(out)
    if len(first):
        out[first[0]] = False
    return out


def _kitti_first(frames: int):
    """The first ``frames`` frames of the shipped KITTI 00 stream."""
    from ..datasets import load_kitti00

    s = load_kitti00()
    o = s.observations
    keep = o.frame < frames
    obs = dataclasses.replace(o, frame=o.frame[keep], landmark=o.landmark[keep], uv=o.uv[keep], point=o.point[keep])
    return dataclasses.replace(s, observations=obs, truth_rotation=s.truth_rotation[:frames],
                               truth_translation=s.truth_translation[:frames], times=s.times[:frames], reference=None)


def _euroc_first(frames: int):
    """The first ``frames`` frames of the shipped EuRoC V1_01 stream (and its IMU up to them)."""
    from ..datasets import load_euroc_v1_01

    s = load_euroc_v1_01()
    obs = s.frame < frames
    imu = s.imu_time <= s.times[frames - 1] + 1e-9
    gt = s.truth_frames < frames
    return dataclasses.replace(s, times=s.times[:frames], frame=s.frame[obs], landmark=s.landmark[obs], uv=s.uv[obs],
                               imu_time=s.imu_time[imu], gyro=s.gyro[imu], accel=s.accel[imu],
                               truth_frames=s.truth_frames[gt], truth_position=s.truth_position[gt])


def _kitti(frames: int, seed: int) -> dict[str, Any]:
    from ..estimation.metrics import ate
    from ..streams.stereo import StreamPlanner, run_stream

    stream = _kitti_first(frames)
    planner = StreamPlanner(stream, 10)
    out: dict[str, Any] = {"frames": frames, "budget": KITTI_BUDGET, "horizon": 10}
    runs = {}
    for m in METHODS:
        r = run_stream(stream, m, KITTI_BUDGET, seed, 10, planner=planner)
        sel = _after_first(r.candidates > KITTI_BUDGET)  # frames where the selector chose
        plan, plan_cpu = r.planning_s, r.planning_cpu_s
        assert plan is not None and plan_cpu is not None  # a selector ran: the loop timed its planning
        out[m] = {"selection_ms_per_frame": median_p95((r.selection_s - plan)[sel]),
                  "planning_ms_per_frame": median_p95(plan[sel]),
                  "selection_cpu_ms_per_frame": median_p95((r.selection_cpu_s - plan_cpu)[sel]),
                  "candidates_median": float(np.median(r.candidates)), "frames_timed": int(sel.sum())}
        runs[m] = r
    lev = runs["leverage"]
    fixed = run_stream(stream, "leverage", KITTI_BUDGET, seed, 10, planner=planner, estimator="stereo-fixed-lag")
    out["estimators"] = {}
    for name, r in (("stereo-isam2", lev), ("stereo-fixed-lag", fixed)):
        timed = _after_first(np.ones(len(r.frames), dtype=bool))
        out["estimators"][name] = {"method": "leverage", "budget": KITTI_BUDGET,
                                   "ms_per_frame": median_p95(r.estimator_s[timed]),
                                   "cpu_ms_per_frame": median_p95(r.estimator_cpu_s[timed]),
                                   "ate_m": ate(r.translation, stream.truth_translation[r.frames])}
    return out


def _euroc(frames: int, seed: int) -> dict[str, Any]:
    from ..estimation.metrics import ate
    from ..streams.vio import run_vio

    stream = _euroc_first(frames)
    out: dict[str, Any] = {"frames": frames, "budget": EUROC_BUDGET, "horizon": 10}
    counts = np.bincount(stream.frame, minlength=stream.frames)[:stream.frames]
    for m in METHODS:
        r = run_vio(stream, m, EUROC_BUDGET, seed, 10)
        kf = _after_first(r.keyframe & (counts > EUROC_BUDGET))  # keyframes where the selector chose
        out[m] = {"selection_ms_per_frame": median_p95(r.selection_s[kf]),
                  "planning_ms_per_frame": median_p95(r.planning_s[kf]),
                  "selection_cpu_ms_per_frame": median_p95(r.selection_cpu_s[kf]),
                  "frames_timed": int(kf.sum()), "failed": bool(r.failed)}
    out["estimators"] = {}
    for name in ("vio-isam2", "vio-fixed-lag"):
        r = run_vio(stream, "all", None, seed, 10, estimator=name)
        kf = _after_first(r.keyframe)
        out["estimators"][name] = {"method": "all", "budget": None, "ms_per_frame": median_p95(r.estimator_s[kf]),
                                   "cpu_ms_per_frame": median_p95(r.estimator_cpu_s[kf]),
                                   "frames_timed": int(kf.sum()), "failed": bool(r.failed),
                                   "ate_m": None if r.failed else ate(r.causal[1][stream.truth_frames],
                                                                      stream.truth_position)}
    return out


def streams_section(quick: bool, seed: int = 0, frames: dict[str, int] | None = None) -> dict[str, Any]:
    """``{"kitti": {...}, "euroc": {...}}`` (see the module docstring), or ``{"skipped": why}`` without GTSAM.

    ``frames``: frames of each stream (default :data:`STREAM_FRAMES` of the run).
    """
    from .._linalg import blas_threads
    from ..estimation.gtsam_support import gtsam_available

    if not gtsam_available():
        return {"skipped": "gtsam is not installed"}
    n = {k: v[0] if quick else v[1] for k, v in STREAM_FRAMES.items()}
    n.update(frames or {})
    out: dict[str, Any] = {}
    with blas_threads(1):
        for name, fn in (("kitti", _kitti), ("euroc", _euroc)):
            t0 = time.perf_counter()
            out[name] = fn(n[name], seed)
            out[name]["wall_s"] = time.perf_counter() - t0
    return out

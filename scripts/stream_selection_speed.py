"""Stream selection per frame, the block path against the factor form, side by side in one run.

KITTI 00 (the shipped frames 0-76): each frame's plan (:meth:`netfeat.experiments.stereo.loop.StreamPlanner.plan`,
at GTSAM's own VO estimate, ``stream.reference``: never the ground truth) and then the choice of
:func:`netfeat.experiments.stereo.loop.choose`'s Problem by a registry selector, on

* ``blocks``: the frame's features with their blocks built and no factor form (what ``main`` ran before
  2026-12-22: ``FeatureSet.from_groups(form.block_groups())``), and
* ``form``: the stream's own ``stereo_blocks(factors)``, which keeps the factor form and builds no block.

EuRoC V1_01 (``netfeat vio``'s planner): the keyframe problems of a uniform k = 10 run, recorded, then
timed per method (their features are bearing blocks: no factor form, one path).

CPU milliseconds a frame (``time.process_time``, BLAS on one thread as the selectors run it), median
and 95th percentile over frames, the two KITTI paths alternated frame by frame; the picks of the two
paths are compared (they must be equal).  Usage::

    PYTHONPATH=src python scripts/stream_selection_speed.py [--budget 20] [--every 1] [--no-euroc]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from netfeat import FeatureSet, Problem, kernels
from netfeat._linalg import blas_threads
from netfeat.selection import get_selector

METHODS = ("leverage", "lazy-greedy", "uniform")


def kitti_frames(every: int = 1, horizon: int = 10):
    """``(frame, factors, prior)`` of the shipped KITTI frames (every ``every``-th), planned at GTSAM's VO poses."""
    from netfeat.datasets import load_kitti00
    from netfeat.experiments.stereo.loop import StreamPlanner

    stream = load_kitti00()
    planner = StreamPlanner(stream, horizon, 1.0)
    R, t = stream.reference
    out, plan_ms = [], []
    for f in planner.frames().tolist()[::every]:
        a = time.process_time()
        fac, _, prior, _, _ = planner.plan(f, R, t)
        plan_ms.append(1e3 * (time.process_time() - a))
        out.append((f, fac, prior))
    return out, np.array(plan_ms)


def _select(method: str, problem: Problem, k: int, keys: np.ndarray) -> np.ndarray:
    sel = get_selector(method)
    if k >= problem.m:
        return np.arange(problem.m)
    if method in ("leverage", "uniform"):
        return sel.select(problem, k, rng=0, keys=keys[:problem.m]).selected  # type: ignore[call-arg]
    return sel.select(problem, k, rng=0).selected


def time_kitti(frames, k: int, methods=METHODS) -> dict:
    """``{method: {path: ms (frames,)}}`` and the number of frames whose picks differ between the paths."""
    from netfeat.models.stereo import stereo_blocks

    keys = np.random.default_rng(0).exponential(size=10_000)
    out: dict = {m: {"blocks": [], "form": []} for m in methods}
    differ = 0
    for _, fac, prior in frames:
        for m in methods:
            picks = {}
            for path in ("blocks", "form"):
                a = time.process_time()
                if path == "form":
                    fs = stereo_blocks(fac)
                else:
                    form = fac.schur()
                    fs = FeatureSet.from_groups(form.n, form.m, form.block_groups(), ids=fac.kept)
                picks[path] = _select(m, Problem(prior, fs, validate=False), k, keys)
                out[m][path].append(1e3 * (time.process_time() - a))
            differ += int(not np.array_equal(picks["blocks"], picks["form"]))
    return {m: {p: np.array(v) for p, v in d.items()} for m, d in out.items()}, differ


def euroc_problems():
    """The keyframe problems of a uniform k = 10 ``netfeat vio`` run on the shipped EuRoC data, recorded."""
    from netfeat.experiments.vio import planner as vp, study

    recorded, plan_ms = [], []
    original = vp.VIOPlanner.problem

    def record(self, t, est):
        a = time.process_time()
        out = original(self, t, est)
        plan_ms.append(1e3 * (time.process_time() - a))
        recorded.append(out[0])
        return out

    vp.VIOPlanner.problem = record  # type: ignore[method-assign]
    try:
        study.run_vio(study.load_stream(None), "uniform", 10, 0)
    finally:
        vp.VIOPlanner.problem = original  # type: ignore[method-assign]
    return recorded, np.array(plan_ms)


def time_euroc(problems, k: int, methods=METHODS) -> dict:
    keys = np.random.default_rng(0).exponential(size=10_000)
    out: dict = {m: [] for m in methods}
    for p in problems:
        for m in methods:
            a = time.process_time()
            _select(m, p, k, keys)
            out[m].append(1e3 * (time.process_time() - a))
    return {m: np.array(v) for m, v in out.items()}


def _stat(x: np.ndarray) -> str:
    return f"{np.median(x):8.2f} {np.percentile(x, 95):8.2f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--budget", type=int, nargs="+", default=[20, 100])
    ap.add_argument("--every", type=int, default=1, help="time every n-th KITTI frame")
    ap.add_argument("--no-euroc", action="store_true")
    args = ap.parse_args()
    print("kernels:", kernels.warm_up())
    with blas_threads(1):
        frames, plan = kitti_frames(args.every)
        print(f"KITTI: {len(frames)} frames, plan (unchanged) median/p95 ms {_stat(plan)}")
        print(f"{'method':12s} {'k':>4s} {'blocks med':>10s} {'p95':>8s} {'form med':>10s} {'p95':>8s} {'ratio':>6s}")
        for k in args.budget:
            t, differ = time_kitti(frames, k)
            for m, d in t.items():
                ratio = np.median(d["blocks"]) / np.median(d["form"])
                print(f"{m:12s} {k:4d} {_stat(d['blocks'])}   {_stat(d['form'])} {ratio:6.1f}")
            print(f"  frames whose picks differ between the paths at k = {k}: {differ}")
        if not args.no_euroc:
            problems, plan = euroc_problems()
            print(f"EuRoC: {len(problems)} keyframes, median {np.median([p.m for p in problems]):.0f} candidates, "
                  f"n = {np.median([p.n for p in problems]):.0f}; plan median/p95 ms {_stat(plan)}")
            for k in (10,):
                for m, d in time_euroc(problems, k).items():
                    print(f"{m:12s} {k:4d} {_stat(d)}")


if __name__ == "__main__":
    main()

"""The benchmark's seeded scenes: ``random_scene`` trajectories with exactly ``m`` triangulable landmarks.

``random_scene`` trajectories (robots 1 apart, moving 0.3 per step) with cameras of field of
view 60 degrees and range 4: every landmark is seen by a few robots over part of the horizon,
so supports stay local (about 10 observations, ``s_f`` about 30 of n states, at every N).
Landmarks are uniform in the box of ``random_scene`` (the trajectories' box grown by range/2
horizontally and 2 vertically); the first ``m`` triangulable ones are kept.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .result import SceneStats

__all__ = ["bench_scene", "scene_stats", "FOV_DEG", "MAX_RANGE"]

#: Camera of the benchmark scenes (see module docstring): full field of view, degrees, and range.
FOV_DEG, MAX_RANGE = 60.0, 4.0


def bench_scene(robots: int, candidates: int, seed: int = 0, fov_deg: float = FOV_DEG, max_range: float = MAX_RANGE,
                horizon: int = 20):
    """A :class:`~netfeat.scenarios.Scene` with exactly ``candidates`` triangulable landmarks.

    Trajectories and cameras come from ``random_scene(robots, horizon, 0, seed)``; landmarks
    are drawn uniformly from ``random_scene``'s landmark box in chunks (seeded by ``seed``),
    their visibility computed chunk by chunk (it is (L, K, N) per chunk), and the first
    ``candidates`` triangulable ones are kept in draw order.
    """
    from ..models.vision import TRIANGULATION_RTOL, feature_information, visibility
    from ..scenarios import random_scene

    base = random_scene(robots, horizon, 0, seed, fov_deg=fov_deg, max_range=max_range)
    pos = base.positions
    lo = pos.reshape(-1, 3).min(axis=0) - [max_range / 2, max_range / 2, 2.0]
    hi = pos.reshape(-1, 3).max(axis=0) + [max_range / 2, max_range / 2, 2.0]
    rng = np.random.default_rng([seed, 6])
    K, N = pos.shape[:2]
    # Draw about 8 landmarks per wanted candidate at a time, with at most 160 MB of (L, K, N, 3) temporaries.
    chunk = int(min(max(256, 8 * candidates), max(256, 2e7 // (K * N * 3))))
    kept_lm, kept_vis = [], []
    have = 0
    for _ in range(10_000):
        lm = rng.uniform(lo, hi, (chunk, 3))
        vis = visibility(pos, base.camera_rotation, base.camera_offset, lm, fov_deg, max_range)
        two = vis.reshape(chunk, -1).sum(axis=1) >= 2
        lm, vis = lm[two], vis[two]
        if len(lm):
            terms = feature_information(pos, base.camera_rotation, base.camera_offset, lm, vis,
                                        base.sigma_vision, TRIANGULATION_RTOL)
            ok = np.asarray(terms.features.ids)
            kept_lm.append(lm[ok])
            kept_vis.append(vis[ok])
            have += len(ok)
        if have >= candidates:
            break
    lm = np.concatenate(kept_lm)[:candidates]
    vis = np.concatenate(kept_vis)[:candidates]
    return dataclasses.replace(base, landmarks=lm, visible=vis)


def scene_stats(problem) -> SceneStats:
    """The size of ``problem``: n, m, the support sizes ``s_f`` and the memory of the ``H^f`` blocks."""
    s = problem.features.sizes
    return SceneStats(n=problem.n, m=problem.m, mean_support=float(s.mean()), max_support=int(s.max()),
                      block_MiB=float((s.astype(float) ** 2).sum() * 8 / 2**20), groups=len(problem.features.groups))

"""The benchmark's seeded scenes: ``random_scene`` trajectories with exactly ``m`` triangulable landmarks.

``random_scene`` trajectories (robots 1 apart, moving 0.3 per step) with cameras of field of
view 60 degrees and range 4: every landmark is seen by a few robots over part of the horizon,
so supports stay local (about 10 observations, ``s_f`` about 30 of n states, at every N).
Landmarks are uniform in the box of ``random_scene`` (the trajectories' box grown by range/2
horizontally and 2 vertically); the first ``m`` triangulable ones are kept.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from .result import SceneStats

__all__ = ["bench_scene", "scene_stats", "FOV_DEG", "MAX_RANGE", "BenchSizes", "PAPER_SIZES", "TEST_SIZES"]

#: Camera of the benchmark scenes (see module docstring): full field of view, degrees, and range.
FOV_DEG, MAX_RANGE = 60.0, 4.0


@dataclass(frozen=True)
class BenchSizes:
    """The sizes ``netfeat bench`` runs at (:data:`PAPER_SIZES`); :data:`TEST_SIZES` runs every path small.

    The scenes keep their labels (``paper-62``, ``paper-2500``, ``large-25000``: the JSON's keys name
    the role of a scene) whatever their size; their ``scenes`` record gives the real ``n`` and ``m``.

    Attributes
    ----------
    robots : int
        N of the paper-size scenes (10).
    small_m, paper_m : int
        Candidates of the ``paper-62`` and ``paper-2500`` scenes (62, 2,500).
    budgets : (int, int)
        The small and the large budget of (c)-(f) (20, 100).
    naive_k : (int, int, int)
        Budgets of the naive reference: greedy log det, greedy trace, greedy log det on ``paper_m`` (20, 10, 2).
    large_robots, large_m, large_k : int
        The large size: N, candidates and budget (100, 25,000, 200).
    scan_m, scan_N : tuple of int
        The size scans: candidates at N = ``robots`` and teams at ``scan_per_robot N`` candidates (the quick run
        keeps the first four and three).
    scan_per_robot : int
        Candidates per robot of the scan against N (250).
    scenario : tuple of (str, value) pairs
        :class:`~netfeat.scenarios.paper.PaperScenario` overrides of the case-study, estimator and floor steps
        (none: the paper's scenario).
    warm_steps : int
        Loop steps run before a case-study step is timed (20).
    estimator_steps : int
        Steps of the full run's ``estimators`` section (40).
    estimator_long_steps : int
        Steps of the full run's longer nonlinear trial in the ``estimators`` section (100).
    stream_frames : tuple of (str, int) pairs
        Frames of each stream in the ``streams`` section (none: :data:`netfeat.bench.streams.STREAM_FRAMES`).
    """

    robots: int = 10
    small_m: int = 62
    paper_m: int = 2500
    budgets: tuple[int, int] = (20, 100)
    naive_k: tuple[int, int, int] = (20, 10, 2)
    large_robots: int = 100
    large_m: int = 25_000
    large_k: int = 200
    scan_m: tuple[int, ...] = (62, 250, 1000, 2500, 5000)
    scan_N: tuple[int, ...] = (2, 5, 10, 20, 50, 100)
    scan_per_robot: int = 250
    scenario: tuple[tuple[str, Any], ...] = ()
    warm_steps: int = 20
    estimator_steps: int = 40
    estimator_long_steps: int = 100
    stream_frames: tuple[tuple[str, int], ...] = ()

    @property
    def scenario_kw(self) -> dict[str, Any]:
        """:attr:`scenario` as keyword arguments of :class:`~netfeat.scenarios.paper.PaperScenario`."""
        return dict(self.scenario)


#: The benchmark's sizes: the paper's (N = 10, M = 20) and the large one (N = 100).
PAPER_SIZES = BenchSizes()
#: Every path of the full benchmark at a size the test suite can afford (a few seconds a section).
TEST_SIZES = BenchSizes(robots=3, small_m=12, paper_m=40, budgets=(3, 6), naive_k=(3, 2, 2), large_robots=4,
                        large_m=60, large_k=8, scan_m=(12, 24), scan_N=(2, 3), scan_per_robot=10,
                        scenario=(("robots", 3), ("landmarks", 60), ("steps", 12), ("horizon", 5)), warm_steps=2,
                        estimator_steps=8, estimator_long_steps=10, stream_frames=(("kitti", 4), ("euroc", 26)))


def bench_scene(robots: int, candidates: int, seed: int = 0, fov_deg: float = FOV_DEG, max_range: float = MAX_RANGE,
                horizon: int = 20):
    """A :class:`~netfeat.scenarios.Scene` with exactly ``candidates`` triangulable landmarks.

    Trajectories and cameras come from ``random_scene(robots, horizon, 0, seed)``; landmarks
    are drawn uniformly from ``random_scene``'s landmark box in chunks (seeded by ``seed``),
    their visibility computed chunk by chunk (it is (L, K, N) per chunk), and the first
    ``candidates`` triangulable ones are kept in draw order.

    Parameters
    ----------
    robots : int
        ``N``.
    candidates : int
        Number of triangulable landmarks to keep.
    seed : int
        The scene's seed.
    fov_deg : float
        The cameras' field of view, degrees.
    max_range : float
        The cameras' range.
    horizon : int
        ``M``.

    Returns
    -------
    Scene
        The scene, with exactly ``candidates`` landmarks.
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

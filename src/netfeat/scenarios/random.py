"""Random scenes: smooth trajectories, forward-looking cameras and scattered landmarks."""

from __future__ import annotations

import numpy as np

from .._validation import RandomLike, check_float, check_int, check_random_state
from ..models.network import DEFAULT_MIN_LINK_WEIGHT
from ..problem import Problem
from .scene import Scene, camera_looking_along

__all__ = ["random_scene", "random_problem"]


def random_scene(
    robots: int = 3,
    horizon: int = 5,
    landmarks: int = 50,
    rng: RandomLike = None,
    *,
    speed: float = 0.3,
    spacing: float = 1.0,
    fov_deg: float = 90.0,
    max_range: float = 8.0,
    sigma_vision: float = 0.05,
    process_std: float = 0.05,
    initial_std: float = 0.1,
    alpha: float = 1.0,
    beta: float = 1.0,
    comm_range: float = np.inf,
    landmarks_per_robot: float | None = None,
    min_link_weight: float | None = None,
) -> Scene:
    """A random scene with smooth trajectories (documented distribution, seeded).

    * Robots start on a line across the direction of travel, ``spacing`` apart, with
      jitter of 0.2 ``spacing``; they move at about ``speed`` per step along a shared
      random heading in the x-y plane, each with its own sinusoidal weave
      (amplitude up to 0.5, period 8 to 20 steps) in position and height.
    * Each camera looks along its robot's direction of travel, turned by a random yaw in
      +-30 degrees and pitched by +-10 degrees; it has field of view ``fov_deg`` and range
      ``max_range``.
    * Landmarks are uniform in the box that holds the trajectories, grown by ``max_range / 2``
      in every horizontal direction and by 2 in height: an axis-aligned box with ``landmarks``,
      the box in the formation's own frame (across, along the heading, up) with
      ``landmarks_per_robot``.
    * Noise: ``Sigma_t = initial_std^2 I``, ``Lambda = process_std^2 I``, ``A = I``.
    * Links ``alpha exp(-beta d)`` between robots closer than ``comm_range`` (inf: all pairs).
    * Density: the formation keeps its ``spacing`` whatever N, and the box grows with it, so
      ``landmarks_per_robot`` (which, when given, replaces ``landmarks`` by
      ``round(landmarks_per_robot * N)``) keeps the landmarks per unit area, the neighbours of
      each robot and the observations per landmark constant as N grows.
    * ``min_link_weight``: see :class:`~netfeat.scenarios.Scene` (default there).
    """
    N = check_int(robots, "robots", low=1)
    M = check_int(horizon, "horizon", low=1)
    if landmarks_per_robot is not None:
        landmarks = int(round(check_float(landmarks_per_robot, "landmarks_per_robot", low=0.0) * N))
    L = check_int(landmarks, "landmarks", low=0)
    speed = check_float(speed, "speed", low=0.0)
    max_range = check_float(max_range, "max_range", low=0.0, low_open=True)  # finite: it sizes the landmark box
    _check_memory(N, M, L)
    g = check_random_state(rng)
    heading = g.uniform(0, 2 * np.pi)
    fwd = np.array([np.cos(heading), np.sin(heading), 0.0])
    side = np.array([-fwd[1], fwd[0], 0.0])
    k = np.arange(M + 1)[:, None]
    start = (np.arange(N) - (N - 1) / 2)[:, None] * spacing * side + g.normal(0, 0.2 * spacing, (N, 3)) * [1, 1, 0.5]
    amp = g.uniform(0, 0.5, (N, 2))
    period = g.uniform(8, 20, (N, 2))
    phase = g.uniform(0, 2 * np.pi, (N, 2))
    weave_side = amp[:, 0] * np.sin(2 * np.pi * k / period[:, 0] + phase[:, 0])  # (K, N)
    weave_up = amp[:, 1] * np.sin(2 * np.pi * k / period[:, 1] + phase[:, 1])
    pos = start[None] + speed * k[:, :, None] * fwd + weave_side[:, :, None] * side + weave_up[:, :, None] * np.array([0, 0, 1.0])
    vel = np.gradient(pos, axis=0)
    yaw = g.uniform(-np.pi / 6, np.pi / 6, N)
    pitch = g.uniform(-np.pi / 18, np.pi / 18, N)
    h = np.arctan2(vel[..., 1], vel[..., 0]) + yaw
    look = np.stack([np.cos(h) * np.cos(pitch), np.sin(h) * np.cos(pitch), np.broadcast_to(np.sin(pitch), h.shape)], axis=-1)
    rot = camera_looking_along(look)
    if landmarks_per_robot is None:
        lo = pos.reshape(-1, 3).min(axis=0) - [max_range / 2, max_range / 2, 2.0]
        hi = pos.reshape(-1, 3).max(axis=0) + [max_range / 2, max_range / 2, 2.0]
        lm = g.uniform(lo, hi, (L, 3))
    else:
        # The box in the formation's frame (side, forward, up): its area grows like N, so the
        # density is constant (an axis-aligned box of a diagonal formation grows like N^2).
        frame = np.stack([side, fwd, np.array([0.0, 0.0, 1.0])])  # rows: the frame's axes in world
        local = pos.reshape(-1, 3) @ frame.T
        lo = local.min(axis=0) - [max_range / 2, max_range / 2, 2.0]
        hi = local.max(axis=0) + [max_range / 2, max_range / 2, 2.0]
        lm = g.uniform(lo, hi, (L, 3)) @ frame
    return Scene(
        min_link_weight=DEFAULT_MIN_LINK_WEIGHT if min_link_weight is None else min_link_weight,
        positions=pos,
        camera_rotation=rot,
        camera_offset=np.zeros((N, 3)),
        landmarks=lm,
        sigma_vision=sigma_vision,
        initial_covariance=initial_std**2 * np.eye(3 * N),
        process_noise=process_std**2 * np.eye(3),
        transition=np.eye(3),
        alpha=alpha,
        beta=beta,
        fov_deg=fov_deg,
        max_range=max_range,
        comm_range=comm_range,
    )


def _check_memory(N: int, M: int, L: int) -> None:
    """Refuse a scene whose problem cannot fit, before anything is allocated.

    Below :data:`~netfeat.scenarios.scene.SPARSE_PRIOR_MIN_N` states ``build_problem`` makes the
    dense (n, n) ``H_bar``, network term and prior (three float64 matrices, n = 3 N (M + 1)) and the
    (L, M+1, N) visibility; above it the prior is sparse and the scores work on a band of the
    team's width, so the estimate is :data:`SPARSE_BYTES_PER_STATE` per state (measured).
    """
    from .._memory import check_fits, dense_problem_bytes
    from .scene import SPARSE_PRIOR_MIN_N

    n = 3 * N * (M + 1)
    if n < SPARSE_PRIOR_MIN_N:
        check_fits(dense_problem_bytes(n) + L * (M + 1) * N,
                   f"A random scene with {N} robots and horizon {M} (three dense ({n}, {n}) float64 matrices)",
                   "Lower --robots or --horizon.")
    else:
        check_fits(SPARSE_BYTES_PER_STATE * n,
                   f"A random scene with {N} robots and horizon {M} (a sparse problem of {n} states)",
                   "Lower --robots or --horizon.")


#: Memory per state of a sparse problem built and scored: the measured peak of `netfeat problem
#: random` and `netfeat scores --solver sketch` at N = 1,000, M = 10 (n = 33,000) was 4.3 to 4.5 GB,
#: about 140 kB per state (the scores hold several copies of a band about 700 states wide).
SPARSE_BYTES_PER_STATE = 140_000


def random_problem(robots: int = 3, horizon: int = 5, landmarks: int = 50, rng: RandomLike = None, **kw) -> Problem:
    """``random_scene(...).build_problem()``."""
    return random_scene(robots, horizon, landmarks, rng, **kw).build_problem()

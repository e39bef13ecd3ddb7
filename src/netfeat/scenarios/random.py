"""Random scenes: smooth trajectories, forward-looking cameras and scattered landmarks."""

from __future__ import annotations

import numpy as np

from .._validation import RandomLike, check_float, check_int, check_random_state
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
      in every horizontal direction and by 2 in height.
    * Noise: ``Sigma_t = initial_std^2 I``, ``Lambda = process_std^2 I``, ``A = I``.
    """
    N = check_int(robots, "robots", low=1)
    M = check_int(horizon, "horizon", low=1)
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
    lo = pos.reshape(-1, 3).min(axis=0) - [max_range / 2, max_range / 2, 2.0]
    hi = pos.reshape(-1, 3).max(axis=0) + [max_range / 2, max_range / 2, 2.0]
    lm = g.uniform(lo, hi, (L, 3))
    return Scene(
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
    )


def _check_memory(N: int, M: int, L: int) -> None:
    """Refuse a scene whose problem cannot fit: build_problem makes the dense (n, n) ``H_bar``,
    network term and prior (three float64 matrices, n = 3 N (M + 1)) and the (L, M+1, N) visibility."""
    from .._memory import check_fits, dense_problem_bytes

    n = 3 * N * (M + 1)
    check_fits(dense_problem_bytes(n) + L * (M + 1) * N,
               f"A random scene with {N} robots and horizon {M} (three dense ({n}, {n}) float64 matrices)",
               "Lower --robots or --horizon.")


def random_problem(robots: int = 3, horizon: int = 5, landmarks: int = 50, rng: RandomLike = None, **kw) -> Problem:
    """``random_scene(...).build_problem()``."""
    return random_scene(robots, horizon, landmarks, rng, **kw).build_problem()

"""Random scenes: smooth trajectories, forward-looking cameras and scattered landmarks."""

from __future__ import annotations

import numpy as np

from ..models.network import DEFAULT_MIN_LINK_WEIGHT
from ..problem import Problem
from ..validation import RandomLike, check_float, check_int, check_random_state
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

    Parameters
    ----------
    robots : int
        ``N``.
    horizon : int
        ``M``: the window holds ``M + 1`` steps.
    landmarks : int
        Number of landmarks (replaced by ``landmarks_per_robot`` when that is given).
    rng : None, int or numpy.random.Generator
        The scene's randomness.
    speed : float
        Distance travelled per step.
    spacing : float
        Distance between neighbouring robots of the formation.
    fov_deg : float
        The cameras' full field of view, degrees.
    max_range : float
        The cameras' range.
    sigma_vision : float
        Bearing noise standard deviation.
    process_std : float
        Process noise standard deviation per axis (``Lambda = process_std^2 I``).
    initial_std : float
        Standard deviation of the first step's state (``Sigma_t = initial_std^2 I``).
    alpha, beta : float
        Link strength and decay of the weights ``alpha exp(-beta d)``.
    comm_range : float
        Communication range (inf: every pair is linked).
    landmarks_per_robot : float, optional
        Landmarks per robot: ``round(landmarks_per_robot * N)`` in the formation's box.
    min_link_weight : float, optional
        Relative weight below which a link is dropped (the :class:`~netfeat.scenarios.Scene` default).

    Returns
    -------
    Scene
        The scene over the horizon.
    """
    N = check_int(robots, "robots", low=1)
    M = check_int(horizon, "horizon", low=1)
    if landmarks_per_robot is not None:
        landmarks = int(round(check_float(landmarks_per_robot, "landmarks_per_robot", low=0.0) * N))
    L = check_int(landmarks, "landmarks", low=0)
    speed = check_float(speed, "speed", low=0.0)
    max_range = check_float(max_range, "max_range", low=0.0, low_open=True)  # finite: it sizes the landmark box
    _check_memory(N, M, 0)
    g = check_random_state(rng)
    pos, rot, side, fwd = _trajectories(g, N, M, speed, spacing)
    lo, hi, frame = _landmark_box(pos, side, fwd, max_range, landmarks_per_robot is not None)
    _check_memory(N, M, L, _landmark_bytes(pos, rot, lo, hi, frame, fov_deg, max_range, L))
    lm = g.uniform(lo, hi, (L, 3)) if frame is None else g.uniform(lo, hi, (L, 3)) @ frame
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


def _trajectories(g: np.random.Generator, N: int, M: int, speed: float, spacing: float):
    """The formation's ``(positions (K, N, 3), camera rotations (K, N, 3, 3), side, forward)``, K = M + 1.

    Draws from ``g``, in this order: the heading, the start jitter, the weaves' amplitudes, periods
    and phases, the cameras' yaws and pitches (see :func:`random_scene`).
    """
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
    return pos, rot, side, fwd


def _landmark_box(pos, side, fwd, max_range: float, formation_frame: bool):
    """``(lo, hi, frame)`` of the landmarks' uniform box: axis-aligned (``frame`` None), or in the
    formation's frame (side, forward, up), whose area grows like N, so that the density is constant
    (an axis-aligned box of a diagonal formation grows like N^2)."""
    frame = np.stack([side, fwd, np.array([0.0, 0.0, 1.0])]) if formation_frame else None  # rows: axes
    local = pos.reshape(-1, 3) if frame is None else pos.reshape(-1, 3) @ frame.T
    grow = [max_range / 2, max_range / 2, 2.0]
    return local.min(axis=0) - grow, local.max(axis=0) + grow, frame


def _check_memory(N: int, M: int, L: int, per_landmark: float = 0.0) -> None:
    """Refuse a scene whose problem cannot fit, before anything is allocated.

    Below :data:`~netfeat.scenarios.scene.SPARSE_PRIOR_MIN_N` states ``build_problem`` makes the
    dense (n, n) ``H_bar``, network term and prior (three float64 matrices, n = 3 N (M + 1)); above
    it the prior is sparse and the scores work on a band of the team's width, so the estimate is
    :data:`SPARSE_BYTES_PER_STATE` per state (measured).  ``L`` landmarks add ``per_landmark``
    bytes each (:func:`_landmark_bytes`), added to the dense figure and compared with the sparse
    one (which was measured with its scene's blocks).
    """
    from .._memory import check_fits, dense_problem_bytes
    from .scene import SPARSE_PRIOR_MIN_N

    n = 3 * N * (M + 1)
    lm = f" and {L} landmarks" if L else ""
    if n < SPARSE_PRIOR_MIN_N:
        what = f"three dense ({n}, {n}) float64 matrices"
        nbytes = dense_problem_bytes(n) + L * per_landmark
    else:
        # The measured per-state figure includes the H^f blocks of its scene: the larger of the two.
        what = f"a sparse problem of {n} states"
        nbytes = max(SPARSE_BYTES_PER_STATE * n, L * per_landmark)
    if L:
        what += f", landmark arrays, visibility and H^f blocks of about {per_landmark / 1e3:.3g} kB per landmark"
    check_fits(nbytes, f"A random scene with {N} robots, horizon {M}{lm} ({what})",
               "Lower --landmarks, --robots or --horizon." if L else "Lower --robots or --horizon.")


#: A pilot of this many landmarks, drawn with their own fixed seed from the scene's box, gives the
#: expected number of cameras within range of a landmark and seeing it (the random scene's draws
#: are untouched).
PILOT_LANDMARKS = 256
#: Bytes per landmark independent of the views: its (3,) float64 position, the uniform draw's
#: temporaries, the cKDTree's copy and index, the kept landmark in the scene dict (5 x 24 + 16).
LANDMARK_BYTES = 136
#: Bytes per (landmark, camera) entry of the dense visibility test (an (L, K, N, 3) difference,
#: distances, cosines and masks: 24 + 8 + 8 + 8), used when L K N <= DENSE_VISIBILITY_MAX.
DENSE_VISIBILITY_BYTES = 48
#: Bytes per (landmark, camera) pair within range on the cKDTree path: the distance matrix
#: (24), int64 copies of its indices (16), differences (24), distances, cosines, masks and sorts.
PAIR_BYTES = 112
#: Bytes per entry of an H^f block (8 (3 o)^2 for o views): the block, its copy in the size
#: groups, and the temporaries of feature_information (measured 2.5 x 8 at L = 200,000).
BLOCK_ENTRY_BYTES = 24


def _landmark_bytes(pos, rot, lo, hi, frame, fov_deg: float, max_range: float, L: int) -> float:
    """Expected peak bytes per landmark of ``build_problem`` and writing its file, from a pilot.

    The pilot's landmarks come from the same box as the scene's; for each, the cameras within
    range (the cKDTree's pairs) and those that see it (by :func:`~netfeat.models.vision.visibility`;
    its H^f block is ``3 o x 3 o``) are counted, in chunks.
    """
    from ..models.vision import camera_centres, visibility
    from .scene import DENSE_VISIBILITY_MAX

    if L == 0:
        return 0.0
    K, N = pos.shape[:2]
    pilot = np.random.default_rng(0).uniform(lo, hi, (min(L, PILOT_LANDMARKS), 3))
    if frame is not None:
        pilot = pilot @ frame
    offset = np.zeros((N, 3))
    cams = camera_centres(pos, rot, offset).reshape(-1, 3)
    near, seen = np.zeros(len(pilot)), np.zeros(len(pilot))
    step = max(1, 2_000_000 // len(cams))  # at most 2e6 (landmark, camera) entries at a time
    for a in range(0, len(pilot), step):
        chunk = pilot[a:a + step]
        dist = np.linalg.norm(chunk[:, None, :] - cams[None], axis=-1)
        near[a:a + step] = ((dist <= max_range) & (dist > 0)).sum(axis=1)
        seen[a:a + step] = visibility(pos, rot, offset, chunk, fov_deg, max_range).reshape(len(chunk), -1).sum(axis=1)
    dense = L * K * N <= DENSE_VISIBILITY_MAX
    vis = DENSE_VISIBILITY_BYTES * K * N if dense else PAIR_BYTES * float(near.mean())
    blocks = BLOCK_ENTRY_BYTES * float(np.mean(np.where(seen >= 2, (3 * seen) ** 2, 0.0)))
    return LANDMARK_BYTES + vis + blocks


#: Memory per state of a sparse problem built and scored: the measured peak of `netfeat problem
#: random` and `netfeat scores --solver sketch` at N = 1,000, M = 10 (n = 33,000) was 4.3 to 4.5 GB,
#: about 140 kB per state (the scores hold several copies of a band about 700 states wide).
SPARSE_BYTES_PER_STATE = 140_000


def random_problem(robots: int = 3, horizon: int = 5, landmarks: int = 50, rng: RandomLike = None, **kw) -> Problem:
    """``random_scene(...).build_problem()``.

    Parameters
    ----------
    robots, horizon, landmarks : int
        As in :func:`random_scene`.
    rng : None, int or numpy.random.Generator
        The scene's randomness.
    **kw
        The other keywords of :func:`random_scene`.

    Returns
    -------
    Problem
        The scene's selection problem (with its scene keys).
    """
    return random_scene(robots, horizon, landmarks, rng, **kw).build_problem()

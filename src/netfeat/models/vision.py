"""Vision model and per-feature information (paper section IV-C).

Robot ``i`` at step ``tau`` sees landmark ``y_f`` along the unit bearing ``u``
(camera frame); with ``U = skew(u)`` and the world-from-camera rotation
``R = R_tau^i R_c^i`` the linear model is (eq. noisy_vision_model_ith_alt)

    z = U R^T (x_tau^i - y_f) + eta,      eta ~ N(0, sigma_i^2 I_3).

Stacking every observation of ``f`` over the horizon gives
``z = F x + E y_f + eta`` (eq. camera_model_forward) and the Schur complement
that marginalises the unknown landmark (eq. Hf_mat)

    H^f = sigma^-2 (F^T F - F^T E (E^T E)^-1 E^T F).

Because ``(U R^T)^T (U R^T) = I - b b^T`` with ``b = R u`` the world bearing
(docs/paper-notes.md, note 8), each observation contributes the projector ``P_o = I - b_o b_o^T``
weighted by ``w_o = sigma_i^-2``, and on the support of ``f``

    H^f[o, p] = delta_op w_o P_o - w_o P_o S^-1 w_p P_p,     S = sum_o w_o P_o.

:func:`feature_information` evaluates this for all landmarks at once, batched by
the number of observations; :func:`stacked_model` builds the literal ``F``, ``E``
of the paper for brute-force checks.

The camera's own model (the nonlinear world's sensor and estimators,
:mod:`netfeat.estimation.measurements`) is the same sum with ``w_o = (sigma_angle d_o)^-2``, the
linearized Fisher information of a unit bearing at distance ``d_o``, and with the landmark's
current information ``Lambda_f`` added to ``S``: :func:`bearing_information` (any list of
observations, e.g. one robot's predicted poses) and :func:`camera_information` (a window, as
:func:`feature_information`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._linalg import blas_threads
from ..errors import InputError
from ..features import FeatureSet
from ..kernels import STACKED_MIN_PER_SIZE, vision_kernels
from ..validation import check_array, check_float
from ._vision_blocks import grouped_features, rejection_reasons
from .geometry import skew

__all__ = [
    "VisionTerms",
    "camera_centres",
    "visibility",
    "world_bearings",
    "observation_jacobians",
    "feature_information",
    "bearing_information",
    "camera_information",
    "stacked_model",
    "visible_observations",
    "TRIANGULATION_RTOL",
]

#: A landmark is triangulable when ``lambda_min(S) > TRIANGULATION_RTOL * lambda_max(S)``
#: for ``S = sum_o w_o (I - b_o b_o^T)`` (``E^T E`` of the paper up to sigma).  For two
#: bearings at angle ``phi`` this ratio is about ``(1 - cos phi) / 2``, so 1e-6 rejects
#: parallax below about 0.1 degree, where the Schur complement is numerically meaningless.
TRIANGULATION_RTOL = 1e-6


@dataclass(frozen=True)
class VisionTerms:
    """Result of :func:`feature_information`.

    Parameters
    ----------
    features : FeatureSet
        ``H^f`` of every triangulable landmark; ``features.ids`` are landmark numbers.
    rejected : dict[int, str]
        Landmark number -> human-readable reason it was left out.
    """

    features: FeatureSet
    rejected: dict[int, str]


def camera_centres(positions: np.ndarray, camera_rotation: np.ndarray, camera_offset: np.ndarray) -> np.ndarray:
    """Camera centres ``x + R_tau^i x_c^i``; (K, N, 3).

    ``camera_offset`` (N, 3) is the camera position relative to its robot expressed in the
    camera frame (``R_c^T x_c``), so the centre is ``x + camera_rotation @ camera_offset``.

    Parameters
    ----------
    positions : (K, N, 3) float array
        Robot positions.
    camera_rotation : (K, N, 3, 3) float array
        World-from-camera rotations.
    camera_offset : (N, 3) float array
        Camera position relative to its robot, in the camera frame.

    Returns
    -------
    (K, N, 3) float array
        The camera centres in the world frame.
    """
    return positions + np.einsum("knab,nb->kna", camera_rotation, camera_offset)


def visibility(
    positions: np.ndarray,
    camera_rotation: np.ndarray,
    camera_offset: np.ndarray,
    landmarks: np.ndarray,
    fov_deg: float = 90.0,
    max_range: float = np.inf,
    min_range: float = 0.0,
) -> np.ndarray:
    """Which landmark each camera sees: (L, K, N) bool.

    A landmark is visible when it lies in front of the camera (the camera's optical axis is
    its z axis), within ``fov_deg / 2`` of that axis, and at a distance in
    ``[min_range, max_range]``.

    Parameters
    ----------
    positions : (K, N, 3) float array
        Robot positions.
    camera_rotation : (K, N, 3, 3) float array
        World-from-camera rotations.
    camera_offset : (N, 3) float array
        Camera position relative to its robot, in the camera frame.
    landmarks : (L, 3) float array
        Landmark positions.
    fov_deg : float
        Full field of view in degrees (a cone about the optical axis).
    max_range, min_range : float
        Distances outside ``[min_range, max_range]`` are not seen.

    Returns
    -------
    (L, K, N) bool array
        ``True`` where camera (k, i) sees landmark l.
    """
    fov = check_float(fov_deg, "fov_deg", low=0.0, high=180.0, low_open=True, high_open=True)
    c = camera_centres(positions, camera_rotation, camera_offset)
    d = landmarks[:, None, None, :] - c[None]  # (L, K, N, 3)
    dist = np.linalg.norm(d, axis=-1)
    axis = camera_rotation[..., :, 2]  # optical axis in world, (K, N, 3)
    cosang = np.einsum("lkna,kna->lkn", d, axis) / np.maximum(dist, 1e-300)
    return (cosang >= np.cos(np.deg2rad(fov / 2))) & (dist <= max_range) & (dist >= min_range) & (dist > 0)


def visible_observations(
    positions: np.ndarray,
    camera_rotation: np.ndarray,
    camera_offset: np.ndarray,
    landmarks: np.ndarray,
    fov_deg: float = 90.0,
    max_range: float = np.inf,
    min_range: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The true entries of :func:`visibility` as ``(landmark, step, robot)`` arrays, sorted in that order.

    With a finite ``max_range`` the (landmark, camera) pairs within range come from a
    ``scipy.spatial.cKDTree`` (memory O(pairs in range), never an (L, K, N) array); the same
    tests as :func:`visibility` then keep those in the field of view.
    """
    from scipy.spatial import cKDTree

    fov = check_float(fov_deg, "fov_deg", low=0.0, high=180.0, low_open=True, high_open=True)
    K, N = positions.shape[:2]
    c = camera_centres(positions, camera_rotation, camera_offset).reshape(-1, 3)  # camera k N + i
    axis = camera_rotation[..., :, 2].reshape(-1, 3)
    if np.isfinite(max_range):
        pairs = cKDTree(landmarks).sparse_distance_matrix(cKDTree(c), float(max_range) * (1 + 1e-9) + 1e-12,
                                                          output_type="ndarray")
        lm = pairs["i"].astype(np.int64)
        cam = pairs["j"].astype(np.int64)
    else:
        lm = np.repeat(np.arange(len(landmarks), dtype=np.int64), len(c))
        cam = np.tile(np.arange(len(c), dtype=np.int64), len(landmarks))
    d = landmarks[lm] - c[cam]
    dist = np.linalg.norm(d, axis=-1)
    cosang = np.einsum("pa,pa->p", d, axis[cam]) / np.maximum(dist, 1e-300)
    ok = (cosang >= np.cos(np.deg2rad(fov / 2))) & (dist <= max_range) & (dist >= min_range) & (dist > 0)
    lm, cam = lm[ok], cam[ok]
    order = np.lexsort((cam, lm))
    lm, cam = lm[order], cam[order]
    return lm, cam // N, cam % N


def world_bearings(positions, camera_rotation, camera_offset, landmarks) -> np.ndarray:
    """Unit world bearings ``b = R u`` from every camera to every landmark, (L, K, N, 3).

    Parameters
    ----------
    positions : (K, N, 3) float array
        Robot positions.
    camera_rotation : (K, N, 3, 3) float array
        World-from-camera rotations.
    camera_offset : (N, 3) float array
        Camera position relative to its robot, in the camera frame.
    landmarks : (L, 3) float array
        Landmark positions.

    Returns
    -------
    (L, K, N, 3) float array
        Unit bearings in the world frame.
    """
    c = camera_centres(positions, camera_rotation, camera_offset)
    d = landmarks[:, None, None, :] - c[None]
    return d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-300)


def observation_jacobians(bearing_world: np.ndarray, camera_rotation: np.ndarray) -> np.ndarray:
    """``J = U R^T`` with ``u = R^T b`` the camera-frame bearing (equation noisy_vision_model_ith_alt); (..., 3, 3).

    Parameters
    ----------
    bearing_world : (..., 3) float array
        Unit world bearings ``b``.
    camera_rotation : (..., 3, 3) float array
        World-from-camera rotations ``R``, broadcast against ``bearing_world``.

    Returns
    -------
    (..., 3, 3) float array
        ``J = U R^T`` with ``U = skew(u)``.
    """
    u = np.einsum("...ba,...b->...a", camera_rotation, bearing_world)
    return skew(u) @ np.swapaxes(camera_rotation, -1, -2)


def _sigma_per_robot(sigma_vision, robots: int) -> np.ndarray:
    s = check_array(sigma_vision, "sigma_vision")
    if s.ndim == 0:
        s = np.full(robots, float(s))
    if s.shape != (robots,):
        raise InputError(f"'sigma_vision' must be a scalar or have shape ({robots},); got {s.shape} instead.")
    if np.any(s <= 0):
        raise InputError("'sigma_vision' must be positive (a noise standard deviation).")
    return s


def feature_information(
    positions: np.ndarray,
    camera_rotation: np.ndarray,
    camera_offset: np.ndarray,
    landmarks: np.ndarray,
    visible: np.ndarray | tuple[np.ndarray, np.ndarray, np.ndarray],
    sigma_vision: float | np.ndarray,
    triangulation_rtol: float = TRIANGULATION_RTOL,
) -> VisionTerms:
    """``H^f`` (equation Hf_mat) of every landmark over the horizon, batched.

    Parameters
    ----------
    positions : (K, N, 3) float array
        Planned robot positions over the horizon, K = M + 1.
    camera_rotation : (K, N, 3, 3) float array
        World-from-camera rotations ``R_tau^i R_c^i``.
    camera_offset : (N, 3) float array
        Camera position relative to the robot, in the camera frame.
    landmarks : (L, 3) float array
        Landmark positions.
    visible : (L, K, N) bool array, or a tuple of (landmark, step, robot) int arrays
        Which camera sees which landmark: dense, or the observations of
        :func:`visible_observations` (sorted by landmark, step, robot).
    sigma_vision : float or (N,) float array
        Bearing noise standard deviation ``sigma_i`` of each robot's camera.
    triangulation_rtol : float
        See :data:`TRIANGULATION_RTOL`.

    Returns
    -------
    VisionTerms
        The triangulable landmarks' ``H^f`` and the reasons for the others.
    """
    K, N = positions.shape[:2]
    sig = _sigma_per_robot(sigma_vision, N)
    L = len(landmarks)
    lm, kk, ii = _observation_triples(visible, L, K, N)
    c = camera_centres(positions, camera_rotation, camera_offset)
    d = landmarks[lm] - c[kk, ii]
    b = d / np.linalg.norm(d, axis=1, keepdims=True)
    w = sig[ii] ** -2
    state = 3 * (N * kk + ii)  # first state index of each observation's (step, robot) pair
    return _information_blocks(3 * N * K, L, lm, state, b, w, None, triangulation_rtol)


def _information_blocks(n: int, L: int, lm: np.ndarray, state: np.ndarray, b: np.ndarray, w: np.ndarray,
                        prior: np.ndarray | None, triangulation_rtol: float) -> VisionTerms:
    """``H^f`` of ``L`` landmarks from their observations (equation Hf_mat generalized), the shared core of
    :func:`feature_information` and :func:`bearing_information`.

    ``lm`` (n_obs,) landmark of each observation (sorted, and by state within a landmark), ``state``
    its first state index, ``b`` (n_obs, 3) its unit world bearing, ``w`` (n_obs,) its weight and
    ``prior`` (L, 3, 3) each landmark's information ``Lambda_f`` or None (flat: the paper's model).
    """
    G = w[:, None, None] * (np.eye(3) - b[:, :, None] * b[:, None, :])  # w_o P_o, (n_obs, 3, 3)
    count = np.bincount(lm, minlength=L)
    start = np.concatenate([[0], np.cumsum(count)])
    S = np.zeros((L, 3, 3))
    seen = np.flatnonzero(count)
    if len(seen):
        S[seen] = np.add.reduceat(G, start[seen], axis=0)  # S = sum_o w_o P_o; observations are grouped by landmark
    # A landmark with prior information needs one observation, a new one (flat prior) two.
    need = np.full(L, 2)
    if prior is not None:
        S = S + prior  # S = Lambda_f + sum_o w_o P_o
        need[np.any(prior != 0, axis=(1, 2))] = 1
    with blas_threads(1):
        ev = np.linalg.eigvalsh(S)
    ok = (count >= need) & (ev[:, 0] > triangulation_rtol * ev[:, 2])
    rejected = rejection_reasons(count, ev, ok, triangulation_rtol, need)
    kept = np.flatnonzero(ok)
    with blas_threads(1):
        Sinv = np.linalg.inv(S[kept])
    kern = vision_kernels()
    if kern is not None and len(kept) < STACKED_MIN_PER_SIZE * np.count_nonzero(np.bincount(count[kept])):
        # Few landmarks a size (a case-study window): every block and support in one compiled pass,
        # straight into the flat layout; the scores then take one pass over it too.
        ptr, index, bptr, block = kern.window_blocks(G, start, count, kept, Sinv, state)
        # Views with numpy's own dtypes: numba's equal but distinct dtype objects keep np.add.at
        # (the numpy path's scatter) off its fast path, ten times slower.
        fs = FeatureSet(n, ptr.view(np.int64), index.view(np.int64), bptr.view(np.int64),
                        block.view(np.float64), ids=kept.astype(np.int64), validate=False, copy=False)
    else:  # stacked by size, with the per-size kernel where compiled
        fs = grouped_features(n, G, start, count, kept, Sinv, state)
    return VisionTerms(fs, rejected)


def bearing_information(
    n: int,
    landmark: np.ndarray,
    state: np.ndarray,
    bearings: np.ndarray,
    distances: np.ndarray,
    sigma_angle: float | np.ndarray,
    landmarks: int | None = None,
    landmark_information: np.ndarray | None = None,
    triangulation_rtol: float = TRIANGULATION_RTOL,
) -> VisionTerms:
    """``H^f`` of each landmark as the camera measures it: the linearized Fisher information of its unit bearings.

    A unit bearing ``h = (y - c) / d`` with angular noise ``sigma_angle`` per tangent-plane axis
    (:mod:`netfeat.estimation.measurements`) has the Jacobian ``dh/dc = -(I - b b^T) / d = -dh/dy``, so
    one observation carries ``w_o P_o`` with ``P_o = I - b_o b_o^T`` and ``w_o = (sigma_angle d_o)^-2``
    (the paper's ``sigma_vision^-2`` with ``sigma_vision = sigma_angle d``).  Marginalizing the landmark
    with its prior information ``Lambda_f`` (eq. Hf_mat generalized)::

        H^f[o, p] = delta_op w_o P_o - w_o P_o S^-1 w_p P_p,     S = Lambda_f + sum_o w_o P_o,

    which is ``F^T W F - F^T W E (Lambda_f + E^T W E)^-1 E^T W F`` of the stacked model.  A landmark
    with ``Lambda_f = 0`` (not yet tracked) needs two observations with parallax, one with prior
    information needs one.  This is what the trial loop's ``planner = "camera"`` uses, and what a
    stream of one robot's predicted poses can call (``n = 3 K``, ``state = 3 k``).

    Parameters
    ----------
    n : int
        Dimension of the position state the blocks index (``3 x`` the number of (step, robot) poses).
    landmark : (n_obs,) int array
        Landmark of each observation, ``0 <= landmark < landmarks``, sorted; within one landmark
        the observations are sorted by ``state``, each state at most once.
    state : (n_obs,) int array
        First index of the observing camera's position in the state (its 3 coordinates are
        ``state .. state + 2``; the camera sits at that position, or at a fixed offset from it).
    bearings : (n_obs, 3) float array
        Unit world bearings ``b_o`` from the (predicted) camera centre to the landmark as known.
    distances : (n_obs,) float array
        Camera-landmark distances ``d_o`` (> 0) at the same points.
    sigma_angle : float or (n_obs,) float array
        Angular noise (radians) of each bearing, per tangent-plane axis.
    landmarks : int, optional
        Number of landmarks L (default ``landmark.max() + 1``).
    landmark_information : (L, 3, 3) float array, optional
        Each landmark's current information ``Lambda_f`` (symmetric PSD; zero or None: a flat prior).
    triangulation_rtol : float
        A landmark is kept when ``lambda_min(S) > triangulation_rtol * lambda_max(S)``.

    Returns
    -------
    VisionTerms
        ``H^f`` over the observed position states of each kept landmark (``ids`` = landmark
        numbers), and why the others were left out.

    Examples
    --------
    >>> import numpy as np
    >>> b = np.array([[0.0, 1.0, 0.0], [0.6, 0.8, 0.0]])  # one landmark seen from states 0 and 3
    >>> terms = bearing_information(6, np.array([0, 0]), np.array([0, 3]), b, np.array([5.0, 5.0]), 0.01)
    >>> terms.features.ids.tolist(), terms.features.sizes.tolist()
    ([0], [6])
    """
    lm, st, b, d, w, L, prior = _check_bearing_inputs(n, landmark, state, bearings, distances, sigma_angle,
                                                     landmarks, landmark_information)
    del d
    return _information_blocks(int(n), L, lm, st, b, w, prior, triangulation_rtol)


def _check_bearing_inputs(n, landmark, state, bearings, distances, sigma_angle, landmarks, landmark_information):
    """Validated arrays of :func:`bearing_information` and the weights ``w_o = (sigma_angle d_o)^-2``."""
    lm = np.asarray(landmark, dtype=np.int64).ravel()
    st = np.asarray(state, dtype=np.int64).ravel()
    b = check_array(bearings, "bearings", shape=(len(lm), 3))
    d = check_array(distances, "distances", shape=(len(lm),))
    if len(st) != len(lm):
        raise InputError(f"'state' must have one entry per observation ({len(lm)}); got {len(st)}.")
    L = int(lm.max()) + 1 if landmarks is None and len(lm) else int(landmarks or 0)
    if len(lm) and (lm.min() < 0 or lm.max() >= L or st.min() < 0 or st.max() + 3 > int(n)):
        raise InputError(f"Every 'landmark' must be in [0, {L}) and every 'state' in [0, n - 3] = [0, {int(n) - 3}].")
    key = lm * int(n) + st
    if len(key) and np.any(np.diff(key) <= 0):
        raise InputError("Observations must be sorted by (landmark, state), each state at most once per landmark.")
    if np.any(d <= 0):
        raise InputError("'distances' must be positive (camera-landmark distances).")
    if np.any(np.abs(np.einsum("oa,oa->o", b, b) - 1.0) > 1e-6):
        raise InputError("'bearings' must be unit vectors (normalize b = (y - c) / ||y - c||).")
    sa = check_array(sigma_angle, "sigma_angle")
    if np.any(sa <= 0) or sa.ndim > 1 or (sa.ndim == 1 and sa.shape != (len(lm),)):
        raise InputError(f"'sigma_angle' must be positive, a scalar or one per observation ({len(lm)}).")
    w = (sa * d) ** -2.0  # w_o = (sigma_angle d_o)^-2
    prior = None
    if landmark_information is not None:
        prior = check_array(landmark_information, "landmark_information", shape=(L, 3, 3))
        if not np.allclose(prior, np.swapaxes(prior, 1, 2), rtol=1e-10, atol=0.0):
            raise InputError("'landmark_information' must be symmetric (a (L, 3, 3) stack of information matrices).")
    return lm, st, b, d, w, L, prior


def camera_information(
    positions: np.ndarray,
    camera_rotation: np.ndarray,
    camera_offset: np.ndarray,
    landmarks: np.ndarray,
    visible: np.ndarray | tuple[np.ndarray, np.ndarray, np.ndarray],
    sigma_angle: float | np.ndarray,
    landmark_information: np.ndarray | None = None,
    triangulation_rtol: float = TRIANGULATION_RTOL,
) -> VisionTerms:
    """:func:`bearing_information` of a window: the camera's ``H^f`` at the planned poses.

    The same inputs as :func:`feature_information` with ``landmarks`` the points *as the robots
    know them* (estimates, never the truth), ``sigma_angle`` the angular noise (scalar or (N,)
    per robot) instead of ``sigma_vision``, and each landmark's ``landmark_information``
    (L, 3, 3) or None (flat).  The bearings and distances are those from the planned camera
    centres (``positions`` (K, N, 3) plus the offset) to ``landmarks``; the state of observation
    (step k, robot i) is ``3 (N k + i)``, as in :func:`feature_information`.

    Parameters
    ----------
    positions : (K, N, 3) float array
        Planned robot positions over the horizon.
    camera_rotation : (K, N, 3, 3) float array
        World-from-camera rotations.
    camera_offset : (N, 3) float array
        Camera position relative to the robot, in the camera frame.
    landmarks : (L, 3) float array
        Landmark positions as the robots know them (estimates).
    visible : (L, K, N) bool array, or a tuple of (landmark, step, robot) int arrays
        Which camera sees which landmark.
    sigma_angle : float or (N,) float array
        Angular noise standard deviation of each robot's camera (radians).
    landmark_information : (L, 3, 3) float array, optional
        Each landmark's information; None for a flat prior.
    triangulation_rtol : float
        See :data:`TRIANGULATION_RTOL`.

    Returns
    -------
    VisionTerms
        The triangulable landmarks' ``H^f`` and the reasons for the others.
    """
    K, N = positions.shape[:2]
    sig = _sigma_per_robot(sigma_angle, N)
    L = len(landmarks)
    lm, kk, ii = _observation_triples(visible, L, K, N)
    c = camera_centres(positions, camera_rotation, camera_offset)
    v = landmarks[lm] - c[kk, ii]
    d = np.linalg.norm(v, axis=1)
    return bearing_information(3 * N * K, lm, 3 * (N * kk + ii), v / d[:, None], d, sig[ii], L,
                               landmark_information, triangulation_rtol)


def _observation_triples(visible, L: int, K: int, N: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(landmark, step, robot)`` of every observation, sorted in that order (checked)."""
    if isinstance(visible, tuple):
        lm, kk, ii = (np.asarray(v, dtype=np.int64) for v in visible)
        key = (lm * K + kk) * N + ii
        if len(key) and (np.any(np.diff(key) <= 0) or lm.min() < 0 or lm.max() >= L or kk.min() < 0
                         or kk.max() >= K or ii.min() < 0 or ii.max() >= N):
            raise InputError("Observations must be unique (landmark, step, robot) triples in range, sorted in that order.")
        return lm, kk, ii
    vis = np.asarray(visible, dtype=bool)
    if vis.shape != (L, K, N):
        raise InputError(f"'visible' must have shape (L, K, N) = ({L}, {K}, {N}); got {vis.shape} instead.")
    lm, kk, ii = np.nonzero(vis)  # observations ordered by (landmark, step, robot): supports come out sorted
    return lm, kk, ii


def stacked_model(
    positions: np.ndarray,
    camera_rotation: np.ndarray,
    camera_offset: np.ndarray,
    landmark: np.ndarray,
    visible: np.ndarray,
    sigma_vision: float | np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The paper's literal stacked model of one landmark (equation camera_model_forward), dense.

    Returns ``F`` (3 n_f, n), ``E`` (3 n_f, 3) and the per-row noise standard deviations
    (3 n_f,), built from ``U R^T`` for every observation.  A reference for tests: the
    brute-force ``H^f`` is ``F^T D F - F^T D E (E^T D E)^-1 E^T D F`` with ``D = diag(sigma^-2)``.

    Parameters
    ----------
    positions : (K, N, 3) float array
        Robot positions.
    camera_rotation : (K, N, 3, 3) float array
        World-from-camera rotations.
    camera_offset : (N, 3) float array
        Camera position relative to the robot, in the camera frame.
    landmark : (3,) float array
        The landmark's position.
    visible : (K, N) bool array
        Which cameras see it.
    sigma_vision : float or (N,) float array
        Bearing noise standard deviation of each robot's camera.

    Returns
    -------
    F : (3 n_f, n) float array
        Jacobian of the observations in the team state.
    E : (3 n_f, 3) float array
        Jacobian of the observations in the landmark.
    sigma : (3 n_f,) float array
        The noise standard deviation of each row.
    """
    K, N = positions.shape[:2]
    n = 3 * N * K
    sig = _sigma_per_robot(sigma_vision, N)
    kk, ii = np.nonzero(np.asarray(visible, dtype=bool))
    c = camera_centres(positions, camera_rotation, camera_offset)
    rows_F, rows_E, s = [], [], []
    for k, i in zip(kk, ii):
        R = camera_rotation[k, i]
        u = R.T @ (landmark - c[k, i])
        u = u / np.linalg.norm(u)
        J = skew(u) @ R.T
        Fk = np.zeros((3, n))
        j0 = 3 * (N * k + i)
        Fk[:, j0:j0 + 3] = J
        rows_F.append(Fk)
        rows_E.append(-J)
        s.append(np.full(3, sig[i]))
    if not rows_F:
        return np.zeros((0, n)), np.zeros((0, 3)), np.zeros(0)
    return np.vstack(rows_F), np.vstack(rows_E), np.concatenate(s)

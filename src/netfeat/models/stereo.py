"""Stereo feature model: the information of stereo observations on camera poses, landmark marginalised.

The planned states are the **6-DoF poses** ``T_k = (R_k, t_k)`` (world from left camera) of the
frames ``k = 0..M`` of the horizon: a car's stereo rig has no attitude sensor here, and a stereo
observation constrains rotation as strongly as translation (a distant point fixes attitude and
barely position), so a position-only state with "known attitude" would throw away most of what
selection is about.  A pose is perturbed on the right in GTSAM's ``Pose3`` tangent,
``T exp(xi)`` with ``xi = [omega, nu]`` (rotation first), so the blocks here are GTSAM's.

A point ``p`` (world) is at ``q = R^T (p - t)`` in the camera and is seen at (rows uL, uR, v)

    uL = fx qx / qz + s qy / qz + cx,   uR = fx (qx - b) / qz + s qy / qz + cx,   v = fy qy / qz + cy,

with noise ``sigma`` pixels on each row.  With ``P = d(uL, uR, v) / dq`` the Jacobians are
``F = P [skew(q), -I]`` on the pose and ``E = P R^T`` on the point.  Stacking the observations of
a landmark over the horizon gives ``z = F x + E p`` (eq. camera_model_forward), and marginalising
the unknown point is the Schur complement of eq. Hf_mat,

    H^f = sigma^-2 (F^T F - F^T E (E^T E)^-1 E^T F),

so on the frames ``o, p`` that see the landmark ``H^f[o, p] = delta_op A_o - B_o S^-1 B_p^T`` with
``A_o = F_o^T F_o``, ``B_o = F_o^T E_o``, ``S = sum_o E_o^T E_o`` (all over ``sigma^2``).  One
stereo observation determines the point, so a landmark seen in one frame gives ``H^f = 0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._linalg import blas_threads
from ..errors import InputError
from ..features import FeatureSet
from ..scores import SchurFactors
from .geometry import skew

__all__ = [
    "StereoCalibration", "StereoTerms", "StereoFactors", "POSE_DIM", "camera_points", "stereo_jacobians",
    "stereo_factors", "stereo_blocks", "schur_feature_set", "stereo_information", "stacked_stereo_model", "stereo_visible", "triangulate",
]

#: State dimension of one frame: a 6-DoF pose ``[omega, nu]``.
POSE_DIM = 6


@dataclass(frozen=True)
class StereoCalibration:
    """A rectified stereo pair: ``fx fy skew cx cy`` (pixels), the ``baseline`` (metres) and the image size.

    ``image_size`` is ``(width, height)`` in pixels, or None where the calibration does not state it
    (a planner then takes the smallest image that holds the stream's observations).
    """

    fx: float
    fy: float
    skew: float
    cx: float
    cy: float
    baseline: float
    image_size: tuple[float, float] | None = None

    def project(self, q: np.ndarray) -> np.ndarray:
        """``(uL, uR, v)`` of camera-frame points ``q`` (..., 3); (..., 3) pixels."""
        x, y, z = q[..., 0] / q[..., 2], q[..., 1] / q[..., 2], q[..., 2]
        uL = self.fx * x + self.skew * y + self.cx
        return np.stack([uL, uL - self.fx * self.baseline / z, self.fy * y + self.cy], axis=-1)

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """``P = d(uL, uR, v) / dq`` at camera-frame points ``q`` (..., 3); (..., 3, 3)."""
        x, y, z = q[..., 0], q[..., 1], q[..., 2]
        iz = 1.0 / z
        P = np.zeros(q.shape[:-1] + (3, 3))
        P[..., 0, 0] = self.fx * iz
        P[..., 0, 1] = self.skew * iz
        P[..., 0, 2] = -(self.fx * x + self.skew * y) * iz * iz
        P[..., 1, 0] = P[..., 0, 0]
        P[..., 1, 1] = P[..., 0, 1]
        P[..., 1, 2] = -(self.fx * (x - self.baseline) + self.skew * y) * iz * iz
        P[..., 2, 1] = self.fy * iz
        P[..., 2, 2] = -self.fy * y * iz * iz
        return P


@dataclass(frozen=True)
class StereoTerms:
    """Result of :func:`stereo_information`: ``H^f`` of the informative landmarks, and why the others are out.

    ``features.ids`` are positions in the ``landmarks`` array given; state ``6 k + j`` is
    component ``j`` of ``[omega, nu]`` of horizon frame ``k``.
    """

    features: FeatureSet
    rejected: dict[int, str]


def camera_points(R: np.ndarray, t: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``q = R^T (p - t)``: world points in the camera of pose ``(R, t)``; broadcasts, (..., 3)."""
    return np.einsum("...ba,...b->...a", R, p - t)


def stereo_jacobians(R: np.ndarray, t: np.ndarray, p: np.ndarray, calibration: StereoCalibration
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians of ``(uL, uR, v)`` on the pose and on the point: ``F`` (..., 3, 6), ``E`` (..., 3, 3).

    ``F = P [skew(q), -I]`` for the right perturbation ``T exp([omega, nu])`` (GTSAM's ``Pose3``
    convention), ``E = P R^T``, with ``P`` the projection Jacobian at ``q = R^T (p - t)``.
    """
    q = camera_points(R, t, p)
    P = calibration.jacobian(q)
    F = np.concatenate([P @ skew(q), -P], axis=-1)
    E = P @ np.swapaxes(R, -1, -2)
    return F, E


def stereo_visible(R: np.ndarray, t: np.ndarray, p: np.ndarray, calibration: StereoCalibration,
                   image_size: tuple[float, float], depth_range: tuple[float, float]) -> np.ndarray:
    """Whether points ``p`` project into both images of poses ``(R, t)`` (broadcast), within the depth range.

    ``image_size`` is ``(width, height)`` in pixels; a point is visible when its depth lies in
    ``[depth_range[0], depth_range[1]]`` and ``0 <= uR <= uL < width``, ``0 <= v < height``.
    """
    q = camera_points(R, t, p)
    z = q[..., 2]
    ok = (z >= depth_range[0]) & (z <= depth_range[1])
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = calibration.project(np.where(ok[..., None], q, 1.0))
    w, h = image_size
    return ok & (uv[..., 1] >= 0) & (uv[..., 0] < w) & (uv[..., 2] >= 0) & (uv[..., 2] < h)


def triangulate(R: np.ndarray, t: np.ndarray, q: np.ndarray, calibration: StereoCalibration,
                landmark: np.ndarray, sigma: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Information-weighted fusion of per-observation points into one estimate per landmark.

    Parameters
    ----------
    R, t : (n_obs, 3, 3), (n_obs, 3) float arrays
        Pose of the frame of each observation.
    q : (n_obs, 3) float array
        The point triangulated from each observation alone, in its camera frame.
    landmark : (n_obs,) int array
        Group of each observation, sorted (observations of a landmark are contiguous).
    sigma : float
        Pixel noise; the weight of an observation is ``E^T E / sigma^2`` (its stereo information
        on the point).

    Returns
    -------
    ids : (L,) int array
        The distinct landmarks, sorted.
    points : (L, 3) float array
        ``(sum_o W_o)^-1 sum_o W_o p_o`` with ``p_o = R_o q_o + t_o``.
    """
    P = calibration.jacobian(q)
    E = P @ np.swapaxes(R, -1, -2)
    W = np.swapaxes(E, -1, -2) @ E / sigma**2
    pw = np.einsum("nab,nb->na", R, q) + t
    ids, start = np.unique(landmark, return_index=True)
    Ws = np.add.reduceat(W, start, axis=0)
    b = np.add.reduceat(np.einsum("nab,nb->na", W, pw), start, axis=0)
    with blas_threads(1):
        return ids, np.linalg.solve(Ws, b[..., None])[..., 0]


@dataclass(frozen=True)
class StereoFactors:
    """The pieces of every informative landmark's ``H^f = blkdiag(A_o) - C S^-1 C^T``.

    Attributes
    ----------
    kept : (m,) int array
        Landmarks (positions in the input) with a non-zero ``H^f``, increasing.
    rejected : dict[int, str]
        The others and why.
    obs_feature, obs_frame : (n_obs,) int arrays
        Feature position (in ``kept``) and horizon frame of each of their observations, grouped by feature.
    A : (n_obs, 6, 6) float array
        ``F_o^T F_o / sigma^2``.
    U : (n_obs, 6, 3) float array
        ``B_o L_f`` with ``B_o = F_o^T E_o / sigma^2`` and ``L_f L_f^T = S_f^-1``, so that
        ``C S^-1 C^T = U_f U_f^T`` with ``U_f`` the stacked ``U_o`` of feature ``f``
        (:meth:`schur` gives them to :mod:`netfeat.scores`).
    frames : int
        K, the number of horizon frames.
    G : (n_obs, 3, 6) float array, optional
        ``F_o / sigma``: ``A_o = G_o^T G_o``.
    V : (n_obs, 3, 3) float array, optional
        ``E_o L_f / sigma``: ``U_o = G_o^T V_o``.
    Q : (m, 3, 3) float array, optional
        ``L_f^T P_f L_f = I - sum_o V_o^T V_o``, so ``H^f = G_f^T (I - V_f V_f^T) G_f``.
    """

    kept: np.ndarray
    rejected: dict[int, str]
    obs_feature: np.ndarray
    obs_frame: np.ndarray
    A: np.ndarray
    U: np.ndarray
    frames: int
    G: np.ndarray | None = None
    V: np.ndarray | None = None
    Q: np.ndarray | None = None

    def schur(self) -> SchurFactors:
        """The same factors as :class:`netfeat.scores.SchurFactors` on the ``frames`` 6-DoF pose blocks."""
        return SchurFactors(len(self.kept), self.frames, POSE_DIM, self.obs_feature, self.obs_frame, self.A, self.U,
                            self.G, self.V, self.Q)


def stereo_factors(R: np.ndarray, t: np.ndarray, landmarks: np.ndarray, landmark: np.ndarray, frame: np.ndarray,
                   calibration: StereoCalibration, sigma: float = 1.0,
                   point_information: np.ndarray | None = None) -> StereoFactors:
    """The factors of :func:`stereo_information` (same parameters), without forming the blocks."""
    K, L = len(R), len(landmarks)
    lm, kk = np.asarray(landmark, dtype=np.int64), np.asarray(frame, dtype=np.int64)
    key = lm * K + kk
    if len(key) and (np.any(np.diff(key) <= 0) or lm.min() < 0 or lm.max() >= L or kk.min() < 0 or kk.max() >= K):
        raise InputError("Observations must be unique (landmark, frame) pairs in range, sorted in that order.")
    if not sigma > 0:
        raise InputError(f"'sigma' must be a positive pixel noise; got {sigma!r}.")
    count = np.bincount(lm, minlength=L)
    has_prior = np.zeros(L, dtype=bool) if point_information is None else np.any(point_information != 0, axis=(1, 2))
    informative = (count >= 2) | ((count == 1) & has_prior)
    kept = np.flatnonzero(informative)
    rejected = {int(f): ("not planned to be seen in any frame" if count[f] == 0 else
                         "planned to be seen in one frame: one stereo observation only fixes the point")
                for f in np.flatnonzero(~informative)}
    use = informative[lm]
    lm, kk = lm[use], kk[use]
    F, E = stereo_jacobians(R[kk], t[kk], landmarks[lm], calibration)
    Ft = np.swapaxes(F, 1, 2) / sigma**2
    A, B = Ft @ F, Ft @ E  # F_o^T F_o, F_o^T E_o over sigma^2: (n_obs, 6, 6), (n_obs, 6, 3)
    G = np.swapaxes(E, 1, 2) @ E / sigma**2
    pos_of = np.full(L, -1)
    pos_of[kept] = np.arange(len(kept))
    feat = pos_of[lm]
    P_kept = None if point_information is None else np.array(point_information, dtype=float)[kept]
    S = np.zeros((len(kept), 3, 3)) if P_kept is None else P_kept.copy()
    if len(feat):
        start = np.flatnonzero(np.concatenate([[True], np.diff(feat) != 0]))
        S += np.add.reduceat(G, start, axis=0)  # S = P_f + sum_o E_o^T E_o / sigma^2; every kept feature has one
    with blas_threads(1):
        Lf = np.linalg.cholesky(np.linalg.inv(S)) if len(kept) else np.zeros((0, 3, 3))
    Lo = Lf[feat]
    U = B @ Lo
    # The observation factors of the factor-form greedy (SchurFactors): G_o = F_o / sigma, V_o = E_o L_f / sigma,
    # Q_f = L_f^T P_f L_f (= I - sum_o V_o^T V_o).
    V = E @ Lo
    if sigma != 1.0:
        F, V = F / sigma, V / sigma
    Q = np.zeros((len(kept), 3, 3)) if P_kept is None else np.swapaxes(Lf, 1, 2) @ P_kept @ Lf
    return StereoFactors(kept, rejected, feat, kk, A, U, K, F, V, 0.5 * (Q + np.swapaxes(Q, 1, 2)))


def stereo_information(R: np.ndarray, t: np.ndarray, landmarks: np.ndarray, landmark: np.ndarray,
                       frame: np.ndarray, calibration: StereoCalibration, sigma: float = 1.0,
                       point_information: np.ndarray | None = None) -> StereoTerms:
    """``H^f`` (equation Hf_mat) of every landmark on the horizon's poses, batched by observation count.

    Parameters
    ----------
    R, t : (K, 3, 3), (K, 3) float arrays
        Planned poses of the horizon's frames (world from left camera), K = M + 1.
    landmarks : (L, 3) float array
        Landmark estimates (world).
    landmark, frame : (n_obs,) int arrays
        The planned observations: landmark position in ``landmarks`` and horizon frame, sorted
        by (landmark, frame) and unique.
    calibration : StereoCalibration
    sigma : float
        Pixel noise standard deviation of each of the three rows.
    point_information : (L, 3, 3) float array, optional
        Information ``P_f`` the landmark already has from outside the horizon (its observations
        in past frames, whose poses are taken as known): the Schur complement then uses
        ``S + P_f``, and a landmark seen in one planned frame informs that frame's pose.

    Returns
    -------
    StereoTerms
        ``H^f`` of the landmarks seen in two frames or more (or in one, with ``P_f != 0``), on
        states ``6 frame + j``.
    """
    fac = stereo_factors(R, t, landmarks, landmark, frame, calibration, sigma, point_information)
    return StereoTerms(stereo_blocks(fac), fac.rejected)


def stereo_blocks(fac: StereoFactors) -> FeatureSet:
    """The ``H^f`` blocks of :func:`stereo_factors`' features as a FeatureSet (``ids`` = ``fac.kept``)."""
    return schur_feature_set(fac.schur(), ids=fac.kept)


def schur_feature_set(factors: SchurFactors, ids=None) -> FeatureSet:
    """The ``H^f = blkdiag(A_o) - U_f U_f^T`` blocks of features in factor form as a FeatureSet (``ids``: default
    ``0..m-1``): it keeps the factors as its ``form`` and builds the blocks, batched by
    observation count (:meth:`~netfeat.scores.SchurFactors.block_groups`), only when first asked for."""
    return FeatureSet.from_form(factors, ids=None if ids is None else np.asarray(ids, dtype=np.int64))


def stacked_stereo_model(R: np.ndarray, t: np.ndarray, point: np.ndarray, frames: np.ndarray,
                         calibration: StereoCalibration) -> tuple[np.ndarray, np.ndarray]:
    """The literal stacked model of one landmark seen in ``frames`` (equation camera_model_forward), dense.

    Returns ``F`` (3 n_f, 6 K) and ``E`` (3 n_f, 3), one observation at a time; for brute-force
    checks, ``H^f = (F^T F - F^T E (E^T E)^-1 E^T F) / sigma^2`` (with ``E^T E + sigma^2 P_f``
    inside the inverse when the point has prior information ``P_f``).
    """
    K = len(R)
    rows_F, rows_E = [], []
    for k in frames:
        Fo, Eo = stereo_jacobians(R[k], t[k], point, calibration)
        Fk = np.zeros((3, POSE_DIM * K))
        Fk[:, POSE_DIM * k:POSE_DIM * (k + 1)] = Fo
        rows_F.append(Fk)
        rows_E.append(Eo)
    return np.vstack(rows_F), np.vstack(rows_E)

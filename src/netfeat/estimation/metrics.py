"""Trajectory metrics against ground truth, as evo computes them (the files: :mod:`netfeat.io.trajectories`).

Poses are ``(R (K, 3, 3), t (K, 3))``, the camera of each frame in the world (frame 0's frame).

* :func:`umeyama` and :func:`ate`: absolute trajectory error, the RMSE of the positions after
  the rigid (SE(3), no scale) least-squares alignment of Umeyama (1991) of the estimate onto
  the truth: evo's ``evo_ape --align`` (translation part).
* :func:`rpe`: relative pose error over segments of ``delta`` frames, as the KITTI devkit
  scores it: per segment the translation error over the segment's path length (percent), and
  the rotation angle of the error over the path length (deg/m), averaged over segments.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["umeyama", "ate", "RelativeError", "rpe", "relative_poses"]


def umeyama(source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation ``Q`` (3, 3) and translation ``c`` (3,) minimising ``sum |target - (Q source + c)|^2``.

    Umeyama's closed form without scale: ``Q = U diag(1, 1, det(U V^T)) V^T`` from the SVD of
    the cross-covariance of the centred point sets (K, 3).
    """
    ms, mt = source.mean(axis=0), target.mean(axis=0)
    C = (target - mt).T @ (source - ms) / len(source)
    U, _, Vt = np.linalg.svd(C)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    Q = U @ D @ Vt
    return Q, mt - Q @ ms


def ate(translation: np.ndarray, truth_translation: np.ndarray) -> float:
    """Aligned absolute trajectory error (RMSE of positions after :func:`umeyama`), metres."""
    Q, c = umeyama(translation, truth_translation)
    d = truth_translation - (translation @ Q.T + c)
    return float(np.sqrt(np.mean(np.sum(d * d, axis=1))))


def relative_poses(R: np.ndarray, t: np.ndarray, delta: int) -> tuple[np.ndarray, np.ndarray]:
    """``T_i^-1 T_{i+delta}`` for every ``i``: ``(R (K-delta, 3, 3), t (K-delta, 3))``."""
    Ri, ti, Rj, tj = R[:-delta], t[:-delta], R[delta:], t[delta:]
    RiT = np.swapaxes(Ri, 1, 2)
    return RiT @ Rj, np.einsum("kab,kb->ka", RiT, tj - ti)


@dataclass(frozen=True)
class RelativeError:
    """Relative pose error over ``delta``-frame segments.

    Attributes
    ----------
    translation_percent : float
        Mean over segments of ``|t_err| / length``, in percent.
    rotation_deg_per_m : float
        Mean over segments of ``angle(R_err) / length``, degrees per metre.
    translation_m : (S,) float array
        ``|t_err|`` of each segment (metres): evo's ``evo_rpe --delta delta --delta_unit f``.
    length_m : (S,) float array
        Path length of the true trajectory over each segment.
    """

    translation_percent: float
    rotation_deg_per_m: float
    translation_m: np.ndarray
    length_m: np.ndarray


def rpe(R: np.ndarray, t: np.ndarray, truth_R: np.ndarray, truth_t: np.ndarray, delta: int = 10) -> RelativeError:
    """Relative pose error of an estimate over ``delta``-frame segments (KITTI devkit style).

    The error of segment ``i`` is ``E = (G_i^-1 G_{i+d})^-1 (T_i^-1 T_{i+d})`` with ``G`` the
    truth and ``T`` the estimate; no alignment is needed (relative poses are frame-free).
    """
    Rg, tg = relative_poses(truth_R, truth_t, delta)
    Re, te = relative_poses(R, t, delta)
    RgT = np.swapaxes(Rg, 1, 2)
    Rerr = RgT @ Re
    terr = np.einsum("kab,kb->ka", RgT, te - tg)
    step = np.linalg.norm(np.diff(truth_t, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(step)])
    length = cum[delta:] - cum[:-delta]
    # The angle of the nearest rotation (scipy projects onto SO(3)): arccos((tr - 1) / 2) of a
    # matrix orthonormal only to KITTI's printed 1e-6 is off by 1e-3 relative at 0.1 degree.
    from scipy.spatial.transform import Rotation

    angle = np.degrees(Rotation.from_matrix(Rerr).magnitude())
    tn = np.linalg.norm(terr, axis=1)
    return RelativeError(float(np.mean(tn / length) * 100.0), float(np.mean(angle / length)), tn, length)

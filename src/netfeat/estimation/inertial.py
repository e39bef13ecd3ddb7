"""Pieces of the visual-inertial estimator that need no GTSAM: gravity's rotation, SO(3)'s exponential
and the triangulation of rays (:mod:`netfeat.estimation.vio` uses them)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["GRAVITY", "gravity_rotation", "exp_so3", "triangulate_rays"]

#: Gravity's magnitude (m/s^2) in GTSAM's ``MakeSharedU`` (navigation z up).  The static start's mean
#: specific force has norm 9.81 here too.
GRAVITY = 9.81


def gravity_rotation(accel_mean: np.ndarray) -> np.ndarray:
    """World-from-body rotation, yaw zero, that turns the static specific force to ``+z``: ``R f / |f| = e_z``.

    At rest the accelerometer reads ``f = R^T (0, 0, g)`` (specific force opposes gravity).
    """
    f = np.asarray(accel_mean, float) / np.linalg.norm(accel_mean)
    z = np.array([0.0, 0.0, 1.0])
    v, c = np.cross(f, z), float(f @ z)
    s = np.linalg.norm(v)
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    V = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    R = np.eye(3) + V + V @ V * ((1 - c) / s**2)  # Rodrigues: the shortest rotation taking f to z
    # Remove the yaw (about world z) so that the body x axis projects on world +x: the gauge's choice.
    x = R[:, 0]
    yaw = math.atan2(x[1], x[0])
    cz, sz = math.cos(-yaw), math.sin(-yaw)
    return np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]]) @ R


def triangulate_rays(centres: np.ndarray, bearings: np.ndarray) -> np.ndarray:
    """Least-squares point nearest to rays ``c_o + s b_o``: ``sum_o (I - b_o b_o^T) (y - c_o) = 0``.

    Parameters
    ----------
    centres, bearings : (n, 3) float arrays
        Camera centres and unit world bearings.
    """
    P = np.eye(3) - bearings[:, :, None] * bearings[:, None, :]
    return np.linalg.solve(P.sum(0), np.einsum("nab,nb->a", P, centres))


def exp_so3(w: np.ndarray) -> np.ndarray:
    """Rodrigues: ``Exp(w)`` of each rotation vector, (n, 3) -> (n, 3, 3)."""
    th = np.linalg.norm(w, axis=1)
    small = th < 1e-8
    ths = np.where(small, 1.0, th)
    K = np.zeros((len(w), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = w[:, 2], -w[:, 1], w[:, 0]
    a = np.where(small, 1.0, np.sin(ths) / ths)
    b = np.where(small, 0.5, (1 - np.cos(ths)) / ths**2)
    return np.eye(3) + a[:, None, None] * K + b[:, None, None] * (K @ K)

"""The nonlinear camera: unit bearings with angular noise, their residual, Jacobians and triangulation.

A camera at centre ``c`` with world-from-camera rotation ``R`` sees a landmark ``y`` along the
unit bearing (camera frame)

    h(c, y) = R^T (y - c) / ||y - c||.

The measurement is ``m = exp_u(n)``: the true bearing ``u = h(c, y)`` moved along the great
circle by the tangent-plane noise ``n = B_u^T xi``, ``xi ~ N(0, sigma_angle^2 I_2)`` (``B_u``
(2, 3): an orthonormal basis of the plane orthogonal to ``u``), so that the angle between ``m``
and ``u`` is ``||xi||``.  The estimators use the residual on the tangent plane of the
*measurement*::

    e(c, y) = B_m h(c, y)        (2,),   e = -xi + O(|xi|^2) at the truth,

with noise ``sigma_angle^2 I_2`` and the analytic Jacobians (``b = (y - c) / d``, ``d = ||y - c||``)

    de/dy = B_m R^T (I - b b^T) / d,     de/dc = -de/dy.

Its information about ``y`` is ``R B_m^T B_m R^T / (sigma d)^2 ~ (I - b b^T) / (sigma d)^2``:
the linear model's ``(I - b b^T) / sigma_vision^2`` (eq. noisy_vision_model_ith_alt) with
``sigma_vision = sigma_angle d`` (see ``PaperScenario.sigma_angle``).

Everything here is pure numpy; the filter and the iSAM2 back end use the same residual.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..validation import check_float

__all__ = [
    "tangent_basis",
    "bearing",
    "perturb_bearing",
    "bearing_residual",
    "triangulate",
    "parallax_ratio",
    "MIN_PARALLAX_RATIO",
    "PARALLAX_SIGMAS",
    "initial_point",
    "SIGMA_ANGLE_MIN",
    "bearing_weight",
]

#: A landmark is initialised by triangulation only when its rays have parallax:
#: ``lambda_min / lambda_max`` of ``sum_o (I - b_o b_o^T)`` above this.  For two rays at angle
#: ``phi`` the ratio is about ``(1 - cos phi) / 2``: 1e-4 asks for about 1.6 degrees, below which
#: the depth of a triangulated point is too uncertain to linearise at.
MIN_PARALLAX_RATIO = 1e-4


#: Smallest angular noise a scenario accepts, radians: 1e-6 rad is 0.2 arc-seconds, a thousandth of
#: a camera pixel (about 1e-3 rad).  Below it one bearing carries 1 / sigma_angle^2 > 1e12 times the
#: information of a unit-variance motion prior, and the factorizations of the filter and of iSAM2
#: have no float64 digits left for the prior (iSAM2 reported an indeterminate system from 1e-7).
SIGMA_ANGLE_MIN = 1e-6


def bearing_weight(sigma_angle: float) -> float:
    """``1 / sigma_angle^2``, the information weight of a bearing residual, as a finite float.

    Raises :class:`~netfeat.errors.InputError` for a ``sigma_angle`` that is not positive or whose
    inverse square overflows float64 (``1e-300 ** -2`` raised a bare OverflowError).
    """
    s = check_float(sigma_angle, "sigma_angle", low=0.0, low_open=True)
    if s < 1e-150:  # s^-2 > 1e300: beyond float64 (and far beyond any factorization's digits)
        raise InputError(f"The 'sigma_angle' parameter {s:g} is too small: 1 / sigma_angle^2 overflows float64; "
                         f"use sigma_angle >= {SIGMA_ANGLE_MIN:g} rad.")
    return 1.0 / (s * s)


#: With angular noise ``sigma_angle`` two rays of the *same* point differ by about
#: ``sqrt(2) sigma_angle`` even without any baseline, so parallax counts only beyond
#: ``PARALLAX_SIGMAS * sigma_angle`` (ratio ``(PARALLAX_SIGMAS sigma_angle)^2 / 4``).
PARALLAX_SIGMAS = 3.0


def tangent_basis(u: np.ndarray) -> np.ndarray:
    """Orthonormal basis ``B`` (2, 3) of the plane orthogonal to the unit vector ``u`` (3,).

    Deterministic in ``u`` (the same ``u`` always gives the same basis): the first row is
    ``u x a`` normalised, with ``a`` the coordinate axis least aligned with ``u``.
    """
    u = np.asarray(u, dtype=float)
    a = np.zeros(3)
    a[int(np.argmin(np.abs(u)))] = 1.0
    e1 = np.cross(u, a)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    return np.stack([e1, e2])


def bearing(centre: np.ndarray, rotation: np.ndarray, landmark: np.ndarray) -> tuple[np.ndarray, float]:
    """``(h, d)``: the unit bearing ``R^T (y - c) / d`` (3,) in the camera frame and the distance ``d``."""
    w = np.asarray(landmark, dtype=float) - np.asarray(centre, dtype=float)
    d = float(np.linalg.norm(w))
    return rotation.T @ (w / d), d


def perturb_bearing(u: np.ndarray, sigma_angle: float, rng: np.random.Generator) -> np.ndarray:
    """``exp_u(B_u^T xi)`` with ``xi ~ N(0, sigma_angle^2 I_2)``: a unit vector at angle ``||xi||`` from ``u``."""
    xi = rng.normal(0.0, sigma_angle, size=2)
    n = tangent_basis(u).T @ xi
    a = float(np.linalg.norm(n))
    if a == 0.0:
        return np.array(u, dtype=float)
    m = np.cos(a) * u + np.sin(a) * (n / a)
    return m / np.linalg.norm(m)


def bearing_residual(
    centre: np.ndarray, rotation: np.ndarray, landmark: np.ndarray, measured: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Residual ``e = B_m h(c, y)`` (2,) and its Jacobians ``de/dc``, ``de/dy`` (2, 3) each.

    Parameters
    ----------
    centre : (3,) float array
        Camera centre ``c`` (the robot position when the camera sits at the robot).
    rotation : (3, 3) float array
        World-from-camera rotation ``R``.
    landmark : (3,) float array
        Landmark position ``y``.
    measured : (3,) float array
        The measured unit bearing ``m`` (camera frame).
    """
    B = tangent_basis(measured)
    w = np.asarray(landmark, dtype=float) - np.asarray(centre, dtype=float)
    d = float(np.linalg.norm(w))
    b = w / d
    Hy = B @ rotation.T @ (np.eye(3) - np.outer(b, b)) / d
    return B @ (rotation.T @ b), -Hy, Hy


def parallax_ratio(directions: np.ndarray) -> float:
    """``lambda_min / lambda_max`` of ``sum_o (I - b_o b_o^T)`` for unit world directions (k, 3)."""
    b = np.asarray(directions, dtype=float)
    S = len(b) * np.eye(3) - b.T @ b
    ev = np.linalg.eigvalsh(S)
    return float(ev[0] / ev[-1]) if ev[-1] > 0 else 0.0


def triangulate(centres: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Least-squares intersection of rays ``c_o + s b_o``: ``argmin_y sum_o ||(I - b_o b_o^T)(y - c_o)||^2``.

    Parameters
    ----------
    centres : (k, 3) float array
    directions : (k, 3) float array
        Unit world directions ``b_o = R_o m_o``; needs two non-parallel rays.
    """
    c = np.asarray(centres, dtype=float)
    b = np.asarray(directions, dtype=float)
    P = np.eye(3)[None] - b[:, :, None] * b[:, None, :]
    return np.linalg.solve(P.sum(axis=0), np.einsum("kab,kb->a", P, c))


def initial_point(centres: np.ndarray, directions: np.ndarray, sigma_angle: float = 0.0) -> np.ndarray | None:
    """The triangulated point of the rays if they determine it, else None.

    Needs two rays or more whose parallax ratio (:func:`parallax_ratio`) is at least
    ``max(MIN_PARALLAX_RATIO, (PARALLAX_SIGMAS sigma_angle)^2 / 4)`` and a point in front of
    every ray (positive depth).
    """
    if len(directions) < 2:
        return None
    b = np.asarray(directions, dtype=float)
    if parallax_ratio(b) < max(MIN_PARALLAX_RATIO, (PARALLAX_SIGMAS * sigma_angle) ** 2 / 4):
        return None
    y = triangulate(centres, b)
    if np.any(np.einsum("ka,ka->k", y[None] - np.asarray(centres, dtype=float), b) <= 0):
        return None
    return y

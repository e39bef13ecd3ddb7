"""Small rigid-body helpers: skew matrices, Euler-angle rotations, state indexing."""

from __future__ import annotations

import numpy as np

__all__ = ["skew", "rotation_zyx", "state_index", "n_states"]


def skew(u: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix ``U`` with ``U v = u x v``; ``u`` of shape (..., 3) gives (..., 3, 3).

    Parameters
    ----------
    u : (..., 3) float array
        The vector(s) ``u``.

    Returns
    -------
    (..., 3, 3) float array
        ``U`` with ``U v = u x v``.

    Examples
    --------
    >>> import numpy as np
    >>> U = skew(np.array([0.0, 0.0, 1.0]))
    >>> U @ np.array([1.0, 0.0, 0.0])
    array([0., 1., 0.])
    """
    u = np.asarray(u, dtype=float)
    out = np.zeros(u.shape[:-1] + (3, 3))
    out[..., 0, 1] = -u[..., 2]
    out[..., 0, 2] = u[..., 1]
    out[..., 1, 0] = u[..., 2]
    out[..., 1, 2] = -u[..., 0]
    out[..., 2, 0] = -u[..., 1]
    out[..., 2, 1] = u[..., 0]
    return out


def rotation_zyx(alpha: np.ndarray, beta: np.ndarray, gamma: np.ndarray) -> np.ndarray:
    """World-from-body rotation ``Rz(alpha) Ry(beta) Rx(gamma)`` (the z-y-x sequence of equation Euler_angles).

    Inputs broadcast together; the result has shape ``broadcast_shape + (3, 3)``.

    Parameters
    ----------
    alpha, beta, gamma : float or float array
        Yaw (about z), pitch (about y) and roll (about x) in radians; broadcast together.

    Returns
    -------
    (..., 3, 3) float array
        The world-from-body rotation of each broadcast entry.

    Examples
    --------
    >>> import numpy as np
    >>> R = rotation_zyx(0.0, np.pi / 2, np.pi / 2)
    >>> np.round(R @ np.array([0.0, 0.0, 1.0]), 12) + 0.0  # the body z axis points along -y
    array([ 0., -1.,  0.])
    """
    a, b, g = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (alpha, beta, gamma)))
    ca, sa, cb, sb, cg, sg = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(g), np.sin(g)
    R = np.empty(a.shape + (3, 3))
    R[..., 0, 0] = ca * cb
    R[..., 0, 1] = ca * sb * sg - sa * cg
    R[..., 0, 2] = ca * sb * cg + sa * sg
    R[..., 1, 0] = sa * cb
    R[..., 1, 1] = sa * sb * sg + ca * cg
    R[..., 1, 2] = sa * sb * cg - ca * sg
    R[..., 2, 0] = -sb
    R[..., 2, 1] = cb * sg
    R[..., 2, 2] = cb * cg
    return R


def n_states(robots: int, horizon: int) -> int:
    """Dimension ``n = 3 N (M + 1)`` of the stacked team state over the horizon.

    Parameters
    ----------
    robots : int
        Number of robots ``N``.
    horizon : int
        Horizon length ``M`` (the window holds ``M + 1`` steps).

    Returns
    -------
    int
        ``3 N (M + 1)``.
    """
    return 3 * robots * (horizon + 1)


def state_index(robots: int, step: int | np.ndarray, robot: int | np.ndarray, coord: int | np.ndarray = 0):
    """Index ``3 (N k + i) + c`` of robot ``i``, horizon step ``k``, coordinate ``c`` (time-major order).

    Parameters
    ----------
    robots : int
        Number of robots ``N``.
    step : int or int array
        Horizon step ``k``.
    robot : int or int array
        Robot ``i``.
    coord : int or int array
        Coordinate ``c`` in ``{0, 1, 2}``.

    Returns
    -------
    int or int array
        ``3 (N k + i) + c``, broadcast over the inputs.
    """
    return 3 * (robots * np.asarray(step) + np.asarray(robot)) + np.asarray(coord)

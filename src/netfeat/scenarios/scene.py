"""A scene: planned trajectories, cameras, landmarks and noise; it builds a :class:`~netfeat.Problem`."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from ..models.motion import motion_information
from ..models.network import (
    DEFAULT_MIN_LINK_WEIGHT,
    check_comm_range,
    exponential_weights,
    network_information,
    sparse_network_information,
)
from ..models.vision import TRIANGULATION_RTOL, VisionTerms, feature_information, visibility, visible_observations
from ..problem import Problem
from ..validation import check_array, check_float

__all__ = ["Scene", "camera_looking_along", "SPARSE_PRIOR_MIN_N", "DENSE_VISIBILITY_MAX"]

#: :meth:`Scene.build_problem` builds a sparse (CSR) prior from this state dimension on: below,
#: the dense prior costs at most 32 MB and its numbers are the reference (the paper's n = 630).
SPARSE_PRIOR_MIN_N = 2000

#: Scenes with more (landmark, step, robot) triples than this find visibility with a
#: ``cKDTree`` (:func:`~netfeat.models.vision.visible_observations`) and keep only the
#: observations: the dense (L, K, N) array would be 110 MB at N = 1,000, L = 10,000, K = 11.
DENSE_VISIBILITY_MAX = 20_000_000


def camera_looking_along(forward: np.ndarray, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """World-from-camera rotations whose optical (z) axis is ``forward`` (..., 3); x to the right, y down.

    Parameters
    ----------
    forward : (..., 3) float array
        The optical axis in the world frame (need not be unit).
    up : (3,) float array
        The world's up direction (the camera's y axis points away from it).

    Returns
    -------
    (..., 3, 3) float array
        World-from-camera rotations.
    """
    f = np.asarray(forward, dtype=float)
    f = f / np.linalg.norm(f, axis=-1, keepdims=True)
    up = np.broadcast_to(np.asarray(up, dtype=float), f.shape)
    x = np.cross(f, up)
    bad = np.linalg.norm(x, axis=-1) < 1e-9
    if np.any(bad):
        x[bad] = np.cross(f[bad], np.array([0.0, 1.0, 0.0]))
    x = x / np.linalg.norm(x, axis=-1, keepdims=True)
    y = np.cross(f, x)
    return np.stack([x, y, f], axis=-1)


@dataclass(eq=False)
class Scene:
    """Everything a selection problem over ``[t : t+M]`` is built from.

    Parameters
    ----------
    positions : (K, N, 3) float array
        Planned positions of the N robots over the K = M + 1 steps of the horizon.
    camera_rotation : (K, N, 3, 3) float array
        World-from-camera rotations ``R_tau^i R_c^i`` (camera optical axis = its z axis).
    camera_offset : (N, 3) float array
        Camera position relative to the robot, in the camera frame.
    landmarks : (L, 3) float array
        Landmark positions (the candidate features).
    sigma_vision : float or (N,) float array
        Bearing-noise standard deviation ``sigma_i`` per camera.
    initial_covariance : (3N, 3N) float array
        ``Sigma_t``, covariance of the team state at the first step.
    process_noise : (3, 3) or (3N, 3N) float array
        ``Lambda``.
    transition : (3, 3) float array
        ``A`` (identity for the paper's single integrators).
    alpha, beta : float
        Network weights ``w_ij = alpha exp(-beta ||x_i - x_j||)``.
    radius : float, optional
        Cut-off distance of the network.
    network_weights : (K, N, N) float array, optional
        User-given weights, used instead of the exponential law.
    fov_deg, max_range, min_range : float
        Camera field of view (full angle, degrees) and range limits for visibility.
    visible : (L, K, N) bool array, optional
        Given visibility; computed from the cameras when omitted.  Large scenes (more than
        :data:`DENSE_VISIBILITY_MAX` triples) keep only :attr:`observations` and leave it None.
    comm_range : float
        Communication range: robots link only while ``d < comm_range`` at a step (inf: always).
    min_link_weight : float
        Links with ``w_ij < min_link_weight * alpha`` are dropped from the network term
        (default :data:`~netfeat.models.network.DEFAULT_MIN_LINK_WEIGHT`, 1e-9; see there).
    """

    positions: np.ndarray
    camera_rotation: np.ndarray
    camera_offset: np.ndarray
    landmarks: np.ndarray
    sigma_vision: float | np.ndarray
    initial_covariance: np.ndarray
    process_noise: np.ndarray
    transition: np.ndarray = field(default_factory=lambda: np.eye(3))
    alpha: float = 1.0
    beta: float = 1.0
    radius: float | None = None
    network_weights: np.ndarray | None = None
    fov_deg: float = 90.0
    max_range: float = np.inf
    min_range: float = 0.0
    visible: np.ndarray | None = None
    comm_range: float = np.inf
    min_link_weight: float = DEFAULT_MIN_LINK_WEIGHT

    def __post_init__(self) -> None:
        self.positions = check_array(self.positions, "positions", ndim=3)
        K, N, three = self.positions.shape
        if three != 3:
            raise InputError(f"'positions' must have shape (K, N, 3); got {self.positions.shape}.")
        self.camera_rotation = check_array(self.camera_rotation, "camera_rotation", shape=(K, N, 3, 3))
        self.camera_offset = check_array(self.camera_offset, "camera_offset", shape=(N, 3))
        self.landmarks = check_array(self.landmarks, "landmarks", ndim=2)
        if self.landmarks.shape[1:] != (3,):
            raise InputError(f"'landmarks' must have shape (L, 3); got {self.landmarks.shape}.")
        self.alpha = check_float(self.alpha, "alpha", low=0.0)
        self.beta = check_float(self.beta, "beta", low=0.0)
        self.comm_range = check_comm_range(self.comm_range)
        self.min_link_weight = check_float(self.min_link_weight, "min_link_weight", low=0.0)
        self._observations: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        if self.visible is None:
            if len(self.landmarks) * K * N > DENSE_VISIBILITY_MAX:
                self._observations = visible_observations(self.positions, self.camera_rotation, self.camera_offset,
                                                          self.landmarks, self.fov_deg, self.max_range, self.min_range)
            else:
                self.visible = visibility(self.positions, self.camera_rotation, self.camera_offset, self.landmarks,
                                          self.fov_deg, self.max_range, self.min_range)
        else:
            self.visible = check_array(self.visible, "visible", shape=(len(self.landmarks), K, N), dtype=bool)

    @property
    def observations(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Visible (landmark, step, robot) triples, sorted in that order (three int arrays)."""
        if self._observations is None:
            assert self.visible is not None  # __post_init__ sets visible or _observations
            lm, kk, ii = np.nonzero(self.visible)
            return lm.astype(np.int64), kk.astype(np.int64), ii.astype(np.int64)
        return self._observations

    def visible_of(self, landmarks: np.ndarray) -> np.ndarray:
        """Dense visibility (len(landmarks), K, N) of some landmarks, from the observations if needed.

        Parameters
        ----------
        landmarks : (l,) int array
            Landmark indices.

        Returns
        -------
        (l, K, N) bool array
            Which camera sees each of them.
        """
        landmarks = np.asarray(landmarks, dtype=np.int64)
        if self.visible is not None:
            return self.visible[landmarks]
        assert self._observations is not None  # __post_init__ sets visible or _observations
        lm, kk, ii = self._observations
        row = np.full(len(self.landmarks), -1, dtype=np.int64)
        row[landmarks] = np.arange(len(landmarks))
        keep = row[lm] >= 0
        out = np.zeros((len(landmarks), self.horizon + 1, self.robots), dtype=bool)
        out[row[lm[keep]], kk[keep], ii[keep]] = True
        return out

    @property
    def robots(self) -> int:
        """Number of robots ``N``."""
        return self.positions.shape[1]

    @property
    def horizon(self) -> int:
        """Horizon ``M``: the scene's ``K = M + 1`` steps less one."""
        return self.positions.shape[0] - 1

    def weights(self) -> np.ndarray:
        """Network weights (K, N, N) at the planned positions.

        Returns
        -------
        (K, N, N) float array
            Symmetric weights with zero diagonal, one matrix per step.
        """
        if self.network_weights is not None:
            return check_array(self.network_weights, "network_weights", shape=(self.horizon + 1, self.robots, self.robots))
        return exponential_weights(self.positions, self.alpha, self.beta, self.radius, self.min_link_weight,
                                   comm_range=self.comm_range)

    def feature_terms(self) -> VisionTerms:
        """``H^f`` of every triangulable landmark (equation Hf_mat) from the scene's visibility, and the
        landmarks left out (:func:`~netfeat.models.vision.feature_information`); what
        :meth:`build_problem` puts in its :class:`Problem`.

        Returns
        -------
        VisionTerms
            The landmarks' ``H^f`` and the reasons for those left out.
        """
        vis = self.visible if self.visible is not None else self._observations
        assert vis is not None  # __post_init__ sets visible or _observations
        return feature_information(self.positions, self.camera_rotation, self.camera_offset, self.landmarks,
                                   vis, self.sigma_vision, TRIANGULATION_RTOL)

    def build_problem(self, validate: bool = True, sparse: bool | None = None) -> Problem:
        """``H_bar`` (equation team_initial_info_mat), the network term (equation team_relative_meas_info_mat_t_M)
        and ``H^f`` of every triangulable landmark (eq. Hf_mat), as a :class:`Problem`.

        ``sparse`` (default: from ``n >= SPARSE_PRIOR_MIN_N`` on) builds the prior, dynamics and
        network as scipy.sparse CSR matrices; the network pairs then come from a cKDTree.

        Parameters
        ----------
        validate : bool
            Check the matrices as :class:`Problem` does.
        sparse : bool, optional
            Build sparse matrices (default: from ``n >= SPARSE_PRIOR_MIN_N`` on).

        Returns
        -------
        Problem
            The problem, with the scene's keys (``positions``, ...).
        """
        N, M = self.robots, self.horizon
        n = 3 * N * (M + 1)
        if sparse is None:
            sparse = n >= SPARSE_PRIOR_MIN_N
        motion = (self.transition, self.initial_covariance, self.process_noise, N, M)
        H_bar: sp.csr_matrix | np.ndarray
        if sparse:
            H_bar = sp.csr_matrix(motion_information(*motion))
            if self.network_weights is not None:
                H_net = network_information(self.weights())
            else:
                H_net = sparse_network_information(self.positions, self.alpha, self.beta, self.radius,
                                                   self.min_link_weight, self.comm_range)
            prior = (H_bar + H_net).tocsr()
        else:  # the same entries as the sparse assembly's, without it
            H_bar = motion_information(*motion, dense=True)
            H_net = network_information(self.weights(), dense=True)
            prior = H_bar + H_net
        terms = self.feature_terms()
        kept = terms.features.ids
        assert kept is not None  # FeatureSet always sets ids
        scene = {
            "positions": self.positions,
            "camera_rotation": self.camera_rotation,
            "camera_offset": self.camera_offset,
            "landmarks": self.landmarks[kept],
            "visible": self.visible_of(kept),
            "sigma_vision": np.asarray(self.sigma_vision, dtype=float),
            "initial_covariance": np.asarray(self.initial_covariance, dtype=float),
            "process_noise": np.asarray(self.process_noise, dtype=float),
            "transition": np.asarray(self.transition, dtype=float),
            "alpha": float(self.alpha),
            "beta": float(self.beta),
        }
        # prior, H_bar and H_net are made here for the Problem: kept, not copied (still checked).
        return Problem(prior, terms.features, dynamics=H_bar, network=H_net, scene=scene,
                       rejected=terms.rejected, validate=validate, copy=False)

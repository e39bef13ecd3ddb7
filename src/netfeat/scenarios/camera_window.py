"""The window as the camera planner sees it (``PaperScenario.planner = "camera"``): :class:`CameraScene`,
whose ``H^f`` is the world's own sensor model, and :func:`camera_window_scene`, the window of the case
study built from what the robots know of the landmarks (never the truth)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .paper import PaperScenario, window_poses
from .scene import Scene

__all__ = ["CameraScene", "camera_window_scene"]


@dataclass(eq=False)
class CameraScene(Scene):
    """A :class:`Scene` whose ``H^f`` is the world's sensor model (``planner = "camera"``).

    ``landmarks`` are the points as the robots know them; ``visible`` must be given (rows of
    landmarks the robots do not know are all False).  Each observation is weighted as the sensor
    measures it: ``(sigma_angle d)^-2`` in the nonlinear world (unit bearings with angular noise),
    ``sigma_vision^-2`` in the linear one (``sigma_angle`` None), and each landmark enters with
    its ``landmark_information`` (L, 3, 3) (zero: new, flat prior)
    (:func:`~netfeat.models.vision.bearing_information`).  With ``step0`` False the window's
    observations at ``k = 0`` are left out: the loop fuses a chosen landmark's bearings from
    ``k = 1`` on, and what the robots know of it already is its ``landmark_information``.
    """

    sigma_angle: float | None = None
    landmark_information: np.ndarray | None = None
    step0: bool = False

    def feature_terms(self):
        from ..models.vision import TRIANGULATION_RTOL, bearing_information, camera_centres

        assert self.visible is not None  # camera scenes carry their visibility
        vis = self.visible if self.step0 else np.concatenate(
            [np.zeros_like(self.visible[:, :1]), self.visible[:, 1:]], axis=1)
        lm, kk, ii = np.nonzero(vis)
        N, K = self.robots, self.horizon + 1
        c = camera_centres(self.positions, self.camera_rotation, self.camera_offset)
        v = self.landmarks[lm] - c[kk, ii]
        d = np.linalg.norm(v, axis=1)
        # w_o = (sigma_angle d_o)^-2 (unit bearings), or sigma_vision^-2 (the linear world's sensor)
        sigma = self.sigma_angle if self.sigma_angle is not None else float(np.asarray(self.sigma_vision)) / d
        return bearing_information(3 * N * K, lm.astype(np.int64), (3 * (N * kk + ii)).astype(np.int64),
                                   v / d[:, None], d, sigma, len(self.landmarks), self.landmark_information,
                                   TRIANGULATION_RTOL)


def camera_window_scene(sc: PaperScenario, t: int, current: np.ndarray, covariance: np.ndarray,
                        known: np.ndarray, points: np.ndarray, information: np.ndarray,
                        step0: bool = False) -> CameraScene:
    """The window ``[t : t+M]`` as the camera planner sees it (``planner = "camera"``).

    Parameters
    ----------
    sc, t, current, covariance
        As :func:`~netfeat.scenarios.paper.window_scene`.
    known : (L,) bool array
        Landmarks the robots know of (seen at least once); the others are no candidates.
    points : (L, 3) float array
        The robots' point of each known landmark (its estimate, or a first bearing at the prior
        depth); rows of unknown landmarks are ignored.
    information : (L, 3, 3) float array
        What the estimator knows of each landmark (zero for a landmark it does not track).
    step0 : bool
        Keep the observations at ``k = 0`` (see :class:`CameraScene`).
    """
    from ..models.vision import visibility

    pos, rot = window_poses(sc, t, current)
    pts = np.where(known[:, None], points, 0.0)
    vis = np.zeros((len(pts), sc.horizon + 1, sc.robots), dtype=bool)
    rows = np.flatnonzero(known)
    if len(rows):
        vis[rows] = visibility(pos, rot, np.zeros((sc.robots, 3)), pts[rows], sc.fov_deg, sc.max_range)
    return CameraScene(
        positions=pos, camera_rotation=rot, visible=vis, camera_offset=np.zeros((sc.robots, 3)), landmarks=pts,
        sigma_vision=sc.sigma_vision, initial_covariance=covariance, process_noise=sc.process_noise,
        transition=np.eye(3), alpha=sc.alpha, beta=sc.beta, fov_deg=sc.fov_deg, max_range=sc.max_range,
        comm_range=sc.comm_range, min_link_weight=0.0,
        sigma_angle=sc.sigma_angle if sc.world == "nonlinear" else None,
        landmark_information=information, step0=step0)

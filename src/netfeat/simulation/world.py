"""The case study's world model and estimator choice (``PaperScenario.world``, ``.estimator``).

``world = "linear"`` keeps the paper's setting (bearings drawn from the planner's linear model,
in :mod:`netfeat.simulation.loop`).  ``world = "nonlinear"`` measures, for each selected
landmark, a unit bearing in the camera frame from the *true* robot position (the camera
orientation is the scheduled one, eq. Euler_angles), with angular noise ``sigma_angle`` on the
tangent plane (:func:`netfeat.estimation.measurements.perturb_bearing`).  A landmark that is
behind the camera, outside its field of view or beyond its range *at the true position* is not
seen.  The relative measurements are the same in both worlds, and the planner always uses the
linear model at the planned positions, so the selection is unchanged.
"""

from __future__ import annotations

import numpy as np

from ..estimation import Estimator, TeamFilter
from ..estimation.measurements import bearing, perturb_bearing
from ..models.vision import camera_centres, visibility
from ..scenarios.paper import PaperScenario

__all__ = ["make_estimator", "nonlinear_bearings"]


def make_estimator(sc: PaperScenario, mean: np.ndarray, covariance: np.ndarray) -> Estimator:
    """The estimator of ``sc.estimator`` started at ``N(mean (N, 3), covariance (3N, 3N))``."""
    if sc.estimator == "isam2":
        from ..estimation.isam2 import TeamISAM2

        if sc.world == "linear":  # every factor is linear: nothing to relinearize
            return TeamISAM2(mean, covariance, relinearize_threshold=None)
        from ..estimation.isam2_pose3 import TeamISAM2Pose3

        # The filter's landmark rule from a track's second view (triangulated, else at the planner's
        # distance; held by a weak prior of the camera range), at the corrected estimate;
        # relinearization fitted to the bearing noise; dogleg updates until converged; GTSAM's own
        # bearing factors on Pose3 robots of known attitude (docs/nonlinear.md).
        return TeamISAM2Pose3(mean, covariance, relinearize_threshold=sc.relinearize_threshold,
                              relinearize_skip=sc.isam2_relinearize_skip, max_iterations=sc.isam2_max_iterations,
                              landmark_prior_std=sc.max_range, landmark_init="planner", dogleg=True)
    return TeamFilter(mean, covariance)


def nonlinear_bearings(sc: PaperScenario, positions: np.ndarray, rotations: np.ndarray, camera_offset: np.ndarray,
                       landmarks: np.ndarray, chosen_ids, rng: np.random.Generator) -> list:
    """Noisy unit bearings of the chosen landmarks from the true positions.

    Parameters
    ----------
    positions : (N, 3) float array
        True robot positions.
    rotations : (N, 3, 3) float array
        World-from-camera rotations at that time.
    camera_offset : (N, 3) float array
    landmarks : (L, 3) float array
        True landmark positions.
    chosen_ids : sequence of int
        The selected landmarks, in selection order.
    rng : numpy.random.Generator
        The measurement noise stream.

    Returns
    -------
    list of (robot, landmark, R (3, 3), m (3,))
        One entry per robot that truly sees a chosen landmark (landmark-major order).
    """
    ids = np.asarray(chosen_ids, dtype=np.int64)
    if not len(ids):
        return []
    vis = visibility(positions[None], rotations[None], camera_offset, landmarks[ids], sc.fov_deg, sc.max_range)[:, 0]
    c = camera_centres(positions[None], rotations[None], camera_offset)[0]
    out = []
    for row, l in enumerate(ids.tolist()):
        for i in np.flatnonzero(vis[row]).tolist():
            u, _ = bearing(c[i], rotations[i], landmarks[l])
            out.append((i, l, rotations[i], perturb_bearing(u, sc.sigma_angle, rng)))
    return out

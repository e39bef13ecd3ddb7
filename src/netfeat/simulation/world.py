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

from ..estimation import Estimator
from ..estimation.measurements import bearing, perturb_bearing
from ..estimation.registry import EstimatorSetting, make_estimator
from ..models.vision import camera_centres, visibility
from ..scenarios.paper import TYPICAL_DISTANCE, PaperScenario

__all__ = ["estimator_for", "nonlinear_bearings"]


def estimator_for(sc: PaperScenario, mean: np.ndarray, covariance: np.ndarray) -> Estimator:
    """The estimator of ``sc.estimator`` with its options (:func:`netfeat.estimation.registry.make_estimator`),
    started at ``N(mean (N, 3), covariance (3N, 3N))``."""
    setting = EstimatorSetting(world=sc.world, sigma_angle=sc.sigma_angle, max_range=sc.max_range,
                               typical_distance=TYPICAL_DISTANCE)
    return make_estimator(sc.estimator, mean, covariance, setting, **sc.estimator_settings)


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

"""The anticipatory planner on a visual-inertial stream: each candidate's ``H^f`` over the predicted horizon.

At a keyframe ``t`` with candidates ``C_t`` (the tracks seen at ``t``), :meth:`VIOPlanner.problem`:

1. **predicts** the body poses of the keyframes ``t, t + e, ..., <= t + M`` (``e`` the keyframe
   spacing) by integrating the recorded IMU from the estimator's last keyframe (the recorded IMU
   stands for the robot's commanded motion, which a robot knows ahead);
2. places each candidate: a landmark in the estimator's map at its current estimate; any other
   (not yet triangulated) at its bearing at ``t`` and the prior depth :data:`PRIOR_DEPTH`;
3. **predicts visibility** by projecting that point into the predicted cameras (in front, and inside
   EuRoC cam0's 752 x 480 image once distorted by its lens, :data:`CAMERA`), until the first keyframe
   that loses it (a track does not come back); it is seen at ``t`` by definition;
4. builds each candidate's ``H^f`` on the horizon's body positions (``n = 3 x`` keyframes): the
   camera's bearing information, ``w_o (I - b_o b_o^T)`` with ``w_o = (sigma d_o)^-2``, the landmark
   marginalized with its information ``Lambda_f`` (:func:`bearing_information`): for a mapped landmark
   the bearings the estimator holds of it (at its estimated poses) plus the flat prior, for any other
   the flat prior :data:`FLAT_PRIOR` alone;
5. the prior ``H_tilde`` over the horizon's positions is the inverse of the IMU propagation's covariance
   (:func:`propagation_prior`).

The selection itself goes through the registry (:data:`netfeat.selection.SELECTORS`): every selector
works; the samplers run the exponential race on keys held per landmark for the run (common random
numbers: leverage and uniform of one seed share them).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..features import FeatureSet
from ..models.vision import bearing_information
from ..problem import Problem
from ..selection import get_selector, select_accepts, selector_options

__all__ = ["PRIOR_DEPTH", "FLAT_PRIOR", "CAMERA", "in_image", "PROPAGATION_SIGMAS", "VIOPlanner", "propagation_prior",
           "bearing_information_blocks", "choose", "selection_keys"]

#: Depth (m) at which a track not yet triangulated is placed along its bearing: the median depth (2.61 m) of
#: the landmarks the all-features run triangulates on V1_01 (docs/vio.md), a Vicon room a few metres wide.
PRIOR_DEPTH = 2.6
#: Information (m^-2) of the flat prior on every landmark: a standard deviation of 10 m, far wider than the room.
FLAT_PRIOR = 1e-2
#: EuRoC cam0: image size (px), intrinsics fx, fy, cx, cy (the CSV's meta rows) and its radial-tangential
#: distortion k1, k2, p1, p2 (EuRoC's cam0/sensor.yaml).  The CSV's coordinates are undistorted, so a
#: predicted point is inside the image when its *distorted* pixel is: the undistorted image reaches
#: x = -1.2 and +1.28 at its edges, and 28% of the stream's observations lie outside the pinhole rectangle.
CAMERA = {"size": (752.0, 480.0), "intrinsics": (458.654, 457.296, 367.215, 248.375),
          "distortion": (-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05)}
#: Nearest predicted depth (m) that counts as visible.
MIN_DEPTH = 0.1
#: The IMU propagation's uncertainty over the horizon (:func:`propagation_prior`): position now (m),
#: velocity (m/s) and accelerometer bias (m/s^2) -- the sizes the estimator holds after the static start
#: (its velocity and bias priors), and the accelerometer's white noise density times the estimator's
#: inflation (m/s^2/sqrt(Hz)).
PROPAGATION_SIGMAS = {"position": 0.01, "velocity": 0.01, "accel_bias": 0.1, "accel_noise": 5 * 2.0e-3}


def propagation_prior(dt: np.ndarray, sigmas: dict = PROPAGATION_SIGMAS) -> np.ndarray:
    """``H_tilde`` (3n, 3n): the inverse covariance of positions ``p(dt_i)`` propagated by the IMU.

    ``p(s) = p_0 + v s + b s^2 / 2 + int int w``, with independent ``p_0 ~ N(0, s_p^2)``, ``v ~ N(0, s_v^2)``,
    ``b ~ N(0, s_b^2)`` and white acceleration noise of density ``q``, per axis::

        Cov(p(s), p(u)) = s_p^2 + s u s_v^2 + s^2 u^2 s_b^2 / 4 + q^2 (m^2 M / 2 - m^3 / 6),  m = min, M = max.

    Parameters
    ----------
    dt : (n,) float array
        Time of each horizon state after the estimator's last keyframe (s), increasing.
    """
    s, u = np.meshgrid(dt, dt, indexing="ij")
    lo, hi = np.minimum(s, u), np.maximum(s, u)
    C = (sigmas["position"] ** 2 + s * u * sigmas["velocity"] ** 2 + (s * u) ** 2 * sigmas["accel_bias"] ** 2 / 4
         + sigmas["accel_noise"] ** 2 * (lo**2 * hi / 2 - lo**3 / 6))
    return np.kron(np.linalg.inv(C), np.eye(3))


def bearing_information_blocks(n: int, landmark: np.ndarray, state: np.ndarray, bearings: np.ndarray,
                               distances: np.ndarray, sigma_angle: float, landmarks: int,
                               landmark_information: np.ndarray) -> FeatureSet:
    """``H^f`` of each candidate from its (predicted) bearings, the landmark marginalized with its prior ``Lambda_f``.

    ``H^f[o, p] = delta_op w_o P_o - w_o P_o S^-1 w_p P_p``, ``S = Lambda_f + sum_o w_o P_o``,
    ``P_o = I - b_o b_o^T``, ``w_o = (sigma d_o)^-2`` (eq. Hf_mat with a landmark prior): the camera
    model of the case study, :func:`netfeat.models.vision.bearing_information`, with every candidate
    kept (``triangulation_rtol = 0``: each has a positive definite ``Lambda_f``, so ``S`` is invertible
    even for a candidate seen once).

    Parameters
    ----------
    n : int
        State dimension (3 x horizon states).
    landmark : (n_obs,) int array
        Candidate of each observation, sorted; within a candidate, states increasing.
    state : (n_obs,) int array
        First state index of the observing position.
    bearings : (n_obs, 3) float array
        Unit world bearings camera -> landmark.
    distances : (n_obs,) float array
    sigma_angle : float
        Angular noise (rad).
    landmarks : int
        L, the number of candidates (each has at least one observation).
    landmark_information : (L, 3, 3) float array
        ``Lambda_f`` of each candidate (positive definite).
    """
    terms = bearing_information(n, landmark, state, bearings, distances, sigma_angle, landmarks=landmarks,
                                landmark_information=landmark_information, triangulation_rtol=0.0)
    return terms.features


def selection_keys(seed: int, size: int) -> np.ndarray:
    """One Exp(1) key per landmark id for the samplers' exponential race, keyed by the seed only."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), 0x7710])).exponential(size=size)


def in_image(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Whether undistorted normalized coordinates ``(x, y)`` fall inside cam0's image once distorted.

    Radial-tangential model: ``x_d = x (1 + k1 r^2 + k2 r^4) + 2 p1 x y + p2 (r^2 + 2 x^2)`` (and ``y_d``
    likewise), then ``u = fx x_d + cx``; ``r (1 + k1 r^2 + k2 r^4)`` rises with ``r`` for cam0's
    coefficients, so a point far off the axis maps far outside, never back in.
    """
    k1, k2, p1, p2 = CAMERA["distortion"]
    fx, fy, cx, cy = CAMERA["intrinsics"]
    W, H = CAMERA["size"]
    r2 = x * x + y * y
    radial = 1 + k1 * r2 + k2 * r2 * r2
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    u, v = fx * xd + cx, fy * yd + cy
    return (u >= 0) & (u <= W) & (v >= 0) & (v <= H)


def _visible(R: np.ndarray, c: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Whether each camera ``(R (K,3,3) world-from-camera, c (K,3))`` sees each point ``y (L,3)``: (L, K)."""
    p = np.einsum("kba,lkb->lka", R, y[:, None, :] - c[None])
    z = p[..., 2]
    front = z > MIN_DEPTH
    zs = np.where(front, z, 1.0)
    return front & in_image(p[..., 0] / zs, p[..., 1] / zs)


class VIOPlanner:
    """Index of a stream's observations, what the estimator was handed, and the per-keyframe problem.

    Parameters
    ----------
    stream : netfeat.datasets.VisualInertialStream
        Only its observations, times and extrinsic are read (never its ground truth).
    horizon : int
        ``M``: frames ahead the plan looks.
    sigma : float
        Angular noise of a bearing (rad; the estimator's normalized pixel noise).
    keyframe_every : int
        The estimator's keyframe spacing (the horizon's states are its keyframes).
    """

    def __init__(self, stream, horizon: int, sigma: float, keyframe_every: int):
        self.times, self.M, self.sigma, self.every = stream.times, int(horizon), float(sigma), int(keyframe_every)
        self.frame, self.landmark, self.uv = stream.frame, stream.landmark, stream.uv
        self.ptr = np.searchsorted(self.frame, np.arange(len(self.times) + 1))
        self.Rbc, self.tbc = stream.body_R_camera, stream.body_t_camera
        first = np.full(int(self.landmark.max()) + 1, len(self.times), dtype=np.int64)
        np.minimum.at(first, self.landmark, self.frame)
        self.first_seen = first  # the frame each track starts in
        self._centres: dict[int, list[np.ndarray]] = {}  # camera centres of the observations handed, per track

    def rows(self, t: int) -> slice:
        """Observation rows of frame ``t`` (sorted by landmark).

        Parameters
        ----------
        t : int
            The frame.

        Returns
        -------
        slice
            Its rows of the stream's observations.
        """
        return slice(int(self.ptr[t]), int(self.ptr[t + 1]))

    def horizon_frames(self, t: int) -> np.ndarray:
        """Keyframes ``t, t + e, ...`` up to ``t + M`` and the stream's end.

        Parameters
        ----------
        t : int
            The current keyframe.

        Returns
        -------
        (K,) int array
            The horizon's frames, every ``keyframe_every`` from ``t``.
        """
        return np.arange(t, min(t + self.M, len(self.times) - 1) + 1, self.every)

    def handed(self, t: int, ids: np.ndarray, est) -> None:
        """Record that the observations of ``ids`` at keyframe ``t`` went to the estimator (after its update).

        The camera centre of frame ``t`` (from the estimator's causal pose) joins each track's views,
        from which :meth:`problem` builds the point's prior information.

        Parameters
        ----------
        t : int
            The keyframe.
        ids : (k,) int array
            The landmark ids handed.
        est : StreamEstimator
            The estimator, after its update with frame ``t`` (its ``pose(t)`` is read).
        """
        R, tt = est.pose(t)
        c = tt + R @ self.tbc
        for j in ids.tolist():
            self._centres.setdefault(j, []).append(c)

    def problem(self, t: int, est) -> tuple[Problem, np.ndarray, np.ndarray]:
        """``(problem, candidate landmark ids (m,), predicted visibility (m, states) bool)`` of keyframe ``t``.

        ``est`` is the estimator after frame ``t - 1`` (its ``predict``, ``point`` and ``pose``).

        Parameters
        ----------
        t : int
            The keyframe.
        est : VisualInertialISAM2 or VisualInertialFixedLag
            The estimator after frame ``t - 1``: its predicted body poses of the horizon and its
            landmark points (never the truth).

        Returns
        -------
        problem : Problem
            The keyframe's problem on the horizon's ``K`` positions (``3 K`` states).
        ids : (m,) int array
            The landmark id of each candidate (those seen at ``t``).
        visible : (m, K) bool array
            Where each candidate is predicted visible (always at ``t``; a lost track does not return).
        """
        rows = self.rows(t)
        ids, uv = self.landmark[rows], self.uv[rows]
        hf = self.horizon_frames(t)
        Rb, tb = est.predict(hf)
        Rc = Rb @ self.Rbc  # world-from-camera
        c = tb + Rb @ self.tbc  # camera centres (K, 3)
        m = len(ids)
        y = np.empty((m, 3))
        lam = np.repeat(FLAT_PRIOR * np.eye(3)[None], m, axis=0)
        ray = np.einsum("ab,nb->na", Rc[0], np.c_[uv, np.ones(m)])
        ray /= np.linalg.norm(ray, axis=1, keepdims=True)
        for i, j in enumerate(ids.tolist()):
            p = est.point(j)
            if p is None:
                y[i] = c[0] + PRIOR_DEPTH * ray[i]
                continue
            y[i] = p
            held = self._centres.get(j)
            if held:
                d = p - np.array(held)
                dist = np.linalg.norm(d, axis=1)
                b = d / dist[:, None]
                w = 1.0 / (self.sigma * dist) ** 2
                lam[i] += np.einsum("o,oab->ab", w, np.eye(3) - b[:, :, None] * b[:, None, :])
        vis = np.ones((m, len(hf)), dtype=bool)
        vis[:, 1:] = np.cumprod(_visible(Rc[1:], c[1:], y), axis=1).astype(bool)  # a lost track does not come back
        lm, st = np.nonzero(vis)
        d = y[lm] - c[st]
        dist = np.linalg.norm(d, axis=1)
        fs = bearing_information_blocks(3 * len(hf), lm, 3 * st, d / dist[:, None], dist, self.sigma, m, lam)
        dt = self.times[hf] - self.times[max(t - self.every, 0)]
        return Problem(propagation_prior(np.maximum(dt, 1e-3)), fs, validate=False), ids, vis


def choose(method: str, problem: Problem, budget: int, keys: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Positions of the ``budget`` chosen candidates (all of them when ``budget >= m``), by a registry selector.

    A selector that takes ``keys`` (the samplers) runs the exponential race on them (one key per
    candidate, held per landmark for the run); the others get ``rng``.
    """
    if budget >= problem.m:
        return np.arange(problem.m)
    sel: Any = get_selector(method)
    if select_accepts(sel, "keys") and "draws" in selector_options(sel):
        return sel.select(problem, budget, rng, keys=keys).selected
    return sel.select(problem, budget, rng).selected

"""The real estimator of the stereo stream: GTSAM iSAM2 with ``GenericStereoFactor3D`` and a Huber loss.

:class:`StereoISAM2` is a :class:`~netfeat.estimation.stream.StreamEstimator`: per frame it receives the stereo observations that selection kept (``uL, uR, v`` of each chosen
landmark), a guess of the new pose and the constant-velocity motion, and updates iSAM2.  The
graph holds:

* a prior on the pose of frame 0 at the identity (it defines the world: the frame of frame 0,
  as the ground truth does), standard deviation :data:`ORIGIN_SIGMA`;
* for every kept observation a ``GenericStereoFactor3D`` with isotropic noise ``sigma`` pixels
  under a Huber loss (threshold :data:`HUBER_K` in whitened units);
* between frames ``t-1`` and ``t`` a weak constant-velocity ``BetweenFactorPose3`` (the last
  estimated motion, standard deviations :data:`MOTION_SIGMAS`), the motion model the planner
  uses too: it keeps the graph solvable in a frame whose kept landmarks are all new.

Before a frame enters iSAM2 its pose guess is refined by *tracking* (:func:`track_pose`): a
few Gauss-Newton steps on that pose alone against the kept landmarks seen in the last frame too
(each one's own stereo point there, placed with that frame's estimate), under the same Huber
loss; iSAM2 takes one Gauss-Newton step per update, so its starting point matters.  Observations
that disagree with the tracked pose by more than :data:`GATE_PX` are left out as outliers.
A landmark enters the graph at its first kept observation, initialised at that observation's
own stereo triangulation placed with the tracked pose.  Rotations are projected onto SO(3)
before they reach GTSAM (``Rot3.ClosestTo``): ``Rot3(matrix)`` keeps a matrix as it is, and the
rounding of composed rotations, fed back through the motion model, grew to a 3% departure from
orthonormality by frame 39 and made iSAM2 diverge.
"""

from __future__ import annotations

import numpy as np

from ..errors import EstimatorError, InputError
from ..models.stereo import camera_points, stereo_jacobians
from .gtsam_support import require_gtsam

__all__ = ["StereoISAM2", "track_pose", "HUBER_K", "ORIGIN_SIGMA", "MOTION_SIGMAS", "RELINEARIZE_THRESHOLD",
           "TRACK_ITERATIONS"]

#: Huber threshold in whitened units: 1.345 sigma gives 95% efficiency at Gaussian noise.
HUBER_K = 1.345
#: Prior standard deviation of frame 0's pose (rad, m): it only fixes the gauge.
ORIGIN_SIGMA = 1e-3
#: Gate of the tracking step (pixels): an observation of a known landmark farther than this from
#: its prediction at the tracked pose is an outlier; 10 px is 10 sigma, beyond any noise here.
GATE_PX = 10.0
#: Gauss-Newton steps of :func:`track_pose` (it converges to 1e-9 rad in 3-5 from a constant-velocity guess).
TRACK_ITERATIONS = 8
#: iSAM2 relinearizes a variable whose update exceeds this (rad, m): 1e-3 rad is 0.7 px at fx = 719.
RELINEARIZE_THRESHOLD = 1e-3
#: Constant-velocity motion model per frame, ``[rotation (rad) x 3, translation (m) x 3]``: a car
#: at 10 Hz changes its per-frame rotation by well under 0.05 rad and its per-frame displacement
#: by well under 0.5 m (5 m/s^2 of braking changes it by 0.05 m), so the model is weak beside
#: the stereo observations and only decides what they leave undetermined.
MOTION_SIGMAS = np.array([0.05, 0.05, 0.05, 0.5, 0.5, 0.5])


def _expmap(xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``exp([omega, nu])`` of SE(3) as ``(R, t)`` (closed form, GTSAM's ``Pose3.Expmap``)."""
    w, v = xi[:3], xi[3:]
    th = float(np.linalg.norm(w))
    W = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    if th < 1e-10:
        return np.eye(3) + W, v + 0.5 * W @ v
    a, b = np.sin(th) / th, (1 - np.cos(th)) / th**2
    V = np.eye(3) + b * W + (1 - a) / th**2 * W @ W
    return np.eye(3) + a * W + b * W @ W, V @ v


def track_pose(R: np.ndarray, t: np.ndarray, points: np.ndarray, uv: np.ndarray, calibration,
               sigma: float = 1.0, prior: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
               iterations: int = TRACK_ITERATIONS) -> tuple[np.ndarray, np.ndarray]:
    """Refine a pose against known points by Gauss-Newton on the pose alone (Huber-weighted).

    Parameters
    ----------
    R, t : (3, 3), (3,) float arrays
        The initial pose.
    points : (n, 3) float array
        World points, taken as known; ``uv`` (n, 3) their observed ``uL, uR, v``.
    prior : (R0, t0, information (6, 6)), optional
        A Gaussian prior on the pose (the motion model), in the tangent at ``(R0, t0)`` to first order.

    Returns
    -------
    (R, t) : the refined pose.
    """
    for _ in range(iterations):
        q = camera_points(R, t, points)
        front = q[:, 2] > 0
        F, _ = stereo_jacobians(R, t, points[front], calibration)
        r = (calibration.project(q[front]) - uv[front]) / sigma
        norm = np.linalg.norm(r, axis=1)
        w = np.minimum(1.0, HUBER_K / np.maximum(norm, 1e-12))  # Huber weight of each observation
        Fw = F * (w[:, None, None] / sigma)
        H = np.einsum("nai,naj->ij", Fw, F / sigma)
        b = np.einsum("nai,na->i", Fw, r)
        if prior is not None:
            R0, t0, info = prior
            e = np.concatenate([_log_rotation(R0.T @ R), R0.T @ (t - t0)])
            H, b = H + info, b + info @ e
        xi = -np.linalg.solve(H + 1e-9 * np.trace(H) / 6 * np.eye(6), b)
        dR, dt = _expmap(xi)
        R, t = R @ dR, t + R @ dt
        if np.linalg.norm(xi) < 1e-10:
            break
    return R, t


def _log_rotation(R: np.ndarray) -> np.ndarray:
    c = np.clip((np.trace(R) - 1) / 2, -1.0, 1.0)
    th = np.arccos(c)
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / 2
    return v if th < 1e-8 else v * th / np.sin(th)


class StereoISAM2:
    """Incremental smoothing (iSAM2) of the stream's poses and the kept landmarks.

    A :class:`~netfeat.estimation.stream.StreamEstimator`: :meth:`add_frame` takes the frame's
    index and its inputs, :meth:`pose` the causal estimate of a frame, :meth:`trajectory` the
    final one; :meth:`estimate` is the current estimate of a frame (what the planner reads).
    Frames are added in increasing order and may skip indices (a frame without observations).

    Parameters
    ----------
    calibration : netfeat.models.stereo.StereoCalibration
        The stereo rig.
    sigma : float
        Pixel noise of each of ``uL, uR, v``.

    Attributes
    ----------
    frames : int
        Frames added so far.
    landmarks : int
        Landmarks in the graph.
    failed : bool
        True once an update failed: :meth:`add_frame` then raised :class:`~netfeat.errors.EstimatorError`
        (one line) instead of GTSAM's exception.
    factors, gated : int
        Factors added, and observations left out by the gate (:data:`GATE_PX`).
    """

    OPTIONS = {"sigma": "pixel noise of each of uL, uR, v (default 1)"}

    def __init__(self, calibration, sigma: float = 1.0):
        gtsam = require_gtsam("The stereo estimator (netfeat stereo)")
        self._g = gtsam
        self.calibration, self.sigma = calibration, float(sigma)
        c = calibration
        self.K = gtsam.Cal3_S2Stereo(c.fx, c.fy, c.skew, c.cx, c.cy, c.baseline)
        huber = gtsam.noiseModel.mEstimator.Huber.Create(HUBER_K)
        self.noise = gtsam.noiseModel.Robust.Create(huber, gtsam.noiseModel.Isotropic.Sigma(3, float(sigma)))
        self.motion_noise = gtsam.noiseModel.Diagonal.Sigmas(MOTION_SIGMAS)
        params = gtsam.ISAM2Params()
        params.relinearizeSkip = 1  # relinearize at every update: the stream moves a metre a frame
        # GTSAM's default threshold 0.1 leaves rotation errors up to 0.1 rad (70 px at fx = 719)
        # linearized where they were; RELINEARIZE_THRESHOLD is a fraction of a pixel's angle.
        params.setRelinearizeThreshold(RELINEARIZE_THRESHOLD)
        self.isam = self._solver(params)
        self._landmarks: set[int] = set()
        self.frame_ids: list[int] = []  # the frames added, increasing
        self._causal: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.factors = 0
        self.gated = 0  # observations left out by the gate
        self.failed = False
        self.last: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def _solver(self, params):
        """The incremental solver behind :meth:`add_frame` (iSAM2; a subclass may put another behind the same calls)."""
        return self._g.ISAM2(params)

    def _admit(self, k: int, landmark: np.ndarray, frame_of: np.ndarray) -> np.ndarray:
        """Which gated observations enter the graph at frame ``k`` (all of them here), (n,) bool."""
        return np.ones(len(landmark), dtype=bool)

    def _landmark_key(self, lid: int) -> int:
        """GTSAM key of landmark ``lid``."""
        return self._g.symbol("l", lid)

    def _update(self, k: int, graph, values) -> None:
        """Hand frame ``k``'s new factors and values to the solver."""
        self.isam.update(graph, values)

    @property
    def frames(self) -> int:
        """Frames added so far."""
        return len(self.frame_ids)

    @property
    def landmarks(self) -> int:
        """Landmarks in the graph."""
        return len(self._landmarks)

    def holds(self, k: int) -> bool:
        """Whether frame ``k`` was added.

        Parameters
        ----------
        k : int
            A frame index.

        Returns
        -------
        bool
            True when :meth:`add_frame` was given frame ``k``.
        """
        return k in self._causal

    def _pose(self, R: np.ndarray, t: np.ndarray):
        # Rot3(matrix) keeps a matrix as it is: products of rotations drift off SO(3) in rounding,
        # and a non-orthonormal "rotation" compounds through the motion model (it diverged here).
        return self._g.Pose3(self._g.Rot3.ClosestTo(np.asarray(R, float)), np.asarray(t, float))

    def _tracked(self, k, R_guess, t_guess, motion, landmark, uv, frame):
        """The pose guess refined by :func:`track_pose`, and which observations pass the gate.

        Tracking uses the kept landmarks seen in both the new frame and the last one added: each
        one's own stereo point in the last frame, placed with that frame's current estimate.
        Those whose residual at the tracked pose exceeds :data:`GATE_PX` are outliers (the
        track disagrees with itself) and are left out of the graph.
        """
        keep = np.ones(len(landmark), dtype=bool)
        prev = self.frame_ids[-1] if self.frame_ids else None
        if motion is None or prev is None or prev not in self.last:
            return (R_guess, t_guess), keep
        last = self.last[prev]
        now = np.flatnonzero(frame == k)
        both = now[np.isin(landmark[now], last[0])]
        if len(both) < 3:
            return (R_guess, t_guess), keep
        Rl, tl = self.estimate(prev)
        q = last[1][np.searchsorted(last[0], landmark[both])]
        pts = q @ Rl.T + tl
        info = np.diag(1.0 / MOTION_SIGMAS**2)
        R, t = track_pose(R_guess, t_guess, pts, uv[both], self.calibration, self.sigma, (R_guess, t_guess, info))
        res = np.linalg.norm(self.calibration.project(camera_points(R, t, pts)) - uv[both], axis=1)
        keep[both[~(res <= GATE_PX)]] = False
        return (R, t), keep

    def add_frame(self, frame: int, R_guess: np.ndarray, t_guess: np.ndarray,
                  motion: tuple[np.ndarray, np.ndarray] | None, landmark: np.ndarray, uv: np.ndarray,
                  point: np.ndarray, obs_frame: np.ndarray) -> None:
        """Add frame ``frame`` and the kept observations (in it and in earlier frames), then update iSAM2.

        Parameters
        ----------
        frame : int
            The new frame's index, larger than every frame added before (indices may be skipped).
        R_guess, t_guess : (3, 3), (3,) float arrays
            The predicted pose of the new frame (constant velocity); refined by tracking.
        motion : (R, t) or None
            The predicted relative motion from the last frame added (None for the first frame,
            which fixes the world); over a gap of ``g`` frames its standard deviations are ``g``
            times :data:`MOTION_SIGMAS`.
        landmark : (n,) int array
            Landmark ids of the kept observations.
        uv, point : (n, 3) float arrays
            Their ``uL, uR, v`` and their own stereo triangulation in the camera frame.
        obs_frame : (n,) int array
            Frame of each observation: ``frame`` or a frame added before; a new landmark must
            have an observation in the new frame (it is initialised from that one).
        """
        k = int(frame)
        if self.frame_ids and k <= self.frame_ids[-1]:
            raise InputError(f"Frame {k} added after frame {self.frame_ids[-1]}: frames must be added in increasing order.")
        if (motion is None) != (not self.frame_ids):
            raise InputError("The first frame added takes motion=None (it fixes the world); every later one a motion.")
        g = self._g
        landmark, frame_of = np.asarray(landmark, dtype=np.int64), np.asarray(obs_frame, dtype=np.int64)
        X = g.symbol("x", k)
        graph, values = g.NonlinearFactorGraph(), g.Values()
        guess, keep = self._tracked(k, R_guess, t_guess, motion, landmark, uv, frame_of)
        pose = self._pose(*guess)
        self.gated += int(np.count_nonzero(~keep))
        keep[keep] = self._admit(k, landmark[keep], frame_of[keep])
        landmark, uv, point, frame_of = landmark[keep], uv[keep], point[keep], frame_of[keep]
        now = np.flatnonzero(frame_of == k)
        order = now[np.argsort(landmark[now])]
        self.last = {k: (landmark[order], point[order])}  # this frame's kept points, for the next tracking
        values.insert(X, pose)
        if motion is None:
            graph.add(g.PriorFactorPose3(X, pose, g.noiseModel.Isotropic.Sigma(6, ORIGIN_SIGMA)))
        else:
            gap = k - self.frame_ids[-1]  # frames skipped in between: the velocity may drift gap times as far
            noise = self.motion_noise if gap == 1 else self._g.noiseModel.Diagonal.Sigmas(MOTION_SIGMAS * gap)
            graph.add(g.BetweenFactorPose3(g.symbol("x", self.frame_ids[-1]), X, self._pose(*motion), noise))
        for lid, z, q, f in zip(landmark.tolist(), uv, point, frame_of.tolist()):
            Lk = self._landmark_key(lid)
            if f == k and lid not in self._landmarks:
                self._landmarks.add(lid)
                values.insert(Lk, pose.transformFrom(np.asarray(q, float)))
            graph.add(g.GenericStereoFactor3D(g.StereoPoint2(*map(float, z)), self.noise, g.symbol("x", f), Lk, self.K))
        self.factors += graph.size()
        try:
            self._update(k, graph, values)
        except RuntimeError as exc:  # GTSAM's IndeterminateSystemException and kin
            self.failed = True
            raise EstimatorError(f"GTSAM iSAM2 failed at frame {k} ({str(exc).splitlines()[0][:160]}); the calibration "
                                 "or the observations are inconsistent.") from None
        self.frame_ids.append(k)
        self._causal[k] = self.estimate(k)

    def estimate(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The current estimate of frame ``k``'s pose, ``(R (3, 3), t (3,))`` (it changes as frames are added).

        Parameters
        ----------
        k : int
            A frame added before.

        Returns
        -------
        R : (3, 3) float array
            The camera's rotation in the world (frame 0's camera frame).
        t : (3,) float array
            The camera's position in the world.
        """
        p = self.isam.calculateEstimatePose3(self._g.symbol("x", k))
        return p.rotation().matrix(), np.asarray(p.translation())

    def pose(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Frame ``k``'s pose as estimated right after frame ``k`` was added (causal): ``(R (3, 3), t (3,))``.

        Parameters
        ----------
        k : int
            A frame added before.

        Returns
        -------
        R : (3, 3) float array
            The camera's rotation in the world (frame 0's camera frame).
        t : (3,) float array
            The camera's position in the world.

        Raises
        ------
        InputError
            When frame ``k`` was not added.
        """
        try:
            return self._causal[k]
        except KeyError:
            raise InputError(f"Frame {k} was not added to the estimator.") from None

    def trajectory(self) -> tuple[np.ndarray, np.ndarray]:
        """Every added frame's pose after one more iSAM2 iteration: ``(R (K, 3, 3), t (K, 3))``, in frame order.

        Returns
        -------
        R : (K, 3, 3) float array
            The ``K`` added frames' camera rotations in the world, in the order they were added.
        t : (K, 3) float array
            Their camera positions.
        """
        self.isam.update()
        est = self.isam.calculateEstimate()
        poses = [est.atPose3(self._g.symbol("x", k)) for k in self.frame_ids]
        return (np.stack([p.rotation().matrix() for p in poses]),
                np.stack([np.asarray(p.translation()) for p in poses]))

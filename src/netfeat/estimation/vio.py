"""A monocular visual-inertial smoother on GTSAM: :class:`VisualInertialISAM2`.

The graph (GTSAM's ``ImuFactorISAM2`` example with monocular landmarks):

* a state per keyframe ``k``: pose ``X(k)`` (``Pose3``, body in world), velocity ``V(k)``, IMU bias
  ``B(k)``; consecutive keyframes are joined by one ``CombinedImuFactor`` (the IMU preintegrated
  between them, EuRoC's noise densities times :attr:`VIOSettings.imu_noise_scale`, bias random walk
  inside the factor);
* each accepted observation is a ``GenericProjectionFactorCal3_S2`` with ``Cal3_S2(1, 1, 0, 0, 0)``
  (the coordinates are normalized) and the camera-IMU extrinsic as ``body_P_sensor``, under a Huber
  loss (:attr:`VIOSettings.huber`);
* a landmark enters the graph when its observations at keyframes see it with
  :attr:`VIOSettings.min_parallax_deg` of parallax: it is triangulated from them at the estimated
  poses (linear least squares on the rays), and refused -- the whole track, for good -- when a ray
  sees it behind the camera or off by more than :attr:`VIOSettings.gate_px`; each later observation
  of a landmark in the graph is gated on its reprojection at the IMU-predicted pose (the same gate),
  and a track that fails it is dropped (no more of its observations);
* solved by iSAM2 after every keyframe.

No ground truth is read (a test checks it).  The start is static (EuRoC V1_01 stands still for
4.9 s): the first :attr:`VIOSettings.init_s` seconds of IMU give gravity's direction in the body
frame (roll and pitch) and the gyro bias; the velocity starts at zero; position and yaw are the
gauge (fixed by the first pose's prior, removed by alignment when scoring).  While the caller says
that the image is still (its tracker's flow), a zero-velocity prior holds each keyframe.

A GTSAM failure (an indeterminate system, a cheirality exception) ends the estimate: ``failed``
is set, the failing frame and the message are kept, and later frames are propagated by the IMU
alone, so that the caller counts the run as failed instead of seeing a traceback.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ConfigError
from .gtsam_support import require_gtsam
from .inertial import GRAVITY, exp_so3, gravity_rotation, triangulate_rays

__all__ = ["VIOSettings", "VisualInertialISAM2"]

@dataclass(frozen=True)
class VIOSettings:
    """The estimator's settings, fixed once on "all features" (docs/vio.md says how) for every method.

    Attributes
    ----------
    pixel_sigma : float
        Observation noise (normalized units; 1/458 is one pixel of EuRoC's cam0).
    huber : float
        Huber threshold in standard deviations.
    gate_px : float
        Reprojection gate (pixels, converted with :attr:`focal`) for triangulation and new observations.
    focal : float
        EuRoC cam0's focal length (pixels), to state the gate in pixels.
    min_parallax_deg : float
        Angle between a track's first and last rays (rotation removed) before it is triangulated.
    init_s : float
        Seconds of the static start used for gravity and the gyro bias.
    still_sigma : float
        Standard deviation (m/s) of the zero-velocity prior while the image is still.
    imu_noise_scale : float
        Multiplier of the IMU's white-noise densities (the rotors' vibration is not in the datasheet).
    bias_walk_scale : float
        Multiplier of the bias random-walk densities.
    prior_rotation_sigma, prior_position_sigma, prior_velocity_sigma : float
        The first state's prior (rad, m, m/s): roll and pitch from the static accelerometer; position
        and yaw are the gauge.
    prior_gyro_bias_sigma, prior_accel_bias_sigma : float
        The first bias's prior (rad/s, m/s^2) around the static gyro mean and zero.
    relinearize_threshold : float
        iSAM2's relinearization threshold.
    relinearize_skip : int
        iSAM2 checks for relinearization every this many updates.
    keyframe_every : int
        A keyframe every this many frames from the first; the others are IMU predictions, and their
        observations are not used.
    """

    pixel_sigma: float = 0.0042  # sqrt of the CSV's eqf.measurement_noise_variance_norm (1.7756e-5), about 1.9 px
    huber: float = 1.5
    gate_px: float = 12.0
    focal: float = 458.654
    min_parallax_deg: float = 3.0
    init_s: float = 1.0
    still_sigma: float = 0.01
    imu_noise_scale: float = 5.0
    bias_walk_scale: float = 5.0
    prior_rotation_sigma: float = 0.02
    prior_position_sigma: float = 1e-3
    prior_velocity_sigma: float = 0.01
    prior_gyro_bias_sigma: float = 0.01
    prior_accel_bias_sigma: float = 0.1
    relinearize_threshold: float = 0.05
    relinearize_skip: int = 10
    keyframe_every: int = 2

    def __post_init__(self):
        for name in self.__dataclass_fields__:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0):
                raise ConfigError(f"VIO setting '{name}' must be a positive finite number; got {v!r}.")


@dataclass
class _Track:
    frames: list[int] = field(default_factory=list)  # frames of the observations received, in arrival order
    uv: list[np.ndarray] = field(default_factory=list)
    pending: int = 0  # observations received since the track was last looked at (the last ``pending``)
    state: str = "new"  # "new", "mapped", "dropped"


class VisualInertialISAM2:
    """Monocular visual-inertial iSAM2 over a stream's IMU (see the module docstring).

    Parameters
    ----------
    frame_time : (K,) float array
        Frame stamps (s); each one is an IMU stamp.
    imu_time : (n,) float array
    gyro, accel : (n, 3) float arrays
        The IMU in the body frame.
    body_R_camera, body_t_camera : (3, 3), (3,) float arrays
        The camera's pose in the body frame.
    noise : dict
        ``gyro, accel, gyro_walk, accel_walk`` densities (:data:`netfeat.datasets.EUROC_NOISE`).
    settings : VIOSettings, optional

    Notes
    -----
    Implements :class:`netfeat.estimation.stream.StreamEstimator`: :meth:`add_frame` takes the frame,
    its observations (and the earlier ones of newly chosen tracks) and whether the image is still.
    """

    def __init__(self, frame_time, imu_time, gyro, accel, body_R_camera, body_t_camera, noise: dict,
                 settings: VIOSettings | None = None):
        g = self._g = require_gtsam("The visual-inertial estimator (netfeat vio)")
        self.s = settings or VIOSettings()
        self.frame_time, self.imu_time = np.asarray(frame_time, float), np.asarray(imu_time, float)
        self.gyro, self.accel = np.asarray(gyro, float), np.asarray(accel, float)
        self.frame_imu = np.searchsorted(self.imu_time, self.frame_time - 1e-6)  # IMU row of each frame
        self.init_frame = int(np.searchsorted(self.frame_time, self.frame_time[0] + self.s.init_s - 1e-9))
        self.body_P_camera = g.Pose3(g.Rot3(np.asarray(body_R_camera, float)), np.asarray(body_t_camera, float))
        self.Rbc, self.tbc = np.asarray(body_R_camera, float), np.asarray(body_t_camera, float)
        self.K = g.Cal3_S2(1.0, 1.0, 0.0, 0.0, 0.0)
        sig = self.s.pixel_sigma
        self.noise_px = g.noiseModel.Robust.Create(g.noiseModel.mEstimator.Huber.Create(self.s.huber),
                                                   g.noiseModel.Isotropic.Sigma(2, sig))
        self.gate = self.s.gate_px / self.s.focal
        self.params = self._imu_params(noise)
        p = g.ISAM2Params()
        p.setRelinearizeThreshold(self.s.relinearize_threshold)
        p.relinearizeSkip = int(self.s.relinearize_skip)
        self.isam = self._solver(p)
        self.tracks: dict[int, _Track] = {}
        self.added = 0  # frames added
        self.failed, self.failure = False, ""
        self._R: list[np.ndarray] = []  # causal pose of every frame added
        self._t: list[np.ndarray] = []
        self._state: tuple[Any, Any] | None = None  # (NavState, bias) of the last keyframe
        self._state_frame = -1
        self.landmarks = 0  # landmarks ever put in the graph
        self.dropped = 0  # tracks refused by the gate

    def _solver(self, params):
        """The incremental solver (iSAM2; a subclass may put another behind the same calls)."""
        return self._g.ISAM2(params)

    def _update(self, frame: int, graph, values) -> None:
        """Hand keyframe ``frame``'s new factors and values to the solver."""
        self.isam.update(graph, values)

    def _keyframe_state(self, est, k0: int):
        """``(NavState, bias)`` of keyframe ``k0`` in the final estimate ``est`` (a ``gtsam.Values``)."""
        g = self._g
        X, V, B = g.symbol_shorthand.X, g.symbol_shorthand.V, g.symbol_shorthand.B
        return g.NavState(est.atPose3(X(k0)), est.atVector(V(k0))), est.atConstantBias(B(k0))

    def _imu_params(self, noise: dict):
        g, s = self._g, self.s
        p = g.PreintegrationCombinedParams.MakeSharedU(GRAVITY)
        I3 = np.eye(3)
        # GTSAM takes continuous-time covariances: the densities squared.
        p.setGyroscopeCovariance((s.imu_noise_scale * noise["gyro"]) ** 2 * I3)
        p.setAccelerometerCovariance((s.imu_noise_scale * noise["accel"]) ** 2 * I3)
        p.setBiasOmegaCovariance((s.bias_walk_scale * noise["gyro_walk"]) ** 2 * I3)
        p.setBiasAccCovariance((s.bias_walk_scale * noise["accel_walk"]) ** 2 * I3)
        p.setIntegrationCovariance(1e-8 * I3)  # position from velocity: exact up to rounding
        return p

    # -- the stream protocol ------------------------------------------------------------------------
    def add_frame(self, frame: int, landmark=(), uv=(), obs_frame=None, still: bool = False) -> None:
        """Add frame ``frame`` (the next one) with the observations handed to the estimator.

        Parameters
        ----------
        frame : int
            Must be ``0, 1, 2, ...`` in order.
        landmark : (n,) int array
            Track id of each observation.
        uv : (n, 2) float array
            Normalized image coordinates.
        obs_frame : (n,) int array, optional
            The frame of each observation (default ``frame``): earlier frames are the backlog of
            tracks chosen now (a tracker keeps them).
        still : bool
            The image does not move (the tracker's flow): a zero-velocity prior holds this frame.
        """
        if frame != self.added:
            raise ConfigError(f"frames must be added in order: expected frame {self.added}, got {frame}.")
        lm = np.asarray(landmark, dtype=np.int64).reshape(-1)
        z = np.asarray(uv, dtype=float).reshape(-1, 2)
        of = np.full(len(lm), frame, np.int64) if obs_frame is None else np.asarray(obs_frame, np.int64)
        for j, f, m in zip(lm.tolist(), of.tolist(), z):
            if self.is_keyframe(f):
                tr = self.tracks.setdefault(j, _Track())
                if f not in tr.frames:
                    tr.frames.append(f)
                    tr.uv.append(m)
                    tr.pending += 1
        self.added += 1
        if frame < self.init_frame:
            self._R.append(np.eye(3))
            self._t.append(np.zeros(3))
            return
        if frame == self.init_frame:
            self._initialize(frame)
        elif self.failed or not self.is_keyframe(frame):
            self._propagate_only(frame)
            return
        else:
            try:
                self._keyframe(frame, lm, still)
            except RuntimeError as exc:
                self.failed, self.failure = True, f"frame {frame}: {type(exc).__name__}: {' '.join(str(exc).split())[:200]}"
                self._propagate_only(frame)
                return
        self._record(frame)

    def is_keyframe(self, f: int) -> bool:
        """Whether frame ``f`` is a keyframe: every :attr:`VIOSettings.keyframe_every`-th from the first."""
        return f >= self.init_frame and (f - self.init_frame) % int(self.s.keyframe_every) == 0

    def pose(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """``(R (3, 3), t (3,))`` of frame ``k`` (body in world) as estimated right after frame ``k`` was added."""
        return self._R[k], self._t[k]

    @property
    def frames(self) -> int:
        return self.added

    def trajectory(self) -> tuple[np.ndarray, np.ndarray]:
        """The final estimate of every frame added: ``(R (K, 3, 3), t (K, 3))``.

        Frames before the first keyframe get its pose (the start is static); after a failure, the
        causal poses.
        """
        R, t = np.array(self._R), np.array(self._t)
        if self.failed or self.added <= self.init_frame:
            return R, t
        est = self.isam.calculateEstimate()
        for k in range(self.init_frame, self.added):
            k0 = k - (k - self.init_frame) % int(self.s.keyframe_every)  # the keyframe at or before k
            nav, bias = self._keyframe_state(est, k0)
            P = nav.pose() if k == k0 else self._preintegrate(k0, k, bias).predict(nav, bias).pose()
            R[k], t[k] = P.rotation().matrix(), P.translation()
        R[:self.init_frame], t[:self.init_frame] = R[self.init_frame], t[self.init_frame]
        return R, t

    # -- what a planner may ask (the robot's own knowledge) ------------------------------------------
    def point(self, j: int) -> np.ndarray | None:
        """The current estimate of landmark ``j`` (3,), or None when it is not in the graph."""
        tr = self.tracks.get(j)
        return self._point(j) if tr is not None and tr.state == "mapped" and not self.failed else None

    def predict(self, frames) -> tuple[np.ndarray, np.ndarray]:
        """Body poses of later ``frames`` (increasing, after the last one added) predicted by integrating
        the IMU from the last keyframe's estimate (the robot's commanded motion): ``(R (n,3,3), t (n,3))``.

        Before the first keyframe the start is static: every pose is the identity at the origin.
        """
        frames = [int(f) for f in frames]
        R, t = np.empty((len(frames), 3, 3)), np.empty((len(frames), 3))
        if self._state is None:
            R[:], t[:] = np.eye(3), 0.0
            return R, t
        nav, bias = self._state  # type: ignore[misc]
        i0 = int(self.frame_imu[self._state_frame])
        stops = self.frame_imu[np.minimum(frames, len(self.frame_imu) - 1)]
        i1 = int(stops.max()) if len(frames) else i0
        dt = np.diff(self.imu_time[i0:i1 + 1])
        w = (self.gyro[i0:i1] - bias.gyroscope()) * dt[:, None]  # rotation vectors of each sample
        a = self.accel[i0:i1] - bias.accelerometer()
        dR = exp_so3(w)
        Rk = np.empty((len(dt) + 1, 3, 3))
        Rk[0] = nav.pose().rotation().matrix()
        for i in range(len(dt)):
            Rk[i + 1] = Rk[i] @ dR[i]
        acc = np.einsum("nab,nb->na", Rk[:-1], a) + np.array([0.0, 0.0, -GRAVITY])  # world acceleration
        v = np.concatenate([[nav.velocity()], nav.velocity() + np.cumsum(acc * dt[:, None], axis=0)])
        p = np.concatenate([[nav.pose().translation()],
                            nav.pose().translation() + np.cumsum(v[:-1] * dt[:, None] + 0.5 * acc * dt[:, None] ** 2, axis=0)])
        idx = stops - i0
        return Rk[idx], p[idx]

    # -- internals ----------------------------------------------------------------------------------
    def _preintegrate(self, k0: int, k1: int, bias):
        """The IMU between frames ``k0`` and ``k1``, preintegrated at ``bias``."""
        pim = self._g.PreintegratedCombinedMeasurements(self.params, bias)
        T, W, A = self.imu_time, self.gyro, self.accel
        for i in range(self.frame_imu[k0], self.frame_imu[k1]):
            pim.integrateMeasurement(A[i], W[i], T[i + 1] - T[i])
        return pim

    def _initialize(self, frame: int) -> None:
        """First keyframe from the static start's IMU: roll and pitch from gravity, gyro bias, zero velocity."""
        g, s = self._g, self.s
        X, V, B = g.symbol_shorthand.X, g.symbol_shorthand.V, g.symbol_shorthand.B
        stop = self.frame_imu[frame] + 1  # IMU rows up to this frame's time (causal)
        R0 = gravity_rotation(self.accel[:stop].mean(axis=0))
        bias = g.imuBias.ConstantBias(np.zeros(3), self.gyro[:stop].mean(axis=0))
        pose = g.Pose3(g.Rot3(R0), np.zeros(3))
        graph, values = g.NonlinearFactorGraph(), g.Values()
        ps = np.r_[np.full(3, s.prior_rotation_sigma), np.full(3, s.prior_position_sigma)]
        graph.add(g.PriorFactorPose3(X(frame), pose, g.noiseModel.Diagonal.Sigmas(ps)))
        graph.add(g.PriorFactorVector(V(frame), np.zeros(3), g.noiseModel.Isotropic.Sigma(3, s.prior_velocity_sigma)))
        bs = np.r_[np.full(3, s.prior_accel_bias_sigma), np.full(3, s.prior_gyro_bias_sigma)]
        graph.add(g.PriorFactorConstantBias(B(frame), bias, g.noiseModel.Diagonal.Sigmas(bs)))
        values.insert(X(frame), pose)
        values.insert(V(frame), np.zeros(3))
        values.insert(B(frame), bias)
        self._update(frame, graph, values)
        for k in range(frame):  # the frames before: the static start, at the first pose
            self._R[k], self._t[k] = R0.copy(), np.zeros(3)

    def _keyframe(self, frame: int, lm: np.ndarray, still: bool) -> None:
        g = self._g
        X, V, B = g.symbol_shorthand.X, g.symbol_shorthand.V, g.symbol_shorthand.B
        nav, bias = self._state  # type: ignore[misc]
        k0 = self._state_frame  # the previous keyframe
        pim = self._preintegrate(k0, frame, bias)
        pred = pim.predict(nav, bias)
        graph, values = g.NonlinearFactorGraph(), g.Values()
        graph.add(g.CombinedImuFactor(X(k0), V(k0), X(frame), V(frame), B(k0), B(frame), pim))
        values.insert(X(frame), pred.pose())
        values.insert(V(frame), pred.velocity())
        values.insert(B(frame), bias)
        if still:
            graph.add(g.PriorFactorVector(V(frame), np.zeros(3), g.noiseModel.Isotropic.Sigma(3, self.s.still_sigma)))
        poses = {frame: (pred.pose().rotation().matrix(), pred.pose().translation())}
        for j in np.unique(lm).tolist():
            tr = self.tracks.get(j)
            if tr is not None and tr.pending:
                self._landmark(j, tr, graph, values, poses)
        self._update(frame, graph, values)

    def _pose_of(self, f: int, poses: dict) -> tuple[np.ndarray, np.ndarray]:
        """The current estimate of frame ``f``'s body pose (cached in ``poses`` for this keyframe)."""
        if f not in poses:
            P = self.isam.calculateEstimatePose3(self._g.symbol_shorthand.X(f))
            poses[f] = (P.rotation().matrix(), P.translation())
        return poses[f]

    def _residuals(self, y: np.ndarray, frames: list[int], uv: np.ndarray, poses: dict) -> np.ndarray:
        """Reprojection error (normalized units) of point ``y`` in each frame; inf behind the camera."""
        out = np.empty(len(frames))
        for i, f in enumerate(frames):
            R, t = self._pose_of(f, poses)
            Rc, c = R @ self.Rbc, t + R @ self.tbc
            p = Rc.T @ (y - c)
            out[i] = np.hypot(p[0] / p[2] - uv[i, 0], p[1] / p[2] - uv[i, 1]) if p[2] > 0.05 else np.inf
        return out

    def _landmark(self, j: int, tr: _Track, graph, values, poses: dict) -> None:
        """Gate and add a track's pending observations; triangulate it first when it has the parallax."""
        g, L, X = self._g, self._g.symbol_shorthand.L, self._g.symbol_shorthand.X
        if tr.state == "dropped":
            tr.pending = 0
            return
        uv = np.array(tr.uv)
        if tr.state == "mapped":
            new = list(range(len(tr.frames) - tr.pending, len(tr.frames)))
            y = self._point(j)
            err = self._residuals(y, [tr.frames[i] for i in new], uv[new], poses)
            tr.pending = 0
            if np.any(err > self.gate):
                tr.state = "dropped"
                self.dropped += 1
                return
        else:
            if len(tr.frames) < 2 or self._parallax_deg(tr, poses) < self.s.min_parallax_deg:
                return
            c, b = self._rays(tr.frames, uv, poses)
            y = triangulate_rays(c, b)
            tr.pending = 0
            if np.any(self._residuals(y, tr.frames, uv, poses) > self.gate):
                tr.state = "dropped"
                self.dropped += 1
                return
            tr.state = "mapped"
            self.landmarks += 1
            values.insert(L(j), y)
            new = list(range(len(tr.frames)))
        for i in new:
            graph.add(g.GenericProjectionFactorCal3_S2(uv[i], self.noise_px, X(tr.frames[i]), L(j), self.K,
                                                        self.body_P_camera))

    def _rays(self, frames: list[int], uv: np.ndarray, poses: dict) -> tuple[np.ndarray, np.ndarray]:
        """Camera centres and unit world bearings of observations ``uv`` in ``frames``: (n, 3), (n, 3)."""
        c, b = np.empty((len(frames), 3)), np.empty((len(frames), 3))
        for i, f in enumerate(frames):
            R, t = self._pose_of(f, poses)
            Rc = R @ self.Rbc
            c[i] = t + R @ self.tbc
            b[i] = Rc @ np.array([uv[i][0], uv[i][1], 1.0])
        return c, b / np.sqrt((b * b).sum(1))[:, None]

    def _parallax_deg(self, tr: _Track, poses: dict) -> float:
        """Angle (degrees) between the first and the last ray of a track, rotation removed."""
        first = int(np.argmin(tr.frames))
        last = int(np.argmax(tr.frames))
        _, b = self._rays([tr.frames[first], tr.frames[last]], np.array([tr.uv[first], tr.uv[last]]), poses)
        return math.degrees(math.acos(min(1.0, max(-1.0, float(b[0] @ b[1])))))

    def _point(self, j: int) -> np.ndarray:
        return np.asarray(self.isam.calculateEstimatePoint3(self._g.symbol_shorthand.L(j)))

    def _record(self, frame: int) -> None:
        g = self._g
        P = self.isam.calculateEstimatePose3(g.symbol_shorthand.X(frame))
        v = self.isam.calculateEstimateVector(g.symbol_shorthand.V(frame))
        bias = self.isam.calculateEstimateConstantBias(g.symbol_shorthand.B(frame))
        self._state = (g.NavState(P, v), bias)
        self._state_frame = frame
        self._R.append(P.rotation().matrix())
        self._t.append(np.asarray(P.translation()))
        if frame == self.init_frame:
            self._R[:frame] = [P.rotation().matrix()] * frame

    def _propagate_only(self, frame: int) -> None:
        """After a failure: the IMU alone from the last good keyframe."""
        nav, bias = self._state  # type: ignore[misc]
        pred = self._preintegrate(self._state_frame, frame, bias).predict(nav, bias)
        self._R.append(pred.pose().rotation().matrix())
        self._t.append(np.asarray(pred.pose().translation()))

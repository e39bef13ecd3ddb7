"""Fixed-lag smoothers of the real streams on GTSAM's ``IncrementalFixedLagSmoother``: :class:`StereoFixedLag`
(``stereo-fixed-lag``) and :class:`VisualInertialFixedLag` (``vio-fixed-lag``, described in its own docstring).

:class:`StereoFixedLag` is :class:`~netfeat.estimation.stereo.StereoISAM2` (the same factors, noise,
tracking, gate and motion model; the same iSAM2 parameters) with a smoother that marginalizes every
variable stamped more than the lag before the newest frame, so that a frame's cost is bounded by the
window where iSAM2's grows with the whole history.

Time stamps (``FixedLagSmootherKeyTimestampMap``, through
:class:`~netfeat.estimation.fixed_lag.SmootherAsISAM2`): frame ``k``'s pose is stamped when it
enters, with ``k`` (the lag in frames, option ``lag``) or with the frame's time ``times[k]`` (the lag
in seconds, option ``lag_seconds``); a landmark is stamped anew at every frame that adds a factor on
it, so a landmark still observed stays in the window.  At frame ``k`` the keys stamped before
``stamp(k) - lag`` are marginalized: with ``lag = L`` frames the window holds the poses of frames
``k - L .. k`` and the landmarks observed in them.  Marginalizing leaves GTSAM's linear marginal
factor (a ``LinearContainerFactor``) on what remains: the usual fixed-lag approximation, linearized
where the marginalized variables were.

What the window changes for the stream:

* an observation handed for a frame that has left the window (the earlier observations of a track
  chosen late) can no longer enter the graph: it is left out (counted in ``outside``);
* a landmark that left the window (not observed for longer than the lag) and is observed again
  enters as a new variable, initialised from its observation in the new frame as any new landmark;
* the estimate of a frame that left the window is the last one it had in the window (read just
  before the update that marginalized it): :meth:`StereoFixedLag.estimate` and :meth:`StereoFixedLag.trajectory` return it.

gtsam is imported when an estimator is made (:func:`~netfeat.estimation.gtsam_support.require_gtsam`).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from .fixed_lag import SmootherAsISAM2
from .stereo import StereoISAM2
from .vio import VIOSettings, VisualInertialISAM2

__all__ = ["StereoFixedLag", "VisualInertialFixedLag", "STREAM_LAG_FRAMES", "VIO_LAG_SECONDS", "check_lag"]

#: Default lag of the stream smoothers, in frames: the window holds the newest 11 frames (1.1 s of
#: KITTI at 10 Hz).  On the shipped KITTI frames 0-153 (leverage k = 20 and 50, uniform k = 50, seed 0)
#: it kept the ATE within 1.1% of full-history iSAM2's, where lag 5 lost up to 2.0% (docs/benchmarks.md).
STREAM_LAG_FRAMES = 10


def check_lag(lag, lag_seconds, times, frames_name: str = "lag") -> tuple[float, np.ndarray | None]:
    """The lag in the unit of the stamps, and the stamps (None: frame indices); one-line InputErrors.

    ``lag`` (frames, a non-negative integer) or ``lag_seconds`` (a non-negative number, with ``times``,
    the (K,) increasing stamps of the frames in seconds): one of them, or neither (:data:`STREAM_LAG_FRAMES`).
    """
    if lag is not None and lag_seconds is not None:
        raise InputError(f"Give the lag once, as '{frames_name}' (frames) or 'lag_seconds'; got both.")
    if lag_seconds is None:
        lag = STREAM_LAG_FRAMES if lag is None else lag
        if isinstance(lag, bool) or not isinstance(lag, (int, np.integer)) or lag < 0:
            raise InputError(f"'{frames_name}' must be a non-negative integer (frames); got {lag!r}.")
        return float(lag), None
    if isinstance(lag_seconds, bool) or not isinstance(lag_seconds, (int, float, np.number)) \
            or not math.isfinite(lag_seconds) or lag_seconds < 0:
        raise InputError(f"'lag_seconds' must be a non-negative number of seconds; got {lag_seconds!r}.")
    if times is None:
        raise InputError("'lag_seconds' needs 'times', the stamp of each frame in seconds (the stream's times.txt).")
    stamps = np.asarray(times, dtype=float).reshape(-1)
    if len(stamps) == 0 or not np.all(np.isfinite(stamps)) or np.any(np.diff(stamps) <= 0):
        raise InputError("'times' must be finite stamps (seconds) that increase strictly, one a frame.")
    return float(lag_seconds), stamps


class StereoFixedLag(StereoISAM2):
    """:class:`~netfeat.estimation.stereo.StereoISAM2` on GTSAM's ``IncrementalFixedLagSmoother`` (see the module docstring).

    Parameters
    ----------
    calibration : netfeat.models.stereo.StereoCalibration
    sigma : float
        Pixel noise of each of ``uL, uR, v``.
    lag : int, optional
        The lag in frames (default :data:`STREAM_LAG_FRAMES`): the window holds frames ``k - lag .. k``.
    lag_seconds : float, optional
        The lag in seconds instead (with ``times``).
    times : (K,) float array, optional
        Stamp of each frame (seconds), indexed by frame; needed by ``lag_seconds``.

    Attributes
    ----------
    outside : int
        Observations left out because their frame had left the window.
    reentered : int
        Landmarks that left the window and entered it again as new variables.
    """

    OPTIONS = {"sigma": "pixel noise of each of uL, uR, v (default 1)",
               "lag": f"the lag in frames: the window holds the newest lag + 1 frames (default {STREAM_LAG_FRAMES})",
               "lag_seconds": "the lag in seconds instead of frames (needs times)",
               "times": "(K,) stamp of each frame in seconds (the stream's times.txt), for lag_seconds"}

    def __init__(self, calibration, sigma: float = 1.0, lag: int | None = None, lag_seconds: float | None = None,
                 times=None):
        self.lag, self._stamps = check_lag(lag, lag_seconds, times)
        self._final: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # frame -> its estimate when it left the window
        self._keys: dict[int, int] = {}  # landmark id -> its current GTSAM key
        self._next_key = 0
        self._oldest = 0  # position in frame_ids of the oldest frame still in the window
        self.outside = 0
        self.reentered = 0
        super().__init__(calibration, sigma)

    def stamp(self, k: int) -> float:
        """Frame ``k``'s time stamp: ``k``, or ``times[k]`` with ``lag_seconds``."""
        if self._stamps is None:
            return float(k)
        if not 0 <= k < len(self._stamps):
            raise InputError(f"Frame {k} has no stamp: 'times' holds {len(self._stamps)} frames.")
        return float(self._stamps[k])

    def _solver(self, params):
        return SmootherAsISAM2(self._g, self.lag, params)

    def _landmark_key(self, lid: int) -> int:
        key = self._keys.get(lid)
        if key is None:  # one key per entry into the window: a landmark that left it and returns gets a new one
            key = self._keys[lid] = self._g.symbol("l", self._next_key)
            self._next_key += 1
        return key

    def _admit(self, k: int, landmark: np.ndarray, frame_of: np.ndarray) -> np.ndarray:
        """Observations of frames still in the window; a landmark that left it re-enters (observed at ``k``) or is left out."""
        alive = self.isam.alive()
        x_alive = {f for f in set(frame_of.tolist()) if f == k or self._g.symbol("x", f) in alive}
        keep = np.fromiter((f in x_alive for f in frame_of.tolist()), dtype=bool, count=len(frame_of))
        seen_now = set(landmark[frame_of == k].tolist())
        for lid in set(landmark[keep].tolist()):
            if lid in self._landmarks and self._keys[lid] not in alive:  # it left the window
                self._landmarks.discard(lid)
                del self._keys[lid]
                self.reentered += 1
            if lid not in self._landmarks and lid not in seen_now:  # a new variable needs its observation at k
                keep &= landmark != lid
        self.outside += int(np.count_nonzero(~keep))
        return keep

    def _update(self, k: int, graph, values) -> None:
        """Keep the estimates of the frames this update marginalizes, then update the smoother at ``stamp(k)``."""
        now = self.stamp(k)
        ids = self.frame_ids
        while self._oldest < len(ids) and self.stamp(ids[self._oldest]) < now - self.lag:
            f = ids[self._oldest]
            self._final[f] = super().estimate(f)  # its last estimate in the window
            self._oldest += 1
        self.isam.now = now
        self.isam.update(graph, values)

    @property
    def landmarks(self) -> int:
        """Landmarks in the window now."""
        chr_l = ord("l")
        return sum(1 for key in self.isam.alive() if self._g.Symbol(key).chr() == chr_l)

    def window_keys(self) -> set[int]:
        """The GTSAM keys in the window now."""
        return self.isam.alive()

    def window_factors(self):
        """The factors the smoother holds (a ``NonlinearFactorGraph``: the window's, with the marginal factors)."""
        return self.isam.getFactorsUnsafe()

    def estimate(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Frame ``k``'s pose now (``R (3, 3), t (3,)``): the smoother's, or its last one in the window once it left."""
        if k in self._final:
            return self._final[k]
        return super().estimate(k)

    def trajectory(self) -> tuple[np.ndarray, np.ndarray]:
        """Every added frame's pose: the window's after one more update, the rest as they left it; ``(R (K,3,3), t (K,3))``."""
        g = self._g
        self.isam.update(g.NonlinearFactorGraph(), g.Values())  # no new stamp: nothing more is marginalized
        est = self.isam.calculateBestEstimate()
        R, t = [], []
        for k in self.frame_ids:
            if k in self._final:
                Rk, tk = self._final[k]
            else:
                p = est.atPose3(g.symbol("x", k))
                Rk, tk = p.rotation().matrix(), np.asarray(p.translation())
            R.append(Rk)
            t.append(tk)
        return np.stack(R), np.stack(t)


#: Default lag of the visual-inertial smoother, in seconds (the stream's own stamps): 30 keyframes at
#: EuRoC's 10 keyframes a second.  On the shipped 30 s with every feature (seed 0, 2026-12-22) its ATE
#: was 0.0271 m against full-history iSAM2's 0.0260 (+4%), where 1 s gave 0.0406 (+56%: tracks must
#: gather their parallax inside the window) and 6 s 0.0254 at 1.3x the cost a keyframe.
VIO_LAG_SECONDS = 3.0


class VisualInertialFixedLag(VisualInertialISAM2):
    """:class:`~netfeat.estimation.vio.VisualInertialISAM2` on GTSAM's ``IncrementalFixedLagSmoother``.

    The same graph (IMU factors between keyframes, projection factors, priors) and iSAM2 parameters; every
    keyframe's pose, velocity and bias is stamped with its frame's time (``lag_seconds``, default
    :data:`VIO_LAG_SECONDS`) or its frame index (``lag``, frames), a landmark anew at every keyframe that
    adds a factor on it, and what is older than the lag is marginalized.  What the window changes: a
    track's observations at keyframes that left the window are forgotten (they can no longer enter the
    graph), so a track not yet triangulated must gather its parallax inside the window; a mapped landmark
    that left the window (not observed for longer than the lag) is mapped again from its observations in
    the window, under the same gate; a keyframe that left keeps the last estimate it had there
    (:meth:`trajectory`).

    Parameters
    ----------
    frame_time, imu_time, gyro, accel, body_R_camera, body_t_camera, noise, settings
        As :class:`~netfeat.estimation.vio.VisualInertialISAM2`.
    lag : int, optional
        The lag in frames (keyframes come every ``settings.keyframe_every`` frames).
    lag_seconds : float, optional
        The lag in seconds (default :data:`VIO_LAG_SECONDS` when neither is given).
    """

    OPTIONS = {"lag": "the lag in frames", "lag_seconds": f"the lag in seconds (default {VIO_LAG_SECONDS:g})"}

    def __init__(self, frame_time, imu_time, gyro, accel, body_R_camera, body_t_camera, noise: dict,
                 settings: VIOSettings | None = None, lag: int | None = None, lag_seconds: float | None = None):
        if lag is None and lag_seconds is None:
            lag_seconds = VIO_LAG_SECONDS
        self.lag, self._stamps = check_lag(lag, lag_seconds, frame_time if lag_seconds is not None else None)
        self._final: dict[int, tuple] = {}  # keyframe -> (NavState, bias) when it left the window
        self._keyframes: list[int] = []  # keyframes added, increasing
        self._oldest = 0
        self._alive: set[int] = set()
        self.reentered = 0
        super().__init__(frame_time, imu_time, gyro, accel, body_R_camera, body_t_camera, noise, settings)

    def stamp(self, k: int) -> float:
        """Frame ``k``'s stamp: its time (``lag_seconds``) or its index (``lag``)."""
        return float(k) if self._stamps is None else float(self._stamps[k])

    def _solver(self, params):
        return SmootherAsISAM2(self._g, self.lag, params)

    def _update(self, frame: int, graph, values) -> None:
        """Keep the state of the keyframes this update marginalizes, then update the smoother at ``stamp(frame)``."""
        g = self._g
        X, V, B = g.symbol_shorthand.X, g.symbol_shorthand.V, g.symbol_shorthand.B
        now = self.stamp(frame)
        while self._oldest < len(self._keyframes) and self.stamp(self._keyframes[self._oldest]) < now - self.lag:
            f = self._keyframes[self._oldest]
            s = self.isam.smoother
            self._final[f] = (g.NavState(s.calculateEstimatePose3(X(f)), s.calculateEstimateVector(V(f))),
                              s.calculateEstimateConstantBias(B(f)))
            self._oldest += 1
        self.isam.now = now
        self.isam.update(graph, values)
        self._keyframes.append(frame)
        self._alive = self.isam.alive()

    def _keyframe_state(self, est, k0: int):
        return self._final[k0] if k0 in self._final else super()._keyframe_state(est, k0)

    def _pose_of(self, f: int, poses: dict):
        if f not in poses and f in self._final:
            P = self._final[f][0].pose()
            poses[f] = (P.rotation().matrix(), P.translation())
        return super()._pose_of(f, poses)

    def _landmark(self, j: int, tr, graph, values, poses: dict) -> None:
        """Forget the track's observations outside the window (a mapped landmark that left is mapped anew), then
        the base class's gate and factors."""
        X, L = self._g.symbol_shorthand.X, self._g.symbol_shorthand.L
        if tr.state == "mapped" and L(j) not in self._alive:
            tr.state = "new"
            self.reentered += 1
        inside = [i for i, f in enumerate(tr.frames) if X(f) in self._alive or values.exists(X(f))]
        if len(inside) < len(tr.frames):
            tr.pending = min(tr.pending, len(inside))
            tr.frames, tr.uv = [tr.frames[i] for i in inside], [tr.uv[i] for i in inside]
        super()._landmark(j, tr, graph, values, poses)

    def point(self, j: int):
        """The current estimate of landmark ``j`` (3,), or None when it is not in the window."""
        if self._g.symbol_shorthand.L(j) not in self._alive:
            return None
        return super().point(j)

    def window_keys(self) -> set[int]:
        """The GTSAM keys in the window now."""
        return self.isam.alive()

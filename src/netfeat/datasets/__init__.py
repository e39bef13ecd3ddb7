"""Real data: readers of stereo streams and the shipped KITTI 00 frames.

:func:`load_stereo_stream` reads a folder laid out like the shipped copy (each file plain, or
compressed with a ``.xz`` or ``.gz`` suffix):

* ``stereo_factors.txt``: GTSAM's stereo factor file (:func:`read_stereo_factors`);
* ``calibration.txt``: ``fx fy skew cx cy baseline`` (:func:`read_stereo_calibration`);
* ``groundtruth_poses.txt``: KITTI poses, one frame a line (:func:`read_kitti_poses`);
* ``times.txt``: one timestamp a frame (:func:`read_times`);
* ``vo_poses_reference.txt`` (optional): GTSAM's own estimate, ``frame`` + 4x4 (:func:`read_frame_poses`).

:func:`load_kitti00` reads the copy shipped inside the package (KITTI odometry sequence 00,
frames 0-76, from GTSAM's example data; licence and notice in ``netfeat/data/kitti00/NOTICE.md``).

:func:`load_visual_inertial_stream` reads a folder holding GTSAM's EuRoC CSV
``eqvio_processed_30s.csv`` and ``groundtruth_first31s.txt`` (:mod:`netfeat.datasets.euroc`), and
:func:`load_euroc_v1_01` the copy shipped inside the package (EuRoC MAV V1_01_easy, the first 30 s;
notice in ``netfeat/data/euroc_v1_01/NOTICE.md``).
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path

import numpy as np

from ..io.trajectories import ROTATION_ATOL, read_text
from .euroc import EurocRecording, read_euroc_csv, read_euroc_groundtruth
from .readers import (
    DatasetFileError,
    StereoObservations,
    check_depths,
    read_frame_poses,
    read_kitti_poses,
    read_stereo_calibration,
    read_stereo_factors,
    read_times,
)

__all__ = [
    "DatasetFileError", "StereoObservations", "StereoStream", "load_stereo_stream", "load_kitti00",
    "read_stereo_factors", "read_stereo_calibration", "read_kitti_poses", "read_times", "read_frame_poses",
    "ROTATION_ATOL", "KITTI00_NOTICE", "KITTI_IMAGE_SIZE", "KITTI00_FRAMES",
    "VisualInertialStream", "load_visual_inertial_stream", "load_euroc_v1_01", "EUROC_NOTICE", "EurocRecording",
    "read_euroc_csv", "read_euroc_groundtruth", "EUROC_NOISE",
]

#: The notice that must travel with the shipped EuRoC files and anything derived from them.
EUROC_NOTICE = ("EuRoC MAV dataset V1_01_easy (Burri et al., IJRR 2016); features and IMU from GTSAM's example data "
                "(BSD), ground truth from the DROID-SLAM repository (BSD-3-Clause).")

#: EuRoC's ADIS16448 noise densities (EuRoC's sensor description, imu0/sensor.yaml): gyro (rad/s/sqrt(Hz)),
#: accelerometer (m/s^2/sqrt(Hz)), gyro bias random walk (rad/s^2/sqrt(Hz)), accelerometer bias random walk
#: (m/s^3/sqrt(Hz)).
EUROC_NOISE = {"gyro": 1.6968e-4, "accel": 2.0e-3, "gyro_walk": 1.9393e-5, "accel_walk": 3.0e-3}

#: A ground-truth row belongs to the frame whose time is within this (s) of its stamp (EuRoC's camera,
#: IMU and ground-truth stamps agree to one IMU sample, 5 ms; a frame is 50 ms).
TRUTH_MATCH_S = 0.005

#: KITTI odometry's rectified images are 1241 x 376 pixels (width, height); the shipped frames' columns reach
#: 1237 and rows 372.7, and their calibration file, GTSAM's, states no image size.
KITTI_IMAGE_SIZE = (1241.0, 376.0)

#: The shipped KITTI 00 copies: frames -> folder in netfeat/data.
KITTI00_FRAMES = {"0-76": "kitti00", "0-153": "kitti00_0-153"}

#: The notice that must travel with the shipped KITTI 00 files and anything derived from them.
KITTI00_NOTICE = ("KITTI odometry sequence 00 (Geiger, Lenz and Urtasun, CVPR 2012), CC BY-NC-SA 3.0; "
                  "stereo factors and calibration from GTSAM's example data (BSD).")


@dataclass(frozen=True)
class StereoStream:
    """A stereo stream with its ground truth.

    Parameters
    ----------
    observations : StereoObservations
        Every stereo observation, sorted by (frame, landmark).
    calibration : netfeat.models.stereo.StereoCalibration
        The stereo rig's calibration (with its image size when known).
    truth_rotation, truth_translation : (K, 3, 3), (K, 3) float arrays
        Ground-truth poses (left camera of frame k in the frame of frame 0).
    times : (K,) float array
        Timestamps in seconds.
    reference : tuple of (K, 3, 3), (K, 3) arrays, or None
        Another estimator's poses (GTSAM's visual odometry), when the folder has them.
    source : str
        Where the stream was read from.
    notice : str or None
        The licence notice that travels with the data and anything derived from it (a study's
        summary states it): :data:`KITTI00_NOTICE` for the shipped frames, the text of a
        ``NOTICE``, ``NOTICE.md`` or ``NOTICE.txt`` in a ``--data`` folder, else None.
    """

    observations: StereoObservations
    calibration: object
    truth_rotation: np.ndarray
    truth_translation: np.ndarray
    times: np.ndarray
    reference: tuple[np.ndarray, np.ndarray] | None
    source: str
    notice: str | None = None

    @property
    def frames(self) -> int:
        """Frames of the stream (of the ground truth and the times), observed or not."""
        return len(self.times)

    @property
    def observed_frames(self) -> np.ndarray:
        """The frames with at least one observation, increasing: those a study plans and estimates."""
        return np.unique(self.observations.frame)


def _find(folder: Path, name: str, required: bool = True, what: str = "stereo stream") -> Path | None:
    for suffix in ("", ".xz", ".gz"):
        p = folder / (name + suffix)
        if p.is_file():
            return p
    if required:
        raise DatasetFileError(f"'{folder}' has no {name} (nor {name}.xz, {name}.gz): not a {what} folder.")
    return None



def load_stereo_stream(folder: str | os.PathLike) -> StereoStream:
    """Read and cross-check a stereo stream folder (see the module docstring for its files).

    Parameters
    ----------
    folder : str or os.PathLike
        The stream's folder.

    Returns
    -------
    StereoStream
        The stream, its ground truth and its notice.

    Raises
    ------
    DatasetFileError
        A file is missing or malformed, the files disagree on the number of frames, or a frame
        has no observation.
    """
    if not isinstance(folder, (str, os.PathLike)):
        raise DatasetFileError(f"A stream folder must be a str or os.PathLike; got {type(folder).__name__}.")
    root = Path(folder)
    if not root.is_dir():
        raise DatasetFileError(f"'{root}' is not a folder (--data takes the folder holding stereo_factors.txt).")
    obs = read_stereo_factors(_find(root, "stereo_factors.txt"))  # type: ignore[arg-type]
    cal = read_stereo_calibration(_find(root, "calibration.txt"))  # type: ignore[arg-type]
    R, t = read_kitti_poses(_find(root, "groundtruth_poses.txt"))  # type: ignore[arg-type]
    times = read_times(_find(root, "times.txt"))  # type: ignore[arg-type]
    ref_path = _find(root, "vo_poses_reference.txt", required=False)
    ref = read_frame_poses(ref_path) if ref_path is not None else None
    K = len(times)
    if len(R) != K:
        raise DatasetFileError(f"'{root}': {len(R)} ground-truth poses but {K} timestamps; give one of each per frame.")
    if ref is not None and len(ref[0]) != K:
        raise DatasetFileError(f"'{root}': {len(ref[0])} reference poses but {K} frames.")
    if obs.frames > K:
        raise DatasetFileError(f"'{root}': observations in frame {obs.frames - 1}, but ground truth for {K} frames only.")
    check_depths(obs, cal, f"'{root}'")
    if len(obs) and obs.frame.min() > 0:
        raise DatasetFileError(f"'{root}': frame 0 has no stereo observation; the stream's world is frame 0's camera, "
                               "so it needs observations in frame 0 (frames after it may have none: they are skipped).")
    return StereoStream(obs, cal, R, t, times, ref, str(root), _notice(root))


def _notice(root: Path) -> str | None:
    """The text of the folder's NOTICE file (``NOTICE``, ``NOTICE.md`` or ``NOTICE.txt``), or None."""
    for name in ("NOTICE", "NOTICE.md", "NOTICE.txt"):
        if (root / name).is_file():
            return read_text(root / name, DatasetFileError).strip() or None
    return None


def load_kitti00(frames: str = "0-76") -> StereoStream:
    """The shipped KITTI odometry sequence 00: frames 0-76, or 0-153 (the first turn), read from the package, offline.

    Frames 0-153 skip 19 frames without observations (``netfeat/data/kitti00_0-153/NOTICE.md``).

    Parameters
    ----------
    frames : {"0-76", "0-153"}
        Which shipped frames.

    Returns
    -------
    StereoStream
        The stream, with :data:`KITTI00_NOTICE`.

    Raises
    ------
    DatasetFileError
        For another ``frames``.

    Examples
    --------
    >>> s = load_kitti00()
    >>> s.frames, len(s.observations), len(np.unique(s.observations.landmark))
    (77, 52544, 15638)
    >>> t = load_kitti00("0-153")
    >>> t.frames, len(t.observations), len(t.observed_frames)
    (154, 88781, 135)
    """
    from .. import data

    if frames not in KITTI00_FRAMES:
        raise DatasetFileError(f"The shipped KITTI 00 frames are {' or '.join(KITTI00_FRAMES)}; got {frames!r}.")
    name = KITTI00_FRAMES[frames]
    with resources.as_file(resources.files(data).joinpath(name)) as folder:
        stream = load_stereo_stream(folder)
    cal = replace(stream.calibration, image_size=KITTI_IMAGE_SIZE)  # type: ignore[type-var]
    return replace(stream, calibration=cal, source=f"netfeat/data/{name} (shipped)", notice=KITTI00_NOTICE)


@dataclass(frozen=True)
class VisualInertialStream:
    """A monocular visual-inertial stream with its ground-truth positions.

    Parameters
    ----------
    times : (K,) float array
        Frame stamps (s, the recording's clock).
    frame, landmark : (n_obs,) int arrays
        Observations sorted by (frame, landmark); a landmark id is a track.
    uv : (n_obs, 2) float array
        Undistorted normalized image coordinates (``x/z, y/z``: the camera model is the identity).
    imu_time : (n_imu,) float array
        IMU stamps (s, the recording's clock).
    gyro, accel : (n_imu, 3) float arrays
        The IMU in the body frame (rad/s, m/s^2).
    body_R_camera, body_t_camera : (3, 3), (3,) float arrays
        The camera's pose in the body frame (GTSAM's ``body_P_sensor``).
    noise : dict[str, float]
        IMU noise densities (:data:`EUROC_NOISE`).
    truth_frames : (n_truth,) int array
        The frames that have ground truth (EuRoC V1_01's starts at frame 21, 1.05 s in).
    truth_position : (n_truth, 3) float array
        Body positions of those frames in the Vicon frame (m).  For scoring only.
    source : str
        Where the stream was read from.
    """

    times: np.ndarray
    frame: np.ndarray
    landmark: np.ndarray
    uv: np.ndarray
    imu_time: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    body_R_camera: np.ndarray
    body_t_camera: np.ndarray
    noise: dict
    truth_frames: np.ndarray
    truth_position: np.ndarray
    source: str

    @property
    def frames(self) -> int:
        """The number of camera frames, ``len(times)``."""
        return len(self.times)


def load_visual_inertial_stream(folder: str | os.PathLike) -> VisualInertialStream:
    """Read a folder holding ``eqvio_processed_30s.csv`` and ``groundtruth_first31s.txt`` (each plain, .xz or .gz).

    Parameters
    ----------
    folder : str or os.PathLike
        The recording's folder.

    Returns
    -------
    VisualInertialStream
        The stream and its ground truth.

    Raises
    ------
    DatasetFileError
        A file is missing or malformed, or a ground-truth stamp is no frame's time.
    """
    if not isinstance(folder, (str, os.PathLike)):
        raise DatasetFileError(f"A stream folder must be a str or os.PathLike; got {type(folder).__name__}.")
    root = Path(folder)
    if not root.is_dir():
        raise DatasetFileError(f"'{root}' is not a folder (--data takes the folder holding eqvio_processed_30s.csv).")
    csv = _find(root, "eqvio_processed_30s.csv", what="visual-inertial stream")
    gt = _find(root, "groundtruth_first31s.txt", what="visual-inertial stream")
    rec = read_euroc_csv(csv)  # type: ignore[arg-type]
    gt_t, gt_p = read_euroc_groundtruth(gt)  # type: ignore[arg-type]
    k = np.clip(np.searchsorted(rec.frame_time, gt_t), 1, len(rec.frame_time) - 1)
    k = np.where(np.abs(rec.frame_time[k - 1] - gt_t) < np.abs(rec.frame_time[k] - gt_t), k - 1, k)
    off = np.abs(rec.frame_time[k] - gt_t) > TRUTH_MATCH_S
    inside = gt_t <= rec.frame_time[-1] + TRUTH_MATCH_S
    if np.any(off & inside):
        i = int(np.flatnonzero(off & inside)[0])
        raise DatasetFileError(f"'{gt}': ground-truth row {i + 1} (t = {gt_t[i]:.6f} s) is no frame's time "
                               f"(nearest frame {int(k[i])} is {abs(rec.frame_time[k[i]] - gt_t[i]) * 1e3:.1f} ms away).")
    keep = ~off
    return VisualInertialStream(rec.frame_time, rec.frame, rec.landmark, rec.uv, rec.imu_time, rec.gyro, rec.accel,
                                rec.body_R_camera, rec.body_t_camera, dict(EUROC_NOISE), k[keep].astype(np.int64),
                                gt_p[keep], str(root))


def load_euroc_v1_01() -> VisualInertialStream:
    """The shipped EuRoC MAV V1_01_easy, first 30 s (read from the package, offline).

    Returns
    -------
    VisualInertialStream
        The stream and its ground truth.

    Examples
    --------
    >>> s = load_euroc_v1_01()
    >>> s.frames, len(s.frame), len(np.unique(s.landmark)), len(s.imu_time), int(s.truth_frames[0])
    (601, 13316, 307, 6001, 21)
    """
    from .. import data

    with resources.as_file(resources.files(data).joinpath("euroc_v1_01")) as folder:
        s = load_visual_inertial_stream(folder)
    return dataclasses.replace(s, source="netfeat/data/euroc_v1_01 (shipped)")

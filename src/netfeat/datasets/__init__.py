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
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from ..io.trajectories import ROTATION_ATOL
from .readers import (DatasetFileError, StereoObservations, read_frame_poses, read_kitti_poses,
                      read_stereo_calibration, read_stereo_factors, read_times)

__all__ = [
    "DatasetFileError", "StereoObservations", "StereoStream", "load_stereo_stream", "load_kitti00",
    "read_stereo_factors", "read_stereo_calibration", "read_kitti_poses", "read_times", "read_frame_poses",
    "ROTATION_ATOL", "KITTI00_NOTICE",
]

#: The notice that must travel with the shipped KITTI 00 files and anything derived from them.
KITTI00_NOTICE = ("KITTI odometry sequence 00 (Geiger, Lenz and Urtasun, CVPR 2012), CC BY-NC-SA 3.0; "
                  "stereo factors and calibration from GTSAM's example data (BSD).")


@dataclass(frozen=True)
class StereoStream:
    """A stereo stream with its ground truth.

    Attributes
    ----------
    observations : StereoObservations
        Every stereo observation, sorted by (frame, landmark).
    calibration : netfeat.models.stereo.StereoCalibration
    truth_rotation, truth_translation : (K, 3, 3), (K, 3) float arrays
        Ground-truth poses (left camera of frame k in the frame of frame 0).
    times : (K,) float array
        Timestamps in seconds.
    reference : tuple of (K, 3, 3), (K, 3) arrays, or None
        Another estimator's poses (GTSAM's visual odometry), when the folder has them.
    source : str
        Where the stream was read from.
    """

    observations: StereoObservations
    calibration: object
    truth_rotation: np.ndarray
    truth_translation: np.ndarray
    times: np.ndarray
    reference: tuple[np.ndarray, np.ndarray] | None
    source: str

    @property
    def frames(self) -> int:
        return len(self.times)


def _find(folder: Path, name: str, required: bool = True) -> Path | None:
    for suffix in ("", ".xz", ".gz"):
        p = folder / (name + suffix)
        if p.is_file():
            return p
    if required:
        raise DatasetFileError(f"'{folder}' has no {name} (nor {name}.xz, {name}.gz): not a stereo stream folder.")
    return None



def load_stereo_stream(folder: str | os.PathLike) -> StereoStream:
    """Read and cross-check a stereo stream folder (see the module docstring for its files).

    Raises
    ------
    DatasetFileError
        A file is missing or malformed, the files disagree on the number of frames, or a frame
        has no observation.
    """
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
    empty = np.setdiff1d(np.arange(K), obs.frame)
    if len(empty):
        raise DatasetFileError(f"'{root}': frame {int(empty[0])} has no stereo observation; a stream needs some in every frame.")
    return StereoStream(obs, cal, R, t, times, ref, str(root))


def load_kitti00() -> StereoStream:
    """The shipped KITTI odometry sequence 00, frames 0-76 (read from the package, offline).

    Examples
    --------
    >>> s = load_kitti00()
    >>> s.frames, len(s.observations), len(np.unique(s.observations.landmark))
    (77, 52544, 15638)
    """
    from .. import data

    with resources.as_file(resources.files(data).joinpath("kitti00")) as folder:
        stream = load_stereo_stream(folder)
    return StereoStream(stream.observations, stream.calibration, stream.truth_rotation, stream.truth_translation,
                        stream.times, stream.reference, "netfeat/data/kitti00 (shipped)")

"""Readers of a real stereo stream: GTSAM's stereo factor file, its calibration, KITTI pose files.

Every reader validates what it reads and raises :class:`DatasetFileError` (an
:class:`~netfeat.errors.InputError`, hence a ``ValueError``) with one line naming the file, the
line and what is wrong.  A path ending in ``.xz`` or ``.gz`` is decompressed as it is read.

Formats
-------
stereo factor file (GTSAM ``VO_stereo_factors*.txt``)
    One observation a line, ``frame landmark uL uR v X Y Z``: integers ``frame >= 0`` and
    ``landmark >= 0``, the left and right columns and the row in pixels (``uL >= uR``: the
    disparity of a point in front of a rectified pair is not negative), and the point
    triangulated from this observation in the left camera's frame (``Z > 0``, metres).  A
    (frame, landmark) pair appears at most once.
calibration (GTSAM ``VO_calibration*.txt``)
    One line ``fx fy skew cx cy baseline`` (pixels, metres), ``fx, fy, baseline > 0`` and
    ``skew = 0`` (a rectified pair has none, and GTSAM's ``StereoCamera`` ignores it).
KITTI poses (``poses/NN.txt``)
    One frame a line, the 3x4 matrix ``[R t]`` row by row (12 numbers), the left camera of
    frame k in the frame of frame 0; ``R`` must be a rotation to the printed precision.
times (KITTI ``times.txt``)
    One timestamp (seconds) a line, increasing.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..io.trajectories import ROTATION_ATOL, TrajectoryFileError, read_kitti, read_text

__all__ = [
    "DatasetFileError", "MAX_ID", "FOCAL_RANGE_PX", "BASELINE_RANGE_M", "DEPTH_AGREEMENT", "MAX_TRANSLATION_M",
    "check_depths", "StereoObservations", "read_stereo_factors", "read_stereo_calibration",
    "read_kitti_poses", "read_times", "read_frame_poses",
]

#: Largest frame or landmark id a stereo factor file may hold: a planner keeps one race key and one
#: pointer per landmark id (10 million ids: 160 MB), and an id parsed as a float beyond 2^53 is no
#: longer an integer (2^63 would wrap to a negative int64).
MAX_ID = 10_000_000


#: Focal lengths a calibration may state (pixels): 1 px is a one-pixel-wide field of view of 53 degrees,
#: 100,000 px a 0.6-degree telescope field on a 1000-pixel sensor; beyond, the numbers are in other units
#: and the planner's and GTSAM's systems lose all precision (a tiny or huge fx ended in LinAlgError).
FOCAL_RANGE_PX = (1.0, 1e5)
#: Stereo baselines a calibration may state (metres): a 1 mm phone rig to a 100 m survey rig.
BASELINE_RANGE_M = (1e-3, 1e2)
#: The stereo factor file's points must agree with the calibration: the median over observations of
#: ``Z / (fx b / (uL - uR))`` (its depth over the calibration's triangulation) within [1/2, 2]; the shipped
#: frames give 1.000 (printing rounds to 2e-3), a baseline off by x10 gives 10.
DEPTH_AGREEMENT = 2.0


class DatasetFileError(InputError):
    """A dataset file (stereo factors, calibration, poses, times) is missing, truncated or inconsistent."""


@dataclass(frozen=True)
class StereoObservations:
    """Stereo observations sorted by (frame, landmark).

    Parameters
    ----------
    frame, landmark : (n_obs,) int arrays
        The frame and the landmark (track id) of each observation.
    uv : (n_obs, 3) float array
        ``uL, uR, v`` in pixels.
    point : (n_obs, 3) float array
        The point triangulated from the observation alone, in the left camera frame (metres).
    """

    frame: np.ndarray
    landmark: np.ndarray
    uv: np.ndarray
    point: np.ndarray

    def __len__(self) -> int:
        return len(self.frame)

    @property
    def frames(self) -> int:
        """Number of frames (the largest frame index plus one)."""
        return int(self.frame.max()) + 1 if len(self.frame) else 0


def _read_text(path: str | os.PathLike) -> str:
    return read_text(path, DatasetFileError)


def _table(path: str | os.PathLike, width: int, what: str) -> tuple[np.ndarray, np.ndarray]:
    """The numbers of a whitespace table with ``width`` columns, (rows, width), and each row's line number.

    Blank lines are skipped.
    """
    lines = [(i + 1, line) for i, line in enumerate(_read_text(path).splitlines()) if line.strip()]
    if not lines:
        raise DatasetFileError(f"'{path}' holds no {what}: the file is empty.")
    rows = []
    for no, line in lines:
        parts = line.split()
        if len(parts) != width:
            raise DatasetFileError(f"'{path}' line {no}: expected {width} numbers ({what}), got {len(parts)}.")
        try:
            rows.append([float(x) for x in parts])
        except ValueError:
            bad = next(x for x in parts if not _is_float(x))
            raise DatasetFileError(f"'{path}' line {no}: '{bad}' is not a number.") from None
    out = np.array(rows)
    finite = np.isfinite(out).all(axis=1)
    if not finite.all():
        raise DatasetFileError(f"'{path}' line {lines[int(np.argmin(finite))][0]}: a value is NaN or infinite.")
    return out, np.array([no for no, _ in lines])


def _is_float(x: str) -> bool:
    try:
        float(x)
    except ValueError:
        return False
    return True


def _line_of(path, lines: np.ndarray, bad: np.ndarray, message: str) -> DatasetFileError:
    """The error for the first row where ``bad`` holds, naming its line."""
    no = int(lines[int(np.flatnonzero(bad)[0])])
    return DatasetFileError(f"'{path}' line {no}: {message}")


def read_stereo_factors(path: str | os.PathLike) -> StereoObservations:
    """Read a GTSAM stereo factor file (``frame landmark uL uR v X Y Z`` a line).

    Returns the observations sorted by (frame, landmark); see the module docstring for the checks.

    Parameters
    ----------
    path : str or os.PathLike
        The factor file.

    Returns
    -------
    StereoObservations
        The observations, sorted by (frame, landmark).

    Raises
    ------
    DatasetFileError
        For a missing or malformed file.
    """
    t, nos = _table(path, 8, "frame landmark uL uR v X Y Z")
    ints = t[:, :2]
    if np.any(ints != np.round(ints)) or np.any(ints < 0):
        bad = np.any((ints != np.round(ints)) | (ints < 0), axis=1)
        raise _line_of(path, nos, bad, "frame and landmark must be non-negative integers.")
    if np.any(ints > MAX_ID):
        raise _line_of(path, nos, np.any(ints > MAX_ID, axis=1), f"frame and landmark ids must be at most {MAX_ID:,} "
                       "(a planner keeps one key per landmark id); renumber them from 0.")
    if np.any(t[:, 2] < t[:, 3]):
        raise _line_of(path, nos, t[:, 2] < t[:, 3], "uL < uR: a negative disparity (are the columns swapped?).")
    if np.any(t[:, 7] <= 0):
        raise _line_of(path, nos, t[:, 7] <= 0, "the point's depth Z must be positive (in front of the camera).")
    frame, landmark = ints[:, 0].astype(np.int64), ints[:, 1].astype(np.int64)
    order = np.lexsort((landmark, frame))
    key = frame[order] * (int(landmark.max()) + 1) + landmark[order]
    dup = np.flatnonzero(np.diff(key) == 0)
    if len(dup):
        f, lm = int(frame[order][dup[0]]), int(landmark[order][dup[0]])
        raise DatasetFileError(f"'{path}': landmark {lm} is observed twice in frame {f}; each (frame, landmark) once.")
    return StereoObservations(frame[order], landmark[order], t[order, 2:5].copy(), t[order, 5:8].copy())


def read_stereo_calibration(path: str | os.PathLike):
    """Read ``fx fy skew cx cy baseline [width height]`` (one line) as a :class:`~netfeat.models.stereo.StereoCalibration`.

    The image size (pixels) is optional: GTSAM's calibration files do not state it.

    Parameters
    ----------
    path : str or os.PathLike
        The calibration file.

    Returns
    -------
    netfeat.models.stereo.StereoCalibration
        The calibration.

    Raises
    ------
    DatasetFileError
        For a missing or malformed file.
    """
    from ..models.stereo import StereoCalibration

    what = "fx fy skew cx cy baseline [width height]"
    lines = [line.split() for line in _read_text(path).splitlines() if line.strip()]
    if not lines:
        raise DatasetFileError(f"'{path}' holds no {what}: the file is empty.")
    if len(lines) != 1:
        raise DatasetFileError(f"'{path}': expected one line 'fx fy skew cx cy baseline', got {len(lines)} lines.")
    if len(lines[0]) not in (6, 8):
        raise DatasetFileError(f"'{path}' line 1: expected 6 numbers ({what}) or 8 with the image size, got {len(lines[0])}.")
    t, _ = _table(path, len(lines[0]), what)
    fx, fy, s, cx, cy, b = (float(v) for v in t[0, :6])
    if fx <= 0 or fy <= 0 or b <= 0:
        raise DatasetFileError(f"'{path}': fx, fy and baseline must be positive; got fx={fx:g}, fy={fy:g}, baseline={b:g}.")
    lo, hi = FOCAL_RANGE_PX
    if not (lo <= fx <= hi and lo <= fy <= hi):
        raise DatasetFileError(f"'{path}': fx = {fx:g}, fy = {fy:g} px lie outside [{lo:g}, {hi:g}] px (a camera's focal "
                               "length in pixels); is the file in other units?")
    if not BASELINE_RANGE_M[0] <= b <= BASELINE_RANGE_M[1]:
        raise DatasetFileError(f"'{path}': baseline {b:g} m lies outside [{BASELINE_RANGE_M[0]:g}, {BASELINE_RANGE_M[1]:g}] m "
                               "(a stereo rig's); is it in other units?")
    if s != 0:
        raise DatasetFileError(f"'{path}': skew {s:g} of a rectified stereo pair must be 0 (GTSAM's StereoCamera ignores it).")
    size = None
    if len(t[0]) == 8:
        w, h = float(t[0, 6]), float(t[0, 7])
        if not (w >= 1 and h >= 1):
            raise DatasetFileError(f"'{path}': the image size must be at least 1 x 1 pixels; got {w:g} x {h:g}.")
        size = (w, h)
    return StereoCalibration(fx, fy, s, cx, cy, b, size)


def _check_rotations(path, nos: np.ndarray, R: np.ndarray) -> None:
    err = np.abs(np.einsum("kba,kbc->kac", R, R) - np.eye(3)).max(axis=(1, 2))
    det = np.linalg.det(R)
    bad = (err > ROTATION_ATOL) | (det <= 0)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise _line_of(path, nos, bad, f"the 3x3 part is not a rotation (max |R^T R - I| = {err[i]:.2g}, det {det[i]:.3g}).")


#: Largest ground-truth position (metres) a pose file may hold: 10,000 km, beyond any sequence on Earth;
#: a translation of 1e300 made every metric infinite, and the summary unwritable, after the whole run.
MAX_TRANSLATION_M = 1e7


def check_depths(observations: StereoObservations, calibration, where: str) -> None:
    """Refuse a calibration that disagrees with the observations' own points (see :data:`DEPTH_AGREEMENT`)."""
    if not len(observations):
        return
    uv = observations.uv
    d = uv[:, 0] - uv[:, 1]
    ok = d > 0
    if not np.any(ok):
        return
    ratio = float(np.median(observations.point[ok, 2] * d[ok] / (calibration.fx * calibration.baseline)))
    if not 1.0 / DEPTH_AGREEMENT <= ratio <= DEPTH_AGREEMENT:
        raise DatasetFileError(f"{where}: the observations' depths are {ratio:.3g} times the calibration's fx * baseline "
                               "/ disparity (median); the calibration does not belong to these observations (a baseline "
                               "in other units?).")


def read_kitti_poses(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Read a KITTI pose file: ``(R (K, 3, 3), t (K, 3))``, camera of frame k in the frame of frame 0.

    :func:`netfeat.io.trajectories.read_kitti`, its errors as :class:`DatasetFileError`.

    Parameters
    ----------
    path : str or os.PathLike
        The pose file.

    Returns
    -------
    R : (K, 3, 3) float array
        Rotations.
    t : (K, 3) float array
        Translations.

    Raises
    ------
    DatasetFileError
        For a missing or malformed file.
    """
    try:
        R, t = read_kitti(path)
    except TrajectoryFileError as exc:
        raise DatasetFileError(str(exc)) from None
    far = np.abs(t).max(axis=1) > MAX_TRANSLATION_M
    if np.any(far):
        raise DatasetFileError(f"'{path}' pose {int(np.argmax(far)) + 1}: a position beyond {MAX_TRANSLATION_M:g} m; "
                               "a ground truth on Earth stays within it.")
    return R, t


def read_frame_poses(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Read GTSAM's ``frame`` + 4x4 pose lines (``VO_camera_poses*.txt``): ``(R (K, 3, 3), t (K, 3))``.

    Frames must be 0, 1, ..., K-1 in order and the last row of each matrix ``0 0 0 1``.

    Parameters
    ----------
    path : str or os.PathLike
        The pose file.

    Returns
    -------
    R : (K, 3, 3) float array
        Rotations.
    t : (K, 3) float array
        Translations.

    Raises
    ------
    DatasetFileError
        For a missing or malformed file.
    """
    t, nos = _table(path, 17, "frame then a 4x4 pose row by row")
    if not np.array_equal(t[:, 0], np.arange(len(t))):
        raise _line_of(path, nos, t[:, 0] != np.arange(len(t)), "frames must be numbered 0, 1, 2, ... in order.")
    T = t[:, 1:].reshape(-1, 4, 4)
    last = np.abs(T[:, 3] - [0, 0, 0, 1]).max(axis=1) > ROTATION_ATOL
    if np.any(last):
        raise _line_of(path, nos, last, "the last row of a pose must be 0 0 0 1.")
    _check_rotations(path, nos, T[:, :3, :3])
    return T[:, :3, :3].copy(), T[:, :3, 3].copy()


def read_times(path: str | os.PathLike) -> np.ndarray:
    """Read one timestamp a line (seconds), strictly increasing; (K,) float array.

    Parameters
    ----------
    path : str or os.PathLike
        The times file.

    Returns
    -------
    (K,) float array
        The stamps.

    Raises
    ------
    DatasetFileError
        For a missing or malformed file, or stamps that do not increase.
    """
    tab, nos = _table(path, 1, "a timestamp in seconds")
    t = tab[:, 0]
    if np.any(np.diff(t) <= 0):
        raise _line_of(path, nos, np.concatenate([[False], np.diff(t) <= 0]), "timestamps must increase strictly.")
    return t

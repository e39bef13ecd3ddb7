"""Reader of a real visual-inertial stream: GTSAM's EuRoC CSV (``eqvio_processed_30s.csv``) and its ground truth.

Every reader validates what it reads and raises :class:`~netfeat.datasets.DatasetFileError` (a
``ValueError``) with one line naming the file, the line and what is wrong.  A path ending in
``.xz`` or ``.gz`` is decompressed as it is read.

Formats
-------
features and IMU (GTSAM ``eqvio_processed_30s.csv``)
    A header line ``row_type,t_abs,t_rel,seq,frame_idx,landmark_id,gx,gy,gz,ax,ay,az,bgx,bgy,bgz,
    bax,bay,baz,u_norm,v_norm,key,value`` then one row of 22 comma-separated fields a line:

    * ``meta``: ``key``, ``value``; the camera-IMU extrinsic ``T_ci_tx ty tz qw qx qy qz`` (the
      camera's pose in the IMU body frame, GTSAM's ``body_P_sensor``; a unit quaternion) is required;
    * ``imu``: ``t_abs`` (seconds, increasing), ``gx gy gz`` (rad/s), ``ax ay az`` (m/s^2), body frame;
    * ``vision_feature``: ``t_abs``, ``frame_idx`` (0, 1, 2, ... in order, one time a frame, each
      frame time also an IMU time), ``landmark_id`` (a positive integer, at most once a frame),
      ``u_norm v_norm`` (undistorted normalized image coordinates ``x/z, y/z``).
ground truth (EuRoC ``groundtruth`` / ``state_groundtruth_estimate0``)
    Lines starting with ``#`` are comments; then ``timestamp_ns x y z`` and four attitude columns a
    line (8 numbers, timestamps increasing).  Only the positions are read: the shipped file's
    attitude columns do not match their labels (``netfeat/data/euroc_v1_01/NOTICE.md``).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from ..io.trajectories import read_text
from .readers import DatasetFileError

__all__ = ["EUROC_HEADER", "EurocRecording", "read_euroc_csv", "read_euroc_groundtruth"]

#: The CSV's header, field by field.
EUROC_HEADER = ("row_type,t_abs,t_rel,seq,frame_idx,landmark_id,gx,gy,gz,ax,ay,az,bgx,bgy,bgz,bax,bay,baz,"
                "u_norm,v_norm,key,value").split(",")
_COL = {name: i for i, name in enumerate(EUROC_HEADER)}
_EXTRINSIC = ("T_ci_tx", "T_ci_ty", "T_ci_tz", "T_ci_qw", "T_ci_qx", "T_ci_qy", "T_ci_qz")
#: A unit quaternion printed to 17 digits has norm 1 to about 1e-15; 1e-6 refuses one that is not a rotation.
QUATERNION_ATOL = 1e-6
#: Frame times must equal an IMU time to within this (s); the file's are the same numbers.
TIME_ATOL = 1e-6


@dataclass(frozen=True)
class EurocRecording:
    """What :func:`read_euroc_csv` reads.

    Parameters
    ----------
    imu_time : (n_imu,) float array
        IMU stamps (s, EuRoC's clock), increasing.
    gyro, accel : (n_imu, 3) float arrays
        Angular rate (rad/s) and specific force (m/s^2) in the body frame.
    frame_time : (K,) float array
        Camera stamps of frames 0..K-1 (s).
    frame, landmark : (n_obs,) int arrays
        Each observation's frame and track id, sorted by (frame, landmark).
    uv : (n_obs, 2) float array
        Undistorted normalized image coordinates.
    body_R_camera, body_t_camera : (3, 3), (3,) float arrays
        The camera's pose in the body frame (``body_P_sensor``).
    meta : dict[str, str]
        Every ``meta`` row, key to value.
    """

    imu_time: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    frame_time: np.ndarray
    frame: np.ndarray
    landmark: np.ndarray
    uv: np.ndarray
    body_R_camera: np.ndarray
    body_t_camera: np.ndarray
    meta: dict[str, str]


def _number(path, no: int, row: list[str], name: str) -> float:
    text = row[_COL[name]]
    try:
        v = float(text)
    except ValueError:
        raise DatasetFileError(f"'{path}' line {no}: {name} = '{text}' is not a number.") from None
    if not math.isfinite(v):
        raise DatasetFileError(f"'{path}' line {no}: {name} is NaN or infinite.")
    return v


def _integer(path, no: int, row: list[str], name: str, low: int) -> int:
    v = _number(path, no, row, name)
    if v != round(v) or v < low:
        raise DatasetFileError(f"'{path}' line {no}: {name} = '{row[_COL[name]]}' must be an integer >= {low}.")
    return int(v)


def _rows(path) -> list[tuple[int, list[str]]]:
    lines = read_text(path, DatasetFileError).splitlines()
    if not lines or lines[0].strip().split(",") != EUROC_HEADER:
        raise DatasetFileError(f"'{path}' line 1: not GTSAM's EuRoC CSV header (row_type,t_abs,...,key,value).")
    out = []
    for i, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        row = line.rstrip("\r").split(",")
        if len(row) != len(EUROC_HEADER):
            raise DatasetFileError(f"'{path}' line {i}: expected {len(EUROC_HEADER)} comma-separated fields, got {len(row)}.")
        if row[0] not in ("meta", "imu", "vision_feature"):
            raise DatasetFileError(f"'{path}' line {i}: row_type '{row[0]}' is not meta, imu or vision_feature.")
        out.append((i, row))
    return out


def _extrinsic(path, meta: dict[str, str], meta_line: dict[str, int]) -> tuple[np.ndarray, np.ndarray]:
    vals = []
    for key in _EXTRINSIC:
        if key not in meta:
            raise DatasetFileError(f"'{path}': no meta row {key} (the camera-IMU extrinsic T_ci).")
        try:
            v = float(meta[key])
        except ValueError:
            v = math.nan
        if not math.isfinite(v):
            raise DatasetFileError(f"'{path}' line {meta_line[key]}: {key} = '{meta[key]}' is not a finite number.")
        vals.append(v)
    q = np.array(vals[3:])
    if abs(np.linalg.norm(q) - 1) > QUATERNION_ATOL:
        raise DatasetFileError(f"'{path}' line {meta_line['T_ci_qw']}: the T_ci quaternion has norm "
                               f"{np.linalg.norm(q):.6g}, not 1.")
    w, x, y, z = q
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    return R, np.array(vals[:3])


def _imu(path, rows) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    names = ("t_abs", "gx", "gy", "gz", "ax", "ay", "az")
    vals = np.array([[_number(path, no, r, n) for n in names] for no, r in rows]).reshape(-1, 7)
    if len(vals) < 2:
        raise DatasetFileError(f"'{path}': {len(vals)} imu rows; a visual-inertial stream needs its IMU.")
    step = np.diff(vals[:, 0]) <= 0
    if np.any(step):
        no = rows[int(np.flatnonzero(step)[0]) + 1][0]
        raise DatasetFileError(f"'{path}' line {no}: imu t_abs does not increase (rows must be in time order).")
    return vals[:, 0], vals[:, 1:4], vals[:, 4:7]


def _features(path, rows, imu_time: np.ndarray):
    n = len(rows)
    if n == 0:
        raise DatasetFileError(f"'{path}': no vision_feature row.")
    frame = np.array([_integer(path, no, r, "frame_idx", 0) for no, r in rows], dtype=np.int64)
    landmark = np.array([_integer(path, no, r, "landmark_id", 1) for no, r in rows], dtype=np.int64)
    t = np.array([_number(path, no, r, "t_abs") for no, r in rows])
    uv = np.array([[_number(path, no, r, "u_norm"), _number(path, no, r, "v_norm")] for no, r in rows])
    nos = np.array([no for no, _ in rows])
    back = np.flatnonzero(np.diff(frame) < 0)
    if len(back):
        raise DatasetFileError(f"'{path}' line {nos[back[0] + 1]}: frame_idx goes back (frames must be in order).")
    jump = np.flatnonzero(np.diff(frame) > 1)
    if frame[0] != 0 or len(jump):
        no = nos[0] if frame[0] != 0 else nos[jump[0] + 1]
        raise DatasetFileError(f"'{path}' line {no}: frames must be numbered 0, 1, 2, ... without a gap.")
    first = np.concatenate([[0], np.flatnonzero(np.diff(frame)) + 1])
    frame_time = t[first]
    other = np.flatnonzero(t != frame_time[frame])
    if len(other):
        raise DatasetFileError(f"'{path}' line {nos[other[0]]}: t_abs differs from the other rows of frame {frame[other[0]]}.")
    if np.any(np.diff(frame_time) <= 0):
        k = int(np.flatnonzero(np.diff(frame_time) <= 0)[0]) + 1
        raise DatasetFileError(f"'{path}' line {nos[first[k]]}: frame {k}'s time does not come after frame {k - 1}'s.")
    pos = np.clip(np.searchsorted(imu_time, frame_time), 0, len(imu_time) - 1)
    off = np.abs(imu_time[pos] - frame_time) > TIME_ATOL
    if np.any(off):
        k = int(np.flatnonzero(off)[0])
        raise DatasetFileError(f"'{path}' line {nos[first[k]]}: frame {k}'s time {frame_time[k]:.6f} is no IMU time.")
    order = np.lexsort((landmark, frame))
    dup = np.flatnonzero((np.diff(frame[order]) == 0) & (np.diff(landmark[order]) == 0))
    if len(dup):
        i = order[dup[0] + 1]
        raise DatasetFileError(f"'{path}' line {nos[i]}: landmark {landmark[i]} is observed twice in frame {frame[i]}.")
    return frame_time, frame[order], landmark[order], uv[order]


def read_euroc_csv(path: str | os.PathLike) -> EurocRecording:
    """Read GTSAM's EuRoC CSV (features, IMU, extrinsic); see the module docstring for the checks.

    Parameters
    ----------
    path : str or os.PathLike
        The CSV file (plain, .xz or .gz).

    Returns
    -------
    EurocRecording
        The recording.

    Raises
    ------
    DatasetFileError
        For a missing or malformed file.
    """
    rows = _rows(path)
    meta, meta_line = {}, {}
    for no, r in rows:
        if r[0] == "meta":
            meta[r[_COL["key"]]] = r[_COL["value"]]
            meta_line[r[_COL["key"]]] = no
    R, t = _extrinsic(path, meta, meta_line)
    imu_time, gyro, accel = _imu(path, [(no, r) for no, r in rows if r[0] == "imu"])
    frame_time, frame, landmark, uv = _features(path, [(no, r) for no, r in rows if r[0] == "vision_feature"], imu_time)
    return EurocRecording(imu_time, gyro, accel, frame_time, frame, landmark, uv, R, t, meta)


def read_euroc_groundtruth(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Read EuRoC ground truth: ``(times (n,) in seconds, body positions (n, 3))``; attitude is not returned.

    :func:`netfeat.io.trajectories.read_euroc_groundtruth` (the one trajectory-file module), its errors as
    :class:`~netfeat.datasets.DatasetFileError`; the shipped file's attitude columns do not match their labels.

    Parameters
    ----------
    path : str or os.PathLike
        The ground-truth file.

    Returns
    -------
    times : (n,) float array
        Stamps in seconds.
    positions : (n, 3) float array
        Body positions (m).

    Raises
    ------
    DatasetFileError
        For a missing or malformed file.
    """
    from ..io.trajectories import TrajectoryFileError, read_euroc_groundtruth as read

    try:
        times, _, t = read(path)
    except TrajectoryFileError as exc:
        raise DatasetFileError(str(exc)) from None
    return times, t

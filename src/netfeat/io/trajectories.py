"""Trajectory files: TUM, KITTI and EuRoC ground truth, read and written in one place (like evo's ``file_interface``).

A trajectory is ``(R (K, 3, 3), t (K, 3))``: the pose of each frame (body or camera) in the world,
with time stamps ``times (K,)`` in seconds where the format has them.

Formats
-------
TUM (``evo_ape tum``)
    One pose a line, ``timestamp x y z qx qy qz qw`` (unit quaternion, scalar last); lines that
    start with ``#`` are comments.  :func:`write_tum` writes every number in the shortest form
    that reads back as the same float64 (Python's ``repr``), so evo sees bit for bit the arrays
    netfeat had; with ``R=None`` (positions only) the orientation is written ``0 0 0 1``.
KITTI (``evo_ape kitti``)
    One pose a line, the 3x4 matrix ``[R t]`` row by row (12 numbers), no time stamps.
EuRoC ground truth (``state_groundtruth_estimate0/data.csv``)
    A header line starting with ``#``, then ``timestamp [ns], p x y z [m], q w x y z, ...``, comma
    separated (EuRoC's csv) or whitespace separated (copies such as DROID-SLAM's); columns after the
    eighth (velocity, biases) are ignored.  ``quaternion_order`` names what the four attitude
    columns hold, for copies whose columns do not match their labels.

Every reader validates what it reads and raises :class:`TrajectoryFileError` (an
:class:`~netfeat.errors.InputError`, hence a ``ValueError``) in one line naming the file, the line
and what is wrong.  A path ending in ``.xz`` or ``.gz`` is decompressed as it is read.  Writers are
atomic (:func:`netfeat.io.atomic_write`): an interrupted write leaves no partial file.

Examples
--------
>>> import numpy as np, tempfile, pathlib
>>> p = pathlib.Path(tempfile.mkdtemp()) / "x.tum"
>>> _ = write_tum(p, np.array([0.0, 0.1]), np.stack([np.eye(3)] * 2), np.array([[0.0, 0, 0], [1.5, 0, 0]]))
>>> times, R, t = read_tum(p)
>>> times.tolist(), t[1].tolist()
([0.0, 0.1], [1.5, 0.0, 0.0])
"""

from __future__ import annotations

import gzip
import lzma
import os
import zlib
from io import StringIO  # the standard library's, not netfeat.io
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..validation import check_array
from .problem_files import atomic_write

__all__ = ["TrajectoryFileError", "write_tum", "read_tum", "write_kitti", "read_kitti", "read_euroc_groundtruth",
           "read_text", "ROTATION_ATOL", "UNIT_QUATERNION_ATOL"]

#: KITTI pose files print 7 significant digits, so ``R^T R`` of a true rotation is the identity
#: to about 1e-6; 1e-4 accepts every such file and refuses a matrix that is not a rotation.
ROTATION_ATOL = 1e-4
#: A quaternion printed to 6 or more significant digits has ``| |q| - 1 |`` below about 1e-6; 1e-3
#: accepts every such file (the quaternion is then normalised) and refuses one that is not a rotation.
UNIT_QUATERNION_ATOL = 1e-3


#: The largest nanosecond stamp an int64 holds (year 2262).
_MAX_NS = np.iinfo(np.int64).max


class TrajectoryFileError(InputError):
    """A trajectory file (TUM, KITTI, EuRoC) is missing, truncated or malformed, or a trajectory to write is."""


def read_text(path: str | os.PathLike, error: type[InputError] = TrajectoryFileError) -> str:
    """The text of ``path`` (``.xz`` and ``.gz`` decompressed); any failure is one ``error`` naming the file."""
    if not isinstance(path, (str, os.PathLike)):
        raise error(f"A file path must be a str or os.PathLike; got {type(path).__name__}.")
    p = Path(path)
    opener = lzma.open if p.suffix == ".xz" else gzip.open if p.suffix == ".gz" else open
    try:
        with opener(p, "rt", encoding="utf-8") as fh:  # type: ignore[operator]
            return fh.read()
    except FileNotFoundError:
        raise error(f"'{p}': no such file.") from None
    except IsADirectoryError:
        raise error(f"'{p}' is a folder, not a file.") from None
    except (OSError, EOFError, lzma.LZMAError, zlib.error, UnicodeDecodeError) as exc:
        raise error(f"'{p}' cannot be read ({type(exc).__name__}: {exc}); is it truncated or not text?") from None


def _rows(path, min_width: int, max_width: int | None, what: str, delimiter: str | None = None
          ) -> tuple[list[list[str]], list[int]]:
    """The fields of every non-blank, non-comment line, and each one's line number."""
    fields, nos = [], []
    for i, line in enumerate(read_text(path).splitlines()):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = [x.strip() for x in s.split(delimiter)] if delimiter else s.split()
        if len(parts) < min_width or (max_width is not None and len(parts) > max_width):
            want = f"{min_width} numbers" if max_width == min_width else f"{min_width} numbers or more"
            raise TrajectoryFileError(f"'{path}' line {i + 1}: expected {want} ({what}), got {len(parts)}.")
        fields.append(parts[:max_width or min_width])
        nos.append(i + 1)
    if not fields:
        raise TrajectoryFileError(f"'{path}' holds no {what}: the file has no data line.")
    return fields, nos


def _numbers(path, fields: list[list[str]], nos: list[int]) -> np.ndarray:
    try:
        out = np.array(fields, dtype=float)
    except ValueError:
        for parts, no in zip(fields, nos):
            for x in parts:
                try:
                    float(x)
                except ValueError:
                    raise TrajectoryFileError(f"'{path}' line {no}: '{x}' is not a number.") from None
        raise  # pragma: no cover - one field above failed
    finite = np.isfinite(out).all(axis=1)
    if not finite.all():
        raise TrajectoryFileError(f"'{path}' line {nos[int(np.argmin(finite))]}: a value is NaN or infinite.")
    return out


def _check_rotations(path, nos, R: np.ndarray) -> None:
    err = np.abs(np.einsum("kba,kbc->kac", R, R) - np.eye(3)).max(axis=(1, 2))
    det = np.linalg.det(R)
    bad = (err > ROTATION_ATOL) | (det <= 0)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise TrajectoryFileError(f"'{path}' line {nos[i]}: the 3x3 part is not a rotation "
                                  f"(max |R^T R - I| = {err[i]:.2g}, det {det[i]:.3g}).")


def _rotations_from_quaternions(path, nos, q_xyzw: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    norm = np.linalg.norm(q_xyzw, axis=1)
    bad = np.abs(norm - 1.0) > UNIT_QUATERNION_ATOL
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise TrajectoryFileError(f"'{path}' line {nos[i]}: the quaternion has norm {norm[i]:.6g}, not 1.")
    return Rotation.from_quat(q_xyzw / norm[:, None]).as_matrix()


def _check_increasing(path, nos, times: np.ndarray) -> None:
    bad = np.concatenate([[False], np.diff(times) <= 0])
    if np.any(bad):
        raise TrajectoryFileError(f"'{path}' line {nos[int(np.flatnonzero(bad)[0])]}: the timestamp does not increase "
                                  "(time stamps must increase strictly).")


def _check_poses(R: np.ndarray | None, t, times=None) -> tuple[np.ndarray | None, np.ndarray, np.ndarray | None]:
    """A trajectory to write, checked: ``R`` (K, 3, 3) rotations or None, ``t`` (K, 3), ``times`` (K,) increasing."""
    try:
        t = check_array(t, "t", ndim=2)
        if t.shape[1] != 3:
            raise InputError(f"'t' must have shape (K, 3); got {t.shape} instead.")
        if R is not None:
            R = check_array(R, "R", shape=(len(t), 3, 3))
            _check_rotations("R", np.arange(len(t)), R)
        if times is not None:
            times = check_array(times, "times", ndim=1)
            if len(times) != len(t):
                raise InputError(f"'times' has {len(times)} entries but the trajectory has {len(t)} poses; give one per "
                                 "pose (one per step).")
            if np.any(np.diff(times) <= 0):
                raise InputError("'times' must be strictly increasing (evo associates poses by time stamp).")
    except TrajectoryFileError:
        raise
    except InputError as exc:
        raise TrajectoryFileError(str(exc)) from None
    return R, t, times


def write_tum(path: str | os.PathLike, times, R, t) -> Path:
    """Write a trajectory as a TUM file, ``timestamp x y z qx qy qz qw`` a line (atomically).

    Parameters
    ----------
    path : str or path-like
        Target file; its folder must exist.
    times : (K,) float array
        Strictly increasing time stamps, seconds.
    R : (K, 3, 3) float array, or None
        Orientations (rotations to :data:`ROTATION_ATOL`); None for positions only, written as
        the identity ``0 0 0 1``.
    t : (K, 3) float array
        Positions.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    R, t, times = _check_poses(R, t, times)
    assert times is not None  # given
    buf = StringIO()
    if R is None:
        buf.write("# timestamp x y z qx qy qz qw (netfeat; identity orientation: positions only)\n")
        quats = ["0 0 0 1"] * len(t)
    else:
        from scipy.spatial.transform import Rotation

        buf.write("# timestamp x y z qx qy qz qw (netfeat)\n")
        quats = [" ".join(repr(float(v)) for v in q) for q in Rotation.from_matrix(R).as_quat()]  # (x, y, z, w)
    for tk, xk, qk in zip(times, t, quats):
        buf.write(" ".join(repr(float(v)) for v in (tk, *xk)) + f" {qk}\n")
    data = buf.getvalue().encode("ascii")
    return atomic_write(path, lambda fh: fh.write(data))


def read_tum(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read a TUM trajectory: ``(times (K,), R (K, 3, 3), t (K, 3))``; time stamps must increase strictly."""
    fields, nos = _rows(path, 8, 8, "timestamp x y z qx qy qz qw")
    a = _numbers(path, fields, nos)
    _check_increasing(path, nos, a[:, 0])
    return a[:, 0].copy(), _rotations_from_quaternions(path, nos, a[:, 4:8]), a[:, 1:4].copy()


def write_kitti(path: str | os.PathLike, R, t) -> Path:
    """Write a trajectory as a KITTI pose file, the 3x4 ``[R t]`` row by row a line (atomically).

    Parameters
    ----------
    path : str or path-like
        Target file; its folder must exist.
    R, t : (K, 3, 3), (K, 3) float arrays
        The poses.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    R, t, _ = _check_poses(R, t)
    if R is None:
        raise TrajectoryFileError("A KITTI pose file needs orientations: give 'R' (K, 3, 3).")
    rows = np.concatenate([R, t[:, :, None]], axis=2).reshape(len(R), 12)
    data = "".join(" ".join(repr(float(v)) for v in row) + "\n" for row in rows).encode("ascii")
    return atomic_write(path, lambda fh: fh.write(data))


def read_kitti(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Read a KITTI pose file: ``(R (K, 3, 3), t (K, 3))``; each ``R`` must be a rotation to :data:`ROTATION_ATOL`."""
    fields, nos = _rows(path, 12, 12, "a 3x4 pose [R t] row by row")
    P = _numbers(path, fields, nos).reshape(-1, 3, 4)
    _check_rotations(path, nos, P[:, :, :3])
    return P[:, :, :3].copy(), P[:, :, 3].copy()


def _nanoseconds(path, fields: list[list[str]], nos: list[int]) -> np.ndarray:
    """EuRoC's integer nanosecond stamps, exactly (a float64 of 1.4e18 ns would round them to 256 ns)."""
    out = np.empty(len(fields), dtype=np.int64)
    for i, (parts, no) in enumerate(zip(fields, nos)):
        whole, _, frac = parts[0].partition(".")
        digits = whole.isascii() and whole.isdigit() and (not frac or (frac.isascii() and frac.isdigit() and int(frac) == 0))
        if not digits or int(whole) > _MAX_NS:
            raise TrajectoryFileError(f"'{path}' line {no}: the time stamp '{parts[0]}' is not a whole number of "
                                      "nanoseconds in [0, 2^63).")
        out[i] = int(whole)
    return out


def read_euroc_groundtruth(path: str | os.PathLike, quaternion_order: str = "wxyz"
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read EuRoC ground truth (``state_groundtruth_estimate0/data.csv`` or a whitespace copy).

    Parameters
    ----------
    path : str or path-like
        The file: ``timestamp [ns], p x, p y, p z [m], q w, q x, q y, q z, ...`` a line.
    quaternion_order : str
        What the four attitude columns hold, a permutation of ``"wxyz"`` (EuRoC's own order).
        The shipped ``euroc_v1_01/groundtruth_first31s.txt`` labels its columns ``w x y z`` but
        holds ``z x y w`` (its README), and even then its yaw is off: treat its attitude as unreliable.

    Returns
    -------
    times_s : (K,) float array
        Time stamps in seconds on EuRoC's clock (nanoseconds / 1e9), strictly increasing.
    R, t : (K, 3, 3), (K, 3) float arrays
        Body attitude and position in the world (Vicon) frame.
    """
    if not isinstance(quaternion_order, str) or sorted(quaternion_order) != sorted("wxyz"):
        raise TrajectoryFileError(f"'quaternion_order' must be a permutation of 'wxyz'; got {quaternion_order!r}.")
    text = read_text(path)
    comma = any("," in line for line in text.splitlines() if line.strip() and not line.lstrip().startswith("#"))
    fields, nos = _rows(path, 8, None, "ground truth: timestamp, position x y z, quaternion", "," if comma else None)
    ns = _nanoseconds(path, fields, nos)
    a = _numbers(path, [f[1:8] for f in fields], nos)
    times = (ns // 10**9) + (ns % 10**9) / 1e9  # seconds, rounded once (ns / 1e9 rounds ns to 256 first)
    _check_increasing(path, nos, ns)
    q = a[:, 3:7][:, [quaternion_order.index(c) for c in "xyzw"]]
    return times, _rotations_from_quaternions(path, nos, q), a[:, :3].copy()

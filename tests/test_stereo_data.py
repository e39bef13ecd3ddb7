"""Readers of stereo streams: the shipped KITTI 00 copy, and one-line refusals of malformed files."""

from __future__ import annotations

import lzma
import shutil
from importlib import resources

import numpy as np
import pytest

from netfeat.datasets import (
    DatasetFileError,
    load_kitti00,
    load_stereo_stream,
    read_frame_poses,
    read_kitti_poses,
    read_stereo_calibration,
    read_stereo_factors,
    read_times,
)
from netfeat.errors import InputError


def test_shipped_kitti00_is_complete_and_consistent():
    s = load_kitti00()
    assert s.frames == 77 and len(s.observations) == 52544
    assert len(np.unique(s.observations.landmark)) == 15638
    per_frame = np.bincount(s.observations.frame)
    assert per_frame.min() == 460 and per_frame.max() == 852 and np.median(per_frame) == 677
    assert s.calibration.fx == 718.856 and s.calibration.baseline == pytest.approx(0.5371657189)
    np.testing.assert_allclose(s.truth_translation[1], [-4.690294e-02, -2.839928e-02, 8.586941e-01])
    assert s.reference is not None and s.reference[1][1, 2] == pytest.approx(0.676456)
    # The per-observation point is the stereo triangulation of (uL, uR, v): Z = fx b / (uL - uR).
    o = s.observations
    z = s.calibration.fx * s.calibration.baseline / (o.uv[:, 0] - o.uv[:, 1])
    np.testing.assert_allclose(o.point[:, 2], z, rtol=2e-3)
    assert "Creative Commons" in (resources.files("netfeat.data") / "kitti00" / "NOTICE.md").read_text()


@pytest.fixture
def folder(tmp_path):
    src = resources.files("netfeat.data") / "kitti00"
    for name in ("calibration.txt", "times.txt"):
        shutil.copy(str(src / name), tmp_path / name)
    for name in ("stereo_factors.txt", "groundtruth_poses.txt"):
        (tmp_path / name).write_bytes(lzma.decompress((src / (name + ".xz")).read_bytes()))
    return tmp_path


def test_a_plain_folder_reads_as_the_shipped_copy(folder):
    a, b = load_stereo_stream(folder), load_kitti00()
    np.testing.assert_array_equal(a.observations.uv, b.observations.uv)
    np.testing.assert_array_equal(a.truth_translation, b.truth_translation)
    assert a.reference is None


def _edit(path, line: int, new: str | None):
    lines = path.read_text().splitlines()
    if new is None:
        del lines[line]
    else:
        lines[line] = new
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize("line, match", [
    ("0 7 322.497 299.487 11.6692 -6.64609 -4.05136", "line 1: expected 8 numbers"),
    ("0 7 322.497 abc 11.6692 -6.64609 -4.05136 16.7814", "line 1: 'abc' is not a number"),
    ("0 7 322.497 nan 11.6692 -6.64609 -4.05136 16.7814", "line 1: a value is NaN"),
    ("0.5 7 322.497 299.487 11.6692 -6.64609 -4.05136 16.7814", "line 1: frame and landmark must be non-negative integers"),
    ("0 -7 322.497 299.487 11.6692 -6.64609 -4.05136 16.7814", "line 1: frame and landmark"),
    ("0 7 299.487 322.497 11.6692 -6.64609 -4.05136 16.7814", "line 1: uL < uR"),
    ("0 7 322.497 299.487 11.6692 -6.64609 -4.05136 -16.7814", "line 1: the point's depth Z must be positive"),
    ("1 7 313.455 289.462 7.30543 -6.57619 -3.98305 16.0937", "landmark 7 is observed twice in frame 1"),
])
def test_malformed_stereo_factor_lines_are_refused_on_one_line(folder, line, match):
    _edit(folder / "stereo_factors.txt", 0, line)
    with pytest.raises(DatasetFileError, match=match) as exc:
        read_stereo_factors(folder / "stereo_factors.txt")
    assert "\n" not in str(exc.value) and isinstance(exc.value, InputError)


def test_malformed_calibration_poses_and_times_are_refused(folder):
    cal = folder / "calibration.txt"
    for text, match in (("718 718 0 607 185\n", "expected 6 numbers"), ("718 -718 0 607 185 0.5\n", "must be positive"),
                        ("718 718 1 607 185 0.5\n", "skew"), ("718 718 0 607 185 0.5\n1 1 0 1 1 1\n", "one line"),
                        ("", "empty")):
        cal.write_text(text)
        with pytest.raises(DatasetFileError, match=match):
            read_stereo_calibration(cal)
    gt = folder / "groundtruth_poses.txt"
    _edit(gt, 2, "2 0 0 0 0 1 0 0 0 0 1 0")
    with pytest.raises(DatasetFileError, match="line 3: the 3x3 part is not a rotation"):
        read_kitti_poses(gt)
    _edit(gt, 2, "1 0 0 0 0 1 0 0 0 0 1")
    with pytest.raises(DatasetFileError, match="line 3: expected 12 numbers"):
        read_kitti_poses(gt)
    times = folder / "times.txt"
    _edit(times, 3, "0.1")
    with pytest.raises(DatasetFileError, match="line 4: timestamps must increase"):
        read_times(times)
    bad = folder / "vo.txt"
    bad.write_text("1 " + " ".join(["1", "0", "0", "0", "0", "1", "0", "0", "0", "0", "1", "0", "0", "0", "0", "1"]) + "\n")
    with pytest.raises(DatasetFileError, match="numbered 0, 1, 2"):
        read_frame_poses(bad)


def test_folders_that_disagree_or_lack_files_are_refused(folder, tmp_path_factory):
    _edit(folder / "times.txt", 76, None)
    with pytest.raises(DatasetFileError, match="77 ground-truth poses but 76 timestamps"):
        load_stereo_stream(folder)
    (folder / "calibration.txt").unlink()
    with pytest.raises(DatasetFileError, match="has no calibration.txt"):
        load_stereo_stream(folder)
    with pytest.raises(DatasetFileError, match="is not a folder"):
        load_stereo_stream(folder / "nothing")
    broken = tmp_path_factory.mktemp("xz") / "stereo_factors.txt.xz"
    broken.write_bytes(b"\xfd7zXZ\x00 truncated")
    with pytest.raises(DatasetFileError, match="cannot be read"):
        read_stereo_factors(broken)
    with pytest.raises(DatasetFileError, match="no such file"):
        read_stereo_factors(folder / "missing.txt")


def test_frames_without_observations_are_skipped_but_frame_0_is_needed(folder):
    path = folder / "stereo_factors.txt"
    text = path.read_text()
    path.write_text("\n".join(ln for ln in text.splitlines() if ln.split()[0] != "5") + "\n")
    s = load_stereo_stream(folder)
    assert s.frames == 77 and 5 not in s.observed_frames and len(s.observed_frames) == 76
    path.write_text("\n".join(ln for ln in text.splitlines() if ln.split()[0] != "0") + "\n")
    with pytest.raises(DatasetFileError, match="frame 0 has no stereo observation"):
        load_stereo_stream(folder)


def test_shipped_frames_0_to_153_skip_19_frames():
    s = load_kitti00("0-153")
    assert s.frames == 154 and len(s.observations) == 88781 and len(s.observed_frames) == 135
    skipped = sorted(set(range(154)) - set(s.observed_frames.tolist()))
    assert skipped == list(range(94, 131, 2))  # every second frame from 95 to 131 is kept
    assert s.calibration.image_size == (1241.0, 376.0) and "KITTI" in s.notice
    assert "Creative Commons" in (resources.files("netfeat.data") / "kitti00_0-153" / "NOTICE.md").read_text()
    with pytest.raises(DatasetFileError, match="0-76 or 0-153"):
        load_kitti00("0-100")


def test_the_calibration_may_carry_its_image_size_and_the_shipped_stream_does(folder):
    from netfeat.datasets import KITTI00_NOTICE, KITTI_IMAGE_SIZE
    from netfeat.streams.stereo import StreamPlanner, image_size

    s = load_kitti00()
    assert s.calibration.image_size == KITTI_IMAGE_SIZE and s.notice == KITTI00_NOTICE
    plain = load_stereo_stream(folder)
    assert plain.calibration.image_size is None and plain.notice is None  # KITTI's notice only for KITTI data
    # Without a size, the planner takes the smallest whole-pixel image that holds every observation.
    assert image_size(plain.calibration, plain.observations) == (1238.0, 373.0)
    assert StreamPlanner(s, 3).image_size == (1241.0, 376.0)
    cal = folder / "calibration.txt"
    cal.write_text(cal.read_text().split("\n")[0] + " 640 480\n")
    assert read_stereo_calibration(cal).image_size == (640.0, 480.0)
    (folder / "NOTICE.md").write_text("  My data, CC0.  \n")
    assert load_stereo_stream(folder).notice == "My data, CC0."
    for text, match in (("718 718 0 607 185 0.5 640\n", "expected 6 numbers"), ("718 718 0 607 185 0.5 0 480\n", "at least 1 x 1")):
        cal.write_text(text)
        with pytest.raises(DatasetFileError, match=match):
            read_stereo_calibration(cal)


@pytest.mark.parametrize("line", ["9223372036854775808 7 322.497 299.487 11.6692 -6.64609 -4.05136 16.7814",
                                  "0 1e300 322.497 299.487 11.6692 -6.64609 -4.05136 16.7814",
                                  "0 4611686018427387904 322.497 299.487 11.6692 -6.64609 -4.05136 16.7814"])
def test_huge_ids_are_refused_not_wrapped(folder, line):
    """Issue 29, cause 8: an id of 2^63 or 1e300 wrapped to -2^63, and 2^62 allocated arange(max id + 2)."""
    _edit(folder / "stereo_factors.txt", 0, line)
    with pytest.raises(DatasetFileError, match="line 1: frame and landmark ids must be at most 10,000,000"):
        read_stereo_factors(folder / "stereo_factors.txt")


def test_paths_of_the_wrong_type_and_corrupt_gz_are_one_line(folder, tmp_path):
    """Issue 29, causes 12 and 14: a corrupt .gz was a zlib.error traceback; bytes, None, an int or an open file
    as a path a bare TypeError."""
    for path in (b"x.txt", None, 3, open(folder / "times.txt")):
        with pytest.raises(DatasetFileError, match="str or os.PathLike"):
            read_stereo_factors(path)  # type: ignore[arg-type]
        with pytest.raises(DatasetFileError, match="str or os.PathLike"):
            load_stereo_stream(path)  # type: ignore[arg-type]
    bad = tmp_path / "stereo_factors.txt.gz"
    bad.write_bytes(b"\x1f\x8b\x08\x00\x00\x00\x00\x00\x00\x03" + b"\xff" * 40)
    with pytest.raises(DatasetFileError, match="cannot be read"):
        read_stereo_factors(bad)


def test_calibrations_out_of_range_or_disagreeing_with_the_data_are_refused(folder):
    """Issue 29, cause 5: a tiny or huge fx or baseline, or a baseline x10 off the data, ended in LinAlgError or
    GTSAM's IndeterminateSystemException tracebacks."""
    cal = folder / "calibration.txt"
    good = cal.read_text()
    for text, match in (("0.001 0.001 0 607 185 0.537\n", "outside"), ("1e9 1e9 0 607 185 0.537\n", "outside"),
                        ("718.856 718.856 0 607 185 1e-6\n", "baseline"), ("718.856 718.856 0 607 185 1e6\n", "baseline")):
        cal.write_text(text)
        with pytest.raises(DatasetFileError, match=match):
            read_stereo_calibration(cal)
    fx, fy, s, cx, cy, b = good.split()
    cal.write_text(f"{fx} {fy} {s} {cx} {cy} {float(b) * 10}\n")
    with pytest.raises(DatasetFileError, match="0.1 times the calibration"):
        load_stereo_stream(folder)


def test_a_ground_truth_beyond_the_earth_is_refused(folder):
    """Issue 29, cause 6: a translation of 1e300 made every metric infinite after the whole run."""
    _edit(folder / "groundtruth_poses.txt", 4, "1 0 0 1e300 0 1 0 0 0 0 1 0")
    with pytest.raises(DatasetFileError, match="pose 5: a position beyond"):
        load_stereo_stream(folder)

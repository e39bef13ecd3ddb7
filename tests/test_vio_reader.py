"""The EuRoC reader: the shipped stream, and one line naming the file and the line for every fault."""

from __future__ import annotations

import lzma
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from netfeat.datasets import (
    DatasetFileError,
    load_euroc_v1_01,
    load_visual_inertial_stream,
    read_euroc_csv,
    read_euroc_groundtruth,
)

CSV = "eqvio_processed_30s.csv"
GT = "groundtruth_first31s.txt"


def _shipped(name: str) -> list[str]:
    from netfeat import data

    with resources.as_file(resources.files(data).joinpath("euroc_v1_01", name + ".xz")) as p:
        return lzma.open(p, "rt").read().splitlines()


@pytest.fixture(scope="module")
def lines() -> list[str]:
    """Header, meta and the rows up to frame 3 (and the IMU to its time)."""
    all_lines = _shipped(CSV)
    out = [all_lines[0]]
    for line in all_lines[1:]:
        f = line.split(",")
        if f[0] == "meta" or (f[0] == "vision_feature" and int(f[4]) <= 3) or (f[0] == "imu" and float(f[2]) <= 0.151):
            out.append(line)
    return out


def _write(tmp_path: Path, lines: list[str], name: str = CSV) -> Path:
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return p


def _row(lines, kind: str, nth: int = 0) -> int:
    return [i for i, line in enumerate(lines) if line.startswith(kind + ",")][nth]


def _set(line: str, column: int, value: str) -> str:
    f = line.split(",")
    f[column] = value
    return ",".join(f)


def test_shipped_stream():
    s = load_euroc_v1_01()
    assert s.frames == 601 and len(s.frame) == 13316 and len(s.imu_time) == 6001
    # The ground truth starts 1.05 s (21 frames) late and runs past the CSV's last frame.
    assert s.truth_frames[0] == 21 and s.truth_frames[-1] == 600 and len(s.truth_frames) == 580
    assert np.allclose(s.times[s.truth_frames[0]] - s.times[0], 1.05, atol=1e-6)
    assert np.allclose(s.body_R_camera.T @ s.body_R_camera, np.eye(3), atol=1e-12)
    assert np.allclose(s.body_t_camera, [-0.021640145, -0.064676987, 0.009810731], atol=1e-8)
    # At rest the accelerometer reads about (9.1, 0.1, -3.7), norm g.
    assert abs(np.linalg.norm(s.accel[:200].mean(0)) - 9.81) < 0.05


def test_small_copy_reads(tmp_path, lines):
    r = read_euroc_csv(_write(tmp_path, lines))
    assert len(r.frame_time) == 4 and r.frame.max() == 3 and np.all(np.diff(r.frame) >= 0)


@pytest.mark.parametrize("edit, message", [
    (lambda ls: ls.__setitem__(0, "row_type,t_abs"), "line 1: not GTSAM's EuRoC CSV header"),
    (lambda ls: ls.__setitem__(_row(ls, "imu", 2), ls[_row(ls, "imu", 2)] + ",x"), "expected 22 comma-separated fields"),
    (lambda ls: ls.__setitem__(_row(ls, "imu", 2), "camera" + ls[_row(ls, "imu", 2)][3:]), "row_type 'camera'"),
    (lambda ls: ls.__setitem__(_row(ls, "imu", 2), _set(ls[_row(ls, "imu", 2)], 9, "abc")), "ax = 'abc' is not a number"),
    (lambda ls: ls.__setitem__(_row(ls, "imu", 2), _set(ls[_row(ls, "imu", 2)], 6, "nan")), "gx is NaN or infinite"),
    (lambda ls: ls.__setitem__(_row(ls, "imu", 3), _set(ls[_row(ls, "imu", 3)], 1, "1403715273.0")), "imu t_abs does not increase"),
    (lambda ls: ls.__setitem__(_row(ls, "vision_feature", 3), _set(ls[_row(ls, "vision_feature", 3)], 18, "")), "u_norm = '' is not a number"),
    (lambda ls: ls.__setitem__(_row(ls, "vision_feature", 3), _set(ls[_row(ls, "vision_feature", 3)], 5, "0")), "landmark_id = '0' must be an integer >= 1"),
    (lambda ls: ls.__setitem__(_row(ls, "vision_feature", 3), _set(ls[_row(ls, "vision_feature", 3)], 4, "1.5")), "frame_idx = '1.5' must be an integer"),
    (lambda ls: ls.__setitem__(_row(ls, "vision_feature", 3), _set(ls[_row(ls, "vision_feature", 3)], 1, "1403715273.3")), "t_abs differs from the other rows of frame 0"),
    (lambda ls: ls.__setitem__(_row(ls, "vision_feature", 3), _set(ls[_row(ls, "vision_feature", 3)], 5, "1")), "landmark 1 is observed twice in frame 0"),
    (lambda ls: ls.__setitem__(_row(ls, "meta", 50), _set(ls[_row(ls, "meta", 50)], 21, "0.9")), "the T_ci quaternion has norm"),
    (lambda ls: ls.__setitem__(_row(ls, "meta", 45), _set(ls[_row(ls, "meta", 45)], 20, "T_ci_other")), "no meta row T_ci_tx"),
])
def test_csv_faults(tmp_path, lines, edit, message):
    ls = list(lines)
    edit(ls)
    p = _write(tmp_path, ls)
    with pytest.raises(DatasetFileError, match=message) as e:
        read_euroc_csv(p)
    text = str(e.value)
    assert str(p) in text and "\n" not in text
    if "no meta row" not in message:
        assert "line " in text


def test_frame_gap_and_order(tmp_path, lines):
    frames = [i for i, line in enumerate(lines) if line.startswith("vision_feature,") and line.split(",")[4] == "2"]
    ls = [line for i, line in enumerate(lines) if i not in frames]  # frame 2 is missing
    with pytest.raises(DatasetFileError, match=r"line \d+: frames must be numbered 0, 1, 2, ... without a gap"):
        read_euroc_csv(_write(tmp_path, ls))
    ls = list(lines)
    i = _row(ls, "vision_feature", 30)
    ls[i] = _set(ls[i], 4, "0")
    with pytest.raises(DatasetFileError, match="frame_idx goes back"):
        read_euroc_csv(_write(tmp_path, ls))


def test_frame_time_must_be_an_imu_time(tmp_path, lines):
    ls = list(lines)
    for i, line in enumerate(ls):
        if line.startswith("vision_feature,") and line.split(",")[4] == "3":
            ls[i] = _set(line, 1, "1403715273.4143")
    with pytest.raises(DatasetFileError, match="frame 3's time 1403715273.414300 is no IMU time"):
        read_euroc_csv(_write(tmp_path, ls))


def test_truncated_and_missing(tmp_path, lines):
    p = tmp_path / (CSV + ".xz")
    p.write_bytes(lzma.compress("\n".join(lines).encode())[:300])
    with pytest.raises(DatasetFileError, match="cannot be read"):
        read_euroc_csv(p)
    with pytest.raises(DatasetFileError, match="no such file"):
        read_euroc_csv(tmp_path / "nothing.csv")


@pytest.mark.parametrize("edit, message", [
    (lambda ls: ls.__setitem__(3, " ".join(ls[3].split()[:7])), "line 4: expected 8 numbers"),
    (lambda ls: ls.__setitem__(3, ls[3].replace(ls[3].split()[2], "x", 1)), "line 4: 'x' is not a number"),
    (lambda ls: ls.__setitem__(3, ls[3].replace(ls[3].split()[1], "inf", 1)), "line 4: a value is NaN or infinite"),
    (lambda ls: ls.__setitem__(3, ls[1]), "line 4: the timestamp does not increase"),
])
def test_groundtruth_faults(tmp_path, edit, message):
    ls = _shipped(GT)[:10]
    edit(ls)
    p = _write(tmp_path, ls, GT)
    with pytest.raises(DatasetFileError, match=message) as e:
        read_euroc_groundtruth(p)
    assert str(p) in str(e.value)
    with pytest.raises(DatasetFileError, match="holds no ground truth"):
        read_euroc_groundtruth(_write(tmp_path, ["# only a comment"], GT))


def test_groundtruth_reads_positions_only(tmp_path):
    t, p = read_euroc_groundtruth(_write(tmp_path, _shipped(GT)[:5], GT))
    assert p.shape == (4, 3) and np.allclose(p[0], [0.8687393558, 2.2070275302, 0.9257726725])
    assert np.allclose(t[0], 1403715274.312143104, rtol=0, atol=1e-6)


def test_folder_faults(tmp_path, lines):
    with pytest.raises(DatasetFileError, match="is not a folder"):
        load_visual_inertial_stream(tmp_path / "none")
    _write(tmp_path, lines)
    with pytest.raises(DatasetFileError, match=f"has no {GT}"):
        load_visual_inertial_stream(tmp_path)
    gt = _shipped(GT)[:3]
    gt[1] = "1403715273262143104 1 2 3 1 0 0 0"
    gt[2] = "1403715273282143104 1 2 3 1 0 0 0"  # 20 ms off every frame
    _write(tmp_path, gt, GT)
    with pytest.raises(DatasetFileError, match="ground-truth row 2 .* is no frame's time"):
        load_visual_inertial_stream(tmp_path)

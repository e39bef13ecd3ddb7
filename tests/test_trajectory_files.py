"""netfeat.io.trajectories: TUM, KITTI and EuRoC files round-trip exactly, evo reads what netfeat writes,
and every malformed file is one TrajectoryFileError line."""

from __future__ import annotations

import gzip
import lzma
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from netfeat.errors import InputError
from netfeat.io.trajectories import (
    TrajectoryFileError,
    read_euroc_groundtruth,
    read_kitti,
    read_tum,
    write_kitti,
    write_tum,
)

EUROC = Path(__file__).resolve().parents[2] / "shared" / "data" / "euroc_v1_01" / "groundtruth_first31s.txt"


def _trajectory(rng: np.random.Generator, K: int = 25):
    """Random rotations, positions and increasing Unix-like stamps (large values must survive)."""
    R = Rotation.random(K, random_state=rng.integers(1 << 31)).as_matrix()
    t = rng.normal(0, 50.0, (K, 3))
    times = 1.7e9 + np.cumsum(rng.uniform(0.01, 0.2, K))
    return times, R, t


def test_tum_round_trip_is_exact_in_positions_and_stamps(tmp_path, rng):
    times, R, t = _trajectory(rng)
    write_tum(tmp_path / "x.tum", times, R, t)
    t2, R2, x2 = read_tum(tmp_path / "x.tum")
    assert np.array_equal(t2, times) and np.array_equal(x2, t)  # repr: bit for bit
    np.testing.assert_allclose(R2, R, atol=1e-14)


def test_tum_positions_only_writes_the_identity_orientation(tmp_path):
    write_tum(tmp_path / "p.tum", [0.0, 0.5], None, [[1.0, 2.0, 3.0], [4.0, 5.0, 6.5]])
    lines = (tmp_path / "p.tum").read_text().splitlines()
    assert lines[0].startswith("#") and lines[2] == "0.5 4.0 5.0 6.5 0 0 0 1"
    _, R, _ = read_tum(tmp_path / "p.tum")
    assert np.array_equal(R, np.stack([np.eye(3)] * 2))


def test_kitti_round_trip_is_exact(tmp_path, rng):
    _, R, t = _trajectory(rng)
    write_kitti(tmp_path / "x.kitti", R, t)
    R2, t2 = read_kitti(tmp_path / "x.kitti")
    assert np.array_equal(R2, R) and np.array_equal(t2, t)


def test_evo_reads_what_netfeat_writes(tmp_path, rng):
    from evo.tools import file_interface

    times, R, t = _trajectory(rng)
    write_tum(tmp_path / "x.tum", times, R, t)
    write_kitti(tmp_path / "x.kitti", R, t)
    tum = file_interface.read_tum_trajectory_file(str(tmp_path / "x.tum"))
    kit = file_interface.read_kitti_poses_file(str(tmp_path / "x.kitti"))
    assert np.array_equal(tum.timestamps, times) and np.array_equal(tum.positions_xyz, t)
    np.testing.assert_allclose(np.stack([p[:3, :3] for p in tum.poses_se3]), R, atol=1e-12)
    np.testing.assert_array_equal(np.stack([p[:3, :4] for p in kit.poses_se3]), np.concatenate([R, t[:, :, None]], 2))


def test_netfeat_reads_what_evo_writes(tmp_path, rng):
    from evo.core.trajectory import PoseTrajectory3D
    from evo.tools import file_interface

    times, R, t = _trajectory(rng)
    q_wxyz = np.roll(Rotation.from_matrix(R).as_quat(), 1, axis=1)
    file_interface.write_tum_trajectory_file(str(tmp_path / "e.tum"), PoseTrajectory3D(t, q_wxyz, times))
    t2, R2, x2 = read_tum(tmp_path / "e.tum")
    np.testing.assert_allclose(t2, times, rtol=1e-12)
    np.testing.assert_allclose(x2, t, atol=1e-6)
    np.testing.assert_allclose(R2, R, atol=1e-6)


def _euroc_csv(times_ns, R, t) -> str:
    q = Rotation.from_matrix(R).as_quat()  # x y z w
    lines = ["#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z [], "
             "v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x, b_w_RS_S_y, b_w_RS_S_z, "
             "b_a_RS_S_x, b_a_RS_S_y, b_a_RS_S_z"]
    for ns, tk, qk in zip(times_ns, t, q):
        cells = [str(ns)] + [repr(float(v)) for v in (*tk, qk[3], qk[0], qk[1], qk[2])] + ["0.0"] * 9
        lines.append(",".join(cells))
    return "\n".join(lines) + "\n"


def test_euroc_csv_reads_stamps_exactly_and_the_quaternion_as_wxyz(tmp_path, rng):
    _, R, t = _trajectory(rng, 12)
    ns = 1403715274312143104 + 5_000_000 * np.arange(12)  # beyond float64's integer precision
    (tmp_path / "data.csv").write_text(_euroc_csv(ns, R, t))
    times, R2, t2 = read_euroc_groundtruth(tmp_path / "data.csv")
    exact = [Fraction(int(n), 10**9) for n in ns]  # float64 seconds near 1.4e9 hold 2.4e-7 s: rounded once
    assert all(abs(Fraction(float(a)) - b) <= Fraction(1, 2**23) for a, b in zip(times, exact))
    assert np.array_equal(t2, t)
    np.testing.assert_allclose(R2, R, atol=1e-14)


def test_euroc_quaternion_order_permutes_the_attitude_columns(tmp_path, rng):
    _, R, t = _trajectory(rng, 6)
    ns = 10**18 - 10 + np.arange(6)
    q = Rotation.from_matrix(R).as_quat()  # x y z w, written as the shipped file holds them: z x y w
    rows = [f"{n} {' '.join(repr(float(v)) for v in (*tk, qk[2], qk[0], qk[1], qk[3]))}" for n, tk, qk in zip(ns, t, q)]
    (tmp_path / "gt.txt").write_text("#timestamp [ns] x y z qw qx qy qz\n" + "\n".join(rows) + "\n")
    _, R2, _ = read_euroc_groundtruth(tmp_path / "gt.txt", quaternion_order="zxyw")
    np.testing.assert_allclose(R2, R, atol=1e-14)
    _, R3, _ = read_euroc_groundtruth(tmp_path / "gt.txt")
    assert np.abs(R3 - R).max() > 0.1  # as labelled, the attitude is another one


@pytest.mark.skipif(not EUROC.is_file(), reason="the shared EuRoC copy is not on this machine")
def test_the_shipped_euroc_ground_truth_reads():
    times, R, t = read_euroc_groundtruth(EUROC)
    assert len(times) == 600 and np.all(np.diff(times) > 0)
    assert abs(np.diff(times).mean() - 0.05) < 1e-3  # 20 Hz
    np.testing.assert_allclose(t[0], [0.8687393558, 2.2070275302, 0.9257726725])


@pytest.mark.parametrize("suffix, opener", [(".xz", lzma.open), (".gz", gzip.open)])
def test_compressed_files_read_like_plain_ones(tmp_path, rng, suffix, opener):
    times, R, t = _trajectory(rng, 5)
    write_kitti(tmp_path / "x.kitti", R, t)
    with opener(tmp_path / f"x.kitti{suffix}", "wb") as fh:
        fh.write((tmp_path / "x.kitti").read_bytes())
    R2, t2 = read_kitti(tmp_path / f"x.kitti{suffix}")
    assert np.array_equal(R2, R) and np.array_equal(t2, t)


BAD_TUM = [
    ("", "no data line"),
    ("0 1 2 3 0 0 0\n", "line 1: expected 8 numbers"),
    ("0 1 2 3 0 0 0 1\n0 1 2 3 x 0 0 1\n", "line 2: 'x' is not a number"),
    ("0 1 2 nan 0 0 0 1\n", "line 1: a value is NaN"),
    ("0 1 2 3 0 0 0 1\n0 1 2 3 0 0 0 1\n", "line 2: the timestamp does not increase"),
    ("0 1 2 3 0 0 0 2\n", "line 1: the quaternion has norm 2"),
]


@pytest.mark.parametrize("text, match", BAD_TUM)
def test_malformed_tum_files_are_one_line_errors(tmp_path, text, match):
    (tmp_path / "x.tum").write_text(text)
    with pytest.raises(TrajectoryFileError, match=match) as exc:
        read_tum(tmp_path / "x.tum")
    assert "\n" not in str(exc.value) and isinstance(exc.value, InputError)


@pytest.mark.parametrize("text, match", [
    ("2 0 0 0 0 1 0 0 0 0 1 0\n", "line 1: the 3x3 part is not a rotation"),
    ("1 0 0 0 0 1 0 0 0 0 1\n", "expected 12 numbers"),
])
def test_malformed_kitti_files_are_one_line_errors(tmp_path, text, match):
    (tmp_path / "x.kitti").write_text(text)
    with pytest.raises(TrajectoryFileError, match=match):
        read_kitti(tmp_path / "x.kitti")


@pytest.mark.parametrize("text, match", [
    ("1.5e18 0 0 0 1 0 0 0\n", "not a whole number of nanoseconds"),
    ("-5 0 0 0 1 0 0 0\n", "not a whole number of nanoseconds"),
    ("5 0 0 0 1 0 0 0\n5 0 0 0 1 0 0 0\n", "line 2: the timestamp does not increase"),
    ("5,0,0,0,1,0,0\n", "expected 8 numbers or more"),
])
def test_malformed_euroc_files_are_one_line_errors(tmp_path, text, match):
    (tmp_path / "gt.csv").write_text(text)
    with pytest.raises(TrajectoryFileError, match=match):
        read_euroc_groundtruth(tmp_path / "gt.csv")


def test_bad_paths_and_orders_are_refused(tmp_path):
    for path in (None, b"x.tum", 3):
        with pytest.raises(TrajectoryFileError, match="str or os.PathLike"):
            read_tum(path)  # type: ignore[arg-type]
    with pytest.raises(TrajectoryFileError, match="no such file"):
        read_kitti(tmp_path / "missing.kitti")
    (tmp_path / "bad.gz").write_bytes(b"\x1f\x8b\x08\x00garbage")
    with pytest.raises(TrajectoryFileError, match="cannot be read"):
        read_kitti(tmp_path / "bad.gz")
    with pytest.raises(TrajectoryFileError, match="permutation"):
        read_euroc_groundtruth(tmp_path / "x.csv", quaternion_order="wxy")


def test_writers_refuse_bad_trajectories_and_leave_nothing(tmp_path, rng):
    times, R, t = _trajectory(rng, 4)
    R_bad = R.copy()
    R_bad[1] *= 2.0
    for call, match in ((lambda p: write_tum(p, times, R_bad, t), "not a rotation"),
                        (lambda p: write_tum(p, times[:3], R, t), "one per"),
                        (lambda p: write_kitti(p, R[:3], t), "shape"),
                        (lambda p: write_kitti(p, None, t), "needs orientations")):
        with pytest.raises(TrajectoryFileError, match=match):
            call(tmp_path / "out.txt")
        assert not list(tmp_path.iterdir())

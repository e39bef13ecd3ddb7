"""Trajectory metrics of the stereo study against evo, invariances, and the files evo reads."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from netfeat.datasets import load_kitti00
from netfeat.estimation.metrics import ate, rpe, umeyama
from netfeat.io.trajectories import write_kitti, write_tum
from netfeat.models.geometry import skew


def _expm(w):
    th = np.linalg.norm(w)
    W = skew(w)
    return np.eye(3) + np.sin(th) / th * W + (1 - np.cos(th)) / th**2 * W @ W


@pytest.fixture(scope="module")
def trajectories():
    """The ground truth and a drifting estimate of it (rotation and position errors that grow)."""
    s = load_kitti00()
    rng = np.random.default_rng(0)
    K = s.frames
    drift = np.cumsum(rng.normal(scale=[0.002, 0.004, 0.001], size=(K, 3)), axis=0)
    R = np.stack([_expm(d) @ r for d, r in zip(drift, s.truth_rotation)])
    t = s.truth_translation + np.cumsum(rng.normal(scale=0.03, size=(K, 3)), axis=0)
    return s, R, t


def _evo(times, R, t):
    from evo.core import trajectory
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(R).as_quat()[:, [3, 0, 1, 2]]  # evo: w x y z
    return trajectory.PoseTrajectory3D(positions_xyz=t.copy(), orientations_quat_wxyz=q, timestamps=times.copy())


def test_ate_matches_evo_ape_with_se3_alignment(trajectories):
    from evo.core import metrics

    s, R, t = trajectories
    ref, est = _evo(s.times, s.truth_rotation, s.truth_translation), _evo(s.times, R, t)
    est = copy.deepcopy(est)
    est.align(ref, correct_scale=False)
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((ref, est))
    ours = ate(t, s.truth_translation)
    assert ours == pytest.approx(ape.get_statistic(metrics.StatisticsType.rmse), rel=1e-9)
    assert ours > 0.05  # the estimate does drift: the comparison is not between zeros


def test_rpe_translation_matches_evo_rpe_over_10_frames(trajectories):
    from evo.core import metrics

    s, R, t = trajectories
    ref, est = _evo(s.times, s.truth_rotation, s.truth_translation), _evo(s.times, R, t)
    rp = metrics.RPE(metrics.PoseRelation.translation_part, delta=10, delta_unit=metrics.Unit.frames, all_pairs=True)
    rp.process_data((ref, est))
    ours = rpe(R, t, s.truth_rotation, s.truth_translation, 10)
    # evo goes through quaternions, which make KITTI's rotations (orthonormal to the printed 1e-6)
    # exactly orthonormal: the segment errors agree to about 1e-7 relative, not to rounding.
    np.testing.assert_allclose(ours.translation_m, rp.error, rtol=1e-5)
    rr = metrics.RPE(metrics.PoseRelation.rotation_angle_deg, delta=10, delta_unit=metrics.Unit.frames, all_pairs=True)
    rr.process_data((ref, est))
    np.testing.assert_allclose(ours.rotation_deg_per_m, np.mean(rr.error / ours.length_m), rtol=1e-6)
    assert ours.translation_percent == pytest.approx(100 * np.mean(rp.error / ours.length_m), rel=1e-5)


def test_metrics_are_invariant_to_a_rigid_transform_of_the_estimate(trajectories):
    s, R, t = trajectories
    Q, c = _expm(np.array([0.3, -1.0, 0.2])), np.array([5.0, -2.0, 40.0])
    R2, t2 = Q @ R, t @ Q.T + c
    assert ate(t2, s.truth_translation) == pytest.approx(ate(t, s.truth_translation), rel=1e-9)
    a, b = rpe(R, t, s.truth_rotation, s.truth_translation), rpe(R2, t2, s.truth_rotation, s.truth_translation)
    assert a.translation_percent == pytest.approx(b.translation_percent, rel=1e-9)
    assert a.rotation_deg_per_m == pytest.approx(b.rotation_deg_per_m, rel=1e-6)
    assert ate(s.truth_translation @ Q.T + c, s.truth_translation) < 1e-9


def test_umeyama_recovers_a_planted_rigid_transform():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(30, 3))
    Q, c = _expm(np.array([0.5, 0.1, -2.0])), np.array([1.0, 2.0, 3.0])
    Qh, ch = umeyama(x, x @ Q.T + c)
    np.testing.assert_allclose(Qh, Q, atol=1e-12)
    np.testing.assert_allclose(ch, c, atol=1e-12)


def test_tum_and_kitti_files_read_back_in_evo(trajectories, tmp_path):
    from evo.tools import file_interface

    s, R, t = trajectories
    write_tum(tmp_path / "est.tum", s.times, R, t)
    write_kitti(tmp_path / "est.kitti", R, t)
    tum = file_interface.read_tum_trajectory_file(str(tmp_path / "est.tum"))
    kit = file_interface.read_kitti_poses_file(str(tmp_path / "est.kitti"))
    np.testing.assert_allclose(tum.positions_xyz, t, atol=1e-8)
    np.testing.assert_allclose(kit.poses_se3[5][:3, :3], R[5], atol=1e-8)
    np.testing.assert_allclose(tum.timestamps, s.times, atol=1e-8)
    np.testing.assert_allclose(np.stack([p[:3, :3] for p in tum.poses_se3]), R, atol=1e-8)

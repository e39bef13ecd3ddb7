"""The visual-inertial estimator: its pieces against closed forms, iSAM2 against batch Levenberg-Marquardt
on the same graph, failures counted, and no ground truth in the loop."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

gtsam = pytest.importorskip("gtsam")

from netfeat.datasets import load_euroc_v1_01  # noqa: E402
from netfeat.errors import ConfigError  # noqa: E402
from netfeat.estimation.inertial import gravity_rotation, triangulate_rays  # noqa: E402
from netfeat.estimation.vio import VIOSettings, VisualInertialISAM2  # noqa: E402
from netfeat.experiments.vio.study import score_run  # noqa: E402
from netfeat.streams.vio import run_vio  # noqa: E402


@pytest.fixture(scope="module")
def stream():
    return load_euroc_v1_01()


def short(stream, frames: int):
    """The first ``frames`` frames of the stream (and the IMU and ground truth up to them)."""
    obs = stream.frame < frames
    imu = stream.imu_time <= stream.times[frames - 1] + 1e-9
    gt = stream.truth_frames < frames
    return dataclasses.replace(stream, times=stream.times[:frames], frame=stream.frame[obs],
                               landmark=stream.landmark[obs], uv=stream.uv[obs], imu_time=stream.imu_time[imu],
                               gyro=stream.gyro[imu], accel=stream.accel[imu], truth_frames=stream.truth_frames[gt],
                               truth_position=stream.truth_position[gt])


def make(stream, **kw):
    return VisualInertialISAM2(stream.times, stream.imu_time, stream.gyro, stream.accel, stream.body_R_camera,
                               stream.body_t_camera, stream.noise, VIOSettings(**kw) if kw else None)


def test_gravity_rotation_levels_the_specific_force():
    rng = np.random.default_rng(0)
    for _ in range(20):
        f = rng.normal(size=3) * 5
        R = gravity_rotation(f)
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-12) and np.isclose(np.linalg.det(R), 1)
        assert np.allclose(R @ f / np.linalg.norm(f), [0, 0, 1], atol=1e-12)
        assert abs(R[1, 0]) < 1e-12 and R[0, 0] >= 0  # yaw removed: body x projects on world +x


def test_triangulate_rays_exact_on_noiseless_rays():
    rng = np.random.default_rng(1)
    y = rng.normal(size=3) * 3
    c = rng.normal(size=(5, 3))
    b = (y - c) / np.linalg.norm(y - c, axis=1, keepdims=True)
    assert np.allclose(triangulate_rays(c, b), y, atol=1e-10)


def test_predict_equals_gtsam_preintegration(stream):
    est = make(stream)
    ptr = np.searchsorted(stream.frame, np.arange(stream.frames + 1))
    for k in range(160):
        est.add_frame(k, stream.landmark[ptr[k]:ptr[k + 1]], stream.uv[ptr[k]:ptr[k + 1]], None, k < 98)
    frames = [160, 162, 166, 170]
    R, t = est.predict(frames)
    nav, bias = est._state
    for n, f in enumerate(frames):
        pim = gtsam.PreintegratedCombinedMeasurements(est.params, bias)
        for i in range(est.frame_imu[est._state_frame], est.frame_imu[f]):
            pim.integrateMeasurement(stream.accel[i], stream.gyro[i], stream.imu_time[i + 1] - stream.imu_time[i])
        P = pim.predict(nav, bias).pose()
        assert np.allclose(P.translation(), t[n], atol=1e-6) and np.allclose(P.rotation().matrix(), R[n], atol=1e-5)


@pytest.mark.slow
def test_isam2_agrees_with_batch_lm_on_the_same_graph(stream):
    """After 200 frames (4.9 s static, then motion), batch LM from iSAM2's estimate on iSAM2's own graph.

    Measured (2026-12-22): median pose shift 1.5 mm, the largest 9.1 mm (the newest keyframe, which
    iSAM2 has relinearized least), graph error 208.8 against LM's 193.9 (7.6% above).
    """
    s = short(stream, 200)
    run_est = make(s)
    from netfeat.streams.vio import is_still
    from netfeat.streams.vio_planner import VIOPlanner

    planner = VIOPlanner(s, 10, run_est.s.pixel_sigma, 2)
    for k in range(s.frames):
        rows = planner.rows(k)
        run_est.add_frame(k, s.landmark[rows], s.uv[rows], None, is_still(planner, k))
    assert not run_est.failed and run_est.landmarks > 20
    graph, est = run_est.isam.getFactorsUnsafe(), run_est.isam.calculateEstimate()
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(50)
    batch = gtsam.LevenbergMarquardtOptimizer(graph, est, params).optimize()
    assert graph.error(batch) <= graph.error(est) + 1e-9
    X = gtsam.symbol_shorthand.X
    shift = [np.linalg.norm(batch.atPose3(X(k)).translation() - est.atPose3(X(k)).translation())
             for k in range(run_est.init_frame, s.frames, 2)]
    assert np.median(shift) < 3e-3 and max(shift) < 1.5e-2
    assert graph.error(est) < 1.1 * graph.error(batch)


class _Broken:
    """iSAM2 whose update fails as GTSAM's does on an indeterminate system."""

    def __init__(self, isam):
        self._isam = isam

    def update(self, *args):
        raise RuntimeError("Indeterminant linear system detected while working near variable 7")

    def __getattr__(self, name):
        return getattr(self._isam, name)


def test_failure_is_counted_not_raised(stream, monkeypatch):
    s = short(stream, 60)
    est = make(s)
    ptr = np.searchsorted(s.frame, np.arange(s.frames + 1))
    for k in range(s.frames):
        if k == 40:
            monkeypatch.setattr(est, "isam", _Broken(est.isam))
        est.add_frame(k, s.landmark[ptr[k]:ptr[k + 1]], s.uv[ptr[k]:ptr[k + 1]], None, True)
    assert est.failed and est.failure.startswith("frame 40: RuntimeError: Indeterminant")
    R, t = est.trajectory()
    assert R.shape == (60, 3, 3) and np.all(np.isfinite(t))  # after the failure: IMU propagation


def test_frames_in_order_and_settings_checked(stream):
    from netfeat.estimation import STREAM_ESTIMATORS, StreamEstimator

    est = make(stream)
    assert isinstance(est, StreamEstimator) and type(est) is STREAM_ESTIMATORS["vio-isam2"]
    with pytest.raises(ConfigError, match="expected frame 0, got 3"):
        est.add_frame(3)
    with pytest.raises(ConfigError, match="'gate_px' must be a positive finite number"):
        VIOSettings(gate_px=0)


class _NoTruth:
    """The stream with its ground truth unreadable: any access fails the test."""

    def __init__(self, stream):
        self._s = stream

    def __getattr__(self, name):
        if name.startswith("truth"):
            raise AssertionError(f"the loop read the ground truth ({name})")
        return getattr(self._s, name)


@pytest.mark.parametrize("method", ["leverage", pytest.param("all", marks=pytest.mark.slow)])
def test_the_loop_never_reads_ground_truth(stream, method):
    s = short(stream, 140)
    run = run_vio(_NoTruth(s), method, 4, seed=0, horizon=6)
    again = run_vio(s, method, 4, seed=0, horizon=6)
    assert np.array_equal(run.causal[1], again.causal[1])
    assert score_run(run, s)["ate_m"] is not None  # scoring, afterwards, does read it


def test_without_gtsam_the_stream_estimators_say_which_needs_it(stream, monkeypatch):
    """The refusal names the estimator that needs GTSAM (it named the case study's "isam2" before)."""
    import netfeat.estimation.gtsam_support as support
    from netfeat.estimation.stereo import StereoISAM2

    monkeypatch.setattr(support, "gtsam_available", lambda: False)
    with pytest.raises(ConfigError, match=r"^The visual-inertial estimator \(netfeat vio\) needs GTSAM: pip install") as info:
        make(stream)
    assert "\n" not in str(info.value)
    with pytest.raises(ConfigError, match=r"^The stereo estimator \(netfeat stereo\) needs GTSAM"):
        StereoISAM2(None)  # refused before the calibration is read

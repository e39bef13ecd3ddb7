"""The stream fixed-lag smoother (``stereo-fixed-lag``, GTSAM's IncrementalFixedLagSmoother): batch Levenberg-Marquardt
on the factors its window holds, the window it promises, landmarks that leave and return, the lag in frames or
seconds, and its one-line refusals."""

from __future__ import annotations

import numpy as np
import pytest

from netfeat.errors import InputError
from netfeat.estimation import STREAM_ESTIMATORS, StreamEstimator, make_stream_estimator
from netfeat.models.stereo import StereoCalibration, camera_points

gtsam = pytest.importorskip("gtsam")

from netfeat.estimation.stream_fixed_lag import STREAM_LAG_FRAMES, StereoFixedLag  # noqa: E402

CAL = StereoCalibration(718.856, 718.856, 0.0, 607.1928, 185.2157, 0.5371657190)


def _scene(frames: int, rng: np.random.Generator, noise_px: float = 0.5):
    """A camera driving forward 1 m a frame, turning 0.02 rad a frame, past 400 points; noisy stereo observations."""
    pts = np.column_stack([rng.uniform(-20, 20, 400), rng.uniform(-3, 3, 400), rng.uniform(5, 70, 400)])
    R, t, obs = [], [], []
    for k in range(frames):
        a = 0.02 * k
        Rk = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
        tk = np.array([0.0, 0.0, float(k)])
        q = camera_points(Rk, tk, pts)
        uv = CAL.project(q)
        ok = (q[:, 2] > 3) & (uv[:, 1] >= 0) & (uv[:, 0] < 1241) & (uv[:, 2] >= 0) & (uv[:, 2] < 376)
        z = uv[ok] + noise_px * rng.standard_normal((int(ok.sum()), 3))
        R.append(Rk)
        t.append(tk)
        obs.append((np.flatnonzero(ok), z, q[ok]))
    return np.array(R), np.array(t), obs


def _feed(est, R, t, obs, frames=None, drop=lambda k, lm: np.zeros(len(lm), bool)):
    """Every frame with its observations (less ``drop``); the guess is the last estimate moved by the true step."""
    for i, k in enumerate(range(len(R)) if frames is None else frames):
        lm, uv, q = obs[k]
        keep = ~drop(k, lm)
        if i == 0:
            guess, motion = (R[k], t[k]), None
        else:
            j = (frames[i - 1] if frames is not None else k - 1)
            Rl, tl = est.estimate(j)
            motion = (R[j].T @ R[k], R[j].T @ (t[k] - t[j]))
            guess = (Rl @ motion[0], tl + Rl @ motion[1])
        est.add_frame(k, guess[0], guess[1], motion, lm[keep], uv[keep], q[keep], np.full(int(keep.sum()), k))


def _converge(est, updates: int = 30):
    """More smoother updates without new factors, until nothing relinearizes (iSAM2 takes one step per update)."""
    for _ in range(updates):
        est.isam.update(gtsam.NonlinearFactorGraph(), gtsam.Values())


def _lm(graph, start):
    params = gtsam.LevenbergMarquardtParams()
    params.setRelativeErrorTol(1e-14)
    params.setAbsoluteErrorTol(1e-14)
    params.setMaxIterations(200)
    return gtsam.LevenbergMarquardtOptimizer(graph, start, params).optimize()


def test_fixed_lag_is_a_registered_stream_estimator():
    est = make_stream_estimator("stereo-fixed-lag", CAL, sigma=1.0, lag=3)
    assert isinstance(est, StreamEstimator) and type(est) is STREAM_ESTIMATORS["stereo-fixed-lag"]
    assert est.lag == 3.0 and est.failed is False and est.landmarks == 0
    assert make_stream_estimator("stereo-fixed-lag", CAL).lag == STREAM_LAG_FRAMES


def _poses(values, frames):
    return [values.atPose3(gtsam.symbol("x", k)) for k in frames]


def _largest_gap(a, b) -> tuple[float, float]:
    """Largest translation (m) and rotation (rad) difference between two lists of Pose3."""
    dt = max(float(np.abs(p.translation() - q.translation()).max()) for p, q in zip(a, b))
    dr = max(float(np.linalg.norm(gtsam.Rot3.Logmap(p.rotation().between(q.rotation())))) for p, q in zip(a, b))
    return dt, dr


@pytest.mark.slow
@pytest.mark.parametrize("seed, lag", [(0, 3), (1, 5), (2, 8), (3, 10)])
def test_window_estimate_is_the_batch_solution_of_the_window_factors(seed, lag):
    """25 noisy frames, converged: the window's poses are the batch solution of the factors the smoother holds.

    The batch solution: every factor of ``window_factors()`` (the window's stereo, motion and prior factors and
    GTSAM's linear marginal factors) linearized at the smoother's linearization point and solved at once (one
    sparse elimination of the whole window); measured equal to the smoother's to the last bit, asserted at 1e-9.

    Batch Levenberg-Marquardt on the same factors is *not* equal: it relinearizes the variables on the marginal
    factors, which GTSAM's smoother holds at their linearization point for good (``fixedVariables_``), and lands
    3-13 cm from the smoother on these seeds, farther from the full-history optimum than the smoother is
    (see :func:`test_fixed_lag_is_close_to_full_history_lm`); it is checked to be a lower point of the window's
    error, no closer.
    """
    R, t, obs = _scene(25, np.random.default_rng(seed))
    est = StereoFixedLag(CAL, sigma=0.5, lag=lag)
    _feed(est, R, t, obs)
    _converge(est)
    window = est.isam.calculateBestEstimate()
    in_window = [k for k in est.frame_ids if window.exists(gtsam.symbol("x", k))]
    assert in_window == list(range(25 - lag - 1, 25))  # the window: the newest lag + 1 frames
    graph, lin = est.window_factors(), est.isam.smoother.getLinearizationPoint()
    batch = lin.retract(graph.linearize(lin).optimize())
    dt, dr = _largest_gap(_poses(window, in_window), _poses(batch, in_window))
    assert dt <= 1e-9 and dr <= 1e-9, (dt, dr)
    v = _lm(graph, window)
    assert graph.error(v) <= graph.error(window)


@pytest.mark.slow
@pytest.mark.parametrize("seed, lag", [(0, 3), (1, 5), (2, 8), (3, 10)])
def test_fixed_lag_is_close_to_full_history_lm(seed, lag):
    """The window's poses against batch LM on every factor given (what full-history iSAM2 holds): the fixed-lag
    approximation.  Measured 1.1-1.7 cm on these seeds at 0.5 px of noise (the poses' own error against the truth
    is 0.7-2.9 cm), asserted at 3 cm."""
    R, t, obs = _scene(25, np.random.default_rng(seed))
    fl, full = StereoFixedLag(CAL, sigma=0.5, lag=lag), make_stream_estimator("stereo-isam2", CAL, sigma=0.5)
    _feed(fl, R, t, obs)
    _feed(full, R, t, obs)
    _converge(fl)
    v = _lm(full.isam.getFactorsUnsafe(), full.isam.calculateEstimate())
    window = fl.isam.calculateBestEstimate()
    in_window = [k for k in fl.frame_ids if window.exists(gtsam.symbol("x", k))]
    dt, _ = _largest_gap(_poses(window, in_window), _poses(v, in_window))
    assert dt <= 0.03, dt
    _, tf = fl.trajectory()
    assert np.abs(tf - t).max() <= 0.2  # the frames that left the window too


@pytest.mark.slow
def test_lag_in_seconds_is_the_lag_in_frames_at_a_constant_rate():
    """Frames 0.5 s apart: lag_seconds = 2.5 keeps the same window as lag = 5, so the same estimate, bit for bit."""
    R, t, obs = _scene(15, np.random.default_rng(5))
    a = make_stream_estimator("stereo-fixed-lag", CAL, lag=5)
    b = make_stream_estimator("stereo-fixed-lag", CAL, lag_seconds=2.5, times=0.5 * np.arange(15))
    _feed(a, R, t, obs)
    _feed(b, R, t, obs)
    (Ra, ta), (Rb, tb) = a.trajectory(), b.trajectory()
    assert np.array_equal(ta, tb) and np.array_equal(Ra, Rb)
    c = make_stream_estimator("stereo-fixed-lag", CAL, lag_seconds=2.4, times=0.5 * np.arange(15))
    _feed(c, R, t, obs)
    assert len([k for k in c.window_keys() if gtsam.Symbol(k).chr() == ord("x")]) == 5  # 2.4 s holds one frame less


def test_landmarks_leave_the_window_and_return():
    """Lag 1; points 0-149 unseen in frames 3-6: they leave the window and re-enter as new variables at frame 7;
    an observation handed late for a frame outside the window is left out, not a GTSAM error."""
    R, t, obs = _scene(12, np.random.default_rng(6))
    est = StereoFixedLag(CAL, lag=1)
    _feed(est, R, t, obs, drop=lambda k, lm: (lm < 150) & (3 <= k <= 6))
    assert est.reentered > 0 and est.outside == 0
    keys = est.window_keys()
    assert len([k for k in keys if gtsam.Symbol(k).chr() == ord("x")]) == 2
    assert est.landmarks == len([k for k in keys if gtsam.Symbol(k).chr() == ord("l")]) > 0
    lm, uv, q = obs[2]  # frame 2's observations handed at frame 12, with frame 12's own
    lm12, uv12, q12 = _scene(13, np.random.default_rng(6))[2][12]
    Rl, tl = est.estimate(11)
    est.add_frame(12, Rl, tl + Rl @ np.array([0, 0, 1.0]), (np.eye(3), np.array([0, 0, 1.0])),
                  np.r_[lm, lm12], np.r_[uv, uv12], np.r_[q, q12], np.r_[np.full(len(lm), 2), np.full(len(lm12), 12)])
    assert est.outside == len(lm) and not est.failed
    Rf, tf = est.trajectory()
    assert Rf.shape == (13, 3, 3) and np.abs(tf[:12] - t).max() <= 0.5
    assert np.array_equal(est.estimate(0)[1], tf[0])  # a frame that left the window keeps its last estimate


@pytest.mark.parametrize("options, match", [
    ({"lag": -1}, "'lag' must be a non-negative integer"),
    ({"lag": 2.5}, "'lag' must be a non-negative integer"),
    ({"lag": True}, "'lag' must be a non-negative integer"),
    ({"lag": 3, "lag_seconds": 1.0}, "once"),
    ({"lag_seconds": 1.0}, "needs 'times'"),
    ({"lag_seconds": -1.0, "times": [0.0, 1.0]}, "non-negative number of seconds"),
    ({"lag_seconds": float("nan"), "times": [0.0, 1.0]}, "non-negative number of seconds"),
    ({"lag_seconds": 1.0, "times": [0.0, 0.0]}, "increase strictly"),
    ({"gain": 2}, "has no option 'gain'"),
])
def test_bad_options_are_one_line_errors(options, match):
    with pytest.raises(InputError, match=match) as err:
        make_stream_estimator("stereo-fixed-lag", CAL, **options)
    assert "\n" not in str(err.value)


def _kitti_folder(path, frames: int = 14):
    """The first ``frames`` shipped KITTI 00 frames as a ``--data`` folder."""
    from netfeat.datasets import load_kitti00

    s = load_kitti00()
    o = s.observations
    keep = o.frame < frames
    path.mkdir()
    np.savetxt(path / "stereo_factors.txt", np.column_stack([o.frame[keep], o.landmark[keep], o.uv[keep], o.point[keep]]),
               fmt=["%d", "%d"] + ["%.6f"] * 6)
    c = s.calibration
    (path / "calibration.txt").write_text(f"{c.fx} {c.fy} 0 {c.cx} {c.cy} {c.baseline}\n")
    pose = np.concatenate([s.truth_rotation[:frames], s.truth_translation[:frames, :, None]], axis=2)
    np.savetxt(path / "groundtruth_poses.txt", pose.reshape(frames, 12))
    np.savetxt(path / "times.txt", s.times[:frames])
    return path


@pytest.mark.slow
def test_netfeat_stereo_runs_the_fixed_lag_smoother(tmp_path, capsys):
    """``netfeat stereo --estimator fixed-lag``: its summary names the estimator and its lag; a bad lag is one line,
    exit status 2, before any run."""
    import json

    from netfeat.cli import main

    data = _kitti_folder(tmp_path / "data")
    common = ["stereo", "--data", str(data), "--budget", "8", "--method", "leverage", "all", "--seeds", "1",
              "--horizon", "3", "--no-progress", "--estimator", "fixed-lag"]
    assert main([*common, "--estimator-option", "lag=3", "--out", str(tmp_path / "a")]) == 0
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summary["estimator"] == "stereo-fixed-lag" and summary["estimator_options"] == {"lag": 3}
    assert all(r["ate_m"] < 1.0 for r in summary["runs"])
    assert main([*common, "--estimator-option", "lag_seconds=0.3", "--out", str(tmp_path / "s")]) == 0
    capsys.readouterr()
    assert main([*common, "--estimator-option", "lag=-1", "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert "'lag' must be a non-negative integer" in err and err.count("\n") == 1 and not (tmp_path / "b").exists()
    assert main([*common, "--estimator-option", "gain=2", "--out", str(tmp_path / "c")]) == 2
    assert "has no option 'gain'" in capsys.readouterr().err


# -- the visual-inertial fixed-lag smoother -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def euroc():
    import dataclasses

    from netfeat.datasets import load_euroc_v1_01

    s = load_euroc_v1_01()
    frames = 160  # the static second, then 3 s of flight
    obs, imu, gt = s.frame < frames, s.imu_time <= s.times[frames - 1] + 1e-9, s.truth_frames < frames
    return dataclasses.replace(s, times=s.times[:frames], frame=s.frame[obs], landmark=s.landmark[obs], uv=s.uv[obs],
                               imu_time=s.imu_time[imu], gyro=s.gyro[imu], accel=s.accel[imu],
                               truth_frames=s.truth_frames[gt], truth_position=s.truth_position[gt])


def _vio(stream, name: str, **options):
    return make_stream_estimator(name, stream.times, stream.imu_time, stream.gyro, stream.accel, stream.body_R_camera,
                                 stream.body_t_camera, stream.noise, None, **options)


def _feed_vio(est, stream):
    from netfeat.streams.vio import is_still
    from netfeat.streams.vio_planner import VIOPlanner

    planner = VIOPlanner(stream, 10, est.s.pixel_sigma, 2)
    for k in range(stream.frames):
        rows = planner.rows(k)
        est.add_frame(k, stream.landmark[rows], stream.uv[rows], None, is_still(planner, k))


@pytest.mark.slow
def test_vio_window_estimate_is_the_batch_solution_of_its_factors(euroc):
    """EuRoC's first 160 frames, every feature, lag 1 s: once converged, the window's poses, velocities and biases
    are the batch solution of the factors the smoother holds (linearized at its linearization point, solved at once;
    equal to 1e-9), the window holds the keyframes of the last second, and the trajectory of the frames that left it
    stays within 5 cm of full-history iSAM2's (measured 0.6 cm)."""
    est = _vio(euroc, "vio-fixed-lag", lag_seconds=1.0)
    assert type(est) is STREAM_ESTIMATORS["vio-fixed-lag"] and isinstance(est, StreamEstimator)
    _feed_vio(est, euroc)
    assert not est.failed and est.landmarks > 5
    for _ in range(30):
        est.isam.update(gtsam.NonlinearFactorGraph(), gtsam.Values())
    window = est.isam.calculateBestEstimate()
    X = gtsam.symbol_shorthand.X
    kept = [k for k in range(euroc.frames) if window.exists(X(k))]
    last = euroc.times[kept[-1]]
    assert all(last - euroc.times[k] <= 1.0 + 1e-9 for k in kept) and len(kept) == 11  # 1 s of keyframes, 10 Hz
    graph, lin = est.isam.smoother.getFactors(), est.isam.smoother.getLinearizationPoint()
    batch = lin.retract(graph.linearize(lin).optimize())
    dt, dr = _largest_gap([window.atPose3(X(k)) for k in kept], [batch.atPose3(X(k)) for k in kept])
    assert dt <= 1e-9 and dr <= 1e-9, (dt, dr)
    V = gtsam.symbol_shorthand.V
    assert max(np.abs(window.atVector(V(k)) - batch.atVector(V(k))).max() for k in kept) <= 1e-9
    full = _vio(euroc, "vio-isam2")
    _feed_vio(full, euroc)
    (_, t_fl), (_, t_full) = est.trajectory(), full.trajectory()
    assert np.abs(t_fl - t_full).max() <= 0.05, np.abs(t_fl - t_full).max()


@pytest.mark.parametrize("options, match", [
    ({"lag_seconds": -1.0}, "non-negative number of seconds"),
    ({"lag": 1.5}, "'lag' must be a non-negative integer"),
    ({"lag": 3, "lag_seconds": 1.0}, "once"),
    ({"gain": 2}, "has no option 'gain'"),
])
def test_vio_bad_options_are_one_line_errors(euroc, options, match):
    with pytest.raises(InputError, match=match) as err:
        _vio(euroc, "vio-fixed-lag", **options)
    assert "\n" not in str(err.value)


def test_vio_lag_in_frames_or_seconds(euroc):
    from netfeat.estimation.stream_fixed_lag import VIO_LAG_SECONDS

    assert _vio(euroc, "vio-fixed-lag").lag == VIO_LAG_SECONDS
    est = _vio(euroc, "vio-fixed-lag", lag=20)
    assert est.lag == 20.0 and est.stamp(7) == 7.0
    assert _vio(euroc, "vio-fixed-lag", lag_seconds=2.0).stamp(7) == euroc.times[7]


@pytest.mark.parametrize("args, match", [
    (["--estimator", "fixed-lag", "--estimator-option", "lag_seconds=-2"], "non-negative number of seconds"),
    (["--estimator", "fixed-lag", "--estimator-option", "gain=2"], "no option 'gain'"),
    (["--estimator", "isam2", "--estimator-option", "lag=3"], "no option 'lag'"),
    (["--estimator", "fixed-lag", "--estimator-option", "lag"], "takes NAME=VALUE"),
])
def test_netfeat_vio_refuses_bad_estimator_options(tmp_path, capsys, args, match):
    from netfeat.cli import main

    assert main(["vio", "--budget", "4", *args, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert match in err and "\n" not in err and not (tmp_path / "o").exists(), err


@pytest.mark.slow
def test_netfeat_vio_runs_the_fixed_lag_smoother(tmp_path):
    """``netfeat vio --estimator fixed-lag`` over the shipped 30 s, every feature: its summary names the estimator,
    the run does not fail, and its ATE is within 20% of full-history iSAM2's (measured +4% at the default 3 s)."""
    import json

    from netfeat.cli import main

    common = ["vio", "--method", "all", "--seeds", "1", "--floor-seeds", "0", "--workers", "1", "--no-progress"]
    assert main([*common, "--estimator", "fixed-lag", "--out", str(tmp_path / "a")]) == 0
    assert main([*common, "--out", str(tmp_path / "b")]) == 0
    a, b = (json.loads((tmp_path / x / "summary.json").read_text()) for x in "ab")
    assert a["config"]["estimator"] == "vio-fixed-lag" and b["config"]["estimator"] == "vio-isam2"
    (ra,), (rb,) = a["runs"], b["runs"]
    assert not ra["failed"] and ra["ate_m"] <= 1.2 * rb["ate_m"], (ra["ate_m"], rb["ate_m"])

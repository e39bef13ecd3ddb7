"""The stream-estimator contract (netfeat.estimation.stream) and StereoISAM2 behind it: causal poses, skipped
frames, the registry's declared options."""

from __future__ import annotations

import numpy as np
import pytest

from netfeat.errors import InputError
from netfeat.estimation import STREAM_ESTIMATORS, StreamEstimator, make_stream_estimator
from netfeat.estimation.stream import stream_estimator_options
from netfeat.models.stereo import StereoCalibration, camera_points

CAL = StereoCalibration(718.856, 718.856, 0.0, 607.1928, 185.2157, 0.5371657190)


def _scene(frames, rng):
    """A camera driving forward 1 m a frame past 300 points; noise-free stereo observations of each frame."""
    pts = np.column_stack([rng.uniform(-15, 15, 300), rng.uniform(-3, 3, 300), rng.uniform(8, 60, 300)])
    R = np.stack([np.eye(3)] * len(frames))
    t = np.column_stack([np.zeros(len(frames)), np.zeros(len(frames)), np.asarray(frames, float)])
    obs = []
    for i, k in enumerate(frames):
        q = camera_points(R[i], t[i], pts)
        uv = CAL.project(q)
        ok = (q[:, 2] > 2) & (uv[:, 1] >= 0) & (uv[:, 0] < 1241) & (uv[:, 2] >= 0) & (uv[:, 2] < 376)
        obs.append((np.flatnonzero(ok), uv[ok], q[ok]))
    return R, t, obs


def _run(est, frames, R, t, obs):
    """Feed every frame with every observation; the guess is the last estimate moved by the true step."""
    causal = []
    for i, k in enumerate(frames):
        lm, uv, q = obs[i]
        if i == 0:
            guess, motion = (R[0], t[0]), None
        else:
            Rl, tl = est.pose(frames[i - 1])
            motion = (np.eye(3), t[i] - t[i - 1])
            guess = (Rl, tl + motion[1])
        est.add_frame(k, guess[0], guess[1], motion, lm, uv, q, np.full(len(lm), k))
        causal.append(est.estimate(k))
    return causal


@pytest.fixture(scope="module")
def gtsam():
    return pytest.importorskip("gtsam")


def test_stereo_isam2_is_a_stream_estimator(gtsam):
    est = make_stream_estimator("stereo-isam2", CAL, sigma=1.0)
    assert isinstance(est, StreamEstimator) and type(est) is STREAM_ESTIMATORS["stereo-isam2"]
    assert est.failed is False and est.landmarks == 0

    class NoPose:
        failed, landmarks = False, 0

        def add_frame(self, frame, *args, **kwargs):
            pass

        def trajectory(self):
            return np.zeros((0, 3, 3)), np.zeros((0, 3))

    assert not isinstance(NoPose(), StreamEstimator)  # the check can fail


def test_causal_poses_skipped_frames_and_the_final_trajectory(gtsam):
    frames = [0, 1, 2, 4, 5, 8, 9]  # frames 3, 6 and 7 carry no observation
    R, t, obs = _scene(frames, np.random.default_rng(3))
    est = make_stream_estimator("stereo-isam2", CAL)
    causal = _run(est, frames, R, t, obs)
    assert est.frames == len(frames) and est.landmarks > 100
    for k, (Rc, tc) in zip(frames, causal):
        Rp, tp = est.pose(k)
        assert np.array_equal(Rp, Rc) and np.array_equal(tp, tc)  # recorded when k was added, not later
    Rf, tf = est.trajectory()
    assert Rf.shape == (len(frames), 3, 3) and tf.shape == (len(frames), 3)
    np.testing.assert_allclose(tf, t, atol=1e-3)  # noise-free data: the true path
    np.testing.assert_allclose(Rf, R, atol=1e-5)
    assert not np.array_equal(tf[1], est.pose(1)[1])  # smoothing moved frame 1 after it was added
    with pytest.raises(InputError, match="not added"):
        est.pose(3)


def test_frames_must_increase_and_only_the_first_has_no_motion(gtsam):
    frames = [0, 1]
    R, t, obs = _scene(frames, np.random.default_rng(4))
    est = make_stream_estimator("stereo-isam2", CAL)
    lm, uv, q = obs[0]
    with pytest.raises(InputError, match="motion=None"):
        est.add_frame(0, R[0], t[0], (np.eye(3), np.zeros(3)), lm, uv, q, np.zeros(len(lm), int))
    est.add_frame(0, R[0], t[0], None, lm, uv, q, np.zeros(len(lm), int))
    with pytest.raises(InputError, match="increasing order"):
        est.add_frame(0, R[0], t[0], (np.eye(3), np.zeros(3)), lm, uv, q, np.zeros(len(lm), int))
    with pytest.raises(InputError, match="motion=None"):
        est.add_frame(1, R[1], t[1], None, lm, uv, q, np.ones(len(lm), int))


def test_registry_options_are_declared_and_checked():
    assert stream_estimator_options("stereo-isam2") == {"sigma": STREAM_ESTIMATORS["stereo-isam2"].OPTIONS["sigma"]}
    with pytest.raises(InputError, match="no option 'gain'; its options: sigma"):
        make_stream_estimator("stereo-isam2", CAL, gain=2.0)
    with pytest.raises(InputError, match="Unknown stream estimator 'ekf'"):
        make_stream_estimator("ekf", CAL)

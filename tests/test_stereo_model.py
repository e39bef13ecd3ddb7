"""The stereo feature model against a dense brute force, GTSAM's GenericStereoFactor3D and its gauge."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from netfeat.errors import InputError
from netfeat.models.geometry import skew
from netfeat.models.stereo import (
    POSE_DIM,
    StereoCalibration,
    camera_points,
    stacked_stereo_model,
    stereo_information,
    stereo_jacobians,
    stereo_visible,
    triangulate,
)

CAL = StereoCalibration(718.856, 702.0, 3.5, 607.1928, 185.2157, 0.5371657189)


def _scene(rng, K=4, L=6):
    """Poses along z with small random attitude, landmarks 5-40 m ahead of the first camera."""
    R = np.stack([_expm(rng.normal(scale=0.05, size=3)) for _ in range(K)])
    t = np.cumsum(rng.normal([0, 0, 1.0], 0.1, size=(K, 3)), axis=0)
    p = np.column_stack([rng.uniform(-5, 5, L), rng.uniform(-2, 2, L), rng.uniform(8, 40, L)])
    return R, t, p


def _expm(w):
    th = np.linalg.norm(w)
    W = skew(w)
    return np.eye(3) + np.sin(th) / th * W + (1 - np.cos(th)) / th**2 * W @ W


def test_information_equals_brute_force_schur_complement():
    rng = np.random.default_rng(3)
    R, t, p = _scene(rng, K=5, L=7)
    vis = rng.random((7, 5)) < 0.7
    vis[0] = False
    vis[1] = [True, False, False, False, False]
    vis[4] = [False, False, True, False, False]  # a rejected landmark between informative ones
    lm, kk = np.nonzero(vis)
    sigma = 1.7
    terms = stereo_information(R, t, p, lm, kk, CAL, sigma=sigma)
    fs = terms.features
    assert {0, 1, 4} <= set(terms.rejected)
    assert fs.n == POSE_DIM * 5
    for f, lid in enumerate(fs.ids):
        F, E = stacked_stereo_model(R, t, p[lid], np.flatnonzero(vis[lid]), CAL)
        H = (F.T @ F - F.T @ E @ np.linalg.solve(E.T @ E, E.T @ F)) / sigma**2
        np.testing.assert_allclose(fs.dense(f), H, rtol=1e-9, atol=1e-9 * np.abs(H).max())
    assert set(fs.ids.tolist()) | set(terms.rejected) == set(range(7))


def test_information_with_prior_point_information_equals_brute_force():
    """Past observations as a prior P_f on the point: H^f = F^T F - F^T E (E^T E + P_f)^-1 E^T F."""
    rng = np.random.default_rng(4)
    R, t, p = _scene(rng, K=3, L=3)
    lm, kk = np.array([0, 1, 1, 2]), np.array([1, 0, 2, 0])
    P = np.zeros((3, 3, 3))
    X = rng.normal(size=(3, 3))
    P[0] = X @ X.T
    P[1] = 2 * np.eye(3)
    terms = stereo_information(R, t, p, lm, kk, CAL, sigma=1.0, point_information=P)
    assert terms.features.ids.tolist() == [0, 1] and 2 in terms.rejected  # one frame and no prior: nothing
    for f, lid in enumerate(terms.features.ids):
        F, E = stacked_stereo_model(R, t, p[lid], kk[lm == lid], CAL)
        H = F.T @ F - F.T @ E @ np.linalg.solve(E.T @ E + P[lid], E.T @ F)
        np.testing.assert_allclose(terms.features.dense(f), H, rtol=1e-9, atol=1e-9 * np.abs(H).max())


def test_fast_leverage_scores_equal_the_generic_scores_of_the_problem():
    from netfeat import FeatureSet, Problem
    from netfeat.models.stereo import stereo_factors
    from netfeat.scores import leverage_scores, schur_leverage_scores

    rng = np.random.default_rng(8)
    R, t, p = _scene(rng, K=4, L=12)
    vis = rng.random((12, 4)) < 0.6
    lm, kk = np.nonzero(vis)
    P = np.zeros((12, 3, 3))
    P[::3] = 0.5 * np.eye(3)
    X = rng.normal(size=(24, 24))
    prior = X @ X.T + 24 * np.eye(24)
    fac = stereo_factors(R, t, p, lm, kk, CAL, sigma=1.3, point_information=P)
    terms = stereo_information(R, t, p, lm, kk, CAL, sigma=1.3, point_information=P)
    assert np.array_equal(fac.kept, terms.features.ids)
    form = fac.schur()
    blocks = FeatureSet.from_groups(form.n, form.m, form.block_groups())  # the block path (no form)
    ref = leverage_scores(Problem(prior, blocks), solver="dense").r
    np.testing.assert_allclose(schur_leverage_scores(prior, form).r, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    got = leverage_scores(Problem(prior, terms.features)).r  # the set holds the form: scored on it, no block built
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    assert not terms.features.has_blocks


def test_jacobians_match_gtsam_generic_stereo_factor():
    gtsam = pytest.importorskip("gtsam")
    rng = np.random.default_rng(5)
    R, t, p = _scene(rng, K=3, L=4)
    # GTSAM's StereoCamera ignores the skew (a rectified pair has none), so compare at skew 0.
    cal = StereoCalibration(CAL.fx, CAL.fy, 0.0, CAL.cx, CAL.cy, CAL.baseline)
    K = gtsam.Cal3_S2Stereo(cal.fx, cal.fy, 0.0, cal.cx, cal.cy, cal.baseline)
    noise = gtsam.noiseModel.Isotropic.Sigma(3, 1.0)
    for k in range(3):
        for j in range(4):
            pose = gtsam.Pose3(gtsam.Rot3(R[k]), t[k])
            uv = cal.project(camera_points(R[k], t[k], p[j]))
            cam = gtsam.StereoCamera(pose, K).project(p[j])
            np.testing.assert_allclose(uv, [cam.uL(), cam.uR(), cam.v()], rtol=1e-12)
            meas = gtsam.StereoPoint2(*(uv + rng.normal(size=3)))
            factor = gtsam.GenericStereoFactor3D(meas, noise, 0, 1, K)
            vals = gtsam.Values()
            vals.insert(0, pose)
            vals.insert(1, p[j])
            A, _ = factor.linearize(vals).jacobian()
            F, E = stereo_jacobians(R[k], t[k], p[j], cal)
            # GTSAM's error is h(x) - z and its Jacobian A = [dh/dpose, dh/dpoint].
            np.testing.assert_allclose(A[:, :6], F, rtol=1e-9, atol=1e-9 * np.abs(F).max())
            np.testing.assert_allclose(A[:, 6:], E, rtol=1e-9, atol=1e-9 * np.abs(E).max())


def _adjoint(R, t):
    """GTSAM's Pose3 adjoint for [omega, nu]: [[R, 0], [skew(t) R, R]]."""
    A = np.zeros((6, 6))
    A[:3, :3] = R
    A[3:, 3:] = R
    A[3:, :3] = skew(t) @ R
    return A


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000))
def test_information_annihilates_a_common_rigid_motion(seed):
    """Moving every pose and the landmark by one rigid motion changes no observation: H^f g = 0."""
    rng = np.random.default_rng(seed)
    R, t, p = _scene(rng, K=4, L=1)
    terms = stereo_information(R, t, p, np.zeros(4, int), np.arange(4), CAL)
    xi = rng.normal(size=6)  # a left perturbation exp(xi) T_k is the right perturbation Ad(T_k^-1) xi
    g = np.concatenate([_adjoint(R[k].T, -R[k].T @ t[k]) @ xi for k in range(4)])
    H = terms.features.dense(0)
    assert np.linalg.norm(H @ g) <= 1e-8 * np.linalg.norm(H) * np.linalg.norm(g)
    assert np.linalg.eigvalsh(H)[-1] > 0  # and it is not zero


def test_bad_observation_lists_are_refused():
    rng = np.random.default_rng(1)
    R, t, p = _scene(rng, K=3, L=2)
    with pytest.raises(InputError, match="sorted"):
        stereo_information(R, t, p, np.array([1, 0]), np.array([0, 1]), CAL)
    with pytest.raises(InputError, match="sigma"):
        stereo_information(R, t, p, np.array([0, 0]), np.array([0, 1]), CAL, sigma=0.0)


def test_visibility_by_image_bounds_and_depth():
    R, t = np.eye(3), np.zeros(3)
    pts = np.array([[0.0, 0.0, 20.0], [0.0, 0.0, -5.0], [100.0, 0.0, 10.0], [0.0, 0.0, 2000.0], [0, 30.0, 20.0]])
    vis = stereo_visible(R, t, pts, CAL, (1241, 376), (1.0, 1000.0))
    assert vis.tolist() == [True, False, False, False, False]


def test_triangulate_fuses_consistent_points_exactly_and_weights_by_information():
    rng = np.random.default_rng(2)
    R, t, p = _scene(rng, K=3, L=1)
    q = camera_points(R, t, p[0])
    ids, est = triangulate(R, t, q, CAL, np.zeros(3, int))
    np.testing.assert_allclose(est[0], p[0], rtol=1e-10)
    # A far observation of a point weighs less than a near one along the depth.
    q2 = np.array([[0, 0, 10.0], [0, 0, 40.0]])
    _, est2 = triangulate(np.stack([np.eye(3)] * 2), np.zeros((2, 3)), q2, CAL, np.zeros(2, int))
    assert abs(est2[0, 2] - 10.0) < 1.0

"""The camera's own H^f (models.vision.bearing_information / camera_information) against a dense brute
force of the stacked unit-bearing model with a landmark prior, against complex-step derivatives of the
unit bearing and the estimator's own Jacobians, and its properties (PSD, shift-invariance, monotone in
the prior)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings, strategies as st

from netfeat import InputError
from netfeat.estimation.measurements import bearing_residual, tangent_basis
from netfeat.models.vision import bearing_information, camera_centres, camera_information, feature_information
from reference import dense_blocks, random_small_scene


def _unit_bearing(c, y):
    """``h = (y - c) / ||y - c||`` written so that a complex step differentiates it exactly."""
    v = y - c
    return v / np.sqrt(np.sum(v * v))


def _complex_step_jacobian(c, y, wrt="c", h=1e-30):
    """``dh/dc`` or ``dh/dy`` (3, 3) by the complex step (exact to rounding, no subtraction)."""
    J = np.zeros((3, 3))
    for a in range(3):
        e = np.zeros(3, dtype=complex)
        e[a] = 1j * h
        cc, yy = (c + e, y.astype(complex)) if wrt == "c" else (c.astype(complex), y + e)
        J[:, a] = _unit_bearing(cc, yy).imag / h
    return J


def _random_observations(rng, n_poses, landmarks, per_landmark=(2, 5)):
    """Camera centres (n_poses, 3), landmark points (L, 3) and the sorted (landmark, pose) observations."""
    centres = rng.normal(0.0, 1.0, size=(n_poses, 3))
    points = rng.normal(0.0, 1.0, size=(landmarks, 3)) + np.array([0.0, 6.0, 0.0])
    lm, pose = [], []
    for l in range(landmarks):
        k = int(rng.integers(per_landmark[0], min(per_landmark[1], n_poses) + 1))
        ps = np.sort(rng.choice(n_poses, size=k, replace=False))
        lm += [l] * k
        pose += ps.tolist()
    return centres, points, np.array(lm), np.array(pose)


def _random_prior(rng, L, scale):
    A = rng.normal(size=(L, 3, 3))
    return scale * (A @ np.swapaxes(A, 1, 2))


def _brute_force(centres, y, poses, n, sigma, prior):
    """``F^T W F - F^T W E (Lambda_f + E^T W E)^-1 E^T W F`` from complex-step Jacobians of the
    tangent-plane residual ``B_u h`` (2 rows per observation, noise sigma^2 I_2)."""
    F = np.zeros((2 * len(poses), n))
    E = np.zeros((2 * len(poses), 3))
    for r, p in enumerate(poses):
        B = tangent_basis(_unit_bearing(centres[p], y))
        F[2 * r:2 * r + 2, 3 * p:3 * p + 3] = B @ _complex_step_jacobian(centres[p], y, "c")
        E[2 * r:2 * r + 2] = B @ _complex_step_jacobian(centres[p], y, "y")
    W = np.eye(len(F)) / sigma**2
    S = prior + E.T @ W @ E
    return F.T @ W @ F - F.T @ W @ E @ np.linalg.solve(S, E.T @ W @ F)


def _terms(centres, points, lm, pose, sigma, prior=None):
    v = points[lm] - centres[pose]
    d = np.linalg.norm(v, axis=1)
    return bearing_information(3 * len(centres), lm, 3 * pose, v / d[:, None], d, sigma, len(points), prior)


def _close(a, b, rel=1e-9):
    np.testing.assert_allclose(a, b, rtol=0, atol=rel * max(1.0, np.abs(b).max()))


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("with_prior", [False, True])
def test_bearing_information_is_the_dense_schur_complement_with_a_prior(seed, with_prior):
    rng = np.random.default_rng(seed)
    centres, points, lm, pose = _random_observations(rng, 6, 4)
    sigma = 0.012
    prior = _random_prior(rng, 4, 10.0) if with_prior else np.zeros((4, 3, 3))
    terms = _terms(centres, points, lm, pose, sigma, prior if with_prior else None)
    np.testing.assert_array_equal(terms.features.ids, np.arange(4))
    dense = dense_blocks(terms.features)
    n = 3 * len(centres)
    for l in range(4):
        _close(dense[l], _brute_force(centres, points[l], pose[lm == l], n, sigma, prior[l]))


def test_one_bearing_weight_is_the_estimators_fisher_information():
    """``w P = (I - b b^T) / (sigma d)^2`` equals ``H^T H / sigma^2`` of the estimator's residual Jacobian
    (estimation.measurements.bearing_residual) and of the complex-step Jacobian, to 1e-9."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        c, y = rng.normal(size=3), rng.normal(size=3) * 3 + np.array([0, 5.0, 0])
        R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        sigma = 0.004 + 0.02 * rng.random()
        u = R.T @ _unit_bearing(c, y)
        _, Hc, Hy = bearing_residual(c, R, y, u)
        d = np.linalg.norm(y - c)
        b = (y - c) / d
        want = (np.eye(3) - np.outer(b, b)) / (sigma * d) ** 2
        J = _complex_step_jacobian(c, y, "c")
        _close(Hc.T @ Hc / sigma**2, want)
        _close(Hy.T @ Hy / sigma**2, want)
        _close(J.T @ J / sigma**2, want)
        # one observation against a prior-less second pose: the 2-pose H^f from the library equals the
        # brute force of the same two rays
        c2 = c + rng.normal(size=3)
        centres = np.stack([c, c2])
        terms = _terms(centres, y[None], np.array([0, 0]), np.array([0, 1]), sigma)
        _close(dense_blocks(terms.features)[0], _brute_force(centres, y, np.array([0, 1]), 6, sigma, np.zeros((3, 3))))


def test_the_paper_path_is_unchanged_and_the_camera_path_equals_it_at_equal_weights():
    """With ``sigma_angle d_o = sigma_vision`` for every observation the camera's H^f is the paper's."""
    rng = np.random.default_rng(11)
    positions, rotations, offsets, lms, visible, _ = random_small_scene(rng, 3, 4, 4)
    sv = 0.05
    paper = feature_information(positions, rotations, offsets, lms, visible, sv).features
    lm, kk, ii = np.nonzero(visible)
    c = camera_centres(positions, rotations, offsets)
    v = lms[lm] - c[kk, ii]
    d = np.linalg.norm(v, axis=1)
    N = positions.shape[1]
    cam = bearing_information(paper.n, lm, 3 * (N * kk + ii), v / d[:, None], d, sv / d, len(lms)).features
    np.testing.assert_array_equal(cam.ids, paper.ids)
    for a, b in zip(dense_blocks(cam), dense_blocks(paper)):
        _close(a, b, 1e-12)
    # camera_information is bearing_information of the window's observations
    win = camera_information(positions, rotations, offsets, lms, visible, 0.01).features
    ref = bearing_information(paper.n, lm, 3 * (N * kk + ii), v / d[:, None], d, 0.01, len(lms)).features
    np.testing.assert_array_equal(win.block, ref.block)


def test_a_tracked_landmark_seen_once_is_a_candidate_and_a_new_one_is_not():
    rng = np.random.default_rng(5)
    centres, points, _, _ = _random_observations(rng, 3, 2)
    lm, pose = np.array([0, 1]), np.array([0, 1])  # one observation each
    prior = np.zeros((2, 3, 3))
    prior[1] = 50.0 * np.eye(3)
    terms = _terms(centres, points, lm, pose, 0.01, prior)
    assert terms.features.ids.tolist() == [1]
    assert "single" in terms.rejected[0]
    # one bearing against a known landmark: H^f = G - G (Lambda + G)^-1 G
    v = points[1] - centres[1]
    d = np.linalg.norm(v)
    b = v / d
    G = (np.eye(3) - np.outer(b, b)) / (0.01 * d) ** 2
    _close(dense_blocks(terms.features)[0][3:6, 3:6], G - G @ np.linalg.solve(prior[1] + G, G))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), poses=st.integers(2, 6), scale=st.floats(1e-3, 1e3))
@example(seed=134931, poses=2, scale=1.0)  # landmark 0's two bearings are nearly parallel: refused flat, kept with a prior
def test_properties_psd_shift_and_monotone_in_the_prior(seed, poses, scale):
    rng = np.random.default_rng(seed)
    centres, points, lm, pose = _random_observations(rng, poses, 3)
    sigma = 0.01
    prior = _random_prior(rng, 3, scale)
    sets = [_terms(centres, points, lm, pose, sigma, p).features for p in (None, prior, 2.0 * prior)]
    ids = [fs.ids.tolist() for fs in sets]
    # A prior can only add candidates: a landmark whose bearings alone are (nearly) parallel is refused
    # without one and kept with it; every landmark kept flat is kept with the prior.  Compare by id.
    assert set(ids[0]) <= set(ids[1]) == set(ids[2])
    blocks = [dict(zip(i, dense_blocks(fs))) for i, fs in zip(ids, sets)]
    for a, b, c in ([blocks[0][f], blocks[1][f], blocks[2][f]] for f in ids[0]):
        top = max(1.0, np.abs(c).max())
        for H in (a, b, c):
            assert np.linalg.eigvalsh(H)[0] >= -1e-9 * top  # PSD
        # a common shift of every observing camera (the landmark shifts along) is not observable
        shift = np.tile(np.eye(3), (len(a) // 3, 1))
        assert np.abs(a @ shift).max() <= 1e-8 * top
        # monotone: Lambda_1 <= Lambda_2 gives H^f(Lambda_1) <= H^f(Lambda_2)
        assert np.linalg.eigvalsh(b - a)[0] >= -1e-8 * top
        assert np.linalg.eigvalsh(c - b)[0] >= -1e-8 * top


def test_bad_inputs_are_input_errors():
    b = np.array([[0.0, 1.0, 0.0], [0.6, 0.8, 0.0]])
    lm, st_, d = np.array([0, 0]), np.array([0, 3]), np.array([5.0, 5.0])
    with pytest.raises(InputError, match="unit"):
        bearing_information(6, lm, st_, 2 * b, d, 0.01)
    with pytest.raises(InputError, match="positive"):
        bearing_information(6, lm, st_, b, -d, 0.01)
    with pytest.raises(InputError, match="sorted"):
        bearing_information(6, lm, st_[::-1], b, d, 0.01)
    with pytest.raises(InputError, match="state"):
        bearing_information(6, lm, np.array([0, 4]), b, d, 0.01)
    with pytest.raises(InputError, match="sigma_angle"):
        bearing_information(6, lm, st_, b, d, 0.0)
    with pytest.raises(InputError, match="symmetric"):
        bearing_information(6, lm, st_, b, d, 0.01, landmark_information=np.arange(9.0).reshape(1, 3, 3))


def test_the_filters_landmark_information_is_its_marginal():
    """``TeamFilter.landmark_estimates``: each tracked landmark's information is the inverse of its block of
    ``J^-1`` (dense brute force) when the joint information is invertible; PSD of rank 2 after one view."""
    from netfeat.scenarios.paper import PaperScenario
    from netfeat.simulation.loop import TrialLoop

    loop = TrialLoop(PaperScenario(robots=4, horizon=6, steps=12, landmarks=90, budget=4, seed=3, world="nonlinear"))
    checked = 0
    for _ in range(8):
        _, ids = loop.select(loop.plan())
        loop.advance(ids)
        f = loop.filter
        est = f.landmark_estimates(0.012)
        assert sorted(est) == sorted(f.landmarks)
        ev = np.linalg.eigvalsh(f.J)
        for j, l in enumerate(f.landmarks):
            info = est[l][1]
            assert np.linalg.eigvalsh(info)[0] >= -1e-9 * np.abs(info).max()
            if ev[0] > 1e-9 * ev[-1]:
                idx = f.d + 3 * j + np.arange(3)
                want = np.linalg.inv(np.linalg.inv(f.J)[np.ix_(idx, idx)])
                _close(info, want, 1e-7)
                checked += 1
    assert checked > 0

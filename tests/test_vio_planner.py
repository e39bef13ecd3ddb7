"""The VIO planner: its H^f against a dense brute force, its prior against its closed form, and every
registry selector on its problems."""

from __future__ import annotations

import numpy as np
import pytest

from netfeat.selection import SELECTORS
from netfeat.streams.vio_planner import (
    FLAT_PRIOR,
    VIOPlanner,
    bearing_information_blocks,
    choose,
    propagation_prior,
    selection_keys,
)


def dense_hf(n, lm, state, b, d, sigma, lam, f):
    """``F^T W F - F^T W E (Lambda + E^T W E)^-1 E^T W F`` of landmark ``f``, built literally (n, n)."""
    obs = np.flatnonzero(lm == f)
    F, E, W = np.zeros((3 * len(obs), n)), np.zeros((3 * len(obs), 3)), np.zeros((3 * len(obs), 3 * len(obs)))
    for i, o in enumerate(obs):
        F[3 * i:3 * i + 3, state[o]:state[o] + 3] = np.eye(3)  # d(c - y)/dc
        E[3 * i:3 * i + 3] = -np.eye(3)  # d(c - y)/dy
        W[3 * i:3 * i + 3, 3 * i:3 * i + 3] = (np.eye(3) - np.outer(b[o], b[o])) / (sigma * d[o]) ** 2
    return F.T @ W @ F - F.T @ W @ E @ np.linalg.inv(lam[f] + E.T @ W @ E) @ E.T @ W @ F


def dense_block(fs, f, n):
    idx = fs.index[fs.ptr[f]:fs.ptr[f + 1]]
    H = np.zeros((n, n))
    H[np.ix_(idx, idx)] = fs.block[fs.block_ptr[f]:fs.block_ptr[f + 1]].reshape(len(idx), len(idx))
    return H


@pytest.mark.parametrize("seed", range(8))
def test_hf_equals_dense_brute_force(seed):
    rng = np.random.default_rng(seed)
    K, L = 6, 5
    counts = rng.integers(1, K + 1, size=L)
    lm = np.repeat(np.arange(L), counts)
    state = 3 * np.concatenate([np.sort(rng.choice(K, c, replace=False)) for c in counts])
    b = rng.normal(size=(len(lm), 3))
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    d = rng.uniform(0.5, 6.0, len(lm))
    A = rng.normal(size=(L, 3, 3))
    lam = FLAT_PRIOR * np.eye(3) + (A @ np.swapaxes(A, 1, 2)) * rng.integers(0, 2, size=(L, 1, 1)) * 1e3
    fs = bearing_information_blocks(3 * K, lm, state, b, d, 0.0042, L, lam)
    w_max = float((1 / (0.0042 * d) ** 2).max())  # H^f = w P - w P S^-1 w P cancels at the scale of the weights
    for f in range(L):
        want = dense_hf(3 * K, lm, state, b, d, 0.0042, lam, f)
        assert np.allclose(dense_block(fs, f, 3 * K), want, rtol=1e-9, atol=1e-11 * w_max)


def test_propagation_prior_is_the_inverse_of_its_covariance():
    dt = np.array([0.05, 0.15, 0.25, 0.4])
    sig = {"position": 0.02, "velocity": 0.05, "accel_bias": 0.2, "accel_noise": 0.03}
    H = propagation_prior(dt, sig)
    # The covariance by quadrature of the double integral: Cov = q^2 int_0^min (s - r)(u - r) dr, plus the rest.
    r = np.linspace(0, dt.max(), 400001)
    C = np.empty((4, 4))
    for i, s in enumerate(dt):
        for j, u in enumerate(dt):
            m = min(s, u)
            g = np.where(r <= m, (s - r) * (u - r), 0.0)
            C[i, j] = (sig["position"] ** 2 + s * u * sig["velocity"] ** 2 + (s * u) ** 2 * sig["accel_bias"] ** 2 / 4
                       + sig["accel_noise"] ** 2 * np.trapezoid(g, r))
    assert np.allclose(np.linalg.inv(H)[::3, ::3], C, rtol=1e-5)
    assert np.allclose(H, H.T) and np.all(np.linalg.eigvalsh(H) > 0)


@pytest.fixture(scope="module")
def planned():
    pytest.importorskip("gtsam")
    from netfeat.datasets import load_euroc_v1_01
    from netfeat.estimation.vio import VisualInertialISAM2
    from netfeat.streams.vio import is_still

    s = load_euroc_v1_01()
    est = VisualInertialISAM2(s.times, s.imu_time, s.gyro, s.accel, s.body_R_camera, s.body_t_camera, s.noise)
    planner = VIOPlanner(s, 10, est.s.pixel_sigma, 2)
    for k in range(200):
        rows = planner.rows(k)
        est.add_frame(k, s.landmark[rows], s.uv[rows], None, is_still(planner, k))
    return s, est, planner


def test_problem_of_a_keyframe(planned):
    s, est, planner = planned
    problem, ids, vis = planner.problem(200, est)
    rows = planner.rows(200)
    assert np.array_equal(ids, s.landmark[rows]) and problem.m == len(ids)
    assert problem.n == 3 * len(planner.horizon_frames(200)) == 3 * 6
    assert vis[:, 0].all()  # seen at t by definition
    assert np.all(np.diff(vis.astype(int), axis=1) <= 0)  # a lost track does not come back
    w_max = 1 / (planner.sigma * 0.1) ** 2  # the weight of a bearing at the nearest visible depth
    for f in range(problem.m):
        B = dense_block(problem.features, f, problem.n)
        assert np.linalg.eigvalsh(B).min() > -1e-11 * w_max  # PSD to the rounding of the weights


#: decentralized-leverage needs a team's network; a single robot's stream has none (it says so in one line).
SINGLE_ROBOT = sorted(m for m in SELECTORS if m != "decentralized-leverage")


@pytest.mark.parametrize("method", SINGLE_ROBOT)
def test_every_registry_selector_chooses(planned, method):
    s, est, planner = planned
    problem, ids, _ = planner.problem(200, est)
    keys = selection_keys(3, int(s.landmark.max()) + 1)[ids]
    pos = choose(method, problem, 5, keys, np.random.default_rng(0))
    assert len(pos) == 5 and len(set(pos.tolist())) == 5 and pos.max() < problem.m
    again = choose(method, problem, 5, keys, np.random.default_rng(0))
    assert np.array_equal(pos, again)  # same seed, same picks


def test_samplers_share_keys(planned):
    """Uniform's race on the held keys picks the smallest keys (common random numbers with leverage)."""
    s, est, planner = planned
    problem, ids, _ = planner.problem(200, est)
    keys = selection_keys(3, int(s.landmark.max()) + 1)[ids]
    pos = choose("uniform", problem, 4, keys, np.random.default_rng(0))
    assert np.array_equal(np.sort(pos), np.sort(np.argsort(keys)[:4]))


def test_the_distorted_image_holds_the_streams_observations():
    """The CSV's coordinates are undistorted: cam0's 752 x 480 image, distorted, holds 96.9% of them
    (the pinhole rectangle of the intrinsics alone only 72%)."""
    from netfeat.datasets import load_euroc_v1_01
    from netfeat.streams.vio_planner import CAMERA, in_image

    s = load_euroc_v1_01()
    assert in_image(*s.uv.T).mean() > 0.96
    fx, fy, cx, cy = CAMERA["intrinsics"]
    u, v = fx * s.uv[:, 0] + cx, fy * s.uv[:, 1] + cy
    assert ((u >= 0) & (u <= 752) & (v >= 0) & (v <= 480)).mean() < 0.75
    assert in_image(np.array([0.0, 5.0]), np.array([0.0, 0.0])).tolist() == [True, False]

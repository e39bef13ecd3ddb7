"""Vision term H^f (section IV-C) against the literal Schur complement of eq. Hf_mat, and its invariances."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, strategies as st

from netfeat import InputError, Scene, feature_information
from netfeat.models import observation_jacobians, stacked_model, visibility, world_bearings
from reference import dense_blocks, literal_F_E, random_rotation, random_small_scene, schur_information

scene_args = dict(
    seed=st.integers(0, 2**32 - 1),
    robots=st.integers(1, 3),
    steps=st.integers(2, 5),  # M = steps - 1 <= 4
    landmarks=st.integers(1, 4),
)


def _terms(scene):
    positions, rotations, offsets, lms, visible, sigma = scene
    return feature_information(positions, rotations, offsets, lms, visible, sigma)


def _assert_close(a, b, rel=1e-9):
    np.testing.assert_allclose(a, b, rtol=0, atol=rel * max(1.0, np.abs(b).max()))


@pytest.mark.parametrize("seed,robots,steps,landmarks", [(0, 1, 3, 3), (1, 2, 2, 4), (2, 3, 5, 4), (3, 3, 3, 2)])
def test_feature_information_is_the_schur_complement(seed, robots, steps, landmarks):
    scene = random_small_scene(np.random.default_rng(seed), robots, steps, landmarks)
    positions, rotations, offsets, lms, visible, sigma = scene
    assert len(set(sigma)) == robots  # a different sigma_i for every camera
    terms = _terms(scene)
    np.testing.assert_array_equal(terms.features.ids, np.arange(landmarks))
    assert terms.rejected == {}
    dense = dense_blocks(terms.features)
    for l in range(landmarks):
        F, E, s = stacked_model(positions, rotations, offsets, lms[l], visible[l], sigma)
        _assert_close(dense[l], schur_information(F, E, s))
        # the library's stacked model is the paper's, row for row
        F2, E2, s2 = literal_F_E(positions, rotations, offsets, lms[l], visible[l], sigma)
        np.testing.assert_allclose(F, F2, atol=1e-12)
        np.testing.assert_allclose(E, E2, atol=1e-12)
        np.testing.assert_array_equal(s, s2)
        # support: the 3 coordinates of every (step k, robot i) that sees l, in state order 3(Nk+i)+c
        k, i = np.nonzero(visible[l])
        want = np.sort((3 * (robots * k + i))[:, None] + np.arange(3)).ravel()
        np.testing.assert_array_equal(terms.features.support(l), want)


def test_scalar_sigma_scales_information():
    scene = list(random_small_scene(np.random.default_rng(9), 2, 3, 3))
    scene[5] = 0.1
    a = dense_blocks(_terms(scene).features)
    scene[5] = 0.2
    b = dense_blocks(_terms(scene).features)
    for x, y in zip(a, b):
        _assert_close(x, 4.0 * y)


def test_observation_information_depends_only_on_world_bearing():
    """(U R^T)^T (U R^T) = I - b b^T with b = R u (docs/paper-notes.md, note 8)."""
    rng = np.random.default_rng(4)
    R = np.array([random_rotation(rng) for _ in range(5)])
    b = rng.normal(size=(5, 3))
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    J = observation_jacobians(b, R)
    for o in range(5):
        np.testing.assert_allclose(J[o].T @ J[o], np.eye(3) - np.outer(b[o], b[o]), atol=1e-12)
        np.testing.assert_allclose(J[o] @ b[o], 0.0, atol=1e-12)


@given(**scene_args)
def test_hf_is_psd(seed, robots, steps, landmarks):
    fs = _terms(random_small_scene(np.random.default_rng(seed), robots, steps, landmarks)).features
    for f in range(len(fs)):
        B = fs.block_of(f)
        np.testing.assert_array_equal(B, B.T)
        w = np.linalg.eigvalsh(B)
        assert w[0] >= -1e-10 * w[-1]
        # rank: each observation informs 2 directions, minus the 3 of the landmark
        assert w[-1] > 0


@given(**scene_args)
def test_hf_annihilates_a_common_shift_of_its_states(seed, robots, steps, landmarks):
    """Moving every state that sees f and the landmark together changes no bearing."""
    rng = np.random.default_rng(seed)
    fs = _terms(random_small_scene(rng, robots, steps, landmarks)).features
    for f in range(len(fs)):
        B = fs.block_of(f)
        n_f = B.shape[0] // 3
        for c in range(3):
            shift = np.kron(np.ones(n_f), np.eye(3)[c])
            np.testing.assert_allclose(B @ shift, 0.0, atol=1e-9 * np.abs(B).max())
        # ... but not a shift of a single observation (the block is not identically blind)
        one = np.zeros(B.shape[0])
        one[:3] = rng.normal(size=3)
        assert one @ B @ one > 1e-8 * np.abs(B).max()


@given(**scene_args, t=st.tuples(*[st.floats(-50, 50)] * 3))
def test_hf_unchanged_by_translating_the_scene(seed, robots, steps, landmarks, t):
    scene = random_small_scene(np.random.default_rng(seed), robots, steps, landmarks)
    positions, rotations, offsets, lms, visible, sigma = scene
    t = np.array(t)
    a = _terms(scene).features
    b = _terms((positions + t, rotations, offsets, lms + t, visible, sigma)).features
    np.testing.assert_array_equal(a.index, b.index)
    np.testing.assert_array_equal(a.ptr, b.ptr)
    np.testing.assert_allclose(b.block, a.block, rtol=0, atol=1e-7 * max(1.0, np.abs(a.block).max()))


@given(**scene_args)
def test_hf_rotates_with_the_scene(seed, robots, steps, landmarks):
    """Rotating the world by Q maps H^f to (I (x) Q) H^f (I (x) Q)^T."""
    rng = np.random.default_rng(seed)
    positions, rotations, offsets, lms, visible, sigma = random_small_scene(rng, robots, steps, landmarks)
    Q = random_rotation(rng)
    a = _terms((positions, rotations, offsets, lms, visible, sigma)).features
    b = _terms((positions @ Q.T, Q @ rotations, offsets, lms @ Q.T, visible, sigma)).features
    for f in range(len(a)):
        T = np.kron(np.eye(len(a.support(f)) // 3), Q)
        _assert_close(b.block_of(f), T @ a.block_of(f) @ T.T, rel=1e-8)


def test_untriangulable_landmarks_are_left_out_with_a_reason():
    # two robots, one step; cameras at the origin and 5 up the z axis, both looking along +z
    positions = np.array([[[0.0, 0, 0], [0.0, 0, 5]]])
    rotations = np.broadcast_to(np.eye(3), (1, 2, 3, 3)).copy()
    offsets = np.zeros((2, 3))
    lms = np.array([[0.0, 0, 10], [1.0, 0, 10], [2.0, 1, 8], [0.0, 3, 9]])
    visible = np.zeros((4, 1, 2), dtype=bool)
    visible[0] = True      # both cameras on one line with it: parallel bearings
    visible[1, 0, 0] = True  # a single frame
    visible[2] = True      # proper parallax
    #            landmark 3 seen by nobody
    terms = feature_information(positions, rotations, offsets, lms, visible, 0.1)
    np.testing.assert_array_equal(terms.features.ids, [2])
    assert sorted(terms.rejected) == [0, 1, 3]
    assert "parallel" in terms.rejected[0]
    assert "single" in terms.rejected[1]
    assert "not visible" in terms.rejected[3]
    # a Scene built from it keeps only the triangulable landmark, with no crash
    sc = Scene(positions=positions, camera_rotation=rotations, camera_offset=offsets, landmarks=lms,
               sigma_vision=0.1, initial_covariance=np.eye(6), process_noise=np.eye(3), visible=visible)
    p = sc.build_problem()
    assert p.m == 1 and sorted(p.rejected) == [0, 1, 3]
    np.testing.assert_array_equal(p.scene["landmarks"], lms[[2]])


def test_visibility_field_of_view_and_range():
    positions = np.zeros((1, 1, 3))
    rot = np.eye(3)[None, None]  # optical axis +z
    lms = np.array([
        [0.0, 0, 5],            # straight ahead
        [0.0, 0, -5],           # behind
        [5.0, 0, 5.0 * 1.2],    # 39.8 deg off axis: inside a 90 deg field of view
        [5.0, 0, 5.0 * 0.8],    # 51.3 deg off axis: outside
        [0.0, 0, 20],           # too far
    ])
    vis = visibility(positions, rot, np.zeros((1, 3)), lms, fov_deg=90.0, max_range=10.0)
    np.testing.assert_array_equal(vis[:, 0, 0], [True, False, True, False, False])
    b = world_bearings(positions, rot, np.zeros((1, 3)), lms)
    np.testing.assert_allclose(b[0, 0, 0], [0, 0, 1])
    # the camera offset moves the centre: x + R offset
    vis = visibility(positions, rot, np.array([[0.0, 0.0, 15.0]]), lms, max_range=12.0)
    assert vis[4, 0, 0] and not vis[0, 0, 0]


def test_scene_problem_is_the_sum_of_its_parts(small_problem):
    p = small_problem
    np.testing.assert_allclose(p.prior, p.dynamics + p.network, atol=1e-12)
    sc = p.scene
    terms = feature_information(sc["positions"], sc["camera_rotation"], sc["camera_offset"], sc["landmarks"],
                                sc["visible"], sc["sigma_vision"])
    np.testing.assert_allclose(terms.features.block, p.features.block, atol=1e-12)
    np.testing.assert_array_equal(terms.features.index, p.features.index)


def test_rejected_inputs():
    positions, rotations, offsets, lms, visible, sigma = random_small_scene(np.random.default_rng(0), 2, 2, 2)
    with pytest.raises(InputError, match="'sigma_vision' must be positive"):
        feature_information(positions, rotations, offsets, lms, visible, np.array([0.1, -0.1]))
    with pytest.raises(InputError, match=r"'sigma_vision' must be a scalar or have shape \(2,\)"):
        feature_information(positions, rotations, offsets, lms, visible, np.ones(3))
    with pytest.raises(InputError, match=r"'visible' must have shape \(L, K, N\) = \(2, 2, 2\)"):
        feature_information(positions, rotations, offsets, lms, visible[:, :1], sigma)
    with pytest.raises(InputError, match=r"'camera_rotation' must have shape \(2, 2, 3, 3\)"):
        Scene(positions=positions, camera_rotation=rotations[:1], camera_offset=offsets, landmarks=lms,
              sigma_vision=0.1, initial_covariance=np.eye(6), process_noise=np.eye(3))
    with pytest.raises(InputError, match=r"'landmarks' must have shape \(L, 3\)"):
        Scene(positions=positions, camera_rotation=rotations, camera_offset=offsets, landmarks=lms[:, :2],
              sigma_vision=0.1, initial_covariance=np.eye(6), process_noise=np.eye(3))

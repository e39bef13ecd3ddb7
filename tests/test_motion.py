"""Motion prior H_bar (section IV-A) against the dense inverse of the stacked covariance."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from netfeat import InputError, NotPositiveDefiniteError, motion_information
from netfeat.models import stacked_covariance, team_process_noise
from reference import joint_covariance, random_spd


def _case(seed: int, robots: int, horizon: int, full_noise: bool):
    rng = np.random.default_rng(seed)
    A = np.eye(3) + 0.4 * rng.normal(size=(3, 3))  # non-symmetric transition
    assert not np.allclose(A, A.T)
    S0 = random_spd(rng, 3 * robots, 0.2, 2.0)  # correlated initial covariance
    Q = random_spd(rng, 3 * robots, 0.05, 0.5) if full_noise else random_spd(rng, 3, 0.05, 0.5)
    return A, S0, Q


@pytest.mark.parametrize("robots,horizon", [(1, 0), (1, 3), (2, 2), (3, 1), (3, 4)])
@pytest.mark.parametrize("full_noise", [False, True])
def test_information_is_inverse_of_stacked_covariance(robots, horizon, full_noise):
    A, S0, Q = _case(100 * robots + horizon, robots, horizon, full_noise)
    H = motion_information(A, S0, Q, robots, horizon)
    assert sp.issparse(H)
    n = 3 * robots * (horizon + 1)
    assert H.shape == (n, n)
    C = stacked_covariance(A, S0, Q, robots, horizon)
    Hd = H.toarray()
    ref = np.linalg.inv(C)
    np.testing.assert_allclose(Hd, ref, rtol=0, atol=1e-9 * np.abs(ref).max())
    # and H C = I directly, which does not depend on the conditioning of inv(C)
    np.testing.assert_allclose(Hd @ C, np.eye(n), atol=1e-9)


@pytest.mark.parametrize("full_noise", [False, True])
def test_stacked_covariance_matches_independent_construction(full_noise):
    """The paper's stacked covariance, built through x = T [x_t; delta...], for a non-symmetric A."""
    robots, horizon = 2, 3
    A, S0, Q = _case(7, robots, horizon, full_noise)
    Qteam = Q if full_noise else np.kron(np.eye(robots), Q)
    ref = joint_covariance(A, S0, Qteam, robots, horizon)
    np.testing.assert_allclose(stacked_covariance(A, S0, Q, robots, horizon), ref, rtol=1e-12, atol=1e-12)


def test_cross_covariance_uses_transpose_of_A():
    """Cov(x_t1, x_t2) = Sigma_t1 (A^T)^(t2 - t1) (docs/paper-notes.md, note 5), not A^(t2-t1) Sigma_t1."""
    robots, horizon = 1, 2
    A, S0, Q = _case(3, robots, horizon, False)
    C = stacked_covariance(A, S0, Q, robots, horizon)
    np.testing.assert_allclose(C[0:3, 6:9], S0 @ np.linalg.matrix_power(A.T, 2), rtol=1e-12)
    assert not np.allclose(C[0:3, 6:9], np.linalg.matrix_power(A, 2) @ S0)


def test_information_is_block_tridiagonal_in_time():
    robots, horizon = 2, 4
    A, S0, Q = _case(11, robots, horizon, True)
    H = motion_information(A, S0, Q, robots, horizon).toarray()
    d = 3 * robots
    for k1 in range(horizon + 1):
        for k2 in range(horizon + 1):
            blk = H[k1 * d:(k1 + 1) * d, k2 * d:(k2 + 1) * d]
            if abs(k1 - k2) > 1:
                assert np.all(blk == 0.0)
            elif k1 == k2:
                assert np.abs(blk).max() > 0
    # a diagonal Lambda and a block diagonal Sigma_t keep robots apart: no cross-robot entries
    S0 = np.kron(np.eye(robots), random_spd(np.random.default_rng(0), 3))
    H = motion_information(A, S0, 0.1 * np.eye(3), robots, horizon).toarray()
    r = np.arange(H.shape[0]) // 3 % robots
    assert np.all(H[r[:, None] != r[None, :]] == 0.0)


def test_single_integrator_random_walk():
    """A = I, Sigma_t = s0 I, Lambda = q I: the classic random-walk information matrix."""
    H = motion_information(np.eye(3), 4.0 * np.eye(3), 0.5 * np.eye(3), robots=1, horizon=2).toarray()
    T = np.array([[1 / 4 + 2, -2, 0], [-2, 4, -2], [0, -2, 2]])
    np.testing.assert_allclose(H, np.kron(T, np.eye(3)), atol=1e-12)


def test_team_process_noise():
    lam = np.diag([1.0, 2.0, 3.0])
    np.testing.assert_array_equal(team_process_noise(lam, 2), np.kron(np.eye(2), lam))
    full = random_spd(np.random.default_rng(1), 6)
    np.testing.assert_array_equal(team_process_noise(full, 2), full)
    with pytest.raises(InputError, match=r"'process_noise' must have shape \(3, 3\) or \(3N, 3N\)"):
        team_process_noise(np.eye(4), 2)


def test_rejected_inputs():
    I3 = np.eye(3)
    with pytest.raises(NotPositiveDefiniteError, match="'initial_covariance' is not positive definite"):
        motion_information(I3, -I3, I3, 1, 2)
    with pytest.raises(NotPositiveDefiniteError, match="'process_noise' is not positive definite"):
        motion_information(I3, I3, np.diag([1.0, 0.0, 1.0]), 1, 2)
    with pytest.raises(InputError, match="'process_noise' is not symmetric"):
        motion_information(I3, I3, np.array([[1.0, 0.5, 0], [0, 1, 0], [0, 0, 1]]), 1, 2)
    with pytest.raises(InputError, match="'transition' contains 1 non-finite"):
        motion_information(np.diag([1.0, np.nan, 1.0]), I3, I3, 1, 2)
    with pytest.raises(InputError, match=r"'transition' must have shape \(3, 3\)"):
        motion_information(np.eye(2), I3, I3, 1, 2)
    with pytest.raises(InputError, match=r"'initial_covariance' must have shape \(6, 6\)"):
        motion_information(I3, I3, I3, 2, 2)
    with pytest.raises(InputError, match=r"'robots' parameter must be an int in the range \[1, inf\)"):
        motion_information(I3, I3, I3, 0, 2)
    with pytest.raises(InputError, match="'horizon' parameter must be an int"):
        motion_information(I3, I3, I3, 1, 1.5)

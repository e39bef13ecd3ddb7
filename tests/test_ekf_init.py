"""The extended filter's landmark initialisation counts the robots' position uncertainty: rule 1 (its
own estimate) needs the depth known to DEPTH_RTOL from the joint covariance of ``y - c``, rule 2
(triangulation) needs parallax beyond ``PARALLAX_SIGMAS (sigma_angle + sigma_c / d)``."""

from __future__ import annotations

import numpy as np
import pytest

from netfeat.estimation import TeamFilter
from netfeat.estimation.filter import DEPTH_RTOL
from netfeat.estimation.measurements import PARALLAX_SIGMAS, bearing
from netfeat.scenarios.paper import PaperScenario
from netfeat.simulation import simulate

SIGMA = 0.01


def _two_views(baseline: float, robot_std: float) -> tuple[TeamFilter, np.ndarray]:
    """Two robots ``baseline`` apart see one landmark 4 ahead (exact bearings, no noise)."""
    x = np.array([[0.0, 0.0, 0.0], [baseline, 0.0, 0.0]])
    y = np.array([0.2, 4.0, 0.1])
    f = TeamFilter(x, robot_std**2 * np.eye(6))
    R = np.eye(3)
    obs = [(i, 5, R, bearing(x[i], R, y)[0]) for i in range(2)]
    f.update_unit_bearings(obs, SIGMA, {5: y})
    f.update_unit_bearings([], SIGMA, {5: y})
    return f, y


def _dense_depth_std(f: TeamFilter, robot: int) -> tuple[float, float]:
    """Depth std of landmark 0 from ``robot`` and the depth, from a dense inverse of the joint information."""
    S = np.linalg.inv(f.J)
    s = S @ f.h
    iy, ix = np.arange(6, 9), 3 * robot + np.arange(3)
    w = s[iy] - s[ix]
    b = w / np.linalg.norm(w)
    C = S[np.ix_(iy, iy)] + S[np.ix_(ix, ix)] - S[np.ix_(iy, ix)] - S[np.ix_(ix, iy)]
    return float(np.sqrt(b @ C @ b)), float(np.linalg.norm(w))


@pytest.mark.parametrize("baseline, robot_std", [(0.1, 0.01), (1.5, 0.01), (1.5, 0.5), (3.0, 0.05)])
def test_rule_one_matches_the_dense_depth_test(baseline, robot_std):
    f, _ = _two_views(baseline, robot_std)
    std, depth = _dense_depth_std(f, 1)
    _, det = f.joint_mean()
    assert (5 in det) == (std <= DEPTH_RTOL * depth)


def test_rule_one_counts_the_robots_uncertainty():
    """The same two views: determined with well-known robots, not with uncertain ones."""
    assert 5 in _two_views(1.5, 0.01)[0].joint_mean()[1]
    assert 5 not in _two_views(1.5, 0.5)[0].joint_mean()[1]
    assert 5 not in _two_views(0.1, 0.01)[0].joint_mean()[1]  # 1.4 degrees of parallax


def test_rule_two_needs_parallax_beyond_the_centres_uncertainty():
    f = TeamFilter(np.zeros((1, 3)), np.eye(3))
    phi = 5 * SIGMA  # beyond PARALLAX_SIGMAS sigma_angle, but not beyond 3 (sigma + sigma_c / d) for sigma_c = 0.04 d
    y = np.array([0.0, 4.0, 0.0])
    b0 = np.array([0.0, 1.0, 0.0])
    b1 = np.array([-np.sin(phi), np.cos(phi), 0.0])
    c1 = y - 4.0 * b1
    guess = np.array([9.0, 9.0, 9.0])
    f._first_guess[5] = guess
    for sigma_c, expect_triangulated in ((0.0, True), (0.04 * 4.0, False)):
        f._rays[5] = [(np.zeros(3), b0, sigma_c), (c1, b1, sigma_c)]
        y0 = f.linearization_point(5, {}, SIGMA)
        assert PARALLAX_SIGMAS * SIGMA < phi < PARALLAX_SIGMAS * (SIGMA + 0.04)
        if expect_triangulated:
            np.testing.assert_allclose(y0, y, atol=1e-9)
        else:
            np.testing.assert_array_equal(y0, guess)


@pytest.mark.slow
def test_the_run_that_diverged_stays_consistent():
    """Reduced size at sigma_angle 0.003, process 0.2, initial 0.3, seed 1, leverage: with the parallax
    rule on angular noise alone this run's final NEES / dof was 235 (a landmark triangulated from
    uncertain camera centres); now it stays below the single run's 99.9% chi-square quantile."""
    from scipy import stats

    sc = PaperScenario(robots=6, horizon=10, steps=40, landmarks=160, budget=6, world="nonlinear", method="leverage",
                       seed=1, sigma_angle=0.003, process_std=0.2, initial_std=0.3)
    r = simulate(sc)
    assert r.nees.max() < stats.chi2.ppf(0.999, 18)

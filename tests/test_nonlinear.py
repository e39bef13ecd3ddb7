"""The nonlinear world: unit bearings with angular noise, the residual and its Jacobians, the
landmark initialisation rule, the extended filter's consistency in the small-noise limit, the
scenario fields and the claims/report helpers."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import stats

from netfeat.errors import ConfigError
from netfeat.estimation import TeamFilter
from netfeat.estimation.measurements import (
    bearing,
    bearing_residual,
    initial_point,
    parallax_ratio,
    perturb_bearing,
    tangent_basis,
    triangulate,
)
from netfeat.experiments.casestudy.markdown import worlds_markdown
from netfeat.experiments.casestudy.nonlinear import nonlinear_claims
from netfeat.models.geometry import rotation_zyx
from netfeat.scenarios.paper import PaperScenario
from netfeat.simulation import simulate
from netfeat.simulation.world import nonlinear_bearings
from netfeat.stats import nees_interval

#: Jacobians against central differences (step 1e-6: truncation ~1e-12, rounding ~1e-10).
JAC_ATOL = 1e-7


def _random_geometry(rng):
    R = rotation_zyx(*rng.uniform(-np.pi, np.pi, size=3))
    c = rng.normal(size=3)
    y = c + R @ (np.array([0.0, 0.0, 1.0]) * rng.uniform(1.0, 6.0) + rng.normal(scale=0.5, size=3))
    m = perturb_bearing(bearing(c, R, y)[0], 0.05, rng)
    return c, R, y, m


def _numeric(f, x, h=1e-6):
    cols = []
    for k in range(len(x)):
        e = np.zeros(len(x))
        e[k] = h
        cols.append((f(x + e) - f(x - e)) / (2 * h))
    return np.stack(cols, axis=1)


@pytest.mark.parametrize("seed", range(10))
def test_residual_jacobians_match_central_differences(seed):
    rng = np.random.default_rng(seed)
    c, R, y, m = _random_geometry(rng)
    e, Hc, Hy = bearing_residual(c, R, y, m)
    np.testing.assert_allclose(Hc, _numeric(lambda v: bearing_residual(v, R, y, m)[0], c), atol=JAC_ATOL, rtol=0)
    np.testing.assert_allclose(Hy, _numeric(lambda v: bearing_residual(c, R, v, m)[0], y), atol=JAC_ATOL, rtol=0)
    # At the truth the residual is zero for a noiseless bearing.
    assert np.allclose(bearing_residual(c, R, y, bearing(c, R, y)[0])[0], 0.0, atol=1e-15)


def test_residual_information_is_the_linear_model_scaled_by_distance():
    """One noiseless bearing: H_y^T H_y / sigma^2 = (I - b b^T) / (sigma d)^2 (PaperScenario.sigma_angle)."""
    rng = np.random.default_rng(3)
    c, R, y, _ = _random_geometry(rng)
    u, d = bearing(c, R, y)
    _, _, Hy = bearing_residual(c, R, y, u)
    b = R @ u
    np.testing.assert_allclose(Hy.T @ Hy, (np.eye(3) - np.outer(b, b)) / d**2, atol=1e-12)


def test_tangent_basis_is_orthonormal_and_orthogonal():
    rng = np.random.default_rng(0)
    for _ in range(20):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        B = tangent_basis(u)
        np.testing.assert_allclose(B @ B.T, np.eye(2), atol=1e-14)
        np.testing.assert_allclose(B @ u, 0.0, atol=1e-14)


@pytest.mark.slow  # Monte Carlo
def test_angular_noise_has_the_stated_law():
    """Angle between m and u is ||xi||, xi ~ N(0, s^2 I_2): E[angle^2] = 2 s^2, and isotropic on the tangent plane."""
    rng = np.random.default_rng(7)
    u = np.array([0.3, -0.2, 0.9])
    u /= np.linalg.norm(u)
    s, n = 0.02, 4000
    ms = np.array([perturb_bearing(u, s, rng) for _ in range(n)])
    np.testing.assert_allclose(np.linalg.norm(ms, axis=1), 1.0, atol=1e-14)
    ang = np.arccos(np.clip(ms @ u, -1, 1))
    # mean of chi2(2) s^2 over n draws: relative sd sqrt(1/n) = 1.6%; 4 sd tolerance.
    assert abs(np.mean(ang**2) / (2 * s**2) - 1) < 4 / np.sqrt(n)
    comp = ms @ tangent_basis(u).T
    cov = np.cov(comp.T) / s**2
    np.testing.assert_allclose(cov, np.eye(2), atol=0.1)  # sd of each entry about sqrt(2 / n) = 0.022


def test_triangulation_and_initialisation_rule():
    y = np.array([0.5, 4.0, 0.2])
    c = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.1, 0.0]])
    b = (y - c) / np.linalg.norm(y - c, axis=1, keepdims=True)
    np.testing.assert_allclose(triangulate(c, b), y, atol=1e-12)
    np.testing.assert_allclose(initial_point(c, b), y, atol=1e-12)
    assert initial_point(c[:1], b[:1]) is None  # one ray
    assert initial_point(c[:2], np.array([b[0], b[0]])) is None  # parallel rays
    assert initial_point(c[:2], -b[:2]) is None  # the rays meet behind the cameras
    # Parallax below three noise standard deviations is noise, not geometry.
    phi = np.arccos(b[0] @ b[1])
    assert parallax_ratio(b[:2]) > 0
    assert initial_point(c[:2], b[:2], sigma_angle=phi / 2) is None
    assert initial_point(c[:2], b[:2], sigma_angle=phi / 10) is not None


def test_nonlinear_bearings_only_from_cameras_that_truly_see():
    sc = PaperScenario(robots=2, horizon=3, steps=5, landmarks=10, budget=2, fov_deg=60.0, max_range=5.0)
    R = np.stack([np.eye(3), np.eye(3)])  # optical axes along +z
    x = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 10.0]])
    L = np.array([[0.0, 0.0, 3.0],   # in front of robot 0; behind robot 1
                  [0.0, 0.0, -3.0],  # behind robot 0; 13 away from robot 1 (out of range)
                  [3.0, 0.0, 1.0]])  # outside robot 0's field of view
    obs = nonlinear_bearings(sc, x, R, np.zeros((2, 3)), L, [0, 1, 2], np.random.default_rng(0))
    assert [(i, l) for i, l, _, _ in obs] == [(0, 0)]
    _, _, Rm, m = obs[0]
    assert np.isclose(np.linalg.norm(m), 1.0)
    assert np.degrees(np.arccos(m @ np.array([0.0, 0.0, 1.0]))) < 5 * np.degrees(sc.sigma_angle)


def test_scenario_fields_are_validated():
    assert PaperScenario().world == "linear" and PaperScenario().estimator == "filter"
    with pytest.raises(ConfigError, match="'world' parameter must be one of linear, nonlinear"):
        PaperScenario(world="curved")
    with pytest.raises(ConfigError, match="'estimator' parameter must be one of filter, isam2"):
        PaperScenario(estimator="ukf")
    with pytest.raises(ConfigError, match="sigma_angle"):
        PaperScenario(sigma_angle=0.0)
    with pytest.raises(ConfigError, match="sigma_angle"):
        PaperScenario(sigma_angle=2.0)


def test_isam2_without_gtsam_is_refused_in_one_line(monkeypatch):
    import netfeat.estimation.gtsam_support as isam2

    monkeypatch.setattr(isam2, "gtsam_available", lambda: False)
    with pytest.raises(ConfigError, match=r'pip install "\.\[gtsam\]"') as info:
        PaperScenario(estimator="isam2")
    assert "\n" not in str(info.value)


def _small_noise(seed: int, eps: float = 1e-3, **kw) -> PaperScenario:
    """Every noise scaled by eps (links: alpha = eps^-2), so that the linearisation is accurate."""
    base = dict(robots=3, horizon=5, steps=8, landmarks=80, budget=5, world="nonlinear", method="uniform",
                initial_std=eps, process_std=eps, sigma_angle=eps, sigma_vision=3.4 * eps, alpha=eps**-2, seed=seed)
    base.update(kw)
    return PaperScenario(**base)


@pytest.mark.slow
def test_extended_filter_is_consistent_in_the_small_noise_limit():
    """sigma_angle -> 0 with the other noises: the final NEES of 20 independent runs lies in its 95% band.

    (sigma_angle -> 0 *alone* makes the EKF ever more optimistic: the linearisation error at an
    estimate that is still off by process_std stays, while the bearing noise vanishes.)
    """
    runs = [simulate(_small_noise(s)) for s in range(20)]
    final = np.array([r.nees[-1] for r in runs])
    lo, hi = nees_interval(9, len(final))
    assert lo <= final.mean() <= hi, (final.mean(), lo, hi)
    # The runs did see landmarks: candidates at most steps.  (The camera planner, this world's default, offers
    # only landmarks a camera has already seen, so a step of these 3-robot runs can have none: seeds 7 and 8
    # have one such step of 8.)
    assert all((r.candidates > 0).mean() >= 0.75 for r in runs)


@pytest.mark.slow
def test_extended_filter_is_optimistic_with_large_errors():
    """The same runs with the paper-like noise (errors of a unit at distances of a few units):
    the EKF's NEES is far above its chi-square band (this is what the report quantifies)."""
    runs = [simulate(_small_noise(s, eps=1.0, initial_std=0.5, process_std=0.3, sigma_angle=0.03, alpha=1.0,
                                  sigma_vision=0.1)) for s in range(10)]
    final = np.array([r.nees[-1] for r in runs])
    assert final.mean() > nees_interval(9, len(final))[1]


def test_filter_joint_mean_matches_dense_solve():
    """joint_mean: team mean equals estimate(); a determined landmark equals the dense solution."""
    rng = np.random.default_rng(2)
    N = 2
    f = TeamFilter(np.zeros((N, 3)), np.eye(3 * N))
    y = np.array([0.3, 3.0, 0.1])
    for i, c in enumerate([np.zeros(3), np.array([1.0, 0.0, 0.0])]):
        J = rng.normal(size=(3, 3))
        f.update_bearing(i, 7, J, J @ (c - y), 0.1)
    f.update_bearing(0, 9, np.eye(3)[:, [0, 1, 1]] * 1.0, np.zeros(3), 0.1)  # a rank-2 (undetermined) landmark
    mu, det = f.joint_mean()
    np.testing.assert_allclose(mu, f.estimate()[0], atol=1e-12)
    assert 7 in det and 9 not in det
    keep = np.r_[0:3 * N, 3 * N:3 * N + 3]
    drop = np.r_[3 * N + 3:3 * N + 6]
    Jd = f.J[np.ix_(keep, keep)] - f.J[np.ix_(keep, drop)] @ np.linalg.pinv(f.J[np.ix_(drop, drop)]) @ f.J[np.ix_(drop, keep)]
    hd = f.h[keep] - f.J[np.ix_(keep, drop)] @ np.linalg.pinv(f.J[np.ix_(drop, drop)]) @ f.h[drop]
    np.testing.assert_allclose(det[7], np.linalg.solve(Jd, hd)[3 * N:], atol=1e-9)


@pytest.mark.slow
def test_claims_and_markdown_from_trials():
    sc = PaperScenario(robots=3, horizon=5, steps=6, landmarks=80, budget=4)
    res = [simulate(sc.replace(world=w, method=m, seed=s)) for w in ("linear", "nonlinear")
           for m in ("leverage", "uniform") for s in (0, 1)]
    res += [simulate(sc.replace(world="linear", method="leverage", seed=s, beta=0.0)) for s in (0, 1)]
    claims = nonlinear_claims(res, beta=1.0)
    assert set(claims) == {"linear/filter", "nonlinear/filter"}
    lin = claims["linear/filter"]
    # The paired difference is the mean of per-seed differences; its t interval contains it.
    th = {(r.scenario.method, r.scenario.seed): r.theta[1:].mean() for r in res
          if r.scenario.world == "linear" and r.scenario.beta == 1.0}
    d = np.array([th[("leverage", s)] - th[("uniform", s)] for s in (0, 1)])
    p = lin.vs_uniform["leverage"]["theta"]
    assert np.isclose(p.mean, d.mean())
    half = stats.t.ppf(0.975, 1) * d.std(ddof=1) / np.sqrt(2)
    np.testing.assert_allclose(p.ci_95, [d.mean() - half, d.mean() + half])
    assert p.beats_uniform == bool(d.mean() < 0)
    assert lin.covariance_vs_beta.betas == [0.0, 1.0]
    a = lin.anees
    assert a.runs == 6 and a.dof == 9
    assert np.isclose(a.final, np.mean([r.nees[-1] for r in res if r.scenario.world == "linear"]))
    final = np.array([r.nees[-1] for r in res if r.scenario.world == "linear"])
    assert a.runs_above_97_5 == int(np.sum(final > stats.chi2.ppf(0.975, 9)))
    from netfeat.experiments.casestudy.verdicts import WorldClaims

    for c in claims.values():  # read back from JSON, key for key
        d = json.loads(json.dumps(c.to_dict()))
        assert WorldClaims.from_dict(d) == c and WorldClaims.from_dict(d).to_dict() == d
        assert d["vs_uniform"]["leverage"]["theta"]["beats_uniform"] == c.vs_uniform["leverage"]["theta"].beats_uniform
    lines = worlds_markdown(claims)
    text = "\n".join(lines)
    assert "linear/filter" in text and "nonlinear/filter" in text and "ANEES" in text


def test_example_config_runs_the_nonlinear_world():
    from pathlib import Path

    from netfeat.experiments.casestudy.config import load_config

    path = Path(__file__).resolve().parents[1] / "examples" / "nonlinear.toml"
    cfg = load_config(path, quick=True)
    assert cfg.scenario.world == "nonlinear" and cfg.scenario.estimator in ("filter", "isam2")
    assert {t.world for t in cfg.trials()} == {"nonlinear"}


@pytest.mark.slow
def test_run_combinations_runs_every_trial_in_order():
    from netfeat.experiments.casestudy.nonlinear import run_combinations

    base = PaperScenario(robots=3, horizon=3, steps=3, landmarks=60, budget=3)
    got = run_combinations(base, 2, methods=("uniform",), combos=(("linear", "filter"), ("nonlinear", "filter")),
                           betas=(0.0,))
    want = [base.replace(world=w, method=m, seed=s, beta=b) for w in ("linear", "nonlinear") for s in (0, 1)
            for m, b in (("uniform", 1.0), ("leverage", 0.0))]
    assert [r.scenario for r in got] == want
    np.testing.assert_array_equal(got[2].theta, simulate(want[2]).theta)

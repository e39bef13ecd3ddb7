"""The iSAM2 back end: GTSAM's ISAM2 agrees with the information filter where both are exact (the
linear world), its bearing factors' Jacobians match numerical derivatives, and it runs the
nonlinear world."""

from __future__ import annotations

import numpy as np
import pytest

from netfeat.scenarios.paper import PaperScenario
from netfeat.simulation import TrialLoop, simulate, time_estimators

gtsam = pytest.importorskip("gtsam")

from netfeat.estimation.gtsam_support import bearing_factor, linear_bearing_factor  # noqa: E402
from netfeat.estimation.measurements import bearing, perturb_bearing  # noqa: E402
from netfeat.models.geometry import rotation_zyx  # noqa: E402

#: The agreement tolerance (means absolute, marginals relative to their largest entry).
AGREE = 1e-6
JAC_ATOL = 1e-7


def _run_both(sc: PaperScenario, steps: int):
    loops = [TrialLoop(sc.replace(estimator=e)) for e in ("filter", "isam2")]
    for lp in loops:
        lp.run_to(steps)
    return [lp.filter.estimate() for lp in loops], loops


@pytest.mark.parametrize("eps", [1e-3, 1.0])
def test_linear_world_filter_and_isam2_agree(eps):
    """Same seeds, same selections: the final team means and joint marginals agree to 1e-6."""
    sc = PaperScenario(robots=3, horizon=5, steps=12, landmarks=80, budget=4, method="uniform", seed=4,
                       initial_std=0.3 * eps, process_std=0.2 * eps, sigma_vision=0.1 * eps, alpha=eps**-2)
    ((mf, Sf, Hf), (mi, Si, Hi)), loops = _run_both(sc, sc.steps)
    np.testing.assert_allclose(mi, mf, atol=AGREE, rtol=0)
    np.testing.assert_allclose(Si, Sf, atol=AGREE * np.abs(Sf).max(), rtol=0)
    # The runs did fuse landmarks (else the agreement would be trivial), and the truths agree.
    assert loops[1].filter._in_graph
    np.testing.assert_allclose(loops[0].x, loops[1].x, atol=1e-9)  # the control uses the estimate


def test_linear_world_trials_agree_step_by_step():
    sc = PaperScenario(robots=3, horizon=5, steps=10, landmarks=80, budget=4, method="leverage", seed=1)
    rf, ri = simulate(sc), simulate(sc.replace(estimator="isam2"))
    np.testing.assert_allclose(ri.estimate, rf.estimate, atol=AGREE, rtol=0)
    np.testing.assert_allclose(ri.nees, rf.nees, rtol=AGREE)
    assert [list(a) for a in ri.selected] == [list(a) for a in rf.selected]


def _values(x, y):
    v = gtsam.Values()
    v.insert(0, x)
    v.insert(1, y)
    return v


def _numeric_jacobian(factor, x, y, h=1e-6):
    cols = []
    for which in (0, 1):
        for k in range(3):
            e = np.zeros(3)
            e[k] = h
            pts = [x.copy(), y.copy()]
            pts[which] = pts[which] + e
            plus = factor.unwhitenedError(_values(*pts))
            pts[which] = pts[which] - 2 * e
            minus = factor.unwhitenedError(_values(*pts))
            cols.append((plus - minus) / (2 * h))
    return np.stack(cols, axis=1)


@pytest.mark.parametrize("seed", range(6))
def test_bearing_factor_jacobian_matches_numerical_derivative(seed):
    rng = np.random.default_rng(seed)
    R = rotation_zyx(*rng.uniform(-np.pi, np.pi, size=3))
    x = rng.normal(size=3)
    y = x + R @ np.array([0.2, -0.1, rng.uniform(2.0, 6.0)])
    m = perturb_bearing(bearing(x, R, y)[0], 0.03, rng)
    sigma = 0.03
    f = bearing_factor(gtsam, 0, 1, R, m, sigma, offset=np.array([0.05, 0.0, 0.1]))
    A, b = f.linearize(_values(x, y)).jacobian()
    np.testing.assert_allclose(A * sigma, _numeric_jacobian(f, x, y), atol=JAC_ATOL, rtol=0)
    np.testing.assert_allclose(-b * sigma, f.unwhitenedError(_values(x, y)), atol=1e-14)


def test_linear_bearing_factor_is_the_linear_residual():
    rng = np.random.default_rng(0)
    A0, b0 = rng.normal(size=(2, 3)), rng.normal(size=2)
    f = linear_bearing_factor(gtsam, 0, 1, A0, b0, 0.1)
    x, y = rng.normal(size=3), rng.normal(size=3)
    r = (A0 @ (x - y) - b0) / 0.1
    np.testing.assert_allclose(f.error(_values(x, y)), 0.5 * r @ r, rtol=1e-12)
    A, b = f.linearize(_values(x, y)).jacobian()
    np.testing.assert_allclose(A, np.hstack([A0, -A0]) / 0.1, atol=1e-12)
    np.testing.assert_allclose(b, -r, atol=1e-12)


#: iSAM2's graph error at its estimate may exceed batch Levenberg-Marquardt's on the same graph by
#: this fraction (0.1%).  GTSAM's shipped defaults (threshold 0.1, every 10th update,
#: one update a step) miss it by up to 1.4% on the run below.
LM_AGREE = 1e-3


@pytest.mark.slow
@pytest.mark.parametrize("seed, robots, sigma_angle", [(8, 3, 0.012), (1, 4, 0.012), (2, 4, 0.003)])
def test_isam2_reaches_batch_lm_on_its_own_graph_at_the_default_noise(seed, robots, sigma_angle):
    """At the default process, initial and link noise, iSAM2's estimate minimises its own graph."""
    sc = PaperScenario(robots=robots, horizon=5, steps=20, landmarks=100, budget=5, world="nonlinear",
                       estimator="isam2", method="uniform", seed=seed, sigma_angle=sigma_angle)
    lp = TrialLoop(sc)
    for t in (5, 10, 15, 20):
        lp.run_to(t)
        assert lp.filter._in_graph  # landmarks did enter
        e_isam, e_lm = lp.filter.graph_errors()
        assert e_isam <= (1 + LM_AGREE) * e_lm, (t, e_isam, e_lm)
    assert max(lp.filter.iterations) <= sc.isam2_max_iterations


@pytest.mark.slow
def test_shipped_gtsam_defaults_do_not_reach_lm():
    """The same check fails with GTSAM's defaults: the test above can fail."""
    sc = PaperScenario(robots=3, horizon=5, steps=20, landmarks=100, budget=5, world="nonlinear", estimator="isam2",
                       method="uniform", seed=8, isam2_relinearize_threshold=0.1, isam2_relinearize_skip=10,
                       isam2_max_iterations=1)
    lp = TrialLoop(sc)
    gaps = []
    for t in (5, 10, 15, 20):
        lp.run_to(t)
        e_isam, e_lm = lp.filter.graph_errors()
        gaps.append(e_isam / e_lm - 1)
    assert max(gaps) > 10 * LM_AGREE, gaps


@pytest.mark.slow
def test_isam2_is_consistent_at_the_default_noise():
    """Final NEES over 12 seeds at the default noise (no shrinking) lies in its chi-square band."""
    from netfeat.stats import nees_interval

    runs = [simulate(PaperScenario(robots=3, horizon=5, steps=10, landmarks=80, budget=5, world="nonlinear",
                                   estimator="isam2", method="uniform", seed=s)) for s in range(12)]
    final = np.array([r.nees[-1] for r in runs])
    lo, hi = nees_interval(9, len(final))
    assert lo <= final.mean() <= hi, final


def test_landmarks_enter_from_the_corrected_estimate():
    """A pending track is tried at the estimate after this step's motion and links, not the prediction."""
    sc = PaperScenario(robots=3, horizon=5, steps=6, landmarks=80, budget=5, world="nonlinear", estimator="isam2",
                       method="uniform", seed=3)
    lp = TrialLoop(sc)
    seen = []
    f = lp.filter
    original = f._initial_value

    def spy(tr, estimate):
        if len(tr.rays) >= 2:  # a track that may enter
            seen.append(max(float(np.abs(estimate(xk) - f._position(f.isam.calculateBestEstimate(), xk)).max())
                            for xk, _, _ in tr.rays))
        return original(tr, estimate)

    f._initial_value = spy
    lp.run_to(6)
    assert seen and max(seen) < 1e-9


def test_isam2_scenario_keys_are_validated():
    from netfeat.errors import ConfigError

    for bad in (dict(isam2_relinearize_threshold=0.0), dict(isam2_relinearize_threshold=float("nan")),
                dict(isam2_relinearize_skip=0), dict(isam2_max_iterations=0), dict(isam2_max_iterations=1.5)):
        with pytest.raises(ConfigError, match="isam2_"):
            PaperScenario(**bad)
    sc = PaperScenario()
    assert np.isclose(sc.relinearize_threshold, 0.25 * sc.sigma_angle * 3.4)
    assert "isam2_max_iterations" not in sc.to_dict()  # defaults stay out of configs and sweep ids
    assert PaperScenario(isam2_relinearize_threshold=1).to_dict()["isam2_relinearize_threshold"] == 1.0


def test_indeterminate_isam2_is_one_line():
    """sigma_angle far below the other noise: GTSAM's indeterminate system becomes one NetfeatError line."""
    from netfeat.errors import NetfeatError

    sc = PaperScenario(robots=3, horizon=5, steps=6, landmarks=80, budget=5, world="nonlinear", estimator="isam2",
                       method="uniform", seed=0)
    # The scenario refuses sigma_angle below 1e-6; the estimator's own guard is tested past that check.
    object.__setattr__(sc, "sigma_angle", 1e-9)
    with pytest.raises(NetfeatError, match="iSAM2 could not solve") as info:
        simulate(sc)
    assert "\n" not in str(info.value)


def test_time_estimators_reports_both():
    out = time_estimators(steps=4, robots=3, horizon=4, landmarks=60, budget=3)
    assert out["filter_ms"] > 0 and out["isam2_ms"] > 0
    assert np.isclose(out["ratio"], out["isam2_ms"] / out["filter_ms"])


@pytest.mark.parametrize("baseline, enters", [(0.05, False), (0.3, False), (2.0, True)])
def test_a_track_enters_once_its_views_know_its_depth(baseline, enters):
    """Two exact views of a landmark 4 ahead, sigma_angle 0.01: 0.7 degrees of parallax is within the noise;
    4.3 degrees triangulate but leave the depth std at about 19% (over DEPTH_RTOL, it waits); 28 degrees
    determine it (it enters)."""
    from netfeat.estimation.isam2 import TeamISAM2

    x = np.array([[0.0, 0.0, 0.0], [baseline, 0.0, 0.0]])
    y = np.array([0.2, 4.0, 0.1])
    f = TeamISAM2(x, 1e-4 * np.eye(6), relinearize_threshold=1e-3, relinearize_skip=1, max_iterations=5,
                  landmark_prior_std=6.0, landmark_init="triangulate")
    f.predict(np.zeros((2, 3)), 1e-6 * np.eye(6))
    f.update_unit_bearings([(i, 5, np.eye(3), bearing(x[i], np.eye(3), y)[0]) for i in range(2)], 0.01, {5: y})
    f.commit()
    assert bool(f._in_graph) == enters
    if enters:
        np.testing.assert_allclose(f.isam.calculateBestEstimate().atPoint3(f._track[5]), y, atol=1e-3)

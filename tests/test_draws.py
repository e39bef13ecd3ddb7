"""Common random numbers: draws keyed by meaning, and two methods sharing them in the loop."""

from __future__ import annotations

import numpy as np

from netfeat.estimation import TeamFilter
from netfeat.scenarios.paper import PaperScenario
from netfeat.simulation import loop as casestudy
from netfeat.simulation.draws import bearing_noise, keyed_rng, link_noise, process_noise, selection_rng


def test_a_value_depends_on_its_key_only():
    assert np.array_equal(bearing_noise(5, 3, 17, 4)[2], bearing_noise(5, 3, 17, 9)[2])  # team size
    assert not np.array_equal(bearing_noise(5, 3, 17, 4), bearing_noise(5, 3, 18, 4))  # landmark
    assert not np.array_equal(bearing_noise(5, 3, 17, 4), bearing_noise(5, 4, 17, 4))  # step
    assert not np.array_equal(bearing_noise(5, 3, 17, 4), bearing_noise(6, 3, 17, 4))  # seed
    L = np.linalg.cholesky(np.diag([1.0, 4.0, 9.0]))
    assert np.array_equal(process_noise(1, 2, L, 3)[1], process_noise(1, 2, L, 5)[1])
    assert link_noise(1, 2, 4).shape == (4, 4, 3)
    a, b = selection_rng(1, 2).random(3), selection_rng(1, 2).random(3)
    assert np.array_equal(a, b) and not np.array_equal(a, selection_rng(1, 3).random(3))
    # domains do not meet: the same words under two domains give different draws
    assert not np.array_equal(keyed_rng(1, "link", 2).random(3), keyed_rng(1, "selection", 2).random(3))


def test_keyed_noise_has_the_stated_law():
    """Seeded Monte Carlo over steps: process noise has covariance L L^T (2,000 draws of 10 robots:
    sample variances within 8% of 1, 4, 9; about 5 standard errors)."""
    L = np.linalg.cholesky(np.diag([1.0, 4.0, 9.0]))
    d = np.concatenate([process_noise(0, t, L, 10) for t in range(2000)])
    assert np.allclose(d.var(axis=0), [1.0, 4.0, 9.0], rtol=0.08)
    assert abs(np.corrcoef(d[:, 0], d[:, 1])[0, 1]) < 0.03


def _bearing_noise_seen(method: str, monkeypatch, steps: int = 8) -> dict:
    """{(t, robot, landmark): the bearing's noise z - J (x_r - y_l)} of one trial."""
    sc = PaperScenario(robots=3, horizon=4, steps=steps, landmarks=120, budget=2, method=method, seed=2)
    seen: list = []
    orig = TeamFilter.update_bearing
    monkeypatch.setattr(TeamFilter, "update_bearing",
                        lambda self, r, l, J, z, s: (seen.append((r, l, J, z)), orig(self, r, l, J, z, s))[1])
    loop = casestudy.TrialLoop(sc)
    out = {}
    for t in range(steps):
        _, ids = loop.select(loop.plan())
        seen.clear()
        loop.advance(ids)
        for r, l, J, z in seen:
            out[(t, r, l)] = z - J @ (loop.x[r] - loop.landmarks[l])
    return out


def test_two_methods_get_the_same_noise_on_the_same_bearing(monkeypatch):
    a = _bearing_noise_seen("leverage", monkeypatch)
    b = _bearing_noise_seen("uniform", monkeypatch)
    common = sorted(set(a) & set(b))
    assert len(common) >= 5 and len(set(a) ^ set(b)) > 0  # they share some bearings and differ on others
    for k in common:
        np.testing.assert_allclose(a[k], b[k], rtol=0, atol=1e-12)

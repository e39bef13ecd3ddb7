"""The pooled NEES of a run is pooled over its seeds: the trials of one seed share their noise (common random
numbers), so the seeds, not the trials, are the independent runs of the chi-square band."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from netfeat.experiments.casestudy.verdicts import PooledNees, pooled_nees
from netfeat.stats import nees_interval


def _trial(seed: int, final: float, robots: int = 2):
    return SimpleNamespace(scenario=SimpleNamespace(seed=seed, robots=robots), nees=np.array([1.0, final]))


def test_pooled_over_seeds():
    trials = [_trial(0, 4.0), _trial(0, 8.0), _trial(1, 6.0), _trial(1, 6.0), _trial(2, 9.0), _trial(2, 3.0)]
    p = pooled_nees(trials)
    assert (p.runs, p.seeds, p.dof) == (6, 3, 6)
    assert p.final_mean == pytest.approx(np.mean([6.0, 6.0, 6.0]))
    assert p.interval_95 == pytest.approx(nees_interval(6, 3))  # three independent runs, not six
    assert p.consistent
    one_each = pooled_nees([_trial(s, 6.0) for s in range(6)])
    assert one_each.interval_95 == pytest.approx(nees_interval(6, 6)) and one_each.seeds == 6  # as before
    assert PooledNees(**{k: v for k, v in p.to_dict().items()}).seeds == 3
    old = {k: v for k, v in p.to_dict().items() if k != "seeds"}  # a summary written before seeds were counted
    assert PooledNees(**old).seeds is None and "seeds" not in PooledNees(**old).to_dict()


@pytest.mark.slow
def test_seed_pooling_keeps_its_coverage_under_common_random_numbers():
    """Seeded Monte Carlo: 3 seeds of 8 trials, each seed's trials strongly correlated (one shared chi-square
    draw plus a little own noise), every run consistent (mean dof).  Pooled over seeds, the 95% band holds the
    pooled mean in at least 93% of 4,000 repeats; pooled over trials as if independent it holds it far less."""
    rng = np.random.default_rng(20261222)
    dof, seeds, trials, repeats = 6, 3, 8, 4000
    hit_seeds = hit_trials = 0
    lo_s, hi_s = nees_interval(dof, seeds)
    lo_t, hi_t = nees_interval(dof, seeds * trials)
    for _ in range(repeats):
        shared = rng.chisquare(dof, size=(seeds, 1))
        own = rng.chisquare(dof, size=(seeds, trials))
        final = 0.9 * shared + 0.1 * own  # mean dof, correlation about 0.99 within a seed
        runs = [_trial(s, float(v)) for s in range(seeds) for v in final[s]]
        p = pooled_nees([SimpleNamespace(scenario=SimpleNamespace(seed=r.scenario.seed, robots=dof // 3),
                                         nees=r.nees) for r in runs])
        hit_seeds += lo_s <= p.final_mean <= hi_s
        hit_trials += lo_t <= p.final_mean <= hi_t
    assert hit_seeds / repeats >= 0.93, hit_seeds / repeats
    assert hit_trials / repeats <= 0.75, hit_trials / repeats

"""A run's writer only writes: what the report draws is recorded while computing (the scene's
snapshot, the decentralized figures of merit), and the budget check counts candidates without a filter."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from netfeat.errors import ConfigError
from netfeat.scenarios.paper import PaperScenario
from netfeat.simulation.trial import first_step_candidates, problem_at


@pytest.mark.parametrize("changes", [
    {},  # the paper's scenario
    {"robots": 4, "horizon": 3, "steps": 5, "landmarks": 80},
    {"robots": 6, "horizon": 10, "steps": 12, "landmarks": 160, "seed": 3, "fov_deg": 90.0},
    {"robots": 5, "horizon": 4, "steps": 6, "landmarks": 300, "seed": 7, "max_range": 3.0, "trajectory_scale": 2.0},
    {"robots": 3, "horizon": 2, "steps": 4, "landmarks": 30, "estimator": "isam2"},
    {"robots": 3, "horizon": 2, "steps": 4, "landmarks": 30, "world": "nonlinear", "estimator": "isam2", "planner": "paper"},
    {"robots": 3, "horizon": 2, "steps": 4, "landmarks": 40, "world": "nonlinear", "seed": 11, "planner": "paper"},
    {"robots": 4, "horizon": 5, "steps": 6, "landmarks": 90, "world": "nonlinear", "estimator": "isam2", "planner": "camera"},
    {"robots": 4, "horizon": 5, "steps": 6, "landmarks": 90, "world": "nonlinear", "seed": 11},  # camera: the default
    {"robots": 4, "horizon": 5, "steps": 6, "landmarks": 90, "seed": 5, "planner": "camera"},  # linear world
])
def test_first_step_candidates_equal_those_of_the_first_planned_problem(changes):
    sc = PaperScenario(**changes)
    m = problem_at(sc, 0).m
    assert m > 0
    assert first_step_candidates(sc) == m


def test_first_step_candidates_on_the_sparse_visibility_path(monkeypatch):
    """Scenes above DENSE_VISIBILITY_MAX find visibility with a tree; the count follows the same path."""
    import netfeat.scenarios.scene as scene_module
    import netfeat.simulation.loop as loop_module

    sc = PaperScenario(robots=4, horizon=3, steps=5, landmarks=120, seed=2)
    dense = first_step_candidates(sc)
    monkeypatch.setattr(scene_module, "DENSE_VISIBILITY_MAX", 10)
    monkeypatch.setattr(loop_module, "DENSE_VISIBILITY_MAX", 10)
    assert first_step_candidates(sc) == problem_at(sc, 0).m == dense


def test_budget_above_the_first_step_candidates_is_refused():
    from netfeat.experiments.casestudy.run import check_budget_fits

    sc = PaperScenario(robots=4, horizon=3, steps=5, landmarks=80)
    m = problem_at(sc, 0).m
    check_budget_fits(sc.replace(budget=m))  # exactly the candidates: accepted
    with pytest.raises(ConfigError, match=rf"'scenario.budget' parameter \({m + 1}\) is larger than the {m} candidate"):
        check_budget_fits(sc.replace(budget=m + 1))
    with pytest.raises(ConfigError, match="^Trial x: 'budget' = 99 is larger than the 3 candidate"):
        check_budget_fits(sc.replace(budget=99), candidates=3, subject="Trial x: 'budget' = 99")


@pytest.mark.slow
def test_snapshot_is_the_problem_the_loop_plans_at_that_step():
    """simulate(snapshot_at=t) records the problem problem_at(sc, t) rebuilds, its leverage pi and the trial's own
    picks at t (the scene view's "leverage picks marked" are what the trial chose, not a fresh draw)."""
    from netfeat.scores import leverage_scores
    from netfeat.simulation import selector_for, simulate

    sc = PaperScenario(robots=4, horizon=3, steps=6, landmarks=80, budget=4, method="leverage")
    res = simulate(sc, snapshot_at=3)
    shot = res.snapshot
    assert shot is not None and shot.step == 3
    again = problem_at(sc, 3)
    assert shot.problem.m == again.m > 0
    np.testing.assert_array_equal(shot.problem.features.ids, again.features.ids)
    np.testing.assert_array_equal(shot.problem.dense_prior, again.dense_prior)
    np.testing.assert_array_equal(shot.problem.scene["landmarks"], again.scene["landmarks"])
    np.testing.assert_allclose(shot.pi, leverage_scores(again).pi, rtol=1e-12, atol=1e-15)
    ids = shot.problem.features.ids
    np.testing.assert_array_equal(ids[shot.picks], res.selected[3])  # the trial's own choice at step 3
    # ... which is not what a fresh rng = 0 draw picks on this seed (so the check above can fail).
    assert not np.array_equal(np.sort(shot.picks), np.sort(selector_for(sc).select(again, 4, rng=0).selected))
    assert simulate(sc).snapshot is None
    np.testing.assert_array_equal(simulate(sc).theta, res.theta)  # recording changes nothing of the trial


@pytest.fixture(scope="module")
def study():
    from netfeat.experiments.casestudy.config import load_config
    from netfeat.experiments.casestudy.run import run_case_study

    base = load_config(None, quick=True)
    sc = base.scenario.replace(robots=4, horizon=3, steps=4, landmarks=80, budget=4, comm_range=2.5, hops=1)
    cfg = dataclasses.replace(base, scenario=sc, seeds=2, workers=1, betas=(1.0, 2.0), planned_every=0,
                              methods=("leverage", "uniform", "decentralized-leverage"))
    return run_case_study(cfg)


@pytest.mark.slow
def test_a_computed_run_is_written_with_the_trial_loop_out_of_reach(study, tmp_path, monkeypatch):
    import netfeat.experiments.casestudy.decentralized as decentral
    import netfeat.scores as scores
    import netfeat.selection.decentralized as team
    import netfeat.simulation as simulation
    import netfeat.simulation.loop as loop
    import netfeat.simulation.trial as trial
    from netfeat.experiments.casestudy.run import write_run

    def boom(*a, **k):
        raise AssertionError("the writer ran a simulation")

    for method in ("__init__", "plan", "select", "advance", "run_to"):  # also where a module holds the class
        monkeypatch.setattr(loop.TrialLoop, method, boom)
    for module, names in ((trial, ("simulate", "problem_at", "snapshot", "first_step_candidates", "TrialLoop")),
                          (simulation, ("simulate", "problem_at", "TrialLoop", "selector_for")),
                          (loop, ("TrialLoop", "selector_for")),
                          (decentral, ("score_errors", "message_costs", "report_figures_of_merit", "run_team",
                                       "team_accuracy", "paired_ratios", "leverage_scores")),
                          (team, ("run_team",)), (scores, ("leverage_scores",))):
        for name in names:
            monkeypatch.setattr(module, name, boom)

    out = write_run(study, tmp_path)
    for name in ("summary.json", "report.md", "config.toml", "timing.json", "scene.png", "scene.html",
                 "decentral.png", "estimation_error.png", "histogram_pi.png"):
        assert (out.folder / name).stat().st_size > 0, name
    report = (out.folder / "report.md").read_text()
    assert "## Decentralized selection (`decentralized-leverage`)" in report
    assert f"### The scene at step {study.scene.step} (seed 0, leverage)" in report
    assert "| 1 | " in report and "| 16 | " in report  # the hops table and the bytes-against-N table
    assert out.summary == study.summary


@pytest.mark.slow
def test_the_run_records_the_scene_of_its_first_leverage_trial(study):
    sc = study.config.scenario
    first = next(r for r in study.results if r.scenario == sc.replace(method="leverage", beta=float(sc.beta)))
    assert first.snapshot is study.scene and study.scene.step == sc.steps // 2
    assert sum(r.snapshot is not None for r in study.results) == 1  # only the trial the report draws
    assert study.decentral is not None and set(study.decentral.to_dict()) == {"errors", "costs"}
    assert study.decentral.errors.hops == [1, 2, 3] and study.decentral.costs.robots == [4, 8, 16]


@pytest.mark.slow
def test_a_run_without_that_trial_computes_the_scene_apart():
    """With leverage run at no beta of the comparison the snapshot is computed by the run, not the writer."""
    from netfeat.experiments.casestudy.config import load_config
    from netfeat.experiments.casestudy.run import run_case_study
    from netfeat.scores import leverage_scores

    base = load_config(None, quick=True)
    sc = base.scenario.replace(robots=4, horizon=3, steps=4, landmarks=80, budget=4)
    cfg = dataclasses.replace(base, scenario=sc, seeds=1, workers=1, betas=(2.0,), planned_every=0, corollary=False,
                              methods=("uniform",), connectivity_method="uniform")
    got = run_case_study(cfg)
    assert got.scene is not None and got.decentral is None
    want = problem_at(sc.replace(method="leverage"), 2)
    np.testing.assert_array_equal(got.scene.pi, leverage_scores(want).pi)


def _inverse(x: float) -> float:
    if x == 0:
        raise ZeroDivisionError("job 0")
    return 1.0 / x


@pytest.mark.parametrize("workers", [1, pytest.param(2, marks=pytest.mark.slow)])
def test_every_pool_goes_through_the_executor_in_order_and_raises_the_first_failure(workers):
    """run_all (used by run_combinations and team_accuracy) returns results in job order and raises a failure."""
    from netfeat.experiments.executor import run_all

    assert run_all(_inverse, [4.0, 2.0, 1.0, 0.5], workers) == [0.25, 0.5, 1.0, 2.0]
    with pytest.raises(ZeroDivisionError, match="job 0"):
        run_all(_inverse, [1.0, 0.0, 2.0], workers)


@pytest.mark.slow
@pytest.mark.parametrize("mean, where, verdict", [(1.0, "inside", "**supported**"), (9.0, "above", "**not supported**"),
                                                  (-1.0, "below", "**not supported**")])
def test_the_pooled_nees_sentence_says_where_the_mean_lies(study, mean, where, verdict):
    from netfeat.experiments.casestudy.markdown import _claims_section
    from netfeat.experiments.casestudy.verdicts import PooledNees

    lo, hi = 0.5, 2.0
    pooled = PooledNees(runs=8, dof=3, final_mean=mean, interval_95=(lo, hi), consistent=lo <= mean <= hi)
    claims = dataclasses.replace(study.summary.claims, estimator_consistent=pooled.consistent)
    summary = dataclasses.replace(study.summary, nees_pooled=pooled, claims=claims)
    line = next(x for x in _claims_section(summary) if x.startswith("**The estimator is honest.**"))
    assert f"{verdict}: over all 8 trials" in line
    assert f"is {mean:.2f} for 3 degrees of freedom, {where} the two-sided 95% interval" in line


@pytest.mark.slow
def test_the_pooled_nees_sentence_says_when_trials_share_seeds(study):
    from netfeat.experiments.casestudy.markdown import _pooled_nees_claim

    line = _pooled_nees_claim(study.summary)  # 2 seeds, several trials each: pooled over the seeds
    seeds = {s for g in study.summary.by_method.values() for s in g.seeds}
    pooled = study.summary.nees_pooled
    assert pooled.runs > len(seeds) == pooled.seeds == 2
    assert f"trials from {len(seeds)} seeds" in line and "of 2 independent runs" in line and "too narrow" not in line
    # A summary written before the seeds were counted pooled its trials: its sentence says that is too narrow.
    old = dataclasses.replace(study.summary, nees_pooled=dataclasses.replace(pooled, seeds=None))
    assert f"trials come from {len(seeds)} seeds" in _pooled_nees_claim(old) and "too narrow" in _pooled_nees_claim(old)
    one = {m: dataclasses.replace(g, seeds=tuple(range(100 + 10 * k, 100 + 10 * k + 50)))
           for k, (m, g) in enumerate(study.summary.by_method.items())}
    more = {b: dataclasses.replace(g, seeds=tuple(range(1000 + 100 * k, 1000 + 100 * k + 50)))
            for k, (b, g) in enumerate(study.summary.by_beta.items())}
    independent = dataclasses.replace(old, by_method=one, by_beta=more)
    assert "too narrow" not in _pooled_nees_claim(independent)  # as many seeds as trials, or more

"""``run.worlds``: extra world/estimator trials on the same seeds, summary.json's ``worlds``, the report
section, timing.json's ``estimators`` and the bench's ``estimators`` section (issue 14 integration)."""

from __future__ import annotations

import pytest

from netfeat.errors import ConfigError
from netfeat.experiments.casestudy.config import RunConfig, config_from_dict, dump_config
from netfeat.experiments.casestudy.nonlinear import nonlinear_claims
from netfeat.experiments.casestudy.results import RunSummary
from netfeat.experiments.casestudy.run import run_case_study

TINY = {"robots": 3, "horizon": 5, "steps": 6, "landmarks": 80, "budget": 4}


def _config(**run) -> RunConfig:
    base = {"methods": ["leverage", "uniform"], "betas": [0.0, 1.0], "corollary": False, "seeds": 2,
            "planned_every": 0, "workers": 1}
    return config_from_dict({"scenario": TINY, "run": {**base, **run}})


@pytest.mark.parametrize("value, match", [
    ("linear/filter", "'run.worlds' must be a list"),
    (["linear"], "world/estimator"),
    (["curved/filter"], "world/estimator"),
    (["linear/ekf"], "world/estimator"),
    ([3], "got 3"),
    (["nonlinear/filter", "nonlinear/filter"], "twice"),
])
def test_bad_worlds_are_refused_in_one_line(value, match):
    with pytest.raises(ConfigError, match=match) as info:
        config_from_dict({"run": {"worlds": value}})
    assert "\n" not in str(info.value)


def test_isam2_in_worlds_without_gtsam_is_refused_up_front(monkeypatch):
    import netfeat.estimation.gtsam_support as isam2

    monkeypatch.setattr(isam2, "gtsam_available", lambda: False)
    with pytest.raises(ConfigError, match=r'estimator = "isam2" needs GTSAM: pip install "\.\[gtsam\]"') as info:
        config_from_dict({"run": {"worlds": ["linear/filter", "nonlinear/isam2"]}})
    assert "\n" not in str(info.value)
    config_from_dict({"run": {"worlds": ["nonlinear/filter"]}})  # no gtsam needed


def test_worlds_round_trip_and_trials():
    import tomllib

    assert RunConfig().worlds == () and RunConfig().to_dict()["run"]["worlds"] == []
    cfg = _config(worlds=["linear/filter", "nonlinear/filter"])
    back = config_from_dict(tomllib.loads(dump_config(cfg)))
    assert back == cfg
    extra = cfg.world_trials()
    # linear/filter is the scenario's own combination: only nonlinear/filter adds trials, the methods at the
    # comparison beta and the connectivity method at each beta (beta 1 already counted), per seed.
    assert {(t.world, t.estimator) for t in extra} == {("nonlinear", "filter")}
    assert sorted((t.method, t.beta, t.seed) for t in extra) == sorted(
        [(m, 1.0, s) for m in ("leverage", "uniform") for s in (0, 1)] + [("leverage", 0.0, s) for s in (0, 1)])
    assert _config().world_trials() == []


@pytest.fixture(scope="module")
def studies():
    plain = run_case_study(_config())
    both = run_case_study(_config(worlds=["linear/filter", "nonlinear/filter"]))
    return plain, both


@pytest.mark.slow
def test_summary_worlds_key(studies):
    plain, both = studies
    assert "worlds" not in plain.summary.to_dict() and plain.summary.worlds is None
    # by_method / by_beta stay those of scenario.world/estimator: identical with and without run.worlds.
    d_plain, d_both = plain.summary.to_dict(), both.summary.to_dict()
    assert d_both.pop("worlds") is not None
    assert d_plain == d_both
    assert [r.scenario for r in both.results] == [r.scenario for r in plain.results]
    w = both.summary.worlds
    assert set(w) == {"linear/filter", "nonlinear/filter"}
    assert w == nonlinear_claims(both.results + both.world_results, beta=1.0, connectivity_method="leverage")
    for lab in w:  # the same seeds and trial set in every column
        assert w[lab].methods["uniform"].seeds == [0, 1]
        assert w[lab].covariance_vs_beta.betas == [0.0, 1.0]
        assert w[lab].anees.runs == 6
    assert {r.scenario.world for r in both.world_results} == {"nonlinear"}
    assert RunSummary.from_json(both.summary.to_json()) == both.summary


@pytest.mark.slow
def test_timing_and_report_section(studies):
    from netfeat.experiments.casestudy.markdown import report_markdown

    plain, both = studies
    assert plain.timing.estimators is None and "estimators" not in plain.timing.to_dict()
    est = both.timing.estimators
    assert set(est) == {"linear/filter", "nonlinear/filter"}
    assert est["nonlinear/filter"].steps == 6 * 6  # six trials of six steps
    assert all(v.ms_mean > 0 for v in est.values())
    assert both.timing.to_dict()["estimators"]["nonlinear/filter"] == {**vars(est["nonlinear/filter"])}
    text = report_markdown(both.config, both.summary, both.timing, {})
    assert "## Linear and nonlinear worlds, filter and iSAM2" in text
    assert "| nonlinear/filter |" in text and "ANEES" in text
    assert "Linear and nonlinear worlds" not in report_markdown(plain.config, plain.summary, plain.timing, {})


@pytest.mark.slow
def test_bench_estimators_section(monkeypatch):
    import netfeat.estimation.gtsam_support as isam2
    import netfeat.simulation.timing as nl
    from netfeat.bench import SECTIONS
    from netfeat.bench.estimators import ISAM2_AIM, estimators_section

    assert "estimators" in SECTIONS
    monkeypatch.setattr(isam2, "gtsam_available", lambda: False)
    assert estimators_section(True, 0).skipped == "gtsam is not installed"
    monkeypatch.setattr(isam2, "gtsam_available", lambda: True)
    calls = []

    def fake(names, steps, seed, world, warm, check_lm=False, **scenario):
        calls.append((steps, seed, world, warm, tuple(names)))
        f, i = 10.0, (20.0 if world == "linear" else 40.0)
        out = {name: {"ms_mean": ms, "ms_median": ms, "ms_last_quarter": ms, "step_ms": 2 * f}
               for name, ms in (("filter", f), ("isam2", i), ("fixed-lag", 1.5 * f))}
        out["isam2"]["iterations_mean"] = out["fixed-lag"]["iterations_mean"] = 3.0
        if check_lm and world == "nonlinear":
            out["isam2"].update(graph_error=100.0, lm_graph_error=100.0)
        return out

    monkeypatch.setattr(nl, "time_estimator_steps", fake)
    out = estimators_section(True, 3)
    assert [c[2] for c in calls] == ["linear", "nonlinear"] and all(c[1] == 3 and c[3] == 1 for c in calls)
    assert all({"filter", "isam2", "fixed-lag"} <= set(c[4]) for c in calls)
    fl = out.by_steps[str(out.steps)]["nonlinear"]["fixed-lag"]
    assert fl.ratio_to_filter == 1.5 and fl.meets_aim is True and out.by_steps[str(out.steps)]["linear"]["filter"].meets_aim is None
    assert out.linear is not None and out.nonlinear is not None
    assert out.linear.meets_aim is (2.0 <= ISAM2_AIM) and out.nonlinear.meets_aim is (4.0 <= ISAM2_AIM)


def test_example_compares_both_estimators_with_the_linear_world():
    from pathlib import Path

    from netfeat.estimation.gtsam_support import gtsam_available
    from netfeat.experiments.casestudy.config import load_config

    if not gtsam_available():
        pytest.skip("examples/nonlinear.toml needs gtsam")
    cfg = load_config(Path(__file__).resolve().parents[1] / "examples" / "nonlinear.toml", quick=True)
    assert cfg.world_label == "nonlinear/isam2"
    assert set(cfg.worlds) == {"linear/filter", "nonlinear/filter", "nonlinear/isam2"}
    assert {(t.world, t.estimator) for t in cfg.world_trials()} == {("linear", "filter"), ("nonlinear", "filter")}
    assert {t.seed for t in cfg.world_trials()} == {t.seed for t in cfg.trials()}

"""The case study (section VI) on the reduced, seeded configuration of ``netfeat run --quick``."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from netfeat.cli import main
from netfeat.errors import ConfigError, InputError
from netfeat.experiments.casestudy.config import RunConfig, config_from_dict, dump_config, load_config
from netfeat.experiments.casestudy.results import SCHEMA_VERSION, RunSummary
from netfeat.experiments.casestudy.run import run_case_study, run_trials, summarize, write_run
from netfeat.io import SCENE_KEYS, load_problem
from netfeat.scenarios.paper import PaperScenario, camera_rotations, reference_positions
from netfeat.simulation import problem_at, simulate
from netfeat.stats import nees_interval


@pytest.fixture(scope="module")
def quick():
    cfg = dataclasses.replace(load_config(None, quick=True), workers=1)
    results = run_trials(cfg)
    return cfg, results, summarize(cfg, results)


@pytest.mark.slow
def test_leverage_and_greedy_beat_uniform(quick):
    """On the planned windows (what the selectors decide on) greedy > leverage > uniform in log det and
    the reverse in the trace of the covariance; greedy's lower localization error shows in the filter.

    The filter's theta and psi for leverage against uniform differ by a few percent at the quick size
    (2 seeds of 40 steps, a strongly linked team), below what 2 seeds resolve; the full run's numbers
    are in the README.
    """
    _, _, s = quick
    L, G, U = (s.by_method[m].planned_window for m in ("leverage", "greedy", "uniform"))
    assert G["logdet"] > L["logdet"] > U["logdet"]
    assert G["trace_inverse"] < L["trace_inverse"] < U["trace_inverse"]
    assert s.by_method["greedy"].mean_theta < 0.9 * s.by_method["uniform"].mean_theta


@pytest.mark.slow
def test_covariance_monotone_in_connectivity(quick):
    """Theorem 1: stronger links (smaller beta) never worsen the covariance."""
    _, _, s = quick
    betas = sorted(s.by_beta, key=float)
    spec = [s.by_beta[b].mean_spectral for b in betas]
    assert all(a < b for a, b in zip(spec, spec[1:])), spec
    planned = [s.by_beta[b].planned_window["trace_inverse"] for b in betas]
    assert all(a < b for a, b in zip(planned, planned[1:])), planned


@pytest.mark.slow
def test_spread_of_pi_grows_as_connectivity_falls(quick):
    """Theorem 3 and the paper's histograms: the std of pi increases from beta = 0 to beta = 5."""
    _, _, s = quick
    betas = sorted(s.by_beta, key=float)
    std = [s.by_beta[b].histogram.std for b in betas]
    assert std[0] < std[-1]
    assert std[0] < std[1]
    assert all(b >= a * (1 - 1e-3) for a, b in zip(std, std[1:])), std
    means = [s.by_beta[b].histogram.mean for b in betas]
    # pi sums to 1 over the candidates of a step: its mean is the mean of 1 / |Theta_t|.
    assert np.allclose(means, means[0], rtol=0.05)


@pytest.mark.slow
def test_nees_consistent_in_quick_run(quick):
    _, results, s = quick
    pooled = s.nees_pooled
    assert s.claims.estimator_consistent and s.claims.verdict == "supported" and pooled.runs == len(results)
    lo, hi = pooled.interval_95
    assert lo <= pooled.final_mean <= hi


def _nees_runs(method, runs=48):
    base = PaperScenario(robots=3, horizon=4, steps=10, landmarks=60, budget=4, method=method)
    return np.array([simulate(base.replace(seed=s)).nees for s in range(runs)]), 3 * base.robots


@pytest.mark.slow
def test_nees_monte_carlo():
    """Seeded Monte Carlo over independent runs: the average NEES at the final step lies in the
    two-sided 95% interval chi2(R dof) / R (exact for R independent consistent runs)."""
    nees, dof = _nees_runs("leverage")
    lo, hi = nees_interval(dof, len(nees))
    assert lo <= nees[:, -1].mean() <= hi, (nees[:, -1].mean(), lo, hi)
    assert lo <= nees[:, len(nees[0]) // 2].mean() <= hi


@pytest.mark.slow
def test_nees_detects_a_wrong_covariance():
    """The same statistic for a covariance off by a factor 2 falls outside: the test can fail."""
    nees, dof = _nees_runs("uniform")
    lo, hi = nees_interval(dof, len(nees))
    assert lo <= nees[:, -1].mean() <= hi
    assert not lo <= nees[:, -1].mean() / 2.0 <= hi
    assert not lo <= nees[:, -1].mean() * 2.0 <= hi


@pytest.mark.slow
def test_same_seed_identical_summary(tmp_path):
    cfg = dataclasses.replace(
        load_config(None, quick=True), seeds=1, workers=1, betas=(0.0, 5.0), methods=("leverage", "uniform"),
        scenario=load_config(None, quick=True).scenario.replace(steps=10),
    )
    a = write_run(run_case_study(cfg), tmp_path / "a")
    b = write_run(run_case_study(cfg), tmp_path / "b")
    assert (a.folder / "summary.json").read_bytes() == (b.folder / "summary.json").read_bytes()
    # summary.json reads back into the same RunSummary.
    text = (a.folder / "summary.json").read_text()
    assert RunSummary.from_json(text) == a.summary and RunSummary.from_json(text).to_json() == text
    assert json.loads(text)["schema_version"] == SCHEMA_VERSION
    with pytest.raises(InputError, match="schema_version"):
        RunSummary.from_dict({**json.loads(text), "schema_version": SCHEMA_VERSION + 1})
    # The written config reproduces the run exactly.
    again = load_config(a.folder / "config.toml")
    assert again == cfg
    c = write_run(run_case_study(again), tmp_path / "c")
    assert (c.folder / "summary.json").read_bytes() == (a.folder / "summary.json").read_bytes()
    # Never over an earlier run: a second run in the same folder gets a new name.
    d = write_run(run_case_study(cfg), tmp_path / "a")
    assert d.folder.name == "run-002" and (a.folder / "summary.json").exists()
    for name in ("estimation_error", "covariance_ratio", "connectivity_covariance", "histogram_pi", "selection_time"):
        assert (a.folder / f"{name}.png").stat().st_size > 1000
        assert (a.folder / f"{name}.pdf").stat().st_size > 1000
    report = (a.folder / "report.md").read_text()
    assert "estimation_error.png" in report and "supported" in report
    # every method's estimate beside its own truth, no shared truth file
    assert len(list((a.folder / "trajectories").glob("*.txt"))) == 2 * len(cfg.methods) * cfg.scenario.robots
    assert not list((a.folder / "trajectories").glob("truth_*"))


@pytest.mark.slow
def test_interrupted_run_leaves_nothing_complete(tmp_path, monkeypatch):
    import netfeat.experiments.casestudy.report as report

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(report, "write_artifacts", boom)
    cfg = dataclasses.replace(load_config(None, quick=True), seeds=1, workers=1, betas=(1.0,), methods=("uniform",),
                              scenario=load_config(None, quick=True).scenario.replace(steps=3))
    with pytest.raises(KeyboardInterrupt):
        write_run(run_case_study(cfg), tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_camera_looks_along_travel():
    """docs/paper-notes.md, note 9: the cameras look along about +y, where y_ref grows (the direction of travel)."""
    sc = PaperScenario()
    tau = np.arange(0, sc.steps, 7)
    axis = camera_rotations(sc, tau)[..., :, 2]  # optical axes in the world, (T, N, 3)
    assert np.all(axis[..., 1] > 0.9)
    travel = reference_positions(sc, [sc.steps])[0] - reference_positions(sc, [0])[0]
    assert np.all(travel[:, 1] > 0)


def test_default_candidates_close_to_paper():
    """About 62 candidates per step (docs/paper-notes.md, note 2), well above the budget."""
    sc = PaperScenario(method="uniform")
    m = [problem_at(sc, t).m for t in (0, 5)]
    assert all(40 <= x <= 90 for x in m), m
    assert sc.budget < min(m) / 3


@pytest.mark.slow
def test_problem_export(tmp_path):
    out = tmp_path / "p.npz"
    cfg = tmp_path / "c.toml"
    cfg.write_text("[scenario]\nrobots = 4\nhorizon = 5\nsteps = 10\nlandmarks = 80\nbudget = 3\n")
    r = subprocess.run([sys.executable, "-m", "netfeat", "problem", "export", "--scenario", "paper", "--config", str(cfg),
                        "--time", "3", "--beta", "2", "-o", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    p = load_problem(out)
    assert p.n == 3 * 4 * 6 and p.m > 0
    assert float(p.scene["beta"]) == 2.0
    for key in SCENE_KEYS:
        assert key in p.scene or key in ("dynamics", "network")
    assert p.dynamics is not None and p.network is not None


@pytest.mark.parametrize(
    "toml, key",
    [
        ("[scenario]\nbogus = 1\n", "scenario.bogus"),
        ("[run]\nbogus = 1\n", "run.bogus"),
        ("[scenario]\nrobots = 0\n", "robots"),
        ("[scenario]\nsteps = -3\n", "steps"),
        ("[scenario]\nbudget = 0\n", "budget"),
        ("[run]\nseeds = 0\n", "run.seeds"),
        ("[scenario]\nbeta = -1.0\n", "beta"),
        ("[run]\nbetas = [0.0, -2.0]\n", "run.betas"),
        ("[scenario]\nfov_deg = 0.0\n", "fov_deg"),
        ("[scenario]\nfov_deg = 180.0\n", "fov_deg"),
        ("[scenario]\nbudget = 500\n", "scenario.budget"),
        ("[scenario]\nmethod = 'nope'\n", "method"),
        ("[run]\nmethods = []\n", "run.methods"),
        ("[scenario]\nrobots = 'ten'\n", "scenario.robots"),
    ],
)
def test_invalid_config_refused(tmp_path, capsys, toml, key):
    """In-process through the CLI's entry point: exit status 2 and one line naming the key."""
    path = tmp_path / "bad.toml"
    path.write_text(toml)
    status = main(["run", "--quick", "--config", str(path), "--out", str(tmp_path / "out"), "--no-progress"])
    err = capsys.readouterr().err
    assert status == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and key in lines[0] and "Traceback" not in err, err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_config_round_trip():
    cfg = load_config(None)
    import tomllib

    assert config_from_dict(tomllib.loads(dump_config(cfg))) == cfg
    with pytest.raises(ConfigError, match="scenario.nope"):
        config_from_dict({"scenario": {"nope": 1}})
    with pytest.raises(ConfigError, match="run.methods"):
        RunConfig(methods=())


@pytest.mark.slow
def test_lazy_greedy_in_the_loop_is_greedy():
    """The case study's default lazy evaluation of greedy log det gives the same run as plain greedy."""
    base = PaperScenario(robots=5, horizon=6, steps=12, landmarks=120, budget=5, method="greedy")
    a, b = simulate(base.replace(lazy_greedy=True)), simulate(base.replace(lazy_greedy=False))
    assert all(np.array_equal(x, y) for x, y in zip(a.selected, b.selected))
    assert np.array_equal(a.theta, b.theta) and np.array_equal(a.nees, b.nees)


@pytest.mark.slow
def test_coherent_sampling_switch():
    """Independent draws per step change the picks but not the consistency of the filter."""
    base = PaperScenario(robots=4, horizon=5, steps=10, landmarks=80, budget=4, method="leverage")
    a, b = simulate(base), simulate(base.replace(coherent_sampling=False))
    assert any(not np.array_equal(x, y) for x, y in zip(a.selected, b.selected))
    # Coherent picks keep landmarks from one step to the next far more often.
    def kept(r):
        return np.mean([len(set(x) & set(y)) for x, y in zip(r.selected, r.selected[1:])])
    assert kept(a) > kept(b)


@pytest.mark.slow  # its fixture runs the quick case study (50 s here): the full suite runs it
def test_per_seed_values_and_paired_ratios_of_the_summary(quick):
    """per_seed holds each trial in seed order; claims.paired_ratios is recomputed from it independently."""
    from netfeat.experiments.casestudy.results import group_results
    from netfeat.stats import paired_ratio

    cfg, results, s = quick
    for m, g in s.by_method.items():
        trials = sorted(group_results(results, m, cfg.scenario.beta), key=lambda r: r.scenario.seed)
        assert g.per_seed["seeds"] == [r.scenario.seed for r in trials] == sorted(g.per_seed["seeds"])
        np.testing.assert_allclose(g.per_seed["final_psi"], [r.psi[-1] for r in trials], rtol=1e-15)
        assert np.mean(g.per_seed["mean_theta"]) == pytest.approx(g.mean_theta, rel=1e-12)
    pr = s.claims.paired_ratios
    assert pr is not None and set(pr) == {"leverage/uniform", "greedy/uniform", "leverage/greedy"}
    L, U = s.by_method["leverage"].per_seed, s.by_method["uniform"].per_seed
    iv = paired_ratio(L["mean_psi"], U["mean_psi"])
    got = pr["leverage/uniform"]["mean_psi"]
    assert got.ratio == iv.mean and got.interval_95 == (iv.low, iv.high) and got.seeds == cfg.seeds
    assert RunSummary.from_json(s.to_json()).to_json() == s.to_json()


def test_mean_track_length_against_a_scan_per_landmark():
    from netfeat.experiments.casestudy.results import mean_track_length

    rng = np.random.default_rng(5)
    trials = [[rng.choice(12, size=rng.integers(0, 5), replace=False) for _ in range(30)] for _ in range(3)]
    lengths = []
    for trial in trials:
        on = np.zeros((len(trial), 12), dtype=bool)
        for t, ids in enumerate(trial):
            on[t, ids] = True
        for f in range(12):
            run = 0
            for x in list(on[:, f]) + [False]:
                if x:
                    run += 1
                elif run:
                    lengths.append(run)
                    run = 0
    assert mean_track_length(trials) == pytest.approx(np.mean(lengths), rel=1e-14)
    assert mean_track_length([[np.zeros(0, dtype=int)]]) is None


def test_report_flags_groups_outside_their_nees_interval_and_states_interval_verdicts():
    """On the quick run's stored summary (tests/data; its NEES groups are the case study's), not a fresh run."""
    from netfeat.experiments.casestudy.markdown import _nees_flags, _paired_claims

    s = RunSummary.from_json((Path(__file__).parent / "data" / "summary-schema1-quick.json").read_text())
    g = s.by_method["greedy"]
    lo, hi = g.nees.interval_95
    bad = dataclasses.replace(g, nees=dataclasses.replace(g.nees, final=lo * 0.5))
    flagged = dataclasses.replace(s, by_method={**s.by_method, "greedy": bad})
    text = "\n".join(_nees_flags(flagged))
    assert "**greedy (beta = 1)**" in text and "below" in text
    assert "greedy" not in "\n".join(_nees_flags(s)) or not lo <= g.nees.final <= hi
    from netfeat.experiments.casestudy.verdicts import PairedRatio

    pr = {"leverage/uniform": {"mean_theta": PairedRatio(0.9, (0.85, 0.95), 12, "supported"),
                               "mean_psi": PairedRatio(1.0, (0.9, 1.1), 12, "not shown")}}
    text = "\n".join(_paired_claims(pr))
    assert "leverage/uniform = 0.900 [0.850, 0.950]: **supported**" in text
    assert "leverage/uniform = 1.000 [0.900, 1.100]: **not shown**" in text

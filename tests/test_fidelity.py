"""The paper's histogram data, the corollary's statistics and the regime map (the case study's fidelity)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from netfeat.data import paper_histograms
from netfeat.errors import ConfigError
from netfeat.experiments.casestudy.claims import corollary_verdict
from netfeat.experiments.casestudy.config import RunConfig, config_from_dict, load_config
from netfeat.experiments.sweep.report import regime_map
from netfeat.scenarios.paper import PaperScenario
from netfeat.stats import paired_ratio

PAPER_TEX = Path(__file__).resolve().parents[2] / "shared" / "paper" / "scalable-networked-feature-selection.tex"


def test_paper_histograms_are_whole_counts_of_2499_scores():
    """Every frequency is a count over 2,499 pooled scores, so the parse lost nothing."""
    h = paper_histograms()
    assert sorted(h) == [0.0, 1.0, 2.0, 5.0]
    for panel in h.values():
        assert len(panel.edges) == len(panel.frequency) + 1 == 61
        np.testing.assert_allclose(np.diff(panel.edges), 0.001, atol=1e-12)
        counts = panel.frequency * 2499
        np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
        # All 2,499 inside [0, 0.06] but at beta = 5, where two scores lie beyond the drawn range.
        assert round(counts.sum()) == (2497 if panel.beta == 5.0 else 2499)
        centres = (panel.edges[:-1] + panel.edges[1:]) / 2
        w = panel.frequency / panel.frequency.sum()
        mean = np.sum(w * centres)
        assert panel.mean == pytest.approx(mean, abs=1e-6)
        assert panel.std == pytest.approx(np.sqrt(np.sum(w * (centres - mean) ** 2)), abs=1e-6)
    assert [round(h[b].std, 4) for b in (0.0, 1.0, 2.0, 5.0)] == [0.0033, 0.0072, 0.0088, 0.0099]
    assert all(round(p.mean, 3) == 0.016 for p in h.values())


@pytest.mark.skipif(not PAPER_TEX.is_file(), reason="the paper's LaTeX source is not beside this checkout")
def test_shipped_histograms_match_the_paper_source():
    import importlib.util

    spec = importlib.util.spec_from_file_location("parse", Path(__file__).resolve().parents[1] / "scripts" / "parse_paper_histograms.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    shipped = json.loads((Path(__file__).resolve().parents[1] / "src" / "netfeat" / "data" / "paper_histograms.json").read_text())
    assert mod.parse(PAPER_TEX.read_text()) == shipped["by_beta"]


def test_paired_ratio_against_scipy():
    rng = np.random.default_rng(4)
    num, den = rng.uniform(0.5, 1.0, 6), rng.uniform(0.8, 1.2, 6)
    iv = paired_ratio(num, den)
    r = num / den
    ref = stats.t.interval(0.95, len(r) - 1, loc=r.mean(), scale=stats.sem(r))
    assert iv.mean == pytest.approx(r.mean()) and (iv.low, iv.high) == pytest.approx(ref)
    assert np.isnan(paired_ratio(num[:1], den[:1]).low)


@pytest.mark.slow  # Monte Carlo
def test_paired_ratio_covers_at_its_level():
    """Seeded Monte Carlo: the 95% interval of paired ratios covers the true mean ratio 95% of the time."""
    rng = np.random.default_rng(11)
    hits = 0
    trials = 2000
    for _ in range(trials):
        den = rng.uniform(1.0, 2.0, 5)
        num = den * rng.normal(0.9, 0.05, 5)  # true mean ratio 0.9
        iv = paired_ratio(num, den)
        hits += iv.low <= 0.9 <= iv.high
    assert abs(hits / trials - 0.95) < 3 * np.sqrt(0.95 * 0.05 / trials)


@pytest.mark.parametrize(("strong", "weak", "seeds", "verdict"), [
    ((0.9, 1.1), (0.7, 0.95), 3, "supported"),
    ((0.7, 0.95), (0.6, 0.9), 3, "not supported"),
    ((1.02, 1.2), (0.6, 0.9), 3, "not supported"),
    ((0.9, 1.1), (0.8, 1.02), 3, "too few seeds to tell"),
    ((0.9, 1.1), (0.7, 0.9), 1, "too few seeds to tell"),
])
def test_corollary_verdict(strong, weak, seeds, verdict):
    assert corollary_verdict(strong, weak, seeds) == verdict


def test_corollary_trials_in_the_run_config():
    cfg = RunConfig()
    keys = {(t.method, t.beta, t.seed) for t in cfg.trials()}
    for b in (0.0, 5.0):
        for m in ("leverage", "uniform"):
            assert all((m, b, s) in keys for s in range(cfg.seeds))
    assert len(keys) == len(cfg.trials())  # no duplicates
    off = dataclasses.replace(cfg, corollary=False)
    assert not any(t.method == "uniform" and t.beta != 1.0 for t in off.trials())
    assert len(cfg.trials()) - len(off.trials()) == 2 * cfg.seeds  # uniform at 0 and 5; leverage already there
    assert config_from_dict({"run": {"corollary": False}}).corollary is False
    with pytest.raises(ConfigError, match="run.corollary"):
        config_from_dict({"run": {"corollary": 1}})
    with pytest.raises(ConfigError, match="run.corollary"):
        RunConfig(corollary="yes")
    assert load_config(None).to_dict()["run"]["corollary"] is True


def _rows():
    rows = []
    for a in (10.0, 100.0):
        for s in (0.02, 0.1):
            for b in (0.0, 5.0):
                for seed in (0, 1):
                    std = 0.01 if b == 5.0 else 0.01 / (1 + a * s**2 * (seed + 1))
                    rows.append({"alpha": a, "sigma_vision": s, "beta": b, "pi_std": std, "seed": seed})
    return rows


def test_regime_map_from_rows():
    rows = _rows()
    rm = regime_map(rows)
    assert rm.betas == (0.0, 5.0)
    np.testing.assert_array_equal(rm.alphas, [10.0, 100.0])
    np.testing.assert_array_equal(rm.sigmas, [0.02, 0.1])
    for i, s in enumerate(rm.sigmas):
        for j, a in enumerate(rm.alphas):
            lo = np.mean([0.01 / (1 + a * s**2 * (k + 1)) for k in (0, 1)])
            assert rm.ratio[i, j] == pytest.approx(0.01 / lo)
    # A cell without its beta = 0 trials is NaN; rows that do not vary alpha give no map.
    partial = [r for r in rows if not (r["alpha"] == 10.0 and r["sigma_vision"] == 0.1 and r["beta"] == 0.0)]
    assert np.isnan(regime_map(partial).ratio[1, 0])
    assert regime_map([r for r in rows if r["alpha"] == 10.0]) is None


def test_regime_example_is_a_valid_sweep():
    from netfeat.experiments.sweep.config import load_sweep

    cfg = load_sweep(Path(__file__).resolve().parents[1] / "examples" / "regime.toml")
    trials = cfg.trials()
    alphas = sorted({t.alpha for t in trials})
    assert len(alphas) >= 5 and max(alphas) / min(alphas) >= 1e3
    assert len({t.sigma_vision for t in trials}) >= 3 and {t.beta for t in trials} == {0.0, 5.0}
    default = PaperScenario()
    assert default.alpha in alphas and default.sigma_vision in {t.sigma_vision for t in trials}


def test_default_scene_is_physically_plausible():
    sc = PaperScenario()
    step = 10.0 / sc.steps  # y_ref advances 10 units over t_e steps
    assert sc.process_std <= 0.07 and sc.process_std <= 1.5 * step
    assert sc.initial_std <= 0.2
    # sigma_vision / d is the angular noise: at most 2 degrees at a typical observation distance.
    assert np.degrees(sc.sigma_vision / 2.7) <= 2.0
    assert sc.alpha == pytest.approx(1 / 0.025**2)

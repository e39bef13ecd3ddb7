"""The sweep's paired claims: the same pairs, metrics and rule as a run's claims.paired_ratios."""

from __future__ import annotations

import json

import numpy as np
import pytest

from netfeat.experiments.casestudy.claims import paired_ratios
from netfeat.experiments.sweep.claims import RULE, claims_json, sweep_claims
from netfeat.experiments.sweep.markdown import claims_markdown
from netfeat.stats import paired_ratio


def _rows(rng, effect: dict, seeds=range(6)):
    """Rows of a budget x alpha sweep: uniform's metrics per seed, the others times a planted factor."""
    rows = []
    for budget in (3, 10):
        for alpha in (160.0, 1600.0):
            for s in seeds:
                base = {"mean_theta": rng.uniform(0.2, 0.4), "mean_psi": rng.uniform(8, 12)}
                for method, f in effect.items():
                    noise = rng.normal(1.0, 0.01, size=2) if method != "uniform" else np.ones(2)
                    rows.append({"method": method, "beta": 1.0, "budget": budget, "alpha": alpha, "seed": s,
                                 "mean_theta": base["mean_theta"] * f(budget) * noise[0],
                                 "mean_psi": base["mean_psi"] * noise[1]})
    return rows


def test_cells_pair_by_seed_with_the_runs_rule(rng):
    rows = _rows(rng, {"leverage": lambda b: 0.8 if b == 3 else 1.0, "greedy": lambda b: 1.2, "uniform": lambda b: 1.0})
    rows = rows[::-1]  # order of the table must not matter
    c = sweep_claims(rows, ["method", "beta", "budget", "alpha"])
    assert c.pairs == ("leverage/uniform", "greedy/uniform", "leverage/greedy")
    assert [tuple(cell.params.values()) for cell in c.cells] == [
        (1.0, 3, 160.0), (1.0, 3, 1600.0), (1.0, 10, 160.0), (1.0, 10, 1600.0)]
    first = c.cells[0].paired_ratios
    assert first["leverage/uniform"]["mean_theta"].verdict == "supported"
    assert first["greedy/uniform"]["mean_theta"].verdict == "contradicted"
    assert c.cells[2].paired_ratios["leverage/uniform"]["mean_theta"].verdict == "not shown"
    # independent recomputation of one entry from the rows
    lev = sorted((r["seed"], r["mean_theta"]) for r in rows if r["method"] == "leverage" and r["budget"] == 3
                 and r["alpha"] == 160.0)
    uni = sorted((r["seed"], r["mean_theta"]) for r in rows if r["method"] == "uniform" and r["budget"] == 3
                 and r["alpha"] == 160.0)
    iv = paired_ratio([v for _, v in lev], [v for _, v in uni])
    got = first["leverage/uniform"]["mean_theta"]
    assert got.ratio == pytest.approx(iv.mean, rel=1e-14) and got.seeds == 6
    assert got.interval_95 == pytest.approx((iv.low, iv.high), rel=1e-13)
    d = json.loads(claims_json(c))  # JSON-ready, and read back the same
    json.dumps(d, allow_nan=False)
    assert d["cells"][0]["paired_ratios"]["leverage/uniform"]["mean_theta"] == {
        "ratio": got.ratio, "interval_95": {"n": 6, "mean": got.ratio, "sd": got.sd, "low": got.interval_95[0],
                                            "high": got.interval_95[1]}, "seeds": 6, "verdict": "supported"}
    assert got.sd == pytest.approx(iv.sd, rel=1e-13) and d["format"] == "netfeat-sweep-claims-v2"
    assert d["pairs"] == list(c.pairs) and d["metrics"] == ["mean_theta", "mean_psi"] and d["rule"] == RULE
    md = claims_markdown(c, "selection_map")
    assert md.count("| leverage/uniform | mean_theta |") == 4 and "figures/selection_map.png" in md


def test_pairs_use_only_seeds_both_methods_ran():
    ps = {"leverage": {"seeds": [0, 1, 2], "mean_theta": [0.5, 0.6, 0.7], "mean_psi": [1, 1, 1]},
          "uniform": {"seeds": [1, 2], "mean_theta": [1.2, 1.4], "mean_psi": [1, 1]}}
    pr = paired_ratios(ps)
    assert set(pr) == {"leverage/uniform"}
    assert pr["leverage/uniform"]["mean_theta"].seeds == 2
    assert pr["leverage/uniform"]["mean_theta"].ratio == pytest.approx(0.5)
    one = paired_ratios({"leverage": {"seeds": [0], "mean_theta": [1.0], "mean_psi": [1.0]},
                         "uniform": {"seeds": [0], "mean_theta": [2.0], "mean_psi": [1.0]}})
    assert one["leverage/uniform"]["mean_theta"].interval_95 is None
    assert one["leverage/uniform"]["mean_theta"].verdict == "not shown"


def test_no_claims_without_a_pair(rng):
    rows = _rows(rng, {"leverage": lambda b: 1.0})
    assert sweep_claims(rows, ["method", "beta", "budget", "alpha"]) is None


@pytest.mark.slow
def test_selection_map_figure_draws_every_cell(rng, tmp_path):
    pytest.importorskip("matplotlib")
    from netfeat.plotting.figures import save_figure
    from netfeat.plotting.sweep import selection_map_figure

    rows = _rows(rng, {"leverage": lambda b: 0.9, "greedy": lambda b: 1.0, "uniform": lambda b: 1.0})
    c = sweep_claims(rows, ["method", "beta", "budget", "alpha"])
    fig = selection_map_figure(c.to_dict()["cells"])
    axes = fig.get_axes()
    assert len(axes) == 4  # (theta, psi) x (alpha 160, 1600)
    assert all(len(ax.containers) == 2 for ax in axes)  # two error-bar series per panel
    save_figure(fig, tmp_path / "selection_map")
    assert (tmp_path / "selection_map.png").stat().st_size > 0

"""The 3-D scene view: a self-contained HTML page (plotly) and a PNG (matplotlib), browser-free."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

import netfeat as nf
from netfeat.errors import InputError
from netfeat.plotting.scene3d import plot_scene_on_axes, scene_html, scene_png


@pytest.fixture(scope="module")
def view():
    p = nf.random_problem(robots=3, horizon=4, landmarks=40, rng=0)
    scores = nf.leverage_scores(p).pi
    sel = nf.select(p, "greedy", budget=4).selected
    pos = p.scene["positions"]
    est = pos + np.random.default_rng(0).normal(0, 0.05, pos.shape)
    return pos, p.scene["landmarks"], scores, sel, est


def _figure_data(page: str) -> list[dict]:
    """The traces that the page hands to Plotly.newPlot (the JSON array after the div id)."""
    start = page.index("Plotly.newPlot(")
    arr = page.index("[", start)
    data, _ = json.JSONDecoder().raw_decode(page[arr:])
    return data


def test_html_is_self_contained_and_holds_the_data(tmp_path, view):
    pos, lm, scores, sel, est = view
    out = scene_html(tmp_path / "scene.html", pos, lm, scores, sel, estimated=est, title="step 7")
    page = out.read_text(encoding="utf-8")
    assert page.lstrip().lower().startswith("<html") or page.lstrip().lower().startswith("<!doctype")
    # Offline: no script is fetched from the network, and the plotly.js bundle is inlined.
    assert not re.search(r"<script[^>]*\bsrc\s*=\s*[\"']?(https?:)?//", page, re.I)
    assert "<title>step 7</title>" in page
    assert len(page) > 1_000_000  # the inlined plotly.js bundle (several MB)
    data = _figure_data(page)
    by_name = {t["name"]: t for t in data}
    cand = by_name[f"candidate landmarks ({len(lm)})"]
    np.testing.assert_array_equal(np.c_[cand["x"], cand["y"], cand["z"]], lm)  # exact: numbers as JSON text
    np.testing.assert_array_equal(cand["marker"]["color"], scores)
    assert "colorbar" in cand["marker"]
    chosen = by_name[f"selected ({len(sel)})"]
    np.testing.assert_array_equal(np.c_[chosen["x"], chosen["y"], chosen["z"]], lm[sel])
    assert chosen["marker"]["symbol"] == "diamond-open"
    for i in range(pos.shape[1]):
        tr = by_name[f"robot {i}"]
        np.testing.assert_array_equal(np.c_[tr["x"], tr["y"], tr["z"]], pos[:, i])
        e = by_name[f"robot {i} (estimated)"]
        np.testing.assert_array_equal(np.c_[e["x"], e["y"], e["z"]], est[:, i])
        assert e["line"]["dash"] == "dash"
    assert repr(float(lm[sel[0], 0])) in page  # a selected landmark's coordinate, as text


def test_html_without_estimate_or_selection(tmp_path, view):
    pos, lm, scores, _, _ = view
    page = scene_html(tmp_path / "s.html", pos, lm, scores, []).read_text(encoding="utf-8")
    names = [t["name"] for t in _figure_data(page)]
    assert not any(n.startswith("selected") or "estimated" in n for n in names)


def test_html_title_is_escaped(tmp_path, view):
    pos, lm, scores, sel, _ = view
    page = scene_html(tmp_path / "s.html", pos, lm, scores, sel, title="<script>x</script>").read_text()
    assert "<script>x</script>" not in page


def test_png_is_written(tmp_path, view):
    pos, lm, scores, sel, est = view
    out = scene_png(tmp_path / "scene.png", pos, lm, scores, sel, estimated=est, dpi=60)
    head = out.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
    assert (width, height) == (9 * 60, 7 * 60)


def test_plot_on_axes_draws_every_part(view):
    from matplotlib.figure import Figure

    pos, lm, scores, sel, est = view
    fig = Figure()
    ax = fig.add_subplot(projection="3d")
    assert plot_scene_on_axes(ax, pos, lm, scores, sel, estimated=est, title="t") is None
    N = pos.shape[1]
    assert len(ax.lines) == 2 * N  # truth and estimate per robot
    offsets = [c.get_offsets() for c in ax.collections]
    assert len(ax.collections) == N + 2  # start markers, candidates, selected rings
    sizes = sorted(len(o) for o in offsets)
    assert sizes[-1] == len(lm) and len(sel) in sizes
    with pytest.raises(InputError, match="3-D axes"):
        plot_scene_on_axes(fig.add_subplot(2, 2, 1), pos, lm, scores, sel)


@pytest.mark.parametrize(
    "change, match",
    [
        (dict(positions=np.zeros((4, 3))), "3-D array"),
        (dict(landmarks=np.zeros((5, 2))), r"shape \(m, 3\)"),
        (dict(scores=np.zeros(3)), "'scores' must have shape"),
        (dict(selected=[0, 99]), "positions in"),
        (dict(selected=[1, 1]), "repeated"),
        (dict(estimated=np.zeros((2, 2, 3))), "'estimated' must have shape"),
    ],
)
def test_bad_input(tmp_path, view, change, match):
    pos, lm, scores, sel, _ = view
    args = dict(positions=pos, landmarks=lm, scores=scores, selected=sel)
    args.update(change)
    with pytest.raises(InputError, match=match):
        scene_png(tmp_path / "x.png", **args)
    assert not (tmp_path / "x.png").exists()

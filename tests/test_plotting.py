"""The figures' shared rules: one histogram-bin rule, one atomic save, one colour table."""

from __future__ import annotations

import numpy as np

from netfeat.plotting.bins import HIST_BINS, pi_histogram
from netfeat.plotting.figures import METHOD_COLORS, new_figure, plot_histogram_on_axes, save_figure, series_color


def test_histogram_counts_scores_beyond_the_last_bin(rng):
    pi = np.concatenate([rng.uniform(0.0, 0.06, 90), rng.uniform(0.061, 0.2, 10)])
    counts = pi_histogram(pi)
    assert counts.shape == (len(HIST_BINS),) and counts.sum() == 100 and counts[-1] == 10
    fig, ax = new_figure()
    plot_histogram_on_axes(ax, pi, 1.0, extra={"paper": np.full(60, 1 / 60)})
    heights = [p.get_height() for p in ax.patches if type(p).__name__ == "Rectangle"]
    assert np.isclose(sum(heights), 0.9)  # frequencies over all 100 scores; the 10 beyond are not drawn
    assert "10.0% above 0.06" in ax.get_title()
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["paper"]
    # The same figure from stored counts (a sweep's rows) draws the same bars.
    fig2, ax2 = new_figure()
    plot_histogram_on_axes(ax2, None, 1.0, counts=counts)
    assert [p.get_height() for p in ax2.patches] == heights


def test_save_figure_is_atomic_and_writes_both_formats(tmp_path):
    fig, ax = new_figure()
    ax.plot([0, 1], [0, 1])
    paths = save_figure(fig, tmp_path / "line")
    assert [p.name for p in paths] == ["line.png", "line.pdf"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["line.pdf", "line.png"]  # no temporary file left
    assert paths[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and paths[1].read_bytes()[:4] == b"%PDF"


def test_one_colour_per_method():
    assert series_color(5, "greedy") == METHOD_COLORS["greedy"]
    assert series_color(3) == "C3" and series_color(13, "not-a-method") == "C3"
    assert len(set(METHOD_COLORS.values())) == len(METHOD_COLORS)

"""A 3-D view of one selection step: trajectories, landmarks coloured by score, the chosen ones marked.

Two renderings of the same view:

* :func:`scene_html` writes a self-contained interactive plotly page (the plotly.js bundle is
  inlined, no CDN: it opens offline).
* :func:`plot_scene_on_axes` draws on a matplotlib 3-D axes; :func:`scene_png` wraps it in a
  figure (Agg, no pyplot state) and writes a PNG for the Markdown report.  Only matplotlib needed.

Both take the same arrays:

* ``positions`` (K, N, 3): the robots' positions over the K steps shown (the planning window
  ``[t : t+M]`` or the whole run), one line per robot, the first step marked;
* ``landmarks`` (m, 3) and ``scores`` (m,): the candidates and their leverage scores
  (``r_f`` or ``pi_f = r_f / n``), mapped to colour with a colour bar;
* ``selected`` (k,): positions in ``landmarks`` of the chosen features, ringed;
* ``estimated`` (K, N, 3), optional: estimated positions, drawn dashed.

Examples
--------
>>> import numpy as np, tempfile, pathlib
>>> from netfeat.scenarios import random_problem
>>> from netfeat import leverage_scores, select
>>> p = random_problem(robots=2, horizon=3, landmarks=20, rng=0)
>>> out = pathlib.Path(tempfile.mkdtemp()) / "scene.png"
>>> _ = scene_png(out, p.scene["positions"], p.scene["landmarks"], leverage_scores(p).pi,
...               select(p, "greedy", budget=3).selected)
>>> out.read_bytes()[:4] == b"\\x89PNG"
True
"""

from __future__ import annotations

import html as _html
import os
from io import BytesIO  # the standard library's, not netfeat.io
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io import atomic_write
from ..validation import check_array

__all__ = ["scene_figure", "scene_html", "plot_scene_on_axes", "scene_png", "ROBOT_COLOURS"]

#: One colour per robot, cycled (matplotlib's tab10, which plotly also knows as "D3").
ROBOT_COLOURS = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
    "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf",
)
#: Colour of the rings around the selected landmarks: black stands out on every viridis shade.
SELECTED_COLOUR = "#000000"
#: Colour map of the scores: perceptually uniform and readable in grey scale.
CMAP = "viridis"
_DEFAULT_TITLE = "netfeat: robots, candidate landmarks (colour: leverage score) and the selected ones"


def _checked(positions, landmarks, scores, selected, estimated):
    pos = check_array(positions, "positions", ndim=3)
    if pos.shape[2] != 3 or pos.shape[0] < 1:
        raise InputError(f"'positions' must have shape (K, N, 3) with K >= 1 steps; got {pos.shape} instead.")
    lm = check_array(landmarks, "landmarks", ndim=2)
    if lm.shape[1] != 3:
        raise InputError(f"'landmarks' must have shape (m, 3); got {lm.shape} instead.")
    sc = check_array(scores, "scores", shape=(len(lm),))
    sel = check_array(selected, "selected", ndim=1, dtype=np.int64)
    if sel.size and (sel.min() < 0 or sel.max() >= len(lm)):
        raise InputError(f"'selected' must hold positions in [0, {len(lm) - 1}] of 'landmarks'.")
    if len(np.unique(sel)) != len(sel):
        raise InputError("'selected' holds repeated positions; give each chosen landmark once.")
    est = None if estimated is None else check_array(estimated, "estimated", shape=pos.shape)
    return pos, lm, sc, sel, est


def _score_range(scores: np.ndarray) -> tuple[float, float]:
    if scores.size == 0:
        return 0.0, 1.0
    lo, hi = float(scores.min()), float(scores.max())
    if hi <= lo:  # all equal: widen so that the colour bar still has a range
        pad = max(abs(lo), 1.0) * 1e-6
        lo, hi = lo - pad, hi + pad
    return lo, hi


# --------------------------------------------------------------------------- plotly
def _plotly():
    import plotly.graph_objects as go

    return go


def scene_figure(
    positions,
    landmarks,
    scores,
    selected,
    estimated=None,
    title: str = _DEFAULT_TITLE,
    score_label: str = "leverage score",
):
    """The plotly figure of :func:`scene_html` (a ``plotly.graph_objects.Figure``).

    Arrays go into the figure as plain lists, so the page's JSON holds the numbers as text.
    """
    go = _plotly()
    pos, lm, sc, sel, est = _checked(positions, landmarks, scores, selected, estimated)
    K, N, _ = pos.shape
    vmin, vmax = _score_range(sc)
    traces = []
    for i in range(N):
        colour = ROBOT_COLOURS[i % len(ROBOT_COLOURS)]
        traces.append(go.Scatter3d(
            x=pos[:, i, 0].tolist(), y=pos[:, i, 1].tolist(), z=pos[:, i, 2].tolist(),
            mode="lines+markers", name=f"robot {i}", legendgroup=f"robot {i}",
            line=dict(color=colour, width=5),
            marker=dict(size=[6] + [2] * (K - 1), color=colour, symbol="circle"),
            customdata=np.arange(K).tolist(), hovertemplate=f"robot {i}, step %{{customdata}}<extra></extra>",
        ))
        if est is not None:
            traces.append(go.Scatter3d(
                x=est[:, i, 0].tolist(), y=est[:, i, 1].tolist(), z=est[:, i, 2].tolist(),
                mode="lines", name=f"robot {i} (estimated)", legendgroup=f"robot {i}",
                line=dict(color=colour, width=3, dash="dash"),
                customdata=np.arange(K).tolist(),
                hovertemplate=f"robot {i} estimate, step %{{customdata}}<extra></extra>",
            ))
    is_sel = np.zeros(len(lm), dtype=bool)
    is_sel[sel] = True
    if len(lm):
        traces.append(go.Scatter3d(
            x=lm[:, 0].tolist(), y=lm[:, 1].tolist(), z=lm[:, 2].tolist(),
            mode="markers", name=f"candidate landmarks ({len(lm)})",
            marker=dict(size=4, color=sc.tolist(), colorscale=CMAP.capitalize(), cmin=vmin, cmax=vmax,
                        colorbar=dict(title=dict(text=score_label), x=1.02), opacity=0.9),
            customdata=np.stack([np.arange(len(lm)), sc, is_sel], axis=1).tolist(),
            hovertemplate="landmark %{customdata[0]}<br>score %{customdata[1]:.4g}<extra></extra>",
        ))
    if len(sel):
        traces.append(go.Scatter3d(
            x=lm[sel, 0].tolist(), y=lm[sel, 1].tolist(), z=lm[sel, 2].tolist(),
            mode="markers", name=f"selected ({len(sel)})",
            marker=dict(size=9, symbol="diamond-open", color=SELECTED_COLOUR, line=dict(width=2)),
            customdata=np.stack([sel, sc[sel]], axis=1).tolist(),
            hovertemplate="selected landmark %{customdata[0]}<br>score %{customdata[1]:.4g}<extra></extra>",
        ))
    fig = go.Figure(traces)
    fig.update_layout(
        title=dict(text=_html.escape(title)),
        scene=dict(aspectmode="data", xaxis_title="x", yaxis_title="y", zaxis_title="z"),
        legend=dict(x=0.0, y=1.0, bgcolor="rgba(255,255,255,0.7)"),
        margin=dict(l=0, r=0, t=50, b=0),
        template="plotly_white",
    )
    return fig


def scene_html(
    path: str | os.PathLike,
    positions,
    landmarks,
    scores,
    selected,
    estimated=None,
    title: str = _DEFAULT_TITLE,
    score_label: str = "leverage score",
) -> Path:
    """Write the interactive 3-D view as one self-contained HTML file (atomically).

    The plotly.js bundle is inlined (about 5 MB), so the page needs no network to open.

    Parameters
    ----------
    path : str or path-like
        Target ``.html`` file; its folder must exist.
    positions : (K, N, 3) float array
        Robot positions over the steps shown.
    landmarks : (m, 3) float array
        Candidate landmarks.
    scores : (m,) float array
        Their leverage scores (colour).
    selected : (k,) int array
        Positions in ``landmarks`` of the selected features (ringed).
    estimated : (K, N, 3) float array, optional
        Estimated positions (dashed lines).
    title, score_label : str
        Page title and colour-bar label.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    InputError
        plotly is not installed (``pip install 'netfeat[viz]'``), or an array is malformed.
    """
    fig = scene_figure(positions, landmarks, scores, selected, estimated, title, score_label)
    page = fig.to_html(full_html=True, include_plotlyjs=True, include_mathjax=False,
                       config={"displaylogo": False, "responsive": True})
    page = page.replace("<head>", f"<head><meta charset=\"utf-8\"><title>{_html.escape(title)}</title>", 1)
    data = page.encode("utf-8")
    return atomic_write(path, lambda fh: fh.write(data))


# --------------------------------------------------------------------------- matplotlib
def plot_scene_on_axes(
    ax,
    positions,
    landmarks,
    scores,
    selected,
    estimated=None,
    title: str | None = None,
    norm=None,
    cmap: str = CMAP,
) -> None:
    """Draw the scene on a matplotlib 3-D axes (``fig.add_subplot(projection="3d")``).

    Same arrays as :func:`scene_html`.  ``norm`` (a ``matplotlib.colors.Normalize``) maps
    scores to colour; by default the scores' range.  Returns nothing; add a colour bar with
    ``fig.colorbar(matplotlib.cm.ScalarMappable(norm, cmap), ax=ax)`` as :func:`scene_png` does.
    """
    from matplotlib.colors import Normalize
    from matplotlib.lines import Line2D

    if getattr(ax, "name", None) != "3d":
        raise InputError("plot_scene_on_axes needs a 3-D axes: create it with fig.add_subplot(projection='3d').")
    pos, lm, sc, sel, est = _checked(positions, landmarks, scores, selected, estimated)
    K, N, _ = pos.shape
    if norm is None:
        norm = Normalize(*_score_range(sc))
    for i in range(N):
        colour = ROBOT_COLOURS[i % len(ROBOT_COLOURS)]
        ax.plot(pos[:, i, 0], pos[:, i, 1], pos[:, i, 2], color=colour, lw=2)
        ax.scatter(*pos[0, i], color=colour, s=30, depthshade=False)
        if est is not None:
            ax.plot(est[:, i, 0], est[:, i, 1], est[:, i, 2], color=colour, lw=1.2, ls="--")
    if len(lm):
        ax.scatter(lm[:, 0], lm[:, 1], lm[:, 2], c=sc, cmap=cmap, norm=norm, s=14, depthshade=False)
    if len(sel):
        ax.scatter(lm[sel, 0], lm[sel, 1], lm[sel, 2], marker="D", s=70, facecolors="none",
                   edgecolors=SELECTED_COLOUR, linewidths=1.3, depthshade=False)
    pts = np.concatenate([pos.reshape(-1, 3), lm] if len(lm) else [pos.reshape(-1, 3)])
    span = np.ptp(pts, axis=0)
    ax.set_box_aspect(np.maximum(span, 0.05 * span.max() if span.max() > 0 else 1.0))  # true proportions
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("z")
    handles = [Line2D([], [], color="0.3", lw=2, label=f"robot trajectories ({N})")]
    if est is not None:
        handles.append(Line2D([], [], color="0.3", lw=1.2, ls="--", label="estimated"))
    if len(lm):
        handles.append(Line2D([], [], ls="", marker="o", ms=5, color="#21918c", label=f"candidates ({len(lm)})"))
    if len(sel):
        handles.append(Line2D([], [], ls="", marker="D", ms=7, mfc="none", mec=SELECTED_COLOUR,
                              label=f"selected ({len(sel)})"))
    ax.legend(handles=handles, loc="upper left", fontsize=8)
    if title:
        ax.set_title(title, fontsize=10)


def scene_png(
    path: str | os.PathLike,
    positions,
    landmarks,
    scores,
    selected,
    estimated=None,
    title: str | None = _DEFAULT_TITLE,
    score_label: str = "leverage score",
    figsize: tuple[float, float] = (9.0, 7.0),
    dpi: int = 120,
) -> Path:
    """Write the view of :func:`plot_scene_on_axes` with a colour bar as a PNG (atomically; Agg).

    Parameters are those of :func:`scene_html`, plus the figure size (inches) and resolution.
    """
    from matplotlib import cm
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure

    pos, lm, sc, sel, est = _checked(positions, landmarks, scores, selected, estimated)
    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(projection="3d")
    norm = Normalize(*_score_range(sc))
    plot_scene_on_axes(ax, pos, lm, sc, sel, est, title=title, norm=norm, cmap=CMAP)
    fig.colorbar(cm.ScalarMappable(norm=norm, cmap=CMAP), ax=ax, shrink=0.6, pad=0.08, label=score_label)
    buf = BytesIO()
    fig.savefig(buf, format="png")
    data = buf.getvalue()
    return atomic_write(path, lambda fh: fh.write(data))

"""Plotting: every netfeat figure (matplotlib) and the interactive 3-D scene view (plotly).

Functions named ``plot_*_on_axes`` take an ``ax`` first and return nothing; the ``*_figure``
wrappers make a figure and :func:`~.figures.save_figure` writes it atomically.  Nothing here
imports the experiments, the benchmark or the CLI: figures are drawn from plain arrays and rows.
:mod:`.bins` holds the one histogram-bin rule (and no matplotlib).
"""

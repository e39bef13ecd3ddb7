"""Plotting: figures of the case study and 3-D scene views (matplotlib; plotly optional).

Functions named ``plot_*_on_axes`` take an ``ax`` first and return nothing; the
``*_figure`` wrappers make and save a figure.
"""

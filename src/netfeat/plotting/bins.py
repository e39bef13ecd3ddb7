"""The one histogram-bin rule of ``pi_f = r_f / n`` (figure histogram_of_probability); no matplotlib.

The paper's histograms have bins of width 0.001 on ``[0, 0.06]`` (docs/paper-notes.md, note 2).
"""

from __future__ import annotations

import numpy as np

__all__ = ["HIST_BINS", "pi_histogram"]

#: Bin edges of the paper's histograms: width 0.001 on [0, 0.06] (60 bins).
HIST_BINS = np.linspace(0.0, 0.06, 61)


def pi_histogram(pi: np.ndarray) -> np.ndarray:
    """Counts of ``pi`` in the 60 bins of :data:`HIST_BINS`, then the count beyond the last edge.

    Nothing is clipped into the last bin: a score above 0.06 is counted in the 61st entry.
    Scores are non-negative by definition; a rounding-level negative one counts in the first bin.

    Parameters
    ----------
    pi : (m,) float array

    Returns
    -------
    (61,) int array
        ``counts[:60]`` per bin (the last bin closed, ``[0.059, 0.06]``), ``counts[60]`` above 0.06.

    Examples
    --------
    >>> c = pi_histogram(np.array([0.0, 0.0105, 0.06, 0.2]))
    >>> int(c[0]), int(c[10]), int(c[59]), int(c[60]), int(c.sum())
    (1, 1, 1, 1, 4)
    """
    pi = np.maximum(np.asarray(pi, dtype=float), HIST_BINS[0])
    inside = np.histogram(pi[pi <= HIST_BINS[-1]], bins=HIST_BINS)[0]
    return np.append(inside, np.count_nonzero(pi > HIST_BINS[-1]))

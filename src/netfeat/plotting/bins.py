"""The one histogram-bin rule of ``pi_f = r_f / n`` (Fig. histogram_of_probability); no matplotlib.

The paper's histograms have bins of width 0.001 on ``[0, 0.06]`` (docs/paper-notes.md, note 2).
"""

from __future__ import annotations

import numpy as np

__all__ = ["HIST_BINS", "pi_histogram"]

#: Bin edges of the paper's histograms: width 0.001 on [0, 0.06] (60 bins).
HIST_BINS = np.linspace(0.0, 0.06, 61)


def pi_histogram(pi: np.ndarray) -> np.ndarray:
    """Counts of ``pi`` in :data:`HIST_BINS`, values outside clipped into the end bins.

    Parameters
    ----------
    pi : (m,) float array

    Returns
    -------
    (60,) int array
    """
    pi = np.asarray(pi, dtype=float)
    return np.histogram(np.clip(pi, HIST_BINS[0], HIST_BINS[-1]), bins=HIST_BINS)[0]

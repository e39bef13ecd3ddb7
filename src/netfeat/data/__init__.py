"""Reference data shipped with netfeat.

``paper_histograms.json``: the four panels of the paper's Fig. histogram_of_probability
(frequencies of ``pi_f = r_f / n`` in bins of width 0.001 on [0, 0.06], for beta = 0, 1, 2, 5),
parsed once from the paper's LaTeX source by ``scripts/parse_paper_histograms.py``; the file
records the source and its sha256.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources

import numpy as np

__all__ = ["PaperHistogram", "paper_histograms"]


@dataclass(frozen=True)
class PaperHistogram:
    """One panel of the paper's histogram: bin ``edges`` (B+1,), ``frequency`` (B,) summing to 1, mean, std.

    Parameters
    ----------
    beta : float
        The panel's decay rate ``beta``.
    edges : (B+1,) float array
        Bin edges of ``pi_f``.
    frequency : (B,) float array
        Frequencies, summing to 1.
    mean, std : float
        The mean and standard deviation the paper states for the panel.
    """

    beta: float
    edges: np.ndarray
    frequency: np.ndarray
    mean: float
    std: float


@lru_cache(maxsize=1)
def paper_histograms() -> dict[float, PaperHistogram]:
    """The paper's histogram panels by beta (0, 1, 2, 5).

    Examples
    --------
    >>> h = paper_histograms()
    >>> sorted(h), round(h[0.0].std, 4), round(h[5.0].std, 4), round(float(h[1.0].frequency.sum()), 6)
    ([0.0, 1.0, 2.0, 5.0], 0.0033, 0.0099, 1.0)
    """
    raw = json.loads(resources.files(__package__).joinpath("paper_histograms.json").read_text())
    out = {}
    for key, p in raw["by_beta"].items():
        b = float(key)
        out[b] = PaperHistogram(b, np.array(p["edges"]), np.array(p["frequency"]), float(p["mean"]), float(p["std"]))
    return out

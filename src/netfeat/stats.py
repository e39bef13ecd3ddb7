"""The statistics of netfeat's claims, in one place: every interval and verdict a report states.

* :func:`mean_interval`: the two-sided Student-t interval of a mean;
* :func:`paired_ratio`: the mean over paired seeds of the per-seed ratio ``num / den`` and its
  Student-t interval (the seeds are paired: both methods see the same landmarks and, with common
  random numbers, the same noise, so the ratio is taken seed by seed);
* :func:`nees_interval`: the two-sided chi-square interval of the average NEES of ``runs``
  independent consistent runs, ``chi2(runs dof) / runs``;
* :func:`ratio_verdict`: "supported" when a ratio's interval lies below 1, "contradicted" when it
  lies above 1, else "not shown".

One rule for too few values
---------------------------
An interval needs two values.  With ``n < 2`` (after leaving out ``None``) the interval is
``(nan, nan)`` (:attr:`Interval.low`, :attr:`Interval.high`; null in JSON), and the verdict is
"not shown": nothing is claimed from one seed.

One JSON shape
--------------
Every file netfeat writes states an interval as :meth:`Interval.to_json`'s object
``{"n", "mean", "sd", "low", "high"}``, null for NaN (JSON has no NaN); :meth:`Interval.from_json`
reads it back, and the older spellings (``std`` for ``sd``, ``lo``/``hi`` for ``low``/``high``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

__all__ = ["Interval", "read_interval", "mean_interval", "paired_ratio", "nees_interval", "t_half_width", "ratio_verdict",
           "LEVEL", "VERDICTS"]


def _distributions():
    """``scipy.stats``, imported on first use: it is half of the import time of ``netfeat run``'s modules
    (about 1 s of CPU), paid before the first step by the command and by every worker, and only the report's
    intervals need it."""
    from scipy import stats

    return stats


#: Two-sided level of every interval netfeat reports.
LEVEL = 0.95

#: The three verdicts of :func:`ratio_verdict`.
VERDICTS = ("supported", "contradicted", "not shown")


@dataclass(frozen=True)
class Interval:
    """A mean and its two-sided Student-t interval.

    Parameters
    ----------
    n : int
        Number of values used.
    mean : float
        Their mean (NaN for none).
    sd : float
        Sample standard deviation (ddof 1; NaN for n < 2).
    low, high : float
        ``mean -+ t_{(1 + level) / 2, n - 1} sd / sqrt(n)`` (NaN for n < 2).
    """

    n: int
    mean: float
    sd: float
    low: float
    high: float

    def json_interval(self) -> list[float] | None:
        """``[low, high]``, or None when there is no interval (n < 2): JSON has no NaN.

        Returns
        -------
        list of float or None
            The interval's two ends, or None for fewer than two values.
        """
        return None if self.n < 2 else [self.low, self.high]

    def to_json(self) -> dict[str, int | float | None]:
        """The one JSON shape of an interval: ``{"n", "mean", "sd", "low", "high"}``, null where NaN.

        Returns
        -------
        dict of str to int, float or None
            ``n`` as an int and the four numbers as floats, each None where it is NaN or infinite.

        Examples
        --------
        >>> Interval(1, 2.0, float("nan"), float("nan"), float("nan")).to_json()
        {'n': 1, 'mean': 2.0, 'sd': None, 'low': None, 'high': None}
        """
        return {"n": int(self.n), "mean": _finite(self.mean), "sd": _finite(self.sd), "low": _finite(self.low),
                "high": _finite(self.high)}

    @classmethod
    def from_json(cls, d: dict) -> "Interval":
        """The inverse of :meth:`to_json` (null back to NaN); also reads ``std`` for ``sd`` and ``lo``/``hi``
        for ``low``/``high``, the spellings of files written before the one shape.

        Parameters
        ----------
        d : dict
            A JSON object with ``n``, ``mean`` and the spread and ends under either spelling; a
            missing or null number is NaN.

        Returns
        -------
        Interval
            The interval it holds.

        Examples
        --------
        >>> Interval.from_json({"n": 3, "mean": 2.0, "std": 1.0, "lo": -0.5, "hi": 4.5}).high
        4.5
        """
        def get(*keys: str) -> float:
            v = next((d[k] for k in keys if k in d), None)
            return math.nan if v is None else float(v)

        return cls(int(d["n"]), get("mean"), get("sd", "std"), get("low", "lo"), get("high", "hi"))


def read_interval(value: dict | Sequence[float | None] | None, n: int, mean: float,
                  sd: float | None = None) -> Interval:
    """An interval of ``n`` values with this ``mean`` as a file states it: the one shape
    (:meth:`Interval.to_json`, which then gives every field) or the older ``[low, high]`` / null.

    Parameters
    ----------
    value : dict, sequence of two float or None, or None
        The interval's JSON value: ``{"n", "mean", "sd", "low", "high"}``, or ``[low, high]`` (null
        entries or a null value: no interval, as with one value).
    n : int
        Number of values (used unless ``value`` is the one shape).
    mean : float
        Their mean (likewise).
    sd : float or None
        Their sample standard deviation where known (older files did not state it: NaN).

    Returns
    -------
    Interval
        NaN where the file states null.

    Examples
    --------
    >>> read_interval([0.8, 1.0], 3, 0.9).high, read_interval(None, 1, 0.9).to_json()["low"] is None
    (1.0, True)
    """
    if isinstance(value, dict):
        return Interval.from_json(value)
    lo, hi = (None, None) if value is None else value
    return Interval.from_json({"n": n, "mean": mean, "sd": sd, "low": lo, "high": hi})


def _finite(v: float) -> float | None:
    """``float(v)``, or None where ``v`` is NaN or infinite (JSON has neither)."""
    return float(v) if math.isfinite(v) else None


def t_half_width(sd, n: int, level: float = LEVEL):
    """Half width ``t_{(1 + level) / 2, n - 1} sd / sqrt(n)`` of the Student-t interval of a mean.

    ``sd`` may be an array (e.g. one standard deviation per time step); ``n >= 2``.

    Parameters
    ----------
    sd : float or float array
        Sample standard deviation(s) of the values.
    n : int
        Number of values, ``n >= 2``.
    level : float
        Two-sided confidence level in (0, 1).

    Returns
    -------
    float or float array
        The half width, shaped like ``sd``.

    Examples
    --------
    >>> round(float(t_half_width(1.0, 3)), 4)
    2.4841
    """
    return float(_distributions().t.ppf(0.5 + level / 2, n - 1)) * sd / math.sqrt(n)


def mean_interval(values: Sequence[float | None], level: float = LEVEL) -> Interval:
    """The mean of ``values`` (``None`` left out) with its two-sided Student-t ``level`` interval.

    Parameters
    ----------
    values : sequence of float or None
        (n,) values; ``None`` entries are left out.
    level : float
        Two-sided level (0.95).

    Returns
    -------
    Interval
        With ``low = high = nan`` (and ``sd = nan``) for n < 2; ``mean = nan`` for n = 0.

    Examples
    --------
    >>> iv = mean_interval([1.0, 2.0, 3.0])
    >>> iv.n, iv.mean, iv.sd, round(iv.low, 4), round(iv.high, 4)
    (3, 2.0, 1.0, -0.4841, 4.4841)
    >>> mean_interval([2.0]).json_interval() is None
    True
    """
    x = np.asarray([v for v in values if v is not None], dtype=float)
    n = int(x.size)
    if n == 0:
        return Interval(0, math.nan, math.nan, math.nan, math.nan)
    mean = float(x.mean())
    if n < 2:
        return Interval(n, mean, math.nan, math.nan, math.nan)
    sd = float(x.std(ddof=1))
    half = t_half_width(sd, n, level)
    return Interval(n, mean, sd, mean - half, mean + half)


def paired_ratio(num: Sequence[float] | np.ndarray, den: Sequence[float] | np.ndarray, level: float = LEVEL) -> Interval:
    """Mean over paired seeds of the per-seed ratio ``num[s] / den[s]``, with its Student-t interval.

    Parameters
    ----------
    num, den : (n,) float arrays
        The two methods' values on the same seeds, in the same order.
    level : float
        Two-sided confidence level in (0, 1).

    Returns
    -------
    Interval
        Of the n per-seed ratios (:func:`mean_interval`).

    Examples
    --------
    >>> iv = paired_ratio([0.9, 1.8, 2.7], [1.0, 2.0, 3.0])
    >>> round(iv.mean, 12), round(iv.sd, 12)
    (0.9, 0.0)
    """
    a, b = np.asarray(num, dtype=float), np.asarray(den, dtype=float)
    if a.shape != b.shape or a.ndim != 1:
        from .errors import InputError

        raise InputError(f"paired_ratio needs two 1-D arrays of the same length; got shapes {a.shape} and {b.shape}.")
    return mean_interval((a / b).tolist(), level)


def nees_interval(dof: int, runs: int, level: float = LEVEL) -> tuple[float, float]:
    """Two-sided ``level`` interval of the average NEES of ``runs`` consistent runs: chi2(runs dof) / runs.

    Each run's NEES ``e^T Sigma^-1 e`` of a consistent estimator is chi-square with ``dof`` degrees of
    freedom; the sum over independent runs is chi-square with ``runs dof``.

    Parameters
    ----------
    dof : int
        Degrees of freedom of one run's NEES (the state dimension it is computed on).
    runs : int
        Number of independent runs averaged.
    level : float
        Two-sided probability in (0, 1).

    Returns
    -------
    low, high : float
        The ``(1 - level) / 2`` and ``(1 + level) / 2`` quantiles of the average NEES.

    Examples
    --------
    >>> lo, hi = nees_interval(3, 1)
    >>> round(lo, 4), round(hi, 4)
    (0.2158, 9.3484)
    """
    a = (1 - level) / 2
    return (float(_distributions().chi2.ppf(a, runs * dof) / runs),
            float(_distributions().chi2.ppf(1 - a, runs * dof) / runs))


def ratio_verdict(interval: Interval) -> str:
    """"supported" when ``interval`` lies below 1, "contradicted" above 1, else (or for n < 2) "not shown".

    Parameters
    ----------
    interval : Interval
        A paired ratio (:func:`paired_ratio`) of a method against its comparison.

    Returns
    -------
    str
        One of :data:`VERDICTS`.

    Examples
    --------
    >>> ratio_verdict(Interval(5, 0.9, 0.1, 0.8, 0.95)), ratio_verdict(Interval(5, 1.1, 0.1, 1.02, 1.2))
    ('supported', 'contradicted')
    >>> ratio_verdict(Interval(5, 1.0, 0.1, 0.9, 1.1)), ratio_verdict(Interval(1, 0.5, math.nan, math.nan, math.nan))
    ('not shown', 'not shown')
    """
    if interval.n < 2 or not (math.isfinite(interval.low) and math.isfinite(interval.high)):
        return "not shown"
    if interval.high < 1.0:
        return "supported"
    if interval.low > 1.0:
        return "contradicted"
    return "not shown"

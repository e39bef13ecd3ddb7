"""The claims of a case-study run as dataclasses, one verdict each: ``summary.json``'s ``claims``.

:mod:`netfeat.experiments.casestudy.claims` computes them; :class:`Claims` holds them and reads and
writes ``summary.json``'s ``claims`` object (``to_dict`` / ``from_dict``: the same JSON, key for
key).  Every claim has a ``verdict``:

* :class:`PairedRatio`: "supported" (95% interval below 1), "contradicted" (above 1) or "not shown";
* :class:`MethodsClaim`: "supported" when leverage and greedy both beat uniform on the group means;
* :class:`ConnectivityClaim`: "supported" when the spectral measure grows with beta, "not tested"
  with one beta;
* :class:`HistogramClaim`: "supported in direction and magnitude", "supported in direction only",
  "supported" (no paper comparison) or "not supported";
* :class:`CorollaryClaim`: "supported", "not supported" or "too few seeds to tell";
* :class:`Claims` (the estimator's consistency): "supported" when the pooled NEES is inside its interval;
* ``run.worlds`` (:class:`WorldClaims`, one per ``"world/estimator"``): :class:`VsUniform` "beats",
  "is ahead of, within noise," or "does not beat" uniform; :class:`CovarianceVsBeta` as
  :class:`ConnectivityClaim`; :class:`Anees` "consistent", "optimistic" or "pessimistic".
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..._records import OMIT_NONE, JsonRecord
from ...stats import Interval, nees_interval, ratio_verdict, read_interval

__all__ = ["Claims", "PairedRatio", "MethodsClaim", "ConnectivityClaim", "HistogramClaim", "PaperStd",
           "CorollaryClaim", "WorldClaims", "PooledNees", "pooled_nees", "MethodMeans", "VsUniform", "CovarianceVsBeta",
           "Anees", "increasing"]


def increasing(values: list[float]) -> bool:
    """Strictly increasing."""
    return all(a < b for a, b in zip(values, values[1:]))


def _supported(ok: bool) -> str:
    return "supported" if ok else "not supported"


@dataclass(frozen=True)
class PairedRatio:
    """One paired comparison ``a / b`` of a metric: the mean of the per-seed ratios, its Student-t 95% interval
    (None with one seed), the seeds paired, the verdict (:func:`netfeat.stats.ratio_verdict`) and the ratios' sd
    (None with one seed or from schema 1). JSON ``interval_95``: the one shape (schema 1: ``[low, high]``/null)."""

    ratio: float
    interval_95: tuple[float, float] | None
    seeds: int
    verdict: str
    sd: float | None = None

    @classmethod
    def of(cls, iv: Interval) -> "PairedRatio":
        got = iv.json_interval()
        return cls(iv.mean, None if got is None else (got[0], got[1]), iv.n, ratio_verdict(iv), iv.to_json()["sd"])

    def to_dict(self) -> dict[str, Any]:
        iv = read_interval(self.interval_95, self.seeds, self.ratio, self.sd)
        return {"ratio": self.ratio, "interval_95": iv.to_json(), "seeds": self.seeds, "verdict": self.verdict}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "PairedRatio":
        iv = read_interval(d["interval_95"], d["seeds"], d["ratio"]).to_json()
        return cls(d["ratio"], _bounds(iv), d["seeds"], d["verdict"], iv["sd"])


def _bounds(iv: dict[str, Any]) -> tuple[float, float] | None:
    """``(low, high)`` of an interval's JSON object, None where it has none."""
    return None if iv["low"] is None else (iv["low"], iv["high"])


@dataclass(frozen=True)
class MethodsClaim(JsonRecord):
    """Leverage and greedy against uniform on one metric's group means (``estimation_error``: mean
    theta, ``covariance_ratio``: mean psi)."""

    leverage_beats_uniform: bool
    greedy_beats_uniform: bool
    greedy_over_leverage: float
    leverage_over_uniform: float

    @property
    def verdict(self) -> str:
        return _supported(self.leverage_beats_uniform and self.greedy_beats_uniform)


@dataclass(frozen=True)
class ConnectivityClaim:
    """Theorem 1: covariance falls as connectivity rises, i.e. the filter's ``rho_lambda(H_t)`` (mean over
    steps) grows with beta; also on the planned window ``H(Phi_t)`` when it was measured."""

    betas: list[float]
    mean_spectral: list[float]
    planned_spectral: list[float] | None = None
    planned_trace_inverse: list[float] | None = None

    @property
    def spectral_increases_with_beta(self) -> bool:
        return increasing(self.mean_spectral)

    @property
    def verdict(self) -> str:
        return "not tested" if len(self.betas) < 2 else _supported(self.spectral_increases_with_beta)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"betas": list(self.betas), "mean_spectral": list(self.mean_spectral),
                               "spectral_increases_with_beta": self.spectral_increases_with_beta}
        for key in ("spectral", "trace_inverse"):
            vals = getattr(self, f"planned_{key}")
            if vals is not None:
                out[f"planned_{key}"] = list(vals)
                out[f"planned_{key}_increases_with_beta"] = increasing(vals)
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "ConnectivityClaim":
        return cls(d["betas"], d["mean_spectral"], d.get("planned_spectral"), d.get("planned_trace_inverse"))


@dataclass(frozen=True)
class PaperStd(JsonRecord):
    """The std of ``pi_f`` against the paper's histograms, at the betas both show."""

    JSON_PROPERTIES = ("std_within_tolerance_of_paper",)

    paper_betas: list[float]
    paper_std: list[float]
    std_relative_to_paper: list[float]
    tolerance: float

    @property
    def std_within_tolerance_of_paper(self) -> bool:
        return bool(all(abs(r) <= self.tolerance for r in self.std_relative_to_paper))


@dataclass(frozen=True)
class HistogramClaim:
    """Theorem 3: the spread (std) of ``pi_f`` grows with beta (narrows as connectivity grows); in
    magnitude against the paper's histograms when ``paper`` is there."""

    std: list[float]
    paper: PaperStd | None = None

    @property
    def std_increases_with_beta(self) -> bool:
        return increasing(self.std)

    @property
    def verdict(self) -> str:
        direction = self.std_increases_with_beta
        if self.paper is None or not direction:
            return _supported(direction)
        return ("supported in direction and magnitude" if self.paper.std_within_tolerance_of_paper
                else "supported in direction only")

    def to_dict(self) -> dict[str, Any]:
        out = {"std": list(self.std), "std_increases_with_beta": self.std_increases_with_beta}
        return out if self.paper is None else {**out, **self.paper.to_dict()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "HistogramClaim":
        paper = None
        if "paper_std" in d:
            paper = PaperStd.from_dict(d)
        return cls(d["std"], paper)


@dataclass(frozen=True)
class CorollaryClaim:
    """The corollary of Theorem 3 (uniform as good as leverage on a strongly connected team): the mean
    theta leverage / uniform at the smallest and the largest beta, over paired seeds
    (:func:`~netfeat.experiments.casestudy.claims.corollary`)."""

    betas: list[float]
    seeds: int
    leverage_over_uniform_theta: list[float]
    interval_95: list[list[float | None]]  # [[None, None], [None, None]] with one seed (JSON has no NaN)
    verdict: str
    sd: list[float | None] | None = None  # of the per-seed ratios at each beta (None with one seed or from schema 1)

    def to_dict(self) -> dict[str, Any]:
        """As JSON (schema 2): ``interval_95`` one interval (the one shape) per beta; schema 1 wrote ``[low, high]``."""
        sd = self.sd or [None] * len(self.betas)
        ivs = [read_interval(b, self.seeds, m, s).to_json()
               for m, s, b in zip(self.leverage_over_uniform_theta, sd, self.interval_95)]
        return {"betas": list(self.betas), "seeds": self.seeds,
                "leverage_over_uniform_theta": list(self.leverage_over_uniform_theta),
                "interval_95": ivs, "verdict": self.verdict}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "CorollaryClaim":
        read = [read_interval(v, d["seeds"], m).to_json() for v, m in zip(d["interval_95"], d["leverage_over_uniform_theta"])]
        bounds: list[list[float | None]] = [[iv["low"], iv["high"]] for iv in read]
        sd = [iv["sd"] for iv in read] if any(iv["sd"] is not None for iv in read) else None  # None: no sd known
        return cls(**{**d, "interval_95": bounds, "sd": sd})


@dataclass(frozen=True)
class Claims(JsonRecord):
    """``summary.json``'s ``claims`` (:func:`~netfeat.experiments.casestudy.claims.claims_of`); absent claims are None.

    Attributes
    ----------
    connectivity_monotone : ConnectivityClaim
    estimator_consistent : bool
        The pooled final-step NEES inside its chi-square 95% interval (``nees_pooled``).
    estimation_error, covariance_ratio : MethodsClaim or None
        When leverage, greedy and uniform ran.
    histogram_spread : HistogramClaim or None
        When every beta's trials report ``pi_f``.
    paired_ratios : dict or None
        ``{"a/b": {metric: PairedRatio}}`` (:data:`~netfeat.experiments.casestudy.claims.PAIRS`).
    uniform_corollary : CorollaryClaim or None
        With ``run.corollary`` and two betas.
    """

    connectivity_monotone: ConnectivityClaim
    estimator_consistent: bool
    estimation_error: MethodsClaim | None = field(default=None, metadata=OMIT_NONE)
    covariance_ratio: MethodsClaim | None = field(default=None, metadata=OMIT_NONE)
    histogram_spread: HistogramClaim | None = field(default=None, metadata=OMIT_NONE)
    paired_ratios: dict[str, dict[str, PairedRatio]] | None = field(default=None, metadata=OMIT_NONE)
    uniform_corollary: CorollaryClaim | None = field(default=None, metadata=OMIT_NONE)

    @property
    def verdict(self) -> str:
        """The estimator's own claim (the others carry theirs): "supported" when it is consistent."""
        return _supported(self.estimator_consistent)


# --------------------------------------------------------------------------- the worlds (run.worlds)


@dataclass(frozen=True)
class MethodMeans(JsonRecord):
    """A method's mean theta and psi (each trial's mean over steps ``1..T``, averaged over the seeds)."""

    mean_theta: float
    mean_psi: float
    seeds: list[int]


@dataclass(frozen=True)
class VsUniform:
    """A method against uniform on one metric: the per-seed paired difference ``m - uniform`` (its mean
    and Student-t 95% interval, None with one seed) and the ratio of the means."""

    mean: float
    ci_95: tuple[float, float] | None
    seeds: int
    ratio: float
    sd: float | None = None  # of the per-seed differences (None with one seed, or from a schema-1 file)

    @property
    def beats_uniform(self) -> bool:
        return bool(self.mean < 0)

    @property
    def beats_uniform_95(self) -> bool:
        return bool(self.ci_95 is not None and self.ci_95[1] < 0)

    @property
    def verdict(self) -> str:
        """"beats" (the whole interval below 0), "is ahead of, within noise," or "does not beat"."""
        return ("beats" if self.beats_uniform_95 else
                "is ahead of, within noise," if self.beats_uniform else "does not beat")

    def to_dict(self) -> dict[str, Any]:
        ci = read_interval(self.ci_95, self.seeds, self.mean, self.sd).to_json()  # the one interval shape
        return {"mean": self.mean, "ci_95": ci, "seeds": self.seeds, "ratio": self.ratio,
                "beats_uniform": self.beats_uniform, "beats_uniform_95": self.beats_uniform_95}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "VsUniform":
        ci = read_interval(d["ci_95"], d["seeds"], d["mean"]).to_json()
        return cls(d["mean"], _bounds(ci), d["seeds"], d["ratio"], ci["sd"])


@dataclass(frozen=True)
class CovarianceVsBeta(JsonRecord):
    """Theorem 1 in one world: the connectivity method's mean spectral measure per beta."""

    JSON_PROPERTIES = ("spectral_increases_with_beta",)

    method: str
    betas: list[float]
    mean_spectral: list[float]

    @property
    def spectral_increases_with_beta(self) -> bool:
        return bool(len(self.mean_spectral) > 1 and increasing(self.mean_spectral))

    @property
    def verdict(self) -> str:
        return "not tested" if len(self.betas) < 2 else _supported(self.spectral_increases_with_beta)


@dataclass(frozen=True)
class Anees(JsonRecord):
    """The final-step NEES of R independent runs pooled, against chi2(R dof) / R (see
    :func:`~netfeat.experiments.casestudy.nonlinear.nonlinear_claims`)."""

    runs: int
    dof: int
    final: float
    interval_95: tuple[float, float]
    consistent: bool
    final_over_dof: float
    mean_over_dof: float
    # keys that summaries written before them lack (read back as None, written only when set)
    final_median: float | None = field(default=None, metadata=OMIT_NONE)
    final_median_over_dof: float | None = field(default=None, metadata=OMIT_NONE)
    runs_above_97_5: int | None = field(default=None, metadata=OMIT_NONE)

    @property
    def verdict(self) -> str:
        """"consistent", or "optimistic" (covariance too small) / "pessimistic" at the final step."""
        if self.consistent:
            return "consistent"
        return "optimistic" if self.final_over_dof > 1 else "pessimistic"


@dataclass(frozen=True)
class WorldClaims(JsonRecord):
    """The claims in one ``"world/estimator"`` (``summary.json``'s ``worlds.<label>``)."""

    world: str
    estimator: str
    sigma_angle: float
    comparison_beta: float
    methods: dict[str, MethodMeans]
    vs_uniform: dict[str, dict[str, VsUniform]]
    covariance_vs_beta: CovarianceVsBeta
    anees: Anees


@dataclass(frozen=True)
class PooledNees(JsonRecord):
    """Final-step NEES of a run's trials pooled over its ``seeds`` (independent; a seed's trials share their
    noise): seed means against chi2(S dof) / S, exact for one trial a seed, conservative for more (a mean of
    correlated runs varies at most as one run).  ``runs``: the trials; ``seeds`` None: an older summary."""

    runs: int
    dof: int
    final_mean: float
    interval_95: tuple[float, float]
    consistent: bool
    seeds: int | None = field(default=None, metadata=OMIT_NONE)


def pooled_nees(results: Sequence[Any]) -> PooledNees:
    """:class:`PooledNees` of all ``results``: their final NEES averaged per seed, the seed means pooled."""
    by_seed: dict[int, list[float]] = {}
    for r in results:
        by_seed.setdefault(int(r.scenario.seed), []).append(float(r.nees[-1]))
    seed_means = np.array([np.mean(v) for v in by_seed.values()])
    dof = 3 * results[0].scenario.robots
    lo, hi = nees_interval(dof, len(seed_means))
    mean = float(seed_means.mean())
    return PooledNees(runs=len(results), dof=dof, final_mean=mean, interval_95=(lo, hi),
                      consistent=bool(lo <= mean <= hi), seeds=len(seed_means))

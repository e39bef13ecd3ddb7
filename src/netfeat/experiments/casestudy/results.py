"""What the case study computes: per-trial results, the one reducer, and the run summary.

Everything that turns simulated trials into numbers lives here, so that ``netfeat run``
(:mod:`~netfeat.experiments.casestudy.run`, :mod:`~netfeat.experiments.casestudy.report`) and ``netfeat sweep`` (:mod:`~netfeat.experiments.sweep.compute`, :mod:`~netfeat.experiments.sweep.report`)
compute their metrics the same way:

* :class:`~netfeat.simulation.results.TrialResult` (from :mod:`netfeat.simulation`): everything one
  trial records, per time step;
* :func:`reduce_trials`: the one reducer, from a group of trials (one method at one beta, over
  seeds) to its scalar metrics; on a single trial it gives a sweep row's metrics
  (:func:`trial_metrics`);
* :class:`RunSummary`: the deterministic summary of a run, written to and read from
  ``summary.json`` through :meth:`RunSummary.to_dict` / :meth:`RunSummary.from_dict`.

The ``summary.json`` schema (version :data:`SCHEMA_VERSION`)
-------------------------------------------------------------
One JSON object, keys sorted, 2-space indent::

    schema_version        int     SCHEMA_VERSION (a reader refuses a version it does not know; it reads
                                  schema 1 too, whose claims wrote a mean's interval as [lo, hi] or null)
    netfeat_version       str     the netfeat that computed it
    comparison_beta       float   the beta at which the methods are compared
    connectivity_method   str     the method of the connectivity study
    by_method             {method: group}     each method at comparison_beta
    by_beta               {"%g" % beta: group} the connectivity method at each beta
    nees_pooled           {runs, dof, final_mean, interval_95: [lo, hi], consistent, seeds}: pooled over seeds
    claims                {name: verdicts}    the paper's claims (see :func:`~netfeat.experiments.casestudy.claims.claims_of`)
    worlds                {"world/estimator": claims}  only with ``run.worlds``: the claims per world
                                  and estimator on the same seeds (``nonlinear.nonlinear_claims``)

and a *group* (:class:`GroupSummary`) is::

    seeds                 [int]   the trials' seeds
    mean_theta, final_theta, mean_psi, final_psi, mean_spectral, final_spectral
                          float   means over steps 1..T (step 0 is the prior) and at step T,
                                  averaged over the seeds (eqs. estimation_error,
                                  estimation_covariance_ratio; rho_lambda = lambda_max(Sigma_t))
    mean_candidates       float   candidate features per step
    nees                  {dof, mean, final, interval_95, consistent, fraction_of_steps_inside}
    planned_window        {logdet, trace_inverse, spectral}   optional: measures of H(Phi_t)
    histogram             {mean, std, count}   optional: pi_f = r_f / n of every candidate
    messages              {bytes_per_robot, messages_per_robot, rounds}   optional: per step, averaged over the
                                  trials' steps, for selectors that report messages (decentralized-leverage)
    per_seed              {seeds, mean_theta, final_theta, mean_psi, final_psi}   each a list in seed order:
                                  the same metrics of every trial of the group, for paired comparisons
    mean_track_length     float   mean number of consecutive steps a selected landmark stays selected
                                  (every maximal run of every landmark of every trial; null if none selected)
    mean_bearing_distance float   information-weighted camera-landmark distance of the bearings the
                                  estimator fused, ``mean(d^-2)^(-1/2)`` pooled over every bearing of
                                  every trial (a bearing's information is ``(sigma_angle d)^-2``;
                                  null if none fused)

and at the top level ``planner`` (str): the planner of the run's scenario, ``"paper"`` or
``"camera"`` (``PaperScenario.planner_model``).

Every Student-t interval of a mean (``claims.paired_ratios.*.*.interval_95``,
``claims.uniform_corollary.interval_95``, ``worlds.*.vs_uniform.*.*.ci_95``) is the one interval shape
``{"n", "mean", "sd", "low", "high"}``, null for NaN (:meth:`netfeat.stats.Interval.to_json`; schema 2).
A NEES ``interval_95`` is a chi-square band ``[lo, hi]``, not an interval of a mean: it stays a pair.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..._aggregate import messages_summary
from ..._records import OMIT_NONE, JsonRecord
from ...simulation.results import Snapshot, TrialResult
from ...stats import nees_interval
from .config import RunConfig
from .merit import DecentralFigures
from .timing import RunTiming
from .verdicts import Claims, PooledNees, WorldClaims

__all__ = [
    "CaseStudy", "group_results", "reduce_trials", "trial_metrics", "GroupSummary",
    "NeesSummary", "HistogramSummary", "RunSummary", "summarize_groups",
    "mean_track_length", "mean_bearing_distance", "per_seed", "PER_SEED_METRICS", "METRICS", "TIMING_METRICS",
    "SCHEMA_VERSION",
    "READ_VERSIONS",
]

#: Version of the ``summary.json`` schema above.  Bump it when a key changes meaning.
SCHEMA_VERSION = 2
#: The versions :meth:`RunSummary.from_dict` reads (1: intervals of a mean as ``[lo, hi]`` or null).
READ_VERSIONS = (1, 2)

#: Scalar metrics of one trial that depend only on its parameters (identical wherever it runs).
#: ``pi_mean`` and ``pi_std`` are None unless the method reports leverage scores.
METRICS = (
    "mean_theta", "final_theta", "mean_psi", "final_psi", "mean_spectral", "final_spectral",
    "nees_mean", "pi_mean", "pi_std", "mean_candidates",
)
#: Timing metrics: they vary from run to run and machine to machine.
TIMING_METRICS = ("selection_ms",)


def group_results(results: Sequence[TrialResult], method: str, beta: float) -> list[TrialResult]:
    """The trials of one method at one beta, in trial order."""
    return [r for r in results if r.scenario.method == method and float(r.scenario.beta) == float(beta)]


def reduce_trials(group: Sequence[TrialResult]) -> dict[str, Any]:
    """The metrics of a group of trials of equal length (the one per-trial reducer).

    Parameters
    ----------
    group : sequence of TrialResult
        One or more trials (R of them), each with ``T + 1`` steps.

    Returns
    -------
    dict
        :data:`METRICS` and :data:`TIMING_METRICS` (means over steps ``1..T`` and over the R
        trials, values at step T averaged over the trials), and arrays: ``anees`` (T,) the
        average NEES over the trials at each step ``1..T``, ``pi`` every candidate's
        ``pi_f`` pooled over the trials and steps.  On a single trial these are its own
        metrics (a sweep row); ``nees_mean`` is the mean of ``anees``.
    """
    theta = np.array([r.theta for r in group])
    psi = np.array([r.psi for r in group])
    spec = np.array([r.spectral for r in group])
    nees = np.array([r.nees[1:] for r in group])  # step 0 is the prior, consistent by construction
    anees = nees.mean(axis=0)  # average over runs at each step
    pi = np.concatenate([np.concatenate(r.pi) for r in group if r.pi]) if any(r.pi for r in group) else np.zeros(0)
    return {
        "mean_theta": float(theta[:, 1:].mean()),
        "final_theta": float(theta[:, -1].mean()),
        "mean_psi": float(psi[:, 1:].mean()),
        "final_psi": float(psi[:, -1].mean()),
        "mean_spectral": float(spec[:, 1:].mean()),
        "final_spectral": float(spec[:, -1].mean()),
        "nees_mean": float(anees.mean()),
        "pi_mean": float(pi.mean()) if pi.size else None,
        "pi_std": float(pi.std()) if pi.size else None,
        "mean_candidates": float(np.mean([r.candidates.mean() for r in group])),
        "selection_ms": float(np.concatenate([r.selection_seconds for r in group]).mean() * 1e3),
        "anees": anees,
        "pi": pi,
    }


#: The per-trial metrics of ``per_seed`` (:func:`per_seed`).
PER_SEED_METRICS = ("mean_theta", "final_theta", "mean_psi", "final_psi")


def per_seed(group: Sequence[TrialResult]) -> dict[str, list]:
    """``{"seeds": [...], "mean_theta": [...], "final_theta": [...], "mean_psi": [...], "final_psi": [...]}``
    of a group's trials in seed order (means over steps ``1..T``, values at step T)."""
    trials = sorted(group, key=lambda r: r.scenario.seed)
    series = {k: np.array([getattr(r, k.split("_")[1]) for r in trials]) for k in PER_SEED_METRICS}
    return {"seeds": [int(r.scenario.seed) for r in trials],
            **{k: [float(v) for v in (x[:, 1:].mean(axis=1) if k.startswith("mean") else x[:, -1])]
               for k, x in series.items()}}


def mean_track_length(selected: Sequence[Sequence[np.ndarray]]) -> float | None:
    """Mean length of the maximal runs of consecutive steps during which a landmark stays selected.

    Parameters
    ----------
    selected : sequence of trials, each a sequence of (k_t,) int arrays
        The landmark ids selected at each step of each trial.

    Returns
    -------
    float or None
        Steps per run, pooled over every landmark and trial (None when nothing was selected).

    Examples
    --------
    >>> import numpy as np
    >>> mean_track_length([[np.array([1, 2]), np.array([1]), np.array([1, 2])]])  # runs 3 (id 1), 1, 1 (id 2)
    1.6666666666666667
    """
    runs = steps = 0
    for trial in selected:
        previous: set[int] = set()
        for ids in trial:
            now = {int(i) for i in ids}
            runs += len(now - previous)  # a run starts where a landmark was not selected at the step before
            steps += len(now)
            previous = now
    return steps / runs if runs else None


def mean_bearing_distance(distances: Sequence[np.ndarray]) -> float | None:
    """``mean(d^-2)^(-1/2)`` over every fused bearing of every trial (None when none was fused).

    A bearing at distance ``d`` carries ``(sigma_angle d)^-2``: this is the distance at which the
    same number of bearings would carry the same information.

    Examples
    --------
    >>> import numpy as np
    >>> round(mean_bearing_distance([np.array([1.0, 1.0]), np.array([np.inf])]), 12)  # d^-2: 1, 1, 0: sqrt(3/2)
    1.224744871392
    """
    d = np.concatenate([np.asarray(x, dtype=float).ravel() for x in distances]) if len(distances) else np.zeros(0)
    return float(np.mean(d ** -2.0) ** -0.5) if d.size else None


def trial_metrics(result: TrialResult) -> dict[str, Any]:
    """The scalar metrics (:data:`METRICS`, :data:`TIMING_METRICS`) and series of one trial.

    Parameters
    ----------
    result : TrialResult
        From :func:`~netfeat.simulation.trial.simulate`.

    Returns
    -------
    dict
        :func:`reduce_trials` of the one trial, plus ``series`` (per-step lists of theta, psi,
        spectral and NEES) and ``pi_hist`` (counts of ``pi_f`` in the paper's histogram bins,
        :func:`netfeat.plotting.bins.pi_histogram`, or None without scores).
    """
    from ...plotting.bins import pi_histogram

    red = reduce_trials([result])
    out = {k: red[k] for k in METRICS + TIMING_METRICS}
    out["series"] = {k: [float(x) for x in getattr(result, k)] for k in ("theta", "psi", "spectral", "nees")}
    out["pi_hist"] = pi_histogram(red["pi"]).tolist() if red["pi"].size else None
    return out


# --------------------------------------------------------------------------- the run summary


@dataclass(frozen=True)
class NeesSummary(JsonRecord):
    """NEES of a group: the average over its R runs is chi2(R dof) / R at each step."""

    dof: int
    mean: float
    final: float
    interval_95: tuple[float, float]
    consistent: bool
    fraction_of_steps_inside: float


@dataclass(frozen=True)
class HistogramSummary(JsonRecord):
    """Mean, standard deviation and count of every candidate's ``pi_f`` in a group."""

    mean: float
    std: float
    count: int


@dataclass(frozen=True)
class GroupSummary(JsonRecord):
    """One method at one beta, over the seeds (see the module docstring); its JSON by the one record walk
    (:mod:`netfeat._records`: optional parts left out while None)."""

    seeds: tuple[int, ...]
    mean_theta: float
    final_theta: float
    mean_psi: float
    final_psi: float
    mean_spectral: float
    final_spectral: float
    mean_candidates: float
    nees: NeesSummary
    planned_window: dict[str, float] | None = field(default=None, metadata=OMIT_NONE)
    histogram: HistogramSummary | None = field(default=None, metadata=OMIT_NONE)
    messages: dict[str, float] | None = field(default=None, metadata=OMIT_NONE)
    per_seed: dict[str, list] | None = field(default=None, metadata=OMIT_NONE)
    mean_track_length: float | None = None  # null when nothing was selected
    mean_bearing_distance: float | None = None  # null when no bearing was fused

    @classmethod
    def of(cls, group: Sequence[TrialResult]) -> "GroupSummary":
        """Reduce a group of trials (:func:`reduce_trials`)."""
        red = reduce_trials(group)
        anees = red["anees"]
        dof = 3 * group[0].scenario.robots
        lo, hi = nees_interval(dof, len(group))
        planned = None
        if group[0].planned_steps.size:
            planned = {key: float(np.mean([r.planned[key].mean() for r in group])) for key in group[0].planned}
        pi = red["pi"]
        # The runs are independent, so the average NEES at one step over R runs is chi2(R dof) / R
        # exactly; the verdict uses the final step.  NEES is strongly autocorrelated in time (the
        # team's drift persists), so the time average is reported but not tested against that interval.
        nees = NeesSummary(dof=dof, mean=red["nees_mean"], final=float(anees[-1]), interval_95=(lo, hi),
                           consistent=bool(lo <= anees[-1] <= hi),
                           fraction_of_steps_inside=float(np.mean((anees >= lo) & (anees <= hi))))
        return cls(seeds=tuple(int(r.scenario.seed) for r in group),
                   **{k: red[k] for k in ("mean_theta", "final_theta", "mean_psi", "final_psi", "mean_spectral",
                                          "final_spectral", "mean_candidates")},
                   nees=nees, planned_window=planned,
                   histogram=HistogramSummary(float(pi.mean()), float(pi.std()), int(pi.size)) if pi.size else None,
                   messages=messages_summary([s for r in group for s in r.messages]),
                   per_seed=per_seed(group), mean_track_length=mean_track_length([r.selected for r in group]),
                   mean_bearing_distance=mean_bearing_distance([r.bearing_distances for r in group]))


def summarize_groups(results: Sequence[TrialResult], methods: Sequence[str], comparison_beta: float,
                     connectivity_method: str, betas: Sequence[float]
                     ) -> tuple[dict[str, GroupSummary], dict[str, GroupSummary]]:
    """``(by_method, by_beta)``: each method at ``comparison_beta``; the connectivity method at each beta."""
    by_method = {m: GroupSummary.of(group_results(results, m, comparison_beta)) for m in methods}
    by_beta = {f"{float(b):g}": GroupSummary.of(group_results(results, connectivity_method, b)) for b in sorted(betas)}
    return by_method, by_beta


@dataclass(frozen=True)
class RunSummary:
    """The deterministic summary of a case-study run: ``summary.json`` (see the module docstring).

    ``claims`` (:class:`~netfeat.experiments.casestudy.verdicts.Claims`) holds one dataclass per claim, each
    with its verdict; ``worlds`` (``run.worlds``) holds a
    :class:`~netfeat.experiments.casestudy.verdicts.WorldClaims` per ``"world/estimator"``
    (:func:`~netfeat.experiments.casestudy.nonlinear.nonlinear_claims`).

    Parameters
    ----------
    netfeat_version : str
        The version that computed it.
    comparison_beta : float
        The beta at which the methods are compared.
    connectivity_method : str
        The selector run at every beta.
    by_method : dict of str to GroupSummary
        Each method's figures at the comparison beta.
    by_beta : dict of str to GroupSummary
        The connectivity method's figures at each beta.
    nees_pooled : PooledNees
        The NEES pooled over seeds, with its chi-square band.
    claims : Claims
        The claims and their verdicts.
    worlds : dict of str to WorldClaims, optional
        Per ``"world/estimator"`` of ``run.worlds``.
    planner : str, optional
        The planner of the nonlinear world (None in the linear world).
    """

    netfeat_version: str
    comparison_beta: float
    connectivity_method: str
    by_method: dict[str, GroupSummary]
    by_beta: dict[str, GroupSummary]
    nees_pooled: PooledNees
    claims: Claims
    worlds: dict[str, WorldClaims] | None = None
    planner: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of ``summary.json``.

        Returns
        -------
        dict of str to object
            The keys of schema version :data:`SCHEMA_VERSION`; ``worlds`` and ``planner`` only when set.
        """
        extra: dict[str, Any] = {} if self.worlds is None else {"worlds": {k: w.to_dict() for k, w in self.worlds.items()}}
        if self.planner is not None:
            extra["planner"] = self.planner
        return {**extra,
            "schema_version": SCHEMA_VERSION,
            "nees_pooled": self.nees_pooled.to_dict(),
            "netfeat_version": self.netfeat_version,
            "comparison_beta": self.comparison_beta,
            "connectivity_method": self.connectivity_method,
            "by_method": {m: g.to_dict() for m, g in self.by_method.items()},
            "by_beta": {b: g.to_dict() for b, g in self.by_beta.items()},
            "claims": self.claims.to_dict(),
        }

    def to_json(self) -> str:
        """``summary.json``'s text: sorted keys, 2-space indent, a final newline.

        Returns
        -------
        str
            ``json.dumps`` of :meth:`to_dict`, byte for byte what the run folder holds.
        """
        import json

        return json.dumps(self.to_dict(), indent=2, sort_keys=True) + "\n"

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "RunSummary":
        """Read a parsed ``summary.json`` (one of :data:`READ_VERSIONS`; refuses another).

        Parameters
        ----------
        d : dict of str to object
            The parsed JSON object.

        Returns
        -------
        RunSummary
            The summary it holds.

        Raises
        ------
        InputError
            When its ``schema_version`` is not one of :data:`READ_VERSIONS`.
        """
        from ...errors import InputError

        version = d.get("schema_version")
        if version not in READ_VERSIONS:
            raise InputError(f"summary.json has schema_version {version!r}; this netfeat reads versions "
                             f"{', '.join(map(str, READ_VERSIONS))}.")
        p = d["nees_pooled"]
        return cls(netfeat_version=d["netfeat_version"], comparison_beta=d["comparison_beta"],
                   connectivity_method=d["connectivity_method"],
                   by_method={m: GroupSummary.from_dict(g) for m, g in d["by_method"].items()},
                   by_beta={b: GroupSummary.from_dict(g) for b, g in d["by_beta"].items()},
                   nees_pooled=PooledNees.from_dict(p),
                   claims=Claims.from_dict(d["claims"]),
                   worlds=None if d.get("worlds") is None else {k: WorldClaims.from_dict(w) for k, w in d["worlds"].items()},
                   planner=d.get("planner"))

    @classmethod
    def from_json(cls, text: str) -> "RunSummary":
        """Read ``summary.json``'s text.

        Parameters
        ----------
        text : str
            The file's text.

        Returns
        -------
        RunSummary
            As :meth:`from_dict` reads it.
        """
        import json

        return cls.from_dict(json.loads(text))


@dataclass
class CaseStudy:
    """A computed run (:func:`netfeat.experiments.casestudy.run.run_case_study`): nothing written yet.

    Parameters
    ----------
    config : RunConfig
        What was run.
    results : list of TrialResult
        Every trial, in trial order.
    summary : RunSummary
        The deterministic summary (``summary.json``).
    timing : RunTiming
        Milliseconds per step per method, and the elapsed seconds (``timing.json``).
    world_results : list of TrialResult
        The extra trials of ``run.worlds`` (empty without it).
    scene : Snapshot or None
        The planning step the report's scene view draws (the first seed's leverage trial at the
        comparison beta, step ``steps // 2``); None when there is none to draw.
    decentral : DecentralFigures or None
        With ``decentralized-leverage`` among the methods, the report's figures of merit
        (``errors``: :func:`~netfeat.experiments.casestudy.decentralized.score_errors`'s, ``costs``:
        :func:`~netfeat.experiments.casestudy.decentralized.message_costs`'s)
        (:func:`~netfeat.experiments.casestudy.decentralized.report_figures_of_merit`); else None.
    """

    config: RunConfig
    results: list[TrialResult]
    summary: RunSummary
    timing: RunTiming
    world_results: list[TrialResult] = field(default_factory=list)
    scene: Snapshot | None = None
    decentral: DecentralFigures | None = None

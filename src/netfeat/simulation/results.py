"""What one trial of the case study records: :class:`TrialResult`.

The reductions of trials to a run's numbers (and the ``summary.json`` schema) live above, in
:mod:`netfeat.experiments.casestudy.results`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..problem import Problem
from ..scenarios.paper import PaperScenario

__all__ = ["TrialResult", "Snapshot"]


@dataclass
class Snapshot:
    """One planning step of a trial, as the run report's scene view draws it.

    Attributes
    ----------
    step : int
        The time step ``t`` of the planning problem.
    problem : Problem
        The selection problem the planner faced at ``t`` (with its ``scene`` keys).
    pi : (m,) float array
        ``pi_f = r_f / n`` of every candidate (leverage scores, eq. lever_score).
    picks : (k,) int array
        Candidate indices the trial itself chose at ``step`` (its own keyed draw); a fixed leverage
        draw (``rng = 0``) only for a snapshot of a trial that is not part of the run.
    """

    step: int
    problem: Problem
    pi: np.ndarray
    picks: np.ndarray


@dataclass
class TrialResult:
    """Everything one trial records, indexed by time step ``0..steps``.

    Parameters
    ----------
    scenario : PaperScenario
        The trial's parameters.
    truth, estimate : (T+1, N, 3) float arrays
        True positions ``x_t`` and estimates ``mu_t``.
    theta : (T+1,) float array
        Localization error ``||x_t - mu_t||`` (eq. estimation_error).
    psi : (T+1,) float array
        Covariance ratio ``lambda_max(Sigma_t) / lambda_min(I_N (x) Lambda)`` (eq. estimation_covariance_ratio).
    spectral : (T+1,) float array
        ``rho_lambda(H_t) = lambda_max(Sigma_t)`` of the filter.
    nees : (T+1,) float array
        ``(x_t - mu_t)^T Sigma_t^-1 (x_t - mu_t)``, chi-square with 3N dof when consistent.
    selection_seconds, build_seconds, filter_seconds : (T,) float arrays
        Time of the selection, of building the problem, and of the filter update, per step.
    candidates : (T,) int array
        Number of candidate features per step.
    selected : list of (k,) int arrays
        Landmark ids selected at each step.
    pi : list of (m,) float arrays
        ``pi_f = r_f / n`` of every candidate at each step (leverage runs only, else empty).
    planned_steps : (P,) int array
        The steps at which the planned window's measures were evaluated.
    planned : dict[str, (P,) float array]
        Measures of the planned window ``H(Phi_t)`` at the steps listed in ``planned_steps``.
    messages : list of dict
        Per step, the message counts of selectors that report them (decentralized), else empty.
    snapshot : Snapshot or None
        The planning step asked for by ``simulate(..., snapshot_at=t)``, else None.
    bearing_distances : (n_fused,) float array
        Camera-landmark distance of every bearing the estimator fused, in order (for scoring:
        from the true landmark; the sensor's camera centre).
    """

    scenario: PaperScenario
    truth: np.ndarray
    estimate: np.ndarray
    theta: np.ndarray
    psi: np.ndarray
    spectral: np.ndarray
    nees: np.ndarray
    selection_seconds: np.ndarray
    build_seconds: np.ndarray
    filter_seconds: np.ndarray
    candidates: np.ndarray
    selected: list = field(default_factory=list)
    pi: list = field(default_factory=list)
    planned_steps: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    planned: dict = field(default_factory=dict)
    messages: list = field(default_factory=list)
    snapshot: Snapshot | None = None
    bearing_distances: np.ndarray = field(default_factory=lambda: np.zeros(0))

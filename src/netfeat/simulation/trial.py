"""One whole trial of the case study (:func:`simulate`) and the problem a trial faces at a step
(:func:`problem_at`); the loop itself is :class:`~netfeat.simulation.loop.TrialLoop`.

:func:`snapshot` records one planning step for the run report's scene view;
:func:`first_step_candidates` counts the candidates of step 0 without running a filter."""

from __future__ import annotations

import time

import numpy as np

from ..problem import Problem
from ..scenarios.paper import PaperScenario
from ..selection.base import Selection
from .loop import TrialLoop
from .results import Snapshot, TrialResult

__all__ = ["simulate", "problem_at", "snapshot", "first_step_candidates"]


def simulate(sc: PaperScenario, planned_every: int = 0, snapshot_at: int | None = None) -> TrialResult:
    """Run one trial of the case study (see module docstring).

    BLAS runs on one thread throughout: every matrix of the loop is at most n x n with
    n = 3 N (M + 1) (630 at the paper's size), where OpenBLAS's threads gain little on an idle
    machine and lose 10x and more on a busy one (see :mod:`netfeat._linalg`); parallelism comes
    from running trials in separate processes.

    Parameters
    ----------
    sc : PaperScenario
        All parameters, including ``method``, ``beta`` and ``seed``.
    planned_every : int
        Also evaluate the three measures of the planned window ``H(Phi_t)`` every that many
        steps (0: never).  Costs a dense factorisation of ``n x n`` each time.
    snapshot_at : int or None
        Record the planning step ``snapshot_at`` in ``TrialResult.snapshot`` (:func:`snapshot`).

    Returns
    -------
    TrialResult
        Everything the trial recorded.
    """
    from .._linalg import blas_threads

    with blas_threads(1):
        return _simulate(sc, planned_every, snapshot_at)


def _simulate(sc: PaperScenario, planned_every: int, snapshot_at: int | None) -> TrialResult:
    from ..measures import all_measures

    loop = TrialLoop(sc)
    T, N = sc.steps, sc.robots
    truth = np.zeros((T + 1, N, 3))
    est = np.zeros((T + 1, N, 3))
    theta, psi, spec, nees = (np.zeros(T + 1) for _ in range(4))
    tsel, tbuild, tfilt = (np.zeros(T) for _ in range(3))
    cand = np.zeros(T, dtype=np.int64)
    chosen_all, pis, msgs = [], [], []
    planned_steps: list[int] = []
    planned: dict[str, list[float]] = {"logdet": [], "trace_inverse": [], "spectral": []}
    lam_min = float(np.linalg.eigvalsh(sc.process_noise)[0])  # lambda_min(I_N (x) Lambda)
    shot: Snapshot | None = None

    def record(k):
        mu, cov, H = loop.filter.estimate()
        e = (loop.x - mu).ravel()
        truth[k], est[k] = loop.x, mu
        theta[k] = float(np.linalg.norm(e))
        top = float(np.linalg.eigvalsh(cov)[-1])
        spec[k] = top
        psi[k] = top / lam_min
        nees[k] = float(e @ H @ e)

    record(0)
    for t in range(T):
        t0 = time.perf_counter()
        problem = loop.plan()
        t1 = time.perf_counter()
        sel, ids = loop.select(problem)
        if t == snapshot_at:
            shot = snapshot(sc, t, problem, sel)
        tsel[t] = sel.seconds if sel is not None else 0.0
        tbuild[t] = t1 - t0
        cand[t] = problem.m
        chosen_all.append(ids)
        if sel is not None and sel.scores is not None:
            pis.append(sel.scores / problem.n)
        if getattr(sel, "messages", None):
            msgs.append(sel.messages)
        if planned_every and t % planned_every == 0 and sel is not None:
            ms = all_measures(sel.information())
            planned_steps.append(t)
            for key in planned:
                planned[key].append(ms[key])
        t2 = time.perf_counter()
        loop.advance(ids)
        record(t + 1)
        tfilt[t] = time.perf_counter() - t2
    return TrialResult(
        scenario=sc, truth=truth, estimate=est, theta=theta, psi=psi, spectral=spec, nees=nees,
        selection_seconds=tsel, build_seconds=tbuild, filter_seconds=tfilt, candidates=cand,
        selected=chosen_all, pi=pis, planned_steps=np.array(planned_steps, dtype=np.int64),
        planned={k: np.array(v) for k, v in planned.items()}, messages=msgs, snapshot=shot,
        bearing_distances=np.array(loop.fused_distances, dtype=float),
    )


def problem_at(sc: PaperScenario, time_step: int) -> Problem:
    """The selection problem the planner faces at step ``time_step`` of a trial (with scene keys).

    The trial runs with ``sc.method`` up to ``time_step`` so that the estimate, and with it the
    planned window, is the one the loop would see.

    Parameters
    ----------
    sc : PaperScenario
        The trial's scenario.
    time_step : int
        The step ``t``, in ``[0, sc.steps)``.

    Returns
    -------
    Problem
        The planner's problem at ``t``, with the scene keys.
    """
    from .._linalg import blas_threads
    from ..errors import ConfigError

    if not 0 <= int(time_step) < sc.steps:
        raise ConfigError(f"The time step must be in [0, {sc.steps - 1}] (the scenario has {sc.steps} steps); got {time_step}.")
    with blas_threads(1):
        loop = TrialLoop(sc)
        loop.run_to(int(time_step))
        return loop.plan(validate=True)


def snapshot(sc: PaperScenario, time_step: int, problem: Problem, selection: Selection | None = None) -> Snapshot:
    """The :class:`~netfeat.simulation.results.Snapshot` of ``problem``, planned at ``time_step``.

    ``pi`` are its leverage scores ``r_f / n`` (eq. lever_score).  ``picks`` are the trial's own
    picks at that step when ``selection`` (what the trial's selector chose on ``problem``) is given;
    without it (a trial that is not part of the run), one leverage draw of ``min(sc.budget, m)``
    candidates with ``rng = 0`` stands in for them.  Empty when there are no candidates.
    """
    from ..scores import leverage_scores
    from .loop import selector_for

    if problem.m == 0:
        return Snapshot(int(time_step), problem, np.zeros(0), np.zeros(0, dtype=np.int64))
    if selection is not None and selection.scores is not None:
        pi = np.asarray(selection.scores) / problem.n
    else:
        pi = leverage_scores(problem).pi
    if selection is None:
        selection = selector_for(sc.replace(method="leverage")).select(problem, min(sc.budget, problem.m), rng=0)
    return Snapshot(int(time_step), problem, pi, np.asarray(selection.selected, dtype=np.int64))


def first_step_candidates(sc: PaperScenario) -> int:
    """Candidate features of a trial's first planning step, counted without running an estimator.

    At step 0 every estimator stands at its prior mean, the reference positions at ``tau = 0``:
    the window is planned from there (:func:`~netfeat.scenarios.paper.window_poses`), and its
    candidates are the landmarks that are triangulable from that window's visible bearings
    (:meth:`~netfeat.scenarios.scene.Scene.feature_terms`, what ``Scene.build_problem`` keeps).
    Neither the prior, nor the network, nor a filter is built (``planner = "camera"``: the loop's
    camera scene at step 0, from the landmarks the cameras see at the start).  Equals
    ``problem_at(sc, 0).m`` (tested).
    """
    from ..scenarios.paper import paper_landmarks, reference_positions, window_scene, window_visibility
    from ..scenarios.scene import DENSE_VISIBILITY_MAX

    mu0 = reference_positions(sc, [0])[0]
    if sc.planner_model == "camera":  # what the cameras see at the start, at their own points
        return len(TrialLoop(sc).camera_scene(mu0, sc.initial_std**2 * np.eye(3 * sc.robots)).feature_terms().features)
    landmarks = paper_landmarks(sc)
    # The window TrialLoop.plan builds at step 0: dense visibility where the loop uses it, else the scene's own.
    dense = len(landmarks) * (sc.horizon + 1) * sc.robots <= DENSE_VISIBILITY_MAX
    scene = window_scene(sc, 0, mu0, sc.initial_std**2 * np.eye(3 * sc.robots), landmarks,
                         visible=window_visibility(sc, 0, mu0, landmarks) if dense else None)
    return len(scene.feature_terms().features)

"""The case study of section VI: a receding-horizon simulation with a real estimator.

At each step ``t`` (:func:`simulate`):

1. plan the window ``[t : t+M]`` from the current estimate ``mu_t`` (anticipation): the first
   step at ``mu_t``, later ones at the reference that the control law steers to;
2. build ``H_bar`` (with ``Sigma_t`` the filter's covariance), the network term and ``H^f`` of
   every planned-visible, triangulable landmark, and select ``budget`` of them;
3. move the true robots, ``x_{t+1} = x_t + u_t + delta`` with ``u_t = x_ref_{t+1} - mu_t``
   (eq. control_input_ith_mu), so that estimation error feeds back into motion;
4. draw the relative measurements of every linked pair and the bearings of the selected
   landmarks seen at ``t+1`` from the linear models the planner used, and fuse them with the
   information filter (:class:`~netfeat.estimation.TeamFilter`); landmarks are unknown to it.

Samplers and tracks
-------------------
A landmark informs the motion between two steps only if it is tracked at both.  Drawing
Algorithm 1 afresh at every step re-selects different landmarks each time, so tracks last
one step.  With ``coherent_sampling`` (the default) the samplers draw their budget by an
exponential race with one Exp(1) key per landmark held for the whole run: at every step the
choice is distributed exactly as Algorithm 1's draw-until-``budget``-distinct (both are
successive sampling proportional to ``pi``), but a landmark stays selected while its
probability stays high.  ``coherent_sampling = false`` gives independent draws per step.

Random draws
------------
Every draw is keyed by what it is (common random numbers, :mod:`netfeat.experiments.draws`):
process noise by (seed, step, robot), link noise by (seed, step, i, j), bearing noise by (seed,
step, robot, landmark), selection draws by (seed, step).  Two methods on one seed then differ
only by what they select.

The planner's geometry (bearings, visibility, link weights at ``t+1``) is evaluated at the
planned positions, and measurements are drawn from exactly that linear model, so the filter is
exactly consistent (its NEES follows a chi-square law; tested).
"""

from __future__ import annotations

import time

import numpy as np

from .draws import bearing_noise, keyed_rng, link_noise, process_noise, selection_rng
from .world import make_estimator, nonlinear_bearings
from ..models.network import exponential_weights
from ..models.vision import camera_centres, observation_jacobians
from ..problem import Problem
from ..scenarios.paper import (PaperScenario, paper_landmarks, reference_positions, stream, window_scene,
                               window_visibility)
from ..scenarios.scene import DENSE_VISIBILITY_MAX
from ..selection import SELECTORS, get_selector, select_accepts, selector_options
from .results import TrialResult

__all__ = ["TrialResult", "TrialLoop", "simulate", "selector_for", "problem_at", "time_one_step", "MIN_WEIGHT"]

#: Links weaker than this (relative to alpha) carry no measurement: their noise standard
#: deviation would exceed 1e6 times that of a unit link, so they add nothing but rounding.
MIN_WEIGHT = 1e-12


def selector_for(sc: PaperScenario):
    """The selector object of a scenario's ``method`` (greedy ones use ``greedy_measure``).

    ``greedy`` with the log det measure runs as lazy greedy when ``sc.lazy_greedy``: the same
    picks (submodularity; tested), far fewer evaluations.
    """
    options = selector_options(SELECTORS[sc.method])
    if "hops" in options:
        return get_selector(sc.method, hops=sc.hops)
    if sc.method == "greedy" and sc.lazy_greedy and sc.greedy_measure == "logdet":
        return get_selector("lazy-greedy", measure="logdet")
    takes_measure = "measure" in selector_options(SELECTORS[sc.method])
    return get_selector(sc.method, **({"measure": sc.greedy_measure} if takes_measure else {}))


class TrialLoop:
    """State of one running trial of section VI's receding-horizon loop: ``plan()``, ``select()`` and
    ``advance()`` make one time step, ``run_to(t)`` runs steps up to a time (:func:`simulate` runs it to
    the end; the benchmarks and the nonlinear checks drive it step by step)."""

    def __init__(self, sc: PaperScenario):
        self.sc = sc
        self.N = sc.robots
        self.landmarks = paper_landmarks(sc)
        # Process, link, bearing and selection draws are keyed by their meaning (common random numbers,
        # netfeat.experiments.draws); delta = sqrt_Q z with sqrt_Q sqrt_Q^T = Lambda.
        w, V = np.linalg.eigh(sc.process_noise)
        self.sqrt_process = V * np.sqrt(np.clip(w, 0.0, None))
        self.selector = selector_for(sc)
        # One Exp(1) key per landmark for the samplers' coherent exponential race (see select()).
        self.keys = stream(sc.seed, "selection").exponential(size=len(self.landmarks)) if sc.coherent_sampling else None
        S0 = sc.initial_std**2 * np.eye(3 * self.N)
        mu0 = reference_positions(sc, [0])[0]
        self.x = mu0 + stream(sc.seed, "initial").normal(0.0, sc.initial_std, size=mu0.shape)
        self.filter = make_estimator(sc, mu0, S0)  # TeamFilter, or TeamISAM2 (sc.estimator)
        self.Q = np.kron(np.eye(self.N), sc.process_noise)
        self.t = 0
        self._last_visibility: tuple[int, np.ndarray] | None = None  # (t, visibility) of the last plan

    def plan(self, validate: bool = False) -> Problem:
        mu, cov, _ = self.filter.estimate()
        self.scene = window_scene(self.sc, self.t, mu, cov, self.landmarks, visible=self._visibility(mu))
        self.mu = mu
        return self.scene.build_problem(validate=validate)

    def _visibility(self, mu: np.ndarray) -> np.ndarray | None:
        """The window's visibility, shifted from the last window's when that was the one before.

        None (the scene computes its own) for scenes too large for a dense visibility.
        """
        sc = self.sc
        if len(self.landmarks) * (sc.horizon + 1) * sc.robots > DENSE_VISIBILITY_MAX:
            return None
        last = self._last_visibility
        previous = last[1] if last is not None and last[0] == self.t - 1 else None
        vis = window_visibility(sc, self.t, mu, self.landmarks, previous)
        self._last_visibility = (self.t, vis)
        return vis

    def run_to(self, t: int) -> None:
        """Plan, select and advance until the loop stands at step ``t``."""
        while self.t < t:
            _, ids = self.select(self.plan())
            self.advance(ids)

    def select(self, problem: Problem):
        if problem.m == 0:
            return None, np.zeros(0, dtype=np.int64)
        k = min(self.sc.budget, problem.m)
        ids = problem.features.ids
        assert ids is not None  # FeatureSet always sets ids
        # A selector that holds its random draws for the run (decentralized: each robot's rounding draw)
        # gets the trial seed, so that its choice changes only when the scores do; the others get the
        # step's keyed generator (draws.selection_rng).
        rng = self.sc.seed if getattr(self.selector, "holds_draws_for_run", False) else selection_rng(self.sc.seed, self.t)
        if self.keys is not None and select_accepts(self.selector, "keys"):
            sel = self.selector.select(problem, k, rng=rng, keys=self.keys[ids])
        else:
            sel = self.selector.select(problem, k, rng=rng)
        return sel, ids[sel.selected]

    def advance(self, chosen_ids: np.ndarray) -> None:
        sc, N, scene, f = self.sc, self.N, self.scene, self.filter
        f.marginalize_landmarks(chosen_ids)
        ref_next = reference_positions(sc, [self.t + 1])[0]
        u = ref_next - self.mu
        self.x = self.x + u + process_noise(sc.seed, self.t, self.sqrt_process, N)
        f.predict(u, self.Q)
        # Relative measurements at t+1, weights at the planned positions (P = (W (x) I_3)^-1).
        W = exponential_weights(scene.positions[1], sc.alpha, sc.beta, comm_range=sc.comm_range)
        z_link = link_noise(sc.seed, self.t, N)
        meas = {}
        for i in range(N):
            for j in range(i + 1, N):
                if W[i, j] > MIN_WEIGHT * max(sc.alpha, np.finfo(float).tiny):
                    meas[(i, j)] = self.x[i] - self.x[j] + W[i, j] ** -0.5 * z_link[i, j]
        f.update_relative(W, meas)
        if sc.world == "nonlinear":  # unit bearings from the true positions (experiments.world)
            obs = self._nonlinear_bearings(chosen_ids)
            f.update_unit_bearings(obs, sc.sigma_angle, {l: self.landmarks[l] for l in chosen_ids}, scene.camera_offset)
        # Bearings of the selected landmarks seen at t+1, with J = U R^T at the planned pose.
        elif len(chosen_ids):
            R = scene.camera_rotation[1]
            c = camera_centres(scene.positions[1:2], scene.camera_rotation[1:2], scene.camera_offset)[0]
            assert scene.visible is not None  # a case-study window is far below DENSE_VISIBILITY_MAX
            for l in chosen_ids:
                seen = np.flatnonzero(scene.visible[l, 1])
                if not len(seen):
                    continue
                d = self.landmarks[l] - c[seen]
                b = d / np.linalg.norm(d, axis=1, keepdims=True)
                J = observation_jacobians(b, R[seen])
                z_bearing = bearing_noise(sc.seed, self.t, int(l), N)
                for r, Ji in zip(seen, J):  # r: a robot that sees l
                    z = Ji @ (self.x[r] - self.landmarks[l]) + sc.sigma_vision * z_bearing[r]
                    f.update_bearing(int(r), int(l), Ji, z, sc.sigma_vision)
        f.commit()
        self.t += 1

    def _nonlinear_bearings(self, chosen_ids: np.ndarray) -> list:
        """Unit bearings of the chosen landmarks from the true positions, each (robot, landmark) pair's
        noise from its own keyed generator (landmark-major order, as :func:`nonlinear_bearings`)."""
        sc, scene = self.sc, self.scene
        rot, off = scene.camera_rotation[1], scene.camera_offset
        out = []
        for l in np.asarray(chosen_ids, dtype=np.int64).tolist():
            for r in range(self.N):
                rng = keyed_rng(sc.seed, "nonlinear_bearing", self.t, r, l)
                for _, _, Rr, m in nonlinear_bearings(sc, self.x[r:r + 1], rot[r:r + 1], off[r:r + 1],
                                                      self.landmarks, [l], rng):
                    out.append((r, l, Rr, m))
        return out


def simulate(sc: PaperScenario, planned_every: int = 0) -> TrialResult:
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
    """
    from .._linalg import blas_threads

    with blas_threads(1):
        return _simulate(sc, planned_every)


def _simulate(sc: PaperScenario, planned_every: int) -> TrialResult:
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
        planned={k: np.array(v) for k, v in planned.items()}, messages=msgs,
    )


def problem_at(sc: PaperScenario, time_step: int) -> Problem:
    """The selection problem the planner faces at step ``time_step`` of a trial (with scene keys).

    The trial runs with ``sc.method`` up to ``time_step`` so that the estimate, and with it the
    planned window, is the one the loop would see.
    """
    from ..errors import ConfigError

    from .._linalg import blas_threads

    if not 0 <= int(time_step) < sc.steps:
        raise ConfigError(f"The time step must be in [0, {sc.steps - 1}] (the scenario has {sc.steps} steps); got {time_step}.")
    with blas_threads(1):
        loop = TrialLoop(sc)
        loop.run_to(int(time_step))
        return loop.plan(validate=True)


def time_one_step(method: str = "leverage", seed: int = 0, repeats: int = 5, warm_steps: int = 20,
                  **scenario) -> dict[str, float]:
    """Median seconds of one whole loop step (build + select + filter) at the paper size.

    Runs ``warm_steps`` steps first so the filter tracks landmarks as in a real run.
    Returns ``{"build", "select", "filter", "total"}`` medians over ``repeats`` further steps.
    """
    from .._linalg import blas_threads

    sc = PaperScenario(method=method, seed=seed, **scenario)
    with blas_threads(1):
        return _time_steps(sc, repeats, warm_steps)


def _time_steps(sc: PaperScenario, repeats: int, warm_steps: int) -> dict[str, float]:
    loop = TrialLoop(sc)
    loop.run_to(warm_steps)
    rows = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        problem = loop.plan()
        t1 = time.perf_counter()
        _, ids = loop.select(problem)
        t2 = time.perf_counter()
        loop.advance(ids)
        loop.filter.estimate()
        t3 = time.perf_counter()
        rows.append((t1 - t0, t2 - t1, t3 - t2, t3 - t0))
    med = np.median(np.array(rows), axis=0)
    return {"build": float(med[0]), "select": float(med[1]), "filter": float(med[2]), "total": float(med[3])}

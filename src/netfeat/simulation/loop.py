"""The case study of section VI: a receding-horizon simulation with a real estimator.

At each step ``t`` (:class:`TrialLoop`; :func:`~netfeat.simulation.trial.simulate` runs a whole trial):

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
Every draw is keyed by what it is (common random numbers, :mod:`netfeat.simulation.draws`):
process noise by (seed, step, robot), link noise by (seed, step, i, j), bearing noise by (seed,
step, robot, landmark), selection draws by (seed, step).  Two methods on one seed then differ
only by what they select.

The planner's geometry (bearings, visibility, link weights at ``t+1``) is evaluated at the
planned positions, and measurements are drawn from exactly that linear model, so the filter is
exactly consistent (its NEES follows a chi-square law; tested).
"""

from __future__ import annotations

import numpy as np

from ..estimation import Estimator
from ..models.network import exponential_weights
from ..models.vision import camera_centres, observation_jacobians, visibility
from ..problem import Problem
from ..scenarios.camera_window import camera_window_scene
from ..scenarios.paper import (
    PaperScenario,
    camera_rotations,
    paper_landmarks,
    reference_positions,
    stream,
    window_scene,
    window_visibility,
)
from ..scenarios.scene import DENSE_VISIBILITY_MAX
from ..selection import SELECTORS, get_selector, select_accepts, selector_options
from .draws import bearing_noise, keyed_rng, link_noise, process_noise, selection_rng
from .world import estimator_for, nonlinear_bearings

__all__ = ["TrialLoop", "selector_for", "MIN_WEIGHT"]

#: Links weaker than this (relative to alpha) carry no measurement: their noise standard
#: deviation would exceed 1e6 times that of a unit link, so they add nothing but rounding.
MIN_WEIGHT = 1e-12


def selector_for(sc: PaperScenario):
    """The selector object of a scenario's ``method`` with its options (:attr:`~netfeat.scenarios.paper.PaperScenario.selector_settings`:
    ``selector_options``, ``greedy_measure``, ``hops``).

    ``greedy`` with the log det measure runs as lazy greedy when ``sc.lazy_greedy``: the same
    picks (submodularity; tested), far fewer evaluations.

    Parameters
    ----------
    sc : PaperScenario
        The scenario.

    Returns
    -------
    Selector
        The selector the loop calls at every step.
    """
    options = sc.selector_settings
    lazy = SELECTORS["lazy-greedy"]
    if (sc.method == "greedy" and sc.lazy_greedy and options.get("measure") == "logdet"
            and set(options) <= selector_options(lazy)):
        return get_selector("lazy-greedy", **options)
    return get_selector(sc.method, **options)


class TrialLoop:
    """State of one running trial of section VI's receding-horizon loop: ``plan()``, ``select()`` and
    ``advance()`` make one time step, ``run_to(t)`` runs steps up to a time (:func:`~netfeat.simulation.trial.simulate` runs it to
    the end; the benchmarks and the nonlinear checks drive it step by step).

    Parameters
    ----------
    sc : PaperScenario
        The trial's scenario (method, seed and every parameter).
    """

    def __init__(self, sc: PaperScenario):
        self.sc = sc
        self.N = sc.robots
        self.landmarks = paper_landmarks(sc)
        # Process, link, bearing and selection draws are keyed by their meaning (common random numbers,
        # netfeat.simulation.draws); delta = sqrt_Q z with sqrt_Q sqrt_Q^T = Lambda.
        w, V = np.linalg.eigh(sc.process_noise)
        self.sqrt_process = V * np.sqrt(np.clip(w, 0.0, None))
        self.selector = selector_for(sc)
        # One Exp(1) key per landmark for the samplers' coherent exponential race (see select()).
        self.keys = stream(sc.seed, "selection").exponential(size=len(self.landmarks)) if sc.coherent_sampling else None
        S0 = sc.initial_std**2 * np.eye(3 * self.N)
        mu0 = reference_positions(sc, [0])[0]
        self.x = mu0 + stream(sc.seed, "initial").normal(0.0, sc.initial_std, size=mu0.shape)
        self.filter: Estimator = estimator_for(sc, mu0, S0)  # TeamFilter, or TeamISAM2 (sc.estimator)
        self.Q = np.kron(np.eye(self.N), sc.process_noise)
        self.t = 0
        self._last_visibility: tuple[int, np.ndarray] | None = None  # (t, visibility) of the last plan
        # The robots' map: what they know of each landmark (never the truth, self.landmarks, which only
        # the sensor methods _detections, _nonlinear_bearings and _linear_bearings read).
        L = len(self.landmarks)
        self.known = np.zeros(L, dtype=bool)
        self.map_points = np.zeros((L, 3))
        self.camera = sc.planner_model == "camera"
        self.fused_distances: list[float] = []  # camera-landmark distance of every fused bearing (for scoring)

    def plan(self, validate: bool = False) -> Problem:
        """Plan the window ``[t : t+M]`` from the estimator's current marginal: this step's selection problem.

        The paper's planner (``planner = "paper"``) builds the window at the landmarks' map positions;
        the camera planner (``planner = "camera"``) at the landmarks as the robots know them
        (:meth:`camera_scene`).  Sets ``mu`` and ``scene`` for :meth:`advance`.

        Parameters
        ----------
        validate : bool, optional
            Check the problem's inputs (``Scene.build_problem``).

        Returns
        -------
        Problem
            The window's prior and one candidate per planned-visible landmark.
        """
        mu, cov, _ = self.filter.estimate()
        self.mu = mu
        if self.camera:
            self.scene = self.camera_scene(mu, cov)
        else:  # the paper's model, at the landmarks' map (true) positions
            self.scene = window_scene(self.sc, self.t, mu, cov, self.landmarks, visible=self._visibility(mu))
        return self.scene.build_problem(validate=validate)

    def camera_scene(self, mu: np.ndarray, cov: np.ndarray):
        """The window as the camera planner sees it (``planner = "camera"``), planned from ``mu`` (N, 3)
        with covariance ``cov`` (3N, 3N): the landmarks the robots know (seen by a camera now or
        before), at their own points (the estimator's, or a first bearing at the prior depth), each
        tracked one with the estimator's information about it (``landmark_estimates``; a new one or an
        estimator without that method: a flat prior).  Records this step's first detections.

        Parameters
        ----------
        mu : (N, 3) float array
            The team's estimated positions.
        cov : (3N, 3N) float array
            Their covariance.

        Returns
        -------
        Scene
            The window's scene (``scenarios.camera_window.camera_window_scene``).
        """
        sc = self.sc
        rot = camera_rotations(sc, [self.t])[0]
        for r, l, b in self._detections():  # a landmark seen for the first time: its bearing at the prior depth
            if not self.known[l]:
                self.known[l] = True
                self.map_points[l] = mu[r] + sc.prior_depth * (rot[r] @ b)
        info = np.zeros((len(self.landmarks), 3, 3))
        estimates = getattr(self.filter, "landmark_estimates", None)
        if estimates is not None:
            for l, (point, lam) in estimates(sc.sigma_angle).items():
                if point is not None:
                    self.map_points[l] = point
                    self.known[l] = True
                info[l] = lam
        return camera_window_scene(sc, self.t, mu, cov, self.known, self.map_points, info, step0=self.step0)

    #: ``planner = "camera"``: keep the window's observations at ``k = 0`` in ``H^f`` (see
    #: :class:`~netfeat.scenarios.camera_window.CameraScene`; docs/nonlinear.md has the measurement).
    step0 = False

    def _detections(self) -> list[tuple[int, int, np.ndarray]]:
        """Sensor: ``(robot, landmark, unit bearing (camera frame))`` of every landmark each camera sees now
        (at the true positions; bearing noise ``sigma_angle`` in the nonlinear world, ``sigma_vision / d``
        in the linear one, keyed by (seed, step, robot, landmark))."""
        from ..estimation.measurements import bearing, perturb_bearing

        sc, x = self.sc, self.x
        rot = camera_rotations(sc, [self.t])[0]
        off = np.zeros((self.N, 3))
        vis = visibility(x[None], rot[None], off, self.landmarks, sc.fov_deg, sc.max_range)[:, 0]  # (L, N)
        out = []
        for l, r in zip(*np.nonzero(vis & ~self.known[:, None])):
            u, d = bearing(x[r], rot[r], self.landmarks[l])
            sigma = sc.sigma_angle if sc.world == "nonlinear" else sc.sigma_vision / d
            out.append((int(r), int(l), perturb_bearing(u, sigma, keyed_rng(sc.seed, "detection", self.t, int(r), int(l)))))
        return out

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
        """Plan, select and advance until the loop stands at step ``t``.

        Parameters
        ----------
        t : int
            The step to stop at (nothing is done when the loop is there already).
        """
        while self.t < t:
            _, ids = self.select(self.plan())
            self.advance(ids)

    def select(self, problem: Problem):
        """Choose at most ``budget`` of the step's candidates with the trial's selector.

        A selector that holds its random draws for the run gets the trial seed; the others get the
        step's keyed generator (``draws.selection_rng``).  A selector that
        takes ``keys`` races on the samplers' coherent Exp(1) keys of the candidates' landmarks.

        Parameters
        ----------
        problem : Problem
            The step's problem (:meth:`plan`).

        Returns
        -------
        selection : Selection or None
            The selector's result; None when the problem has no candidate.
        ids : (k,) int array
            The landmark ids of the chosen candidates, in pick order.
        """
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
        """Move the team one step and fuse what it measures: the loop then stands at ``t + 1``.

        Marginalises the landmarks not chosen, moves the true robots by ``u = x_ref(t+1) - mu`` plus
        process noise and predicts, fuses the relative measurements of every link (weights at the
        planned positions), then the bearings of the chosen landmarks seen at ``t + 1`` (unit
        bearings in the nonlinear world, linear bearings otherwise), and commits the step.

        Parameters
        ----------
        chosen_ids : (k,) int array
            The landmark ids chosen at this step (:meth:`select`).
        """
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
        if sc.world == "nonlinear":  # unit bearings from the true positions (simulation.world)
            obs = self._nonlinear_bearings(chosen_ids)
            self.fused_distances += [float(np.linalg.norm(self.landmarks[l] - self.x[r] - R @ scene.camera_offset[r]))
                                     for r, l, R, _ in obs]
            f.update_unit_bearings(obs, sc.sigma_angle, self._map_points_of(obs, u), scene.camera_offset)
        else:  # bearings of the selected landmarks seen at t+1, with J = U R^T at the planned pose
            c1 = camera_centres(scene.positions[1:2], scene.camera_rotation[1:2], scene.camera_offset)[0]
            for r, l, Ji, z in self._linear_bearings(chosen_ids):
                self.fused_distances.append(float(np.linalg.norm(self.landmarks[l] - c1[r])))
                f.update_bearing(r, l, Ji, z, sc.sigma_vision)
        f.commit()
        self.t += 1

    def _map_points_of(self, observations: list, u: np.ndarray) -> dict[int, np.ndarray]:
        """The robots' point of each observed landmark for the estimator (never the truth): the map's, or,
        for a landmark first seen now, its bearing from the predicted camera ``mu + u`` at the prior depth."""
        pred = self.mu + u  # the predicted mean mu_{t+1|t}
        for r, l, R, m in observations:
            if not self.known[l]:
                self.known[l] = True
                self.map_points[l] = pred[r] + self.sc.prior_depth * (R @ m)
        return {int(l): self.map_points[l] for _, l, _, _ in observations}

    def _linear_bearings(self, chosen_ids: np.ndarray) -> list:
        """Sensor (linear world): ``(robot, landmark, J, z)`` of the selected landmarks seen at t+1, with
        ``J = U R^T`` at the planned pose and the true landmark (the paper's linear model)."""
        sc, scene, N = self.sc, self.scene, self.N
        if not len(chosen_ids):
            return []
        R = scene.camera_rotation[1]
        c = camera_centres(scene.positions[1:2], scene.camera_rotation[1:2], scene.camera_offset)[0]
        if self.camera:  # the planner's visibility is at its own points: the sensor's is at the true ones
            vis1 = visibility(scene.positions[1:2], scene.camera_rotation[1:2], scene.camera_offset,
                              self.landmarks[chosen_ids], sc.fov_deg, sc.max_range)[:, 0]
        else:
            assert scene.visible is not None  # a case-study window is far below DENSE_VISIBILITY_MAX
            vis1 = scene.visible[chosen_ids, 1]
        out = []
        for row, l in enumerate(chosen_ids):
            seen = np.flatnonzero(vis1[row])
            if not len(seen):
                continue
            d = self.landmarks[l] - c[seen]
            b = d / np.linalg.norm(d, axis=1, keepdims=True)
            J = observation_jacobians(b, R[seen])
            z_bearing = bearing_noise(sc.seed, self.t, int(l), N)
            for r, Ji in zip(seen, J):  # r: a robot that sees l
                out.append((int(r), int(l), Ji, Ji @ (self.x[r] - self.landmarks[l]) + sc.sigma_vision * z_bearing[r]))
        return out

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

"""Anticipatory feature selection on a real stereo stream, closed loop with a real estimator.

At each frame ``t`` (:func:`run_stream`):

1. **predict** the poses of frames ``t..t+M`` from the estimate only, by constant velocity: the
   last estimated motion ``D = T_{t-2}^-1 T_{t-1}`` repeated, ``T_{t+j} = T_{t-1} D^{j+1}``
   (zero motion at frame 1; frame 0 is the origin);
2. **estimate** every candidate landmark (those observed at ``t``) from its observations so far,
   each one's own stereo point placed with the estimated pose of its frame (the predicted pose
   at ``t``), fused by information (:func:`~netfeat.models.stereo.triangulate`);
3. **predict visibility** in frames ``t+1..t+M`` by projecting that estimate into the predicted
   poses (image bounds: the calibration's image size, :func:`image_size`; depth range up to :func:`max_depth`); it is seen at
   ``t`` by definition;
4. **select** ``k`` of the landmarks with a non-zero ``H^f`` on the horizon's 6-DoF poses
   (:func:`~netfeat.models.stereo.stereo_information`) against the prior of the motion model
   (:func:`motion_prior`): the frame is a :class:`~netfeat.problem.Problem` like any other, and
   any selector of :data:`netfeat.selection.SELECTORS` chooses on it with its options
   (``leverage``: Algorithm 1, ``lazy-greedy``: log det, ``stochastic-greedy``, ``uniform``, ...).
   A selector that takes ``keys`` (the samplers) draws by the exponential race with one Exp(1)
   key per landmark held for the run, as the case study does, so picks stay coherent over frames
   while their probability stays high; the others get a generator keyed by (seed, frame).  Both
   are keyed by the seed only, so the methods of one seed share them (common random numbers);
5. the **estimator** (:class:`~netfeat.estimation.stereo.StereoISAM2`) receives the
   real observations of the selected landmarks only: at ``t``, and those of their tracks before
   ``t`` that it does not hold yet (a tracker keeps them; the planner counted them as the point's
   prior information ``P_f``); ``all`` keeps every observation.

The ground truth is used nowhere in this loop; it only scores the result.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..errors import EstimatorError
from ..estimation.stereo import MOTION_SIGMAS
from ..estimation.stream import make_stream_estimator
from ..models.geometry import skew
from ..models.stereo import POSE_DIM, stereo_blocks, stereo_factors, stereo_jacobians, stereo_visible, triangulate
from ..problem import Problem
from ..selection import SELECTORS, Selector, get_selector, select_accepts

__all__ = ["METHODS", "DEFAULT_METHODS", "REFERENCE_METHODS", "floor_drop", "image_size", "MIN_DEPTH", "MIN_DISPARITY", "StreamRun", "StreamPlanner",
           "run_stream", "stream_estimator", "motion_prior", "max_depth", "selection_keys", "frame_rng", "usable", "choose", "stream_selector"]

#: The references without selection: ``all`` keeps every observation; ``floor`` every observation but one
#: random one a frame (keyed by seed and frame): its spread over seeds is the seed-to-seed floor of ``all``.
REFERENCE_METHODS = ("all", "floor")
#: Methods of the stream: every registry selector, and the references.
METHODS = (*SELECTORS, *REFERENCE_METHODS)
#: The methods a study runs when none are given.
DEFAULT_METHODS = ("leverage", "lazy-greedy", "uniform", "all")
#: Nearest predicted depth counted as visible (metres); the stream's nearest point is 4.1 m away.
MIN_DEPTH = 1.0
#: Observations with a smaller disparity (pixels) are left out of the stream, for selection and
#: estimation alike: at 2 px (193 m here) one pixel of noise moves the point by half its depth,
#: and below it the estimate of such a point can cross infinity to behind the camera, where the
#: stereo factor has no Jacobian (iSAM2 then fails).  This drops 401 (0.8%) of the shipped observations.
MIN_DISPARITY = 2.0


def max_depth(calibration) -> float:
    """Farthest visible depth, where the disparity ``fx b / Z`` falls to :data:`MIN_DISPARITY` (193 m here)."""
    return calibration.fx * calibration.baseline / MIN_DISPARITY


def image_size(calibration, observations) -> tuple[float, float]:
    """``(width, height)`` of the images: the calibration's, else the smallest whole-pixel image holding
    every observation (``floor(max uL) + 1`` by ``floor(max v) + 1``)."""
    if calibration.image_size is not None:
        return calibration.image_size
    uv = observations.uv
    return float(np.floor(uv[:, 0].max()) + 1), float(np.floor(uv[:, 2].max()) + 1)


def usable(observations):
    """The observations with disparity ``uL - uR >= MIN_DISPARITY`` (a new StereoObservations)."""
    from ..datasets import StereoObservations

    ok = observations.uv[:, 0] - observations.uv[:, 1] >= MIN_DISPARITY
    o = observations
    return StereoObservations(o.frame[ok], o.landmark[ok], o.uv[ok], o.point[ok])


def selection_keys(seed: int, size: int) -> np.ndarray:
    """One Exp(1) key per landmark id for the samplers' exponential race, keyed by the seed only."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), 0x57E2E0])).exponential(size=size)


def frame_rng(seed: int, frame: int) -> np.random.Generator:
    """The selector's generator at a frame, keyed by (seed, frame) only: methods of one seed share it."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), 0x57E2E0, 1, int(frame)]))


def _adjoint(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """GTSAM's ``Pose3`` adjoint for ``[omega, nu]``: ``[[R, 0], [skew(t) R, R]]``."""
    A = np.zeros((6, 6))
    A[:3, :3] = A[3:, 3:] = R
    A[3:, :3] = skew(t) @ R
    return A


def motion_prior(K: int, motion: tuple[np.ndarray, np.ndarray], sigmas: np.ndarray = MOTION_SIGMAS) -> np.ndarray:
    """``H_tilde`` of the horizon's ``K`` poses from the constant-velocity model alone, (6K, 6K).

    The pose at ``t`` is predicted from the estimate at ``t-1``, taken as known, with noise
    ``diag(sigmas^2)``; each later step adds the residual ``xi_{k+1} - Ad(D^-1) xi_k`` of the
    relative pose ``T_k^-1 T_{k+1} = D`` (right perturbations) with the same noise.
    """
    Qi = np.diag(1.0 / np.asarray(sigmas, float) ** 2)
    R, t = motion
    J = np.hstack([-_adjoint(R.T, -R.T @ t), np.eye(6)])  # d(residual) / d(xi_k, xi_{k+1})
    step = J.T @ Qi @ J
    H = np.zeros((POSE_DIM * K, POSE_DIM * K))
    H[:6, :6] = Qi
    for k in range(K - 1):
        H[6 * k:6 * k + 12, 6 * k:6 * k + 12] += step
    return H


def _per_frame(R: np.ndarray, t: np.ndarray, gap: int) -> tuple[np.ndarray, np.ndarray]:
    """The constant motion ``D`` a frame whose ``gap``-fold composition is ``(R, t)``: ``D^gap = (R, t)``.

    ``D``'s rotation is ``exp(log(R) / gap)``; its translation ``d`` solves ``sum_{j<gap} R_D^j d = t``.
    """
    from scipy.spatial.transform import Rotation

    RD = Rotation.from_rotvec(Rotation.from_matrix(R).as_rotvec() / gap).as_matrix()
    M = sum(np.linalg.matrix_power(RD, j) for j in range(gap))
    return RD, np.linalg.solve(M, t)


def _predict(R_est, t_est, t: int, K: int, previous: tuple[int, int] | None = None):
    """Constant-velocity poses of frames ``t..t+K-1``, the motion ``D`` a frame, and the motion from the last
    estimated frame to ``t``: ``(R (K,3,3), t (K,3), D, D^(t-b))``.

    ``previous = (a, b)``: the last two estimated frames, ``a < b < t`` (default ``(t - 2, t - 1)``; ``a < 0``
    when only ``b`` was estimated: zero motion; ``b < 0`` at the first frame, the origin).  Frames between
    them were skipped (no observation).
    """
    a, b = previous if previous is not None else (t - 2, t - 1)
    if t == 0 or b < 0:
        D = (np.eye(3), np.zeros(3))
        return np.stack([np.eye(3)] * K), np.zeros((K, 3)), D, D
    if a < 0:
        D = (np.eye(3), np.zeros(3))
    else:
        R0, t0, R1, t1 = R_est[a], t_est[a], R_est[b], t_est[b]
        D = (R0.T @ R1, R0.T @ (t1 - t0))
        if b - a > 1:
            D = _per_frame(D[0], D[1], b - a)
    R, tr = np.empty((K, 3, 3)), np.empty((K, 3))
    Rc, tc = R_est[b], t_est[b]
    for _ in range(t - b - 1):  # the skipped frames before t
        tc = tc + Rc @ D[1]
        Rc = Rc @ D[0]
    for k in range(K):
        tc = tc + Rc @ D[1]
        Rc = Rc @ D[0]
        R[k], tr[k] = Rc, tc
    Rb, tb = R_est[b], t_est[b]
    step = D if t - b == 1 else (Rb.T @ R[0], Rb.T @ (tr[0] - tb))
    return R, tr, D, step


class StreamPlanner:
    """Index of a stream's observations and the per-frame selection problem (steps 1-4).

    Parameters
    ----------
    stream : StereoStream
        The stream.
    horizon : int
        Frames planned ahead.
    sigma : float
        Pixel noise of the planner's model.
    """

    def __init__(self, stream, horizon: int = 10, sigma: float = 1.0):
        o = self.obs = usable(stream.observations)
        self.stream, self.M, self.sigma = stream, int(horizon), float(sigma)
        self.cal = stream.calibration
        self.depth = (MIN_DEPTH, max_depth(self.cal))
        self.image_size = image_size(self.cal, stream.observations)
        self.frame_ptr = np.searchsorted(o.frame, np.arange(stream.frames + 1))
        self.by_lm = np.lexsort((o.frame, o.landmark))  # observation rows by (landmark, frame)
        lm_sorted = o.landmark[self.by_lm]
        ids = np.arange(int(o.landmark.max()) + 2)
        self.lm_ptr = np.searchsorted(lm_sorted, ids)

    def unsent(self, chosen: np.ndarray, t: int, given: np.ndarray) -> np.ndarray:
        """Rows of every observation of the ``chosen`` landmarks up to frame ``t`` not yet ``given``.

        A landmark chosen at ``t`` hands the estimator its observation at ``t`` and those of its
        track before ``t`` that it does not hold yet (the planner counted them as ``P_f``).

        Parameters
        ----------
        chosen : (k,) int array
            Landmark ids chosen at frame ``t``.
        t : int
            The frame.
        given : (n_obs,) bool array
            Which observation rows the estimator holds already.

        Returns
        -------
        (r,) int array
            Observation rows (of the usable observations), increasing.
        """
        chosen = np.asarray(chosen, dtype=np.int64)
        start, stop = self.lm_ptr[chosen], self.lm_ptr[chosen + 1]
        n = stop - start
        rows = self.by_lm[np.repeat(start - np.cumsum(n) + n, n) + np.arange(n.sum())]
        rows = rows[(self.obs.frame[rows] <= t) & ~given[rows]]
        return np.sort(rows)

    def rows(self, t: int) -> slice:
        """Observation rows of frame ``t`` (sorted by landmark).

        Parameters
        ----------
        t : int
            The frame.

        Returns
        -------
        slice
            Its rows of the usable observations (empty for a frame without any).
        """
        return slice(self.frame_ptr[t], self.frame_ptr[t + 1])

    def frames(self) -> np.ndarray:
        """The frames with (usable) observations, increasing: the frames a run plans and estimates; the others are skipped.

        Returns
        -------
        (F,) int array
            Frame indices.
        """
        return np.flatnonzero(np.diff(self.frame_ptr) > 0)

    def plan(self, t: int, R_est: np.ndarray | _PoseColumn, t_est: np.ndarray | _PoseColumn,
             previous: tuple[int, int] | None = None):
        """``(factors, candidate ids, prior (6K, 6K), predicted poses, motion to t)`` of frame ``t``.

        ``R_est, t_est`` hold the estimated poses of frames ``0..t-1`` (later rows are ignored): arrays,
        or the live view of an estimator :func:`run_stream` passes; ``previous`` the last two estimated
        frames (see :func:`_predict`).
        The factors' ``kept`` are positions in the candidate ids: the candidates with a non-zero
        ``H^f`` (:func:`~netfeat.models.stereo.stereo_factors`).

        Parameters
        ----------
        t : int
            The frame to plan.
        R_est, t_est : (>= t, 3, 3), (>= t, 3) float arrays, or the estimator's live view
            The estimated camera rotations and positions of frames ``0..t-1``.
        previous : (int, int), optional
            ``(a, b)``, the last two estimated frames (``a < b < t``); default ``(t - 2, t - 1)``.

        Returns
        -------
        factors : StereoFactors
            The candidates' observation factors over the horizon's ``K = M + 1`` poses.
        candidates : (c,) int array
            The landmark ids seen at frame ``t``.
        prior : (6K, 6K) float array
            ``H_tilde`` of the constant-velocity motion model (:func:`motion_prior`).
        predicted : ((K, 3, 3) float array, (K, 3) float array)
            The horizon's predicted camera rotations and positions.
        motion : ((3, 3) float array, (3,) float array)
            The predicted relative motion from the last estimated frame to ``t``.
        """
        o, K = self.obs, self.M + 1
        Rp, tp, D, step = _predict(R_est, t_est, t, K, previous)
        cand = o.landmark[self.rows(t)]
        start, stop = self.lm_ptr[cand], self.lm_ptr[cand + 1]
        n = stop - start
        group = np.repeat(np.arange(len(cand)), n)
        rows = self.by_lm[np.repeat(start - np.cumsum(n) + n, n) + np.arange(n.sum())]
        past = o.frame[rows] <= t
        rows, group = rows[past], group[past]
        f = o.frame[rows]
        Rf = np.where((f == t)[:, None, None], Rp[0], R_est[np.minimum(f, max(t - 1, 0))])
        tf = np.where((f == t)[:, None], tp[0], t_est[np.minimum(f, max(t - 1, 0))])
        _, points = triangulate(Rf, tf, o.point[rows], self.cal, group, self.sigma)
        old = f < t  # past observations at estimated poses, taken as known: a prior P_f on the point
        _, E = stereo_jacobians(Rf[old], tf[old], points[group[old]], self.cal)
        P = np.zeros((len(cand), 3, 3))
        np.add.at(P, group[old], np.swapaxes(E, 1, 2) @ E / self.sigma**2)
        vis = np.ones((len(cand), K), dtype=bool)
        vis[:, 1:] = stereo_visible(Rp[None, 1:], tp[None, 1:], points[:, None, :], self.cal, self.image_size, self.depth)
        lm, kk = np.nonzero(vis)
        fac = stereo_factors(Rp, tp, points, lm, kk, self.cal, self.sigma, point_information=P)
        return fac, cand, motion_prior(K, D), (Rp, tp), step

    def problem(self, t: int, R_est: np.ndarray, t_est: np.ndarray) -> tuple[Problem, np.ndarray]:
        """The selection :class:`~netfeat.problem.Problem` of frame ``t`` and its candidates' landmark ids.

        Parameters
        ----------
        t : int
            The frame.
        R_est, t_est : (>= t, 3, 3), (>= t, 3) float arrays
            The estimated camera rotations and positions of frames ``0..t-1``.

        Returns
        -------
        problem : Problem
            The frame's problem: the motion prior and one ``H^f`` per candidate with non-zero information.
        ids : (m,) int array
            The landmark id of each of its candidates.
        """
        fac, cand, prior, _, _ = self.plan(t, R_est, t_est)
        return Problem(prior, stereo_blocks(fac), validate=False), cand[fac.kept]


@dataclass(frozen=True)
class StreamRun:
    """One closed-loop run over the stream.

    Parameters
    ----------
    method : str
        The selector's name, or ``all`` / ``floor``.
    budget : int or None
        Landmarks selected a frame (None for ``all`` and ``floor``).
    seed : int
        The run's seed.
    rotation, translation : (K, 3, 3), (K, 3) float arrays
        The estimator's final trajectory of the ``K`` frames it estimated (:attr:`frames`).
    selection_s, estimator_s : (K,) float arrays
        Wall time of planning + selection, and of the estimator's update, per frame.
    candidates, kept : (K,) int arrays
        Landmarks with a non-zero ``H^f`` per frame, and landmarks whose observations were kept.
    selection_cpu_s, estimator_cpu_s : (K,) float arrays
        The same as CPU time of the process (``time.process_time``): on a shared machine the
        wall time also counts the time other processes held the core.
    frames : (K,) int array
        The stream's frames that were estimated.
    planning_s, planning_cpu_s : (K,) float arrays
        The planning part of ``selection_s`` and ``selection_cpu_s`` (prediction, landmark estimates,
        visibility, the ``H^f`` factors): ``selection_s - planning_s`` is the selector's own time (zero for
        ``all`` and ``floor``).
    """

    method: str
    budget: int | None
    seed: int
    rotation: np.ndarray
    translation: np.ndarray
    selection_s: np.ndarray
    estimator_s: np.ndarray
    candidates: np.ndarray
    kept: np.ndarray
    selection_cpu_s: np.ndarray
    estimator_cpu_s: np.ndarray
    frames: np.ndarray
    planning_s: np.ndarray | None = None
    planning_cpu_s: np.ndarray | None = None


def stream_selector(method: str, options: dict | None = None) -> Selector | None:
    """The registry selector of ``method`` with its ``options`` (None for ``all`` and ``floor``); bad names or
    options are InputErrors."""
    if method in REFERENCE_METHODS:
        return None
    return get_selector(method, **(options or {}))


def floor_drop(seed: int, frame: int, count: int) -> int:
    """The position (of ``count``) of the one observation ``floor`` leaves out at a frame, keyed by (seed, frame)."""
    return int(np.random.default_rng(np.random.SeedSequence([int(seed), 0x57E2E0, 2, int(frame)])).integers(count))


def choose(selector: Selector, factors, prior: np.ndarray, k: int, keys: np.ndarray | None,
           rng: np.random.Generator) -> np.ndarray:
    """Positions (in ``factors.kept``) of the ``k`` chosen features; all of them when ``k >= m``.

    The frame's :class:`~netfeat.problem.Problem` (prior ``H_tilde``, the ``H^f`` of
    :func:`~netfeat.models.stereo.stereo_blocks`) goes to ``selector.select``, with the
    candidates' race ``keys`` (m,) when given (a selector that takes them) and ``rng``.
    """
    m = len(factors.kept)
    if k >= m:
        return np.arange(m)
    problem = Problem(prior, stereo_blocks(factors), validate=False)
    if keys is not None:
        return selector.select(problem, k, rng=rng, keys=keys).selected  # type: ignore[call-arg]
    return selector.select(problem, k, rng=rng).selected


class _LivePoses:
    """The estimator's current pose of each frame, read from it when first indexed after each update.

    ``R[idx]`` and ``t[idx]`` (any numpy index) hold exactly what reading every frame ``0..t`` after
    every update gives, but only the frames a step reads are read: about as many per frame as its
    candidates' tracks span, instead of every earlier frame (K^2 / 2 reads over a stream of K frames).
    Frames the estimator does not hold yet read as zeros.
    """

    def __init__(self, est, frames: int):
        self._est = est
        self._R, self._t = np.zeros((frames, 3, 3)), np.zeros((frames, 3))
        self._seen = np.full(frames, -1, dtype=np.int64)  # the update after which each frame was read
        self._update = 0
        self.R, self.t = _PoseColumn(self, self._R), _PoseColumn(self, self._t)

    def updated(self) -> None:
        """The estimator changed: every frame is read again when next indexed."""
        self._update += 1

    def read(self, idx) -> None:
        for k in np.unique(np.arange(len(self._seen))[idx]).tolist():
            if self._seen[k] != self._update and self._est.holds(k):
                self._R[k], self._t[k] = self._est.estimate(k)
                self._seen[k] = self._update


class _PoseColumn:
    """``R`` or ``t`` of :class:`_LivePoses`, indexed like the array it holds."""

    def __init__(self, poses: _LivePoses, values: np.ndarray):
        self._poses, self._values = poses, values

    def __getitem__(self, idx) -> np.ndarray:
        self._poses.read(idx)
        return self._values[idx]


def stream_estimator(stream, estimator: str = "stereo-isam2", options: dict | None = None, sigma: float = 1.0):
    """The stream's estimator: :data:`~netfeat.estimation.stream.STREAM_ESTIMATORS` ``[estimator]`` with ``options``.

    A fixed-lag smoother (an estimator declaring ``times``) gets the stream's frame stamps, for a lag in seconds.
    """
    from ..estimation.stream import stream_estimator_options

    opts = dict(options or {})
    if "times" in stream_estimator_options(estimator) and opts.get("lag_seconds") is not None:
        opts.setdefault("times", stream.times)
    return make_stream_estimator(estimator, stream.calibration, sigma=sigma, **opts)


def run_stream(stream, method: str, budget: int | None, seed: int = 0, horizon: int = 10, sigma: float = 1.0,
               planner: StreamPlanner | None = None, options: dict | None = None, estimator: str = "stereo-isam2",
               estimator_options: dict | None = None) -> StreamRun:
    """Run selection and the estimator over the whole stream (steps 1-5 of the module docstring).

    ``method`` is a registry selector's name (``options``: its keyword options) or ``all``; ``estimator`` a
    stream estimator's name (``stereo-isam2``, ``stereo-fixed-lag``; ``estimator_options``: its options).

    Parameters
    ----------
    stream : StereoStream
        The stream.
    method : str
        A registry selector's name, or ``all``.
    budget : int or None
        Landmarks selected a frame (None for ``all``).
    seed : int
        The selector's seed.
    horizon : int
        Frames planned ahead.
    sigma : float
        Pixel noise of the planner and the estimator.
    planner : StreamPlanner, optional
        A planner of this stream to reuse.
    options : dict, optional
        The selector's keyword options.
    estimator : str
        A stereo stream estimator's name (``stereo-isam2``, ``stereo-fixed-lag``).
    estimator_options : dict, optional
        Its options.

    Returns
    -------
    StreamRun
        The run's trajectory and timings.
    """
    selector = stream_selector(method, options)
    planner = planner or StreamPlanner(stream, horizon, sigma)
    est = stream_estimator(stream, estimator, estimator_options, sigma)
    try:
        return _run(stream, method, budget, seed, selector, planner, est)
    except np.linalg.LinAlgError as exc:
        raise EstimatorError(f"{method}: the plan's numbers failed ({exc}); the calibration or the observations are "
                             "inconsistent.") from None


def _run(stream, method, budget, seed, selector, planner, est) -> StreamRun:
    """:func:`run_stream`'s loop over the frames with observations, feeding ``est``."""
    o, K, frames = planner.obs, stream.frames, planner.frames()
    given = np.zeros(len(o), dtype=bool)  # observation rows handed to the estimator
    keys = selection_keys(seed, int(o.landmark.max()) + 1)
    race = selector is not None and select_accepts(selector, "keys")
    poses = _LivePoses(est, K)  # the current estimate of every frame, read as the plan needs it
    R_est, t_est = poses.R, poses.t
    n = len(frames)
    sel_s, est_s, sel_cpu, est_cpu = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    plan_s, plan_cpu = np.zeros(n), np.zeros(n)
    cands, kept = np.zeros(n, np.int64), np.zeros(n, np.int64)
    for i, t in enumerate(frames.tolist()):
        previous = (int(frames[i - 2]) if i >= 2 else -1, int(frames[i - 1]) if i >= 1 else -1)
        rows = planner.rows(t)
        a, ca = time.perf_counter(), time.process_time()
        if selector is None:  # all, or floor: every observation of the frame but one
            Rp, tp, _, step = _predict(R_est, t_est, t, 1, previous)
            chosen = o.landmark[rows]
            cands[i] = len(chosen)
            if method == "floor" and len(chosen) > 1:
                chosen = np.delete(chosen, floor_drop(seed, t, len(chosen)))
        else:
            fac, cand, prior, (Rp, tp), step = planner.plan(t, R_est, t_est, previous)
            plan_s[i], plan_cpu[i] = time.perf_counter() - a, time.process_time() - ca
            ids = cand[fac.kept]
            chosen = ids[choose(selector, fac, prior, int(budget or 0), keys[ids] if race else None, frame_rng(seed, t))]
            cands[i] = len(ids)
        b, cb = time.perf_counter(), time.process_time()
        r = planner.unsent(chosen, t, given)
        given[r] = True
        est.add_frame(t, Rp[0], tp[0], None if i == 0 else step, o.landmark[r], o.uv[r], o.point[r], o.frame[r])
        poses.updated()
        sel_s[i], est_s[i], kept[i] = b - a, time.perf_counter() - b, len(chosen)
        sel_cpu[i], est_cpu[i] = cb - ca, time.process_time() - cb
    R, tr = est.trajectory()
    return StreamRun(method, None if method in REFERENCE_METHODS else budget, int(seed), R, tr, sel_s, est_s, cands,
                     kept, sel_cpu, est_cpu, frames, plan_s, plan_cpu)

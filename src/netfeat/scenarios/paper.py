"""The paper's case study scenario (section VI), every parameter overridable.

Trajectories (eq. robot_trajectory_simulation), for robot ``i = 1..N``:

    p_ref = s ((i + 1/2) + 0.1 sin(pi tau / 10))
    y_ref = -2 (t_e + M) / t_e + 10 tau / t_e
    z_ref = sin(4 pi (i - N/2) tau / (N t_e))

The paper prints ``s = 10^4``, which puts neighbours 10^4 apart so that every
weight ``exp(-beta d)`` with ``beta > 0`` underflows to 0 and the network term
vanishes, although its histograms differ with beta.  We expose
``s`` as ``trajectory_scale`` with default 1: neighbours 1 apart, the whole team
within 9 units, so that ``beta`` in {0, 1, 2, 5} spans a complete graph of unit
weights (beta = 0) down to links of ``exp(-5) = 0.007`` between neighbours.

Cameras: the robot's orientation comes from the Euler angles of eq. Euler_angles, z-y-x
sequence (``R_tau = Rz(alpha) Ry(beta) Rx(gamma)``).  With that matrix the body z axis points
along -y, so a camera mounted along body z would look backwards; we mount it with
``R_c = diag(1, -1, -1)`` (optical axis along body -z), and it looks along about +y, the
direction of travel, as the paper intends (the robots look where they go).  Field of view and range are parameters.

Landmarks: ``landmarks`` points uniform in the box spanned by the reference
trajectories over ``[0, steps + horizon]``, grown by ``landmark_margin`` in p and z and
by ``max_range`` ahead in y (where the cameras look).  The defaults (265 landmarks,
60 degree field of view, range 6) give about 60 triangulable candidates per step, close
to the 62 implied by the paper's histograms (mean pi_f = 0.016 = 1/62), and the default budget of
10 features is well below that.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from ..errors import ConfigError, InputError
from ..estimation.measurements import SIGMA_ANGLE_MIN
from ..estimation.registry import (
    ESTIMATORS,
    ISAM2_MAX_ITERATIONS_CAP,
    check_estimator_options,
    estimator_option_defaults,
    estimator_option_pairs,
    fitted_relinearize_threshold,
)
from ..models.geometry import rotation_zyx
from ..models.network import check_comm_range
from ..validation import check_float, check_int, option_pairs
from .scene import Scene

__all__ = ["PaperScenario", "WORLDS", "PLANNERS", "DEFAULT_PLANNER", "PRIOR_DEPTH_FRACTION", "TYPICAL_DISTANCE", "reference_positions", "camera_rotations", "paper_landmarks", "window_scene", "stream"]


#: Values of ``PaperScenario.world`` (those of ``PaperScenario.estimator``: :data:`netfeat.estimation.registry.ESTIMATORS`).
WORLDS = ("linear", "nonlinear")

#: Values of ``PaperScenario.planner``: how the planner values a feature.  ``"paper"``: the paper's
#: model (every bearing ``sigma_vision^-2``, landmarks new every step, at their map positions);
#: ``"camera"``: the world's own sensor model at the landmarks as the robots know them, with what the
#: estimator knows of each tracked landmark (:func:`netfeat.scenarios.camera_window.camera_window_scene`).
PLANNERS = ("paper", "camera")
#: The planner of each world when ``planner`` is not given (docs/nonlinear.md says why).
DEFAULT_PLANNER = {"linear": "paper", "nonlinear": "camera"}

#: Depth at which a landmark seen along one bearing only is first placed, as a fraction of the
#: camera range: a landmark uniform in the visible cone (density ``r^2 dr``) has mean depth
#: ``int r^3 / int r^2 = 3/4`` of the range (4.5 at range 6; the measured mean distance of an
#: observation of the default scenario is 4.5, see TYPICAL_DISTANCE).
PRIOR_DEPTH_FRACTION = 0.75

#: ``D_TYP = mean(d^-2)^(-1/2)`` over the camera-landmark distances of every planned observation
#: of the candidates of the default scenario (60 degree field of view, range 6; measured over
#: steps 0, 10, ..., 190 of seed 0: mean distance 4.5, median 4.8, this average 3.40): the distance
#: at which ``sigma_angle = sigma_vision / D_TYP`` gives the nonlinear world's bearings the same
#: information, on average, as the linear world's.
TYPICAL_DISTANCE = 3.4


@dataclass(frozen=True)
class PaperScenario:
    """Parameters of one case-study trial (defaults reproduce the paper's setup; see module docstring).

    Attributes
    ----------
    robots, horizon, steps : int
        ``N`` (10), ``M`` (20) and ``t_e`` (200 steps simulated).
    trajectory_scale : float
        ``s`` in ``p_ref`` (1; the paper's 10^4 empties the network, see module docstring).
    process_std : float
        Process noise standard deviation per axis and step: ``Lambda = process_std^2 I_3`` (0.05,
        the length of one step of the reference, which advances 10 units in 200 steps).
    initial_std : float
        ``Sigma_0 = initial_std^2 I`` at the start of the run (0.1: two steps' length).
    sigma_vision : float
        Bearing model noise ``sigma_i`` (0.04, distance units of the linear model).  The model's
        residual ``U R^T (x - l)`` has length ``d sin(delta)`` for an angular error ``delta`` at
        distance ``d``, so ``sigma_vision`` is an angular noise of ``sigma_vision / d`` radians:
        0.49 degrees at the median distance of an observation, 4.7 (0.84 degrees at the 10%
        quantile, 2.7).
    alpha, beta : float
        Network weights ``w = alpha exp(-beta d)`` (eq. exponential_weight_decay); relative-measurement
        noise ``P = (W (x) I_3)^-1``, so a weight is information and a link at distance ``d`` is a
        relative-position sensor of standard deviation ``alpha^-1/2 exp(beta d / 2)`` per axis
        (1600, 1): ``alpha = 1 / s^2`` for a sensor of std ``s = 0.025`` at zero distance.  The paper's
        caption says ``alpha = 1`` in units it does not state; what matters is a link's information
        next to a bearing's (``alpha sigma_vision^2``), and with 1 the network is too weak for beta to
        change the scores (see the regime map of docs/casestudy.md).
    fov_deg, max_range : float
        Camera field of view (full angle, degrees; 60) and range (6).
    landmarks, landmark_margin : int, float
        Number of landmarks (265: about 60 candidates per step, the paper's 62) and the growth of
        their box (2).
    budget : int
        Features selected per step (10).
    method : str
        Selector name (``leverage``, ``greedy``, ``uniform``, ``lazy-greedy``, ``stochastic-greedy``).
    greedy_measure : str
        Objective of the greedy selectors (``logdet``).
    lazy_greedy : bool
        ``method = "greedy"`` with the submodular log det measure is computed with Minoux's lazy
        evaluations, which pick exactly the same features (tested) with far fewer gain
        evaluations; True.  False runs the plain greedy loop.
    coherent_sampling : bool
        Samplers keep one random key per landmark over the run, so that their picks are
        coherent in time (see :mod:`netfeat.simulation.loop`); True.
    comm_range : float
        Communication range: robots link (and measure each other) only while closer than this,
        at each planned step (inf: every pair, the paper's setup).
    hops : int
        Neighbourhood radius of ``decentralized-leverage`` in hops of the link graph (2).
    selector_options : mapping
        Options of the selectors (:class:`netfeat.selection.SelectorOption`; TOML:
        ``selector_options = {epsilon = 0.2}``), kept as sorted ``(name, value)`` pairs.  Each goes to
        ``method``'s selector when it takes it (:attr:`~netfeat.scenarios.paper.PaperScenario.selector_settings`), like ``greedy_measure`` and
        ``hops``, which may give ``measure`` and ``hops`` instead (not both, with different values); a
        name no selector of :data:`netfeat.selection.SELECTORS` takes is refused, and so is a value
        ``method``'s selector refuses.  Empty.
    seed : int
        Seed of the trial: landmarks, process noise, measurement noise and sampling draw
        from separate streams of it, so that methods with the same seed share the landmarks.
    world : str
        How the simulated bearings are made (the planner always uses the linear model):
        ``"linear"`` draws them from the planner's linear model at the planned geometry
        (the paper's setting); ``"nonlinear"`` measures unit bearings in the camera frame
        from the *true* positions with angular noise ``sigma_angle`` on the tangent plane,
        and a landmark behind the camera, outside the field of view or out of range at the
        true position is not seen (:mod:`netfeat.estimation.measurements`).  "linear".
    estimator : str
        A name of :data:`netfeat.estimation.registry.ESTIMATORS`: ``"filter"``, the team information
        filter (extended in the nonlinear world); ``"isam2"``, GTSAM's iSAM2 smoother (needs
        ``pip install ".[gtsam]"``); ``"fixed-lag"``, iSAM2 on GTSAM's fixed-lag smoother (option
        ``lag``, steps, or ``lag_seconds``).  "filter".
    estimator_options : mapping
        The estimator's declared options (:func:`netfeat.estimation.registry.check_estimator_options`;
        TOML: ``estimator_options = {max_iterations = 5}``), kept as sorted ``(name, value)`` pairs.
        iSAM2's options may also be given by the ``isam2_*`` keys below (not both).  Empty.
    sigma_angle : float
        Angular noise of the nonlinear world, radians, per tangent-plane axis.  The linear
        model's noise is a distance: ``z = U R^T (x - y)`` has magnitude ``d sin(angle)``, so
        an angular error ``a`` at distance ``d`` is a linear error of about ``d a`` and one
        bearing carries the information ``(I - b b^T) / sigma_vision^2`` in the linear world
        and ``(I - b b^T) / (sigma_angle d)^2`` in the nonlinear one.  Both worlds describe the
        same camera when ``sigma_angle = sigma_vision / D_TYP`` with ``D_TYP`` the distance at
        which the information agrees on average, ``D_TYP = mean(d^-2)^(-1/2)`` over the
        observations of the candidates: 3.4 for the default field of view (60 degrees) and
        range (6) (:data:`TYPICAL_DISTANCE`).  The default 0.012 rad (0.67 degrees) is
        ``0.04 / 3.4`` for the default ``sigma_vision = 0.04``; set it again when ``sigma_vision`` changes.
    isam2_relinearize_threshold : float or None
        iSAM2 in the nonlinear world: a variable is relinearized when its update moves it by more
        than this (distance units, per coordinate; ``ISAM2Params.relinearizeThreshold``), and each
        step iterates until no variable moves by more.  None (the default) fits it to the bearing
        noise: ``ISAM2_THRESHOLD_FRACTION * sigma_angle * D_TYP`` (0.0102 at the default
        ``sigma_angle``), a quarter of a bearing's standard deviation at the typical distance.
        GTSAM's own default, 0.1, is 2.5 such standard deviations.
    isam2_relinearize_skip : int
        Check for relinearization every that many ``ISAM2.update`` calls (1: every call; GTSAM's
        default is 10).
    isam2_max_iterations : int
        Cap on ``ISAM2.update`` calls per time step (10); fewer are made once the update's change
        is below the threshold.
    planner : str or None
        How the planner values a feature (:data:`PLANNERS`): ``"paper"``, the paper's model, or
        ``"camera"``, the world's sensor model at the landmarks as the robots know them (their
        estimates, or a first bearing at ``PRIOR_DEPTH_FRACTION * max_range``) with each tracked
        landmark's information from the estimator.  None (the default): the world's
        (:data:`DEFAULT_PLANNER`: "paper" in the linear world, "camera" in the nonlinear one);
        :attr:`planner_model` is the one used.
"""

    robots: int = 10
    horizon: int = 20
    steps: int = 200
    trajectory_scale: float = 1.0
    process_std: float = 0.05
    initial_std: float = 0.1
    sigma_vision: float = 0.04
    alpha: float = 1600.0
    beta: float = 1.0
    fov_deg: float = 60.0
    max_range: float = 6.0
    landmarks: int = 265
    landmark_margin: float = 2.0
    budget: int = 10
    method: str = "leverage"
    greedy_measure: str = "logdet"
    lazy_greedy: bool = True
    coherent_sampling: bool = True
    seed: int = 0
    world: str = "linear"
    estimator: str = "filter"
    sigma_angle: float = 0.012
    comm_range: float = float("inf")
    hops: int = 2
    isam2_relinearize_threshold: float | None = None
    isam2_relinearize_skip: int = 1
    isam2_max_iterations: int = 10
    estimator_options: tuple[tuple[str, Any], ...] = ()
    planner: str | None = None
    selector_options: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        try:
            for name in ("robots", "horizon", "steps", "landmarks", "budget"):
                check_int(getattr(self, name), name, low=1)
            check_int(self.robots, "robots", low=2)
            check_int(self.seed, "seed", low=0)
            for name in ("trajectory_scale", "process_std", "initial_std", "sigma_vision", "max_range"):
                check_float(getattr(self, name), name, low=0.0, low_open=True)
            check_float(self.alpha, "alpha", low=0.0)
            check_float(self.beta, "beta", low=0.0)
            # Bounded below by SIGMA_ANGLE_MIN (a thousandth of a pixel): smaller noise leaves the
            # filter and iSAM2 factorizations no float64 digits for the prior.
            check_float(self.sigma_angle, "sigma_angle", low=SIGMA_ANGLE_MIN, high=float(np.pi / 2))
            check_float(self.landmark_margin, "landmark_margin", low=0.0)
            check_float(self.fov_deg, "fov_deg", low=0.0, high=180.0, low_open=True, high_open=True)
            check_comm_range(self.comm_range)
            # More hops than the link graph's diameter (at most robots - 1) change nothing; the bound keeps
            # the neighbourhood search finite (its cost is linear in hops).
            check_int(self.hops, "hops", low=1, high=max(1, int(self.robots)))
            if self.isam2_relinearize_threshold is not None:
                object.__setattr__(self, "isam2_relinearize_threshold", check_float(
                    self.isam2_relinearize_threshold, "isam2_relinearize_threshold", low=0.0, low_open=True))
            check_int(self.isam2_relinearize_skip, "isam2_relinearize_skip", low=1)
            check_int(self.isam2_max_iterations, "isam2_max_iterations", low=1, high=ISAM2_MAX_ITERATIONS_CAP)
        except InputError as exc:
            raise ConfigError(str(exc)) from None
        for name in ("coherent_sampling", "lazy_greedy"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"The '{name}' parameter must be true or false; got {getattr(self, name)!r}.")
        if self.world not in WORLDS:
            raise ConfigError(f"The 'world' parameter must be one of {', '.join(WORLDS)}; got {self.world!r}.")
        if self.planner is not None and (not isinstance(self.planner, str) or self.planner not in PLANNERS):
            raise ConfigError(f"The 'planner' parameter must be one of {', '.join(PLANNERS)}; got {self.planner!r}.")
        if not isinstance(self.estimator, str) or self.estimator not in ESTIMATORS:
            raise ConfigError(f"The 'estimator' parameter must be one of {', '.join(ESTIMATORS)}; got {self.estimator!r}.")
        object.__setattr__(self, "estimator_options", estimator_option_pairs(self.estimator_options))
        self.estimator_settings  # noqa: B018 - validates the options (a one-line ConfigError)
        if ESTIMATORS[self.estimator].needs_gtsam:
            from ..estimation.gtsam_support import require_gtsam

            require_gtsam()  # one-line ConfigError naming the extra to install
        from ..measures import MEASURES
        from ..selection import SELECTORS

        if self.method not in SELECTORS:
            raise ConfigError(f"The 'method' parameter must be one of {', '.join(SELECTORS)}; got '{self.method}'.")
        if self.greedy_measure not in MEASURES:
            raise ConfigError(f"The 'greedy_measure' parameter must be one of {', '.join(MEASURES)}; got '{self.greedy_measure}'.")
        object.__setattr__(self, "selector_options", option_pairs(self.selector_options, "selector_options", scalar=True))
        self._check_selector_options()

    def replace(self, **changes) -> "PaperScenario":
        """A copy with some parameters changed (validated)."""
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ConfigError(f"Unknown scenario parameter(s): {', '.join(sorted(unknown))}.")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """Every parameter; ``comm_range`` and ``hops`` only when changed from their defaults
        (inf, 2), and the iSAM2 keys, ``estimator_options`` and ``selector_options`` at theirs, so that configs, sweep ids
        and JSON of the centralized setup stay as they were."""
        d = dataclasses.asdict(self)
        for name in _LATE_DEFAULTS:
            if d[name] == _LATE_DEFAULTS[name]:
                del d[name]
        for name in ("estimator_options", "selector_options"):
            if name in d:
                d[name] = dict(getattr(self, name))
        return d

    @property
    def estimator_settings(self) -> dict[str, Any]:
        """Every option of ``estimator``, checked: ``estimator_options``, and iSAM2's from the ``isam2_*`` keys."""
        options = dict(self.estimator_options)
        declared = estimator_option_defaults(self.estimator)
        for name in ("relinearize_threshold", "relinearize_skip", "max_iterations"):
            legacy = getattr(self, "isam2_" + name)
            if name not in declared or legacy == _LATE_DEFAULTS["isam2_" + name]:
                continue
            if name in options and options[name] != legacy:
                raise ConfigError(f"Give iSAM2's '{name}' once: 'isam2_{name}' = {legacy!r} and "
                                  f"'estimator_options.{name}' = {options[name]!r} disagree.")
            options[name] = legacy
        return check_estimator_options(self.estimator, options)

    def _check_selector_options(self) -> None:
        """Refuse a ``selector_options`` name no selector takes, and a value ``method``'s selector refuses."""
        from ..selection import SELECTORS, get_selector, selector_options as selector_options_of, selectors_taking

        unknown = [name for name, _ in self.selector_options if not selectors_taking(name)]
        if unknown:
            known = sorted({o for cls in SELECTORS.values() for o in selector_options_of(cls)})
            raise ConfigError(f"Unknown selector option(s) {', '.join(map(repr, unknown))} in 'selector_options'; "
                              f"the selectors' options: {', '.join(known)}.")
        settings = self.selector_settings
        if "hops" in dict(self.selector_options):  # bounded by the team, as the 'hops' key
            try:
                check_int(dict(self.selector_options)["hops"], "selector_options.hops", low=1, high=max(1, int(self.robots)))
            except InputError as exc:
                raise ConfigError(str(exc)) from None
        try:
            get_selector(self.method, **settings)
        except InputError as exc:
            raise ConfigError(f"Method '{self.method}', 'selector_options': {exc}") from None

    @property
    def selector_settings(self) -> dict[str, Any]:
        """The options the case study gives ``method``'s selector (:func:`netfeat.simulation.selector_for`).

        Those of ``selector_options`` its selector takes, and ``measure`` from ``greedy_measure`` and
        ``hops`` from ``hops`` where it takes them; a key changed from its default and an option of
        the same name that disagree are refused (as iSAM2's ``isam2_*`` keys and ``estimator_options``).

        Returns
        -------
        dict
            Option name -> value, for :func:`netfeat.selection.get_selector`.

        Raises
        ------
        ConfigError
            ``greedy_measure`` or ``hops`` disagrees with ``selector_options``.
        """
        from ..selection import SELECTORS, selector_options as selector_options_of

        takes = selector_options_of(SELECTORS[self.method])
        options = {k: v for k, v in self.selector_options if k in takes}
        for name, key in (("measure", "greedy_measure"), ("hops", "hops")):
            legacy = getattr(self, key)
            if name not in takes:
                continue
            if name not in options:
                options[name] = legacy
            elif legacy != _KEY_DEFAULTS[key] and options[name] != legacy:
                raise ConfigError(f"Give the selector's '{name}' once: '{key}' = {legacy!r} and "
                                  f"'selector_options.{name}' = {options[name]!r} disagree.")
        return options

    @property
    def planner_model(self) -> str:
        """The planner used: ``planner``, or the world's default (:data:`DEFAULT_PLANNER`)."""
        return self.planner if self.planner is not None else DEFAULT_PLANNER[self.world]

    @property
    def prior_depth(self) -> float:
        """Depth of a landmark seen along one bearing only: ``PRIOR_DEPTH_FRACTION * max_range``."""
        return PRIOR_DEPTH_FRACTION * float(self.max_range)

    @property
    def relinearize_threshold(self) -> float:
        """iSAM2's relinearization threshold: ``isam2_relinearize_threshold``, or the noise-fitted default."""
        if self.isam2_relinearize_threshold is not None:
            return float(self.isam2_relinearize_threshold)
        return fitted_relinearize_threshold(self.sigma_angle, TYPICAL_DISTANCE)

    @property
    def process_noise(self) -> np.ndarray:
        """``Lambda`` (3, 3)."""
        return self.process_std**2 * np.eye(3)


#: Parameters added after the first releases, left out of :meth:`PaperScenario.to_dict` at these values.
_LATE_DEFAULTS = {"comm_range": float("inf"), "hops": 2, "isam2_relinearize_threshold": None,
                  "isam2_relinearize_skip": 1, "isam2_max_iterations": 10, "estimator_options": (), "planner": None,
                  "selector_options": ()}
#: The defaults of the keys that also give a selector option (``greedy_measure``: ``measure``; ``hops``).
_KEY_DEFAULTS = {"greedy_measure": "logdet", "hops": 2}


def stream(seed: int, name: str) -> np.random.Generator:
    """Independent random stream ``name`` of a trial seed (numpy SeedSequence spawning by key)."""
    keys = {"landmarks": 0, "process": 1, "measurement": 2, "selection": 3, "initial": 4, "draws": 5}
    return np.random.default_rng([int(seed), keys[name]])


def _phase(sc: PaperScenario, tau):
    i = np.arange(1, sc.robots + 1)
    return i, np.asarray(tau, dtype=float)[..., None]


def reference_positions(sc: PaperScenario, tau) -> np.ndarray:
    """Reference positions (equation robot_trajectory_simulation) at times ``tau`` (T,): (T, N, 3)."""
    i, t = _phase(sc, tau)
    N, te, M = sc.robots, sc.steps, sc.horizon
    p = sc.trajectory_scale * ((i + 0.5) + 0.1 * np.sin(np.pi * t / 10.0))
    y = -2.0 * (te + M) / te + 10.0 * t / te + 0.0 * i
    z = np.sin(4.0 * np.pi / (N * te) * (i - N / 2) * t)
    return np.stack([p, y, z], axis=-1)


#: Camera mount ``R_c``: optical axis along the body's -z axis (the OpenGL convention).  With the
#: z-y-x matrix ``Rz(alpha) Ry(beta) Rx(gamma)`` and ``beta = gamma = pi/2`` the body z axis points
#: along -y; mounted this way the cameras look along +y, the direction of travel.
CAMERA_MOUNT = np.diag([1.0, -1.0, -1.0])


def camera_rotations(sc: PaperScenario, tau) -> np.ndarray:
    """World-from-camera rotations ``R_tau^i R_c`` with ``R_tau^i`` from equation Euler_angles (z-y-x), (T, N, 3, 3)."""
    i, t = _phase(sc, tau)
    N, te = sc.robots, sc.steps
    a = np.zeros(np.broadcast(i, t).shape)
    b = np.pi / 2 + np.pi / 5 * np.sin(4.0 * np.pi / (N * te) * (i - N / 2) * t)
    g = np.pi / 2 + np.pi / 10 * np.sin(np.pi / N * (i - N / 2) + np.pi / 10 * t)
    return rotation_zyx(a, b, g) @ CAMERA_MOUNT


def paper_landmarks(sc: PaperScenario) -> np.ndarray:
    """Landmarks uniform in the grown box of the reference trajectories (seeded), (L, 3)."""
    ref = reference_positions(sc, np.arange(sc.steps + sc.horizon + 1)).reshape(-1, 3)
    m = sc.landmark_margin
    lo = ref.min(axis=0) - np.array([m, m, m])
    hi = ref.max(axis=0) + np.array([m, sc.max_range, m])
    return stream(sc.seed, "landmarks").uniform(lo, hi, size=(sc.landmarks, 3))


def window_scene(
    sc: PaperScenario,
    t: int,
    current: np.ndarray,
    covariance: np.ndarray,
    landmarks: np.ndarray,
    beta: float | None = None,
    visible: np.ndarray | None = None,
) -> Scene:
    """The scene of the window ``[t : t+M]`` planned from the current estimate.

    The first step uses the current estimate ``current`` (N, 3); later steps the reference,
    which the control law ``u = x_ref - mu`` (eq. control_input_ith_mu) steers the estimate to.
    ``covariance`` (3N, 3N) is the estimator's current covariance ``Sigma_t``.  ``visible``
    (L, M + 1, N), when given, is the window's visibility (see :func:`window_visibility`).
    """
    pos, rot = window_poses(sc, t, current)
    return Scene(
        positions=pos,
        camera_rotation=rot,
        visible=visible,
        camera_offset=np.zeros((sc.robots, 3)),
        landmarks=landmarks,
        sigma_vision=sc.sigma_vision,
        initial_covariance=covariance,
        process_noise=sc.process_noise,
        transition=np.eye(3),
        alpha=sc.alpha,
        beta=sc.beta if beta is None else beta,
        fov_deg=sc.fov_deg,
        max_range=sc.max_range,
        comm_range=sc.comm_range,
        min_link_weight=0.0,  # a team of ten: keep every link, however weak (exact; see Scene)
    )


@lru_cache(maxsize=4)
def _reference_window(sc: PaperScenario, t: int) -> tuple[np.ndarray, np.ndarray]:
    """Reference positions and camera rotations of the window ``[t : t+M]``, read-only.

    Cached: the loop asks for each window twice (its visibility and its scene).
    """
    tau = t + np.arange(sc.horizon + 1)
    pos, rot = reference_positions(sc, tau), camera_rotations(sc, tau)
    pos.setflags(write=False)
    rot.setflags(write=False)
    return pos, rot


def window_poses(sc: PaperScenario, t: int, current: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Planned positions (M + 1, N, 3) and camera rotations (M + 1, N, 3, 3) of the window ``[t : t+M]``."""
    ref, rot = _reference_window(sc, t)
    pos = ref.copy()
    pos[0] = current
    return pos, rot.copy()


def window_visibility(sc: PaperScenario, t: int, current: np.ndarray, landmarks: np.ndarray,
                      previous: np.ndarray | None = None) -> np.ndarray:
    """Visibility (L, M + 1, N) of the window ``[t : t+M]``, as :class:`Scene` computes it.

    ``previous`` is the visibility of the window ``[t-1 : t-1+M]``.  Its steps 2..M are this
    window's steps 1..M-1, at the same reference poses: only step 0 (planned at ``current``)
    and step M (new) are computed, each element exactly as in the full computation.
    """
    from ..models.vision import visibility

    pos, rot = window_poses(sc, t, current)
    M = sc.horizon
    offset = np.zeros((sc.robots, 3))
    if previous is None or M < 2:
        return visibility(pos, rot, offset, landmarks, sc.fov_deg, sc.max_range)
    vis = np.empty((len(landmarks), M + 1, sc.robots), dtype=bool)
    vis[:, 1:M] = previous[:, 2:]
    ends = [0, M]
    vis[:, ends] = visibility(pos[ends], rot[ends], offset, landmarks, sc.fov_deg, sc.max_range)
    return vis


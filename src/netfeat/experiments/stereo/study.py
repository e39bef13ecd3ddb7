"""The stereo study: every (method, budget, seed) closed-loop run over a stream, scored and summarised.

:func:`run_study` runs :func:`~netfeat.streams.stereo.run_stream` for each method and budget
(a random selector once per seed; the deterministic ones, :data:`DETERMINISTIC_METHODS`, once;
``all`` once, without budget) and scores each trajectory against the ground truth
(:mod:`~netfeat.estimation.metrics`); :func:`~netfeat.experiments.stereo.summary.summarize` turns
the study into its typed summary.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from ...errors import ConfigError, InputError
from ...estimation.metrics import ate, rpe
from ...selection import SELECTORS, selector_options
from ...streams.stereo import (
    DEFAULT_METHODS,
    METHODS,
    REFERENCE_METHODS,
    StreamPlanner,
    StreamRun,
    run_stream,
    stream_selector,
)

__all__ = ["StereoStudy", "ScoredRun", "run_study", "score", "DETERMINISTIC_METHODS", "is_random", "METRICS",
           "RPE_DELTA", "method_options", "with_excess", "check_study", "check_estimator", "MAX_BUDGET", "MAX_SEEDS",
           "ESTIMATORS"]

#: Registry selectors whose picks take no random draw (the greedy family; stochastic greedy draws its
#: subsets): they run once, at seed 0.  Every other selector runs once per seed, so a new registry entry
#: is seeded unless it is named here (at worst repeated work, never a missing interval).
DETERMINISTIC_METHODS = frozenset({"greedy", "lazy-greedy"})


def is_random(method: str) -> bool:
    """Whether ``method``'s picks depend on the seed (it then runs once per seed)."""
    return method != "all" and method not in DETERMINISTIC_METHODS


#: The metrics of every run, in summary order.
METRICS = ("ate_m", "rpe_translation_percent", "rpe_rotation_deg_per_m", "selection_ms_per_frame",
           "estimator_ms_per_frame", "selection_cpu_ms_per_frame", "estimator_cpu_ms_per_frame", "excess_m")
#: Segment length of the relative pose error, frames (1 s at 10 Hz).
RPE_DELTA = 10
#: Largest budget: landmarks a frame (the shipped frames have at most 852 candidates; a budget beyond the
#: candidates keeps them all, and 10**30 ran the whole study only to fail in the figure).
MAX_BUDGET = 100_000
#: ``--estimator`` of ``netfeat stereo``: its name -> the stream estimator (:data:`~netfeat.estimation.stream.STREAM_ESTIMATORS`).
ESTIMATORS = {"isam2": "stereo-isam2", "fixed-lag": "stereo-fixed-lag"}
#: Largest number of seeds: 10,000 runs of a method take days here (10**9 built its job list out of memory).
MAX_SEEDS = 10_000


@dataclass(frozen=True)
class ScoredRun:
    """A :class:`~netfeat.streams.stereo.StreamRun` and its metrics (keys of :data:`METRICS`).

    Parameters
    ----------
    run : StreamRun
        The run.
    metrics : dict of str to float
        Its metrics.
    """

    run: StreamRun
    metrics: dict[str, float]

    @property
    def name(self) -> str:
        """The run's file stem: ``"all"``, ``"floor_s<seed>"`` or ``"<method>_k<budget>_s<seed>"``."""
        r = self.run
        if r.method == "all":
            return "all"
        return f"floor_s{r.seed}" if r.method == "floor" else f"{r.method}_k{r.budget}_s{r.seed}"


@dataclass
class StereoStudy:
    """Settings and results of a study.

    Parameters
    ----------
    budgets : list of int
        The budgets run.
    methods : list of str
        The methods run.
    seeds : int
        Seeds per (method, budget).
    horizon : int
        Frames planned ahead.
    runs : list of ScoredRun
        Every run, scored.
    wall_s : float
        Wall time of all runs.
    estimator : str
        The stream estimator of every run (``stereo-isam2`` or ``stereo-fixed-lag``).
    estimator_options : dict
        Its options.
    """

    budgets: list[int]
    methods: list[str]
    seeds: int
    horizon: int
    runs: list[ScoredRun] = field(default_factory=list)
    wall_s: float = 0.0
    estimator: str = "stereo-isam2"
    estimator_options: dict[str, Any] = field(default_factory=dict)


def method_options(methods: Sequence[str], options: dict[str, Any] | None) -> dict[str, dict[str, Any]]:
    """Each method's share of the selector ``options``: those its selector takes (``selector_options``).

    An option no given method takes is refused; every selector is built once here, so a bad value
    is refused before any run.
    """
    options = dict(options or {})
    takers = {m: selector_options(SELECTORS[m]) for m in methods if m in SELECTORS}
    for name in options:
        if not any(name in opts for opts in takers.values()):
            who = ", ".join(m for m, cls in SELECTORS.items() if name in selector_options(cls)) or "no selector"
            raise ConfigError(f"Selector option {name!r} applies to {who}, not to {', '.join(methods)}.")
    out = {m: {k: v for k, v in options.items() if k in opts} for m, opts in takers.items()}
    for m, opts in out.items():
        try:
            stream_selector(m, opts)
        except InputError as exc:
            raise ConfigError(f"--method {m}: {exc}") from None
    return out


def _check(budgets: Sequence[int], methods: Sequence[str], seeds: int, horizon: int) -> None:
    if isinstance(methods, str) or not all(isinstance(m, str) for m in methods):
        raise ConfigError(f"Methods must be a list of names; got {methods!r}.")
    bad = [m for m in methods if m not in METHODS]
    if bad:
        raise ConfigError(f"Unknown stereo method {bad[0]!r}; choose from {', '.join(METHODS)}.")
    if not methods:
        raise ConfigError("Give at least one method.")
    if any(not isinstance(k, (int, np.integer)) or isinstance(k, bool) or not 1 <= k <= MAX_BUDGET for k in budgets):
        raise ConfigError(f"Budgets must be integers in [1, {MAX_BUDGET:,}] (landmarks a frame); got {list(budgets)}.")
    if any(m not in REFERENCE_METHODS for m in methods) and not budgets:
        raise ConfigError("Give at least one --budget for the selection methods.")
    if not isinstance(seeds, (int, np.integer)) or isinstance(seeds, bool) or not 1 <= seeds <= MAX_SEEDS:
        raise ConfigError(f"--seeds must be an integer in [1, {MAX_SEEDS:,}]; got {seeds!r}.")
    if not isinstance(horizon, (int, np.integer)) or not 1 <= horizon <= 50:
        raise ConfigError(f"--horizon must be an integer in [1, 50] (frames ahead); got {horizon!r}.")


def check_estimator(estimator: str, options: dict[str, Any] | None = None) -> tuple[str, dict[str, Any]]:
    """The stream estimator of ``--estimator`` (``isam2``, ``fixed-lag``, or a registry name) and its options, checked
    by building one (a bad name or option is a one-line ConfigError before any run)."""
    from ...estimation.stream import STREAM_ESTIMATORS, make_stream_estimator
    from ...models.stereo import StereoCalibration

    name = ESTIMATORS.get(estimator, estimator)
    if name not in STREAM_ESTIMATORS or not name.startswith("stereo-"):
        raise ConfigError(f"Unknown stereo estimator {estimator!r}; choose from {', '.join(ESTIMATORS)}.")
    opts = dict(options or {})
    probe = {**opts, "times": [0.0, 1.0]} if opts.get("lag_seconds") is not None else opts  # the stream's stamps later
    try:
        make_stream_estimator(name, StereoCalibration(1.0, 1.0, 0.0, 0.0, 0.0, 1.0), **probe)
    except InputError as exc:
        raise ConfigError(f"--estimator {estimator}: {exc}") from None
    return name, opts


def _check_truth_moves(truth_t: np.ndarray, frames: np.ndarray) -> None:
    """Refuse a ground truth that does not move over some RPE segment: the RPE per metre would be infinite
    (it was, after the whole run, and the summary could not be written)."""
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(truth_t, axis=0), axis=1))])
    length = cum[RPE_DELTA:] - cum[:-RPE_DELTA]
    if np.any(~(length > 0)):
        i = int(np.flatnonzero(~(length > 0))[0])
        raise ConfigError(f"The ground truth does not move from frame {int(frames[i])} to frame {int(frames[i + RPE_DELTA])}: "
                          "the relative pose error per metre is undefined there.")


def check_study(stream, budgets: Sequence[int], methods: Sequence[str], seeds: int, horizon: int,
                options: dict[str, Any] | None = None) -> dict[str, dict[str, Any]]:
    """Refuse bad settings, or a stream a study cannot score, before any run; returns each method's options."""
    if isinstance(budgets, (str, bytes)) or not isinstance(budgets, Sequence):
        raise ConfigError(f"Budgets must be a list of positive integers (landmarks a frame); got {budgets!r}.")
    _check(list(budgets), methods, seeds, horizon)
    per_method = method_options(methods, options)
    observed = StreamPlanner(stream, 1).frames()
    if len(observed) <= RPE_DELTA:
        raise ConfigError(f"The stream has {len(observed)} frames with observations; the relative pose error needs more "
                          f"than {RPE_DELTA}.")
    _check_truth_moves(stream.truth_translation[observed], observed)
    return per_method


def score(run: StreamRun, stream) -> ScoredRun:
    """The metrics of one run against the stream's ground truth."""
    truth_R, truth_t = stream.truth_rotation[run.frames], stream.truth_translation[run.frames]
    e = rpe(run.rotation, run.translation, truth_R, truth_t, RPE_DELTA)
    return ScoredRun(run, {
        "ate_m": ate(run.translation, truth_t),
        "rpe_translation_percent": e.translation_percent,
        "rpe_rotation_deg_per_m": e.rotation_deg_per_m,
        "selection_ms_per_frame": float(1e3 * run.selection_s.mean()),
        "estimator_ms_per_frame": float(1e3 * run.estimator_s.mean()),
        "selection_cpu_ms_per_frame": float(1e3 * run.selection_cpu_s.mean()),
        "estimator_cpu_ms_per_frame": float(1e3 * run.estimator_cpu_s.mean()),
        "excess_m": float("nan"),  # set by with_excess once the all-features run is known
    })


def with_excess(runs: list[ScoredRun]) -> list[ScoredRun]:
    """Each run's ``excess_m``: the aligned ATE of its trajectory against the all-features trajectory (what
    selection changes, without the error every run shares); NaN (null in JSON) when ``all`` did not run."""
    ref = next((r.run for r in runs if r.run.method == "all"), None)
    if ref is None:
        return runs
    return [ScoredRun(r.run, {**r.metrics, "excess_m": ate(r.run.translation, ref.translation)}) for r in runs]


def run_study(stream, budgets: Sequence[int], methods: Sequence[str] = DEFAULT_METHODS, seeds: int = 10,
              horizon: int = 10, progress: Callable[[int, int], None] | None = None,
              options: dict[str, Any] | None = None, estimator: str = "isam2",
              estimator_options: dict[str, Any] | None = None) -> StereoStudy:
    """Run and score every (method, budget, seed); see the module docstring.

    ``options``: selector options (``{"epsilon": 0.2}``), each given to the methods whose selector takes it;
    ``estimator``: a key of :data:`ESTIMATORS` (or a stereo stream estimator's name) with its ``estimator_options``
    (``{"lag": 10}``).  Everything is checked first (:func:`check_study`, :func:`check_estimator`).

    Parameters
    ----------
    stream : StereoStream
        The stream.
    budgets : sequence of int
        Landmarks selected a frame.
    methods : sequence of str
        Registry selectors' names, ``all`` and ``floor``.
    seeds : int
        Seeds per (method, budget).
    horizon : int
        Frames planned ahead.
    progress : callable, optional
        ``progress(done, total)`` after each run.
    options : dict, optional
        Selector options.
    estimator : str
        ``isam2`` or ``fixed-lag`` (a key of :data:`ESTIMATORS`), or a stereo stream estimator's name.
    estimator_options : dict, optional
        The estimator's options (``{"lag": 10}``).

    Returns
    -------
    StereoStudy
        The settings and the scored runs.
    """
    per_method = check_study(stream, budgets, methods, seeds, horizon, options)
    est_name, est_opts = check_estimator(estimator, estimator_options)
    budgets = [int(k) for k in budgets]
    jobs: list[tuple[str, int | None, int]] = []
    for m in methods:
        if m in REFERENCE_METHODS:  # all once, floor once per seed
            jobs += [(m, None, s) for s in (range(seeds) if is_random(m) else [0])]
            continue
        for b in budgets:
            jobs += [(m, b, s) for s in (range(seeds) if is_random(m) else [0])]
    study = StereoStudy(list(budgets), list(methods), int(seeds), int(horizon), estimator=est_name,
                        estimator_options=est_opts)
    planner = StreamPlanner(stream, horizon)
    t0 = time.perf_counter()
    for i, (m, k, s) in enumerate(jobs):
        run = run_stream(stream, m, k, s, horizon, planner=planner, options=per_method.get(m), estimator=est_name,
                         estimator_options=est_opts)
        study.runs.append(score(run, stream))
        if progress is not None:
            progress(i + 1, len(jobs))
    study.runs = with_excess(study.runs)
    study.wall_s = time.perf_counter() - t0
    return study

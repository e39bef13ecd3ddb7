"""What ``netfeat bench`` measured, as typed records: :class:`BenchResult` and its sections.

:meth:`BenchResult.to_dict` is the ``netfeat bench --json`` object (its keys and layout are a public
interface: ``docs/benchmarks.json`` and the documentation's ``bench-table`` read it), and
:meth:`BenchResult.from_dict` reads such an object back.  A field whose metadata says
``json=False`` is printed but not written (wall-clock seconds of a section with its warm-up, the
processor's name); it is ``None`` in a result read back from JSON.  A field with ``omit=True`` is
left out of the JSON while it is ``None``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, TypeVar

__all__ = ["Machine", "SceneStats", "Row", "NaiveSection", "StepTimes", "EstimatorWorld", "EstimatorTiming", "EstimatorsSection",
           "SizePoint", "SizeScans", "KernelsWarmUp", "FloorRow", "FloorsSection", "TargetRow", "LargeRun",
           "BenchResult"]

T = TypeVar("T")
_PRINTED_ONLY = {"json": False}
_OMIT_NONE = {"omit": True}


def _record_dict(obj: Any) -> dict[str, Any]:
    """The JSON object of one record: its fields in order, nested records as objects."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if not f.metadata.get("json", True) or (value is None and f.metadata.get("omit", False)):
            continue
        out[f.name] = _plain(value)
    return out


def _plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _record_dict(value)
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def _record(cls: type[T], data: dict[str, Any], **nested: Any) -> T:
    """``cls`` from its JSON object; ``nested`` gives the fields already converted."""
    names = {f.name for f in dataclasses.fields(cls) if f.metadata.get("json", True)}  # type: ignore[arg-type]
    kwargs = {k: v for k, v in data.items() if k in names}
    kwargs.update(nested)
    return cls(**kwargs)


def _number(x: float | None) -> float:
    """A float written as null (NaN or infinite) back as NaN."""
    return float("nan") if x is None else float(x)


@dataclass
class Machine:
    """Where the benchmark ran; ``load_average`` is ``os.getloadavg()`` at the start (NaN where unknown)."""

    cpus: int | None
    platform: str
    numpy: str
    load_average: tuple[float, float, float]
    arch: str | None = field(default=None, metadata=_PRINTED_ONLY)  # platform.machine()


@dataclass
class SceneStats:
    """Size of one benchmark problem: n states, m candidates, support sizes ``s_f`` and ``H^f`` block memory."""

    n: int
    m: int
    mean_support: float
    max_support: int
    block_MiB: float
    groups: int


@dataclass
class Row:
    """One timed operation: ``op`` (a-g), ``size`` (scene label), budget ``k``, median and min seconds.

    ``peak_bytes`` is the tracemalloc peak of one extra call (None: not measured);
    ``same_picks_as_greedy`` is set on a lazy greedy row whose greedy twin ran.
    """

    op: str
    size: str
    k: int | None
    median_s: float
    min_s: float | None
    repeats: int
    peak_bytes: int | None
    note: str = ""
    same_picks_as_greedy: bool | None = field(default=None, metadata=_OMIT_NONE)


@dataclass
class NaiveSection:
    """The naive dense reference against the fast paths: checks (relative error or same picks), times, speed-ups.

    ``naive_s``, ``fast_s`` and ``speedup`` are keyed by operation (``"D"``: greedy log det on the
    ``m_scores`` candidates, when ``k_big`` > 0); ``speedup`` is empty when a check failed.
    """

    n: int
    m: int
    m_scores: int
    k_logdet: int
    k_trace: int
    k_big: int
    checks: dict[str, float | bool]
    ok: bool
    naive_s: dict[str, float]
    fast_s: dict[str, float]
    speedup: dict[str, float]


@dataclass
class StepTimes:
    """Median seconds of one case-study step and its parts; ``wall_s``: the whole measurement with warm-up."""

    build: float
    select: float
    filter: float
    total: float
    wall_s: float | None = field(default=None, metadata=_PRINTED_ONLY)


@dataclass
class EstimatorWorld:
    """:func:`netfeat.simulation.timing.time_estimators` in one world, and whether iSAM2 meets the aim."""

    robots: int
    horizon: int
    steps: int
    world: str
    filter_ms: float
    filter_ms_median: float
    filter_ms_last_quarter: float
    step_ms: float
    isam2_ms: float
    isam2_ms_median: float
    isam2_ms_last_quarter: float
    isam2_iterations_mean: float
    isam2_graph_error: float | None = field(default=None, metadata=_OMIT_NONE)
    lm_graph_error: float | None = field(default=None, metadata=_OMIT_NONE)
    ratio: float = math.nan
    meets_aim: bool = False
    wall_s: float | None = field(default=None, metadata=_PRINTED_ONLY)


@dataclass
class EstimatorTiming:
    """One estimator's ms per step (:func:`netfeat.simulation.timing.time_estimator_steps`) and its ratio to the
    filter's mean; ``meets_aim`` (None for the filter): the ratio at most the section's ``aim``."""

    ms_mean: float
    ms_median: float
    ms_last_quarter: float
    step_ms: float
    iterations_mean: float | None = None
    ratio_to_filter: float = math.nan
    meets_aim: bool | None = None


@dataclass
class EstimatorsSection:
    """The case-study estimators' ms per step, or why the section was skipped.

    ``by_steps`` is ``{steps: {world: {estimator: EstimatorTiming}}}`` (steps as a string: a JSON key), every
    estimator of the registry (:func:`netfeat.bench.estimators.estimator_names`); ``linear`` and ``nonlinear``
    are the older flat rows (``filter_ms``, ``isam2_ms``, ...: filter against iSAM2 over ``steps``), kept as
    they were, aliases of ``by_steps[str(steps)][world]``'s ``filter`` and ``isam2``.
    """

    steps: int | None = field(default=None, metadata=_OMIT_NONE)
    aim: float | None = field(default=None, metadata=_OMIT_NONE)
    linear: EstimatorWorld | None = field(default=None, metadata=_OMIT_NONE)
    nonlinear: EstimatorWorld | None = field(default=None, metadata=_OMIT_NONE)
    skipped: str | None = field(default=None, metadata=_OMIT_NONE)
    by_steps: dict[str, dict[str, dict[str, EstimatorTiming]]] | None = field(default=None, metadata=_OMIT_NONE)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> EstimatorsSection:
        nested: dict[str, Any] = {w: _record(EstimatorWorld, data[w]) for w in ("linear", "nonlinear") if w in data}
        if "by_steps" in data:
            nested["by_steps"] = {n: {w: {e: _record(EstimatorTiming, t) for e, t in per.items()}
                                      for w, per in worlds.items()} for n, worlds in data["by_steps"].items()}
        return _record(cls, data, **nested)


@dataclass
class SizePoint:
    """One point of a size scan: seconds of (a), (b), (d) and (e) with k = 20."""

    N: int
    m: int
    n: int
    a: float
    b: float
    d: float
    e: float


@dataclass
class SizeScans:
    """The size scans of the plot: against m at N = 10 (``vs_m``) and against N at m = 250 N (``vs_N``)."""

    k: int
    vs_m: list[SizePoint]
    vs_N: list[SizePoint]


@dataclass
class KernelsWarmUp:
    """The compiled kernels' first call (compile or cache load), timed apart."""

    backend: str
    seconds: float
    cached: bool


@dataclass
class FloorRow:
    """One operation on one kernel backend, in seconds and in floors, beside its target (None: no target)."""

    name: str
    backend: str
    seconds: float
    floors: float
    target_floors: float | None
    status: str


@dataclass
class FloorsSection:
    """The paper size against its floor (:func:`netfeat.bench.floors.floor_ratios`)."""

    floor_s: float
    n: int
    m: int
    kernels: KernelsWarmUp | None = field(default=None, metadata=_OMIT_NONE)
    rows: list[FloorRow] = field(default_factory=list)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> FloorsSection:
        kernels = _record(KernelsWarmUp, data["kernels"]) if data.get("kernels") else None
        return _record(cls, data, kernels=kernels, rows=[_record(FloorRow, r) for r in data["rows"]])


@dataclass
class TargetRow:
    """One target of :data:`netfeat.bench.targets.TARGETS`: measured value (None: not run), limit, unit, status."""

    target: str
    description: str
    measured: float | None
    limit: float
    unit: str
    status: str


@dataclass
class LargeRun:
    """Printed facts of the large size: seconds to build its scene, its problem's bytes, the leverage call's memory."""

    build_s: float
    problem_bytes: int
    memory_bytes: float


@dataclass
class BenchResult:
    """What one benchmark run measured; :meth:`BenchResult.to_dict` is the ``--json`` file.

    A section is None when it did not run (``streams``: the JSON object of
    :func:`~netfeat.bench.streams.streams_section`, ``{stream: {method: ..., "estimators": ...}}``); ``rows`` holds every timing row in the order measured,
    ``targets`` the rows of :func:`~netfeat.bench.targets.targets_table`.

    Parameters
    ----------
    quick : bool
        Whether the run was ``--quick``.
    seed : int
        The scenes' seed.
    machine : Machine
        What it ran on.
    scenes : dict of str to SceneStats
        The benchmark scenes by name.
    naive : NaiveSection or None
        The fast-versus-naive checks.
    casestudy : dict of str to StepTimes, or None
        One loop step's times per method.
    estimators : EstimatorsSection or None
        Each estimator's time per step.
    size_scans : SizeScans or None
        The size scans (``netfeat bench --scaling``).
    floors : FloorsSection or None
        The measured floors.
    streams : dict or None
        The ``streams`` section (:func:`~netfeat.bench.streams.streams_section`'s JSON object).
    targets : list of TargetRow
        The targets table.
    max_rss_bytes : int
        Peak resident memory of the process.
    rows : list of Row
        Every timing row, in the order measured.
    seconds : float
        Wall time of the run.
    ok : bool
        False when a fast/naive check failed.
    large : LargeRun or None
        The N = 100 run (printed only).
    """

    quick: bool
    seed: int
    machine: Machine
    scenes: dict[str, SceneStats] = field(default_factory=dict)
    naive: NaiveSection | None = field(default=None, metadata=_OMIT_NONE)
    casestudy: dict[str, StepTimes] | None = field(default=None, metadata=_OMIT_NONE)
    estimators: EstimatorsSection | None = field(default=None, metadata=_OMIT_NONE)
    size_scans: SizeScans | None = field(default=None, metadata=_OMIT_NONE)
    floors: FloorsSection | None = field(default=None, metadata=_OMIT_NONE)
    streams: dict[str, Any] | None = field(default=None, metadata=_OMIT_NONE)
    targets: list[TargetRow] = field(default_factory=list)
    max_rss_bytes: int = 0
    rows: list[Row] = field(default_factory=list)
    seconds: float = 0.0
    ok: bool = True
    large: LargeRun | None = field(default=None, metadata=_PRINTED_ONLY)

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of ``netfeat bench --json`` (keys in the order they have always had).

        Returns
        -------
        dict of str to object
            Every field as a JSON value, sections that did not run left out; :meth:`from_dict`
            reads it back.
        """
        return _record_dict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> BenchResult:
        """A result from the JSON object of :meth:`to_dict` (fields marked ``json=False`` are None).

        Parameters
        ----------
        data : dict of str to object
            The parsed JSON of ``netfeat bench --json`` (or of a ``bench.json``); the sections that
            did not run may be missing.

        Returns
        -------
        BenchResult
            The result, with its nested sections as records again.
        """
        m = data["machine"]
        machine = Machine(cpus=m.get("cpus"), platform=m.get("platform", ""), numpy=m.get("numpy", ""),
                          load_average=tuple(_number(x) for x in m["load_average"]))  # type: ignore[arg-type]
        nested: dict[str, Any] = {
            "machine": machine,
            "scenes": {k: _record(SceneStats, v) for k, v in data.get("scenes", {}).items()},
            "targets": [_record(TargetRow, t) for t in data.get("targets", [])],
            "rows": [_record(Row, r) for r in data.get("rows", [])],
        }
        if "naive" in data:
            nested["naive"] = _record(NaiveSection, data["naive"])
        if "casestudy" in data:
            nested["casestudy"] = {k: _record(StepTimes, v) for k, v in data["casestudy"].items()}
        if "estimators" in data:
            nested["estimators"] = EstimatorsSection.from_dict(data["estimators"])
        if "size_scans" in data:
            s = data["size_scans"]
            nested["size_scans"] = SizeScans(k=s["k"], vs_m=[_record(SizePoint, p) for p in s["vs_m"]],
                                             vs_N=[_record(SizePoint, p) for p in s["vs_N"]])
        if "floors" in data:
            nested["floors"] = FloorsSection.from_dict(data["floors"])
        if "streams" in data:
            nested["streams"] = dict(data["streams"])
        return _record(cls, data, **nested)

    def find(self, op: str, size: str, k: int | None = None) -> Row | None:
        """The first row of ``op`` on ``size`` with budget ``k`` (None: not measured).

        Parameters
        ----------
        op : str
            The operation's letter (``"a"``-``"g"``, as in :class:`Row`).
        size : str
            The scene's label (a key of ``scenes``).
        k : int or None, optional
            The budget; None for an operation that has none.

        Returns
        -------
        Row or None
            The first matching row of ``rows``; None when that operation was not measured.
        """
        return next((r for r in self.rows if r.op == op and r.size == size and r.k == k), None)

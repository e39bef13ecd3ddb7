"""Monte Carlo sweeps of the case study: a grid of scenarios x seeds, resumable, local or on Dask.

A sweep file (TOML) names a base scenario, fixed overrides, lists of values and seeds::

    base = "paper"            # the only base scenario for now (PaperScenario defaults)
    seeds = 5                 # seeds scenario.seed, ..., scenario.seed + 4; or a list [0, 3, 7]

    [scenario]                # fixed overrides: any field of PaperScenario
    robots = 6
    steps = 40

    [grid]                    # lists of values: every combination x every seed is one trial
    method = ["leverage", "greedy", "uniform"]
    beta = [0.0, 1.0, 2.0]
    budget = [5, 10]

Unknown keys, wrong types, empty lists and repeated values raise
:class:`~netfeat.errors.ConfigError` naming the key, before anything runs.

Trials and their ids
--------------------
A trial is one :class:`~netfeat.scenarios.paper.PaperScenario` (its seed included).  Its id is
the first 16 hex digits of the sha256 of the canonical JSON (sorted keys) of the scenario's full
parameter dict (:func:`trial_params`: each value as its field's type), so the same parameters
always get the same id, whatever the order of the grid or where a parameter was written.  The
sweep's *config hash* is the sha256 of its sorted trial ids: two files that describe the same set
of trials are the same sweep.

The results table
-----------------
``OUT/results.sqlite`` (stdlib :mod:`sqlite3`), table ``trials``: one row per trial, keyed by
the trial id, with every scenario parameter as a column (and all of them as JSON in
``params``), ``status`` (``ok`` or ``failed``), ``error`` and ``traceback`` of a failed trial,
the scalar metrics (:data:`METRICS`, :data:`TIMING_METRICS`), the per-step series as JSON
(``series``: theta, psi, spectral, nees; ``pi_hist``: counts of ``pi_f`` in :data:`PI_BINS`),
the netfeat version that computed it, ``elapsed_seconds`` and ``finished_at``.  Table ``meta``
holds the config hash and the config itself.

Why SQLite rather than Parquet: every finished trial is committed by the collecting process in
its own one-row transaction, and SQLite transactions are atomic and durable, so killing the
sweep at any moment (SIGINT or SIGKILL) loses at most the trials in flight and never leaves a
torn table; Parquet files are immutable, so appending row by row would mean rewriting a file or
keeping many part files.  The database runs in WAL mode (readers such as ``--report`` do not
block the writer, and a killed writer's log is recovered on the next open) with
``synchronous = FULL`` (a commit survives a power cut, not only a killed process; a commit costs
far less than a trial).

An OUT folder whose table belongs to another config hash is refused with a ConfigError rather
than mixed.  Rerunning the same sweep resumes it: trials with status ``ok`` are skipped, missing
and failed ones run again.  A lock file (``OUT/.sweep.lock``, ``flock``) refuses a second sweep
writing to the same folder at once; the kernel releases it when the process dies.

Execution
---------
Without a Dask client, trials run in a :class:`concurrent.futures.ProcessPoolExecutor` (spawn
context, ``workers`` processes, all cores by default), each worker limited to one BLAS thread
(the pool already uses every core); ``workers = 1`` runs the trials in this process.  With a
``client`` (a ``dask.distributed.Client``) or a ``scheduler`` address, the same trials go to
that cluster through ``Client.submit`` and ``as_completed``; Dask is imported only then
(``pip install 'netfeat[distributed]'``), and its workers need the same netfeat installed.
Dask's nanny starts workers with ``OMP/MKL/OPENBLAS_NUM_THREADS = 1``, so there too each trial
runs on one BLAS thread.  A trial computes the same metrics wherever it runs (tested: local
pool, Dask, and a lone :func:`~netfeat.experiments.casestudy.simulate`).

A trial that raises is recorded as failed with its message and the sweep goes on; a worker
process that dies fails the trials it was running (a local pool that breaks fails the rest of
this run, which the next run retries).
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import os
import sqlite3
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from ..errors import ConfigError, InputError
from ..scenarios.paper import PaperScenario
from .config import _typed

__all__ = [
    "SweepConfig", "SweepOutcome", "ResultsTable", "load_sweep", "sweep_from_dict", "sweep", "trial_id",
    "run_trial", "trial_metrics", "trial_params", "METRICS", "TIMING_METRICS", "PI_BINS", "BASES", "RESULTS_FILE",
]

#: Base scenarios a sweep can start from.
BASES = {"paper": PaperScenario}

#: The results table's file name inside the out folder.
RESULTS_FILE = "results.sqlite"

#: Scalar metrics of a trial that depend only on its parameters (identical wherever it runs).
#: ``pi_mean`` and ``pi_std`` are NULL unless the method reports leverage scores.
METRICS = (
    "mean_theta", "final_theta", "mean_psi", "final_psi", "mean_spectral", "final_spectral",
    "nees_mean", "pi_mean", "pi_std", "mean_candidates",
)
#: Timing metrics: they vary from run to run and machine to machine.
TIMING_METRICS = ("selection_ms",)

#: Bins of the ``pi_f`` counts stored per trial: those of the paper's histogram
#: (``netfeat.plotting.figures.HIST_BINS``: width 0.001 on [0, 0.06]; values clipped into it).
PI_BINS = np.linspace(0.0, 0.06, 61)

#: Bump when the table's columns change; a table of another schema is refused.
SCHEMA_VERSION = 1

def _version() -> str:
    # Looked up when used: ``netfeat/__init__`` imports this module before it sets __version__.
    from .. import __version__

    return __version__


_FIELDS = {f.name: f for f in dataclasses.fields(PaperScenario)}
_DEFAULTS = dataclasses.asdict(PaperScenario())


# --------------------------------------------------------------------------- configuration


def _canonical(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def trial_params(sc: PaperScenario) -> dict[str, Any]:
    """All parameters of a trial, each as its field's type (``beta = 1`` becomes ``1.0``)."""
    return {k: float(v) if isinstance(_DEFAULTS[k], float) else v for k, v in sc.to_dict().items()}


def trial_id(sc: PaperScenario) -> str:
    """Stable id of a trial: 16 hex digits of sha256 of the canonical JSON of all its parameters.

    Examples
    --------
    >>> a = PaperScenario(beta=1, seed=3)
    >>> trial_id(a) == trial_id(PaperScenario(seed=3, beta=1.0)), len(trial_id(a))
    (True, 16)
    """
    return hashlib.sha256(_canonical(trial_params(sc)).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class SweepConfig:
    """A sweep: the fixed scenario, the grid of values, and the seeds (see module docstring).

    Attributes
    ----------
    scenario : PaperScenario
        The base scenario with the ``[scenario]`` overrides.
    grid : tuple of (name, tuple of values)
        The varied parameters in file order, values coerced to the field's type.
    seeds : tuple of int
    base : str
    """

    scenario: PaperScenario = field(default_factory=PaperScenario)
    grid: tuple[tuple[str, tuple[Any, ...]], ...] = ()
    seeds: tuple[int, ...] = (0,)
    base: str = "paper"

    def trials(self) -> list[PaperScenario]:
        """Every trial, seeds outermost (so a partial sweep covers the whole grid early)."""
        names = [k for k, _ in self.grid]
        out = []
        for seed in self.seeds:
            for combo in itertools.product(*(v for _, v in self.grid)):
                out.append(self.scenario.replace(seed=seed, **dict(zip(names, combo))))
        return out

    @property
    def varied(self) -> tuple[str, ...]:
        """Names of the grid parameters (the seed excluded)."""
        return tuple(k for k, _ in self.grid)

    def config_hash(self) -> str:
        """sha256 of the sorted trial ids: the identity of the sweep's result table."""
        return hashlib.sha256("\n".join(sorted(trial_id(t) for t in self.trials())).encode()).hexdigest()

    def to_dict(self) -> dict[str, Any]:
        return {"base": self.base, "seeds": list(self.seeds), "scenario": self.scenario.to_dict(),
                "grid": {k: list(v) for k, v in self.grid}}


def sweep_from_dict(data: dict[str, Any]) -> SweepConfig:
    """A :class:`SweepConfig` from a parsed sweep TOML document (see module docstring)."""
    if not isinstance(data, dict):
        raise ConfigError("A sweep config must be a TOML table.")
    allowed = {"base", "seeds", "scenario", "grid"}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ConfigError(f"Unknown key(s) in the sweep config: {', '.join(unknown)}; "
                          "expected base, seeds, [scenario] and [grid].")
    base = data.get("base", "paper")
    if base not in BASES:
        raise ConfigError(f"Unknown base scenario {base!r} in 'base'; available: {', '.join(BASES)}.")
    sc_data, grid_data = data.get("scenario", {}), data.get("grid", {})
    for name, table in (("scenario", sc_data), ("grid", grid_data)):
        if not isinstance(table, dict):
            raise ConfigError(f"'{name}' must be a TOML table ([{name}]); got {table!r}.")
    valid = ", ".join(_FIELDS)
    for prefix, table in (("scenario", sc_data), ("grid", grid_data)):
        for k in table:
            if k not in _FIELDS:
                raise ConfigError(f"Unknown parameter '{prefix}.{k}'; valid parameters: {valid}.")
    if "seed" in grid_data:
        raise ConfigError("'grid.seed' is not allowed: list the seeds in the top-level 'seeds' key.")
    both = sorted(set(sc_data) & set(grid_data))
    if both:
        raise ConfigError(f"Parameter(s) {', '.join(both)} appear in both [scenario] and [grid]; keep one.")
    scenario = BASES[base]().replace(**{k: _typed(f"scenario.{k}", v, _DEFAULTS[k]) for k, v in sc_data.items()})
    grid = []
    for k, values in grid_data.items():
        if not isinstance(values, list):
            raise ConfigError(f"'grid.{k}' must be a list of values, e.g. {k} = [{_DEFAULTS[k]!r}]; got {values!r}.")
        if not values:
            raise ConfigError(f"'grid.{k}' is an empty list; give at least one value (or remove the key).")
        typed = tuple(_typed(f"grid.{k}[{i}]", v, _DEFAULTS[k]) for i, v in enumerate(values))
        if len(set(typed)) != len(typed):
            raise ConfigError(f"'grid.{k}' lists a value more than once: {list(typed)}.")
        grid.append((k, typed))
    seeds = _seeds(data.get("seeds", 1), scenario, "seed" in sc_data)
    cfg = SweepConfig(scenario=scenario, grid=tuple(grid), seeds=seeds, base=base)
    cfg.trials()  # validates every combination (PaperScenario raises ConfigError naming the parameter)
    return cfg


def _seeds(value: Any, scenario: PaperScenario, seed_given: bool) -> tuple[int, ...]:
    if isinstance(value, list):
        if not value:
            raise ConfigError("'seeds' is an empty list; give at least one seed, or a count (seeds = 3).")
        if seed_given:
            raise ConfigError("'scenario.seed' (the first seed) and a list of 'seeds' exclude each other; keep one.")
        for s in value:
            if isinstance(s, bool) or not isinstance(s, int) or s < 0:
                raise ConfigError(f"Every value of 'seeds' must be an integer >= 0; got {s!r}.")
        if len(set(value)) != len(value):
            raise ConfigError(f"'seeds' lists a seed more than once: {value}.")
        return tuple(value)
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(f"'seeds' must be a count >= 1 or a list of seeds; got {value!r}.")
    return tuple(range(scenario.seed, scenario.seed + value))


def load_sweep(path: str | os.PathLike) -> SweepConfig:
    """Read and validate a sweep TOML file."""
    from .config import read_toml

    return sweep_from_dict(read_toml(path, "Sweep config"))


def _as_config(config: SweepConfig | dict | str | os.PathLike) -> SweepConfig:
    if isinstance(config, SweepConfig):
        return config
    if isinstance(config, dict):
        return sweep_from_dict(config)
    if isinstance(config, (str, os.PathLike)):
        return load_sweep(config)
    raise InputError(f"config must be a SweepConfig, a dict or the path of a sweep TOML file; got {type(config).__name__}.")


# --------------------------------------------------------------------------- one trial


def trial_metrics(result) -> dict[str, Any]:
    """The scalar metrics (:data:`METRICS`, :data:`TIMING_METRICS`) and series of one trial.

    Parameters
    ----------
    result : TrialResult
        From :func:`~netfeat.experiments.casestudy.simulate`.

    Returns
    -------
    dict
        Means over steps ``1..T`` (step 0 is the prior) of theta, psi, spectral and NEES, their
        final values, mean and sd of every candidate's ``pi_f`` over the run (None without
        scores), mean candidates per step, mean selection time (ms), and ``series`` (per-step
        lists) and ``pi_hist`` (counts in :data:`PI_BINS`, or None).
    """
    r = result
    pi = np.concatenate(r.pi) if r.pi else np.zeros(0)
    out = {
        "mean_theta": float(r.theta[1:].mean()),
        "final_theta": float(r.theta[-1]),
        "mean_psi": float(r.psi[1:].mean()),
        "final_psi": float(r.psi[-1]),
        "mean_spectral": float(r.spectral[1:].mean()),
        "final_spectral": float(r.spectral[-1]),
        "nees_mean": float(r.nees[1:].mean()),
        "pi_mean": float(pi.mean()) if pi.size else None,
        "pi_std": float(pi.std()) if pi.size else None,
        "mean_candidates": float(r.candidates.mean()),
        "selection_ms": float(r.selection_seconds.mean() * 1e3),
        "series": {k: [float(x) for x in getattr(r, k)] for k in ("theta", "psi", "spectral", "nees")},
        "pi_hist": (np.histogram(np.clip(pi, PI_BINS[0], PI_BINS[-1]), bins=PI_BINS)[0].tolist()
                    if pi.size else None),
    }
    return out


def run_trial(params: dict[str, Any] | PaperScenario) -> dict[str, Any]:
    """Run one trial and return its record; never raises for a failing trial.

    Parameters
    ----------
    params : dict or PaperScenario
        The trial's full parameters.

    Returns
    -------
    dict
        ``status`` (``"ok"`` or ``"failed"``), ``error`` and ``traceback`` (None when ok), the
        metrics of :func:`trial_metrics` (absent when failed), ``netfeat_version`` of the process
        that ran it and ``elapsed_seconds``.
    """
    from .casestudy import simulate

    t0 = time.perf_counter()
    try:
        sc = params if isinstance(params, PaperScenario) else PaperScenario(**params)
        rec: dict[str, Any] = {"status": "ok", "error": None, "traceback": None, **trial_metrics(simulate(sc))}
    except Exception as exc:  # a failing trial is data, not a crash of the sweep
        msg = " ".join(str(exc).split()) or "(no message)"
        rec = {"status": "failed", "error": f"{type(exc).__name__}: {msg}", "traceback": traceback.format_exc()}
    rec["netfeat_version"] = _version()
    rec["elapsed_seconds"] = time.perf_counter() - t0
    return rec


# --------------------------------------------------------------------------- results table


def _sql_type(name: str) -> str:
    d = _DEFAULTS[name]
    return "INTEGER" if isinstance(d, (bool, int)) else "REAL" if isinstance(d, float) else "TEXT"


def _q(name: str) -> str:
    return '"' + name.replace('"', '""') + '"'


_PARAM_COLUMNS = tuple(_FIELDS)
_COLUMNS = (("trial_id", "TEXT PRIMARY KEY"), ("status", "TEXT NOT NULL CHECK (status IN ('ok', 'failed'))"),
            *((p, _sql_type(p)) for p in _PARAM_COLUMNS), ("params", "TEXT NOT NULL"),
            ("error", "TEXT"), ("traceback", "TEXT"),
            *((m, "REAL") for m in METRICS + TIMING_METRICS),
            ("series", "TEXT"), ("pi_hist", "TEXT"),
            ("netfeat_version", "TEXT NOT NULL"), ("elapsed_seconds", "REAL"), ("finished_at", "TEXT NOT NULL"))
_COLUMN_NAMES = tuple(c for c, _ in _COLUMNS)


class ResultsTable:
    """The SQLite results table of one sweep in ``folder`` (see module docstring).

    ``ResultsTable(folder, config)`` opens or creates the table for ``config`` and refuses one
    of another sweep; ``ResultsTable(folder)`` opens an existing table read-only in spirit (for
    reports), whatever its config.
    """

    def __init__(self, folder: str | os.PathLike, config: SweepConfig | None = None):
        self.folder = Path(folder)
        self.path = self.folder / RESULTS_FILE
        if config is None:
            if not self.path.is_file():
                raise InputError(f"'{self.folder}' holds no sweep results ({RESULTS_FILE} is missing).")
            self.conn = self._connect(f"file:{self.path}?mode=rw")
            self.meta = self._read_meta()
            if self.meta is None:
                self.conn.close()
                raise ConfigError(f"'{self.path}' is not a netfeat sweep table (no meta table).")
            return
        if self.folder.exists() and not self.folder.is_dir():
            raise InputError(f"--out '{self.folder}' exists and is not a folder.")
        self.folder.mkdir(parents=True, exist_ok=True)
        self.conn = self._connect(f"file:{self.path}?mode=rwc")
        try:
            self._init(config)
        except BaseException:
            self.conn.close()
            raise

    @staticmethod
    def _connect(uri: str) -> sqlite3.Connection:
        try:
            conn = sqlite3.connect(uri, uri=True, timeout=30.0)
            conn.execute("PRAGMA journal_mode=WAL")
            conn.execute("PRAGMA synchronous=FULL")
        except sqlite3.DatabaseError as exc:
            raise ConfigError(f"'{uri.split('?')[0][5:]}' is not a readable SQLite database ({exc}).") from None
        conn.row_factory = sqlite3.Row
        return conn

    def _read_meta(self) -> dict[str, str] | None:
        try:
            rows = self.conn.execute("SELECT key, value FROM meta").fetchall()
        except sqlite3.OperationalError:
            return None
        return {r["key"]: r["value"] for r in rows}

    def _init(self, config: SweepConfig) -> None:
        h = config.config_hash()
        meta = self._read_meta()
        if meta is None:
            has_tables = self.conn.execute("SELECT count(*) FROM sqlite_master").fetchone()[0]
            if has_tables:
                raise ConfigError(f"'{self.path}' is not a netfeat sweep table; choose another --out folder.")
            cols = ", ".join(f"{_q(c)} {t}" for c, t in _COLUMNS)
            with self.conn:  # one transaction: a kill here leaves no half-made table
                self.conn.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
                self.conn.execute(f"CREATE TABLE trials ({cols})")
                self.conn.executemany("INSERT INTO meta VALUES (?, ?)", [
                    ("schema_version", str(SCHEMA_VERSION)), ("config_hash", h),
                    ("config", _canonical(config.to_dict())), ("created_by", _version()),
                    ("created_at", _now())])
            meta = self._read_meta()
        if meta.get("schema_version") != str(SCHEMA_VERSION):
            raise ConfigError(f"'{self.path}' has table schema {meta.get('schema_version')}; this netfeat writes "
                              f"schema {SCHEMA_VERSION}. Choose another --out folder.")
        if meta.get("config_hash") != h:
            raise ConfigError(
                f"'{self.folder}' holds the results of a different sweep (config hash {meta.get('config_hash', '?')[:12]}, "
                f"this config {h[:12]}); choose another --out folder or delete that one. Results are never mixed.")
        self.meta = meta

    def config(self) -> dict[str, Any]:
        """The sweep config stored with the table (as :meth:`SweepConfig.to_dict`)."""
        return json.loads(self.meta["config"])

    def status(self) -> dict[str, str]:
        """``{trial_id: status}`` of every recorded trial."""
        return {r[0]: r[1] for r in self.conn.execute("SELECT trial_id, status FROM trials")}

    def record(self, sc: PaperScenario, rec: dict[str, Any]) -> None:
        """Commit one trial's row at once (insert, or replace an earlier failed attempt)."""
        row = {c: None for c in _COLUMN_NAMES}
        params = trial_params(sc)
        row.update(params)
        row["coherent_sampling"] = int(sc.coherent_sampling)
        row.update(trial_id=trial_id(sc), params=_canonical(params), finished_at=_now())
        for k in ("status", "error", "traceback", "netfeat_version", "elapsed_seconds", *METRICS, *TIMING_METRICS):
            row[k] = rec.get(k)
        for k in ("series", "pi_hist"):
            row[k] = None if rec.get(k) is None else json.dumps(rec[k])
        cols = ", ".join(_q(c) for c in _COLUMN_NAMES)
        marks = ", ".join("?" for _ in _COLUMN_NAMES)
        with self.conn:  # one-row transaction, committed now
            self.conn.execute(f"INSERT OR REPLACE INTO trials ({cols}) VALUES ({marks})",
                              [row[c] for c in _COLUMN_NAMES])

    def rows(self, status: str | None = None) -> list[dict[str, Any]]:
        """Every row as a dict (JSON columns decoded), in trial-id order."""
        q = "SELECT * FROM trials" + (" WHERE status = ?" if status else "") + " ORDER BY trial_id"
        out = []
        for r in self.conn.execute(q, (status,) if status else ()):
            d = dict(r)
            for k in ("params", "series", "pi_hist"):
                if d[k] is not None:
                    d[k] = json.loads(d[k])
            d["coherent_sampling"] = bool(d["coherent_sampling"])
            out.append(d)
        return out

    def close(self) -> None:
        self.conn.close()

    def __enter__(self) -> "ResultsTable":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


@contextmanager
def _exclusive(folder: Path) -> Iterator[None]:
    """Refuse a second sweep writing to ``folder`` at the same time (flock; released on death)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no lock
        yield
        return
    fh = open(folder / ".sweep.lock", "a")
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise InputError(f"Another sweep is writing to '{folder}'; wait for it or choose another --out.") from None
        yield
    finally:
        fh.close()


# --------------------------------------------------------------------------- execution


def _watch_parent(ppid: int) -> None:
    # A worker whose parent was killed (SIGKILL gives it no chance to stop the pool) would wait
    # for work forever; it exits instead as soon as it is re-parented.
    while True:
        time.sleep(0.5)
        if os.getppid() != ppid:
            os._exit(0)


def _worker_init(ppid: int) -> None:
    import signal
    import threading

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is handled by the collecting process
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)  # one BLAS thread per process: the pool already uses every core
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency of scipy
        pass
    threading.Thread(target=_watch_parent, args=(ppid,), daemon=True).start()


def _run_in_process(params: dict[str, Any]) -> dict[str, Any]:
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover
        return run_trial(params)
    with threadpool_limits(1):
        return run_trial(params)


def _failed(exc: BaseException) -> dict[str, Any]:
    msg = " ".join(str(exc).split()) or "(no message)"
    return {"status": "failed", "error": f"{type(exc).__name__}: {msg}",
            "traceback": "".join(traceback.format_exception(exc)), "netfeat_version": _version()}


def _local(pending: list[PaperScenario], workers: int) -> Iterator[tuple[PaperScenario, dict]]:
    if workers == 1 or len(pending) == 1:
        for sc in pending:
            yield sc, _run_in_process(trial_params(sc))
        return
    import multiprocessing as mp

    pool = ProcessPoolExecutor(max_workers=min(workers, len(pending)), mp_context=mp.get_context("spawn"),
                               initializer=_worker_init, initargs=(os.getpid(),))
    try:
        futures = {pool.submit(run_trial, trial_params(sc)): sc for sc in pending}
        for fut in as_completed(futures):
            sc = futures.pop(fut)
            try:
                rec = fut.result()
            except Exception as exc:  # the worker died (BrokenProcessPool) or could not unpickle
                rec = _failed(exc)
            yield sc, rec
    except BaseException:
        # Interrupted (Ctrl-C) or the consumer stopped: drop queued trials, stop running ones.
        # Python 3.11 has no public way to stop busy workers; terminate them through the pool.
        for p in list(getattr(pool, "_processes", {}).values()):
            p.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def _dask_module():
    try:
        import distributed
    except ImportError:
        raise InputError("Sweeps on a Dask cluster need dask.distributed: pip install 'netfeat[distributed]'.") from None
    return distributed


def _dask(pending: list[PaperScenario], client) -> Iterator[tuple[PaperScenario, dict]]:
    distributed = _dask_module()
    # Keys name the trial (readable on the dashboard) plus a random part: never a cached result.
    futures = {client.submit(run_trial, trial_params(sc), key=f"netfeat-trial-{trial_id(sc)}-{os.urandom(4).hex()}"): sc
               for sc in pending}
    try:
        for fut in distributed.as_completed(list(futures)):
            sc = futures.pop(fut)
            try:
                rec = fut.result()
            except Exception as exc:  # KilledWorker, a lost connection, a worker without netfeat
                rec = _failed(exc)
            fut.release()
            yield sc, rec
    finally:
        if futures:
            client.cancel(list(futures))


@dataclass
class SweepOutcome:
    """What :func:`sweep` did.

    Attributes
    ----------
    folder : Path
        The out folder (``folder / "results.sqlite"`` is the table).
    total : int
        Trials in the sweep.
    skipped : int
        Trials already finished (status ok) before this call.
    ran : int
        Trials run by this call.
    failed : int
        Trials whose row says failed after this call.
    elapsed : float
        Seconds of this call.
    """

    folder: Path
    total: int
    skipped: int
    ran: int
    failed: int
    elapsed: float

    @property
    def ok(self) -> bool:
        """True when every trial of the sweep finished without error."""
        return self.failed == 0

    def rows(self) -> list[dict[str, Any]]:
        """The table's rows (see :meth:`ResultsTable.rows`)."""
        with ResultsTable(self.folder) as t:
            return t.rows()


def sweep(config: SweepConfig | dict | str | os.PathLike, client=None, *, out: str | os.PathLike = "netfeat-sweep",
          workers: int | None = None, scheduler: str | None = None, progress: bool = True) -> SweepOutcome:
    """Run (or resume) a sweep and record every trial in ``out/results.sqlite``.

    Parameters
    ----------
    config : SweepConfig, dict or path
        The sweep (a parsed TOML dict or the path of a sweep TOML file; see module docstring).
    client : dask.distributed.Client, optional
        Run the trials on this Dask cluster; it is left open.
    out : path
        Out folder (created if missing).  One that holds another sweep's table is refused.
    workers : int, optional
        Local processes (default: every core); not with ``client`` or ``scheduler``.
    scheduler : str, optional
        Address of a Dask scheduler (``tcp://HOST:PORT``); a client is opened and closed here.
    progress : bool
        Show a tqdm bar (done / failed / remaining, ETA) on stderr.

    Returns
    -------
    SweepOutcome
        ``outcome.failed`` trials failed (their rows hold the error); rerun to retry them.

    Raises
    ------
    ConfigError
        Bad config, or ``out`` holds another sweep.
    InputError
        Bad ``workers``, both ``client`` and ``scheduler``, Dask missing or unreachable.

    Examples
    --------
    >>> import tempfile
    >>> cfg = {"seeds": 2, "grid": {"method": ["leverage", "uniform"]},
    ...        "scenario": {"robots": 4, "horizon": 4, "steps": 6, "landmarks": 60, "budget": 3}}
    >>> with tempfile.TemporaryDirectory() as d:
    ...     first = sweep(cfg, out=d, workers=1, progress=False)
    ...     again = sweep(cfg, out=d, workers=1, progress=False)  # resumes: nothing left to run
    >>> (first.total, first.ran, first.failed), (again.skipped, again.ran)
    ((4, 4, 0), (4, 0))
    """
    t0 = time.perf_counter()
    cfg = _as_config(config)
    if client is not None and scheduler is not None:
        raise InputError("Give a Dask client or a scheduler address, not both.")
    if workers is not None:
        if client is not None or scheduler is not None:
            raise InputError("--workers applies to local runs; a Dask cluster has its own workers.")
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise InputError(f"The 'workers' parameter must be an int >= 1; got {workers!r}.")
    trials = cfg.trials()
    folder = Path(out)
    if folder.exists() and not folder.is_dir():
        raise InputError(f"--out '{folder}' exists and is not a folder.")
    folder.mkdir(parents=True, exist_ok=True)
    with _exclusive(folder), ResultsTable(folder, cfg) as table:
        done = table.status()
        pending = [sc for sc in trials if done.get(trial_id(sc)) != "ok"]
        skipped = len(trials) - len(pending)
        own_client = None
        if pending and client is None and scheduler is not None:
            own_client = client = _connect(scheduler)
        try:
            if not pending:
                results: Iterator = iter(())
            elif client is not None:
                results = _dask(pending, client)
            else:
                results = _local(pending, workers or os.cpu_count() or 1)
            ran = _collect(results, table, len(pending), skipped, progress)
        finally:
            if own_client is not None:
                own_client.close()
        failed = sum(1 for s in table.status().values() if s == "failed")
    return SweepOutcome(folder=folder, total=len(trials), skipped=skipped, ran=ran, failed=failed,
                        elapsed=time.perf_counter() - t0)


def _connect(address: str):
    distributed = _dask_module()
    try:
        return distributed.Client(address, timeout=30)
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(f"Cannot connect to the Dask scheduler '{address}': {exc}.") from None


def _collect(results: Iterator[tuple[PaperScenario, dict]], table: ResultsTable, n: int, skipped: int,
             progress: bool) -> int:
    bar = None
    if progress and n:
        import sys

        from tqdm import tqdm

        bar = tqdm(total=n, desc=f"netfeat sweep ({skipped} done before)" if skipped else "netfeat sweep",
                   unit="trial", file=sys.stderr, dynamic_ncols=True)
    ran = failed = 0
    try:
        for sc, rec in results:
            table.record(sc, rec)
            ran += 1
            failed += rec["status"] == "failed"
            if bar is not None:
                bar.set_postfix(done=ran - failed, failed=failed, remaining=n - ran, refresh=False)
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        close = getattr(results, "close", None)
        if close is not None:
            close()
    return ran

"""Monte Carlo sweeps of the case study: a grid of scenarios x seeds, resumable, local or on Dask.

A sweep file (TOML) names a base scenario, fixed overrides, lists of values and seeds; its
format and checks are in :mod:`~netfeat.experiments.sweep.config`, trials and their ids too.  See
:mod:`~netfeat.experiments.sweep.table` for the results table, :mod:`~netfeat.experiments.executor` for the pools.

Execution
---------
Through :mod:`~netfeat.experiments.executor`: without a Dask client, trials run in a local process pool (spawn
context, ``workers`` processes, all cores by default); ``workers = 1`` runs them in this
process.  With a ``client`` (a ``dask.distributed.Client``) or a ``scheduler`` address, the
same trials go to that cluster through ``Client.submit`` and ``as_completed``; Dask is imported
only then (``pip install 'netfeat[distributed]'``), and its workers need the same netfeat
installed.  Everywhere each trial runs BLAS on one thread.  A trial computes the same metrics wherever it runs (tested: local
pool, Dask, and a lone :func:`~netfeat.simulation.trial.simulate`).

A trial that raises is recorded as failed with its message and the sweep goes on; a worker
process that dies fails the trials it was running (a local pool that breaks fails the rest of
this run, which the next run retries).
"""

from __future__ import annotations

import contextlib
import os
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

from ..._version import __version__
from ...errors import InputError, ResultsTableError
from ...scenarios.paper import PaperScenario
from ..casestudy.results import trial_metrics
from ..executor import dask_client, run_dask, run_local
from .config import SweepConfig, as_sweep_config, trial_id, trial_params
from .table import RESULTS_FILE, ResultsTable, exclusive

__all__ = ["SweepOutcome", "sweep", "run_trial", "table_errors"]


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
    from ...simulation.trial import simulate

    t0 = time.perf_counter()
    try:
        sc = params if isinstance(params, PaperScenario) else PaperScenario(**params)
        rec: dict[str, Any] = {"status": "ok", "error": None, "traceback": None, **trial_metrics(simulate(sc))}
    except Exception as exc:  # a failing trial is data, not a crash of the sweep
        rec = _failed(exc)
    rec["netfeat_version"] = __version__
    rec["elapsed_seconds"] = time.perf_counter() - t0
    return rec


def _failed(exc: BaseException) -> dict[str, Any]:
    msg = " ".join(str(exc).split()) or "(no message)"
    return {"status": "failed", "error": f"{type(exc).__name__}: {msg}",
            "traceback": "".join(traceback.format_exception(exc)), "netfeat_version": __version__}


def _local(pending: list[PaperScenario], workers: int) -> Iterator[tuple[PaperScenario, dict]]:
    for i, rec, error in run_local(run_trial, [trial_params(sc) for sc in pending], workers):
        yield pending[i], (rec if error is None else _failed(error))


def _dask(pending: list[PaperScenario], client) -> Iterator[tuple[PaperScenario, dict]]:
    # Keys name the trial (readable on the dashboard).
    keys = [f"netfeat-trial-{trial_id(sc)}" for sc in pending]
    for i, rec, error in run_dask(run_trial, [trial_params(sc) for sc in pending], client, keys):
        yield pending[i], (rec if error is None else _failed(error))


@dataclass
class SweepOutcome:
    """What :func:`sweep` did.

    Parameters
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
        """The table's rows (see :meth:`ResultsTable.rows`).

        Returns
        -------
        list of dict of str to object
            Every recorded trial's row, in trial-id order.
        """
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
    cfg = as_sweep_config(config)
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
    made_folder, new_table = not folder.exists(), not (folder / RESULTS_FILE).exists()
    if new_table:
        _check_budgets(trials)  # a refusal before the table exists leaves nothing behind
    recorded = [0]
    try:
        with table_errors(folder / RESULTS_FILE, recorded):
            folder.mkdir(parents=True, exist_ok=True)
            with exclusive(folder), ResultsTable(folder, cfg) as table:
                skipped, ran = _run_pending(table, trials, client, scheduler, workers, progress, recorded,
                                            budgets_checked=new_table)
                failed = sum(1 for s in table.status().values() if s == "failed")
    except BaseException:
        if new_table and not recorded[0]:
            _remove_new_table(folder, made_folder)
        raise
    return SweepOutcome(folder=folder, total=len(trials), skipped=skipped, ran=ran, failed=failed,
                        elapsed=time.perf_counter() - t0)


def _run_pending(table: ResultsTable, trials: list[PaperScenario], client, scheduler, workers, progress: bool,
                 recorded: list[int], budgets_checked: bool = False) -> tuple[int, int]:
    """Run the trials not yet ok in ``table``; returns (skipped, ran)."""
    done = table.status()
    pending = [sc for sc in trials if done.get(trial_id(sc)) != "ok"]
    if not budgets_checked:
        _check_budgets(pending)
    skipped = len(trials) - len(pending)
    own_client = None
    if pending and client is None and scheduler is not None:
        own_client = client = dask_client(scheduler)
    try:
        if not pending:
            results: Iterator = iter(())
        elif client is not None:
            results = _dask(pending, client)
        else:
            results = _local(pending, workers or os.cpu_count() or 1)
        ran = _collect(results, table, len(pending), skipped, progress, recorded)
    finally:
        if own_client is not None:
            own_client.close()
    return skipped, ran


@contextlib.contextmanager
def table_errors(path: Path, recorded: list[int] | None = None, reading: bool = False) -> Iterator[None]:
    """Turn an SQLite error on the results table into one :class:`~netfeat.errors.ResultsTableError` line.

    Writing (a full disk): the trials already recorded are kept, each in its own transaction, and
    rerunning the command resumes.  Reading (``reading``: a damaged page of the file): ``--skip-bad``
    leaves out unreadable rows, but a damaged page is below the rows.
    """
    import sqlite3

    try:
        yield
    except sqlite3.Error as exc:
        why = " ".join(str(exc).split()) or type(exc).__name__
        if reading:
            raise ResultsTableError(
                f"'{path}' cannot be read (SQLite: {why}): the file is damaged below the rows, which --skip-bad "
                f"cannot skip. Recover what is left with `sqlite3 {path} .recover`, or rerun the sweep into a new "
                "--out folder.") from None
        kept = f"the {recorded[0]} trial(s) recorded by this run are kept; " if recorded else ""
        raise ResultsTableError(f"'{path}' cannot be written (SQLite: {why}); {kept}free space (or fix the file) "
                                "and rerun the same command to resume.") from None


def _remove_new_table(folder: Path, made_folder: bool) -> None:
    """Remove a results table this call created before it recorded any trial (and its folder if new)."""
    for name in (RESULTS_FILE, RESULTS_FILE + "-wal", RESULTS_FILE + "-shm", RESULTS_FILE + "-journal", ".sweep.lock"):
        try:
            (folder / name).unlink()
        except FileNotFoundError:
            pass
        except OSError:
            return
    if made_folder:
        try:
            folder.rmdir()
        except OSError:
            pass


def _check_budgets(pending: list[PaperScenario]) -> None:
    """Refuse, as ``netfeat run`` does (:func:`~netfeat.experiments.casestudy.run.check_budget_fits`), a budget
    above the candidates of a trial's first planning step; counted once per grid point at the first
    pending seed, as ``run`` checks its first seed (method, beta and the sampling flags do not change
    the candidates)."""
    from ...simulation.trial import first_step_candidates
    from ..casestudy.run import check_budget_fits

    seen: dict[str, int] = {}
    for sc in pending:
        scene = sc.replace(method="uniform", beta=1.0, greedy_measure="logdet", lazy_greedy=True,
                           coherent_sampling=True, budget=1, seed=pending[0].seed)
        key = trial_id(scene)
        if key not in seen:
            try:
                seen[key] = first_step_candidates(scene)
            except Exception:  # noqa: BLE001 - a scene that cannot be built fails as a trial, recorded with its error
                seen[key] = -1
        if seen[key] >= 0:
            check_budget_fits(sc, seen[key], subject=f"Trial {trial_id(sc)} (seed {sc.seed}): 'budget' = {sc.budget}")


def _collect(results: Iterator[tuple[PaperScenario, dict]], table: ResultsTable, n: int, skipped: int,
             progress: bool, recorded: list[int]) -> int:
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
            recorded[0] += 1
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

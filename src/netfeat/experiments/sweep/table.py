"""The results table of a sweep: one SQLite row per trial, and the lock on its folder.

The results table
-----------------
``OUT/results.sqlite`` (stdlib :mod:`sqlite3`), table ``trials``: one row per trial, keyed by
the trial id, with every scenario parameter as a column (and all of them as JSON in
``params``), ``status`` (``ok`` or ``failed``), ``error`` and ``traceback`` of a failed trial,
the scalar metrics (:data:`METRICS`, :data:`TIMING_METRICS`), the per-step series as JSON
(``series``: theta, psi, spectral, nees; ``pi_hist``: the 60 counts of ``pi_f`` in the paper's bins
and the count beyond 0.06, :func:`netfeat.plotting.bins.pi_histogram`),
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
writing to the same folder at once; the kernel releases it when the process dies, and a sweep that
ends removes it.
"""

from __future__ import annotations

import json
import os
import sqlite3
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from ..._version import __version__
from ...errors import ConfigError, InputError
from ...scenarios.paper import PaperScenario
from ..casestudy.results import METRICS, TIMING_METRICS
from .config import SCENARIO_DEFAULTS, SCENARIO_FIELDS, SweepConfig, canonical_json, trial_id, trial_params

__all__ = ["ResultsTable", "RESULTS_FILE", "SCHEMA_VERSION", "exclusive", "UnreadableRowsError"]

#: The results table's file name inside the out folder.
RESULTS_FILE = "results.sqlite"

#: Bump when the table's columns change; a table of another schema is refused.  Version 2:
#: ``pi_hist`` holds 61 counts (the scores beyond 0.06 in the last), no longer clipped into 60.
SCHEMA_VERSION = 2


def _sql_type(name: str) -> str:
    d = SCENARIO_DEFAULTS[name]
    return "INTEGER" if isinstance(d, (bool, int)) else "REAL" if isinstance(d, float) else "TEXT"


def _q(name: str) -> str:
    return '"' + name.replace('"', '""') + '"'


_PARAM_COLUMNS = tuple(SCENARIO_FIELDS)
_COLUMNS = (("trial_id", "TEXT PRIMARY KEY"), ("status", "TEXT NOT NULL CHECK (status IN ('ok', 'failed'))"),
            *((p, _sql_type(p)) for p in _PARAM_COLUMNS), ("params", "TEXT NOT NULL"),
            ("error", "TEXT"), ("traceback", "TEXT"),
            *((m, "REAL") for m in METRICS + TIMING_METRICS),
            ("series", "TEXT"), ("pi_hist", "TEXT"),
            ("netfeat_version", "TEXT NOT NULL"), ("elapsed_seconds", "REAL"), ("finished_at", "TEXT NOT NULL"))
_COLUMN_NAMES = tuple(c for c, _ in _COLUMNS)


class _Undecodable(bytes):
    """A TEXT cell that is not valid UTF-8 (see :func:`_text`)."""


def _text(raw: bytes) -> str | bytes:
    # The connection's text_factory: a bad cell becomes a marker that rows() reports by trial id,
    # instead of an OperationalError that dumps the raw bytes and stops the whole query.
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return _Undecodable(raw)


class UnreadableRowsError(ConfigError):
    """Rows of a results table that cannot be read (a corrupted cell); ``--skip-bad`` leaves them out."""


_NUMERIC = frozenset(m for m in METRICS + TIMING_METRICS) | {"elapsed_seconds"}


def _bad_cell(d: dict[str, Any]) -> tuple[str, str] | None:
    """``(column, why)`` of the first unreadable cell of a row (JSON columns decoded in place), or None."""
    for k, v in d.items():
        if isinstance(v, _Undecodable):
            return k, "is not valid UTF-8 text"
    for k in ("params", "series", "pi_hist"):
        if d[k] is not None:
            try:
                d[k] = json.loads(d[k])
            except (ValueError, TypeError):
                return k, "is not valid JSON (cut short?)"
    for k in _NUMERIC:
        if d.get(k) is not None and (isinstance(d[k], (str, bytes)) or not isinstance(d[k], (int, float))):
            return k, "is not a number"
    return None


class ResultsTable:
    """The SQLite results table of one sweep in ``folder`` (see module docstring).

    ``ResultsTable(folder, config)`` opens or creates the table for ``config`` and refuses one
    of another sweep; ``ResultsTable(folder)`` opens an existing table read-only in spirit (for
    reports), whatever its config.

    Parameters
    ----------
    folder : str or os.PathLike
        The sweep's out folder.
    config : SweepConfig, optional
        The sweep the table is for; None opens an existing table whatever its config.
    """

    #: Rows the last :meth:`rows` call left out: ``(trial id, column, why)``.
    skipped: list[tuple[str, str, str]] = []
    #: The scenario columns the table lacks, read as None: fields added to :class:`PaperScenario` after the
    #: table was made.  Such a field comes with a default that leaves trial ids and the config hash as they
    #: were (``to_dict`` leaves a default out), so every earlier row ran at that default; a resume adds the column.
    _later: tuple[str, ...] = ()

    def __init__(self, folder: str | os.PathLike, config: SweepConfig | None = None):
        self.folder = Path(folder)
        self.path = self.folder / RESULTS_FILE
        if config is None:
            if not self.path.is_file():
                raise InputError(f"'{self.folder}' holds no sweep results ({RESULTS_FILE} is missing).")
            self.conn = self._connect(f"file:{self.path}?mode=rw")
            try:
                self._check_readable()
            except BaseException:
                self.conn.close()
                raise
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
        conn.text_factory = _text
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
                    ("config", canonical_json(config.to_dict())), ("created_by", __version__),
                    ("created_at", _now())])
            meta = self._read_meta()
        assert meta is not None  # just created
        if meta.get("schema_version") != str(SCHEMA_VERSION):
            raise ConfigError(f"'{self.path}' has table schema {meta.get('schema_version')}; this netfeat writes "
                              f"schema {SCHEMA_VERSION}. Choose another --out folder.")
        if meta.get("config_hash") != h:
            raise ConfigError(
                f"'{self.folder}' holds the results of a different sweep (config hash {meta.get('config_hash', '?')[:12]}, "
                f"this config {h[:12]}); choose another --out folder or delete that one. Results are never mixed.")
        self.meta = meta
        have = self._columns()
        with self.conn:  # a scenario field that came after the table (see _later): its rows hold the default, NULL
            for c in (c for c in _PARAM_COLUMNS if c not in have):
                self.conn.execute(f"ALTER TABLE trials ADD COLUMN {_q(c)} {_sql_type(c)}")

    def _columns(self) -> set[str]:
        """The columns of the ``trials`` table (none where it is missing or unreadable)."""
        try:
            return {r[1] for r in self.conn.execute("PRAGMA table_info(trials)")}
        except sqlite3.DatabaseError:
            return set()

    def _check_readable(self) -> None:
        """Refuse a table whose meta or columns are not what a sweep writes, before any row is read:
        ``meta`` with this schema version, a ``config_hash`` and a ``config`` that is a JSON object
        (its ``grid`` an object too), and a ``trials`` table with every column of :data:`_COLUMNS`."""
        meta = self._read_meta()
        where = f"'{self.path}' is not a readable netfeat sweep table"
        if meta is None:
            raise ConfigError(f"{where} (no meta table).")
        for key in ("schema_version", "config_hash", "config"):
            if not isinstance(meta.get(key), str):
                raise ConfigError(f"{where}: its meta table has no '{key}' entry.")
        if meta["schema_version"] != str(SCHEMA_VERSION):
            raise ConfigError(f"'{self.path}' has table schema {meta['schema_version']}; this netfeat reads "
                              f"schema {SCHEMA_VERSION}.")
        try:
            config = json.loads(meta["config"])
        except ValueError as exc:
            raise ConfigError(f"{where}: its 'config' entry is not JSON ({exc}).") from None
        if not isinstance(config, dict) or not isinstance(config.get("grid", {}), dict):
            raise ConfigError(f"{where}: its 'config' entry must be a JSON object with an object 'grid'; got "
                              f"{type(config).__name__}.")
        have = self._columns()
        if have:
            self._later = tuple(c for c in _PARAM_COLUMNS if c not in have)
        missing = [c for c in _COLUMN_NAMES if c not in have and c not in self._later]
        if missing:
            raise ConfigError(f"{where}: its 'trials' table lacks the column(s) {', '.join(missing[:5])}"
                              + (" ..." if len(missing) > 5 else "") + ".")
        self.meta, self._config = meta, config

    def config(self) -> dict[str, Any]:
        """The sweep config stored with the table (as :meth:`SweepConfig.to_dict`; checked on opening).

        Returns
        -------
        dict of str to object
            The configuration the table was created with.
        """
        return getattr(self, "_config", None) or json.loads((self.meta or {})["config"])

    def status(self) -> dict[str, str]:
        """``{trial_id: status}`` of every recorded trial.

        Returns
        -------
        dict of str to str
            Each recorded trial's status, ``"ok"`` or ``"failed"``.
        """
        return {r[0]: r[1] for r in self.conn.execute("SELECT trial_id, status FROM trials")}

    def record(self, sc: PaperScenario, rec: dict[str, Any]) -> None:
        """Commit one trial's row at once (insert, or replace an earlier failed attempt).

        Parameters
        ----------
        sc : PaperScenario
            The trial's scenario (its parameters and trial id fill the row's key columns).
        rec : dict of str to object
            What the trial produced: ``status``, ``error``, ``traceback``, ``netfeat_version``,
            ``elapsed_seconds``, the metrics (:data:`METRICS`, :data:`TIMING_METRICS`), and
            ``series`` and ``pi_hist`` (stored as JSON); a missing key is stored as NULL.
        """
        row: dict[str, Any] = {c: None for c in _COLUMN_NAMES}
        params = trial_params(sc)
        row.update(params)
        row["coherent_sampling"] = int(sc.coherent_sampling)
        row.update(trial_id=trial_id(sc), params=canonical_json(params), finished_at=_now())
        for k in ("status", "error", "traceback", "netfeat_version", "elapsed_seconds", *METRICS, *TIMING_METRICS):
            row[k] = rec.get(k)
        for k in ("series", "pi_hist"):
            row[k] = None if rec.get(k) is None else json.dumps(rec[k])
        cols = ", ".join(_q(c) for c in _COLUMN_NAMES)
        marks = ", ".join("?" for _ in _COLUMN_NAMES)
        with self.conn:  # one-row transaction, committed now
            self.conn.execute(f"INSERT OR REPLACE INTO trials ({cols}) VALUES ({marks})",
                              [row[c] for c in _COLUMN_NAMES])

    def rows(self, status: str | None = None, skip_bad: bool = False) -> list[dict[str, Any]]:
        """Every row as a dict (JSON columns decoded), in trial-id order.

        A row with an unreadable cell (invalid UTF-8, JSON cut short, text in a number column)
        raises :class:`UnreadableRowsError` naming the trial ids, or with ``skip_bad`` is left out
        and listed in :attr:`skipped` as ``(trial id, column, why)``.

        Parameters
        ----------
        status : str, optional
            Only the rows with this status (``"ok"``); None for every row.
        skip_bad : bool, optional
            Leave unreadable rows out instead of raising.

        Returns
        -------
        list of dict of str to object
            One dict per readable row, column name to value (``series`` and ``pi_hist`` decoded,
            ``coherent_sampling`` a bool).

        Raises
        ------
        UnreadableRowsError
            When a row has an unreadable cell and ``skip_bad`` is False.
        """
        q = "SELECT rowid AS _rowid, * FROM trials" + (" WHERE status = ?" if status else "") + " ORDER BY trial_id"
        out, bad = [], []
        for r in self.conn.execute(q, (status,) if status else ()):
            d = dict(r)
            rowid = d.pop("_rowid")
            why = _bad_cell(d)
            if why is not None:
                tid = d["trial_id"] if isinstance(d["trial_id"], str) else f"(row {rowid})"
                bad.append((tid, *why))
                continue
            d["coherent_sampling"] = bool(d["coherent_sampling"])
            d.update((c, None) for c in self._later)  # a later field: its default
            out.append(d)
        self.skipped = bad
        if bad and not skip_bad:
            first = "; ".join(f"trial {t}: column '{c}' {w}" for t, c, w in bad[:3])
            more = f" and {len(bad) - 3} more" if len(bad) > 3 else ""
            raise UnreadableRowsError(f"'{self.path}' has {len(bad)} unreadable row(s): {first}{more}. "
                                      "Rerun the report with --skip-bad to leave them out.")
        return out

    def close(self) -> None:
        """Close the table's database connection (leaving the context manager does it too)."""
        self.conn.close()

    def __enter__(self) -> "ResultsTable":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def exclusive(folder: Path):
    """Refuse a second sweep writing to ``folder`` at the same time: :func:`netfeat._outputs.folder_lock`
    on ``folder/.sweep.lock`` (flock; released on death; the file removed when the sweep ends)."""
    from ..._outputs import folder_lock

    return folder_lock(folder, ".sweep.lock",
                       busy=f"Another sweep is writing to '{folder}'; wait for it or choose another --out.")

"""``netfeat vio``: anticipatory selection on a real visual-inertial stream (default: the shipped EuRoC V1_01).

A pair ``add_arguments(parser)`` / ``run_command(args) -> exit status`` listed by :mod:`netfeat.cli`.
Everything is written into a temporary folder inside ``--out`` and moved in at the end, so an
interrupted run leaves nothing; an ``--out`` that already holds a study is refused.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any

from ...errors import ConfigError
from ...selection import SELECTORS
from ..configfile import read_toml
from .study import VIOConfig
from .writer import OUTPUTS

__all__ = ["METHODS", "DEFAULTS", "ESTIMATORS", "add_arguments", "settings", "run_command", "check_estimator"]

#: Methods of ``--method``: the baselines and every registry selector that works on one robot
#: (``decentralized-leverage`` needs a team's communication network, which a single stream has not).
METHODS = ("leverage", "lazy-greedy", "uniform", "all", "longest-tracked") + tuple(
    m for m in SELECTORS if m not in ("leverage", "lazy-greedy", "uniform", "decentralized-leverage"))
#: Settings a ``[vio]`` table of ``--config`` may hold, with their defaults.
DEFAULTS: dict[str, Any] = {"budgets": None, "methods": ["leverage", "lazy-greedy", "uniform", "all", "longest-tracked"],
                            "seeds": 10, "horizon": 10, "floor_seeds": 10, "workers": None, "estimator": "isam2",
                            "estimator_options": {}}
#: ``--estimator``: its name -> the stream estimator (:data:`~netfeat.estimation.stream.STREAM_ESTIMATORS`).
ESTIMATORS = {"isam2": "vio-isam2", "fixed-lag": "vio-fixed-lag"}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", default=None, metavar="DIR",
                   help="folder with eqvio_processed_30s.csv and groundtruth_first31s.txt (plain, .xz or .gz); "
                        "default: the shipped EuRoC V1_01 (first 30 s)")
    p.add_argument("--config", default=None, help="TOML file with a [vio] table (budgets, methods, seeds, horizon, "
                                                   "floor_seeds, workers); flags override it")
    p.add_argument("--budget", type=int, nargs="+", default=None, metavar="K", help="features a keyframe (one or more)")
    p.add_argument("--method", nargs="+", default=None, metavar="M", help=f"one or more of: {', '.join(METHODS)}")
    p.add_argument("--horizon", type=int, default=None, metavar="M", help="frames planned ahead (default 10)")
    p.add_argument("--seeds", type=int, default=None, help="paired seeds 0..S-1 (default 10)")
    p.add_argument("--floor-seeds", type=int, default=None, help="seeds of the floor, all but one (default 10; 0: none)")
    p.add_argument("--workers", type=int, default=None, help="processes (default: the CPU count)")
    p.add_argument("--estimator", default=None, choices=list(ESTIMATORS),
                   help="the stream estimator: isam2 (full history, the default) or fixed-lag (GTSAM's "
                        "IncrementalFixedLagSmoother over the last seconds)")
    p.add_argument("--estimator-option", action="append", default=None, metavar="NAME=VALUE",
                   help="an option of the estimator (fixed-lag: lag_seconds=3.0, or lag=60 frames); repeat for more")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for summary.json, vio_ate.png, trajectories/")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _int(value, what: str, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ConfigError(f"{what} must be an integer in [{low}, {high}]; got {value!r}.")
    return value


def settings(a: argparse.Namespace) -> VIOConfig:
    """The study's settings: defaults, then the ``[vio]`` table of ``--config``, then the flags, checked."""
    out = dict(DEFAULTS)
    if a.config is not None:
        table = read_toml(a.config, "--config").get("vio", {})
        if not isinstance(table, dict):
            raise ConfigError(f"'{a.config}': [vio] must be a table.")
        unknown = sorted(set(table) - set(DEFAULTS))
        if unknown:
            raise ConfigError(f"'{a.config}' [vio]: unknown key {unknown[0]!r}; known: {', '.join(DEFAULTS)}.")
        out.update(table)
    for key, flag in (("budgets", a.budget), ("methods", a.method), ("seeds", a.seeds), ("horizon", a.horizon),
                      ("floor_seeds", a.floor_seeds), ("workers", a.workers),
                      ("estimator", getattr(a, "estimator", None))):
        if flag is not None:
            out[key] = flag
    estimator, options = check_estimator(out["estimator"], out["estimator_options"],
                                         getattr(a, "estimator_option", None) or [])
    methods = out["methods"]
    if not isinstance(methods, list) or not methods or not all(isinstance(m, str) for m in methods):
        raise ConfigError(f"methods must be a non-empty list of names; got {methods!r}.")
    bad = [m for m in methods if m not in METHODS]
    if bad:
        raise ConfigError(f"Unknown method {bad[0]!r}; choose from: {', '.join(METHODS)}.")
    budgets = out["budgets"]
    if budgets is None:
        if any(m != "all" for m in methods):
            raise ConfigError("Give --budget K [K ...] (features a keyframe) or a --config with [vio] budgets.")
        budgets = []
    if not isinstance(budgets, list):
        raise ConfigError(f"budgets must be a list of integers; got {budgets!r}.")
    budgets = sorted({_int(k, "a budget", 1, 1000) for k in budgets})
    workers = out["workers"] if out["workers"] is not None else (os.cpu_count() or 1)
    return VIOConfig(tuple(budgets), tuple(dict.fromkeys(methods)), _int(out["seeds"], "seeds", 1, 10_000),
                     _int(out["horizon"], "horizon", 1, 200), _int(out["floor_seeds"], "floor_seeds", 0, 10_000),
                     _int(workers, "workers", 1, 256), None if a.data is None else str(a.data), estimator,
                     tuple(sorted(options.items())))


def check_estimator(estimator, table_options, flags: list[str]) -> tuple[str, dict[str, Any]]:
    """The stream estimator of ``--estimator`` / ``[vio] estimator`` and its options (the table's, then the
    ``--estimator-option`` flags), checked: a bad name or option is a one-line ConfigError before any run."""
    from ...errors import InputError
    from ...estimation.stream import stream_estimator_options
    from ...estimation.stream_fixed_lag import check_lag
    from ...validation import name_value_options

    if estimator not in ESTIMATORS:
        raise ConfigError(f"Unknown vio estimator {estimator!r}; choose from {', '.join(ESTIMATORS)}.")
    if not isinstance(table_options, dict):
        raise ConfigError(f"[vio] estimator_options must be a table (name = value); got {table_options!r}.")
    options = {**table_options, **name_value_options(flags, "--estimator-option", "lag_seconds=3.0")}
    name = ESTIMATORS[estimator]
    declared = stream_estimator_options(name)
    unknown = sorted(set(options) - set(declared))
    if unknown:
        raise ConfigError(f"--estimator {estimator}: no option {unknown[0]!r}; its options: {', '.join(declared) or 'none'}.")
    if declared:
        try:
            check_lag(options.get("lag"), options.get("lag_seconds"), [0.0, 1.0])
        except InputError as exc:
            raise ConfigError(f"--estimator {estimator}: {exc}") from None
    return name, options


def run_command(a: argparse.Namespace) -> int:
    from ..._outputs import check_output_folder
    from .study import compute_study, load_stream
    from .summary import markdown_table, summarize
    from .writer import write_study

    out = check_output_folder(a.out)
    taken = [name for name in OUTPUTS if (out / name).exists()]
    if taken:
        raise ConfigError(f"'{out}' already holds {taken[0]}; choose a new --out (nothing is overwritten).")
    cfg = settings(a)
    stream = load_stream(cfg.data)
    bar = None
    if not a.no_progress:
        from tqdm import tqdm

        bar = tqdm(desc="netfeat vio", unit="run", file=sys.stderr, dynamic_ncols=True)

    def progress(done: int, total: int) -> None:
        if bar is not None:
            bar.total = total
            bar.update(done - bar.n)

    try:
        results = compute_study(cfg, progress)
    finally:
        if bar is not None:
            bar.close()
    summary = summarize(cfg, results, stream.source, stream.frames)
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".vio-", dir=out))
    try:
        d = write_study(tmp, summary, results, stream)
        for name in OUTPUTS:
            os.replace(tmp / name, out / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(markdown_table(d))
    print(f"wrote {out / 'summary.json'}, {out / 'vio_ate.png'}, {out / 'trajectories'}/ ({len(results)} runs)")
    return 0

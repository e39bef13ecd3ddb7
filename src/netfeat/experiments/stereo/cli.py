"""``netfeat stereo``: anticipatory selection on a real stereo stream (default: the shipped KITTI 00 frames).

A pair ``add_arguments(parser)`` / ``run_command(args) -> exit status`` listed by :mod:`netfeat.cli`.
Everything is written into a temporary folder beside ``--out`` and moved in at the end, so an
interrupted run leaves nothing half-written; an ``--out`` that already holds a study, or that another
``netfeat stereo`` is writing into (:func:`~netfeat.experiments.stereo.writer.claimed`), is refused.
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
from ...streams.stereo import DEFAULT_METHODS, METHODS, REFERENCE_METHODS
from ...validation import name_value_options
from ..configfile import read_toml
from .study import ESTIMATORS
from .writer import OUTPUTS

#: Settings a ``[stereo]`` table of ``--config`` may hold, with their defaults.
DEFAULTS: dict[str, Any] = {"budgets": None, "methods": list(DEFAULT_METHODS), "seeds": 10, "horizon": 10,
                            "selector_options": {}, "frames": None, "estimator": "isam2", "estimator_options": {}}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", default=None, metavar="DIR",
                   help="stream folder (stereo_factors.txt, calibration.txt, groundtruth_poses.txt, times.txt); "
                        "default: the shipped KITTI 00 frames 0-76")
    p.add_argument("--frames", default=None, choices=["0-76", "0-153"],
                   help="which shipped KITTI 00 frames (default 0-76; 0-153 holds the first turn and skips 19 frames "
                        "without observations); not with --data")
    p.add_argument("--config", default=None, help="TOML file with a [stereo] table (budgets, methods, seeds, horizon); "
                                                   "flags override it (examples/kitti.toml)")
    p.add_argument("--budget", type=int, nargs="+", default=None, metavar="K", help="landmarks selected a frame (one or more)")
    p.add_argument("--method", nargs="+", default=None, choices=list(METHODS), metavar="M",
                   help=f"one or more of: {', '.join(METHODS)} (any registry selector, or all: every observation, "
                        "floor: all but one random observation a frame, once per seed; "
                        f"default: {' '.join(DEFAULT_METHODS)})")
    p.add_argument("--selector-option", action="append", default=None, metavar="NAME=VALUE",
                   help="a selector option (e.g. epsilon=0.2, measure=trace), given to each method whose selector "
                        "takes it; repeat for more")
    p.add_argument("--estimator", default=None, choices=list(ESTIMATORS),
                   help="the stream estimator: isam2 (full history, the default) or fixed-lag (GTSAM's "
                        "IncrementalFixedLagSmoother over the newest frames)")
    p.add_argument("--estimator-option", action="append", default=None, metavar="NAME=VALUE",
                   help="an option of the estimator (fixed-lag: lag=10 frames, or lag_seconds=1.0); repeat for more")
    p.add_argument("--horizon", type=int, default=None, metavar="M", help="frames planned ahead (default 10)")
    p.add_argument("--seeds", type=int, default=None, help="seeds of the random methods (default 10)")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for summary.json, stereo_ate.png, trajectories/")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def settings(a: argparse.Namespace) -> dict[str, Any]:
    """The study's settings: defaults, then the ``[stereo]`` table of ``--config``, then the flags."""
    out = dict(DEFAULTS)
    if a.config is not None:
        table = read_toml(a.config, "--config").get("stereo", {})
        unknown = sorted(set(table) - set(DEFAULTS))
        if unknown:
            raise ConfigError(f"'{a.config}' [stereo]: unknown key {unknown[0]!r}; known: {', '.join(DEFAULTS)}.")
        _check_types(table, a.config)
        out.update(table)
    for key, flag in (("budgets", a.budget), ("methods", a.method), ("seeds", a.seeds), ("horizon", a.horizon),
                      ("frames", getattr(a, "frames", None)), ("estimator", getattr(a, "estimator", None))):
        if flag is not None:
            out[key] = flag
    if not isinstance(out["selector_options"], dict):
        raise ConfigError(f"[stereo] selector_options must be a table (name = value); got {out['selector_options']!r}.")
    out["selector_options"] = {**out["selector_options"], **name_value_options(a.selector_option or [])}
    if not isinstance(out["estimator_options"], dict):
        raise ConfigError(f"[stereo] estimator_options must be a table (name = value); got {out['estimator_options']!r}.")
    out["estimator_options"] = {**out["estimator_options"], **name_value_options(getattr(a, "estimator_option", None) or [],
                                                                       "--estimator-option", "lag=10")}
    if out["budgets"] is None and any(m not in REFERENCE_METHODS for m in out["methods"]):
        raise ConfigError("Give --budget K [K ...] (landmarks a frame) or a --config with [stereo] budgets.")
    out["budgets"] = list(out["budgets"] or [])
    return out


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _check_types(table: dict[str, Any], path: str) -> None:
    """Each ``[stereo]`` value of its type: lists of integers and names, integers, a table (TOML gives any type)."""
    checks = {"budgets": (lambda v: isinstance(v, list) and all(_is_int(k) for k in v), "a list of integers, e.g. [10, 20]"),
              "methods": (lambda v: isinstance(v, list) and all(isinstance(m, str) for m in v),
                          'a list of method names, e.g. ["leverage", "uniform"]'),
              "seeds": (_is_int, "an integer"), "horizon": (_is_int, "an integer"),
              "selector_options": (lambda v: isinstance(v, dict), "a table, e.g. {epsilon = 0.2}"),
              "frames": (lambda v: v in ("0-76", "0-153"), 'the shipped KITTI 00 frames, "0-76" or "0-153"'),
              "estimator": (lambda v: v in ESTIMATORS, f"one of {', '.join(ESTIMATORS)}"),
              "estimator_options": (lambda v: isinstance(v, dict), "a table, e.g. {lag = 10}")}
    for key, value in table.items():
        ok, what = checks[key]
        if not ok(value):
            raise ConfigError(f"'{path}' [stereo]: {key} must be {what}; got {value!r}.")


def run_command(a: argparse.Namespace) -> int:
    from ..._outputs import check_output_folder
    from .writer import claimed

    out = check_output_folder(a.out)
    cfg = settings(a)  # bad settings are refused before the folder is touched
    made = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    try:
        with claimed(out):
            return _run(a, cfg, out)
    finally:
        if made and not any(out.iterdir()):
            out.rmdir()  # refused or interrupted: leave no empty folder behind


def _run(a: argparse.Namespace, cfg: dict[str, Any], out: Path) -> int:
    from ...datasets import load_kitti00, load_stereo_stream
    from .markdown import summary_markdown
    from .study import check_estimator, check_study, run_study
    from .summary import summarize
    from .writer import write_study

    taken = [name for name in OUTPUTS if (out / name).exists()]
    if taken:
        raise ConfigError(f"'{out}' already holds {taken[0]}; choose a new --out (nothing is overwritten).")
    if a.data is not None and cfg["frames"] is not None:
        raise ConfigError("--frames picks the shipped KITTI 00 frames; give it or --data, not both.")
    stream = load_stereo_stream(a.data) if a.data is not None else load_kitti00(cfg["frames"] or "0-76")
    check_study(stream, cfg["budgets"], cfg["methods"], cfg["seeds"], cfg["horizon"], cfg["selector_options"])
    check_estimator(cfg["estimator"], cfg["estimator_options"])
    bar = None  # only once everything is checked: a refusal is one line on stderr
    if not a.no_progress:
        from tqdm import tqdm

        bar = tqdm(desc="netfeat stereo", unit="run", file=sys.stderr, dynamic_ncols=True)

    def progress(done: int, total: int) -> None:
        if bar is not None:
            bar.total = total
            bar.update(done - bar.n)

    try:
        study = run_study(stream, cfg["budgets"], cfg["methods"], cfg["seeds"], cfg["horizon"], progress,
                          cfg["selector_options"], cfg["estimator"], cfg["estimator_options"])
    finally:
        if bar is not None:
            bar.close()
    summary = summarize(study, stream)
    tmp = Path(tempfile.mkdtemp(prefix=".stereo-", dir=out))
    try:
        write_study(study, summary, stream, tmp)
        for name in OUTPUTS:
            os.replace(tmp / name, out / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(summary_markdown(summary))
    print(f"wrote {out / 'summary.json'}, {out / 'stereo_ate.png'}, {out / 'trajectories'}/ "
          f"({len(study.runs)} runs in {study.wall_s:.0f} s)")
    return 0

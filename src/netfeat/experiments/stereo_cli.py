"""``netfeat stereo``: anticipatory selection on a real stereo stream (default: the shipped KITTI 00 frames).

A pair ``add_arguments(parser)`` / ``run_command(args) -> exit status`` listed by :mod:`netfeat.cli`.
Everything is written into a temporary folder beside ``--out`` and moved in at the end, so an
interrupted run leaves nothing half-written; an ``--out`` that already holds a study is refused.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from .config import read_toml
from .stereo import METHODS

#: Outputs of a study inside ``--out``.
OUTPUTS = ("summary.json", "stereo_ate.png", "trajectories")
#: Settings a ``[stereo]`` table of ``--config`` may hold, with their defaults.
DEFAULTS: dict[str, Any] = {"budgets": None, "methods": list(METHODS), "seeds": 10, "horizon": 10}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", default=None, metavar="DIR",
                   help="stream folder (stereo_factors.txt, calibration.txt, groundtruth_poses.txt, times.txt); "
                        "default: the shipped KITTI 00 frames 0-76")
    p.add_argument("--config", default=None, help="TOML file with a [stereo] table (budgets, methods, seeds, horizon); "
                                                   "flags override it (examples/kitti.toml)")
    p.add_argument("--budget", type=int, nargs="+", default=None, metavar="K", help="landmarks selected a frame (one or more)")
    p.add_argument("--method", nargs="+", default=None, choices=list(METHODS), metavar="M",
                   help=f"one or more of: {', '.join(METHODS)} (default: all four)")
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
        out.update(table)
    for key, flag in (("budgets", a.budget), ("methods", a.method), ("seeds", a.seeds), ("horizon", a.horizon)):
        if flag is not None:
            out[key] = flag
    if out["budgets"] is None and any(m != "all" for m in out["methods"]):
        raise ConfigError("Give --budget K [K ...] (landmarks a frame) or a --config with [stereo] budgets.")
    out["budgets"] = list(out["budgets"] or [])
    return out


def _write(study, stream, folder: Path) -> dict:
    from ..plotting.stereo import stereo_figure
    from ..io.trajectories import write_kitti, write_tum
    from .stereo_study import summarize

    traj = folder / "trajectories"
    traj.mkdir()
    write_tum(traj / "groundtruth.tum", stream.times, stream.truth_rotation, stream.truth_translation)
    write_kitti(traj / "groundtruth.kitti", stream.truth_rotation, stream.truth_translation)
    files = {}
    for r in study.runs:
        write_tum(traj / f"{r.name}.tum", stream.times, r.run.rotation, r.run.translation)
        write_kitti(traj / f"{r.name}.kitti", r.run.rotation, r.run.translation)
        files[r.name] = {"tum": f"trajectories/{r.name}.tum", "kitti": f"trajectories/{r.name}.kitti"}
    summary = summarize(study, stream, files)
    (folder / "summary.json").write_text(json.dumps(summary, indent=1, allow_nan=False) + "\n")
    stereo_figure(summary, folder / "stereo_ate.png")
    return summary


def _table(summary: dict) -> str:
    lines = [f"{'method':<12} {'k':>4} {'ATE m':>16} {'RPE %':>16} {'RPE deg/m':>18} {'sel ms':>7} {'est ms':>7}"]
    for m, per in summary["by_method"].items():
        for k, row in per.items():
            cells = []
            for key, fmt in (("ate_m", "{:.3f}"), ("rpe_translation_percent", "{:.2f}"), ("rpe_rotation_deg_per_m", "{:.4f}")):
                iv = row[key]
                ci = f" [{fmt.format(iv['low'])},{fmt.format(iv['high'])}]" if iv["low"] is not None else ""
                cells.append(fmt.format(iv["mean"]) + ci)
            lines.append(f"{m:<12} {k:>4} {cells[0]:>16} {cells[1]:>16} {cells[2]:>18} "
                         f"{row['selection_ms_per_frame']['mean']:7.1f} {row['estimator_ms_per_frame']['mean']:7.1f}")
    for k, row in summary["comparisons"].items():
        iv = row["ate_m"]["ratio"]
        lines.append(f"leverage / uniform ATE at k = {k}: {iv['mean']:.3f} [{iv['low']:.3f}, {iv['high']:.3f}] "
                     f"-> {row['ate_m']['verdict']}" if iv["low"] is not None else f"k = {k}: one seed")
    return "\n".join(lines)


def run_command(a: argparse.Namespace) -> int:
    from .._outputs import check_output_folder
    from ..datasets import load_kitti00, load_stereo_stream
    from .stereo_study import run_study

    out = check_output_folder(a.out)
    taken = [name for name in OUTPUTS if (out / name).exists()]
    if taken:
        raise ConfigError(f"'{out}' already holds {taken[0]}; choose a new --out (nothing is overwritten).")
    cfg = settings(a)
    stream = load_stereo_stream(a.data) if a.data is not None else load_kitti00()
    bar = None
    if not a.no_progress:
        from tqdm import tqdm

        bar = tqdm(desc="netfeat stereo", unit="run", file=sys.stderr, dynamic_ncols=True)

    def progress(done: int, total: int) -> None:
        if bar is not None:
            bar.total = total
            bar.update(done - bar.n)

    try:
        study = run_study(stream, cfg["budgets"], cfg["methods"], cfg["seeds"], cfg["horizon"], progress)
    finally:
        if bar is not None:
            bar.close()
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".stereo-", dir=out))
    try:
        summary = _write(study, stream, tmp)
        for name in OUTPUTS:
            os.replace(tmp / name, out / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(_table(summary))
    print(f"wrote {out / 'summary.json'}, {out / 'stereo_ate.png'}, {out / 'trajectories'}/ "
          f"({len(study.runs)} runs in {study.wall_s:.0f} s)")
    return 0

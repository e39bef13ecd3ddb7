"""The study's output folder: ``summary.json``, ``trajectories/`` (TUM) and ``vio_ate.png``.

:func:`write_study` only writes what :func:`~netfeat.experiments.vio.study.compute_study` and
:func:`~netfeat.experiments.vio.summary.summarize` computed.  Trajectories are TUM files
(``timestamp x y z qx qy qz qw``, stamped in seconds on the recording's clock): the causal poses
``<run>.tum`` that ``ate_m`` scores, the final estimate ``<run>_smoothed.tum``, and
``groundtruth.tum`` (positions; the shipped ground truth's attitude is unusable, so its
orientation is written as the identity), which ``evo_ape tum groundtruth.tum <run>.tum -a`` reads as
they are (translation part, SE(3) alignment).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .summary import VIOSummary, run_name

__all__ = ["OUTPUTS", "write_study", "write_trajectory"]

#: What a study writes inside ``--out``.
OUTPUTS = ("summary.json", "vio_ate.png", "trajectories")


def write_trajectory(path: Path, times: np.ndarray, R: np.ndarray | None, t: np.ndarray) -> None:
    """The one TUM writer call of the study (:func:`netfeat.io.trajectories.write_tum`, atomic; ``R`` None:
    positions only, the identity orientation)."""
    from ...io.trajectories import write_tum

    write_tum(path, times, R, t)


def write_study(folder: Path, summary: VIOSummary, results: list, stream) -> dict:
    """Write the study into ``folder`` (existing, empty); return the summary's dict."""
    from ...plotting.vio import vio_figure

    traj = folder / "trajectories"
    traj.mkdir()
    f = stream.truth_frames
    write_trajectory(traj / "groundtruth.tum", stream.times[f], None, stream.truth_position)
    for r in results:
        name = run_name(r.method, r.budget, r.seed)
        write_trajectory(traj / f"{name}.tum", stream.times, *r.causal)
        write_trajectory(traj / f"{name}_smoothed.tum", stream.times, *r.smoothed)
    out = summary.to_dict()
    (folder / "summary.json").write_text(json.dumps(out, indent=1, allow_nan=False) + "\n")
    vio_figure(out, folder / "vio_ate.png")
    return out

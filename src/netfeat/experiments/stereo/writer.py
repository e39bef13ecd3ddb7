"""The stereo study's output folder: ``summary.json``, ``stereo_ate.png`` and ``trajectories/``; writes only.

Everything it writes was computed before (:func:`~netfeat.experiments.stereo.summary.summarize`):
the writer stores the summary's JSON, draws its figure and writes every run's trajectory where
the summary says (:func:`~netfeat.experiments.stereo.summary.trajectory_files`), through
:mod:`netfeat.io.trajectories`.
"""

from __future__ import annotations

import json
from pathlib import Path

from ...io import atomic_write
from ...io.trajectories import write_kitti, write_tum
from .study import StereoStudy
from .summary import StereoSummary, trajectory_files

__all__ = ["OUTPUTS", "write_study"]

#: Outputs of a study inside its folder.
OUTPUTS = ("summary.json", "stereo_ate.png", "trajectories")


def write_study(study: StereoStudy, summary: StereoSummary, stream, folder: str | Path) -> Path:
    """Write the study's :data:`OUTPUTS` into ``folder`` (which must exist and hold none of them); returns ``folder``.

    ``trajectories/`` holds ``groundtruth.tum`` and ``.kitti`` and, per run, ``<name>.tum`` (stamped
    with the stream's times, seconds) and ``<name>.kitti``, as ``evo_ape tum`` / ``kitti`` read them.
    """
    from ...plotting.stereo import stereo_figure

    folder = Path(folder)
    traj = folder / "trajectories"
    traj.mkdir()
    write_tum(traj / "groundtruth.tum", stream.times, stream.truth_rotation, stream.truth_translation)
    write_kitti(traj / "groundtruth.kitti", stream.truth_rotation, stream.truth_translation)
    for r in study.runs:
        files = trajectory_files(r.name)
        write_tum(folder / files["tum"], stream.times, r.run.rotation, r.run.translation)
        write_kitti(folder / files["kitti"], r.run.rotation, r.run.translation)
    text = json.dumps(summary.to_json(), indent=1, allow_nan=False) + "\n"
    atomic_write(folder / "summary.json", lambda fh: fh.write(text), mode="w")
    stereo_figure(summary, folder / "stereo_ate.png")
    return folder

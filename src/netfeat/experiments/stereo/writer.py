"""The stereo study's output folder: ``summary.json``, ``stereo_ate.png`` and ``trajectories/``; writes only.

Everything it writes was computed before (:func:`~netfeat.experiments.stereo.summary.summarize`):
the writer stores the summary's JSON, draws its figure and writes every run's trajectory where
the summary says (:func:`~netfeat.experiments.stereo.summary.trajectory_files`), through
:mod:`netfeat.io.trajectories`.
"""

from __future__ import annotations

import json
from contextlib import AbstractContextManager
from pathlib import Path

from ...io import atomic_write
from ...io.trajectories import write_kitti, write_tum
from .study import StereoStudy
from .summary import StereoSummary, trajectory_files

__all__ = ["OUTPUTS", "LOCK", "write_study", "claimed"]

#: Outputs of a study inside its folder.
OUTPUTS = ("summary.json", "stereo_ate.png", "trajectories")
#: The lock file a study holds in its folder while it computes and writes (flock: released if it dies).
LOCK = ".netfeat-stereo.lock"


def claimed(folder: Path) -> AbstractContextManager[None]:
    """Hold ``folder`` for one study: a second ``netfeat stereo`` into it is refused at once, before any work
    (two studies moving their outputs into one folder left a summary naming files of the other).

    ``folder`` must exist.  :func:`netfeat._outputs.folder_lock` on :data:`LOCK` (flock; released if the
    process dies); the refusal is an :class:`~netfeat._outputs.OutputError` naming the folder.
    """
    from ..._outputs import folder_lock

    return folder_lock(folder, LOCK, busy=f"Another netfeat stereo is writing into '{folder}'; wait for it or choose "
                                          "another --out.")


def write_study(study: StereoStudy, summary: StereoSummary, stream, folder: str | Path) -> Path:
    """Write the study's :data:`OUTPUTS` into ``folder`` (which must exist and hold none of them); returns ``folder``.

    ``trajectories/`` holds ``groundtruth.tum`` and ``.kitti`` (of the estimated frames) and, per run, ``<name>.tum`` (stamped
    with the stream's times, seconds) and ``<name>.kitti``, as ``evo_ape tum`` / ``kitti`` read them.

    Parameters
    ----------
    study : StereoStudy
        The study.
    summary : StereoSummary
        Its summary.
    stream : StereoStream
        Its stream.
    folder : str or pathlib.Path
        An existing folder holding none of :data:`OUTPUTS`.

    Returns
    -------
    pathlib.Path
        ``folder``.
    """
    from ...plotting.stereo import stereo_figure

    folder = Path(folder)
    traj = folder / "trajectories"
    traj.mkdir()
    f = study.runs[0].run.frames  # the estimated frames, those of every run (KITTI files have no stamps)
    write_tum(traj / "groundtruth.tum", stream.times[f], stream.truth_rotation[f], stream.truth_translation[f])
    write_kitti(traj / "groundtruth.kitti", stream.truth_rotation[f], stream.truth_translation[f])
    for r in study.runs:
        files = trajectory_files(r.name)
        write_tum(folder / files["tum"], stream.times[r.run.frames], r.run.rotation, r.run.translation)
        write_kitti(folder / files["kitti"], r.run.rotation, r.run.translation)
    text = json.dumps(summary.to_json(), indent=1, allow_nan=False) + "\n"
    atomic_write(folder / "summary.json", lambda fh: fh.write(text), mode="w")
    stereo_figure(summary, folder / "stereo_ate.png")
    return folder

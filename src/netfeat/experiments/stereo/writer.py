"""The stereo study's output folder: ``summary.json``, ``stereo_ate.png`` and ``trajectories/``; writes only.

Everything it writes was computed before (:func:`~netfeat.experiments.stereo.summary.summarize`):
the writer stores the summary's JSON, draws its figure and writes every run's trajectory where
the summary says (:func:`~netfeat.experiments.stereo.summary.trajectory_files`), through
:mod:`netfeat.io.trajectories`.
"""

from __future__ import annotations

import json
import os
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from ...errors import ConfigError
from ...io import atomic_write
from ...io.trajectories import write_kitti, write_tum
from .study import StereoStudy
from .summary import StereoSummary, trajectory_files

__all__ = ["OUTPUTS", "LOCK", "write_study", "claimed"]

#: Outputs of a study inside its folder.
OUTPUTS = ("summary.json", "stereo_ate.png", "trajectories")
#: The lock file a study holds in its folder while it computes and writes (flock: released if it dies).
LOCK = ".netfeat-stereo.lock"


@contextmanager
def claimed(folder: Path) -> Iterator[None]:
    """Hold ``folder`` for one study: a second ``netfeat stereo`` into it is refused at once, before any work
    (two studies moving their outputs into one folder left a summary naming files of the other).

    ``folder`` must exist.  The lock file is removed when the study ends, while still locked; a study that
    locked a file just removed sees that the path no longer names its file and locks the new one.
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no lock
        yield
        return
    path = folder / LOCK
    while True:
        fh = open(path, "a")
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.close()
            raise ConfigError(f"Another netfeat stereo is writing into '{folder}'; wait for it or choose another --out.") from None
        try:
            ours = os.path.samestat(os.fstat(fh.fileno()), os.stat(path))
        except FileNotFoundError:
            ours = False
        if ours:
            break
        fh.close()
    try:
        yield
    finally:
        try:
            path.unlink()
        except OSError:
            pass
        fh.close()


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

"""Trajectories in TUM format, for evo and other SLAM evaluation tools.

A TUM trajectory file has one pose per line,

    timestamp x y z qx qy qz qw

with the orientation as a unit quaternion, scalar last.  netfeat's states are positions
only, so every pose gets the identity orientation ``0 0 0 1``; ``evo_ape tum truth.txt
estimate.txt`` (translation part, the default) then reads the files unchanged and its APE
RMSE is the RMS over the steps of ``||x_hat_k - x_k||`` for that robot
(:func:`position_rmse`).  The files are written by :func:`netfeat.io.trajectories.write_tum`
(with ``R=None``: positions only).

Numbers are written in the shortest form that reads back as the same float64 (Python's
``repr``), so evo sees bit-for-bit the arrays netfeat had.

Examples
--------
>>> import numpy as np, tempfile, pathlib
>>> folder = pathlib.Path(tempfile.mkdtemp())
>>> t = np.arange(3.0)
>>> truth = np.zeros((3, 2, 3))
>>> paths = write_team_trajectories(folder, t, {"leverage": truth}, {"leverage": truth + 0.5})
>>> [p.name for p in paths["leverage"]]
['leverage_robot00.txt', 'leverage_robot01.txt']
>>> paths["leverage_truth"][1].name, paths["leverage_truth"][1].read_text().splitlines()[2]
('leverage_truth_robot01.txt', '1.0 0.0 0.0 0.0 0 0 0 1')

Every method has its own truth: in the case study the loop is closed (the control is computed
from the estimate), so each method's robots move differently and an estimate is only compared with
the truth of its own run.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Mapping

import numpy as np

from ..errors import InputError
from ..io.trajectories import write_tum
from ..validation import check_array

__all__ = ["write_team_trajectories", "position_rmse", "TRUTH", "trajectory_filename"]

#: Suffix of the true trajectories: ``<method>_truth_robotNN.txt`` beside ``<method>_robotNN.txt``.
TRUTH = "truth"

#: Method names become file-name prefixes: letters, digits, ``-``, ``_`` and ``.`` only.
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


def _check_timestamps(timestamps, steps: int) -> np.ndarray:
    t = check_array(timestamps, "timestamps", ndim=1)
    if len(t) != steps:
        raise InputError(f"'timestamps' has {len(t)} entries but the trajectory has {steps} steps; give one per step.")
    if np.any(np.diff(t) <= 0):
        raise InputError("'timestamps' must be strictly increasing (evo associates poses by time stamp).")
    return t


def trajectory_filename(method: str, robot: int, robots: int) -> str:
    """``{method}_robot{i:02d}.txt``, zero-padded to the width of the largest robot index (at least 2)."""
    width = max(2, len(str(robots - 1)))
    return f"{method}_robot{robot:0{width}d}.txt"


def write_team_trajectories(
    folder: str | os.PathLike,
    timestamps,
    truth,
    estimates: Mapping[str, np.ndarray],
) -> dict[str, list[Path]]:
    """Write every robot's true and estimated trajectories, one TUM file per robot and method.

    Files are ``leverage_robot03.txt`` and its truth ``leverage_truth_robot03.txt``, ... (see
    :func:`trajectory_filename`), so that ``evo_ape tum leverage_truth_robot03.txt
    leverage_robot03.txt`` compares robot 3's leverage-selection estimate with its own truth.

    Parameters
    ----------
    folder : str or path-like
        Output folder (created if missing).
    timestamps : (T,) float array
        Strictly increasing time stamps of the steps.
    truth : mapping of str to (T, N, 3) float arrays, or one (T, N, 3) float array
        True positions per method name (every method of ``estimates``), or one array that is every
        method's truth (an open-loop simulation).
    estimates : mapping of str to (T, N, 3) float arrays
        Estimated positions per method name (letters, digits, ``-``, ``_``, ``.``; not ``"truth"``
        and not ending in ``"_truth"``).

    Returns
    -------
    dict of str to list of pathlib.Path
        ``{method: [robot 0, ..., robot N-1], method + "_truth": [...], ...}``.
    """
    if not isinstance(truth, Mapping):
        truth = {name: truth for name in estimates}
    est: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    shape = None
    for name, value in estimates.items():
        if not isinstance(name, str) or not _NAME.match(name):
            raise InputError(
                f"Method name {name!r} cannot be a file-name prefix; use letters, digits, '-', '_' or '.'."
            )
        if name == TRUTH or name.endswith("_" + TRUTH):
            raise InputError(f"Method name {name!r}: '{TRUTH}' and names ending in '_{TRUTH}' are reserved for the "
                             "true trajectories; rename that method.")
        if name not in truth:
            raise InputError(f"No truth for method {name!r}; give truth as one array or one per method.")
        x = check_array(truth[name], f"truth[{name!r}]", ndim=3)
        if x.shape[2] != 3:
            raise InputError(f"'truth[{name!r}]' must have shape (T, N, 3); got {x.shape} instead.")
        shape = shape or x.shape
        est[name] = (check_array(x, f"truth[{name!r}]", shape=shape),
                     check_array(value, f"estimates[{name!r}]", shape=shape))
    if shape is None:
        return {}
    T, N, _ = shape
    t = _check_timestamps(timestamps, T)
    out_dir = Path(folder)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths: dict[str, list[Path]] = {}
    for name, (x, xh) in est.items():
        paths[name] = [write_tum(out_dir / trajectory_filename(name, i, N), t, None, xh[:, i]) for i in range(N)]
        tn = f"{name}_{TRUTH}"
        paths[tn] = [write_tum(out_dir / trajectory_filename(tn, i, N), t, None, x[:, i]) for i in range(N)]
    return paths


def position_rmse(truth, estimate) -> np.ndarray:
    """Per-robot RMS over the steps of the position error ``||x_hat_k^i - x_k^i||``, (N,) float array.

    This is what ``evo_ape`` reports as the RMSE of the translation part without alignment.

    Examples
    --------
    >>> import numpy as np
    >>> position_rmse(np.zeros((2, 1, 3)), np.array([[[3.0, 4.0, 0.0]], [[0.0, 0.0, 0.0]]]))
    array([3.53553391])
    """
    x = check_array(truth, "truth", ndim=3)
    xh = check_array(estimate, "estimate", shape=x.shape)
    err = np.linalg.norm(xh - x, axis=-1)  # (T, N)
    return np.sqrt(np.mean(err**2, axis=0))

"""File formats: selection problems (``netfeat-problem-v1`` to ``-v3``), trajectories, and atomic writes.

* :mod:`netfeat.io.problem_files`: :func:`save_problem`, :func:`load_problem` and the format constants;
* :mod:`netfeat.io._v3`: v3's low-rank factor members and their one bounded reader (mapped only on request).
* :mod:`netfeat.io.trajectories`: TUM, KITTI and EuRoC trajectory files (read and write, one error type).

docs/formats.md describes every format.
"""

from .problem_files import (
    FACTOR_FORMAT_VERSION,
    FORMAT_VERSION,
    READ_VERSIONS,
    SCENE_KEYS,
    SPARSE_FORMAT_VERSION,
    atomic_write,
    load_problem,
    save_problem,
)

__all__ = ["save_problem", "load_problem", "FORMAT_VERSION", "SPARSE_FORMAT_VERSION", "FACTOR_FORMAT_VERSION",
           "READ_VERSIONS", "SCENE_KEYS", "atomic_write"]

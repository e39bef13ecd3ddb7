"""``netfeat-problem-v1`` and ``-v2`` files (.npz): save, load and validate selection problems.

A problem with a dense prior is written as v1 (unchanged); one with a sparse prior as v2,
which differs only in how the three matrices are stored: instead of ``prior`` (n, n),
``prior_data`` (nnz,), ``prior_indices`` (nnz,), ``prior_indptr`` (n+1,) and ``prior_shape``
(2,) hold it as CSR arrays (``format_version`` = 2), and likewise ``dynamics_*`` and
``network_*`` when present.  Both versions load, with the same validation.  Version 3
(``save_problem(..., version=3)``, :mod:`netfeat.io._v3`) stores each feature's block as a
low-rank factor where that is smaller and exact (members read by one bounded reader, mapped only on request); docs/formats.md
describes all three.

Keys of v1 (float64 / int64 / bool):

* ``format_version`` = 1; ``prior`` (n, n) = ``H_tilde``;
* ``feature_ptr`` (m+1,), ``feature_index`` (sum s_f,): sorted state indices each ``H^f`` touches;
* ``feature_block_ptr`` (m+1,), ``feature_block`` (sum s_f^2,): ``H^f`` on its support, row-major;
* optional ``feature_id`` (m,), ``feature_probability`` (m,);
* scene keys when the problem comes from a scene: ``dynamics`` (n, n), ``network`` (n, n),
  ``positions`` (M+1, N, 3), ``camera_rotation`` (M+1, N, 3, 3), ``camera_offset`` (N, 3),
  ``landmarks`` (m, 3), ``visible`` (m, M+1, N), ``sigma_vision`` (scalar or (N,)),
  ``initial_covariance`` (3N, 3N), ``process_noise`` (3, 3) or (3N, 3N), ``transition`` (3, 3),
  ``alpha``, ``beta``.

Writing is atomic: a temporary file in the target folder is renamed over the target.
"""

from __future__ import annotations

import os
import tempfile
import zipfile
from pathlib import Path
from typing import Any, cast

import numpy as np
import scipy.sparse as sp

from .._outputs import OutputError, check_output_file, describe_os_error
from ..errors import InputError, ProblemFileError
from ..features import FeatureSet
from ..problem import Problem, check_problem
from ..validation import check_csr_arrays, check_path, mark_checked
from ._v3 import V3_FEATURE_KEYS, factor_arrays, factors_from_arrays, read_members

__all__ = ["save_problem", "load_problem", "FORMAT_VERSION", "SPARSE_FORMAT_VERSION", "FACTOR_FORMAT_VERSION",
           "READ_VERSIONS", "SCENE_KEYS", "atomic_write"]

FORMAT_VERSION = 1
#: ``netfeat-problem-v2``: the prior (and dynamics, network) as CSR arrays.
SPARSE_FORMAT_VERSION = 2
#: ``netfeat-problem-v3``: each feature's block as a factor ``G_f`` (``H^f = G_f^T G_f``) where that
#: is smaller and exact; members stored uncompressed, read (mapped on request) on load (docs/formats.md).
FACTOR_FORMAT_VERSION = 3
#: Versions :func:`load_problem` reads.
READ_VERSIONS = (FORMAT_VERSION, SPARSE_FORMAT_VERSION, FACTOR_FORMAT_VERSION)
_CSR_PARTS = ("data", "indices", "indptr", "shape")
SCENE_KEYS = (
    "dynamics", "network", "positions", "camera_rotation", "camera_offset", "landmarks", "visible",
    "sigma_vision", "initial_covariance", "process_noise", "transition", "alpha", "beta",
)
_OPTIONAL = ("feature_id", "feature_probability")


def atomic_write(path: str | os.PathLike, write, mode: str = "wb") -> Path:
    """Call ``write(fileobj)`` on a temporary file beside ``path``, then rename it over ``path``.

    An interrupted write leaves no partial file at ``path``.  Only a regular file or a new path is
    written (:func:`netfeat._outputs.check_output_file`); an operating-system error (a full disk)
    becomes an :class:`~netfeat._outputs.OutputError` naming the path.

    Parameters
    ----------
    path : str or os.PathLike
        The file to write: a regular file or a new path.
    write : callable
        ``write(fileobj)`` writes the contents.
    mode : str
        The temporary file's mode (``"wb"`` or ``"w"``).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    OutputError
        When ``path`` is not a regular file or a new path, or the write fails.
    """
    path = check_output_file(path)
    folder = path.parent if str(path.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise OutputError(f"Cannot write '{path}': {describe_os_error(exc)}.") from None
    try:
        with os.fdopen(fd, mode) as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; give the file ordinary permissions
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError):
            raise OutputError(f"Cannot write '{path}': {describe_os_error(exc)}.") from None
        raise
    return path


def _put_matrix(arrays: dict, key: str, value) -> None:
    if sp.issparse(value):
        A = sp.csr_matrix(value)
        arrays[f"{key}_data"] = A.data.astype(np.float64)
        arrays[f"{key}_indices"] = A.indices.astype(np.int64)
        arrays[f"{key}_indptr"] = A.indptr.astype(np.int64)
        arrays[f"{key}_shape"] = np.array(A.shape, dtype=np.int64)
    else:
        arrays[key] = value


def save_problem(path: str | os.PathLike, problem: Problem, version: int | None = None) -> Path:
    """Write ``problem`` as a ``netfeat-problem-v1`` .npz file, or v2 when its prior is sparse (atomically).

    ``version=3`` writes ``netfeat-problem-v3``: the matrices as v1 or v2 do, each feature's
    block as its low-rank factor where smaller and exact (:mod:`netfeat.io._v3`).

    Parameters
    ----------
    path : str or os.PathLike
        The ``.npz`` file to write.
    problem : Problem
        The problem.
    version : {1, 2, 3}, optional
        The format; by default v1 for a dense prior and v2 for a sparse one.

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    InputError
        For a value that is not a :class:`Problem` or an unknown version.
    """
    check_problem(problem, "save_problem")
    if version not in (None, FORMAT_VERSION, SPARSE_FORMAT_VERSION, FACTOR_FORMAT_VERSION):
        raise InputError(f"Unknown problem-file version {version!r}; write 1, 2 (by the prior's kind) or 3.")
    fs = problem.features
    assert fs.ids is not None  # FeatureSet always sets ids
    arrays: dict[str, np.ndarray | np.generic] = {
        "format_version": np.int64(SPARSE_FORMAT_VERSION if problem.is_sparse else FORMAT_VERSION),
        "feature_ptr": fs.ptr,
        "feature_index": fs.index,
        "feature_id": fs.ids,
    }
    if version != FACTOR_FORMAT_VERSION:  # v3 stores factors instead (a factored set builds no block for it)
        arrays.update(feature_block_ptr=fs.block_ptr, feature_block=fs.block)
    _put_matrix(arrays, "prior", problem.prior)
    if fs.probability is not None:
        arrays["feature_probability"] = fs.probability
    if problem.dynamics is not None:
        _put_matrix(arrays, "dynamics", problem.dynamics)
    if problem.network is not None:
        _put_matrix(arrays, "network", problem.network)
    for key, value in (problem.scene or {}).items():
        if key in SCENE_KEYS:
            v = np.asarray(value)
            arrays[key] = v.astype(bool) if key == "visible" else v.astype(np.float64)
    if version == FACTOR_FORMAT_VERSION:
        arrays.update(format_version=np.int64(FACTOR_FORMAT_VERSION), **factor_arrays(fs))
    # cast: numpy's stub gives savez a keyword ``allow_pickle: bool``, which mypy matches against
    # every entry of ``**arrays``; the keys here are array names only.
    return atomic_write(path, lambda fh: np.savez(fh, **cast(dict[str, Any], arrays)))


def _get(data, key: str, path) -> np.ndarray:
    try:
        return data[key]
    except KeyError:
        raise ProblemFileError(f"'{path}' has no '{key}' array; it is not a complete netfeat-problem-v1 file.") from None
    except (zipfile.BadZipFile, EOFError, OSError, ValueError) as exc:
        raise ProblemFileError(f"'{path}': array '{key}' is unreadable ({exc}); the file is truncated or corrupt.") from None


def _get_csr(data, key: str, path) -> sp.csr_matrix:
    """A CSR matrix from ``{key}_data``, ``_indices``, ``_indptr``, ``_shape``, through the one CSR validator."""
    d, i, p, shp = (_get(data, f"{key}_{part}", path) for part in _CSR_PARTS)
    try:
        return check_csr_arrays(d, i, p, shp, key, label="{name}_{part}")
    except InputError as exc:
        raise ProblemFileError(f"'{path}': {exc}") from None


#: The dtype kind of each array a file may hold ("f" where not listed).
_KINDS = {"feature_ptr": "i", "feature_index": "i", "feature_block_ptr": "i", "feature_id": "i", "feature_factor_rows": "i",
          "feature_factor_ptr": "i", "visible": "b"}


def _check_dtype(key: str, arr: np.ndarray, kind: str, path) -> np.ndarray:
    names = {"f": "float64", "i": "int64", "b": "bool"}
    ok = arr.dtype.kind == kind or (kind == "f" and arr.dtype.kind in "iu") or (kind == "i" and arr.dtype.kind == "u")
    if not ok:
        raise ProblemFileError(f"'{path}': '{key}' has dtype {arr.dtype}; expected {names[kind]}.")
    return arr


def load_problem(path: str | os.PathLike, validate: bool = True, mmap: bool = False) -> Problem:
    """Read and validate a ``netfeat-problem-v1``, ``-v2`` or ``-v3`` file.

    A v3 file's factored blocks stay factors (``FeatureSet.from_factors``): whole blocks are built
    only when a consumer asks for them, and only blocks stored whole are PSD-checked.  Its
    members are read into memory, each bounded by the size the zip records for it
    (:func:`netfeat.io._v3.read_members`); ``mmap=True`` maps those of 1 MiB or more instead,
    which is lighter but makes the problem depend on the file: another program truncating it
    while the problem lives kills the process (SIGBUS).  v1 and v2 files are always read.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    validate : bool
        Check the matrices (symmetry, positive semi-definiteness) as :class:`Problem` does.
    mmap : bool
        Map a v3 file's large members instead of reading them.

    Returns
    -------
    Problem
        The problem the file holds.

    Raises
    ------
    ProblemFileError
        The file is missing, truncated, foreign, of another version or inconsistent; the
        message says which key is wrong.
    """
    try:
        path = check_path(path, "problem file")
    except InputError as exc:
        raise ProblemFileError(str(exc)) from None
    if not path.is_file():
        raise ProblemFileError(f"Problem file '{path}' does not exist.")
    _check_declared_size(path)
    try:
        data = np.load(path, allow_pickle=False)
    except (zipfile.BadZipFile, EOFError, OSError, ValueError) as exc:
        raise ProblemFileError(f"'{path}' is not a netfeat-problem-v1 file (not a readable .npz: {exc}).") from None
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise ProblemFileError(f"'{path}' is a single .npy array, not a netfeat-problem-v1 .npz file.")
    with data:
        if "format_version" not in data.files:
            raise ProblemFileError(f"'{path}' has no 'format_version'; it is not a netfeat-problem-v1 file.")
        version = _get(data, "format_version", path)
        # An integer scalar only: int() of a text or NaN version would raise a bare ValueError.
        if version.shape != () or version.dtype.kind not in "iu" or int(version) not in READ_VERSIONS:
            raise ProblemFileError(
                f"'{path}' has format_version {version.tolist()}; this netfeat reads versions "
                f"{', '.join(map(str, READ_VERSIONS))}."
            )
        if int(version) != FACTOR_FORMAT_VERSION:
            arr = _read_arrays(data, set(data.files), int(version), path)
    if int(version) == FACTOR_FORMAT_VERSION:  # members mapped, not read through the zip reader
        members = read_members(path, mmap=bool(mmap))
        arr = _read_arrays(members, set(members), FACTOR_FORMAT_VERSION, path)
    return _build_problem(arr, path, validate)


def _matrix(data, names: set, key: str, version: int, path, required: bool):
    """``key`` as a dense array (v1, v3) or a checked CSR matrix (v2, v3), or None when absent and optional."""
    if version != SPARSE_FORMAT_VERSION and key in names:
        return _check_dtype(key, _get(data, key, path), "f", path)
    if version != FORMAT_VERSION and (required or f"{key}_data" in names):
        A = _get_csr(data, key, path)
        mark_checked(A)  # checked and copied once here: Problem adopts it as it is
        return A
    return _get(data, key, path) if required else None  # a missing v1 'prior' raises


def _read_arrays(data, names: set, version: int, path) -> dict:
    """Every array of a problem file, dtype-checked, with the matrices dense or CSR; ``version`` in ``arr``."""
    feature_keys = ("feature_ptr", "feature_index") + (
        V3_FEATURE_KEYS if version == FACTOR_FORMAT_VERSION else ("feature_block_ptr", "feature_block"))
    arr: dict[str, Any] = {"version": version, "prior": _matrix(data, names, "prior", version, path, required=True)}
    keys = feature_keys + tuple(k for k in _OPTIONAL + SCENE_KEYS if k in names and k not in ("dynamics", "network"))
    arr.update({k: _get(data, k, path) for k in keys})
    for k in keys:  # after every read: a missing key is named before a wrong dtype
        _check_dtype(k, arr[k], _KINDS.get(k, "f"), path)
    for key in ("dynamics", "network"):
        arr[key] = _matrix(data, names, key, version, path, required=False)
    return arr


def _build_problem(arr: dict, path: Path, validate: bool) -> Problem:
    """The :class:`Problem` of arrays from :func:`_read_arrays`, validated as ``validate`` says."""
    prior = arr["prior"]
    if len(prior.shape) != 2 or prior.shape[0] != prior.shape[1]:
        raise ProblemFileError(f"'{path}': 'prior' must be a square (n, n) array; got shape {prior.shape}.")
    n = prior.shape[0]
    try:
        ids, prob = arr.get("feature_id"), arr.get("feature_probability")
        if arr["version"] == FACTOR_FORMAT_VERSION:  # factored blocks are G^T G: PSD by construction, checked for layout
            fs = FeatureSet.from_factors(n, arr["feature_ptr"], arr["feature_index"], factors_from_arrays(arr), ids=ids,
                                         probability=prob, validate=validate, copy=False)
        else:
            fs = FeatureSet(n, arr["feature_ptr"], arr["feature_index"], arr["feature_block_ptr"], arr["feature_block"],
                            ids=ids, probability=prob, validate=validate, copy=False)
        scene = {k: arr[k] for k in SCENE_KEYS if k in arr and k not in ("dynamics", "network")}
        _check_scene(scene, n, len(fs))
        problem = Problem(prior, fs, dynamics=arr["dynamics"], network=arr["network"], scene=scene or None, validate=validate)
        if validate and problem.dynamics is not None and problem.network is not None:
            _check_parts_sum(problem)
    except ProblemFileError:
        raise
    except InputError as exc:
        raise ProblemFileError(f"'{path}': {exc}") from None
    return problem


def _check_parts_sum(problem: Problem) -> None:
    """``prior = dynamics + network`` to 1e-9 of the prior's largest entry (dense stays dense)."""
    P, D, N_ = problem.prior, problem.dynamics, problem.network
    assert D is not None and N_ is not None  # called with both parts
    if not any(sp.issparse(x) for x in (P, D, N_)):
        bad = np.max(np.abs(D + N_ - P)) > 1e-9 * max(1.0, float(np.max(np.abs(P))))
    else:
        diff = abs(sp.csr_matrix(D) + sp.csr_matrix(N_) - sp.csr_matrix(P))
        bad = bool(diff.nnz) and float(diff.max()) > 1e-9 * max(1.0, float(abs(P).max()))
    if bad:
        raise InputError("'prior' must equal 'dynamics' + 'network'.")


def _check_declared_size(path: Path) -> None:
    """Refuse a file whose .npy headers declare more than this machine's memory, or more data than
    their members hold (read without loading: the headers and the zip's directory only)."""
    from .._memory import check_fits, npz_array_bytes

    try:
        sizes = npz_array_bytes(path)
        with zipfile.ZipFile(path) as z:
            stored = {i.filename[:-4]: i.file_size for i in z.infolist() if i.filename.endswith(".npy")}
    except (zipfile.BadZipFile, OSError, EOFError, ValueError):
        return  # not a readable zip: np.load below says so
    if sizes:
        big = max(sizes, key=sizes.__getitem__)
        check_fits(sum(sizes.values()), f"Loading '{path}' (its headers declare {len(sizes)} arrays, '{big}' the largest)",
                   "The file is corrupt or was made for a larger machine.")
    for name, nbytes in sizes.items():  # a member holds its header and its data: never fewer bytes than the data
        if nbytes > stored.get(name, nbytes):
            raise ProblemFileError(f"'{path}': array '{name}': its header declares {nbytes} bytes of data, but the "
                                   f"member holds {stored[name]} bytes; the file is corrupt.")


def _check_scene(scene: dict, n: int, m: int) -> None:
    if not scene:
        return
    pos = scene.get("positions")
    if pos is None:
        return
    if pos.ndim != 3 or pos.shape[2] != 3:
        raise InputError(f"'positions' must have shape (M+1, N, 3); got {pos.shape}.")
    K, N, _ = pos.shape
    if 3 * N * K != n:
        raise InputError(f"'positions' has M+1 = {K} steps and N = {N} robots, so n should be {3 * N * K}, but the prior is {n} x {n}.")
    expect = {
        "camera_rotation": (K, N, 3, 3), "camera_offset": (N, 3), "landmarks": (m, 3), "visible": (m, K, N),
        "initial_covariance": (3 * N, 3 * N), "transition": (3, 3), "alpha": (), "beta": (),
    }
    for k, shape in expect.items():
        if k in scene and scene[k].shape != shape:
            raise InputError(f"'{k}' must have shape {shape}; got {scene[k].shape}.")
    if "process_noise" in scene and scene["process_noise"].shape not in ((3, 3), (3 * N, 3 * N)):
        raise InputError(f"'process_noise' must have shape (3, 3) or ({3 * N}, {3 * N}); got {scene['process_noise'].shape}.")
    if "sigma_vision" in scene and scene["sigma_vision"].shape not in ((), (N,)):
        raise InputError(f"'sigma_vision' must be a scalar or have shape ({N},); got {scene['sigma_vision'].shape}.")
    for k, v in scene.items():
        if v.dtype.kind == "f" and not np.all(np.isfinite(v)):
            raise InputError(f"'{k}' contains non-finite values.")

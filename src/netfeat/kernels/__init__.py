"""Compiled kernels (numba) of the inner loops, with the numpy path as their fallback.

The backend is chosen once per process:

* ``NETFEAT_KERNELS=numpy`` selects the numpy path (the reference the kernels are tested
  against, and the comparison of ``netfeat bench``);
* ``NETFEAT_KERNELS=numba`` (or unset) selects the compiled kernels when numba imports, and
  falls back to numpy, silently, when it does not;
* any other value is refused (:class:`~netfeat.errors.InputError`) on first use.

Kernels are compiled on first call with ``@njit(cache=True)``, once per machine: the machine code
is cached in a user cache folder (:func:`cache_folder`: ``NUMBA_CACHE_DIR`` when set, else
``$XDG_CACHE_HOME/netfeat/numba``, by default ``~/.cache/netfeat/numba``), shared by every later
process and worker, which load it instead of compiling.  When no cache folder is writable they
compile without a cache; a damaged cache (an index that does not parse, empty or truncated data
files) is emptied and the kernels compiled again, and a write that fails (a full disk) says once
which file it could not write (:func:`netfeat.kernels._jit.guard_cache`); neither fails a call.  :func:`warm_up` compiles (or loads) every kernel and
says how long that took, so benchmarks report it apart from the steady state.
"""

from __future__ import annotations

import importlib
import os
import time
from contextlib import contextmanager
from functools import lru_cache
from types import ModuleType
from typing import Iterator

from ..errors import InputError
from .protocols import GreedyKernels, SchurKernels, ScoreKernels, StackedKernels, VisionKernels

__all__ = ["backend", "numba_kernels", "stacked_kernels", "vision_kernels", "score_kernels", "greedy_kernels",
           "schur_kernels", "VisionKernels", "ScoreKernels", "StackedKernels", "GreedyKernels", "SchurKernels",
           "compiled", "warm_up", "using", "cache_folder",
           "check_backend", "ENV", "BACKENDS",
           "MODULES", "STACKED_MIN_PER_SIZE"]

#: The backends: the compiled kernels and the numpy path.
BACKENDS = ("numba", "numpy")
_OVERRIDE: list[str] = []  # set by :func:`using`

#: Environment variable naming the backend: ``numba`` (default) or ``numpy``.
ENV = "NETFEAT_KERNELS"


def cache_folder() -> str:
    """The kernels' cache folder: ``NUMBA_CACHE_DIR`` when set, else ``$XDG_CACHE_HOME/netfeat/numba``
    (``~/.cache/netfeat/numba`` when ``XDG_CACHE_HOME`` is unset or not absolute, as the XDG spec says).

    Returns
    -------
    str
        The folder.
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return os.environ["NUMBA_CACHE_DIR"]
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    base = xdg if os.path.isabs(xdg) else os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "netfeat", "numba")


def check_backend() -> str:
    """The backend :data:`ENV` names (``numba`` when unset), or an InputError, before any work starts.

    Returns
    -------
    str
        ``"numba"`` or ``"numpy"``.

    Raises
    ------
    InputError
        When :data:`ENV` names another backend.
    """
    choice = os.environ.get(ENV, "").strip().lower() or "numba"
    if choice not in BACKENDS:
        raise InputError(f"{ENV}={choice!r} is not a kernel backend; set it to one of: {', '.join(BACKENDS)} (or unset it).")
    return choice


@lru_cache(maxsize=None)
def _load() -> ModuleType | None:
    if check_backend() == "numpy":
        return None
    # One cache per machine, in the user's cache folder; workers inherit the variable.  Set before
    # numba reads it (at its import), and in numba's config where numba is already imported.
    os.environ["NUMBA_CACHE_DIR"] = cache_folder()
    import sys

    if "numba" in sys.modules:
        sys.modules["numba"].config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]
    try:
        from . import _compiled
    except ImportError:  # numba missing or broken: the numpy path
        return None
    return _compiled


#: The kernel modules beside ``_compiled`` (:func:`compiled`); :func:`warm_up` compiles them too.
MODULES = ("_vision", "_scores", "_greedy", "_schur")

#: Feature sets with at least this many features per support size (on average) keep their blocks
#: stacked by size, for the per-size kernels of ``_compiled``: they read each stack as one stream.
#: Below, the vision blocks and the dense scores take one pass over the flat layout
#: (``_vision``, ``_scores``), which reads the blocks out of storage order but saves a call per
#: size.  Measured at n = 630: the flat pass made the scores of the 2,500-candidate bench problem
#: (69 features a size) 1.1x to 1.4x slower, and the vision term of a case-study window
#: (62 features, 44 sizes) about 2.5x faster.
STACKED_MIN_PER_SIZE = 8


@lru_cache(maxsize=None)
def _module(name: str) -> ModuleType:
    return importlib.import_module(f"{__name__}.{name}")


def compiled(name: str) -> ModuleType | None:
    """The compiled kernel module ``name`` (one of :data:`MODULES`), or None on the numpy path.

    For tests and :func:`warm_up`, which walk the modules by name; the library's callers use the
    typed accessors (:func:`vision_kernels`, :func:`score_kernels`, :func:`stacked_kernels`,
    :func:`greedy_kernels`, :func:`schur_kernels`), whose attributes mypy checks.

    Parameters
    ----------
    name : str
        One of :data:`MODULES`.

    Returns
    -------
    module or None
        The compiled module.
    """
    if name not in MODULES:
        raise InputError(f"Unknown kernel module {name!r}; choose one of: {', '.join(MODULES)}.")
    return None if numba_kernels() is None else _module(name)


def stacked_kernels() -> StackedKernels | None:
    """The per-size kernels over blocks stacked by support size (``_compiled``), or None on the numpy path.

    Returns
    -------
    StackedKernels or None
        The compiled module.
    """
    if numba_kernels() is None:
        return None
    from . import _compiled

    return _compiled


def vision_kernels() -> VisionKernels | None:
    """A case-study window's vision blocks in one compiled pass (``_vision``), or None on the numpy path.

    Returns
    -------
    VisionKernels or None
        The compiled module.
    """
    if numba_kernels() is None:
        return None
    from . import _vision

    return _vision


def score_kernels() -> ScoreKernels | None:
    """The dense scores' scatter and traces over the flat layout (``_scores``), or None on the numpy path.

    Returns
    -------
    ScoreKernels or None
        The compiled module.
    """
    if numba_kernels() is None:
        return None
    from . import _scores

    return _scores


def greedy_kernels() -> GreedyKernels | None:
    """The compiled kernels of greedy log det selection (``_greedy``), or None on the numpy path.

    Returns
    -------
    GreedyKernels or None
        The compiled module.
    """
    if numba_kernels() is None:
        return None
    from . import _greedy

    return _greedy


def schur_kernels() -> SchurKernels | None:
    """Greedy log det of features in factor form (``_schur``), or None on the numpy path.

    Returns
    -------
    SchurKernels or None
        The compiled module.
    """
    if numba_kernels() is None:
        return None
    from . import _schur

    return _schur


def backend() -> str:
    """``"numba"`` or ``"numpy"``: the backend in use (from :data:`ENV`, read once, or :func:`using`).

    Returns
    -------
    str
        ``"numba"`` or ``"numpy"``.
    """
    return "numpy" if numba_kernels() is None else "numba"


def numba_kernels() -> ModuleType | None:
    """The module of compiled kernels, or None on the numpy path.

    Returns
    -------
    module or None
        The compiled module.
    """
    if _OVERRIDE and _OVERRIDE[-1] == "numpy":
        return None
    return _load()


@contextmanager
def using(name: str) -> Iterator[str]:
    """Run a block on backend ``name`` (``"numba"`` or ``"numpy"``), for side-by-side benchmarks.

    ``"numba"`` where numba is missing (or :data:`ENV` says ``numpy``) still runs the numpy
    path; the name it yields is the backend actually in use.

    Parameters
    ----------
    name : {"numba", "numpy"}
        The backend to run the block on.

    Yields
    ------
    str
        The backend actually in use.

    Raises
    ------
    InputError
        For an unknown backend name.

    Examples
    --------
    >>> from netfeat import kernels
    >>> with kernels.using("numpy") as name:
    ...     name
    'numpy'
    """
    if name not in BACKENDS:
        raise InputError(f"Unknown kernel backend {name!r}; choose one of: {', '.join(BACKENDS)}.")
    _OVERRIDE.append(name)
    try:
        yield backend()
    finally:
        _OVERRIDE.pop()


def warm_up() -> dict[str, float | str | bool]:
    """Compile (or load from the cache) every kernel; ``{"backend", "seconds", "cached"}``.

    ``seconds`` is the first-call price, which a benchmark reports apart from its steady-state
    timings; ``cached`` says whether the kernels have an on-disk cache.

    Returns
    -------
    dict
        ``{"backend": str, "seconds": float, "cached": bool}``.
    """
    mod = _load()
    if mod is None:
        return {"backend": "numpy", "seconds": 0.0, "cached": False}
    t0 = time.perf_counter()
    mods = [mod] + [_module(name) for name in MODULES]
    for m in mods:
        m.warm_up()
    return {"backend": "numba", "seconds": time.perf_counter() - t0, "cached": all(m.JIT.cached for m in mods)}

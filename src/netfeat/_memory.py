"""Memory a request needs, estimated before anything is allocated, against what the machine has.

A request past the machine's available memory is refused with both figures, e.g.
``needs 26.8 GiB; this machine has 23 GiB available``, instead of climbing until a
``MemoryError`` traceback (or the kernel's OOM killer) ends it.

* :func:`available_bytes`: ``MemAvailable`` of ``/proc/meminfo``, lowered to the cgroup's
  ``memory.max`` less its ``memory.current`` where a container sets one; elsewhere
  ``os.sysconf`` physical pages (an over-estimate, so nothing valid is refused).
* :func:`npz_array_bytes`: the size each array of an ``.npz`` declares in its ``.npy`` header,
  read with :mod:`numpy.lib.format` without loading the data.
* :func:`check_fits`: the refusal.  A reading is reused for :data:`RECENT_READING_S` seconds by
  requests under :data:`RECENT_READING_SHARE` of it (a loop scoring a small window per step
  then reads ``/proc`` and the cgroup files about once a second, not once a call).
"""

from __future__ import annotations

import os
import time
import zipfile
from pathlib import Path

import numpy as np

from .errors import InputError

__all__ = ["MemoryRequestError", "available_bytes", "check_fits", "format_bytes", "npz_array_bytes",
           "dense_problem_bytes", "check_scores_memory"]


class MemoryRequestError(InputError):
    """A request needs more memory than this machine has available."""


def format_bytes(n: float) -> str:
    """``28776591360`` -> ``'26.8 GiB'`` (binary units)."""
    for unit, scale in (("EiB", 2**60), ("PiB", 2**50), ("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20),
                        ("KiB", 2**10)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}" if not 100 <= n / scale < 1e6 else f"{n / scale:.0f} {unit}"
    return f"{int(n)} B"


def _cgroup_room() -> int | None:
    try:
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if limit == "max":
            return None
        used = int(Path("/sys/fs/cgroup/memory.current").read_text().strip())
        return max(0, int(limit) - used)
    except (OSError, ValueError):
        return None


def available_bytes() -> int:
    """Bytes this process can still allocate without swapping (see module docstring)."""
    avail = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                avail = int(line.split()[1]) * 1024
                break
    except (OSError, ValueError, IndexError):
        avail = None
    if avail is None:
        try:
            avail = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
        except (ValueError, OSError, AttributeError):
            return 2**62  # unknown: refuse nothing
    room = _cgroup_room()
    return min(avail, room) if room is not None else avail


#: Seconds a reading of :func:`available_bytes` serves later requests in :func:`check_fits` ...
RECENT_READING_S = 1.0
#: ... that need at most this share of it (a larger one reads again).
RECENT_READING_SHARE = 0.25

_recent: list = [None]  # (the available_bytes function read, time.monotonic(), bytes), or None


def check_fits(nbytes: float, what: str, hint: str = "") -> None:
    """Raise :class:`MemoryRequestError` when ``nbytes`` exceeds :func:`available_bytes`.

    Parameters
    ----------
    nbytes : float
        Estimated peak of the request.
    what : str
        What needs it, for the message (``"a dense (63000, 63000) prior and its two parts"``).
    hint : str
        What to do instead, appended to the message.
    """
    now, last = time.monotonic(), _recent[0]
    if (last is not None and last[0] is available_bytes and now - last[1] < RECENT_READING_S
            and nbytes <= RECENT_READING_SHARE * last[2]):
        return  # far below a reading of a moment ago
    avail = available_bytes()
    _recent[0] = (available_bytes, now, avail)
    if nbytes > avail:
        raise MemoryRequestError(f"{what} needs {format_bytes(nbytes)}; this machine has {format_bytes(avail)} "
                                 f"available. {hint}".rstrip())


def dense_problem_bytes(n: int, copies: int = 3) -> int:
    """Bytes of ``copies`` dense (n, n) float64 matrices (a problem's prior, ``H_bar`` and network term)."""
    return copies * 8 * int(n) * int(n)


#: (n, k) float64 arrays the sketch holds at its peak: the probes Q^T, their band-ordered copy Z,
#: W^T = L^-T Q^T and H_tilde W^T.
SKETCH_PROBE_COPIES = 4


def check_scores_memory(n: int, solver: str, sketch_size: int | None, sparse: bool) -> None:
    """Refuse leverage scores whose dense matrices or sketch probes cannot fit, before any is made.

    * ``"dense"``: ``H(Theta)`` as one dense (n, n) float64 copy inverted in place, plus the dense
      copy of a sparse prior (``dense_prior``): one or two (n, n) arrays.
    * ``"sketch"``: ``SKETCH_PROBE_COPIES`` (n, k) float64 arrays (the band factor comes on top).
    """
    if solver == "dense":
        copies = 2 if sparse else 1
        check_fits(dense_problem_bytes(n, copies),
                   f"The dense solver on n = {n} states ({copies} dense ({n}, {n}) float64 "
                   f"{'copies' if copies > 1 else 'copy'} of H(Theta){' and the sparse prior' if sparse else ''})",
                   "Use --solver sparse or sketch (solver='sparse' or 'sketch').")
    elif solver == "sketch" and sketch_size is not None:
        check_fits(SKETCH_PROBE_COPIES * 8 * int(n) * int(sketch_size),
                   f"The sketch with k = {sketch_size} probes on n = {n} states ({SKETCH_PROBE_COPIES} ({n}, "
                   f"{sketch_size}) float64 arrays)", "Lower --sketch-size (sketch_size; default 64).")


def npz_array_bytes(path: str | os.PathLike) -> dict[str, int]:
    """Declared size in bytes of each array of an ``.npz``, from its headers only (no data read).

    Members whose header cannot be read are left out (the loader reports them).
    """
    sizes: dict[str, int] = {}
    with zipfile.ZipFile(path) as zf:
        for info in zf.infolist():
            if not info.filename.endswith(".npy"):
                continue
            try:
                with zf.open(info) as fh:
                    version = np.lib.format.read_magic(fh)
                    if version == (1, 0):
                        shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
                    elif version == (2, 0):
                        shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
                    else:
                        continue
            except (ValueError, OSError, EOFError, zipfile.BadZipFile, SyntaxError, TypeError):
                continue
            count = 1
            for d in shape:
                count *= int(d)
            sizes[info.filename[:-4]] = count * dtype.itemsize
    return sizes

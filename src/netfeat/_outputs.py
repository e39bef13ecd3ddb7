"""Output paths and output streams: what netfeat agrees to write onto, checked before work starts.

* :func:`check_output_file` accepts a regular file or a new path in an existing, writable
  folder.  It refuses an empty path, a symbolic link (netfeat never writes through one
  silently), a directory, a device node, a FIFO and a socket: :func:`netfeat.io.atomic_write`
  renames a temporary file over its target, which would replace a device such as
  ``/dev/full`` with an ordinary file.
* :func:`check_output_folder` accepts an existing folder or a new one whose nearest existing
  parent is a writable folder.
* Writability is probed by creating (and removing) a temporary file, so a read-only mount or
  ``/proc`` is refused even for root, before a long computation runs.
* :func:`stdout_is_open` tells the command line whether standard output exists at all
  (``netfeat ... >&-``): the output would be lost, which is an error, not exit status 0.
"""

from __future__ import annotations

import os
import stat
import tempfile
from pathlib import Path

from .errors import InputError

__all__ = ["OutputError", "check_output_file", "check_output_folder", "stdout_is_open", "describe_os_error"]


class OutputError(InputError):
    """An output path or stream netfeat must not or cannot write to."""


def _as_path(path, what: str) -> Path:
    """``path`` through :func:`netfeat._validation.check_path`, its refusal an :class:`OutputError`."""
    from ._validation import check_path

    try:
        return check_path(path, what)
    except InputError as exc:
        raise OutputError(str(exc)) from None


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISREG(mode):
        return "a regular file"
    return "a file of unknown kind"


def describe_os_error(exc: OSError) -> str:
    """``strerror`` of an OSError (``No space left on device``), without its errno prefix."""
    return exc.strerror or str(exc)


def _probe_folder(folder: Path, what: str, target: Path) -> None:
    try:
        fd, tmp = tempfile.mkstemp(prefix=".netfeat-probe.", dir=folder)
    except OSError as exc:
        raise OutputError(f"Cannot write {what} '{target}': the folder '{folder}' is not writable "
                          f"({describe_os_error(exc)}).") from None
    os.close(fd)
    os.unlink(tmp)


def check_output_file(path: str | os.PathLike, what: str = "output") -> Path:
    """Check that ``path`` may be written as a file; return it as a Path.

    Parameters
    ----------
    path : str or PathLike
        Target of a write.
    what : str
        How messages name it (``"-o"``, ``"--json"``).

    Raises
    ------
    OutputError
        The path is empty, a symbolic link, a directory, device, FIFO or socket, or its folder is
        missing or not writable.
    """
    if isinstance(path, str) and path == "":
        raise OutputError(f"The {what} path is empty; name a file to write.")
    p = _as_path(path, what)
    try:
        st = os.lstat(p)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise OutputError(f"Cannot write {what} '{p}': {describe_os_error(exc)}.") from None
    if st is not None:
        if stat.S_ISLNK(st.st_mode):
            raise OutputError(f"{what} '{p}' is a symbolic link; netfeat does not write through links. "
                              "Name the file itself.")
        if not stat.S_ISREG(st.st_mode):
            raise OutputError(f"Cannot write {what} '{p}': it is {_kind(st.st_mode)}, not a regular file. "
                              "Name a regular file or a new path.")
    folder = p.parent if str(p.parent) else Path(".")
    if not folder.is_dir():
        raise OutputError(f"Cannot write {what} '{p}': the folder '{folder}' does not exist.")
    _probe_folder(folder, what, p)
    return p


def check_output_folder(path: str | os.PathLike, what: str = "--out") -> Path:
    """Check that ``path`` is, or can be created as, a writable folder; return it as a Path.

    Nothing is created: the nearest existing ancestor must be a writable folder.
    """
    if isinstance(path, str) and path == "":
        raise OutputError(f"The {what} folder is empty; name a folder.")
    p = _as_path(path, what)
    probe = p
    while True:
        try:
            st = os.stat(probe)
        except FileNotFoundError:
            if probe.parent == probe:
                raise OutputError(f"Cannot create {what} '{p}': no part of it exists.") from None
            probe = probe.parent if str(probe.parent) else Path(".")
            continue
        except OSError as exc:
            raise OutputError(f"Cannot use {what} '{p}': {describe_os_error(exc)}.") from None
        break
    if not stat.S_ISDIR(st.st_mode):
        where = "it" if probe == p else f"'{probe}'"
        raise OutputError(f"Cannot use {what} '{p}': {where} is {_kind(st.st_mode)}, not a folder.")
    _probe_folder(probe, what, p)
    return p


def stdout_is_open() -> bool:
    """False when the process was started with standard output closed (``>&-``)."""
    import sys

    if sys.stdout is None:
        return False
    try:
        os.fstat(1)
    except OSError:
        return False
    return True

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
* :func:`folder_lock` claims a folder for one writer (flock, released when the process dies);
  :class:`StagedOutputs` claims it and fills it all at once: files are written into a hidden
  staging folder inside it and moved into place together when complete (a marker file last),
  so an interrupted or refused command leaves the folder as it was.
"""

from __future__ import annotations

import os
import shutil
import stat
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator, Sequence

from .errors import InputError

__all__ = ["OutputError", "check_output_file", "check_output_folder", "stdout_is_open", "describe_os_error",
           "folder_lock", "StagedOutputs"]


class OutputError(InputError):
    """An output path or stream netfeat must not or cannot write to."""


def _as_path(path, what: str) -> Path:
    """``path`` through :func:`netfeat.validation.check_path`, its refusal an :class:`OutputError`."""
    from .validation import check_path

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


@contextmanager
def folder_lock(folder: Path, name: str = ".netfeat.lock", busy: str | None = None) -> Iterator[None]:
    """Hold ``folder/name`` locked (flock, exclusive): a second writer gets :class:`OutputError` at once.

    The lock dies with the process (a kill -9 leaves no stale lock).  The lock file is removed when
    the block ends, while still locked; a writer that locked a file just removed (it opened it before
    the removal) sees that the path no longer names its file and locks the new one, so two writers
    never both hold the lock.  ``busy`` is the refusal's message (default: names the folder).
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no lock
        yield
        return
    path = folder / name
    while True:
        try:
            fh = open(path, "a")
        except OSError as exc:
            raise OutputError(f"Cannot lock '{folder}': {describe_os_error(exc)}.") from None
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.close()
            raise OutputError(busy or f"Another netfeat process is writing to '{folder}'; wait for it or choose "
                              "another folder.") from None
        try:
            ours = os.path.samestat(os.fstat(fh.fileno()), os.stat(path))
        except FileNotFoundError:
            ours = False
        if ours:
            break
        fh.close()  # the writer before removed it as it ended: lock the file at the path now
    try:
        yield
    finally:
        try:
            path.unlink()
        except OSError:
            pass  # already gone, or a read-only folder: the empty file stays
        fh.close()


class StagedOutputs:
    """Claim ``folder`` before work starts and fill it all at once (a context manager).

    On entering: the folder is checked (:func:`check_output_folder`) and made if missing, locked
    (:func:`folder_lock`, so a second command into it is refused up front), and a hidden staging
    folder ``folder/.staging-*`` is made.  Write every output under :attr:`stage`, then call
    :meth:`commit`: each entry of the stage replaces its namesake in ``folder`` (a file by one
    rename; a folder by renaming the old one aside, the new one in, and removing the old), the
    ``last`` names after all others.  Leaving the block without :meth:`commit` (an error, Ctrl-C)
    removes the stage, and the folder too when this claim made it and it is still empty.

    Parameters
    ----------
    folder : str or PathLike
    what : str
        How messages name the folder (``"--out"``).
    refuse : sequence of str
        Names that must not exist in ``folder`` already (nothing is overwritten); checked under
        the lock, so two commands cannot both pass.
    lock_name : str
        The lock file's name in ``folder``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp()) / "out"
    >>> with StagedOutputs(d) as out:
    ...     _ = (out.stage / "a.txt").write_text("a")
    ...     _ = (out.stage / "summary.json").write_text("{}")
    ...     out.commit(last=["summary.json"])
    >>> sorted(p.name for p in d.iterdir())
    ['a.txt', 'summary.json']
    """

    def __init__(self, folder: str | os.PathLike, what: str = "--out", refuse: Sequence[str] = (),
                 lock_name: str = ".netfeat.lock") -> None:
        self.folder = check_output_folder(folder, what)
        self.what, self.refuse, self.lock_name = what, tuple(refuse), lock_name
        self.stage = self.folder  # set on entering
        self._made = False
        self._committed = False
        self._lock = folder_lock(self.folder, lock_name)

    def __enter__(self) -> "StagedOutputs":
        try:
            self.folder.mkdir(parents=True)
            self._made = True
        except FileExistsError:
            pass
        except OSError as exc:
            raise OutputError(f"Cannot create {self.what} '{self.folder}': {describe_os_error(exc)}.") from None
        try:
            self._lock.__enter__()
            taken = [n for n in self.refuse if os.path.lexists(self.folder / n)]
            if taken:
                raise OutputError(f"'{self.folder}' already holds {taken[0]}; choose a new {self.what} "
                                  "(nothing is overwritten).")
            self.stage = Path(tempfile.mkdtemp(prefix=".staging-", dir=self.folder))
        except BaseException:
            self._release()
            raise
        return self

    def commit(self, last: Sequence[str] = ()) -> None:
        """Move every entry of :attr:`stage` into the folder, the ``last`` names after the others."""
        names = sorted(p.name for p in self.stage.iterdir())
        for name in [n for n in names if n not in last] + [n for n in last if n in names]:
            src, dst = self.stage / name, self.folder / name
            if src.is_dir() and not src.is_symlink() and os.path.lexists(dst):
                old = Path(tempfile.mkdtemp(prefix=".old-", dir=self.folder)) / name
                os.rename(dst, old)  # the old folder aside, the new one in: never half of each
                os.rename(src, dst)
                shutil.rmtree(old.parent, ignore_errors=True)
            else:
                os.replace(src, dst)
        self._committed = True

    def _release(self) -> None:
        if self.stage != self.folder:
            shutil.rmtree(self.stage, ignore_errors=True)
        self._lock.__exit__(None, None, None)
        if self._made and not self._committed:
            try:
                self.folder.rmdir()  # only when empty: what others put there stays
            except OSError:
                pass

    def __exit__(self, *exc) -> None:
        self._release()

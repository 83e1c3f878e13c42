"""Atomic output files: a file is either its old content or the complete new one.

Every output file of baxter-lfd (``.npz``, ``.json``, ``.png``, ``.rrd``) is written through
:class:`AtomicFile` / :func:`atomic_output`: to a hidden temporary file
(``.<name>.<random>.tmp``) in the destination directory, fsynced, and renamed onto the
destination with :func:`os.replace`, so the destination either keeps its old content or holds
the complete new file, never a partial one. On any exception (``KeyboardInterrupt`` included)
the temporary file is removed.

File mode: the temporary file is created with ``os.open(..., 0o666)``, so the kernel applies the
process's umask (or a directory's default ACL) exactly as for any file opened with
:func:`open`: the result is ``0o666 & ~umask`` (0644 with umask 022), not :func:`tempfile.mkstemp`'s
0600. That mode is read back with :func:`os.fstat` and set again just before the rename, in case
a writer replaced the file. This learns the umask without races: reading it with
``os.umask(0); os.umask(old)`` would set the process-wide umask to 0 for a moment, during which
another thread could create a world-writable file, and ``/proc/self/status`` exists only on Linux.

Destinations (:func:`output_path`, checked when a writer starts and again just before the
rename; the command line checks every output this way before any work): a destination that
does not exist is created; an existing regular file is replaced. Anything else that exists is
refused with a one-line :class:`InvalidInputError` and left as it is: a directory, a device
node (``/dev/null``), a FIFO, a socket. A symbolic link is followed when it leads to an
existing regular file: that file is replaced (the temporary file goes next to it) and the link
is kept; every other link (dangling, to a directory, a device, a FIFO, or a ``/proc`` link such
as ``/proc/self/fd/1`` that names no file) is refused, never replaced by a regular file. The
destination's directory must exist and be writable (``os.access``; a read-only file system
counts as not writable).
"""

from __future__ import annotations

import contextlib
import os
import secrets
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from .errors import InvalidInputError

__all__ = ["AtomicFile", "atomic_output", "output_path"]


def _write_error(path: Path, exc: OSError) -> InvalidInputError:
    """``cannot write <destination>: <reason>``, never naming the temporary file."""
    reason = exc.strerror or str(exc) or type(exc).__name__
    return InvalidInputError(f"cannot write {path}: {reason}")


def _kind(mode: int) -> str:
    """What a non-regular file is, for a message."""
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISLNK, "a symbolic link")):
        if test(mode):
            return name
    return "a special file"                                     # pragma: no cover - door, port, ...


#: Directories whose links name open file descriptors (``/proc/self/fd/1``, ``/dev/stdout``),
#: not files: writing "through" one would rename over whatever that descriptor is open on.
_DESCRIPTOR_DIRS = ("/proc", "/dev/fd")


def _link_target(path: Path) -> Path:
    """The regular file the symbolic link ``path`` leads to, else :class:`InvalidInputError`."""
    hop = path
    for _ in range(40):                                         # the kernel's own limit on a chain
        if not os.path.islink(hop):
            break
        where = os.path.realpath(hop.parent)
        if any(where == d or where.startswith(d + os.sep) for d in _DESCRIPTOR_DIRS):
            what = "it" if hop == path else str(hop)
            raise InvalidInputError(f"cannot write {path}: {what} is a link to an open file descriptor, "
                                    "not to a file name")
        hop = Path(where) / os.readlink(hop)
    try:
        info = os.stat(path)                                    # follows the link
    except FileNotFoundError:
        raise InvalidInputError(f"cannot write {path}: it is a symbolic link to {os.readlink(path)}, "
                                "which does not exist") from None
    except OSError as exc:                                      # a loop, a link in an unreadable directory
        raise _write_error(path, exc) from None
    if not stat.S_ISREG(info.st_mode):
        if stat.S_ISDIR(info.st_mode):
            raise InvalidInputError(f"cannot write {path}: it is a symbolic link to a directory")
        raise InvalidInputError(f"cannot write {path}: it is a symbolic link to {_kind(info.st_mode)}, "
                                "not a regular file")
    real = Path(os.path.realpath(path))
    try:
        same = os.path.samestat(info, os.lstat(real))
    except OSError:
        same = False
    if not same:                                                # /proc/<pid>/fd/<n> of a deleted file
        raise InvalidInputError(f"cannot write {path}: it is a symbolic link that names no file "
                                f"({os.readlink(path)})")
    return real


def _destination(path: Path) -> Path:
    """The file a write of ``path`` replaces (``path``, or the regular file a symbolic link leads
    to), after the checks of :func:`output_path`."""
    try:
        info: os.stat_result | None = os.lstat(path)
    except (FileNotFoundError, NotADirectoryError):             # new, or the parent is missing or a file
        info = None
    except OSError as exc:                                      # an unsearchable parent, a too long name
        raise _write_error(path, exc) from None
    target = path
    if info is not None:
        if stat.S_ISLNK(info.st_mode):
            target = _link_target(path)
        elif stat.S_ISDIR(info.st_mode):
            raise InvalidInputError(f"cannot write {path}: it is a directory")
        elif not stat.S_ISREG(info.st_mode):
            raise InvalidInputError(f"cannot write {path}: it is {_kind(info.st_mode)}, not a regular file; "
                                    "it is left as it is")
    directory = target.parent
    if not directory.is_dir():
        if directory.exists():
            raise InvalidInputError(f"cannot write {path}: {directory} is not a directory")
        raise InvalidInputError(f"cannot write {path}: directory {directory} does not exist")
    effective = {"effective_ids": True} if os.access in os.supports_effective_ids else {}
    if not os.access(directory, os.W_OK | os.X_OK, **effective):
        reason = "permission denied"
        with contextlib.suppress(OSError, AttributeError):
            if os.statvfs(directory).f_flag & os.ST_RDONLY:
                reason = "read-only file system"
        raise InvalidInputError(f"cannot write {path}: directory {directory} is not writable ({reason})")
    return target


def output_path(path: str | os.PathLike) -> Path:
    """``path`` as a :class:`Path` if a file can be written there, else one-line :class:`InvalidInputError`.

    Refused (see the module docstring): an empty name; an existing directory, device node,
    FIFO or socket; a symbolic link that does not lead to an existing regular file; a missing
    parent directory, a parent that is a file, a parent that is not writable. Nothing is
    created or changed. The command line calls this for every output before any work.
    """
    if os.fspath(path) in ("", b""):
        raise InvalidInputError("empty output file name")
    path = Path(os.fsdecode(path))
    _destination(path)
    return path


class AtomicFile:
    """An output file written under a temporary name next to ``path`` and renamed onto it.

    ``AtomicFile(path)`` checks the destination (see :func:`output_path`) and creates the
    temporary file :attr:`tmp` next to the file it will replace (:attr:`target`: ``path``, or
    the regular file a symbolic link ``path`` leads to) with the usual file mode (module
    docstring). With ``open_file=True`` :attr:`file` is that file opened for binary writing; with
    ``open_file=False`` it is ``None`` and another writer fills :attr:`tmp` by name (the
    rerun recording streams into it). :meth:`commit` fsyncs, sets the mode and renames;
    :meth:`discard` removes the temporary file. Both are idempotent and only the first of
    them acts. An :class:`OSError` while creating, writing or renaming becomes
    ``InvalidInputError("cannot write <path>: <reason>")``.
    """

    def __init__(self, path: str | os.PathLike, *, open_file: bool = True) -> None:
        self.path = output_path(path)
        #: The file the rename replaces (``path`` or the regular file its symbolic link leads to).
        self.target = _destination(self.path)
        self.file: IO[bytes] | None = None
        self._done = False
        flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
        for _ in range(100):
            tmp = self.target.parent / f".{self.target.name}.{secrets.token_hex(4)}.tmp"
            try:
                fd = os.open(tmp, flags, 0o666)
            except FileExistsError:
                continue
            except OSError as exc:
                raise _write_error(self.path, exc) from None
            break
        else:                                                   # pragma: no cover - 100 name clashes
            raise InvalidInputError(f"cannot write {self.path}: no free temporary file name")
        self.tmp = tmp
        try:
            self.mode = stat.S_IMODE(os.fstat(fd).st_mode)        # 0o666 & ~umask, set by the kernel
            if not open_file and not self.mode & stat.S_IWUSR:    # the other writer reopens it by name
                os.fchmod(fd, self.mode | stat.S_IWUSR)
            if open_file:
                self.file = os.fdopen(fd, "wb")
            else:
                os.close(fd)
        except BaseException as exc:
            with contextlib.suppress(OSError):
                os.close(fd)
            self.discard()
            if isinstance(exc, OSError):
                raise _write_error(self.path, exc) from None
            raise

    def commit(self) -> None:
        """Flush and fsync the temporary file, set its mode, check the destination again (it
        may have become a FIFO or a device since) and rename it onto :attr:`target`."""
        if self._done:
            return
        try:
            if self.file is not None:
                self.file.flush()
                os.fsync(self.file.fileno())
                self.file.close()
            else:
                fd = os.open(self.tmp, os.O_RDWR | getattr(os, "O_BINARY", 0))
                try:
                    os.fsync(fd)
                finally:
                    os.close(fd)
            os.chmod(self.tmp, self.mode)
            if _destination(self.path) != self.target:      # the link was changed meanwhile
                raise InvalidInputError(f"cannot write {self.path}: it was changed while being written")
            os.replace(self.tmp, self.target)
        except BaseException as exc:
            self.discard()
            if isinstance(exc, OSError):
                raise _write_error(self.path, exc) from None
            raise
        self._done = True

    def discard(self) -> None:
        """Close and remove the temporary file; :attr:`path` is left as it was."""
        if self._done:
            return
        self._done = True
        if self.file is not None:
            with contextlib.suppress(OSError):
                self.file.close()
        with contextlib.suppress(OSError):
            os.unlink(self.tmp)


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike) -> Iterator[IO[bytes]]:
    """``with atomic_output(path) as handle: handle.write(...)``: write ``path`` atomically.

    Yields the temporary file opened for binary writing; on leaving the block normally the file
    is committed (fsync, mode ``0o666 & ~umask``, rename onto ``path``), on any exception it
    is removed and the exception re-raised (an :class:`OSError` as
    ``InvalidInputError("cannot write <path>: <reason>")``). See :class:`AtomicFile`.
    """
    target = AtomicFile(path)
    try:
        yield target.file
    except BaseException as exc:
        target.discard()
        if isinstance(exc, OSError):
            raise _write_error(target.path, exc) from None
        raise
    target.commit()

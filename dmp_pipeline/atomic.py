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


def output_path(path: str | os.PathLike) -> Path:
    """``path`` as a :class:`Path` if a file can be created there, else one-line :class:`InvalidInputError`:
    an empty name, an existing directory, a missing parent directory or a parent that is a file."""
    if os.fspath(path) in ("", b""):
        raise InvalidInputError("empty output file name")
    path = Path(os.fsdecode(path))
    if path.is_dir():
        raise InvalidInputError(f"cannot write {path}: it is a directory")
    directory = path.parent
    if not directory.is_dir():
        if directory.exists():
            raise InvalidInputError(f"cannot write {path}: {directory} is not a directory")
        raise InvalidInputError(f"cannot write {path}: directory {directory} does not exist")
    return path


class AtomicFile:
    """An output file written under a temporary name next to ``path`` and renamed onto it.

    ``AtomicFile(path)`` checks the destination (see :func:`output_path`) and creates the
    temporary file :attr:`tmp` with the usual file mode (module docstring). With
    ``open_file=True`` :attr:`file` is that file opened for binary writing; with
    ``open_file=False`` it is ``None`` and another writer fills :attr:`tmp` by name (the
    rerun recording streams into it). :meth:`commit` fsyncs, sets the mode and renames;
    :meth:`discard` removes the temporary file. Both are idempotent and only the first of
    them acts. An :class:`OSError` while creating, writing or renaming becomes
    ``InvalidInputError("cannot write <path>: <reason>")``.
    """

    def __init__(self, path: str | os.PathLike, *, open_file: bool = True) -> None:
        self.path = output_path(path)
        self.file: IO[bytes] | None = None
        self._done = False
        flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
        for _ in range(100):
            tmp = self.path.parent / f".{self.path.name}.{secrets.token_hex(4)}.tmp"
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
        """Flush and fsync the temporary file, set its mode and rename it onto :attr:`path`."""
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
            os.replace(self.tmp, self.path)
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

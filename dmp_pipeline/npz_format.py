"""Versioned ``.npz`` files: the ``format``/``version`` fields every baxter-lfd ``.npz`` carries.

Every ``.npz`` written by baxter-lfd carries two scalar fields, ``format`` (a string naming what
the file holds, e.g. ``"baxter-lfd/demoset"``) and ``version`` (an int64 schema version), so
that a foreign or stale file is refused with a clear one-line message instead of being
half-understood. The schema of each format (its other keys) is documented by the module that
owns it (:mod:`dmp_pipeline.demos`, :mod:`dmp_pipeline.trajectory`, :mod:`dmp_pipeline.models`,
:mod:`cli.artifacts`); files are written atomically by :func:`dmp_pipeline.atomic.atomic_output`.
Arrays are stored without pickles and never loaded with ``allow_pickle``.
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import atomic_output
from .errors import InvalidInputError

__all__ = ["load_npz_checked", "require_keys", "save_npz_atomic"]

#: Leading bytes of a zip archive (an ``.npz`` is one) and of a ``.npy`` array.
_ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")
_NPY_MAGIC = b"\x93NUMPY"


def save_npz_atomic(path: str | os.PathLike, fmt: str, version: int, arrays: dict[str, Any]) -> None:
    """Write ``arrays`` plus ``format``/``version`` to ``path`` atomically (:func:`atomic_output`).

    ``path`` either keeps its old content or holds the complete new file, never a partial
    one. The path is used exactly as given (no ``.npz`` suffix is appended).
    """
    payload = {"format": np.array(fmt), "version": np.array(version, dtype=np.int64)}
    for key, value in arrays.items():
        if key in payload:
            raise InvalidInputError(f"reserved key {key!r} in npz payload")
        payload[key] = np.asarray(value)
    with atomic_output(path) as handle:
        np.savez(handle, **payload)


def _not_npz_reason(path: Path) -> str | None:
    """Why ``path`` is no ``.npz`` archive at all (empty, text, other bytes), or None if it starts
    like a zip archive or a ``.npy`` array."""
    with path.open("rb") as handle:
        head = handle.read(4096)
    if not head:
        return "the file is empty"
    if head.startswith(_ZIP_MAGIC) or head.startswith(_NPY_MAGIC):
        return None
    try:
        text = head.decode("utf-8")
    except UnicodeDecodeError as exc:
        if exc.start < len(head) - 4:                    # not just a character cut at 4096 bytes
            return "binary data without the zip signature"
        text = head[: exc.start].decode("utf-8")
    if not all(c.isprintable() or c.isspace() for c in text):
        return "binary data without the zip signature"
    return "JSON text" if text.lstrip().startswith(("{", "[")) else "text"


def _load_error(exc: BaseException) -> str:
    """numpy's reason for refusing a file, on one line and without its advice to unpickle."""
    message = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    if "pickle" in message:
        return "it holds pickled Python objects, which are never loaded"
    return message


def load_npz_checked(path: str | os.PathLike, fmt: str, max_version: int) -> dict[str, np.ndarray]:
    """Read a file written by :func:`save_npz_atomic`, checking kind and version.

    Returns a dict of arrays (fully loaded, the file is closed). Raises
    :class:`InvalidInputError` (one line, naming ``path``) for a missing file, a directory, a
    file that is no ``.npz`` archive at all (``not a .npz file``), a damaged or truncated one
    (``not a readable .npz file``), a foreign one, or one written by a newer schema version.
    """
    path = Path(path)
    if path.is_dir():
        raise InvalidInputError(f"{path}: is a directory, expected a .npz file")
    if not path.is_file():
        raise InvalidInputError(f"{path}: no such file")
    try:
        reason = _not_npz_reason(path)
    except OSError as exc:
        raise InvalidInputError(f"{path}: cannot read the file ({exc.strerror or exc})") from None
    if reason is not None:
        raise InvalidInputError(f"{path}: not a .npz file ({reason}, not a readable .npz archive)")
    try:
        loaded = np.load(path, allow_pickle=False)
        if isinstance(loaded, np.lib.npyio.NpzFile):
            with loaded as data:
                arrays = {key: data[key] for key in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise InvalidInputError(f"{path}: not a readable .npz file ({_load_error(exc)})") from None
    if not isinstance(loaded, np.lib.npyio.NpzFile):
        raise InvalidInputError(f"{path}: not a {fmt} file (a plain .npy array, not an .npz archive)")
    found = arrays.get("format")
    if found is None or found.shape != () or str(found) != fmt:
        what = "no 'format' field" if found is None else f"format {str(found)!r}"
        raise InvalidInputError(f"{path}: not a {fmt} file ({what})")
    version = arrays.get("version")
    if version is None or version.shape != () or not np.issubdtype(version.dtype, np.integer):
        raise InvalidInputError(f"{path}: missing or malformed 'version' field")
    if int(version) < 1 or int(version) > max_version:
        raise InvalidInputError(
            f"{path}: {fmt} version {int(version)} is not supported (this build reads 1..{max_version})"
        )
    return arrays


def require_keys(arrays: dict[str, np.ndarray], keys: list[str], path: str | os.PathLike) -> None:
    """Raise :class:`InvalidInputError` naming the first key missing from ``arrays``."""
    for key in keys:
        if key not in arrays:
            raise InvalidInputError(f"{path}: corrupted file, field {key!r} is missing")

"""Atomic, versioned ``.npz`` files: write to a temporary file, then rename.

Every ``.npz`` written by baxter-lfd carries two scalar string fields,
``format`` (what the file holds, e.g. ``"baxter-lfd/demoset"``) and
``version`` (an integer schema version), so that a foreign or stale file is
refused with a clear message instead of being half-understood.
"""

from __future__ import annotations

import os
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InvalidInputError


def save_npz_atomic(path: str | os.PathLike, fmt: str, version: int, arrays: dict[str, Any]) -> None:
    """Write ``arrays`` plus ``format``/``version`` to ``path`` atomically.

    The data are written to a temporary file in the destination directory and
    moved into place with :func:`os.replace`, so ``path`` either keeps its old
    content or holds the complete new file, never a partial one. The path is
    used exactly as given (no ``.npz`` suffix is appended).
    """
    path = Path(path)
    if path.is_dir():
        raise InvalidInputError(f"cannot write {path}: it is a directory")
    directory = path.parent if str(path.parent) else Path(".")
    if not directory.is_dir():
        raise InvalidInputError(f"cannot write {path}: directory {directory} does not exist")
    payload = {"format": np.array(fmt), "version": np.array(version, dtype=np.int64)}
    for key, value in arrays.items():
        if key in payload:
            raise InvalidInputError(f"reserved key {key!r} in npz payload")
        payload[key] = np.asarray(value)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "wb") as handle:
            np.savez(handle, **payload)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp_name, path)
    except BaseException:
        if os.path.exists(tmp_name):
            os.unlink(tmp_name)
        raise


def load_npz_checked(path: str | os.PathLike, fmt: str, max_version: int) -> dict[str, np.ndarray]:
    """Read a file written by :func:`save_npz_atomic`, checking kind and version.

    Returns a dict of arrays (fully loaded, the file is closed). Raises
    :class:`InvalidInputError` for a missing, unreadable, corrupted or foreign
    file, or one written by a newer schema version.
    """
    path = Path(path)
    if not path.is_file():
        raise InvalidInputError(f"{path}: no such file")
    try:
        loaded = np.load(path, allow_pickle=False)
        if not isinstance(loaded, np.lib.npyio.NpzFile):
            raise InvalidInputError(f"{path}: not a {fmt} file (a plain .npy array, not an .npz archive)")
        with loaded as data:
            arrays = {key: data[key] for key in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise InvalidInputError(f"{path}: not a readable .npz file ({exc})") from None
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

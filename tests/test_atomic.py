"""The one atomic writer of every output file (dmp_pipeline.atomic.atomic_output / AtomicFile):
normal file mode (0o666 & ~umask, not mkstemp's 0600), nothing left behind on any exception,
one-line errors that name the destination, never the temporary file."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest

from cli import artifacts
from dmp_pipeline import DemoSet, InvalidInputError, Trajectory
from dmp_pipeline.atomic import AtomicFile, atomic_output
from dmp_pipeline.npz_format import load_npz_checked, save_npz_atomic

posix_only = pytest.mark.skipif(os.name != "posix", reason="POSIX file modes")


@pytest.fixture
def umask():
    """``umask(value)`` sets the process umask for the test; the old one is restored after it."""
    old = os.umask(0o022)
    os.umask(old)

    def set_umask(value: int) -> int:
        os.umask(value)
        return value

    yield set_umask
    os.umask(old)


def mode(path: Path) -> int:
    return os.stat(path).st_mode & 0o777


def leftovers(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if p.name.endswith(".tmp"))


# ----------------------------------------------------------------------------- file mode
@posix_only
@pytest.mark.parametrize("value", [0o022, 0o027, 0o002, 0o077])
def test_every_writer_gives_the_usual_mode(tmp_path, umask, value):
    umask(value)
    expected = 0o666 & ~value
    small = DemoSet.from_arrays([np.zeros((20, 2))], dt=0.1)
    small.save(tmp_path / "demos.npz")
    Trajectory(np.arange(3.0), np.zeros((3, 1)), np.zeros((3, 1)), np.zeros((3, 1))).save(tmp_path / "t.npz")
    save_npz_atomic(tmp_path / "raw.npz", "test/raw", 1, {"x": np.arange(3)})
    artifacts.write_json_atomic(tmp_path / "metrics.json", {"a": 1})
    artifacts.write_text_atomic(tmp_path / "notes.txt", "text\n")
    with atomic_output(tmp_path / "blob.bin") as handle:
        handle.write(b"\x00\x01")
    for name in ("demos.npz", "t.npz", "raw.npz", "metrics.json", "notes.txt", "blob.bin"):
        assert mode(tmp_path / name) == expected, (name, oct(mode(tmp_path / name)), oct(expected))
    assert leftovers(tmp_path) == []


@posix_only
def test_overwriting_gives_the_usual_mode_too(tmp_path, umask):
    umask(0o022)
    path = tmp_path / "metrics.json"
    path.write_text("{}")
    os.chmod(path, 0o600)
    artifacts.write_json_atomic(path, {"b": 2})
    assert mode(path) == 0o644


@posix_only
def test_the_umask_is_never_changed(tmp_path, monkeypatch):
    """The mode comes from the kernel at creation: no os.umask(0)/os.umask(old) dance, which
    would make the process-wide umask 0 for a moment in a multi-threaded program."""
    def no_umask(*args):
        raise AssertionError("os.umask called by a writer")

    monkeypatch.setattr(os, "umask", no_umask)
    save_npz_atomic(tmp_path / "raw.npz", "test/raw", 1, {"x": np.arange(3)})
    artifacts.write_text_atomic(tmp_path / "a.txt", "a")
    streamed = AtomicFile(tmp_path / "s.bin", open_file=False)
    streamed.tmp.write_bytes(b"abc")
    streamed.commit()
    assert (tmp_path / "s.bin").read_bytes() == b"abc"


# ----------------------------------------------------------------------------- interruptions
@pytest.mark.parametrize("error", [KeyboardInterrupt, RuntimeError, SystemExit])
def test_any_exception_removes_the_temporary_file_and_keeps_the_old_content(tmp_path, error):
    path = tmp_path / "out.bin"
    path.write_bytes(b"old")
    with pytest.raises(error):
        with atomic_output(path) as handle:
            handle.write(b"new, half written")
            raise error()
    assert path.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.bin"]


def test_keyboard_interrupt_while_saving_an_npz(tmp_path, monkeypatch):
    path = tmp_path / "raw.npz"
    save_npz_atomic(path, "test/raw", 1, {"x": np.arange(3)})

    def interrupted(handle, **arrays):
        handle.write(b"PK\x03\x04 partial")
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savez", interrupted)
    with pytest.raises(KeyboardInterrupt):
        save_npz_atomic(path, "test/raw", 1, {"x": np.arange(5)})
    monkeypatch.undo()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["raw.npz"]
    np.testing.assert_array_equal(load_npz_checked(path, "test/raw", 1)["x"], np.arange(3))


def test_an_os_error_while_writing_names_the_destination(tmp_path):
    path = tmp_path / "out.bin"
    with pytest.raises(InvalidInputError) as info:
        with atomic_output(path) as handle:
            handle.write(b"x")
            raise OSError(28, "No space left on device")
    assert str(info.value) == f"cannot write {path}: No space left on device"
    assert not path.exists() and leftovers(tmp_path) == []


def test_a_failed_rename_names_the_destination(tmp_path, monkeypatch):
    path = tmp_path / "out.bin"

    def failing_replace(src, dst):
        raise PermissionError(13, "Permission denied", str(src))

    monkeypatch.setattr(os, "replace", failing_replace)
    with pytest.raises(InvalidInputError) as info:
        artifacts.write_text_atomic(path, "text")
    monkeypatch.undo()
    assert str(info.value) == f"cannot write {path}: Permission denied"
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(not sys.platform.startswith("linux") or not os.path.isdir("/proc/self"),
                    reason="needs Linux /proc")
def test_an_unwritable_directory_names_the_destination_not_the_temporary_file():
    with pytest.raises(InvalidInputError) as info:
        save_npz_atomic("/proc/m.npz", "test/raw", 1, {"x": np.arange(3)})
    message = str(info.value)
    assert message.startswith("cannot write /proc/m.npz: "), message
    assert ".tmp" not in message and "\n" not in message


# ----------------------------------------------------------------------------- refused destinations
def test_refused_destinations(tmp_path):
    (tmp_path / "folder").mkdir()
    (tmp_path / "file").write_text("")
    cases = [
        ("", "empty output file name"),
        (tmp_path / "folder", f"cannot write {tmp_path / 'folder'}: it is a directory"),
        (tmp_path / "missing" / "x.npz",
         f"cannot write {tmp_path / 'missing' / 'x.npz'}: directory {tmp_path / 'missing'} does not exist"),
        (tmp_path / "file" / "x.npz", f"cannot write {tmp_path / 'file' / 'x.npz'}: {tmp_path / 'file'} "
                                      "is not a directory"),
    ]
    for path, message in cases:
        for write in (lambda p: artifacts.write_text_atomic(p, "a"),
                      lambda p: save_npz_atomic(p, "test/raw", 1, {"x": np.arange(3)}),
                      lambda p: AtomicFile(p, open_file=False)):
            with pytest.raises(InvalidInputError) as info:
                write(path)
            assert str(info.value) == message
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "folder"]
    assert list((tmp_path / "folder").iterdir()) == []


def test_a_relative_name_is_written_in_the_current_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    artifacts.write_text_atomic("plain.txt", "a")
    assert (tmp_path / "plain.txt").read_text() == "a"
    assert leftovers(tmp_path) == []


def test_streamed_file_commit_and_discard(tmp_path):
    kept = AtomicFile(tmp_path / "kept.rrd", open_file=False)
    assert kept.file is None and kept.tmp.parent == tmp_path and kept.tmp.name.startswith(".kept.rrd.")
    kept.tmp.write_bytes(b"data")
    assert not (tmp_path / "kept.rrd").exists()
    kept.commit()
    kept.commit()                                                         # idempotent
    kept.discard()                                                        # no-op after commit
    assert (tmp_path / "kept.rrd").read_bytes() == b"data"
    dropped = AtomicFile(tmp_path / "dropped.rrd", open_file=False)
    dropped.discard()
    dropped.commit()                                                      # no-op after discard
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kept.rrd"]

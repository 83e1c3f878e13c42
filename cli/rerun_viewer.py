"""Starting a rerun viewer for ``--spawn``: where one can open, and how the recording reaches it.

:func:`spawn_viewer` starts the ``rerun`` viewer executable (the SDK's own, next to this
Python, else the one on PATH) listening on :data:`VIEWER_PORT` and returns the gRPC URL a
:class:`rerun.GrpcSink` streams to. It never raises: where no window can open (on Linux and
other X11/Wayland systems ``DISPLAY`` and ``WAYLAND_DISPLAY`` unset), the executable is
missing, it fails to start, or nothing listens on the port afterwards, it reports one line
through ``warn`` and returns None, and the command goes on without a viewer.
"""

from __future__ import annotations

import os
import shutil
import socket
import sys
from collections.abc import Callable
from pathlib import Path

import rerun as rr

__all__ = ["VIEWER_PORT", "WEB_VIEWER_PORT", "check_viewer_url", "display_available", "port_open", "serve_command",
           "spawn_viewer", "viewer_executable"]

#: Default viewer port of ``rerun`` (``--spawn``).
VIEWER_PORT = 9876
#: Default port of the web viewer (``baxter-lfd view``).
WEB_VIEWER_PORT = 9090


def check_viewer_url(url: str) -> str:
    """``url`` if it is a rerun gRPC URL (``rerun+http(s)://HOST:PORT/proxy``), else
    :class:`dmp_pipeline.InvalidInputError` naming the expected form."""
    from dmp_pipeline.errors import InvalidInputError

    text = str(url)
    if not (text.startswith(("rerun+http://", "rerun+https://", "rerun://")) and "/proxy" in text):
        raise InvalidInputError(f"a viewer URL looks like rerun+http://HOST:{VIEWER_PORT}/proxy, got {text!r}")
    return text


def serve_command(rrd: Path, *, grpc_port: int = VIEWER_PORT, web_port: int = WEB_VIEWER_PORT,
                  bind: str = "0.0.0.0") -> list[str]:
    """The command that serves ``rrd`` to browsers on other machines: rerun's own executable hosting
    its web viewer and a gRPC server (``--serve-web``) on the given ports, listening on ``bind``
    (open ``http://HOST:web_port`` in a browser; a native viewer connects with ``rerun --connect
    rerun+http://HOST:grpc_port/proxy``).
    :class:`dmp_pipeline.InvalidInputError` if the executable is missing."""
    from dmp_pipeline.errors import InvalidInputError

    executable = viewer_executable()
    if executable is None:
        raise InvalidInputError("the rerun executable was not found (pip install rerun-sdk)")
    return [executable, "--serve-web", "--bind", bind, "--port", str(int(grpc_port)),
            "--web-viewer-port", str(int(web_port)), str(rrd)]


def display_available() -> bool:
    """Whether a viewer window can open: on Linux and other X11/Wayland systems, ``DISPLAY`` or
    ``WAYLAND_DISPLAY`` must be set; macOS and Windows always have a display."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def port_open(port: int, timeout: float = 0.5) -> bool:
    """Whether something listens on ``127.0.0.1:port`` (waits at most ``timeout`` s)."""
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=timeout):
            return True
    except OSError:
        return False


def viewer_executable() -> str | None:
    """The ``rerun`` executable next to this Python (the SDK's own, in a virtual environment),
    else the one on PATH, else None."""
    candidate = Path(sys.executable).parent / ("rerun.exe" if os.name == "nt" else "rerun")
    return str(candidate) if candidate.exists() else shutil.which("rerun")


def spawn_viewer(rec: rr.RecordingStream, *, path: Path | None, warn: Callable[[str], None],
                 port: int = VIEWER_PORT) -> str | None:
    """Start a viewer for ``rec`` (or find one on ``port``); its gRPC URL, or None.

    ``path`` is the ``.rrd`` file the recording also writes (None: none), named in the
    no-display warning so the user can open it elsewhere; ``warn(message)`` receives the
    one-line reason when no viewer is used (the caller decides whether to print it)."""
    if not display_available():
        if path is None:
            warn("no viewer can start here (no display); pass --rerun FILE.rrd to keep a recording")
        else:
            warn(f"no display (DISPLAY/WAYLAND_DISPLAY unset): not starting the rerun viewer; open the "
                 f"recording with `rerun {path}` on a machine with a display")
        return None
    executable = viewer_executable()
    if executable is None:
        warn("the rerun viewer executable was not found (pip install rerun-sdk): no viewer")
        return None
    try:
        rr.spawn(port=port, connect=False, executable_path=executable, hide_welcome_screen=True,
                 recording=rec)
    except Exception as exc:                       # any failure: go on without a viewer
        warn(f"could not start the rerun viewer ({str(exc).splitlines()[0] if str(exc) else exc!r})")
        return None
    if not port_open(port):
        warn(f"the rerun viewer did not start (nothing listens on port {port}): no viewer")
        return None
    return f"rerun+http://127.0.0.1:{port}/proxy"

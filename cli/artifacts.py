"""Files of a run directory and of the commands: names, formats, atomic writers.

A run directory (``baxter-lfd run``) holds::

    runs/<scenario>-<YYYYmmdd-HHMMSS>/
        manifest.json            what ran: scenario (validated, defaults filled in), seeds,
                                 package versions, command line, artefact list, status
        demos.npz                the demonstrations the model was fitted to (DemoSet)
        model.npz                the fitted motion model (GMMDMP or LWRDMP)
        trajectories/<name>.npz  generated motions (Trajectory) in the model's space: "reproduction",
                                 "retarget-<name>"; a task-space run (x, y, z) also has
                                 <name>.joint.npz, the joint reference from IK that was tracked
        tracking/<case>.npz      time series of one closed-loop run (format below)
        metrics.json             every stage's numbers and the scenario's checks
        run.rrd                  the rerun recording
        video/<case>.mp4         the tracking case filmed (H.264, 25 frames per simulated s,
                                 320x240; ``run --video``, :mod:`cli.video`)
        report/*.png             figures (``baxter-lfd report``; a filmed case also
                                 <case>_frames.png, a strip of frames from its video)

Every file is written to a temporary name in the destination directory and renamed into
place (:func:`dmp_pipeline.atomic.atomic_output`, with the usual mode ``0o666 & ~umask``), so an
interrupted command never leaves a half-written file a later command would accept.
``manifest.json`` is written first with ``"status": "running"`` and rewritten with
``"complete"`` (or ``"failed"``) at the end; ``baxter-lfd report`` refuses a run that is not
``"complete"``.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from dmp_pipeline.atomic import atomic_output
from dmp_pipeline.npz_format import load_npz_checked, save_npz_atomic

if TYPE_CHECKING:
    from envs.evaluate import TrackingResult

MANIFEST = "manifest.json"
METRICS = "metrics.json"
RECORDING = "run.rrd"
DEMOS = "demos.npz"
MODEL = "model.npz"
TRAJECTORIES = "trajectories"
TRACKING = "tracking"
REPORT = "report"
VIDEO = "video"

RUN_FORMAT = "baxter-lfd/run"
TRACKING_FORMAT = "baxter-lfd/tracking"
TRACKING_VERSION = 1



def video_path(case: str) -> str:
    """The run-directory path of a tracking case's video (``video/<case>.mp4``)."""
    return f"{VIDEO}/{case}.mp4"


def to_jsonable(value: Any) -> Any:
    """``value`` with numpy scalars and arrays turned into Python numbers and lists (NaN and
    inf become ``None``, so the JSON is strict)."""
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, Path):
        return str(value)
    return value


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file and a rename
    (:func:`dmp_pipeline.atomic.atomic_output`: mode ``0o666 & ~umask``, nothing left behind on
    an error, ``InvalidInputError`` naming ``path`` if it cannot be written)."""
    data = text.encode("utf-8")
    with atomic_output(path) as handle:
        handle.write(data)


def write_json_atomic(path: str | os.PathLike, value: Any) -> None:
    """Write ``value`` as indented strict JSON (see :func:`to_jsonable`), atomically."""
    write_text_atomic(path, json.dumps(to_jsonable(value), indent=2, allow_nan=False) + "\n")


def _split_task(task: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """A task outcome's scalars (for JSON) and its arrays of variable length (e.g. the ink trace)."""
    scalars, arrays = {}, {}
    for key, value in task.items():
        if isinstance(value, np.ndarray) and value.ndim >= 2:
            arrays[key] = value
        else:
            scalars[key] = value
    return scalars, arrays


def tracking_summary(result: TrackingResult) -> dict[str, Any]:
    """The numbers of a :class:`~envs.evaluate.TrackingResult` for metrics.json: identity,
    metrics (scalars and per-joint arrays) and the task's scalar outcome under ``task``."""
    summary = dict(result.summary())
    summary["task"] = _split_task(result.task)[0]
    return to_jsonable(summary)


def save_tracking(path: str | os.PathLike, result: TrackingResult) -> None:
    """Write the time series of one closed-loop run (and the task's array outcome, e.g. the ink
    trace ``ink`` (n, 2) m) to ``path`` (format ``baxter-lfd/tracking``), atomically.

    Also stored: ``controller``, ``env_id`` (strings), ``adaptive`` (bool), ``payload_mass``
    (kg), ``band`` (rad)."""
    arrays: dict[str, Any] = {key: np.asarray(value, dtype=float) for key, value in result.series().items()}
    arrays.update({key: np.asarray(value, dtype=float) for key, value in _split_task(result.task)[1].items()})
    arrays["controller"] = np.array(result.controller)
    arrays["env_id"] = np.array(result.env_id)
    arrays["adaptive"] = np.array(bool(result.adaptive))
    arrays["payload_mass"] = np.array(float(result.payload_mass))
    arrays["band"] = np.array(float(result.metrics.band))
    save_npz_atomic(path, TRACKING_FORMAT, TRACKING_VERSION, arrays)


def load_tracking(path: str | os.PathLike) -> dict[str, Any]:
    """Read a file written by :func:`save_tracking`: arrays by key, strings and floats unpacked."""
    data = load_npz_checked(path, TRACKING_FORMAT, TRACKING_VERSION)
    out: dict[str, Any] = {}
    for key, value in data.items():
        if key in ("format", "version"):
            continue
        if value.dtype.kind == "U":
            out[key] = str(value)
        elif value.shape == () and key in ("payload_mass", "band"):
            out[key] = float(value)
        elif value.shape == () and key == "adaptive":
            out[key] = bool(value)
        else:
            out[key] = value
    return out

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
        report/*.png             figures (``baxter-lfd report``)

Every file is written to a temporary name in the destination directory and renamed into
place (:func:`dmp_pipeline._npz.atomic_output`, with the usual mode ``0o666 & ~umask``), so an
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
from typing import Any

import numpy as np

from dmp_pipeline._npz import atomic_output, load_npz_checked, save_npz_atomic

MANIFEST = "manifest.json"
METRICS = "metrics.json"
RECORDING = "run.rrd"
DEMOS = "demos.npz"
MODEL = "model.npz"
TRAJECTORIES = "trajectories"
TRACKING = "tracking"
REPORT = "report"

RUN_FORMAT = "baxter-lfd/run"
TRACKING_FORMAT = "baxter-lfd/tracking"
TRACKING_VERSION = 1

#: Time series of :func:`dmp_pipeline.control.evaluate_tracking` kept in a tracking file
#: (see its docstring for units and shapes).
SERIES_KEYS = ("t", "q", "q_ref", "error", "delta", "tau", "compensation", "w_g_column_norms",
               "tool_pos", "scene_t", "body_pos", "body_quat")
#: Task info entries that are arrays (kept in the tracking file, not in metrics.json).
TASK_ARRAYS = ("ink",)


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
    (:func:`dmp_pipeline._npz.atomic_output`: mode ``0o666 & ~umask``, nothing left behind on
    an error, ``InvalidInputError`` naming ``path`` if it cannot be written)."""
    data = text.encode("utf-8")
    with atomic_output(path) as handle:
        handle.write(data)


def write_json_atomic(path: str | os.PathLike, value: Any) -> None:
    """Write ``value`` as indented strict JSON (see :func:`to_jsonable`), atomically."""
    write_text_atomic(path, json.dumps(to_jsonable(value), indent=2, allow_nan=False) + "\n")


def tracking_summary(metrics: Mapping[str, Any]) -> dict[str, Any]:
    """The numbers of an :func:`~dmp_pipeline.control.evaluate_tracking` result for metrics.json:
    scalars and per-joint arrays, the task's scalar info; no time series."""
    summary = {key: value for key, value in metrics.items()
               if key not in SERIES_KEYS and key != "task_info"}
    task = {key: value for key, value in metrics.get("task_info", {}).items() if key not in TASK_ARRAYS}
    summary["task"] = task
    return to_jsonable(summary)


def save_tracking(path: str | os.PathLike, metrics: Mapping[str, Any]) -> None:
    """Write the time series of one closed-loop run (and the task's array info, e.g. the ink
    trace ``ink`` (n, 2) m) to ``path`` (format ``baxter-lfd/tracking``), atomically.

    Also stored: ``controller``, ``env_id`` (strings), ``payload_mass`` (kg), ``band`` (rad)."""
    arrays: dict[str, Any] = {key: np.asarray(metrics[key], dtype=float) for key in SERIES_KEYS if key in metrics}
    task = metrics.get("task_info", {})
    for key in TASK_ARRAYS:
        if key in task:
            arrays[key] = np.asarray(task[key], dtype=float)
    arrays["controller"] = np.array(str(metrics.get("controller", "")))
    arrays["env_id"] = np.array(str(metrics.get("env_id", "")))
    arrays["payload_mass"] = np.array(float(metrics.get("payload_mass", float("nan"))))
    arrays["band"] = np.array(float(metrics.get("band", float("nan"))))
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
        else:
            out[key] = value
    return out

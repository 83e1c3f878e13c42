"""The rerun recording of a command: what is logged where, on which timeline, in which colour.

This module is the stage logging (:class:`RunRecording`); the MuJoCo scene's shapes and colours
come from :mod:`cli.rerun_geometry`, the ``--spawn`` viewer from :mod:`cli.rerun_viewer`.

:class:`RunRecording` wraps one explicit :class:`rerun.RecordingStream` (never the global one, so
several recordings can live in one process). It writes an ``.rrd`` file (``--rerun FILE.rrd``;
``run.rrd`` in a run directory) and/or streams to a viewer (``--spawn``)::

    with RunRecording("runs/x/run.rrd", spawn=False, recording_name="x") as rec:
        rec.log_demos(demos)
        rec.log_model(model, demos)
        rec.log_trajectory("reproduction", model.rollout())
        rec.log_tracking("rbfnn", series)
        rec.log_scene("rbfnn", env.unwrapped.model, series)
        rec.log_text("summary", table)
    # close(): default blueprint, flush, atomic rename of the temporary file onto run.rrd

The file is written to a hidden temporary file next to its destination
(``.<name>.<random>.tmp``, :class:`dmp_pipeline.atomic.AtomicFile`, the same writer as every other
output: mode ``0o666 & ~umask``) and renamed into place by :meth:`RunRecording.close`; on an
exception inside the ``with`` block (or if the object is dropped without ``close``) the
temporary file is deleted, so an interrupted command never leaves a half-written ``.rrd``.
Without a path and without ``spawn`` the recording is a no-op: every ``log_*`` returns at once.
``spawn=True`` starts a viewer only where one can open a window (on Linux: ``DISPLAY`` or
``WAYLAND_DISPLAY`` set); otherwise, or if the viewer does not start, it prints a one-line
warning on stderr (unless ``quiet=True``) and goes on without it.

Timelines
---------
Each timeline means one thing:

* ``time`` (duration, s, never negative): demonstrations (from each demo's first sample),
  trajectories (from 0), tracking series (the episode's time ``t``), scene samples
  (``scene_t``) and the video frames.
* ``phase`` (a sequence: tick k is the normalised time u = k / :data:`PHASE_TICKS`, u =
  t / tau_s = -ln(zeta_3) / alpha1 in [0, 1]): the (phase, f) data of the model only (the
  GMM-DMP's default input coordinate, ``phase_coordinate="log"``; a ``"linear"`` GMM's
  ellipses, fitted over zeta_3, are mapped onto u; the parts of an ellipse outside [0, 1] are
  not drawn).
* ``event`` (a sequence): the text log of the stages (``log/stages``).
* static: geometry, 3-D paths (tool path, ink, task-space demonstrations and trajectories),
  series styles, texts, the recording's properties.

Rates and cost: scalars are sent in columns (:func:`rerun.send_columns`, one call per
entity), the scene's body poses too (``Transform3D`` columns, one call per moving body), at
most :data:`SCENE_MAX_RATE` = 20 Hz (denser scene samples are decimated); trajectories (1 kHz
rollouts) at most :data:`TRAJECTORY_MAX_RATE` = 250 Hz; tracking series as recorded (100 Hz
by default). Measured for a 20 s run (2,000 tracking samples, 400 scene samples of the 43-body
pouring scene): ``log_tracking`` + ``log_scene`` + ``close`` take ~0.1 s and write ~2.8 MB.

Entity paths
------------
``<dof>`` is a DOF's name as the DemoSet, model or Trajectory carries it (:func:`dof_keys`),
with Baxter's arm prefix dropped: ``s0 s1 e0 e1 w0 w1 w2`` for ``left_s0`` ... ``left_w2``
(:data:`envs.robot.ARM_JOINT_SHORT_NAMES`), ``x y z`` for a task-space set. Whether a set is
in task space (m; 3-D paths logged) is its ``space``, never guessed from the names.
``<joint>`` is a joint of a tracking series (``s0`` ... ``w2``), ``<case>`` a tracking case (e.g.
``rbfnn``, ``no-nn``), ``<name>`` a trajectory (``reproduction``, ``retarget-...``). Names are escaped with
:func:`rerun.escape_entity_path_part`.

| entity path | archetype | timeline | content (unit) |
|---|---|---|---|
| `demos/<dof>/demo<i>` | Scalars | time | position of demonstration i (rad; task space: m) |
| `demos/path` | LineStrips3D | static | task space, 3 DOF: the demonstrations' paths (m) |
| `model/<dof>/data/demo<i>` | Scalars (points) | phase | forcing targets f of eq. (5), demonstration i |
| `model/<dof>/components/<k>` | Scalars (2) | phase | GMM component k: 2-sigma ellipse, upper + lower half |
| `model/<dof>/mean` | Scalars | phase | GMR mean of f (LWR-DMP: its forcing mean) |
| `model/<dof>/band` | Scalars (2) | phase | GMR mean +2 sigma, -2 sigma (GMM-DMP only) |
| `model/summary` | TextDocument | static | model kind, K per DOF |
| `trajectories/<name>/q/<dof>` | Scalars | time | position (rad; task space: m) |
| `trajectories/<name>/qd` | Scalars (n_dof) | time | velocities (rad/s; m/s) |
| `trajectories/<name>/qdd` | Scalars (n_dof) | time | accelerations (rad/s^2; m/s^2) |
| `trajectories/<name>/path` | LineStrips3D | static | task space, 3 DOF: the 3-D path (m) |
| `tracking/<case>/<joint>/q` | Scalars | time | joint angle (rad) |
| `tracking/<case>/<joint>/q_ref` | Scalars | time | reference joint angle (rad) |
| `tracking/<case>/<joint>/error` | Scalars | time | tracking error e = q - q_ref (rad) |
| `tracking/<case>/envelope` | Scalars (2) | time | envelope +delta(t), -delta(t) (rad) |
| `tracking/<case>/tau` | Scalars (n) | time | commanded torque (N·m) |
| `tracking/<case>/compensation` | Scalars (n) | time | NN compensation torque (N·m) |
| `tracking/<case>/w_g_column_norms` | Scalars (n) | time | column norms of W-hat_G (-) |
| `tracking/<case>/tool_pos` | Scalars (3) | time | tool point x, y, z (m, base frame) |
| `scene/<case>/bodies/<body>` | Transform3D | time | body pose, world (= base) frame; static if it never moves |
| `scene/<case>/bodies/<body>/<shape>` | (see below) | static | the body's geoms in the body frame |
| `scene/<case>/tool` | Points3D | time | tool point at the scene samples (m) |
| `scene/<case>/tool_path` | LineStrips3D | static | the whole tool path (m) |
| `scene/<case>/ink` | LineStrips3D | static | the drawing's ink trace on the paper (m) |
| `tracking/<case>/progress/<name>` | Scalars | time | the task's outcome so far: `poured` ... (shares) |
| `log/stages` | TextLog | event | the stages, their timings and warnings (`log_event`) |
| `__properties/run` | AnyValues | static | the run's metadata (`log_properties`: scenario, seed, checks...) |
| `video/<case>` | AssetVideo, VideoFrameReference | static, time | the case filmed (``--video``) |
| `text/<path>` | TextDocument | static | texts: the summary table, the scenario, ... |
| `text/environments` | TextDocument | static | `log_environments`: Markdown table of environments (id, summary) |
| `report/<path>` | EncodedImage | static | `log_image`: a PNG file, e.g. a figure of `baxter-lfd report` |

`<shape>` is `boxes` (Boxes3D: boxes, planes as flat boxes, meshes as their bounding boxes),
`ellipsoids` (Ellipsoids3D: ellipsoids and spheres), `capsules` (Capsules3D) or `cylinders`
(Cylinders3D). "Scalars (k)" is one entity holding k series (named in its SeriesLines).

Scene geometry (:mod:`cli.rerun_geometry`): MuJoCo geoms of visual groups 0-2 with non-zero
alpha, coloured by ``geom_rgba`` (a material's colour where the geom keeps the default grey).

Colours: joint j and demonstration i take colour j (i) of the tab10 palette; trajectories
take gold, cyan, pink, green in the order they are logged; q_ref is light grey against the
joint-coloured q; the envelope +-delta is red; the GMR mean is gold with a paler +-2 sigma
band; GMM components are light blue.

Default blueprint (:meth:`RunRecording.send_blueprint`, also sent by ``close``): the 3-D scene
of each case on the left (tabs); on the right, first the ``compare`` tab (each joint's error with
every case overlaid in the cases' colours, :data:`CASE_COLORS`, at a fixed y-range that shows the
errors after the first second, the first case's envelope as its own series; the task's progress
over time; the summary table), then the demonstrations and trajectories (one plot per DOF), their
velocities and accelerations, the model (one (phase, f) plot per DOF), each tracking case (per
joint: q against q_ref, and e with +-delta; the NN compensation and W-hat_G column norms if the
case learned, the torques, the tool position), the stage log, the texts and the report figures;
the time panel on the ``time`` timeline.
"""

from __future__ import annotations

import os
import sys
import time
import weakref
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from dmp_pipeline.atomic import AtomicFile
from dmp_pipeline.demos import smoothing_summary
from dmp_pipeline.models import GMMDMP, forcing_training_data

from .rerun_geometry import geom_archetypes, object_name, rest_poses, visible_geoms_by_body, xyzw
from .rerun_viewer import check_viewer_url, spawn_viewer

if TYPE_CHECKING:
    import mujoco

    from dmp_pipeline import DemoSet, Trajectory

#: tab10, RGB 0-255: joint j / demonstration i take entry j (i) modulo 10.
PALETTE: tuple[tuple[int, int, int], ...] = (
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207))
#: Trajectories in the order they are logged.
TRAJECTORY_COLORS: tuple[tuple[int, int, int], ...] = (
    (255, 200, 0), (0, 220, 220), (255, 80, 170), (120, 230, 90))
#: Tracking cases (controllers) in the order they are logged: their error series and the
#: comparison views (Dark2).
CASE_COLORS: tuple[tuple[int, int, int], ...] = (
    (27, 158, 119), (217, 95, 2), (117, 112, 179), (231, 41, 138), (102, 166, 30), (230, 171, 2),
    (166, 118, 29), (102, 102, 102))
REFERENCE_COLOR = (200, 200, 200)
ENVELOPE_COLOR = (230, 40, 40)
MEAN_COLOR = (255, 200, 0)
BAND_COLOR = (255, 230, 140)
COMPONENT_COLOR = (120, 190, 255)
TOOL_COLOR = (255, 140, 0)
INK_COLOR = (20, 40, 170)

#: Scene samples are logged at least this often (Hz) while everything moves slowly...
SCENE_MAX_RATE = 20.0
#: ... and whenever a body has moved more than this (m) since the last logged sample (where
#: the samples allow it: the pour's are recorded every 5 ms, :data:`cli.run.SCENE_EVERY_BY_TASK`).
SCENE_MAX_STEP = 0.01
#: Trajectories (rollouts at 1 kHz) are logged at most this often (Hz).
TRAJECTORY_MAX_RATE = 250.0
#: Points of a GMM component's ellipse half, and of the GMR mean and band.
_ELLIPSE_POINTS = 48
_GMR_POINTS = 200
#: Largest number of points of a tool trail or reference path in the 3-D scene.
TRAIL_POINTS = 200
#: Ink points farther apart than this start a new stroke (m).
_INK_STROKE_GAP = 0.005
#: Height of the ink above the paper surface, against z-fighting (m).
_INK_LIFT = 3e-4


def _warn(message: str) -> None:
    """One line on stderr."""
    sys.stderr.write(f"baxter-lfd: warning: {message}\n")
    sys.stderr.flush()


def _part(name: str) -> str:
    """``name`` as one entity-path part."""
    return rr.escape_entity_path_part(str(name))


#: Ticks of the ``phase`` timeline per unit phase: a sequence timeline, tick k = phase k / 10,000.
PHASE_TICKS = 10_000


def _phase(u: np.ndarray) -> rr.TimeColumn:
    """The ``phase`` sequence timeline at normalised times ``u`` in [0, 1] (tick = u x 10,000)."""
    return rr.TimeColumn("phase", sequence=np.rint(np.asarray(u, dtype=float) * PHASE_TICKS).astype(np.int64))


def _duration(name: str, seconds: np.ndarray) -> rr.TimeColumn:
    """A duration time column ``name`` from times in s."""
    return rr.TimeColumn(name, duration=np.asarray(seconds, dtype=float))


def _markdown_cell(value: Any) -> str:
    """``value`` as one cell of a Markdown table (pipes escaped, on one line)."""
    return " ".join(str(value).split()).replace("|", "\\|")


def dof_keys(names: Sequence[str]) -> tuple[str, ...]:
    """Entity-path names of the DOFs named ``names`` (a DemoSet's, Trajectory's or model's):
    Baxter's arm joints without their arm prefix (``left_s0`` -> ``s0``,
    :data:`envs.robot.ARM_JOINT_SHORT_NAMES`) when that keeps every name distinct, else the
    names as they are (``x y z`` in task space)."""
    from envs.robot import ARM_JOINT_SHORT_NAMES

    names = tuple(str(name) for name in names)
    short = tuple(name.split("_", 1)[1] if name.startswith(("left_", "right_"))
                  and name.split("_", 1)[1] in ARM_JOINT_SHORT_NAMES else name for name in names)
    return short if len(set(short)) == len(short) else names


def tracking_joint_keys(n: int) -> tuple[str, ...]:
    """Entity-path names of the ``n`` joint columns of a tracking series (which stores no
    names): Baxter's arm joints ``s0`` ... ``w2`` for 7 columns, else ``dof<j>``."""
    from envs.robot import ARM_JOINT_SHORT_NAMES

    return ARM_JOINT_SHORT_NAMES if n == len(ARM_JOINT_SHORT_NAMES) else tuple(f"dof{j}" for j in range(n))


# ---------------------------------------------------------------------------------- model maths
def _readable_range(t: np.ndarray, error: np.ndarray, settle: float = 1.0) -> tuple[float, ...]:
    """Per joint, a y-range (rad) that shows the error after the first ``settle`` s: 1.25 x its
    largest magnitude there (the whole run if shorter), at least 1 mrad."""
    t = np.asarray(t, dtype=float)
    error = np.asarray(error, dtype=float)
    rows = t >= min(settle, float(t[-1]) / 2) if t.size else slice(None)
    largest = np.nanmax(np.abs(error[rows]), axis=0) if error[rows].size else np.zeros(error.shape[1])
    return tuple(float(max(1.25 * value, 1e-3)) if np.isfinite(value) else 1e-3 for value in largest)


def ellipse_halves(mean: np.ndarray, covariance: np.ndarray, n_sigma: float = 2.0,
                   n_points: int = _ELLIPSE_POINTS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ``n_sigma`` ellipse of a 2-D Gaussian (x, f) as two functions of x.

    Returns ``x`` (n_points,) increasing (cosine-spaced, denser at the ends), and the upper and
    lower f on the ellipse at those x, each (n_points,); they meet at both ends of x."""
    sxx, sxf, sff = float(covariance[0, 0]), float(covariance[0, 1]), float(covariance[1, 1])
    half_width = n_sigma * np.sqrt(sxx)
    dx = half_width * np.cos(np.linspace(np.pi, 0.0, n_points))
    conditional = max(sff - sxf * sxf / sxx, 0.0)
    spread = np.sqrt(conditional * np.clip(n_sigma ** 2 - dx * dx / sxx, 0.0, None))
    centre = mean[1] + sxf / sxx * dx
    return mean[0] + dx, centre + spread, centre - spread


def _to_normalised_time(model: GMMDMP, x: np.ndarray) -> np.ndarray:
    """The GMM's input coordinate x (u or zeta_3) as normalised time u (nan where zeta_3 <= 0)."""
    if model.phase_coordinate == "log":
        return np.asarray(x, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(x > 0, -np.log(np.where(x > 0, x, 1.0)) / model.alpha1, np.nan)


def forcing_data(model: Any, demos: DemoSet | None) -> list[tuple[np.ndarray, np.ndarray]]:
    """The (u, f) training data of eq. (5), one ``(u (T_i,), f (T_i, n_dof))`` per demo.

    From the model's own ``phase_data_``/``forcing_data_``/``demo_index_`` when it was fitted in
    this process, else recomputed from ``demos`` by the function :meth:`DMPModel.fit` uses
    (:func:`dmp_pipeline.models.forcing_training_data`; a loaded model does not store them);
    empty if neither is available or the DOFs do not match."""
    if hasattr(model, "phase_data_") and hasattr(model, "demo_index_"):
        xi, f, owners = model.phase_data_, model.forcing_data_, model.demo_index_
    elif demos is None:
        return []
    elif demos.n_dof != model.n_dof_:
        _warn(f"log_model: the demonstrations have {demos.n_dof} DOF, the model {model.n_dof_}: "
              "no (phase, f) data logged")
        return []
    else:
        xi, f, owners = forcing_training_data(demos, model.dmp_parameters, model.unit_scaling_)
    u = -np.log(np.maximum(xi, np.finfo(float).tiny)) / float(model.alpha1)
    return [(u[owners == i], f[owners == i]) for i in np.unique(owners)]


def decimation_stride(t: np.ndarray, max_rate: float) -> int:
    """Every how many samples of times ``t`` (s) to keep so that at most ``max_rate`` Hz remain."""
    if t.size < 2 or max_rate <= 0:
        return 1
    step = float(np.median(np.diff(t)))
    return max(1, int(np.ceil((1.0 / max_rate) / step - 1e-6))) if step > 0 else 1


def scene_rows(t: np.ndarray, body_pos: np.ndarray, max_rate: float,
               max_step: float = SCENE_MAX_STEP) -> np.ndarray:
    """Indices of the scene samples to log: at most ``max_rate`` Hz while the bodies move slowly,
    and every sample at which some body has moved more than ``max_step`` m since the last one
    kept (e.g. the spheres falling during a pour), so fast objects are followed; the first and
    last samples always. ``t`` (S,) s, ``body_pos`` (S, nbody, 3) m."""
    t = np.asarray(t, dtype=float)
    if t.size < 3:
        return np.arange(t.size)
    period = 1.0 / max_rate if max_rate > 0 else 0.0
    keep, last = [0], 0
    for k in range(1, t.size - 1):
        if t[k] - t[last] >= period - 1e-9 or np.max(np.abs(body_pos[k] - body_pos[last])) > max_step:
            keep.append(k)
            last = k
    keep.append(t.size - 1)
    return np.asarray(keep)


def decimated_rows(t: np.ndarray, max_rate: float | None) -> np.ndarray:
    """Indices of the samples at times ``t`` (s) kept at most ``max_rate`` Hz, always with the
    last one (None: all)."""
    n = np.asarray(t).size
    if max_rate is None:
        return np.arange(n)
    rows = np.arange(0, n, decimation_stride(np.asarray(t, dtype=float), max_rate))
    return rows if rows[-1] == n - 1 else np.append(rows, n - 1)


def ink_strokes(ink: np.ndarray, z: float, gap: float = _INK_STROKE_GAP) -> list[np.ndarray]:
    """The ink trace (n, 2) m as 3-D strokes at height ``z``: split where successive points are
    more than ``gap`` m apart (a pen-up)."""
    ink = np.asarray(ink, dtype=float).reshape(-1, 2)
    if ink.shape[0] == 0:
        return []
    points = np.column_stack([ink, np.full(ink.shape[0], z)])
    breaks = np.flatnonzero(np.linalg.norm(np.diff(ink, axis=0), axis=1) > gap) + 1
    return [stroke for stroke in np.split(points, breaks) if stroke.shape[0] > 0]


# ---------------------------------------------------------------------------------- the recording

def _smoothing_lines(report: Any, keys: Sequence[str]) -> list[str]:
    """Markdown lines: the derivative estimator and, per DOF, the median over the demonstrations
    of its window (samples, s) and noise estimate (the model's ``smoothing_`` report)."""
    if not report or str(report.get("method")) == "unknown":
        return ["smoothing: unknown (a model file from before issue 11)"]
    summary = smoothing_summary(report)
    lines = [f"smoothing: **{summary['method']}** (medians over the demonstrations)", "",
             "| DOF | window (samples) | window (s) | noise std |", "|---|---|---|---|"]

    def cell(key: str, j: int) -> str:
        values = summary[key]
        return "-" if j >= len(values) or values[j] is None else f"{values[j]:.4g}"

    for j, key in enumerate(keys):
        lines.append(f"| {key} | {cell('window', j)} | {cell('window_s', j)} | {cell('noise_std', j)} |")
    return lines


class RunRecording:
    """One rerun recording of a command (see the module docstring for paths and timelines).

    Parameters
    ----------
    path : str or PathLike, optional
        Write an ``.rrd`` file there (atomically, on :meth:`close`).
    spawn : bool
        Also start (or connect to) a rerun viewer on port :data:`cli.rerun_viewer.VIEWER_PORT`,
        if one can open a window (:func:`cli.rerun_viewer.spawn_viewer`); otherwise warn on
        stderr and go on.
    application_id : str
        The rerun application id (the viewer keeps one blueprint per application).
    recording_name : str, optional
        Shown by the viewer (e.g. the run directory's name).
    quiet : bool
        No warning on stderr when the viewer cannot start (the CLI's ``--quiet``).
    connect : str, optional
        Also stream to the viewer at this gRPC URL (``rerun+http://HOST:PORT/proxy``), e.g. one
        running on another machine (``rerun --serve-web`` there, or ``baxter-lfd view``).

    Attributes
    ----------
    path : Path or None
        The ``.rrd`` file (it exists only after :meth:`close`).
    log_seconds : float
        Wall time spent in the ``log_*`` calls so far (s), for the command's report.
    enabled : bool
        False for a no-op recording and after :meth:`close`.
    """

    def __init__(self, path: str | os.PathLike | None = None, *, spawn: bool = False,
                 application_id: str = "baxter-lfd", recording_name: str | None = None,
                 quiet: bool = False, connect: str | None = None) -> None:
        self.path: Path | None = Path(path) if path is not None else None
        self.quiet = quiet
        self._file: AtomicFile | None = None
        self._finalizer: weakref.finalize | None = None
        self._rec: rr.RecordingStream | None = None
        self._closed = False
        self._dirty = False
        self._demo_dofs: tuple[str, ...] = ()
        self._trajectories: dict[str, tuple[tuple[str, ...], str]] = {}
        self._model_dofs: tuple[str, ...] = ()
        self._cases: dict[str, dict[str, Any]] = {}
        self._scenes: list[str] = []
        self._paths3d: list[str] = []
        self._texts: list[str] = []
        self._images: list[str] = []
        self._events = 0
        self._videos: list[str] = []
        self._grpc = False
        self.log_seconds = 0.0                      # time spent in log_* (s), for reports
        if self.path is None and not spawn and connect is None:
            return
        rec = rr.RecordingStream(application_id)
        sinks: list[Any] = []
        if self.path is not None:
            self._file = AtomicFile(path, open_file=False)         # InvalidInputError if not writable
            self.path = self._file.path
            self._finalizer = weakref.finalize(self, self._file.discard)
            sinks.append(rr.FileSink(str(self._file.tmp)))
        url = spawn_viewer(rec, path=self.path, warn=self._viewer_warning) if spawn else None
        if url is not None:
            sinks.append(rr.GrpcSink(url))
        if connect is not None:                          # a viewer elsewhere (--connect URL)
            sinks.append(rr.GrpcSink(check_viewer_url(connect)))
            url = connect
        if not sinks:                                   # spawn only, and no viewer: a no-op
            return
        self._rec = rec
        rec.set_sinks(*sinks)
        if recording_name:
            rec.send_recording_name(recording_name)
        rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._grpc = url is not None

    # ------------------------------------------------------------------ lifecycle
    @property
    def enabled(self) -> bool:
        """False for a no-op recording and after :meth:`close`."""
        return self._rec is not None

    def _viewer_warning(self, message: str) -> None:
        """A one-line warning about the viewer, unless :attr:`quiet`."""
        if not self.quiet:
            _warn(message)

    def close(self) -> None:
        """Send the default blueprint (if anything was logged since the last one), flush, finish
        the file and rename it onto :attr:`path`. Idempotent."""
        if self._closed:
            return
        self._closed = True
        rec, self._rec = self._rec, None
        if rec is None:
            return
        try:
            try:
                if self._dirty:
                    rec.send_blueprint(self._blueprint(), make_active=True, make_default=True)
                try:
                    rec.flush(timeout_sec=10.0 if self._grpc else 1e38)
                except RuntimeError as exc:            # a viewer that went away: the file is fine
                    self._viewer_warning(f"rerun: {str(exc).splitlines()[0]}")
            finally:
                rec.disconnect()
            if self._file is not None:
                self._file.commit()                    # fsync, mode 0o666 & ~umask, rename onto path
                if self._finalizer is not None:
                    self._finalizer.detach()
        except BaseException:
            if self._finalizer is not None:              # no half-written file left behind
                self._finalizer()
            raise

    def discard(self) -> None:
        """Stop recording and delete the temporary file: no ``.rrd`` is left behind."""
        if self._closed:
            return
        self._closed = True
        rec, self._rec = self._rec, None
        if rec is not None:
            rec.disconnect()
        if self._finalizer is not None:
            self._finalizer()

    def __enter__(self) -> RunRecording:
        return self

    def __exit__(self, exc_type, exc, traceback) -> None:
        if exc_type is None:
            self.close()
        else:
            self.discard()

    def _timed(self, start: float) -> None:
        self.log_seconds += time.perf_counter() - start
        self._dirty = True

    # ------------------------------------------------------------------ small helpers
    def _scalars(self, entity: str, indexes: list[rr.TimeColumn], values: np.ndarray) -> None:
        """Send a column of scalars (T,) or (T, k) to ``entity``."""
        rr.send_columns(entity, indexes=indexes, columns=rr.Scalars.columns(scalars=np.asarray(values, float)),
                        recording=self._rec)

    def _style(self, entity: str, colors: Sequence[Sequence[int]], names: Sequence[str],
               widths: Sequence[float] | None = None) -> None:
        """Static line style of the series of ``entity``."""
        self._rec.log(entity, rr.SeriesLines(colors=list(colors), names=list(names),
                                             widths=list(widths) if widths is not None else None), static=True)

    # ------------------------------------------------------------------ demonstrations
    def log_demos(self, demos: DemoSet) -> None:
        """Each demonstration's positions over its own time (``demos/<dof>/demo<i>``); for a
        task-space set (``demos.space``, m, base frame) of 3 DOF also their 3-D paths
        (``demos/path``)."""
        if self._rec is None:
            return
        start = time.perf_counter()
        keys = dof_keys(demos.names)
        for i, (t, q) in enumerate(zip(demos.times, demos.positions, strict=True)):
            index = [_duration("time", t - t[0])]
            color = PALETTE[i % len(PALETTE)]
            for j, key in enumerate(keys):
                entity = f"demos/{_part(key)}/demo{i}"
                self._scalars(entity, index, q[:, j])
                self._style(entity, [color], [f"demo {i}"])
        if demos.space == "task" and demos.n_dof == 3:
            self._rec.log("demos/path", rr.LineStrips3D(
                demos.positions, radii=0.002, colors=[PALETTE[i % len(PALETTE)] for i in range(demos.n_demos)],
                labels=[f"demo {i}" for i in range(demos.n_demos)]), static=True)
            self._paths3d.append("demos/path")
        self._demo_dofs = keys
        self._timed(start)

    # ------------------------------------------------------------------ model
    def log_model(self, model: Any, demos: DemoSet | None = None) -> None:
        """The (phase, f) plane of each DOF: the training data (from the model if it was fitted
        in this process, else recomputed from ``demos``), for a GMM-DMP its components (2-sigma
        ellipses) and the GMR mean with a +-2 sigma band; for an LWR-DMP its forcing mean."""
        if self._rec is None:
            return
        start = time.perf_counter()
        keys = dof_keys(model.names_)
        for i, (u, f) in enumerate(forcing_data(model, demos)):
            self._model_data(keys, i, u, f)
        u = np.linspace(0.0, 1.0, _GMR_POINTS)
        mean, variance = model.forcing(np.exp(-model.alpha1 * u))
        index = [_phase(u)]
        is_gmm = isinstance(model, GMMDMP)
        for j, key in enumerate(keys):
            root = f"model/{_part(key)}"
            self._scalars(f"{root}/mean", index, mean[:, j])
            self._style(f"{root}/mean", [MEAN_COLOR], ["GMR mean" if is_gmm else "LWR mean"], [2.5])
            if is_gmm:
                sigma = np.sqrt(np.maximum(variance[:, j], 0.0))
                self._scalars(f"{root}/band", index, np.column_stack([mean[:, j] + 2 * sigma,
                                                                      mean[:, j] - 2 * sigma]))
                self._style(f"{root}/band", [BAND_COLOR] * 2, ["+2 sigma", "-2 sigma"], [1.0, 1.0])
                self._model_components(root, model, j)
        self._rec.log("model/summary", rr.TextDocument(self._model_summary(model, keys),
                                                       media_type=rr.MediaType.MARKDOWN), static=True)
        self._model_dofs = keys
        self._timed(start)

    def _model_data(self, keys: Sequence[str], i: int, u: np.ndarray, f: np.ndarray) -> None:
        """Forcing targets of demo ``i`` as points over phase u (T,), f (T, n_dof)."""
        index = [_phase(u)]
        color = PALETTE[i % len(PALETTE)]
        for j, key in enumerate(keys):
            entity = f"model/{_part(key)}/data/demo{i}"
            self._scalars(entity, index, f[:, j])
            self._rec.log(entity, rr.SeriesPoints(colors=[color], names=[f"f demo {i}"], marker_sizes=[1.5]),
                          static=True)

    def _model_components(self, root: str, model: GMMDMP, dof: int) -> None:
        """The 2-sigma ellipse of each GMM component of DOF ``dof`` as its upper and lower half."""
        for k, (mean, covariance) in enumerate(zip(model.means_[dof], model.covariances_[dof], strict=True)):
            x, upper, lower = ellipse_halves(mean, covariance)
            u = _to_normalised_time(model, x)
            keep = np.isfinite(u) & (u >= 0.0) & (u <= 1.0)         # the ellipse within the motion
            if keep.sum() < 2:
                continue
            order = np.argsort(u[keep], kind="stable")
            u, upper, lower = u[keep][order], upper[keep][order], lower[keep][order]
            entity = f"{root}/components/{k}"
            self._scalars(entity, [_phase(u)], np.column_stack([upper, lower]))
            weight = float(model.weights_[dof][k])
            self._style(entity, [COMPONENT_COLOR] * 2, [f"component {k} (w {weight:.2f})", f"component {k}"],
                        [1.0, 1.0])

    @staticmethod
    def _model_summary(model: Any, keys: Sequence[str]) -> str:
        """Markdown: the model's kind and, for a GMM-DMP, K per DOF."""
        lines = [f"**{type(model).__name__}**, {len(keys)} DOF, mean duration {model.duration_:.3f} s", ""]
        if isinstance(model, GMMDMP):
            lines += ["| DOF | K |", "|---|---|"]
            lines += [f"| {key} | {int(k)} |" for key, k in zip(keys, model.n_components_, strict=True)]
            lines += ["", f"phase coordinate: {model.phase_coordinate}"]
        else:
            lines.append(f"{getattr(model, 'n_basis', '?')} basis functions")
        lines += ["", *_smoothing_lines(getattr(model, "smoothing_", None), keys)]
        return "\n".join(lines)

    # ------------------------------------------------------------------ trajectories
    def log_trajectory(self, name: str, trajectory: Trajectory, *,
                       max_rate: float | None = TRAJECTORY_MAX_RATE) -> None:
        """A reproduced or retargeted trajectory: positions per DOF, velocities and accelerations
        (``trajectories/<name>/...``), at most ``max_rate`` Hz (None: every sample; the last
        sample is always kept); for a task-space trajectory (``trajectory.space``) of 3 DOF also
        its 3-D path."""
        if self._rec is None:
            return
        start = time.perf_counter()
        keys = dof_keys(trajectory.names)
        root = f"trajectories/{_part(name)}"
        order = list(self._trajectories).index(name) if name in self._trajectories else len(self._trajectories)
        color = TRAJECTORY_COLORS[order % len(TRAJECTORY_COLORS)]
        rows = decimated_rows(trajectory.t, max_rate)
        t, q, qd, qdd = (np.asarray(a)[rows] for a in (trajectory.t, trajectory.q, trajectory.qd, trajectory.qdd))
        index = [_duration("time", t - t[0])]
        for j, key in enumerate(keys):
            entity = f"{root}/q/{_part(key)}"
            self._scalars(entity, index, q[:, j])
            self._style(entity, [color], [name], [2.0])
        joint_colors = [PALETTE[j % len(PALETTE)] for j in range(len(keys))]
        for field, values in (("qd", qd), ("qdd", qdd)):
            self._scalars(f"{root}/{field}", index, values)
            self._style(f"{root}/{field}", joint_colors, [f"{field} {key}" for key in keys])
        if trajectory.space == "task" and trajectory.n_dof == 3:
            self._rec.log(f"{root}/path", rr.LineStrips3D([q], radii=0.002, colors=[color],
                                                          labels=[name]), static=True)
            self._paths3d.append(f"{root}/path")
        self._trajectories[name] = (keys, trajectory.space)
        self._timed(start)

    # ------------------------------------------------------------------ tracking
    def log_tracking(self, case: str, series: Mapping[str, Any]) -> None:
        """The time series of one closed-loop run (a dict of :func:`evaluate_tracking` or
        :func:`cli.artifacts.load_tracking`): per joint q, q_ref and e; the envelope +-delta;
        tau, the NN compensation, W-hat_G column norms and the tool position."""
        if self._rec is None:
            return
        start = time.perf_counter()
        root = f"tracking/{_part(case)}"
        t = np.asarray(series["t"], dtype=float)
        index = [_duration("time", t)]
        q = np.asarray(series["q"], dtype=float) if "q" in series else None
        n = q.shape[1] if q is not None else np.asarray(series["error"]).shape[1]
        joints = tracking_joint_keys(n)
        colors = [PALETTE[j % len(PALETTE)] for j in range(n)]
        order = list(self._cases).index(case) if case in self._cases else len(self._cases)
        case_color = CASE_COLORS[order % len(CASE_COLORS)]
        logged: dict[str, Any] = {"joints": joints, "fields": [], "extra": [], "progress": [], "color": case_color,
                                  "error_range": None}
        for field in ("q", "q_ref", "error"):
            if field not in series:
                continue
            values = np.asarray(series[field], dtype=float)
            for j, joint in enumerate(joints):
                entity = f"{root}/{_part(joint)}/{field}"
                self._scalars(entity, index, values[:, j])
                # the error in the case's colour: it is what the comparison views overlay
                color = {"q_ref": REFERENCE_COLOR, "error": case_color}.get(field, colors[j])
                label = {"q": f"q {joint} (rad)", "q_ref": f"q_ref {joint} (rad)",
                         "error": f"e {joint} {case} (rad)"}[field]
                self._style(entity, [color], [label], [1.0 if field == "q_ref" else 1.5])
            logged["fields"].append(field)
            if field == "error":
                logged["error_range"] = _readable_range(t, values)
        if "delta" in series:
            delta = np.asarray(series["delta"], dtype=float)
            self._scalars(f"{root}/envelope", index, np.column_stack([delta, -delta]))
            self._style(f"{root}/envelope", [ENVELOPE_COLOR] * 2, ["+delta", "-delta"], [1.5, 1.5])
            logged["envelope"] = True
        for field, label in (("compensation", "NN (N·m)"), ("w_g_column_norms", "|W_G|"), ("tau", "tau (N·m)")):
            values = np.asarray(series.get(field, []), dtype=float)
            if values.ndim != 2 or values.shape[0] != t.size or not np.isfinite(values).any():
                continue
            if field != "tau" and not np.any(np.nan_to_num(values)):     # a case without learning: nothing to show
                continue
            self._scalars(f"{root}/{field}", index, values)
            names = [f"{label} {joints[j]}" if values.shape[1] == n else f"{label} {j}"
                     for j in range(values.shape[1])]
            self._style(f"{root}/{field}", [PALETTE[j % len(PALETTE)] for j in range(values.shape[1])], names)
            logged["extra"].append(field)
        tool = np.asarray(series.get("tool_pos", []), dtype=float)
        if tool.ndim == 2 and tool.shape == (t.size, 3):
            self._scalars(f"{root}/tool_pos", index, tool)
            self._style(f"{root}/tool_pos", PALETTE[:3], ["tool x (m)", "tool y (m)", "tool z (m)"])
            logged["extra"].append("tool_pos")
        for key in sorted(k for k in series if k.startswith("progress_")):
            values = np.asarray(series[key], dtype=float).ravel()
            if values.shape != t.shape:
                continue
            name = key[len("progress_"):]
            self._scalars(f"{root}/progress/{_part(name)}", index, values)
            self._style(f"{root}/progress/{_part(name)}", [case_color], [f"{name} {case}"], [2.0])
            logged["progress"].append(name)
        self._cases[case] = logged
        self._timed(start)

    # ------------------------------------------------------------------ scene
    def log_scene(self, case: str, model: mujoco.MjModel, series: Mapping[str, Any], *,
                  max_rate: float = SCENE_MAX_RATE) -> None:
        """The 3-D scene of one run: each body's geoms (static, in the body frame) and its pose at
        the scene samples (``scene_t``, ``body_pos`` (S, nbody, 3), ``body_quat`` (S, nbody, 4,
        w x y z); decimated to at most ``max_rate`` Hz; the rest pose at ``qpos0`` without
        samples), the tool point and path (``tool_pos``) and the ink trace (``ink`` (n, 2) m, on
        the paper) if the series has one."""
        if self._rec is None:
            return
        start = time.perf_counter()
        root = f"scene/{_part(case)}"
        scene_t = np.asarray(series.get("scene_t", []), dtype=float).ravel()
        body_pos = np.asarray(series.get("body_pos", np.zeros((0, model.nbody, 3))), dtype=float)
        body_quat = np.asarray(series.get("body_quat", np.zeros((0, model.nbody, 4))), dtype=float)
        if scene_t.size and body_pos.shape[1:] != (model.nbody, 3):
            raise ValueError(f"log_scene({case!r}): body_pos has shape {body_pos.shape}, the model has "
                             f"{model.nbody} bodies: expected ({scene_t.size}, {model.nbody}, 3)")
        if scene_t.size:
            keep = scene_rows(scene_t, body_pos, max_rate)
            scene_t, body_pos, body_quat = scene_t[keep], body_pos[keep], body_quat[keep]
        else:
            rest_pos, rest_quat = rest_poses(model)
            body_pos, body_quat = rest_pos[None], rest_quat[None]
        self._log_bodies(root, model, scene_t, body_pos, body_quat)
        self._log_tool(root, series, scene_t)
        self._log_targets(root, model, series, body_pos)
        ink = series.get("ink")
        if ink is None:                                 # an evaluate_tracking result: in its task info
            ink = series.get("task_info", {}).get("ink")
        if ink is not None and np.asarray(ink).size:
            from envs.tasks.draw import PAPER_Z

            strokes = ink_strokes(np.asarray(ink, dtype=float), PAPER_Z + _INK_LIFT)
            self._rec.log(f"{root}/ink", rr.LineStrips3D(strokes, radii=0.0008, colors=[INK_COLOR]), static=True)
        if case not in self._scenes:
            self._scenes.append(case)
        self._timed(start)

    def _log_bodies(self, root: str, model: mujoco.MjModel, scene_t: np.ndarray, body_pos: np.ndarray,
                    body_quat: np.ndarray) -> None:
        """Static geometry per body and the body poses (static where a body does not move)."""
        import mujoco

        index = [_duration("time", scene_t)] if scene_t.size else []
        for body, geoms in visible_geoms_by_body(model).items():
            entity = f"{root}/bodies/{_part(object_name(model, mujoco.mjtObj.mjOBJ_BODY, body, 'body'))}"
            pos, quat = body_pos[:, body], xyzw(body_quat[:, body])
            moving = pos.shape[0] > 1 and (np.ptp(pos, axis=0).max() > 1e-9 or np.ptp(quat, axis=0).max() > 1e-9)
            if moving:
                rr.send_columns(entity, indexes=index,
                                columns=rr.Transform3D.columns(translation=pos, quaternion=quat),
                                recording=self._rec)
            else:
                self._rec.log(entity, rr.Transform3D(translation=pos[0], quaternion=quat[0]), static=True)
            for shape, archetype in geom_archetypes(model, geoms).items():
                self._rec.log(f"{entity}/{shape}", archetype, static=True)

    def _log_tool(self, root: str, series: Mapping[str, Any], scene_t: np.ndarray) -> None:
        """The tool point at the scene samples and its trail so far (growing with time; the whole
        path, static, where there are no scene samples)."""
        tool = np.asarray(series.get("tool_pos", []), dtype=float)
        if tool.ndim != 2 or tool.shape[0] < 1 or tool.shape[1] != 3:
            return
        t = np.asarray(series.get("t", []), dtype=float)
        if not (scene_t.size and t.size == tool.shape[0]):
            self._rec.log(f"{root}/tool_path", rr.LineStrips3D([tool], radii=0.001, colors=[TOOL_COLOR]),
                          static=True)
            return
        index = [_duration("time", scene_t)]
        at = np.column_stack([np.interp(scene_t, t, tool[:, k]) for k in range(3)])
        rr.send_columns(f"{root}/tool", indexes=index, columns=rr.Points3D.columns(positions=at),
                        recording=self._rec)
        self._rec.log(f"{root}/tool", rr.Points3D.from_fields(radii=0.008, colors=[TOOL_COLOR]), static=True)
        # the trail up to each scene sample, at most TRAIL_POINTS points each (bounded size)
        strips = []
        for time_s in scene_t:
            upto = tool[: max(int(np.searchsorted(t, time_s, side="right")), 1)]
            step = max(1, int(np.ceil(len(upto) / TRAIL_POINTS)))
            strips.append(np.vstack([upto[::step], upto[-1:]]))
        rr.send_columns(f"{root}/tool_path", indexes=index,
                        columns=rr.LineStrips3D.columns(strips=strips).partition([1] * len(strips)),
                        recording=self._rec)
        self._rec.log(f"{root}/tool_path", rr.LineStrips3D.from_fields(radii=0.001, colors=[TOOL_COLOR]),
                      static=True)

    def _log_targets(self, root: str, model: mujoco.MjModel, series: Mapping[str, Any],
                     body_pos: np.ndarray) -> None:
        """What the motion aims at, static: the reference tool path (forward kinematics of
        ``q_ref``, grey), the circle of the tracking task, and a label on each cup (above its
        position at the first scene sample, ``body_pos`` (S, nbody, 3) m)."""
        import mujoco

        from envs.robot import get_handles

        q_ref = np.asarray(series.get("q_ref", []), dtype=float)
        handles = get_handles(model)
        if q_ref.ndim == 2 and q_ref.shape[0] and q_ref.shape[1] == len(handles.qpos_adr):
            data = mujoco.MjData(model)
            path = []
            for q in q_ref[:: max(1, q_ref.shape[0] // (2 * TRAIL_POINTS))]:
                data.qpos[handles.qpos_adr] = q
                mujoco.mj_kinematics(model, data)
                path.append(data.site_xpos[handles.tool_site_id].copy())
            self._rec.log(f"{root}/reference_path", rr.LineStrips3D([np.array(path)], radii=0.0007,
                                                                    colors=[REFERENCE_COLOR]), static=True)
        if str(series.get("env_id", "")).endswith("BaxterTrack-v0"):
            from envs.tasks.track import CIRCLE_PERIOD, circle_positions

            circle = circle_positions(np.linspace(0.0, CIRCLE_PERIOD, 121))
            self._rec.log(f"{root}/target", rr.LineStrips3D([circle], radii=0.0015, colors=[ENVELOPE_COLOR],
                                                            labels=["target circle"]), static=True)
        cups = [b for b in range(model.nbody) if (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or "")
                .startswith("cup")]
        if cups:
            names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in cups]
            self._rec.log(f"{root}/labels", rr.Points3D([body_pos[0, b] + (0.0, 0.0, 0.12) for b in cups],
                                                        radii=0.0, labels=names, show_labels=True), static=True)

    # ------------------------------------------------------------------ texts
    def log_text(self, path: str, text: str, *, media_type: str = rr.MediaType.MARKDOWN) -> None:
        """A text (static) at ``text/<path>``: e.g. the summary table (Markdown) or the scenario
        (``media_type="text/plain"``)."""
        if self._rec is None:
            return
        start = time.perf_counter()
        path = path.strip("/")
        path = path[len("text/"):] if path.startswith("text/") else path
        entity = "text/" + "/".join(_part(part) for part in path.split("/"))
        self._rec.log(entity, rr.TextDocument(text, media_type=media_type), static=True)
        if entity not in self._texts:
            self._texts.append(entity)
        self._timed(start)

    def log_environments(self, rows: Sequence[Mapping[str, Any]]) -> None:
        """The environments (e.g. of ``baxter-lfd envs``) as a static Markdown table at
        ``text/environments``: one row per ``{"id": ..., "summary": ...}``."""
        if self._rec is None:
            return
        lines = ["| id | summary |", "|---|---|"]
        lines += [f"| {_markdown_cell(row.get('id', ''))} | {_markdown_cell(row.get('summary', ''))} |"
                  for row in rows]
        self.log_text("environments", "\n".join(lines))

    # ------------------------------------------------------------------ video
    def log_video(self, case: str, mp4_path: str | os.PathLike, frame_times_s: np.ndarray) -> None:
        """A case's MP4 (:mod:`cli.video`) as a static :class:`rerun.AssetVideo` at
        ``video/<case>`` with its frames on the ``time`` timeline (``frame_times_s`` (F,) s)."""
        if self._rec is None:
            return
        from .video import log_video

        start = time.perf_counter()
        entity = f"video/{_part(case)}"
        log_video(self._rec, entity, mp4_path, frame_times_s)
        if entity not in self._videos:
            self._videos.append(entity)
        self._timed(start)

    # ------------------------------------------------------------------ properties and events
    def log_properties(self, properties: Mapping[str, Any]) -> None:
        """The run's metadata as the recording's properties (rerun's ``send_property``, shown in
        the viewer's recording panel): ``properties`` maps names to a str, number or bool (e.g.
        scenario, seed, controllers, actuation, revision, passed, one entry per check); None
        values are left out."""
        if self._rec is None:
            return
        start = time.perf_counter()
        values = {str(key): value for key, value in properties.items() if value is not None}
        if values:
            self._rec.send_property("run", rr.AnyValues(**values))
        self._timed(start)

    def log_event(self, text: str, *, level: str = "INFO") -> None:
        """One line of the stages' text log (``log/stages``, on the ``event`` sequence timeline):
        a stage, its timing or a warning (``level`` "INFO", "WARN" or "ERROR")."""
        if self._rec is None:
            return
        start = time.perf_counter()
        self._events += 1
        self._rec.set_time("event", sequence=self._events)
        self._rec.log("log/stages", rr.TextLog(text, level=level))
        self._rec.reset_time()
        self._timed(start)

    # ------------------------------------------------------------------ images
    def log_image(self, path: str, png_file: str | os.PathLike) -> None:
        """A PNG file (e.g. a figure of ``baxter-lfd report``) as a static
        :class:`rerun.EncodedImage` at ``report/<path>``."""
        if self._rec is None:
            return
        start = time.perf_counter()
        path = path.strip("/")
        path = path[len("report/"):] if path.startswith("report/") else path
        entity = "report/" + "/".join(_part(part) for part in path.split("/"))
        self._rec.log(entity, rr.EncodedImage(contents=Path(png_file).read_bytes(), media_type="image/png"),
                      static=True)
        if entity not in self._images:
            self._images.append(entity)
        self._timed(start)

    # ------------------------------------------------------------------ blueprint
    def send_blueprint(self) -> None:
        """Send the default blueprint for what was logged so far (also done by :meth:`close`)."""
        if self._rec is None:
            return
        self._rec.send_blueprint(self._blueprint(), make_active=True, make_default=True)
        self._dirty = False

    def _blueprint(self) -> rrb.Blueprint:
        """Scenes on the left, plots and texts in tabs on the right, time panel on ``time``."""
        tabs: list[Any] = []
        if self._demo_dofs or self._trajectories:
            tabs.append(self._demos_tab())
        if self._trajectories:
            tabs.append(rrb.Grid(*[rrb.Vertical(
                rrb.TimeSeriesView(name=f"{name}: qd ({'m/s' if space == 'task' else 'rad/s'})",
                                   origin=f"trajectories/{_part(name)}/qd"),
                rrb.TimeSeriesView(name=f"{name}: qdd ({'m/s²' if space == 'task' else 'rad/s²'})",
                                   origin=f"trajectories/{_part(name)}/qdd"), name=name)
                for name, (_, space) in self._trajectories.items()], name="velocities"))
        if self._model_dofs:
            views = [rrb.TimeSeriesView(name=f"f {dof}", origin=f"model/{_part(dof)}") for dof in self._model_dofs]
            views.append(rrb.TextDocumentView(name="model", origin="model/summary"))
            tabs.append(rrb.Grid(*views, name="model (phase, f)"))
        if self._cases:
            tabs.insert(0, self._comparison_tab())
        tabs += [self._tracking_tab(case, logged) for case, logged in self._cases.items()]
        tabs += [rrb.TextDocumentView(name=entity[len("text/"):], origin=entity) for entity in self._texts
                 if not (self._cases and entity == "text/summary")]          # the summary is on the first tab
        if self._events:
            tabs.append(rrb.TextLogView(name="log", origin="log"))
        if self._images:
            tabs.append(rrb.Tabs(*[rrb.Spatial2DView(name=entity[len("report/"):], origin=entity)
                                   for entity in self._images], name="report"))
        scenes = [rrb.Spatial2DView(name=entity[len("video/"):] + " (video)", origin=entity)
                  for entity in self._videos]
        scenes += [self._scene_view(case) for case in self._scenes]
        if not scenes and self._paths3d:
            scenes.append(rrb.Spatial3DView(name="task space", origin="/", contents=list(self._paths3d)))
        parts: list[Any] = []
        if scenes:
            parts.append(rrb.Tabs(*scenes, name="scene"))
        if tabs:
            parts.append(rrb.Tabs(*tabs, name="plots"))
        if not parts:
            layout: Any = rrb.Vertical(name="empty")
        elif len(parts) == 1:
            layout = parts[0]
        else:
            layout = rrb.Horizontal(*parts, column_shares=[2, 3])
        return rrb.Blueprint(layout, rrb.TimePanel(timeline="time"), rrb.SelectionPanel(state="collapsed"))

    def _comparison_tab(self) -> rrb.Grid:
        """The first screen: each joint's error with every case overlaid (in the cases' colours,
        a fixed y-range that shows the errors after the first second; the first case's envelope
        a series of its own, to hide from the legend), the task's outcome over time and the
        summary table."""
        cases = list(self._cases.items())
        joints: list[str] = []
        for _, logged in cases:
            joints += [joint for joint in logged["joints"] if joint not in joints]
        views: list[Any] = []
        envelope = next((f"tracking/{_part(case)}/envelope" for case, logged in cases if logged.get("envelope")),
                        None)
        for j, joint in enumerate(joints):
            ranges = [logged["error_range"][j] for _, logged in cases
                      if logged["error_range"] is not None and j < len(logged["error_range"])]
            contents = [f"tracking/{_part(case)}/{_part(joint)}/error" for case, logged in cases
                        if "error" in logged["fields"] and joint in logged["joints"]]
            if not contents:
                continue
            if envelope is not None:
                contents.append(envelope)
            limit = max(ranges) if ranges else None
            views.append(rrb.TimeSeriesView(
                name=f"e {joint} (rad), all cases", origin="/", contents=contents,
                axis_y=rrb.ScalarAxis(range=(-limit, limit)) if limit else None,
                plot_legend=rrb.PlotLegend(corner="RightTop")))
        names: list[str] = []
        for _, logged in cases:
            names += [name for name in logged["progress"] if name not in names]
        views += [rrb.TimeSeriesView(name=f"task: {name} (share)", origin="/",
                                     contents=[f"tracking/{_part(case)}/progress/{_part(name)}"
                                               for case, logged in cases if name in logged["progress"]],
                                     axis_y=rrb.ScalarAxis(range=(0.0, 1.0))) for name in names]
        if "text/summary" in self._texts:
            views.append(rrb.TextDocumentView(name="summary", origin="text/summary"))
        return rrb.Grid(*views, name="compare", grid_columns=3)

    def _demos_tab(self) -> rrb.Grid:
        """One plot per DOF: the demonstrations and the trajectories' positions."""
        dofs = list(self._demo_dofs)
        for keys, _ in self._trajectories.values():
            dofs += [key for key in keys if key not in dofs]
        views = []
        for dof in dofs:
            contents = [f"demos/{_part(dof)}/**"]
            contents += [f"trajectories/{_part(name)}/q/{_part(dof)}"
                         for name, (keys, _) in self._trajectories.items() if dof in keys]
            views.append(rrb.TimeSeriesView(name=dof, origin="/", contents=contents))
        return rrb.Grid(*views, name="demonstrations")

    def _tracking_tab(self, case: str, logged: Mapping[str, Any]) -> rrb.Grid:
        """Per joint q against q_ref over e with +-delta; the NN torques, W-hat_G and tau."""
        root = f"tracking/{_part(case)}"
        cells: list[Any] = []
        for joint in logged["joints"]:
            base = f"{root}/{_part(joint)}"
            pair = []
            if {"q", "q_ref"} & set(logged["fields"]):
                pair.append(rrb.TimeSeriesView(name=f"{joint}: q, q_ref", origin="/",
                                               contents=[f"{base}/q", f"{base}/q_ref"]))
            if "error" in logged["fields"]:
                contents = [f"{base}/error"] + ([f"{root}/envelope"] if logged.get("envelope") else [])
                pair.append(rrb.TimeSeriesView(name=f"{joint}: e, ±delta", origin="/", contents=contents))
            if pair:
                cells.append(rrb.Vertical(*pair, name=joint))
        titles = {"compensation": "NN compensation (N·m)", "w_g_column_norms": "W_G column norms (-)",
                  "tau": "tau (N·m)", "tool_pos": "tool position (m)"}
        torques = [rrb.TimeSeriesView(name=titles[field], origin=f"{root}/{field}") for field in logged["extra"]
                   if field != "tool_pos"]
        if torques:
            cells.append(rrb.Vertical(*torques, name="torques"))
        if "tool_pos" in logged["extra"]:
            cells.append(rrb.TimeSeriesView(name=titles["tool_pos"], origin=f"{root}/tool_pos"))
        return rrb.Grid(*cells, name=f"tracking {case}", grid_columns=4)

    def _scene_view(self, case: str) -> rrb.Spatial3DView:
        """The 3-D view of one case (and the task-space paths), seen from the front right."""
        return rrb.Spatial3DView(
            name=f"scene {case}", origin="/", contents=[f"scene/{_part(case)}/**", *self._paths3d],
            eye_controls=rrb.EyeControls3D(position=(2.2, -0.8, 0.9), look_target=(0.5, 0.2, -0.1),
                                           eye_up=(0.0, 0.0, 1.0)))

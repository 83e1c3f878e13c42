"""``baxter-lfd report RUN_DIR``: the paper's figures drawn from a run directory.

:func:`make_report` reads a run directory (layout of :mod:`cli.artifacts`) and writes PNG
figures into ``RUN_DIR/report`` (or another folder), each atomically. It draws every figure
the run's contents allow and skips the others (a run without a retargeted trajectory gets no
Fig. 11, a tracking case without NN learning no Fig. 8). It refuses a run whose manifest status
is not ``"complete"`` (a killed or failed run: its artefacts may be partial) and a run with
nothing to draw:

=============================== =========== ========================================================
file                            paper       content
=============================== =========== ========================================================
``fig06_tracking_<case>.png``   Fig. 6      per joint: reference (dashed) and actual (solid) joint
                                            angle (rad) against time (s), one figure per tracking case
``fig07_errors.png``            Fig. 7      per joint: tracking error (mrad) against time, one line
                                            per case (e.g. rbfnn vs no-nn, Fig. 7a/7b), the
                                            prescribed-performance envelope +-delta(t) shaded and the
                                            +-0.04 rad band dotted
``fig08_nn_<case>.png``         Fig. 8      adaptive cases only (finite compensation): (a) NN
                                            compensation torque (N m) per joint, (b) column norms of
                                            W-hat_G (-) over time
``fig10_reproduction.png``      Fig. 10     per DOF: the demonstrations (thin grey, against their own
                                            time) and the reproduction (bold)
``fig11_generalisation.png``    Fig. 11     per DOF: the reproduction and every retargeted
                                            trajectory (names starting ``retarget``), end points
                                            (goals) marked
``fig15_drawing.png``           Figs. 13b,  drawing runs (task ``draw``): (a) the paper, the ideal
                                15          sinusoid, the demonstrations' tool paths and the
                                            reproduction in the x-y plane; (b) the ink trace; (c) the
                                            deviation x - x_target(y) (mm) of each, mean distances to
                                            the target curve in the legends
``<case>_frames.png``           -           filmed cases (``run --video``): :data:`STRIP_FRAMES`
                                            frames of ``video/<case>.mp4`` side by side, from its
                                            first frame to its last (:func:`video_strip`)
=============================== =========== ========================================================

``baxter-lfd report SWEEP_DIR`` on a sweep over cup positions of the pour (``pour_table_map``)
draws the generalisation map instead (:func:`make_cup_map`): ``SWEEP_DIR/report/pour_map.png``,
the table from above with each cup coloured by the share poured (0-100 %), failures marked by
cause (retarget refused: reach, joint limit, tilt; tracking unstable; poured < 90 %), the
demonstrated cup and a 12 cm circle around it; and :func:`format_cup_map_summary`'s text.

Units are on every axis (time s, joint angles rad, errors mrad, torques N m, task space m or
mm), panels are titled with the DOF names stored in the run (``left_s0`` ... for Baxter joints)
and each figure's suptitle names the run, its scenario and task, and the tracking case.

Drawing uses :class:`matplotlib.figure.Figure` with an explicit Agg canvas, never pyplot and
never ``matplotlib.use``: the figures need no display and the caller's pyplot backend and
global state are left alone, so the module is safe in a library and from threads. matplotlib
is optional (``pip install 'baxter-lfd[plots]'``) and imported only by :func:`make_report`.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from dmp_pipeline import DemoSet, Trajectory
from dmp_pipeline.atomic import atomic_output, output_path
from dmp_pipeline.errors import InvalidInputError
from dmp_pipeline.validation import check_int

from . import artifacts

if TYPE_CHECKING:                                   # matplotlib is optional
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from envs.tasks.draw import TargetPlacement

__all__ = ["CupResult", "RunContents", "format_cup_map_summary", "is_sweep_dir", "load_run", "make_cup_map",
           "make_report", "summarise_cup_map"]

MATPLOTLIB_HINT = "baxter-lfd report needs matplotlib: pip install 'baxter-lfd[plots]'"
#: The paper's error band (rad), used when a tracking file stores none.
DEFAULT_BAND = 0.04

# Figure styling: explicit sizes (no global rcParams changes).
_TITLE_SIZE = 9
_LABEL_SIZE = 8
_TICK_SIZE = 7
_LEGEND_SIZE = 7.5
_SUPTITLE_SIZE = 10
_PANEL_SIZE = (2.75, 2.1)                          # inches per small panel
_CASE_COLOURS = {"rbfnn": "tab:blue", "no-nn": "tab:red", "computed-torque": "tab:green"}
_OTHER_COLOURS = ("tab:purple", "tab:orange", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")
_JOINT_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink",
                  "tab:gray", "tab:olive", "tab:cyan")
_RETARGET_COLOURS = ("tab:orange", "tab:green", "tab:purple", "tab:red", "tab:brown", "tab:cyan")
_INK_COLOUR = "#1f3cc8"                            # the paper's Fig. 15b: the robot's curve is blue
_REPRODUCTION_TASK_COLOUR = "tab:orange"


# ----------------------------------------------------------------------------- the run's contents
@dataclass
class RunContents:
    """What :func:`load_run` found in a run directory.

    Attributes
    ----------
    path : Path
        The run directory.
    manifest, metrics : dict
        ``manifest.json`` and ``metrics.json`` (empty dict when there is no metrics file).
    demos : DemoSet or None
        The demonstrations (joint angles in rad, or task-space x, y, z in m for a drawing run).
    trajectories : dict of str to Trajectory
        The run's rollouts by name (``"reproduction"``, ``"retarget-..."``), in manifest order.
    tracking : dict of str to dict
        Closed-loop time series by case (:func:`cli.artifacts.load_tracking`).
    """

    path: Path
    manifest: dict[str, Any]
    metrics: dict[str, Any] = field(default_factory=dict)
    demos: DemoSet | None = None
    trajectories: dict[str, Trajectory] = field(default_factory=dict)
    tracking: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def scenario(self) -> dict[str, Any]:
        """The manifest's scenario (empty if missing)."""
        scenario = self.manifest.get("scenario")
        return scenario if isinstance(scenario, dict) else {}

    @property
    def task(self) -> str:
        """The scenario's task (``"pour"``, ``"draw"``, ``"circle"``) or ``""``."""
        return str(self.scenario.get("task", ""))

    def title(self, case: str | None = None) -> str:
        """Suptitle naming the run, its scenario and task, and optionally a tracking case."""
        parts = [f"run {self.path.name}"]
        name = self.scenario.get("name")
        if name:
            parts.append(f"scenario {name!s}" + (f" (task {self.task})" if self.task else ""))
        elif self.task:
            parts.append(f"task {self.task}")
        if case is not None:
            parts.append(f"case {case}")
        return " | ".join(parts)

    def case_summary(self, case: str) -> dict[str, Any]:
        """The case's entry of ``metrics.json`` (empty if missing)."""
        cases = self.metrics.get("cases")
        summary = cases.get(case) if isinstance(cases, dict) else None
        return summary if isinstance(summary, dict) else {}


def _read_json(path: Path, what: str) -> dict[str, Any]:
    """A JSON object from ``path``; InvalidInputError naming the path if unreadable or not an object."""
    try:
        value = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InvalidInputError(f"{path}: unreadable {what} ({exc})") from None
    if not isinstance(value, dict):
        raise InvalidInputError(f"{path}: {what} is not a JSON object")
    return value


def _artifact(run_dir: Path, relpath: Any) -> Path | None:
    """The artefact at ``relpath`` (relative to the run directory) if it names an existing file."""
    if not isinstance(relpath, str) or not relpath:
        return None
    path = run_dir / relpath
    return path if path.is_file() else None


def _named_artifacts(run_dir: Path, entries: Any) -> dict[str, Path]:
    """``{name: path}`` of the existing files of a manifest mapping ``{name: relpath}``."""
    if not isinstance(entries, dict):
        return {}
    found = {str(name): _artifact(run_dir, relpath) for name, relpath in entries.items()}
    return {name: path for name, path in found.items() if path is not None}


def _first_line(value: Any) -> str:
    """``value`` as text on one line (its first non-empty line), without a trailing ``": "``."""
    lines = [line.strip() for line in str(value).splitlines() if line.strip()]
    return lines[0].rstrip(": ") if lines else ""


def load_run(run_dir: str | os.PathLike, *, allow_incomplete: bool = False) -> RunContents:
    """Read the manifest, metrics, demonstrations, trajectories and tracking files of a run.

    Artefacts the manifest does not list, or whose file is missing, are left out. Raises
    :class:`InvalidInputError` (one line, naming the path) for a missing run directory, a
    path that is a file, a missing or unreadable ``manifest.json``, a manifest whose
    ``format`` is not ``"baxter-lfd/run"``, a run whose ``status`` is not ``"complete"``
    (``"running"`` after a kill, ``"failed"`` after an error or Ctrl-C: its artefacts may be
    partial; ``allow_incomplete=True`` reads it anyway), and for a listed file that is corrupted.
    """
    path = Path(run_dir)
    if path.exists() and not path.is_dir():
        raise InvalidInputError(f"{path}: not a run directory (a file)")
    if not path.is_dir():
        raise InvalidInputError(f"{path}: no such run directory")
    manifest_path = path / artifacts.MANIFEST
    if not manifest_path.is_file():
        raise InvalidInputError(f"{path}: not a run directory (no {artifacts.MANIFEST})")
    manifest = _read_json(manifest_path, "manifest")
    if manifest.get("format") != artifacts.RUN_FORMAT:
        raise InvalidInputError(f"{manifest_path}: not a baxter-lfd run (format {manifest.get('format')!r}, "
                                f"expected {artifacts.RUN_FORMAT!r})")
    status = manifest.get("status")
    if status != "complete" and not allow_incomplete:
        detail = f"status {_first_line(status)}" if status is not None else "no status"
        error = _first_line(manifest.get("error", ""))
        raise InvalidInputError(f"{path}: the run did not complete ({detail}{': ' + error if error else ''}); "
                                "its artefacts may be partial")
    metrics_path = path / artifacts.METRICS
    metrics = _read_json(metrics_path, "metrics") if metrics_path.is_file() else {}
    listed = manifest.get("artifacts") if isinstance(manifest.get("artifacts"), dict) else {}
    demos_path = _artifact(path, listed.get("demos"))
    return RunContents(
        path=path, manifest=manifest, metrics=metrics,
        demos=DemoSet.load(demos_path) if demos_path else None,
        trajectories={name: Trajectory.load(p)
                      for name, p in _named_artifacts(path, listed.get("trajectories")).items()},
        tracking={case: artifacts.load_tracking(p)
                  for case, p in _named_artifacts(path, listed.get("tracking")).items()},
    )


# ----------------------------------------------------------------------------- matplotlib plumbing
def _import_matplotlib() -> tuple[type, type]:
    """``(Figure, FigureCanvasAgg)``, or InvalidInputError with the install hint."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        raise InvalidInputError(MATPLOTLIB_HINT) from None
    return Figure, FigureCanvasAgg


@dataclass(frozen=True)
class _Canvas:
    """Makes figures on an Agg canvas (no pyplot, no layout engine: the margins are fixed in
    inches, which keeps a figure to one draw)."""

    figure_type: type
    canvas_type: type
    dpi: int

    def figure(self, width: float, height: float, *, left: float = 0.75, right: float = 0.15,
               top: float = 0.55, bottom: float = 0.48) -> Figure:
        """A new figure of ``width`` x ``height`` inches whose panels keep the given margins (inches)."""
        fig = self.figure_type(figsize=(width, height), dpi=self.dpi)
        self.canvas_type(fig)
        fig.subplots_adjust(left=left / width, right=1 - right / width, top=1 - top / height,
                            bottom=bottom / height)
        return fig


def _save_png_atomic(fig: Figure, path: Path, dpi: int) -> None:
    """Write ``fig`` as a PNG to ``path`` atomically (:func:`dmp_pipeline.atomic.atomic_output`)."""
    with atomic_output(path) as handle:
        fig.savefig(handle, format="png", dpi=dpi)


def _style(ax: Axes, title: str | None = None, xlabel: str | None = None, ylabel: str | None = None) -> None:
    """Title, axis labels, tick sizes and a light grid."""
    if title:
        ax.set_title(title, fontsize=_TITLE_SIZE)
    if xlabel:
        ax.set_xlabel(xlabel, fontsize=_LABEL_SIZE)
    if ylabel:
        ax.set_ylabel(ylabel, fontsize=_LABEL_SIZE)
    ax.tick_params(labelsize=_TICK_SIZE)
    ax.locator_params(nbins=4)
    ax.grid(True, linewidth=0.4, alpha=0.4)


def _suptitle(fig: Figure, text: str) -> None:
    fig.suptitle(text, fontsize=_SUPTITLE_SIZE)


def _panel_grid(canvas: _Canvas, n: int, max_cols: int = 4) -> tuple[Figure, list[Axes], Axes | None]:
    """A figure with ``n`` small panels in rows of up to ``max_cols``; the first unused grid slot
    (if any) is returned as an axis-less panel for the legend, else ``None``."""
    cols = min(max_cols, max(n, 1))
    rows = math.ceil(n / cols)
    legend_below = 0.0 if rows * cols > n else 0.3
    fig = canvas.figure(_PANEL_SIZE[0] * cols + 0.4, _PANEL_SIZE[1] * rows + 0.6 + legend_below,
                        bottom=0.48 + legend_below)
    grid = fig.subplots(rows, cols, squeeze=False, gridspec_kw={"wspace": 0.36, "hspace": 0.62})
    axes = list(grid.ravel())
    spare = axes[n:]
    legend_ax = spare[0] if spare else None
    for ax in spare:
        ax.set_axis_off()
    return fig, axes[:n], legend_ax


def _legend(fig: Figure, legend_ax: Axes | None, handles: Sequence[Any], labels: Sequence[str],
            note: str | None = None) -> None:
    """The figure's legend in the spare panel, or below the panels if there is none."""
    if legend_ax is not None:
        legend_ax.legend(handles, labels, loc="center", fontsize=_LEGEND_SIZE, frameon=False)
        if note:
            legend_ax.text(0.5, 0.02, note, transform=legend_ax.transAxes, ha="center", va="bottom",
                           fontsize=_TICK_SIZE, color="0.35")
        return
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 4), fontsize=_LEGEND_SIZE,
               frameon=False, bbox_to_anchor=(0.5, 0.0))
    if note:
        fig.text(0.01, 0.005, note, fontsize=_TICK_SIZE, color="0.35")


def _case_colour(case: str, index: int) -> str:
    return _CASE_COLOURS.get(case, _OTHER_COLOURS[index % len(_OTHER_COLOURS)])


def _joint_names(n: int) -> tuple[str, ...]:
    """The Baxter arm's joint names for ``n`` = 7 tracking columns, else ``joint<k>``."""
    from envs.robot import JOINT_NAMES

    return tuple(JOINT_NAMES) if n == len(JOINT_NAMES) else tuple(f"joint{k}" for k in range(n))


def _finite_rows(values: np.ndarray) -> bool:
    """Whether a series holds any finite sample."""
    return bool(values.size) and bool(np.isfinite(values).any())


def _payload_note(series: Mapping[str, Any]) -> str:
    mass = series.get("payload_mass", float("nan"))
    return f" | payload {mass:g} kg" if isinstance(mass, float) and math.isfinite(mass) else ""


# ----------------------------------------------------------------------------- Figs. 6-8: tracking
def fig_tracking(canvas: _Canvas, run: RunContents, case: str) -> Figure:
    """Fig. 6: per joint, reference (dashed) vs actual (solid) joint angle (rad) over time (s)."""
    from matplotlib.lines import Line2D

    series = run.tracking[case]
    t, q, q_ref = (np.asarray(series[key], dtype=float) for key in ("t", "q", "q_ref"))
    names = _joint_names(q.shape[1])
    fig, axes, legend_ax = _panel_grid(canvas, q.shape[1])
    for j, ax in enumerate(axes):
        colour = _JOINT_COLOURS[j % len(_JOINT_COLOURS)]
        ref_line, = ax.plot(t, q_ref[:, j], color="0.15", linestyle="--", linewidth=1.0)
        ax.plot(t, q[:, j], color=colour, linewidth=1.3, alpha=0.9)
        _style(ax, names[j], "time (s)", "joint angle (rad)" if j % 4 == 0 else None)
    actual = Line2D([], [], color="0.45", linewidth=1.3)
    _legend(fig, legend_ax, [ref_line, actual], ["reference q_ref (dashed)", "actual q (joint colour)"])
    _suptitle(fig, f"Joint tracking (cf. Fig. 6) | {run.title(case)}{_payload_note(series)}")
    return fig


def _error_limit(errors: Sequence[np.ndarray], j: int) -> float:
    """Half-height (rad) of joint ``j``'s error panel: 1.25 x the largest |error| of any case."""
    peak = max((float(np.nanmax(np.abs(e[:, j]))) for e in errors if _finite_rows(e[:, j])), default=0.0)
    return 1.25 * peak if peak > 0 else DEFAULT_BAND


def fig_errors(canvas: _Canvas, run: RunContents) -> Figure:
    """Fig. 7: per joint, tracking error (mrad) over time, one line per case, the envelope
    +-delta(t) shaded and the +-band (0.04 rad) dotted; each panel is scaled to its errors."""
    cases = list(run.tracking)
    first = run.tracking[cases[0]]
    n = np.asarray(first["error"]).shape[1]
    names = _joint_names(n)
    errors = [np.asarray(run.tracking[c]["error"], dtype=float) for c in cases]
    band = next((float(run.tracking[c]["band"]) for c in cases
                 if math.isfinite(float(run.tracking[c].get("band", float("nan"))))), DEFAULT_BAND)
    fig, axes, legend_ax = _panel_grid(canvas, n)
    handles: list[Any] = []
    labels: list[str] = []
    for j, ax in enumerate(axes):
        limit = _error_limit(errors, j)
        envelope = _shade_envelope(ax, run, cases)
        band_line = ax.axhline(1e3 * band, color="0.3", linestyle=":", linewidth=1.0)
        ax.axhline(-1e3 * band, color="0.3", linestyle=":", linewidth=1.0)
        ax.axhline(0.0, color="0.5", linewidth=0.5)
        lines = [ax.plot(run.tracking[c]["t"], 1e3 * e[:, j], color=_case_colour(c, k), linewidth=1.1)[0]
                 for k, (c, e) in enumerate(zip(cases, errors, strict=True))]
        ax.set_ylim(-1e3 * limit, 1e3 * limit)
        ax.set_xlim(min(float(run.tracking[c]["t"][0]) for c in cases),
                    max(float(run.tracking[c]["t"][-1]) for c in cases))
        _style(ax, names[j], "time (s)", "error q − q_ref (mrad)" if j % 4 == 0 else None)
        if j == 0:
            handles = [*lines, envelope, band_line]
            labels = [*cases, "envelope ±δ(t)", f"band ±{band:g} rad"]
    note = "y-axes fit the errors: ±δ(t) and the band\nlie beyond the axes where not drawn"
    _legend(fig, legend_ax, handles, labels, note)
    _suptitle(fig, f"Tracking errors (cf. Fig. 7) | {run.title()}{_payload_note(first)}")
    return fig


def _shade_envelope(ax: Axes, run: RunContents, cases: Sequence[str]) -> Any:
    """Shade +-delta(t) (mrad) of each case whose envelope differs from those already drawn;
    returns the first patch (for the legend)."""
    drawn: list[np.ndarray] = []
    first = None
    for k, case in enumerate(cases):
        delta = np.asarray(run.tracking[case].get("delta", np.zeros(0)), dtype=float)
        if not _finite_rows(delta) or any(d.shape == delta.shape and np.allclose(d, delta) for d in drawn):
            continue
        colour = "0.55" if not drawn else _case_colour(case, k)
        patch = ax.fill_between(run.tracking[case]["t"], -1e3 * delta, 1e3 * delta, color=colour, alpha=0.18,
                                linewidth=0)
        drawn.append(delta)
        first = first or patch
    return first


def _is_adaptive(series: Mapping[str, Any]) -> bool:
    """Whether a tracking case's controller learned (the tracking file's ``adaptive`` flag) and
    recorded its NN compensation."""
    return bool(series.get("adaptive", False)) and _finite_rows(np.asarray(series.get("compensation", np.zeros(0)),
                                                                            dtype=float))


def fig_nn(canvas: _Canvas, run: RunContents, case: str) -> Figure:
    """Fig. 8: (a) NN compensation torque (N m) per joint and (b) the column norms of W-hat_G
    over time (s), one line per joint."""
    series = run.tracking[case]
    t = np.asarray(series["t"], dtype=float)
    compensation = np.asarray(series["compensation"], dtype=float)
    norms = np.asarray(series.get("w_g_column_norms", np.full_like(compensation, np.nan)), dtype=float)
    names = _joint_names(compensation.shape[1])
    fig = canvas.figure(10.0, 3.9, right=1.05)
    ax_a, ax_b = fig.subplots(1, 2, gridspec_kw={"wspace": 0.3})
    for j, name in enumerate(names):
        colour = _JOINT_COLOURS[j % len(_JOINT_COLOURS)]
        ax_a.plot(t, compensation[:, j], color=colour, linewidth=1.1, label=name)
        ax_b.plot(t, norms[:, j], color=colour, linewidth=1.1, label=name)
    _style(ax_a, "(a) NN compensation torque", "time (s)", "torque (N·m)")
    _style(ax_b, "(b) column norms of Ŵ_G", "time (s)", "‖column j of Ŵ_G‖ (-)")
    handles, labels = ax_a.get_legend_handles_labels()
    fig.legend(handles, labels, loc="center right", fontsize=_LEGEND_SIZE, frameon=False)
    _suptitle(fig, f"NN learning (cf. Fig. 8) | {run.title(case)}{_payload_note(series)}")
    return fig


# ----------------------------------------------------------------------------- Figs. 10-11: motion model
def _dof_ylabel(space: str, j: int) -> str | None:
    """y label of panel ``j`` (first column only): position (m) in task space, else joint angle (rad)."""
    if j % 4:
        return None
    return "position (m)" if space == "task" else "joint angle (rad)"


def fig_reproduction(canvas: _Canvas, run: RunContents, demos: DemoSet, reproduction: Trajectory | None) -> Figure:
    """Fig. 10: per DOF, the demonstrations (thin grey, against their own time, s) and the
    reproduction (bold), positions in rad (joints) or m (task space)."""
    names = demos.names
    fig, axes, legend_ax = _panel_grid(canvas, demos.n_dof)
    demo_line = repro_line = None
    for j, ax in enumerate(axes):
        for t, q in zip(demos.times, demos.positions, strict=True):
            demo_line, = ax.plot(t - t[0], q[:, j], color="0.6", linewidth=0.8)
        if reproduction is not None:
            repro_line, = ax.plot(reproduction.t, reproduction.q[:, j], color="tab:blue", linewidth=2.0)
        _style(ax, names[j], "time (s)", _dof_ylabel(demos.space, j))
    handles = [demo_line] + ([repro_line] if repro_line is not None else [])
    labels = [f"demonstrations ({demos.n_demos})"] + (["reproduction"] if repro_line is not None else [])
    _legend(fig, legend_ax, handles, labels)
    _suptitle(fig, f"Demonstrations and reproduction (cf. Fig. 10) | {run.title()}")
    return fig


def fig_generalisation(canvas: _Canvas, run: RunContents, reproduction: Trajectory,
                       retargets: Mapping[str, Trajectory], names: Sequence[str], space: str) -> Figure:
    """Fig. 11: per DOF (``names``, in ``space``: rad or m), the reproduction and each retargeted
    trajectory against time (s), the end point (the goal the rollout converges to) of each marked."""
    from matplotlib.lines import Line2D

    fig, axes, legend_ax = _panel_grid(canvas, reproduction.n_dof)
    handles: list[Any] = []
    labels: list[str] = []
    curves = {"reproduction": (reproduction, "tab:blue")}
    curves.update({name: (traj, _RETARGET_COLOURS[k % len(_RETARGET_COLOURS)])
                   for k, (name, traj) in enumerate(retargets.items())})
    for j, ax in enumerate(axes):
        goal_marker = None
        for name, (traj, colour) in curves.items():
            width = 2.0 if name == "reproduction" else 1.4
            line, = ax.plot(traj.t, traj.q[:, j], color=colour, linewidth=width)
            goal_marker, = ax.plot(traj.t[-1], traj.q[-1, j], marker="o", markersize=5, color=colour,
                                   markeredgecolor="black", markeredgewidth=0.6, linestyle="none", clip_on=False,
                                   zorder=5)
            if j == 0:
                handles.append(line)
                labels.append(name)
        _style(ax, names[j], "time (s)", _dof_ylabel(space, j))
        if j == 0 and goal_marker is not None:
            marker = Line2D([], [], marker="o", markersize=5, color="white", markeredgecolor="black",
                                       markeredgewidth=0.6, linestyle="none")
            handles.append(marker)
            labels.append("goal (end point)")
    _legend(fig, legend_ax, handles, labels)
    _suptitle(fig, f"Generalisation to new goals (cf. Fig. 11) | {run.title()}")
    return fig


# ----------------------------------------------------------------------------- Fig. 15: drawing
def _ink_cases(run: RunContents) -> dict[str, np.ndarray]:
    """Ink traces (n, 2) m of the tracking cases that drew something."""
    inks = {case: np.asarray(s["ink"], dtype=float).reshape(-1, 2) for case, s in run.tracking.items()
            if "ink" in s}
    return {case: ink for case, ink in inks.items() if len(ink)}


def _case_target(run: RunContents, case: str) -> TargetPlacement:
    """The target curve a drawing case was measured against: ``metrics.json``'s ``target_start``
    and ``target_heading_deg`` (the default curve where they are not recorded or unreadable)."""
    from envs.tasks.draw import DEFAULT_PLACEMENT, TargetPlacement

    task = run.case_summary(case).get("task", {})
    start, heading = task.get("target_start"), task.get("target_heading_deg")
    try:
        return TargetPlacement((float(start[0]), float(start[1])), float(heading))
    except (TypeError, ValueError, IndexError, KeyError):
        return DEFAULT_PLACEMENT


def _ink_error(run: RunContents, case: str, ink: np.ndarray) -> float:
    """Mean distance (m) of a case's ink to its target: ``metrics.json``'s ``ink_error`` if recorded,
    else computed from the ink (against :func:`_case_target`)."""
    from envs.tasks.draw import curve_error

    value = run.case_summary(case).get("task", {}).get("ink_error")
    return float(value) if isinstance(value, (int, float)) else curve_error(ink, _case_target(run, case))


def _draw_paper(ax: Axes) -> tuple[Any, Any]:
    """The paper sheet and the ideal sinusoid on an (y, x) axis (m); returns their artists."""
    from matplotlib.patches import Rectangle

    from envs.tasks.draw import PAPER_CENTRE, PAPER_SIZE, target_curve

    sheet = Rectangle((PAPER_CENTRE[1] - PAPER_SIZE[1] / 2, PAPER_CENTRE[0] - PAPER_SIZE[0] / 2),
                      PAPER_SIZE[1], PAPER_SIZE[0], facecolor="#f7f5ee", edgecolor="0.45", linewidth=0.8,
                      zorder=0)
    ax.add_patch(sheet)
    curve = target_curve(600)
    ideal, = ax.plot(curve[:, 1], curve[:, 0], color="0.2", linestyle="--", linewidth=1.0, zorder=2)
    margin = 0.01
    ax.set_xlim(PAPER_CENTRE[1] - PAPER_SIZE[1] / 2 - margin, PAPER_CENTRE[1] + PAPER_SIZE[1] / 2 + margin)
    ax.set_ylim(PAPER_CENTRE[0] - PAPER_SIZE[0] / 2 - margin, PAPER_CENTRE[0] + PAPER_SIZE[0] / 2 + margin)
    ax.set_aspect("equal")
    return sheet, ideal


def _deviation_mm(xy: np.ndarray, target: TargetPlacement | None = None) -> tuple[np.ndarray, np.ndarray]:
    """y (m) and x - x_target(y) (mm) of points (n, 2 or 3) within the target's y range; points
    drawn for a moved ``target`` are first moved back with it (so y runs along its chord)."""
    from envs.tasks.draw import TARGET_Y_END, TARGET_Y_START, target_x

    if target is not None:
        xy = target.move.inverse().apply(xy)
    inside = (xy[:, 1] >= TARGET_Y_START) & (xy[:, 1] <= TARGET_Y_END)
    return xy[inside, 1], 1e3 * (xy[inside, 0] - target_x(xy[inside, 1]))


#: Share of its target an ink must cover to be shown in the deviation panel (assumption: an ink that
#: covers less than half of its curve, e.g. a reproduction drawn against a moved target, does not
#: draw it; its deviation, tens of mm, would only squash the others').
MIN_DEVIATION_COVERAGE = 0.5


def _draws_its_target(run: RunContents, case: str) -> bool:
    """Whether a case's ink covers at least :data:`MIN_DEVIATION_COVERAGE` of its target (True
    where the coverage is not recorded)."""
    share = run.case_summary(case).get("task", {}).get("ink_coverage")
    return not isinstance(share, (int, float)) or share >= MIN_DEVIATION_COVERAGE


def _draw_moved_target(ax: Axes, target: TargetPlacement) -> None:
    """A moved target curve (dotted) on an (y, x) axis (m), labelled with its placement."""
    from envs.tasks.draw import target_curve

    curve = target_curve(600, target)
    ax.plot(curve[:, 1], curve[:, 0], color="0.2", linestyle=":", linewidth=1.2, zorder=2,
            label=f"moved target ({target.describe()})")


def fig_drawing(canvas: _Canvas, run: RunContents, reproduction: Trajectory | None) -> Figure:
    """Fig. 15 (and 13b): (a) the demonstrations' tool paths and the reproduction over the
    paper and the ideal sinusoid, (b) the ink trace(s), both in the x-y plane (m, base frame,
    y across), with each case's target where it was moved (``target_start``,
    ``target_heading_deg``; dotted); (c) each one's deviation x - x_target(y) (mm) against y (m),
    an ink drawn for a moved target first moved back with it (inks that cover less than
    :data:`MIN_DEVIATION_COVERAGE` of their target are left out). Legends give the mean distance
    (mm) to each one's target curve."""
    from envs.tasks.draw import path_error

    demos = run.demos
    inks = _ink_cases(run)
    fig = canvas.figure(11.0, 8.2)
    mosaic = fig.subplot_mosaic([["a", "b"], ["c", "c"]], height_ratios=[1.25, 1.0],
                                gridspec_kw={"wspace": 0.18, "hspace": 0.3})
    ax_a, ax_b, ax_c = mosaic["a"], mosaic["b"], mosaic["c"]
    for ax in (ax_a, ax_b):
        sheet, ideal = _draw_paper(ax)
        ideal.set_label("ideal sinusoid")
        sheet.set_label("paper (A4)")
    if demos is not None:
        demo_errors = [path_error(q) for q in demos.positions]
        for k, q in enumerate(demos.positions):
            label = (f"demonstrations ({demos.n_demos}): mean distance {1e3 * np.mean(demo_errors):.2f} mm"
                     if k == 0 else None)
            ax_a.plot(q[:, 1], q[:, 0], color="0.5", linewidth=0.8, label=label, zorder=3)
            ax_c.plot(*_deviation_mm(q), color="0.6", linewidth=0.8, label=label)
    if reproduction is not None:
        label = f"reproduction: mean distance {1e3 * path_error(reproduction.q):.2f} mm"
        ax_a.plot(reproduction.q[:, 1], reproduction.q[:, 0], color=_REPRODUCTION_TASK_COLOUR, linewidth=2.0,
                  label=label, zorder=4)
        ax_c.plot(*_deviation_mm(reproduction.q), color=_REPRODUCTION_TASK_COLOUR, linewidth=2.4, label=label)
    moved_targets: list[TargetPlacement] = []
    for k, (case, ink) in enumerate(inks.items()):
        label = f"ink ({case}): mean distance {1e3 * _ink_error(run, case, ink):.2f} mm"
        colour = _INK_COLOUR if k == 0 else _OTHER_COLOURS[k % len(_OTHER_COLOURS)]
        ax_b.plot(ink[:, 1], ink[:, 0], color=colour, linewidth=1.4, label=label, zorder=4)
        target = _case_target(run, case)
        if not target.is_default and target not in moved_targets:
            moved_targets.append(target)
            _draw_moved_target(ax_b, target)
        if _draws_its_target(run, case):
            ax_c.plot(*_deviation_mm(ink, target), color=colour, linewidth=1.2, linestyle="-", alpha=0.85,
                      label=label)
    ax_c.axhline(0.0, color="0.2", linestyle="--", linewidth=1.0, label="ideal sinusoid")
    _style(ax_a, "(a) demonstrations and reproduction (tool point)", "y (m)", "x (m)")
    _style(ax_b, "(b) result of drawing (ink)", "y (m)", "x (m)")
    _style(ax_c, "(c) deviation from the ideal sinusoid" + (" (moved targets: in the curve's frame)"
                                                             if moved_targets else ""),
           "y (m)", "x − x_target(y) (mm)")
    for ax in (ax_a, ax_b):
        ax.legend(loc="lower center", fontsize=_LEGEND_SIZE, framealpha=0.85)
    ax_c.legend(loc="upper left", fontsize=_LEGEND_SIZE, framealpha=0.85, ncol=2)
    _suptitle(fig, f"Drawing (cf. Figs. 13b, 15) | {run.title(', '.join(inks) if inks else None)}")
    return fig


# ----------------------------------------------------------------------------- the report
def _reproduction(run: RunContents) -> Trajectory | None:
    """The ``"reproduction"`` trajectory if it has the demonstrations' DOF (else ``None``)."""
    traj = run.trajectories.get("reproduction")
    if traj is None or (run.demos is not None and traj.n_dof != run.demos.n_dof):
        return None
    return traj


def _has(series: Mapping[str, Any], *keys: str) -> bool:
    """Whether a tracking file holds every one of the series ``keys`` with at least one sample."""
    return all(key in series and np.size(series[key]) > 0 for key in keys)


def _figure_plan(run: RunContents, canvas: _Canvas) -> list[tuple[str, Callable[[], Figure]]]:
    """``(file name, builder)`` of every figure the run's contents allow."""
    plan: list[tuple[str, Callable[[], Figure]]] = []
    for case, series in run.tracking.items():
        if _has(series, "t", "q", "q_ref"):
            plan.append((f"fig06_tracking_{case}.png", lambda c=case: fig_tracking(canvas, run, c)))
    with_errors = replace(run, tracking={case: series for case, series in run.tracking.items()
                                         if _has(series, "t", "error")})
    if with_errors.tracking:
        plan.append(("fig07_errors.png", lambda: fig_errors(canvas, with_errors)))
    for case, series in run.tracking.items():
        if _has(series, "t") and _is_adaptive(series):
            plan.append((f"fig08_nn_{case}.png", lambda c=case: fig_nn(canvas, run, c)))
    reproduction = _reproduction(run)
    if run.demos is not None:
        plan.append(("fig10_reproduction.png", lambda: fig_reproduction(canvas, run, run.demos, reproduction)))
    reference = reproduction or run.trajectories.get("reproduction")
    retargets = {name: traj for name, traj in run.trajectories.items()
                 if name.startswith("retarget") and reference is not None and traj.n_dof == reference.n_dof}
    if reference is not None and retargets:
        same = run.demos is not None and run.demos.n_dof == reference.n_dof
        names = run.demos.names if same else reference.names
        space = run.demos.space if same else reference.space
        plan.append(("fig11_generalisation.png",
                     lambda: fig_generalisation(canvas, run, reference, retargets, names, space)))
    if run.task == "draw" and (_ink_cases(run) or _is_task_space(run)):
        plan.append(("fig15_drawing.png", lambda: fig_drawing(canvas, run, _task_space(run, reproduction))))
    return plan


def _is_task_space(run: RunContents) -> bool:
    """Whether the demonstrations are 3-D tool-point paths (their ``space`` is ``"task"``; x, y, z in m)."""
    return run.demos is not None and run.demos.space == "task" and run.demos.n_dof == 3


def _task_space(run: RunContents, reproduction: Trajectory | None) -> Trajectory | None:
    """The reproduction as a 3-D tool-point path, if the run's demonstrations are one: it is a
    rollout of the model fitted to them, in their space (this also holds for a version-1
    trajectory file, which stored no space)."""
    return reproduction if reproduction is not None and _is_task_space(run) and reproduction.n_dof == 3 else None


#: Frames of a case's video in its strip (``<case>_frames.png``).
STRIP_FRAMES = 5


def video_strip(mp4_path: str | os.PathLike, png_path: str | os.PathLike, n_frames: int = STRIP_FRAMES) -> Path:
    """``n_frames`` frames of a video, evenly spread from its first to its last, side by side in
    one PNG (atomically; :mod:`cli.video`, no matplotlib needed). Returns ``png_path``."""
    from .video import frame_strip, read_frames, write_png

    return write_png(png_path, frame_strip(read_frames(mp4_path, check_int("n_frames", n_frames, minimum=1))))


def make_report(run_dir: str | os.PathLike, out_dir: str | os.PathLike | None = None, *,
                dpi: int = 110, progress: Callable[[int, int], None] | None = None) -> list[Path]:
    """Draw the paper's figures for a run directory (see the module docstring for the list).

    Parameters
    ----------
    run_dir : path
        A run directory written by ``baxter-lfd run`` (``manifest.json`` with format
        ``"baxter-lfd/run"``).
    out_dir : path, optional
        Where the PNG files go (created if needed); default ``run_dir/report``.
    dpi : int
        Resolution of the PNG files (dots per inch).
    progress : callable, optional
        Called as ``progress(done, total)`` after each figure (progress bars).

    Returns
    -------
    list of Path
        The files written, in the order of the module docstring's table. Each is written to a
        temporary file in ``out_dir`` and renamed into place.

    Raises
    ------
    InvalidInputError
        For a missing run directory or a file, a missing or foreign manifest, a run that did
        not complete (see :func:`load_run`), a run with nothing to draw (no demonstrations,
        trajectories or tracking series), a bad ``dpi``, an ``out_dir`` that cannot be created
        or written, or when matplotlib is not installed.
    """
    dpi = check_int("dpi", dpi, minimum=1)
    run = load_run(run_dir)
    figure_type, canvas_type = _import_matplotlib()
    canvas = _Canvas(figure_type, canvas_type, int(dpi))
    plan = _figure_plan(run, canvas)
    if not plan:
        raise InvalidInputError(f"{run.path}: nothing to draw "
                                "(no demonstrations, trajectories or tracking series)")
    target = Path(out_dir) if out_dir is not None else run.path / artifacts.REPORT
    try:
        target.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InvalidInputError(f"cannot create the report folder {target}: {exc.strerror or exc}") from None
    videos = _named_artifacts(run.path, run.manifest.get("artifacts", {}).get("videos"))
    strips = [(f"{case}_frames.png", mp4) for case, mp4 in videos.items()]
    for name, _ in [*plan, *strips]:           # every figure can be written, before drawing any
        output_path(target / name)
    written = []
    total = len(plan) + len(strips)
    for name, build in plan:
        fig = build()
        path = target / name
        _save_png_atomic(fig, path, int(dpi))
        written.append(path)
        if progress is not None:
            progress(len(written), total)
    for name, mp4 in strips:
        written.append(video_strip(mp4, target / name))
        if progress is not None:
            progress(len(written), total)
    return written


# ----------------------------------------------------------------------------- the pour's generalisation map
#: The map's figure, in ``SWEEP_DIR/report``.
MAP_FILE = "pour_map.png"
#: A cup passes the map when the pour puts at least this share of the spheres into it (-).
MAP_POURED_MIN = 0.9
#: Radius (m, in x-y) of the region around the demonstrated cup where retargeting should pour.
MAP_NEAR = 0.12
#: Failure causes of a cup (the keys of :attr:`CupResult.cause`) and their legend labels.
MAP_CAUSES = {"reach": "refused: out of reach", "joint limit": "refused: joint limit",
              "orientation": "refused: tilt (orientation)", "unstable": "tracking unstable",
              "poured": f"poured < {MAP_POURED_MIN:.0%}", "error": "other error"}
#: Phrases of :class:`envs.tasks.pour.UnreachableCupError`'s messages, for rows without a ``reason``.
_REASON_PHRASES = {"out of reach for the pour": "reach", "within Baxter's joint limits": "joint limit",
                   "out of reach with the pour's tilt": "orientation"}
_MAP_MARKERS = {None: "o", "poured": "o", "unstable": "X", "reach": "^", "joint limit": "s",
                "orientation": "D", "error": "*"}


@dataclass(frozen=True)
class CupResult:
    """One cup of a pour sweep: ``cup`` (x, y, z) m, ``poured`` the share in the cup (0..1; None
    when the case did not pour: refused or an error), ``cause`` None for a pass (stable and poured
    >= :data:`MAP_POURED_MIN`) or a key of :data:`MAP_CAUSES`, ``distance`` (m, x-y) from the
    demonstrated cup, ``case`` the sweep's case index and ``error`` the row's message."""

    case: int
    cup: tuple[float, float, float]
    poured: float | None
    cause: str | None
    distance: float
    error: str | None = None


def is_sweep_dir(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a sweep directory (holds ``sweep.json``) rather than a run directory."""
    from .sweep import SWEEP_JSON

    return (Path(path) / SWEEP_JSON).is_file()


def cup_axis(grid: Mapping[str, Any]) -> str:
    """The sweep grid axis that places the cup: the first whose keys (linked ``KEY1+KEY2``) include a
    retarget's ``goal_cup``, else a case's ``env_options.cup_pos``. InvalidInputError if none."""
    from .scenario import linked_keys

    for suffix in (".goal_cup", ".env_options.cup_pos"):
        for axis in grid:
            if any(key.endswith(suffix) for key in linked_keys(axis)):
                return axis
    raise InvalidInputError("not a sweep over cup positions (no grid key retarget.N.goal_cup or "
                            "cases.N.env_options.cup_pos), so there is no pour map to draw")


def _poured_case(metrics: Mapping[str, Any]) -> str | None:
    """The first tracking case with a ``poured`` metric (``"<case>.poured"``), or None."""
    return next((key.removesuffix(".poured") for key in metrics if key.endswith(".poured")), None)


def _error_cause(row: Mapping[str, Any]) -> str:
    """Why an error row failed: the retarget's ``reason`` (or its message's phrase), else ``"error"``."""
    reason = row.get("reason")
    if reason in MAP_CAUSES:
        return str(reason)
    message = str(row.get("error") or "")
    return next((cause for phrase, cause in _REASON_PHRASES.items() if phrase in message), "error")


def cup_result(row: Mapping[str, Any], axis: str, demonstrated: Sequence[float]) -> CupResult:
    """A sweep row as a :class:`CupResult` (the cup from the row's ``axis`` override)."""
    cup = tuple(float(v) for v in row["overrides"][axis])
    distance = math.hypot(cup[0] - demonstrated[0], cup[1] - demonstrated[1])
    metrics = row.get("metrics") or {}
    case = _poured_case(metrics)
    poured = metrics.get(f"{case}.poured") if case is not None else None
    poured = float(poured) if isinstance(poured, (int, float)) and math.isfinite(poured) else None
    if row["status"] == "error" or case is None:
        cause: str | None = _error_cause(row)
    elif metrics.get(f"{case}.stable") is False:
        cause = "unstable"
    elif poured is None or poured < MAP_POURED_MIN:
        cause = "poured"
    else:
        cause = None
    return CupResult(int(row["case"]), cup, poured, cause, distance, row.get("error"))  # type: ignore[arg-type]


def load_cup_map(sweep_dir: str | os.PathLike) -> tuple[dict[str, Any], list[CupResult]]:
    """A pour sweep's record (``sweep.json``) and its finished rows as cups, by case."""
    from envs.tasks.pour import DEMONSTRATED_CUP

    from .sweep import load_results

    try:
        record = load_results(sweep_dir)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InvalidInputError(f"{sweep_dir}: unreadable sweep file ({exc})") from None
    try:
        axis = cup_axis(record.get("grid") or {})
    except InvalidInputError as exc:
        raise InvalidInputError(f"{sweep_dir}: {exc}") from None
    rows = sorted(record.get("rows") or [], key=lambda row: row["case"])
    if not rows:
        raise InvalidInputError(f"{sweep_dir}: no finished cases to draw (sweep status {record.get('status')!r})")
    return record, [cup_result(row, axis, DEMONSTRATED_CUP) for row in rows]


def summarise_cup_map(cups: Sequence[CupResult], n_cases: int | None = None) -> dict[str, Any]:
    """The map's numbers: ``n_cups`` (finished), ``n_cases`` (planned), ``n_passed``, ``near``
    (cups within :data:`MAP_NEAR` m of the demonstrated cup: ``n``, ``passed``, ``share`` 0..1 or
    None), ``passed`` (the cups, (x, y, z) m) and ``failures`` (``cup``, ``cause``, ``poured``,
    ``distance`` m, ``case``, ``error``), each ordered by case."""
    near = [cup for cup in cups if cup.distance <= MAP_NEAR + 1e-9]
    near_passed = sum(cup.cause is None for cup in near)
    return {
        "n_cases": n_cases if n_cases is not None else len(cups), "n_cups": len(cups),
        "n_passed": sum(cup.cause is None for cup in cups), "poured_min": MAP_POURED_MIN,
        "near": {"radius": MAP_NEAR, "n": len(near), "passed": near_passed,
                 "share": near_passed / len(near) if near else None},
        "passed": [list(cup.cup) for cup in cups if cup.cause is None],
        "failures": [{"case": cup.case, "cup": list(cup.cup), "cause": cup.cause, "poured": cup.poured,
                      "distance": cup.distance, "error": cup.error} for cup in cups if cup.cause is not None],
    }


def _xy(cup: Sequence[float]) -> str:
    return f"({cup[0]:.3f}, {cup[1]:.3f})"


def format_cup_map_summary(summary: Mapping[str, Any]) -> str:
    """The map's numbers as text: passes overall and near the demonstrated cup, the passed cups,
    then each failing cup with its cause (and poured share, distance)."""
    near = summary["near"]
    share = "-" if near["share"] is None else f"{near['share']:.0%}"
    unfinished = (f" ({summary['n_cases'] - summary['n_cups']} of {summary['n_cases']} cases did not finish)"
                  if summary["n_cases"] > summary["n_cups"] else "")
    lines = [f"pour map: {summary['n_passed']} of {summary['n_cups']} cups poured >= "
             f"{summary['poured_min']:.0%}{unfinished}",
             f"within {100 * near['radius']:.0f} cm of the demonstrated cup: {near['passed']} of {near['n']} "
             f"cups ({share})",
             "passed (x, y m): " + (", ".join(_xy(cup) for cup in summary["passed"]) or "none")]
    if summary["failures"]:
        lines.append("failed:")
    for failure in summary["failures"]:
        poured = "" if failure["poured"] is None else f", poured {failure['poured']:.0%}"
        lines.append(f"  {_xy(failure['cup'])} {100 * failure['distance']:.1f} cm away: "
                     f"{MAP_CAUSES[failure['cause']]}{poured}")
    return "\n".join(lines)


def _map_limits(cups: Sequence[CupResult], demonstrated: Sequence[float], margin: float = 0.08
                ) -> tuple[tuple[float, float], tuple[float, float]]:
    """The plot's x and y ranges (m): the cups and the 12 cm circle, plus ``margin``."""
    xs = [cup.cup[0] for cup in cups] + [demonstrated[0] - MAP_NEAR, demonstrated[0] + MAP_NEAR]
    ys = [cup.cup[1] for cup in cups] + [demonstrated[1] - MAP_NEAR, demonstrated[1] + MAP_NEAR]
    return (min(xs) - margin, max(xs) + margin), (min(ys) - margin, max(ys) + margin)


def _draw_table(ax: Axes) -> Any:
    """The table top seen from above (m, base frame); returns its patch for the legend."""
    from matplotlib.patches import Rectangle

    from envs.tasks.base import TABLE_CENTRE, TABLE_HALF

    corner = (TABLE_CENTRE[0] - TABLE_HALF[0], TABLE_CENTRE[1] - TABLE_HALF[1])
    patch = Rectangle(corner, 2 * TABLE_HALF[0], 2 * TABLE_HALF[1], facecolor="#efe6d8", edgecolor="#8c7b63",
                      linewidth=1.2, zorder=0)
    ax.add_patch(patch)
    return patch


def fig_cup_map(canvas: _Canvas, cups: Sequence[CupResult], title: str) -> Figure:
    """The table from above (x, y in m, base frame): each cup coloured by its poured share (0-100 %),
    failures marked by cause, the demonstrated cup starred with a 12 cm circle around it."""
    from matplotlib.cm import ScalarMappable
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle

    from envs.tasks.pour import DEMONSTRATED_CUP

    fig = canvas.figure(7.2, 6.1, left=0.7, right=1.1, top=0.6, bottom=1.1)
    ax = fig.add_subplot()
    cmap, norm = _map_colours()
    table = _draw_table(ax)
    ax.add_patch(Circle(DEMONSTRATED_CUP[:2], MAP_NEAR, fill=False, linestyle="--", edgecolor="0.25",
                        linewidth=1.0, zorder=1))
    for cup in cups:
        _draw_cup(ax, cup, cmap, norm)
    ax.plot(*DEMONSTRATED_CUP[:2], marker="*", markersize=17, markerfacecolor="none", markeredgecolor="black",
            markeredgewidth=1.2, linestyle="none", zorder=4)
    (xlow, xhigh), (ylow, yhigh) = _map_limits(cups, DEMONSTRATED_CUP)
    ax.set_xlim(xlow, xhigh)
    ax.set_ylim(ylow, yhigh)
    ax.set_aspect("equal", adjustable="box")
    _style(ax, title="cups on the table, seen from above", xlabel="x (m, base frame)",
           ylabel="y (m, base frame)")
    bar = fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax, fraction=0.04, pad=0.02)
    bar.set_label("poured into the cup (%)", fontsize=_LABEL_SIZE)
    bar.ax.tick_params(labelsize=_TICK_SIZE)
    handles = [table, Line2D([], [], marker="*", markersize=11, markerfacecolor="none", markeredgecolor="black",
                             linestyle="none"),
               Line2D([], [], linestyle="--", color="0.25"),
               Line2D([], [], marker="o", color="tab:green", markeredgecolor="black", linestyle="none")]
    labels = ["table top", "demonstrated cup", f"{100 * MAP_NEAR:.0f} cm around it",
              f"poured >= {MAP_POURED_MIN:.0%} (colour: share)"]
    for cause in MAP_CAUSES:
        if any(cup.cause == cause for cup in cups):
            handles.append(_cause_handle(cause))
            labels.append(MAP_CAUSES[cause])
    _legend(fig, None, handles, labels)
    _suptitle(fig, title)
    return fig


def _map_colours() -> tuple[Any, Any]:
    """The colour map of the poured share and its normalisation (0..100 %)."""
    from matplotlib import colormaps
    from matplotlib.colors import Normalize

    return colormaps["RdYlGn"], Normalize(vmin=0.0, vmax=100.0)


def _draw_cup(ax: Axes, cup: CupResult, cmap: Any, norm: Any) -> None:
    """One cup: its marker (by cause), filled with its poured share's colour (grey if it did not
    pour), and the share in % under it."""
    face = cmap(norm(100 * cup.poured)) if cup.poured is not None else "0.65"
    edge, width = _map_edge(cup.cause)
    ax.plot(cup.cup[0], cup.cup[1], marker=_MAP_MARKERS[cup.cause], markersize=11, markerfacecolor=face,
            markeredgecolor=edge, markeredgewidth=width, linestyle="none", zorder=3)
    if cup.poured is not None:
        ax.annotate(f"{100 * cup.poured:.0f}", (cup.cup[0], cup.cup[1]), xytext=(0, -11),
                    textcoords="offset points", ha="center", va="top", fontsize=5.5, color="0.2", zorder=3)


def _map_edge(cause: str | None) -> tuple[str, float]:
    """Edge colour and width (pt) of a cup's marker: a bold ring marks a cup that poured < 90 %."""
    return ("black", 2.6) if cause == "poured" else ("black", 0.8)


def _cause_handle(cause: str) -> Any:
    """The legend entry of a failure cause."""
    from matplotlib.lines import Line2D

    edge, width = _map_edge(cause)
    face = "tab:orange" if cause in ("poured", "unstable") else "0.65"
    return Line2D([], [], marker=_MAP_MARKERS[cause], markersize=8, markerfacecolor=face, markeredgecolor=edge,
                  markeredgewidth=width, linestyle="none")


def make_cup_map(sweep_dir: str | os.PathLike, out_dir: str | os.PathLike | None = None, *,
                 dpi: int = 110) -> tuple[Path, dict[str, Any]]:
    """Draw the pour's generalisation map of a sweep over cup positions.

    ``sweep_dir`` is a directory of ``baxter-lfd sweep`` whose grid places the cup (e.g.
    ``pour_table_map``: ``retarget.0.goal_cup+cases.0.env_options.cup_pos``); an unfinished
    sweep draws its finished cases. The PNG goes to ``out_dir`` (default ``sweep_dir/report``)
    as :data:`MAP_FILE`, atomically. Returns its path and :func:`summarise_cup_map`'s numbers.
    Raises :class:`InvalidInputError` for a directory that is no such sweep, a bad ``dpi``, an
    unwritable ``out_dir`` or a missing matplotlib.
    """
    dpi = check_int("dpi", dpi, minimum=1)
    record, cups = load_cup_map(sweep_dir)
    figure_type, canvas_type = _import_matplotlib()
    canvas = _Canvas(figure_type, canvas_type, int(dpi))
    summary = summarise_cup_map(cups, record.get("n_cases"))
    target = Path(out_dir) if out_dir is not None else Path(sweep_dir) / artifacts.REPORT
    try:
        target.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InvalidInputError(f"cannot create the report folder {target}: {exc.strerror or exc}") from None
    path = output_path(target / MAP_FILE)
    title = (f"sweep {Path(sweep_dir).resolve().name} | scenario {record.get('scenario')} | "
             f"{summary['n_passed']} of {summary['n_cups']} cups poured >= {MAP_POURED_MIN:.0%}")
    _save_png_atomic(fig_cup_map(canvas, cups, title), path, int(dpi))
    return path, summary

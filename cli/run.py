"""``baxter-lfd run``: one scenario end to end, into a run directory.

:func:`run_scenario` chains the stages of :mod:`cli.stages` (capture -> fit -> retarget ->
track) for a validated scenario (:mod:`cli.scenario`), writes every artefact into a new run
directory (layout in :mod:`cli.artifacts`), logs everything to ``run.rrd`` and evaluates
the scenario's checks. ``manifest.json`` records what ran (scenario with defaults, seeds,
package versions, command line), so a run can be reproduced and compared.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import importlib.metadata
import os
import platform
import subprocess
import sys
import time
import warnings
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from dmp_pipeline.errors import InvalidInputError

from . import artifacts, stages
from .progress import Reporter, Silent

#: Distributions whose versions the manifest records.
PACKAGES = ("baxter-lfd", "numpy", "scipy", "mujoco", "gymnasium", "numba", "click", "rerun-sdk")
#: Scene samples of a closed-loop run are recorded every this many s (the rerun 3-D view):
#: 20 Hz plays back smoothly, and a 20 s run's 400 samples keep logging at about 1.5 % of the
#: run (benchmarks/bench_recording.py).
SCENE_EVERY = 0.05
#: Tasks whose scene moves fast (the pour's falling spheres: up to 9 cm in 50 ms) are sampled more
#: often (s); the recording then logs the samples where something moved (cli.recording.scene_rows).
SCENE_EVERY_BY_TASK = {"pour": 0.005}


def package_versions() -> dict[str, str | None]:
    """Installed versions of :data:`PACKAGES` (None if missing)."""
    out: dict[str, str | None] = {}
    for name in PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    return out


def source_revision() -> str | None:
    """The git commit of the source tree (with ``+dirty`` for local changes), if it is a checkout."""
    root = Path(__file__).resolve().parent.parent
    try:
        top = subprocess.run(["git", "rev-parse", "--show-toplevel"], cwd=root, capture_output=True, text=True,
                             timeout=5, check=True).stdout.strip()
        if Path(top).resolve() != root:                 # installed inside some other checkout
            return None
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                                timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=5, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return commit + ("+dirty" if dirty else "")


def new_run_dir(runs_dir: str | os.PathLike, name: str, now: dt.datetime | None = None) -> Path:
    """Create ``runs_dir/<name>-<YYYYmmdd-HHMMSS>`` (``-2``, ``-3``, ... if it exists)."""
    runs_dir = Path(runs_dir)
    runs_dir.mkdir(parents=True, exist_ok=True)
    stamp = (now or dt.datetime.now()).strftime("%Y%m%d-%H%M%S")
    candidate = runs_dir / f"{name}-{stamp}"
    suffix = 2
    while True:
        try:
            candidate.mkdir()
            return candidate
        except FileExistsError:
            candidate = runs_dir / f"{name}-{stamp}-{suffix}"
            suffix += 1


def evaluate_checks(case: Mapping[str, Any], result: Any,
                    demo_stats: Mapping[str, float] | None) -> list[dict[str, Any]]:
    """The case's ``expect`` checks against its :class:`~envs.evaluate.TrackingResult`:
    ``[{case, check, value, threshold, passed, note}]``. ``within_band`` is a tracking check;
    the others are the task's own (:meth:`envs.tasks.base.Task.check`). A run whose
    simulation became unstable fails every check."""
    out = []
    metrics = result.metrics
    for name, wanted in case["expect"].items():
        if name == "within_band":
            value = float(np.max(metrics.max_abs_error_after_transient))
            threshold = float(metrics.band)
            passed = bool(metrics.within_band_after_transient) == wanted and np.isfinite(value) and metrics.stable
            note = ("" if np.isfinite(value) else "not measured: the episode ended within the first 4 s")
            if not metrics.stable:
                note = result.log.unstable
        else:
            check = result.check(name, wanted, demo_stats)
            value, threshold, passed, note = check.value, check.threshold, check.passed, check.note
        out.append({"case": case["name"], "check": name, "value": value, "threshold": threshold,
                    "passed": bool(passed), "note": note})
    return out


def preflight(scenario: Mapping[str, Any], source: str, video_camera: str | None = None) -> None:
    """Check every case's environment options by a reset of its environment, before any
    expensive stage runs. Raises :class:`cli.scenario.ScenarioError` naming the key, and
    :class:`cli.video.VideoError` if a case's environment has no camera ``video_camera``."""
    import gymnasium as gym

    import envs  # noqa: F401  (registers the environments)

    from .scenario import ScenarioError

    made: dict[str, Any] = {}
    try:
        for index, case in enumerate(scenario["cases"]):
            actuation = case.get("actuation")
            made_key = (case["env"], repr(actuation))
            env = made.get(made_key) or made.setdefault(
                made_key, gym.make(case["env"], **({"actuation": actuation} if actuation else {})))
            options = dict(case["env_options"])
            if "payload" in case:
                options["payload_mass"] = case["payload"]
            try:
                env.reset(seed=0, options=options)
            except InvalidInputError as exc:
                raise ScenarioError(f"{source}: cases[{index}].env_options: {exc}") from None
            if video_camera is not None:
                from .video import check_camera

                check_camera(env, video_camera)
    finally:
        for env in made.values():
            env.close()


def _in_stage(key: str, call: Any, *args: Any, **kwargs: Any) -> Any:
    """Run a stage; a bad-input error is re-raised naming the scenario key it came from
    (``key`` is e.g. ``"s.toml: retarget[0]"``)."""
    try:
        return call(*args, **kwargs)
    except InvalidInputError as exc:             # every input error (envs' option and IK errors included)
        raise stages.StageError(f"{key}: {exc}") from None


class _Manifest:
    """manifest.json, rewritten atomically as the run proceeds."""

    def __init__(self, run_dir: Path, scenario: Mapping[str, Any], scenario_file: str | None) -> None:
        self.path = run_dir / artifacts.MANIFEST
        self.data: dict[str, Any] = {
            "format": artifacts.RUN_FORMAT, "version": 1, "status": "running",
            "created": dt.datetime.now().astimezone().isoformat(timespec="seconds"),
            "command": sys.argv, "scenario_file": scenario_file, "scenario": dict(scenario),
            "seed": scenario["seed"], "python": sys.version.split()[0], "platform": platform.platform(),
            "packages": package_versions(), "source_revision": source_revision(),
            "artifacts": {"trajectories": {}, "references": {}, "tracking": {}},
        }
        self.write()

    def add(self, kind: str, name: str | None, relpath: str) -> None:
        if name is None:
            self.data["artifacts"][kind] = relpath
        else:
            self.data["artifacts"].setdefault(kind, {})[name] = relpath
        self.write()

    def drop_missing(self, directory: Path) -> None:
        """Forget artefacts that were never written (a failed run lists only real files)."""
        listed = self.data["artifacts"]
        for kind, value in list(listed.items()):
            if isinstance(value, dict):
                listed[kind] = {k: v for k, v in value.items() if (directory / v).is_file()}
            elif not (directory / value).is_file():
                del listed[kind]

    def finish(self, status: str, **extra: Any) -> None:
        self.data["status"] = status
        self.data["finished"] = dt.datetime.now().astimezone().isoformat(timespec="seconds")
        self.data.update(extra)
        self.write()

    def write(self) -> None:
        artifacts.write_json_atomic(self.path, self.data)


def run_scenario(scenario: Mapping[str, Any], runs_dir: str | os.PathLike = "runs", *,
                 scenario_file: str | None = None, reporter: Reporter | None = None,
                 spawn: bool = False, run_dir: str | os.PathLike | None = None,
                 quiet: bool = False, video: bool = False, video_camera: str | None = None,
                 connect: str | None = None) -> dict[str, Any]:
    """Run a validated scenario; returns ``{"run_dir", "metrics", "passed"}``.

    Writes into a new directory under ``runs_dir`` (or into ``run_dir``, created if needed).
    ``video``: also film every tracking case into ``video/<case>.mp4`` (:mod:`cli.video`; from
    ``video_camera``, default each task's own camera), listed in the manifest's
    ``artifacts["videos"]`` and logged into the recording; the caller checks first that videos
    can be made here (:func:`cli.video.video_unavailable`).
    On an error the manifest's status becomes ``"failed"`` (with the message) and the error
    is raised again; files already written stay complete (each is written atomically).
    """
    from .recording import RunRecording

    reporter = reporter or Silent()
    started = time.perf_counter()
    preflight(scenario, scenario_file or "<scenario>", video_camera if video else None)
    directory = Path(run_dir) if run_dir is not None else new_run_dir(runs_dir, scenario["name"])
    directory.mkdir(parents=True, exist_ok=True)
    manifest = _Manifest(directory, scenario, scenario_file)
    if video:
        from . import video as video_module

        manifest.data["video"] = {"fps": video_module.DEFAULT_FPS, "size": list(video_module.DEFAULT_SIZE),
                                  "cameras": {}}
        manifest.write()
    metrics: dict[str, Any] = {"scenario": scenario["name"], "task": scenario["task"], "cases": {}, "checks": []}
    try:
        # one application id per run kind (task): rerun keeps a blueprint per application id, so
        # a pour run and a circle run opened together keep their own layouts
        with RunRecording(directory / artifacts.RECORDING, spawn=spawn, recording_name=directory.name,
                          application_id=f"baxter-lfd-{scenario['task']}", quiet=quiet,
                          connect=connect) as recording:
            manifest.add("recording", None, artifacts.RECORDING)
            logged_stages = _LoggedStages(reporter, recording)
            with _warnings_logged(recording):
                _run(scenario, directory, manifest, metrics, recording, logged_stages, scenario_file,
                     video=video, video_camera=video_camera)
            logged_stages.finish()
            passed = (all(check["passed"] for check in metrics["checks"])
                      and not any(case.get("unstable") for case in metrics["cases"].values()))
            recording.log_text("summary", format_summary_markdown(metrics))
            recording.log_properties(run_properties(scenario, metrics, manifest.data, passed))
            recording.log_event(f"done in {time.perf_counter() - started:.1f} s: "
                                f"{'all checks pass' if passed else 'a check FAILED'}",
                                level="INFO" if passed else "WARN")
            recording.send_blueprint()
        metrics["passed"] = passed
        artifacts.write_json_atomic(directory / artifacts.METRICS, metrics)
        manifest.add("metrics", None, artifacts.METRICS)
        manifest.finish("complete", passed=metrics["passed"])
    except BaseException as exc:
        manifest.drop_missing(directory)
        manifest.finish("failed", error=f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__)
        raise
    return {"run_dir": directory, "metrics": metrics, "passed": metrics["passed"]}


def _run(scenario: Mapping[str, Any], directory: Path, manifest: _Manifest, metrics: dict[str, Any],
         recording: Any, reporter: Reporter, scenario_file: str | None, *, video: bool = False,
         video_camera: str | None = None) -> None:
    seed = scenario["seed"]
    where = f"{scenario_file}: " if scenario_file else ""
    references: dict[str, stages.Reference] = {}
    demo_stats = None
    if scenario["task"] != "circle":
        capture = scenario["capture"]
        count = f"{capture['n_demos']} " if capture["source"] == "simulated" else ""
        reporter.stage(f"capture: {count}{capture['source']} demonstrations for {scenario['task']}")
        with reporter.progress("  demonstrations") as update:
            demos = _in_stage(f"{where}capture", stages.capture, scenario["task"], capture["n_demos"], seed,
                              source=capture["source"], files=capture["files"], arm=capture["arm"],
                              shape=capture["shape"], sensor_noise=capture.get("sensor_noise"),
                              progress=update)
        demos.save(directory / artifacts.DEMOS)
        manifest.add("demos", None, artifacts.DEMOS)
        space = demos.space
        recording.log_demos(demos)
        if space == "task" and scenario["task"] == "draw":
            demo_stats = stages.demo_draw_statistics(demos)
        metrics["demos"] = {"n_demos": demos.n_demos, "names": list(demos.names),
                            "durations": demos.durations, **(demo_stats or {})}

        fit = scenario["fit"]
        reporter.stage(f"fit: {fit['method']} on {demos.n_demos} demonstrations x {demos.n_dof} DOF")
        with reporter.progress("  DOFs") as update:
            model, summary = _in_stage(f"{where}fit", stages.fit, demos, fit["method"],
                                       max_components=fit["max_components"], bic_patience=fit["bic_patience"],
                                       n_components=fit["n_components"],
                                       n_init=fit["n_init"], n_basis=fit["n_basis"], seed=seed,
                                       smoothing=fit["smoothing"], progress=update)
        model.save(directory / artifacts.MODEL)
        manifest.add("model", None, artifacts.MODEL)
        recording.log_model(model, demos)
        metrics["fit"] = summary

        targets: list[tuple[str, str, dict[str, Any]]] = [("reproduction", "reproduction", {})]
        targets += [(f"retarget-{r['name']}", f"retarget[{i}]", {k: v for k, v in r.items() if k != "name"})
                    for i, r in enumerate(scenario["retarget"])]
        (directory / artifacts.TRAJECTORIES).mkdir(exist_ok=True)
        metrics["trajectories"] = {}
        for name, key, kwargs in targets:
            reporter.stage(f"retarget: {name}" + (f" ({_describe(kwargs)})" if kwargs else " (demonstrated "
                                                                                            "start and goal)"))
            reference = _in_stage(f"{where}{key}", stages.retarget, model, **kwargs)
            references[name] = reference
            _save_reference(directory, manifest, name, reference, space)
            recording.log_trajectory(name, reference.motion)
            metrics["trajectories"][name] = {"start": reference.start, "goal": reference.goal,
                                             "duration": reference.motion.duration}

    (directory / artifacts.TRACKING).mkdir(exist_ok=True)
    for index, case in enumerate(scenario["cases"]):
        reference = references.get(case["trajectory"])
        label = f"track: {case['name']} ({case['controller']} on {case['env']}, {case['trajectory']})"
        reporter.stage(label)
        film = None
        if video:
            from .video import EpisodeVideo

            (directory / artifacts.VIDEO).mkdir(exist_ok=True)
            film = EpisodeVideo(directory / artifacts.video_path(case["name"]), camera=video_camera)
        try:
            with reporter.progress(f"  {case['name']}") as update:
                result = _in_stage(f"{where}cases[{index}]", stages.track, reference.joint if reference else None,
                                   case["env"], controller=case["controller"], payload=case.get("payload"),
                                   env_options=case["env_options"], duration=case.get("duration"),
                                   actuation=case.get("actuation"), gains=case.get("gains", "auto"),
                                   seed=seed, scene_every=SCENE_EVERY_BY_TASK.get(scenario["task"], SCENE_EVERY),
                                   progress=update, video=film)
            mp4 = film.close() if film is not None else None
        except BaseException:
            if film is not None:
                film.discard()
            raise
        if mp4 is not None:
            manifest.data["video"]["cameras"][case["name"]] = film.camera
            manifest.add("videos", case["name"], artifacts.video_path(case["name"]))
            recording.log_video(case["name"], mp4, film.frame_times)
        relpath = f"{artifacts.TRACKING}/{case['name']}.npz"
        artifacts.save_tracking(directory / relpath, result)
        manifest.add("tracking", case["name"], relpath)
        recording.log_tracking(case["name"], result.to_dict())
        recording.log_scene(case["name"], stages.robot_model(case["env"]), result.to_dict())
        metrics["cases"][case["name"]] = {**artifacts.tracking_summary(result),
                                          "trajectory": case["trajectory"], "task_summary": result.task_summary}
        metrics["checks"] += evaluate_checks(case, result, demo_stats)


@contextlib.contextmanager
def _warnings_logged(recording: Any) -> Iterator[None]:
    """Python warnings raised meanwhile also go to the recording's stage log (level WARN); they
    are shown as before (the command's own one-line display)."""
    previous = warnings.showwarning

    def show(message: Warning | str, category: type[Warning], filename: str, lineno: int,
             file: Any = None, line: str | None = None) -> None:
        recording.log_event(f"warning: {' '.join(str(message).split())}", level="WARN")
        previous(message, category, filename, lineno, file, line)

    warnings.showwarning = show
    try:
        yield
    finally:
        warnings.showwarning = previous


class _LoggedStages:
    """The command's reporter, whose stage lines also go to the recording's text log
    (``log/stages``) with the time the previous stage took; everything else is the reporter's."""

    def __init__(self, reporter: Reporter, recording: Any) -> None:
        self._reporter, self._recording = reporter, recording
        self._label: str | None = None
        self._start = time.perf_counter()

    def stage(self, label: str) -> None:
        """Report ``label`` and log the previous stage with its duration."""
        self._finish()
        self._label, self._start = label, time.perf_counter()
        self._reporter.stage(label)

    def _finish(self) -> None:
        if self._label is not None:
            self._recording.log_event(f"{self._label} ({time.perf_counter() - self._start:.2f} s)")
            self._label = None

    def finish(self) -> None:
        """Log the last stage's line (with its time)."""
        self._finish()

    def __getattr__(self, name: str) -> Any:
        return getattr(self._reporter, name)


def run_properties(scenario: Mapping[str, Any], metrics: Mapping[str, Any], manifest: Mapping[str, Any],
                   passed: bool) -> dict[str, Any]:
    """The run's metadata for the recording's properties: scenario, task, seed, the cases with
    their controllers and actuation, the source revision and package version, pass/fail and
    each check (``check <case>.<name>``: "pass"/"FAIL", its value and threshold)."""
    cases = scenario.get("cases", [])
    properties: dict[str, Any] = {
        "scenario": scenario.get("name"), "task": scenario.get("task"), "seed": scenario.get("seed"),
        "cases": ", ".join(f"{case['name']} ({case['controller']})" for case in cases),
        "actuation": ", ".join(sorted({str(case.get("actuation") or "ideal") for case in cases})),
        "revision": manifest.get("source_revision"),
        "version": (manifest.get("packages") or {}).get("baxter-lfd"), "passed": bool(passed)}
    for check in metrics.get("checks", []):
        properties[f"check {check['case']}.{check['check']}"] = (
            f"{'pass' if check['passed'] else 'FAIL'}: {check['value']:.4g} vs {check['threshold']:.4g}")
    return properties


def _describe(kwargs: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in kwargs.items())


def _save_reference(directory: Path, manifest: _Manifest, name: str, reference: stages.Reference,
                    space: str) -> None:
    relpath = f"{artifacts.TRAJECTORIES}/{name}.npz"
    reference.motion.save(directory / relpath)
    manifest.add("trajectories", name, relpath)
    if space == "task":
        joint_path = f"{artifacts.TRAJECTORIES}/{name}.joint.npz"
        reference.joint.save(directory / joint_path)
        manifest.add("references", name, joint_path)
    else:
        manifest.add("references", name, relpath)


# ----------------------------------------------------------------------------- summary
def _percent(share: float) -> str:
    value = 100 * float(share)
    return "0%" if value == 0 else f"{value:.3g}%" if value < 10 else f"{value:.0f}%"


def _mrad(values: Any) -> str:
    return f"{1e3 * float(np.nanmax(values)):.3g}"


def summary_rows(metrics: Mapping[str, Any]) -> list[list[str]]:
    """Rows of the summary table: one per case."""
    rows = [["case", "controller", "max|e| after 4 s (mrad)", "RMS (mrad)", "violations (steps)", "clipped",
             "task", "checks"]]
    for name, case in metrics["cases"].items():
        task_text = case.get("task_summary", "-")
        checks = [c for c in metrics["checks"] if c["case"] == name]
        check_text = ("pass" if all(c["passed"] for c in checks) else "FAIL") if checks else "-"
        after = [np.nan if v is None else v for v in case["max_abs_error_after_transient"]]
        rows.append([name, case["controller"], _mrad(after) if np.isfinite(after).any() else "-",
                     _mrad([np.nan if v is None else v for v in case["rms_error"]]),
                     str(case["envelope_violations"]), _percent(case["clipped_torque_fraction"]),
                     task_text, check_text])
    return rows


def format_summary_markdown(metrics: Mapping[str, Any]) -> str:
    """The summary table as a Markdown table (rendered by rerun's text view), with the fit and
    each check as list items underneath."""
    rows = summary_rows(metrics)
    cells = [[cell.replace("|", "\\|") for cell in row] for row in rows]
    lines = ["| " + " | ".join(cells[0]) + " |", "|" + "---|" * len(cells[0])]
    lines += ["| " + " | ".join(row) + " |" for row in cells[1:]]
    extra = format_summary(metrics).splitlines()[len(rows) + 1:]
    if extra:
        lines += [""] + [f"- {line}" for line in extra]
    return "\n".join(lines)


def format_summary(metrics: Mapping[str, Any]) -> str:
    """The summary table as aligned text, with the checks underneath."""
    rows = summary_rows(metrics)
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(cell.ljust(width) for cell, width in zip(row, widths, strict=True)).rstrip()
             for row in rows]
    lines.insert(1, "  ".join("-" * width for width in widths))
    if metrics.get("fit"):
        fit = metrics["fit"]
        unit = "mm" if fit["units"] == "m" else "mrad"
        components = f", K per DOF {fit['n_components']}" if fit.get("n_components") else ""
        lines.append(f"fit: {fit['method']}{components}, fit error "
                     f"{', '.join(f'{1e3 * e:.3g}' for e in fit['fit_error'])} {unit}")
        if fit.get("smoothing"):
            windows = [w for w in fit["smoothing"]["window_s"] if w is not None]
            span = f", windows {min(windows):.3g}-{max(windows):.3g} s" if windows else ""
            lines.append(f"smoothing: {fit['smoothing']['method']}{span}")
    for check in metrics["checks"]:
        note = f" ({check['note']})" if check.get("note") else ""
        lines.append(f"check {check['case']}.{check['check']}: {check['value']:.4g} vs {check['threshold']:.4g} "
                     f"-> {'pass' if check['passed'] else 'FAIL'}{note}")
    return "\n".join(lines)


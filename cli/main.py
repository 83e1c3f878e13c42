"""The ``baxter-lfd`` command line: capture, fit, retarget, track, run, sweep, report, envs.

Each command reads and writes files that the next one takes (``demos.npz`` -> ``model.npz``
-> ``traj.npz`` -> ``metrics.json``); ``run`` chains them for a scenario. Results go to
stdout (``--json`` for machine-readable output), progress to stderr (``--quiet`` silences
it). Bad input -- a missing or foreign file, a wrong goal length, an unknown environment,
controller or scenario key -- prints one line ``error: ...`` on stderr and exits with code 2,
without a traceback and without writing a partial output file.

Exit codes: 0 success; 1 a run failed (a scenario's checks, an unstable simulation) or an
internal error (any exception that is not an input error: printed as a bug, ``--debug`` or
``BAXTER_LFD_DEBUG=1`` shows the traceback); 2 bad input (:class:`dmp_pipeline.errors.
InvalidInputError`, the root of every input error, or an ``OSError`` on the user's files);
130 interrupted (Ctrl-C, or SIGTERM).

Interrupts (:func:`main`): this module imports only the standard library and click, so a
command starts fast; everything else is imported inside the command, where a Ctrl-C becomes
``error: interrupted`` and exit code 130 like anywhere else (a C extension whose
initialisation is interrupted raises an ``ImportError`` caused by the ``KeyboardInterrupt``:
that is an interrupt too). A Ctrl-C while numba/llvmlite run Python callbacks from C (loading
the cached controller kernels) would be swallowed there and printed as an "ignored"
traceback, and one while a C extension initialises would be printed or turned into an
``ImportError``, so it is deferred until that code has returned, then raised. Python warnings
are printed as one line ``warning: ...``.
"""

from __future__ import annotations

import sys

try:                                                # Ctrl-C while the command starts
    import contextlib
    import json
    import math
    import tomllib
    from collections.abc import Callable, Iterator, Sequence
    from pathlib import Path
    from typing import Any

    import click
except KeyboardInterrupt:                           # pragma: no cover - a 20 ms window
    sys.stderr.write("error: interrupted\n")
    raise SystemExit(130) from None

CONTEXT = {"help_option_names": ["-h", "--help"], "max_content_width": 100}
#: ``dmp_pipeline.models.DEFAULT_MAX_COMPONENTS`` and ``DEFAULT_BIC_PATIENCE``, repeated because this
#: module imports only click at start-up (tests/test_cli.py checks that they agree).
DEFAULT_MAX_COMPONENTS = 30
DEFAULT_BIC_PATIENCE = 3
#: ``envs.tasks.pour.GOAL_CUP_METHODS`` (the first is the default), repeated for the same reason.
GOAL_CUP_METHODS = ("ik", "s0")


#: Set to 1 (or pass ``--debug``) to print the traceback of an internal error.
DEBUG_ENV = "BAXTER_LFD_DEBUG"
BUG_MESSAGE = ("internal error (a bug in baxter-lfd, not in your input): {kind}: {message}; "
               "rerun with --debug for the traceback and report it")


class BadInput(click.ClickException):
    """Bad input: one line on stderr, exit code 2."""

    exit_code = 2


class RunFailed(click.ClickException):
    """A run that finished but failed (unstable simulation, failed checks): exit code 1."""

    exit_code = 1


class LfdGroup(click.Group):
    """A click group whose every error is one line on stderr (exit 2 for bad input)."""

    def main(self, args: Sequence[str] | None = None, prog_name: str | None = None,
             complete_var: str | None = None, standalone_mode: bool = True, **extra: Any) -> Any:
        try:
            with _one_line_warnings():
                # with standalone_mode=False click returns ctx.exit()'s code (commands return None)
                returned = super().main(args, prog_name or "baxter-lfd", complete_var, standalone_mode=False,
                                        **extra)
        except click.exceptions.Exit as exc:
            code = exc.exit_code
        except (click.exceptions.Abort, KeyboardInterrupt):     # click turns Ctrl-C into Abort
            click.echo("error: interrupted", err=True)
            code = 130
        except click.exceptions.NoArgsIsHelpError as exc:
            click.echo(exc.ctx.get_help() if exc.ctx is not None else self.get_help(click.Context(self)))
            code = 0
        except click.UsageError as exc:
            hint = f" (see '{exc.ctx.command_path} --help')" if exc.ctx is not None else ""
            click.echo(f"error: {_one_line(exc.format_message())}{hint}", err=True)
            code = 2
        except click.ClickException as exc:
            click.echo(f"error: {_one_line(exc.format_message())}", err=True)
            code = exc.exit_code
        except Exception as exc:
            if _interrupted(exc):                         # an import that Ctrl-C cut short
                click.echo("error: interrupted", err=True)
                code = 130
            elif _input_error(exc):                       # the user's input or the user's files
                click.echo(f"error: {_one_line(str(exc))}", err=True)
                code = 2
            else:                                         # anything else is our bug
                code = self._bug(exc, args)
        else:
            code = returned if isinstance(returned, int) else 0
        if standalone_mode:
            sys.exit(code)
        return code

    def make_context(self, *args: Any, **kwargs: Any) -> click.Context:
        try:
            return super().make_context(*args, **kwargs)
        except KeyboardInterrupt as exc:            # click would print a blank line first
            raise _Interrupted from exc

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt as exc:            # click would print a blank line first
            raise _Interrupted from exc

    @staticmethod
    def _bug(exc: Exception, args: Sequence[str] | None) -> int:
        if _debugging(args):
                import traceback

                traceback.print_exc(file=sys.stderr)
        click.echo("error: " + BUG_MESSAGE.format(kind=type(exc).__name__,
                                                  message=_one_line(str(exc)) or "(no message)"), err=True)
        return 1


class _Interrupted(Exception):
    """A ``KeyboardInterrupt`` in a command, carried past click (which would print a blank line
    on stderr for one) to :meth:`LfdGroup.main`."""


def _interrupted(exc: BaseException) -> bool:
    """Whether ``exc`` is, or was caused by, a ``KeyboardInterrupt`` (a C extension turns one
    during its initialisation into ``ImportError: initialization failed``)."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, (KeyboardInterrupt, _Interrupted)):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def _input_error(exc: BaseException) -> bool:
    """Bad input: an ``InvalidInputError`` (if the module defining it was imported, which it
    must have been for one to be raised) or an ``OSError`` on the user's files."""
    errors = sys.modules.get("dmp_pipeline.errors")
    return isinstance(exc, OSError) or (errors is not None and isinstance(exc, errors.InvalidInputError))


@contextlib.contextmanager
def _one_line_warnings() -> Iterator[None]:
    """Print Python warnings as one line ``warning: <message>`` on stderr while a command runs."""
    import warnings

    with warnings.catch_warnings():
        warnings.showwarning = _show_warning
        yield


def _show_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                  file: Any = None, line: str | None = None) -> None:
    try:
        click.echo(f"warning: {_one_line(str(message))}", err=True)
    except (OSError, ValueError):                      # stderr closed
        pass


def _debugging(args: Sequence[str] | None) -> bool:
    """Whether ``--debug`` was given (before the command) or ``BAXTER_LFD_DEBUG`` is set."""
    import os

    argv = list(args) if args is not None else sys.argv[1:]
    return "--debug" in argv or os.environ.get(DEBUG_ENV, "") not in ("", "0")


def _one_line(text: str) -> str:
    return " ".join(part.strip() for part in str(text).splitlines() if part.strip())


# ----------------------------------------------------------------------------- shared options
def common_options(command: Callable) -> Callable:
    """``--quiet``, ``--json``, ``--rerun FILE.rrd`` and ``--spawn`` on a command."""
    command = click.option("--spawn", is_flag=True,
                           help="Also open the rerun viewer, if one can start here.")(command)
    command = click.option("--rerun", "rerun_path", type=click.Path(dir_okay=False, path_type=Path),
                           help="Log this command's data to a rerun recording (.rrd).")(command)
    command = click.option("--json", "as_json", is_flag=True,
                           help="Print the results as JSON on stdout.")(command)
    command = click.option("-q", "--quiet", is_flag=True,
                           help="No progress bars or stage lines on stderr.")(command)
    return command


def _reporter(quiet: bool):
    from .progress import Reporter

    return Reporter(quiet=quiet)


def _recording(path: Path | None, spawn: bool, name: str, quiet: bool = False):
    from .recording import RunRecording

    if path is not None:
        _check_output(path)
    # one rerun application id per command (the viewer keeps one blueprint per application id)
    kind = name.split("-", 1)[0]
    return RunRecording(path, spawn=spawn, recording_name=name, application_id=f"baxter-lfd-{kind}", quiet=quiet)


def _check_output(path: Path) -> None:
    """Refuse an output that cannot be written or must not be replaced (a directory, a device,
    a FIFO, a symlink to one, a missing or unwritable directory: :func:`dmp_pipeline.atomic.
    output_path`)."""
    from dmp_pipeline.atomic import output_path

    output_path(path)


def _check_output_dir(path: Path, what: str) -> None:
    """Refuse a directory that outputs are written into unless it is, or can be created as, a
    writable directory: an existing one must be a directory we may write to; a missing one
    needs its nearest existing parent to be one. Nothing is created."""
    import os

    existing = path
    while not os.path.lexists(existing) and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        shown = path if existing == path else f"{path} ({existing} is not a directory)"
        raise BadInput(f"{what} {shown}: not a directory")
    effective = {"effective_ids": True} if os.access in os.supports_effective_ids else {}
    if not os.access(existing, os.W_OK | os.X_OK, **effective):
        where = "" if existing == path else f" ({existing})"
        raise BadInput(f"{what} {path}: not writable{where}")


def _check_paths(inputs: Sequence[Path | None], outputs: Sequence[Path | None]) -> None:
    """Every output can be written, no two outputs are the same file and no output is an
    input (it would be destroyed). Call before any work."""
    seen: dict[Path, str] = {}
    for path in inputs:
        if path is not None:
            seen[path.resolve()] = "input"
    for path in outputs:
        if path is None:
            continue
        _check_output(path)
        resolved = path.resolve()
        if resolved in seen:
            raise BadInput(f"{path}: is also {'an input' if seen[resolved] == 'input' else 'another output'}; "
                           f"choose another file")
        seen[resolved] = "output"


def _given(name: str) -> bool:
    """Whether the user gave option ``name`` on the command line (not its default)."""
    source = click.get_current_context().get_parameter_source(name)
    return source is not None and source.name == "COMMANDLINE"


def _emit(as_json: bool, result: dict[str, Any], text: str) -> None:
    if as_json:
        from . import artifacts

        click.echo(json.dumps(artifacts.to_jsonable(result), allow_nan=False))
    else:
        click.echo(text)


def _payload(value: float | None) -> float | None:
    """``--payload``, bounded like the environments' ``payload_mass`` option (one bound:
    :data:`envs.base.MAX_PAYLOAD_MASS`)."""
    if value is None:
        return None
    from envs.base import check_payload_mass

    return check_payload_mass(value, "--payload", error=BadInput)


def _duration(value: float | None) -> float | None:
    """``--duration`` within the stages' range (:data:`cli.stages.MIN_DURATION` to
    :data:`cli.stages.MAX_DURATION`, the models' cap), read when the option is given so that
    this module imports nothing heavy."""
    if value is None:
        return None
    from dmp_pipeline.validation import check_number

    from .stages import MAX_DURATION, MIN_DURATION

    return check_number("--duration", value, minimum=MIN_DURATION, maximum=MAX_DURATION, unit="s", error=BadInput)


def parse_numbers(name: str, text: str | None, size: int | None = None) -> list[float] | None:
    """``"1,2,3"`` -> ``[1.0, 2.0, 3.0]`` (``size`` values if given), or :class:`BadInput`."""
    if text is None:
        return None
    parts = text.replace(" ", "").split(",")
    if "" in parts:
        raise BadInput(f"{name} has an empty value: {text!r}")
    try:
        values = [float(part) for part in parts]
    except ValueError:
        raise BadInput(f"{name} must be comma-separated numbers, got {text!r}") from None
    if not all(math.isfinite(v) for v in values):
        raise BadInput(f"{name} contains NaN or inf")
    if size is not None and len(values) != size:
        raise BadInput(f"{name} must have {size} values, got {len(values)}")
    return values


def parse_env_option(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` of ``--env-option``: numbers separated by commas become a list of floats,
    anything else is read as a TOML value (``1`` an int, ``1.5`` a float, ``true`` a boolean,
    ``[1, 2]`` a list) or, failing that, kept as a string."""
    key, sep, value = text.partition("=")
    key, value = key.strip(), value.strip()
    if not sep or not key:
        raise BadInput(f"--env-option {text!r}: expected KEY=VALUE, e.g. cup_pos=0.779,0.019,-0.22")
    if "," in value and not value.startswith("["):
        return key, parse_numbers(f"--env-option {key}", value)
    try:
        return key, tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        return key, value


#: Whether ``run`` films its tracking cases by default (``--video/--no-video``): no, a video adds
#: ~17 % to a pour or drawing run and ~70 % to circle_payload (cli/video.py's docstring).
#: ``track`` films only with ``--video`` too.
RUN_VIDEO_DEFAULT = False


def video_options(default: bool, why: str = "") -> Callable[[Callable], Callable]:
    """``--video/--no-video`` (default ``default``, ``why`` said in the help) and
    ``--video-camera NAME`` on a command."""
    def decorate(command: Callable) -> Callable:
        command = click.option("--video-camera", metavar="NAME",
                               help="Film from this camera of the environment's model (e.g. overview, front; "
                                    "pour: pour; draw: paper); default the task's own (overview). Implies "
                                    "--video.")(command)
        state = ("on" if default else "off") + (f": {why}" if why else "")
        command = click.option("--video/--no-video", "video", default=None,
                               help=f"Film the tracking episode (MuJoCo offscreen rendering, MUJOCO_GL=egl "
                                    f"without a display) into an H.264 MP4, 320x240 at 25 frames per "
                                    f"simulated second [default: {state}].")(command)
        return command
    return decorate


def _want_video(video: bool | None, camera: str | None, default: bool, quiet: bool) -> bool:
    """Whether to film: ``--video``/``--video-camera`` ask for it (and a video that cannot be
    made here is bad input), ``--no-video`` refuses it, else ``default`` (and a video that cannot
    be made is a one-line warning, and none is made)."""
    if camera is not None and video is False:
        raise BadInput("--video-camera films the run: drop --no-video")
    explicit = video is True or camera is not None
    if not (explicit or (video is None and default)):
        return False
    from .video import video_unavailable

    reason = video_unavailable()
    if reason is None:
        return True
    if explicit:
        raise BadInput(f"--video: {reason}")
    if not quiet:
        click.echo(f"warning: no video: {reason} (--no-video turns it off)", err=True)
    return False


def _load(kind: str, path: Path):
    """Load a demos / model / trajectory file (errors name the file and its kind)."""
    from dmp_pipeline import DemoSet, Trajectory
    from dmp_pipeline.models import DMPModel

    loader = {"demos": DemoSet.load, "model": DMPModel.load, "trajectory": Trajectory.load}[kind]
    return loader(path)


# ----------------------------------------------------------------------------- commands
@click.group("baxter-lfd", cls=LfdGroup, context_settings=CONTEXT)
@click.version_option(package_name="baxter-lfd", prog_name="baxter-lfd")
@click.option("--debug", is_flag=True, expose_value=False,
              help=f"Print the traceback of an internal error (or set {DEBUG_ENV}=1).")
def cli() -> None:
    """Learning from demonstration on a simulated Baxter: capture demonstrations, fit a
    GMM-DMP, retarget it, and track it with the adaptive neural controller.

    \b
    Quick start (the default pouring scenario, into runs/):
        baxter-lfd run
    Step by step:
        baxter-lfd capture pour -n 5 --seed 0 -o demos.npz
        baxter-lfd fit demos.npz -o model.npz
        baxter-lfd retarget model.npz -o traj.npz --goal-cup 0.779,0.019,-0.22
        baxter-lfd track traj.npz --env BaxterPour-v0 --env-option cup_pos=0.779,0.019,-0.22 -o metrics.json
    """


@cli.command(context_settings=CONTEXT)
@common_options
def envs(quiet: bool, as_json: bool, rerun_path: Path | None, spawn: bool) -> None:
    """List the registered Baxter environments, one line each.

    Their reset options (for track --env-option and a scenario's env_options): payload_mass,
    initial_qpos, and cup_pos for BaxterPour-v0.

    Reads: nothing. Writes: --rerun (the list as a text view).

    \b
    Example: baxter-lfd envs --json
    """
    from envs import ENVIRONMENTS

    rows = [{"id": env_id, "entry_point": entry, "summary": summary}
            for env_id, (entry, summary) in ENVIRONMENTS.items()]
    with _recording(rerun_path, spawn, "envs", quiet) as recording:
        recording.log_environments(rows)
    width = max(len(r["id"]) for r in rows)
    _emit(as_json, {"environments": rows}, "\n".join(f"{r['id']:<{width}}  {r['summary']}" for r in rows))


@cli.command(context_settings=CONTEXT)
@click.argument("task", metavar="TASK", type=click.Choice(["pour", "draw"]))
@click.option("-n", "--n-demos", default=5, show_default=True, type=click.IntRange(1, 50),
              help="Simulated demonstrations to record.")
@click.option("--seed", default=0, show_default=True, type=click.IntRange(0),
              help="Seed of the simulated demonstrator.")
@click.option("-o", "--output", default="demos.npz", show_default=True,
              type=click.Path(dir_okay=False, path_type=Path), help="Demonstrations file to write.")
@click.option("--from-csv", "csv_files", multiple=True, type=click.Path(dir_okay=False, path_type=Path),
              help="Read a Baxter SDK joint_recorder CSV instead (repeat for several demonstrations).")
@click.option("--arm", default="left", show_default=True, type=click.Choice(["left", "right"]),
              help="Arm whose joints are read from the CSV files.")
@click.option("--from-lasa", "lasa_shape", metavar="SHAPE",
              help="Use real handwriting: the LASA shape SHAPE (e.g. Sine) placed on the drawing paper "
                   "(draw; -n takes the first n of its demonstrations).")
@click.option("--sensor-noise", type=float, metavar="STD",
              help="Sensor noise of the simulated demonstrations: pour (joint space) the encoder noise std "
                   "in rad, 0..0.05 [2e-4]; draw (task space) white noise std in m, 0..0.01, added to the "
                   "recorded tool point [0].")
@common_options
def capture(task: str, n_demos: int, seed: int, output: Path, csv_files: tuple[Path, ...], arm: str,
            lasa_shape: str | None, sensor_noise: float | None, quiet: bool, as_json: bool,
            rerun_path: Path | None, spawn: bool) -> None:
    """Record demonstrations of TASK (pour or draw) and write them to a .npz file.

    Simulated kinesthetic teaching by default: a compliant "hand" guides the arm in MuJoCo,
    with a person's variability (pouring: joint angles, rad; drawing: tool-point x, y, z, m).
    --from-csv reads real Baxter recordings; --from-lasa uses the LASA handwriting dataset.

    Reads: CSV files with --from-csv. Writes: OUTPUT (demos.npz), --rerun.

    \b
    Example: baxter-lfd capture pour -n 5 --seed 0 -o demos.npz
    """
    from . import stages

    if csv_files and lasa_shape:
        raise BadInput("give --from-csv or --from-lasa, not both")
    if csv_files and _given("n_demos"):
        raise BadInput("-n/--n-demos does not apply to --from-csv (one demonstration per file)")
    if (csv_files or lasa_shape) and _given("seed"):
        raise BadInput("--seed applies to simulated demonstrations only")
    if (csv_files or lasa_shape) and sensor_noise is not None:
        raise BadInput("--sensor-noise applies to simulated demonstrations only")
    if sensor_noise is not None:
        sensor_noise = stages.check_sensor_noise(task, sensor_noise, name="--sensor-noise", error=BadInput)
    if not csv_files and _given("arm"):
        raise BadInput("--arm applies to --from-csv only")
    _check_paths(csv_files, [output, rerun_path])
    reporter = _reporter(quiet)
    source = "csv" if csv_files else "lasa" if lasa_shape else "simulated"
    reporter.stage(f"capture: {source} demonstrations for {task}")
    count = None if lasa_shape and not _given("n_demos") else n_demos
    with _recording(rerun_path, spawn, f"capture-{task}", quiet) as recording, \
            reporter.progress("  demonstrations") as update:
        demos = stages.capture(task, count, seed, source=source, files=[str(p) for p in csv_files], arm=arm,
                               shape=lasa_shape or "Sine", sensor_noise=sensor_noise, progress=update)
        demos.save(output)
        space = demos.space
        recording.log_demos(demos)
    result = {"output": str(output), "task": task, "source": source, "space": space, "n_demos": demos.n_demos,
              "n_dof": demos.n_dof, "names": list(demos.names), "durations": demos.durations}
    plural = "s" if demos.n_demos != 1 else ""
    _emit(as_json, result, f"wrote {output}: {demos.n_demos} demonstration{plural} x {demos.n_dof} DOF "
                           f"({space} space, {'m' if space == 'task' else 'rad'}), durations "
                           f"{', '.join(f'{d:.2f}' for d in demos.durations)} s")


@cli.command(context_settings=CONTEXT)
@click.argument("demos_path", metavar="DEMOS", type=click.Path(path_type=Path))
@click.option("-o", "--output", default="model.npz", show_default=True,
              type=click.Path(dir_okay=False, path_type=Path), help="Model file to write.")
@click.option("--method", default="gmm", show_default=True, type=click.Choice(["gmm", "lwr"]),
              help="Forcing-term model: GMM/GMR (the paper) or locally weighted regression.")
@click.option("--max-components", default=None, type=click.IntRange(1, 50),
              help=f"BIC chooses K in 1..this per DOF (gmm) [default: {DEFAULT_MAX_COMPONENTS}].")
@click.option("--bic-patience", default=None, type=click.IntRange(0, 50),
              help=f"Stop a DOF's BIC sweep this many K after its best (gmm; 0: sweep every K) "
                   f"[default: {DEFAULT_BIC_PATIENCE}].")
@click.option("--n-components", default=0, show_default=True, type=click.IntRange(0, 50),
              help="Fix K instead of BIC (gmm; 0: BIC).")
@click.option("--n-init", default=1, show_default=True, type=click.IntRange(1, 20),
              help="k-means++ restarts per K (gmm).")
@click.option("--seed", default=0, show_default=True, type=click.IntRange(0), help="Seed of the k-means++ starts.")
@click.option("--smoothing", metavar="auto|spline|N", default=None,
              help="Derivative estimator of the demonstrations: auto (a Savitzky-Golay window chosen "
                   "by GCV per demonstration and DOF), spline (a GCV smoothing spline) or N (a fixed odd "
                   "window of N samples). Default: the one stored in DEMOS (auto for new captures).")
@common_options
def fit(demos_path: Path, output: Path, method: str, max_components: int | None, bic_patience: int | None,
        n_components: int, n_init: int, seed: int, smoothing: str | None, quiet: bool, as_json: bool,
        rerun_path: Path | None, spawn: bool) -> None:
    """Fit a GMM-DMP (or LWR-DMP) to the demonstrations in DEMOS and write the model.

    Prints, per DOF, the number of Gaussians BIC chose, the smoothing chosen (window in
    seconds and the noise it estimated, medians over the demonstrations) and the fit error:
    the RMS distance between each demonstration and the model's rollout from that
    demonstration's start to its goal over its duration, averaged over the demonstrations.

    Reads: DEMOS (from capture). Writes: OUTPUT (model.npz), --rerun.

    \b
    Example: baxter-lfd fit demos.npz -o model.npz --smoothing auto
    """
    from . import stages

    if smoothing is not None:
        stages.parse_smoothing(smoothing)                # a bad value is refused before any work
    demos = _load("demos", demos_path)
    _check_paths([demos_path], [output, rerun_path])
    reporter = _reporter(quiet)
    reporter.stage(f"fit: {method} on {demos.n_demos} demonstrations x {demos.n_dof} DOF")
    with _recording(rerun_path, spawn, "fit", quiet) as recording:
        with reporter.progress("  DOFs") as update:
            patience = DEFAULT_BIC_PATIENCE if bic_patience is None else bic_patience
            model, summary = stages.fit(demos, method, max_components=max_components or DEFAULT_MAX_COMPONENTS,
                                        bic_patience=patience, n_components=n_components, n_init=n_init,
                                        seed=seed, smoothing=smoothing, progress=update)
        model.save(output)
        recording.log_demos(demos)
        recording.log_model(model, demos)
    summary["output"] = str(output)
    scale, unit = 1e3, "mm" if summary["units"] == "m" else "mrad"
    lines = [f"wrote {output}: {method} model of {demos.n_dof} DOF from {demos.n_demos} demonstration"
             f"{'s' if demos.n_demos != 1 else ''}",
             f"smoothing: {summary['smoothing']['method']} (window and noise: medians over the demonstrations)",
             f"{'DOF':<10}{'K':>4}{'window (s)':>12}{'noise (' + unit + ')':>14}{'fit error (' + unit + ')':>20}"]
    smoothing_info = summary["smoothing"]
    for i, name in enumerate(summary["names"]):
        k = summary["n_components"][i] if summary["n_components"] else "-"
        if summary.get("bic_at_cap") and summary["bic_at_cap"][i]:
            k = f"{k}*"
        window = smoothing_info["window_s"][i] if i < len(smoothing_info["window_s"]) else None
        noise = smoothing_info["noise_std"][i] if i < len(smoothing_info["noise_std"]) else None
        window_text = "-" if window is None else f"{window:.3f}"
        noise_text = "-" if noise is None else f"{scale * noise:.4f}"
        error = scale * summary["fit_error"][i]
        lines.append(f"{name:<10}{k!s:>4}{window_text:>12}{noise_text:>14}{error:>20.3f}")
    if summary.get("bic_at_cap") and any(summary["bic_at_cap"]):
        lines.append(f"* BIC chose the cap --max-components {max_components or DEFAULT_MAX_COMPONENTS}: raise it")
    _emit(as_json, summary, "\n".join(lines))


@cli.command(context_settings=CONTEXT)
@click.argument("model_path", metavar="MODEL", type=click.Path(path_type=Path))
@click.option("-o", "--output", default="traj.npz", show_default=True,
              type=click.Path(dir_okay=False, path_type=Path), help="Joint reference file to write.")
@click.option("--start", metavar="Q1,...,Q7", help="New start in the model's space (7 joint angles, rad; "
              "x,y,z in m for a task-space model).")
@click.option("--goal", metavar="Q1,...,Q7", help="New goal in the model's space (7 joint angles, rad; "
              "x,y,z in m for a task-space model).")
@click.option("--goal-xyz", metavar="X,Y,Z", help="Move the tool point to x, y, z (m, base frame), keeping "
              "the demonstrated goal's orientation (IK).")
@click.option("--goal-cup", metavar="X,Y,Z", help="Pouring: pour into a cup at x, y, z (m, on the table): "
              "the container keeps its demonstrated pose relative to the cup (see --goal-cup-method).")
@click.option("--goal-cup-method", type=click.Choice(GOAL_CUP_METHODS), default=None,
              help="How --goal-cup moves the goal: ik (default) carries the container's pose over to the "
                   "cup, turned with the cup's azimuth about the s0 axis, and solves the joints by IK; "
                   "s0 turns joint s0 only (exact only for cups at the demonstrated distance from the s0 axis).")
@click.option("--move-to", metavar="X,Y", help="Task-space model: move the learned motion rigidly so that "
              "its start is at x, y (m, base frame; z unchanged), keeping its shape.")
@click.option("--heading-deg", type=float, metavar="DEG", help="Task-space model: turn the learned motion about "
              "the vertical so that its start-to-goal direction is DEG degrees counter-clockwise from base +x "
              "(the drawing's is 90, +y), keeping its shape.")
@click.option("--duration", type=float, callback=lambda ctx, param, value: _duration(value), metavar="SECONDS",
              help="New duration (s, 0.1 to 3600: cli.stages.MIN_DURATION, MAX_DURATION); default the "
                   "demonstrations' mean.")
@common_options
def retarget(model_path: Path, output: Path, start: str | None, goal: str | None, goal_xyz: str | None,
             goal_cup: str | None, goal_cup_method: str | None, move_to: str | None, heading_deg: float | None,
             duration: float | None, quiet: bool, as_json: bool, rerun_path: Path | None, spawn: bool) -> None:
    """Generate a motion from MODEL with a new start, goal and/or duration.

    The DMP scales the learned shape in space (new start and goal) and time (new duration).
    With no option it reproduces the demonstrations (their mean start, goal and duration).
    A task-space model's motion is turned into joint angles by IK (gripper down).

    To draw elsewhere on the paper, --move-to and --heading-deg move a task-space motion
    rigidly (turned about the vertical through its start, then shifted): a DMP per coordinate
    scales each axis separately and cannot turn a shape. Give the drawing's env the same place
    (--env-option target_start=X,Y --env-option target_heading_deg=DEG).

    Reads: MODEL (from fit). Writes: OUTPUT (traj.npz), a joint reference for track; --rerun.

    \b
    Examples:
        baxter-lfd retarget model.npz -o traj.npz
        baxter-lfd retarget model.npz -o traj.npz --goal-xyz 0.75,0.10,-0.05 --duration 6
        baxter-lfd retarget model.npz -o traj.npz --goal-cup 0.915,0.186,-0.22
        baxter-lfd retarget draw-model.npz -o traj.npz --move-to 0.58,0.17 --heading-deg 45
    """
    from . import stages

    model = _load("model", model_path)
    _check_paths([model_path], [output, rerun_path])
    n = model.n_dof_
    kwargs = {"start": parse_numbers("--start", start, n), "goal": parse_numbers("--goal", goal, n),
              "goal_xyz": parse_numbers("--goal-xyz", goal_xyz, 3),
              "goal_cup": parse_numbers("--goal-cup", goal_cup, 3), "goal_cup_method": goal_cup_method,
              "move_to": parse_numbers("--move-to", move_to, 2), "heading_deg": heading_deg,
              "duration": duration}
    reporter = _reporter(quiet)
    reporter.stage("retarget: rollout" + (" and IK" if model.space_ == "task" else ""))
    with _recording(rerun_path, spawn, "retarget", quiet) as recording:
        reference = stages.retarget(model, **kwargs)
        reference.joint.save(output)
        space = model.space_
        recording.log_trajectory("retargeted", reference.motion)
    result = {"output": str(output), "space": space, "start": reference.start, "goal": reference.goal,
              "duration": reference.motion.duration, "n_samples": len(reference.joint.t)}
    fmt = ", ".join
    what = ("joint reference (IK of the tool-point motion); motion" if space == "task"
            else "joint reference;")
    unit = "x, y, z in m" if space == "task" else "rad"
    _emit(as_json, result, f"wrote {output}: {reference.joint.duration:.3f} s {what} start "
                           f"[{fmt(f'{v:.4f}' for v in reference.start)}], goal "
                           f"[{fmt(f'{v:.4f}' for v in reference.goal)}] ({unit})")


@cli.command(context_settings=CONTEXT)
@click.argument("traj_path", metavar="[TRAJ]", required=False, type=click.Path(path_type=Path))
@click.option("--env", "env_id", required=True, metavar="ENV_ID",
              help="Baxter environment: BaxterTrack-v0, BaxterPour-v0 or BaxterDraw-v0 (see envs).")
@click.option("--controller", default="rbfnn", show_default=True,
              type=click.Choice(["rbfnn", "no-nn", "computed-torque"]),
              help="Adaptive RBF network controller, the same without learning, or computed torque.")
@click.option("--payload", type=float, callback=lambda ctx, param, value: _payload(value), metavar="KG",
              help="Unknown payload mass (kg, 0 to 10: envs.base.MAX_PAYLOAD_MASS).")
@click.option("--env-option", "env_options", multiple=True, metavar="KEY=VALUE",
              help="reset() option, repeatable, e.g. cup_pos=0.779,0.019,-0.22.")
@click.option("--duration", type=float, callback=lambda ctx, param, value: _duration(value), metavar="SECONDS",
              help="Episode length (s, 0.1 to 3600); default and at most: until the environment ends the "
                   "episode (TRAJ plus the task's settle time; 20 s without TRAJ).")
@click.option("--seed", default=0, show_default=True, type=click.IntRange(0), help="Environment reset seed.")
@click.option("--actuation", default="ideal", show_default=True, type=click.Choice(["ideal", "baxter"]),
              help="How commands reach the joints and the state comes back: ideal (exact, same step) or "
                   "baxter (command rate, delays, torque lag, friction, sensor noise; README 'Actuation').")
@click.option("--gains", default="auto", show_default=True, type=click.Choice(["auto", "paper", "designed"]),
              help="Controller gains: paper (our reading of the paper), designed (for the actuation's delay "
                   "and lag), auto (paper under ideal actuation, designed otherwise).")
@click.option("-o", "--output", default="metrics.json", show_default=True,
              type=click.Path(dir_okay=False, path_type=Path), help="Metrics file to write (JSON).")
@click.option("--series", type=click.Path(dir_okay=False, path_type=Path),
              help="Also write the time series (.npz; read them with cli.artifacts.load_tracking).")
@video_options(default=False)
@common_options
def track(traj_path: Path | None, env_id: str, controller: str, payload: float | None,
          env_options: tuple[str, ...], duration: float | None, seed: int, actuation: str, gains: str,
          output: Path, series: Path | None, video: bool | None, video_camera: str | None, quiet: bool,
          as_json: bool, rerun_path: Path | None, spawn: bool) -> None:
    """Execute the joint reference TRAJ with a controller in an environment and measure it.

    Without TRAJ the environment's own reference is tracked (BaxterTrack-v0: the circle).
    Metrics: tracking error per joint (max after the first 4 s, RMS), envelope violations,
    clipped torque share, peak torque, and the task's own numbers (poured share, ink error).

    Reads: TRAJ (from retarget). Writes: OUTPUT (metrics.json), --series, --rerun; --video:
    OUTPUT's name with .mp4 (metrics.mp4), the episode filmed.

    \b
    Examples:
        baxter-lfd track traj.npz --env BaxterPour-v0 -o metrics.json
        baxter-lfd track --env BaxterTrack-v0 --payload 0.94 --controller no-nn -o circle.json
        baxter-lfd track --env BaxterTrack-v0 --payload 0.94 --actuation baxter -o circle-baxter.json
        baxter-lfd track traj.npz --env BaxterPour-v0 --video --video-camera pour -o pour.json
    """
    from . import artifacts, stages

    env_id = stages.check_env_id(env_id)
    trajectory = _load("trajectory", traj_path) if traj_path is not None else None
    options: dict[str, Any] = {}
    for text in env_options:
        key, value = parse_env_option(text)
        if key in options:
            raise BadInput(f"--env-option {key} is given twice")
        if key == "reference":
            raise BadInput("--env-option reference: give the reference as TRAJ")
        if key == "payload_mass" and payload is not None:
            raise BadInput("give --payload or --env-option payload_mass, not both")
        options[key] = value
    mp4 = output.with_suffix(".mp4") if _want_video(video, video_camera, False, quiet) else None
    _check_paths([traj_path], [output, series, rerun_path, mp4])
    if trajectory is not None and duration is not None and duration > trajectory.duration + stages.SETTLE_BOUND:
        raise BadInput(f"--duration {duration:g} s is longer than the episode (TRAJ lasts "
                       f"{trajectory.duration:.2f} s plus the task's settle time)")
    film = None
    if mp4 is not None:
        from .video import EpisodeVideo, check_model_camera

        if video_camera is not None:
            check_model_camera(stages.robot_model(env_id), video_camera, env_id)
        film = EpisodeVideo(mp4, camera=video_camera)
    reporter = _reporter(quiet)
    reporter.stage(f"track: {controller} on {env_id}")
    with _recording(rerun_path, spawn, f"track-{env_id}", quiet) as recording:
        try:
            with reporter.progress("  tracking") as update:
                result = stages.track(trajectory, env_id, controller=controller, payload=payload,
                                      env_options=options, duration=duration, seed=seed, progress=update,
                                      actuation=None if actuation == "ideal" else actuation, gains=gains,
                                      video=film)
            written = film.close() if film is not None else None
        except BaseException:
            if film is not None:
                film.discard()
            raise
        if written is not None:
            recording.log_video(controller, written, film.frame_times)
        recording.log_tracking(controller, result.to_dict())
        recording.log_scene(controller, stages.robot_model(env_id), result.to_dict())
    summary = {**artifacts.tracking_summary(result), "task_summary": result.task_summary}
    if series is not None:
        artifacts.save_tracking(series, result)
    artifacts.write_json_atomic(output, summary)
    from .run import format_summary

    video_note = f"\nwrote {written} ({film.n_frames} frames, camera {film.camera})" if written else ""
    _emit(as_json, {**summary, "output": str(output), "series": str(series) if series else None,
                    **({"video": str(written)} if written else {})},
          f"wrote {output}{video_note}\n" + format_summary({"cases": {controller: summary}, "checks": []}))
    if not result.metrics.stable:
        raise RunFailed(f"{result.log.unstable}; {output} records the failed run")


@cli.command(context_settings=CONTEXT)
@click.argument("scenario", required=False, metavar="[SCENARIO]")
@click.option("--runs-dir", default="runs", show_default=True, type=click.Path(file_okay=False, path_type=Path),
              help="Where the run directory is created.")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
              help="Override a scenario value, e.g. capture.n_demos=3 or cases.*.duration=5 (repeatable).")
@click.option("--quiet", "-q", is_flag=True, help="No progress bars or stage lines on stderr.")
@click.option("--json", "as_json", is_flag=True, help="Print the results as JSON on stdout.")
@click.option("--rerun", "rerun_path", type=click.Path(dir_okay=False, path_type=Path),
              help="Also copy the run's recording (run.rrd) to this file.")
@click.option("--spawn", is_flag=True, help="Also open the rerun viewer, if one can start here.")
@click.option("--connect", "connect_url", metavar="URL",
              help="Also stream the recording to a rerun viewer elsewhere, e.g. "
                   "rerun+http://HOST:9876/proxy (started there with `rerun`).")
@video_options(default=RUN_VIDEO_DEFAULT, why="it adds ~17 % to a pour or drawing run, ~70 % to circle_payload")
def run(scenario: str | None, runs_dir: Path, overrides: tuple[str, ...], quiet: bool, as_json: bool,
        rerun_path: Path | None, spawn: bool, connect_url: str | None, video: bool | None,
        video_camera: str | None) -> None:
    """Run a scenario end to end: capture -> fit -> retarget -> track, and check the results.

    SCENARIO is a .toml file or the name of a bundled one (pour, pour_other_cup, pour_noisy, pour_baxter,
    pour_table_map, draw_sine, draw_noisy, draw_moved, circle_payload); default: pour. Every run
    gets its own directory RUNS_DIR/<name>-<time>/ with the demonstrations, the model, the
    trajectories, the tracking series, metrics.json, run.rrd and manifest.json (versions, seeds,
    every parameter), and with --video each case filmed (video/<case>.mp4, also in run.rrd).
    Exit code 1 if a check of the scenario fails.

    Reads: SCENARIO (scenarios/*.toml). Writes: RUNS_DIR/<name>-<time>/, --rerun.

    \b
    Examples:
        baxter-lfd run
        baxter-lfd run draw_sine --set capture.n_demos=3
        baxter-lfd run pour --video --video-camera pour
    """
    from . import artifacts
    from .progress import Reporter
    from .run import format_summary, run_scenario
    from .scenario import find_scenario, load_scenario

    path = find_scenario(scenario)
    config = load_scenario(path, overrides)
    if connect_url is not None:
        from .rerun_viewer import check_viewer_url

        check_viewer_url(connect_url)
    _check_output_dir(runs_dir, "--runs-dir")
    _check_paths([path], [rerun_path])
    filmed = _want_video(video, video_camera, RUN_VIDEO_DEFAULT, quiet)
    reporter = Reporter(quiet=quiet)
    reporter.stage(f"run: scenario {config['name']} ({path})")
    outcome = run_scenario(config, runs_dir, scenario_file=str(path), reporter=reporter, spawn=spawn,
                           quiet=quiet, video=filmed, video_camera=video_camera, connect=connect_url)
    reporter.stage(f"done: {outcome['run_dir']}")
    run_dir = outcome["run_dir"]
    if rerun_path is not None:
        import shutil

        from dmp_pipeline.atomic import atomic_output

        with atomic_output(rerun_path) as out, open(run_dir / artifacts.RECORDING, "rb") as recording:
            shutil.copyfileobj(recording, out)
    manifest = json.loads((run_dir / artifacts.MANIFEST).read_text(encoding="utf-8"))
    result = {"run_dir": str(run_dir), "passed": outcome["passed"], "artifacts": manifest["artifacts"],
              "metrics": outcome["metrics"]}
    checks = outcome["metrics"]["checks"]
    verdict = ("no checks in this scenario" if not checks else "all checks passed" if outcome["passed"]
               else "SOME CHECKS FAILED")
    _emit(as_json, result, f"run directory: {run_dir}\n{format_summary(outcome['metrics'])}\n{verdict}")
    if not outcome["passed"]:
        raise click.exceptions.Exit(1)


@cli.command(context_settings=CONTEXT)
@click.argument("scenario", required=False, metavar="[SCENARIO]")
@click.option("--grid", "grid", multiple=True, metavar="KEY=V1,V2,...",
              help="Sweep an override key over values (TOML values; vectors in brackets: "
                   "retarget.0.goal_cup=[0.7,0.1,-0.22],[0.8,0.2,-0.22]); KEY1+KEY2=... gives several keys the "
                   "same value; repeatable: every combination runs.")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
              help="Override a scenario value in every case, as for run (repeatable).")
@click.option("-o", "--output", "sweep_dir", type=click.Path(file_okay=False, path_type=Path),
              help="Sweep directory (new or empty; default: sweeps/<name>-<time>).")
@click.option("--address", metavar="ADDR", help="Run on the Ray cluster at ADDR (default: start a local Ray).")
@click.option("--workers", type=click.IntRange(0), metavar="N",
              help="Parallel cases (local Ray: its CPUs; default: all cores); 0: serially, without Ray.")
@click.option("--serial", is_flag=True, help="Run the cases serially in this process, without Ray (--workers 0).")
@click.option("--quiet", "-q", is_flag=True, help="No progress bar or case lines on stderr.")
@click.option("--json", "as_json", is_flag=True, help="Print the results as JSON on stdout.")
def sweep(scenario: str | None, grid: tuple[str, ...], overrides: tuple[str, ...], sweep_dir: Path | None,
          address: str | None, workers: int | None, serial: bool, quiet: bool, as_json: bool) -> None:
    """Run a scenario over a grid of overrides, the cases in parallel on Ray.

    Every combination of the --grid values (and of the scenario's [sweep] grid) is one case:
    'baxter-lfd run SCENARIO --set KEY=VALUE ...', validated before any case starts, run into
    SWEEP_DIR/runs/case-NNN/. A case that fails is recorded and the sweep goes on. Exit code 1
    if a case failed a check or raised an error. Linked keys KEY1+KEY2=V1,V2,... are one grid
    axis that sets every key to the same value (the same syntax in [sweep] grid), e.g. a cup for
    both the retarget and the tracking case; a --grid axis replaces the [sweep] axes sharing a key.

    Needs Ray unless serial: pip install 'baxter-lfd[sweep]'.

    Reads: SCENARIO. Writes: SWEEP_DIR/sweep.json (every row, the grid, versions, seeds),
    SWEEP_DIR/sweep.csv (one row per case, flat columns), SWEEP_DIR/runs/.

    \b
    Examples:
        baxter-lfd sweep circle_payload --grid seed=0,1 --grid cases.*.payload=0.0,0.94
        baxter-lfd sweep pour --grid "retarget.0.goal_cup=[0.7,0.1,-0.22],[0.8,0.2,-0.22]" --workers 0
        baxter-lfd sweep pour_other_cup --grid "retarget.0.goal_cup+cases.1.env_options.cup_pos=[0.75,0.13,-0.22]"
        baxter-lfd sweep pour_table_map -o map && baxter-lfd report map
    """
    from .progress import Reporter
    from .sweep import _import_ray, execute, format_rows, make_sweep_dir, plan_sweep

    if serial and workers not in (None, 0):
        raise BadInput("give --serial or --workers N, not both")
    if serial:
        workers = 0
    if workers == 0 and address is not None:
        raise BadInput("--address runs on Ray; it cannot be combined with --workers 0 or --serial")
    plan = plan_sweep(scenario, grid, overrides)
    if workers != 0:
        _import_ray()
    if sweep_dir is not None:
        _check_output_dir(sweep_dir, "--output")
    reporter = Reporter(quiet=quiet)
    directory = make_sweep_dir(sweep_dir, plan.name)
    reporter.stage(f"sweep: scenario {plan.name} ({plan.scenario_file}), {len(plan.cases)} cases into {directory}")
    record = execute(plan, directory, workers=workers, address=address, reporter=reporter)
    rows = record["rows"]
    failed = [row for row in rows if row["status"] != "ok"]
    verdict = "all cases passed" if not failed else f"{len(failed)} of {len(rows)} cases FAILED"
    _emit(as_json, {"sweep_dir": str(directory), "rows": rows, "grid": record["grid"],
                    "wall_time": record["wall_time"]},
          f"sweep directory: {directory}\n{format_rows(rows, list(plan.grid))}\n{verdict}")
    if failed:
        raise click.exceptions.Exit(1)


@cli.command(context_settings=CONTEXT)
@click.argument("run_dir", type=click.Path(path_type=Path))
@click.option("-o", "--output", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              help="Directory for the figures (default RUN_DIR/report).")
@common_options
def report(run_dir: Path, out_dir: Path | None, quiet: bool, as_json: bool, rerun_path: Path | None,
           spawn: bool) -> None:
    """Draw PNG figures of a run directory that mirror the paper's.

    Figs. 6-8 (tracking: reference vs actual, errors in the envelope, NN torque and W_G
    norms), 10-11 (reproduction and generalisation) and 15 (drawing), as far as the run
    has the data, and for a run filmed with --video a strip of five frames per case
    (<case>_frames.png). Needs matplotlib:

    \b
        pip install 'baxter-lfd[plots]'

    Given a sweep directory over pour cups (baxter-lfd sweep pour_table_map), it draws the
    generalisation map instead (SWEEP_DIR/report/pour_map.png: the table from above, each cup
    coloured by the share poured, failures marked by cause) and prints which cups passed.

    Reads: RUN_DIR (from run; a complete run) or SWEEP_DIR. Writes: PNG files into RUN_DIR/report
    or --output; --rerun (the figures as images).

    \b
    Examples:
        baxter-lfd report runs/pour-20261213-101500
        baxter-lfd report sweeps/pour_table_map-20261217-101500
    """
    from .progress import Reporter
    from .report import format_cup_map_summary, is_sweep_dir, make_cup_map, make_report

    reporter = Reporter(quiet=quiet)
    reporter.stage(f"report: {run_dir}")
    if rerun_path is not None and run_dir.is_dir() and rerun_path.resolve().is_relative_to(run_dir.resolve()):
        raise BadInput(f"{rerun_path}: inside the run directory; choose a file outside it")
    if run_dir.is_dir():
        _check_output_dir(out_dir if out_dir is not None else run_dir / "report", "report folder")
    summary = None
    with _recording(rerun_path, spawn, f"report-{run_dir.name}", quiet) as recording:
        if is_sweep_dir(run_dir):
            path, summary = make_cup_map(run_dir, out_dir)
            paths = [path]
        else:
            with reporter.progress("  figures") as update:
                paths = make_report(run_dir, out_dir, progress=update)
        for path in paths:
            recording.log_image(path.stem, path)
    text = "\n".join(f"wrote {p}" for p in paths)
    if summary is None:
        _emit(as_json, {"figures": [str(p) for p in paths]}, text)
    else:
        _emit(as_json, {"figures": [str(p) for p in paths], "map": summary},
              f"{format_cup_map_summary(summary)}\n{text}")


#: Frames of these packages run as Python callbacks from C (llvmlite's object cache, used when
#: numba loads the cached controller kernels): an exception raised in one is printed as
#: "ignored" and lost, so an interrupt waits until they have returned.
_DEFER_IN = ("llvmlite",)
#: Seconds between retries of a deferred interrupt.
_RETRY = 0.02


class _Interrupts:
    """SIGINT (Ctrl-C) and SIGTERM raise ``KeyboardInterrupt`` where it can unwind the command
    (every output file is completed or removed, a run's manifest says it failed), deferred
    while C code runs Python code that would mishandle it (:func:`_in_callback`: retried every
    :data:`_RETRY` s); a ``KeyboardInterrupt`` that was lost anyway inside such a callback
    (``sys.unraisablehook``) is raised again. A signal the shell ignores (``SIGINT`` of a
    background job) stays ignored."""

    def __init__(self) -> None:
        self._previous: dict[int, Any] = {}
        self._hook: Callable[..., Any] | None = None
        self._timer: Any = None
        self._active = False

    def __enter__(self) -> _Interrupts:
        import signal
        import threading

        if threading.current_thread() is not threading.main_thread():
            return self
        for signum, default in ((signal.SIGINT, signal.default_int_handler), (signal.SIGTERM, signal.SIG_DFL)):
            if signal.getsignal(signum) is default:
                self._previous[signum] = signal.signal(signum, self._handle)
        self._hook = sys.unraisablehook
        sys.unraisablehook = self._unraisable
        self._active = True
        return self

    def __exit__(self, *exc: object) -> None:
        import signal

        self._active = False
        if self._timer is not None:
            self._timer.cancel()
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        if self._hook is not None:
            sys.unraisablehook = self._hook

    def _handle(self, signum: int, frame: Any) -> None:
        if not self._active:
            return
        if _in_callback(frame):
            self._later(signum)
            return
        raise KeyboardInterrupt

    def _later(self, signum: int) -> None:
        import signal
        import threading

        if self._timer is not None and self._timer.is_alive():
            return
        # to the main thread itself, so that a sleep or a blocking read there is interrupted too
        main_thread = threading.main_thread().ident
        if hasattr(signal, "pthread_kill") and main_thread is not None:
            deliver: Callable[[], None] = lambda: signal.pthread_kill(main_thread, signum)  # noqa: E731
        else:                                           # pragma: no cover - Windows
            deliver = lambda: signal.raise_signal(signum)  # noqa: E731
        self._timer = threading.Timer(_RETRY, deliver)
        self._timer.daemon = True
        self._timer.start()

    def _unraisable(self, unraisable: Any) -> None:
        import signal

        if self._active and isinstance(unraisable.exc_value, KeyboardInterrupt):
            self._later(signal.SIGINT)                  # lost in a callback: raise it again
            return
        assert self._hook is not None
        self._hook(unraisable)


def _in_callback(frame: Any) -> bool:
    """Whether the interrupted code runs where C code would mishandle a ``KeyboardInterrupt``:
    a Python callback of one of :data:`_DEFER_IN`'s packages, or an import that a C extension's
    initialisation makes (pybind11 turns the interrupt into ``ImportError: initialization
    failed``; numba prints its traceback and raises ``ImportError: ... failed to import``)."""
    import importlib.machinery
    import os

    parts = tuple(f"{os.sep}{name}{os.sep}" for name in _DEFER_IN)
    while frame is not None:
        code = frame.f_code
        if any(part in code.co_filename for part in parts):
            return True
        if code.co_name in ("create_module", "exec_module") and code.co_filename.startswith("<frozen importlib") \
                and isinstance(frame.f_locals.get("self"), importlib.machinery.ExtensionFileLoader):
            return True
        frame = frame.f_back
    return False


@cli.command(context_settings=CONTEXT)
@click.argument("target", type=click.Path(path_type=Path), metavar="RUN_DIR|FILE.rrd")
@click.option("--port", default=9876, show_default=True, type=click.IntRange(1, 65535),
              help="Port of the gRPC server (a native viewer connects there).")
@click.option("--web-port", default=9090, show_default=True, type=click.IntRange(1, 65535),
              help="Port of the web viewer (open it in a browser).")
@click.option("--bind", default="0.0.0.0", show_default=True, help="Address to listen on.")
@click.option("--print-command", is_flag=True, help="Print the serving command instead of running it.")
def view(target: Path, port: int, web_port: int, bind: str, print_command: bool) -> None:
    """Serve a run's recording to viewers on other machines (rerun's web viewer and gRPC server).

    On a headless machine: `baxter-lfd view runs/pour-<time>` serves RUN_DIR/run.rrd; open
    http://HOST:WEB_PORT in a browser elsewhere (or `ssh -L 9090:localhost:9090 -L
    9876:localhost:9876 HOST` and open http://localhost:9090), or connect a native viewer with
    `rerun --connect rerun+http://HOST:PORT/proxy`. Ctrl-C stops serving. To stream a run live
    instead, start `rerun` on the machine with the display and pass `run --connect
    rerun+http://THAT-HOST:9876/proxy`.

    Reads: RUN_DIR/run.rrd or FILE.rrd. Writes: nothing.
    """
    import shlex
    import subprocess

    from dmp_pipeline.errors import InvalidInputError

    from .rerun_viewer import serve_command

    rrd = target / "run.rrd" if target.is_dir() else target
    if not rrd.is_file():
        raise InvalidInputError(f"no recording at {rrd} (give a run directory or a .rrd file)")
    command = serve_command(rrd, grpc_port=port, web_port=web_port, bind=bind)
    if print_command:
        click.echo(shlex.join(command))
        return
    click.echo(f"serving {rrd}: open http://<this host>:{web_port} in a browser, or `rerun --connect "
               f"rerun+http://<this host>:{port}/proxy`; Ctrl-C stops", err=True)
    code = subprocess.run(command, check=False).returncode
    if code not in (0, -2, 130):
        raise click.exceptions.Exit(1)


def main(argv: Sequence[str] | None = None) -> None:
    """Console-script entry point (``baxter-lfd``; ``argv`` None: the process's arguments).

    Interrupts: see :class:`_Interrupts`. Run as the process's entry point (``argv`` None),
    SIGINT and SIGTERM are ignored once the command has finished: its results are complete,
    and a signal during the interpreter's shutdown would otherwise kill it silently.
    """
    try:
        with _Interrupts():
            cli.main(args=list(argv) if argv is not None else None, prog_name="baxter-lfd")
    except KeyboardInterrupt:                       # outside a command: click's set-up, the exit
        sys.stderr.write("error: interrupted\n")
        sys.exit(130)
    finally:
        if argv is None:
            import signal

            with contextlib.suppress(ValueError):       # not the main thread: leave the signals
                for signum in (signal.SIGINT, signal.SIGTERM):
                    signal.signal(signum, signal.SIG_IGN)


if __name__ == "__main__":  # pragma: no cover
    main()

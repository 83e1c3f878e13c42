"""Scenario files (``scenarios/*.toml``): schema, validation and overrides.

A scenario names one experiment of the paper: where the demonstrations come from, how the
motion model is fitted, which retargeted motions are made, and which closed-loop runs
("cases") are executed and checked. Every key is validated; an unknown key, a wrong type or
an out-of-range value raises :class:`ScenarioError` naming the key (e.g.
``cases[1].controller``).

Schema (every table and key; defaults in brackets)::

    name = "pour"                  # str, required: run directories are runs/<name>-<time>
    description = "..."            # str [""]
    task = "pour"                  # "pour" | "draw" | "circle", required
    seed = 0                       # int >= 0 [0]: demonstrations, model, environments

    [capture]                      # absent for "circle" (no demonstrations needed)
    source = "simulated"           # "simulated" | "csv" | "lasa" ["simulated"]
    n_demos = 5                    # int 1..50 [simulated: 5; lasa: all of the shape's]; not for csv
    files = ["rec1.csv"]           # list of str (csv only; relative to the scenario file, or to the
                                   # current directory when given with --set)
    arm = "left"                   # "left" | "right" ["left"] (csv only)
    shape = "Sine"                 # str ["Sine"] (lasa only: a LASA handwriting shape, placed on the paper)
    sensor_noise = 2e-3            # float [none: the demonstrator's defaults] (simulated only):
                                   # pour: joint encoder noise std, rad, 0..0.05 (default 2e-4);
                                   # draw: white noise std added to the recorded tool point, m,
                                   # 0..0.01 (default 0), on top of the 2e-4 rad encoder noise

    [fit]
    method = "gmm"                 # "gmm" | "lwr" ["gmm"]
    max_components = 30            # int 1..50 [30]: BIC sweep K = 1..max (gmm)
    bic_patience = 3               # int 0..50 [3]: stop the sweep this many K after BIC's best (0: every K)
    n_components = 0               # int 0..50 [0]: > 0 fixes K instead of BIC (gmm)
    n_init = 1                     # int 1..20 [1]: k-means++ restarts (gmm)
    n_basis = 50                   # int 2..500 [50] (lwr)
    smoothing = "auto"             # "auto" | "spline" | odd int >= 5 [the demonstrations' own: "auto"
                                   # for simulated and LASA captures]: derivative estimator

    [[retarget]]                   # zero or more retargeted motions, each a trajectory named "retarget-<name>"
    name = "other-cup"             # str, required, [a-z0-9_-]+
    goal = [q1, ..., q7]           # goal in the model's space (7 joints, rad; draw from simulated or
                                   # lasa demos: x, y, z in m), or
    goal_xyz = [x, y, z]           # tool-point goal (m, base frame; IK keeps the demo goal's orientation), or
    goal_cup = [x, y, z]           # pour: pour into a cup there (m; the cup must stand on the table)
    goal_cup_method = "ik"         # "ik" | "s0" ["ik"] (with goal_cup only): "ik" carries the container's
                                   # demonstrated pose relative to the cup over to the new cup (turned
                                   # with the cup's azimuth about the s0 axis) and solves the joints by
                                   # IK; "s0" turns joint s0 only (exact at the demonstrated distance
                                   # from the s0 axis only)
    move_to = [x, y]               # draw from simulated or lasa demos (task space) only, optional: move
                                   # the learned motion rigidly so that its start lands at x, y (m, base
                                   # frame; z unchanged) ...
    heading_deg = 45.0             # ... and/or turn it about the vertical so that its start-to-goal
                                   # direction points this way (deg in [-360, 360], counter-clockwise from
                                   # base +x seen from above; the drawing's is 90, +y). The shape stays the
                                   # learned one (a new start and goal alone stretch each axis instead);
                                   # a start or goal given as well is in the base frame
    start = [q1, ..., q7]          # optional new start (the model's space)
    duration = 5.0                 # optional new duration (s, 0.1..3600: validation.MAX_DURATION)

    [[cases]]                      # one or more closed-loop runs
    name = "reproduction"          # str, required, [a-z0-9_-]+, unique
    trajectory = "reproduction"    # "reproduction" | "retarget-<name>" | "env-default" (the env's own reference)
    env = "BaxterPour-v0"          # a registered environment [the task's]
    controller = "rbfnn"           # "rbfnn" | "no-nn" | "computed-torque" ["rbfnn"]
    payload = 0.94                 # kg, 0..10: envs.base.MAX_PAYLOAD_MASS [the environment's default]
    duration = 20.0                # s, 0.1..3600 [the trajectory's duration + the task's settle time;
                                   # env-default: 20]
    env_options = { cup_pos = [0.779, 0.019, -0.22] }   # reset options [none]; BaxterDraw-v0:
                                   # target_start = [x, y] (m) and target_heading_deg (deg) place the
                                   # target curve on the paper (envs.tasks.draw.DrawTask)
    [cases.expect]                 # checks (all optional)
    poured_min = 0.9               # poured share >= (pour)
    within_band = true             # every |e| <= delta_inf after the first 4 s (the paper's claim;
                                   # needs a case longer than 4 s)
    ink_error_below_demos = true   # ink trace closer to the sinusoid than the demos on average (draw;
                                   # the ink against the case's target curve, each demo against the
                                   # default curve it was drawn for)
    smoother_than_demos = true     # lower mean squared jerk of the drawn path than the demos (draw)

    [sweep]                        # optional: the grid of ``baxter-lfd sweep`` (``run`` ignores it)
    grid = { "seed" = [0, 1], "cases.*.payload" = [0.0, 0.94] }
                                   # override key (quoted: it has dots) -> a non-empty list of values;
                                   # a vector value is a list in the list ("retarget.0.goal_cup" =
                                   # [[0.7, 0.1, -0.22], [0.8, 0.2, -0.22]]); every value must make a
                                   # valid scenario on its own; the sweep runs every combination.
                                   # Linked keys: "KEY1+KEY2" is one grid axis whose every value
                                   # sets all its keys at once, e.g. the retargeted cup and the
                                   # tracking case's cup ("retarget.0.goal_cup+cases.0.env_options.
                                   # cup_pos" = [[0.755, 0.135, -0.22], ...]); a key may be in one
                                   # axis only

Overrides (``baxter-lfd run --set KEY=VALUE``): a dotted key (``capture.n_demos``,
``cases.0.duration``, ``cases.*.duration`` for every case) and a TOML value (``3``, ``2.5``,
``"lwr"``, ``[0.7, 0.3, -0.22]``), applied before validation.
"""

from __future__ import annotations

import copy
import importlib.resources
import json
import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from dmp_pipeline.errors import InvalidInputError
from dmp_pipeline.models import DEFAULT_BIC_PATIENCE, DEFAULT_MAX_COMPONENTS
from dmp_pipeline.validation import MAX_DURATION, is_int, is_number

from .stages import MIN_DURATION

TASKS = ("pour", "draw", "circle")
SOURCES = ("simulated", "csv", "lasa")
METHODS = ("gmm", "lwr")
CONTROLLERS = ("rbfnn", "no-nn", "computed-torque")
#: Default environment of each task.
TASK_ENVS = {"pour": "BaxterPour-v0", "draw": "BaxterDraw-v0", "circle": "BaxterTrack-v0"}
#: The tracking checks look at errors after this transient (s): the circle's first period.
TRANSIENT = 4.0
#: Duration of an "env-default" case when none is given (s): five circle periods.
ENV_DEFAULT_DURATION = 20.0
_NAME = re.compile(r"^[a-z0-9][a-z0-9_-]*$")

_TOP = ("name", "description", "task", "seed", "capture", "fit", "retarget", "cases", "sweep")
_SWEEP = ("grid",)
_CAPTURE = ("source", "n_demos", "files", "arm", "shape", "sensor_noise")
_FIT = ("method", "max_components", "bic_patience", "n_components", "n_init", "n_basis", "smoothing")
_RETARGET = ("name", "goal", "goal_xyz", "goal_cup", "goal_cup_method", "move_to", "heading_deg", "start",
             "duration")
_CASE = ("name", "trajectory", "env", "controller", "payload", "duration", "actuation", "gains", "env_options",
         "expect")
_EXPECT = ("poured_min", "within_band", "ink_error_below_demos", "smoother_than_demos")


class ScenarioError(InvalidInputError):
    """An invalid scenario file; the message names the file and the key."""


def _type_name(value: object) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string", list: "a list",
            dict: "a table"}.get(type(value), type(value).__name__)


class _Checker:
    """Validation helpers that name the offending key."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, key: str, message: str) -> None:
        raise ScenarioError(f"{self.source}: {key}: {message}")

    def table(self, key: str, value: object, allowed: Sequence[str]) -> dict:
        if not isinstance(value, Mapping):
            self.fail(key, f"must be a table, got {_type_name(value)}")
        unknown = [k for k in value if k not in allowed]
        if unknown:
            where = f"{key}." if key else ""
            raise ScenarioError(f"{self.source}: {where}{unknown[0]}: unknown key (allowed: {', '.join(allowed)})")
        return dict(value)

    def string(self, key: str, value: object, choices: Sequence[str] | None = None,
               pattern: re.Pattern | None = None) -> str:
        if not isinstance(value, str):
            self.fail(key, f"must be a string, got {_type_name(value)}")
        if choices is not None and value not in choices:
            self.fail(key, f"must be one of {', '.join(choices)}, got {value!r}")
        if pattern is not None and not pattern.match(value):
            self.fail(key, f"must be lower-case letters, digits, '-' or '_', got {value!r}")
        return value

    def integer(self, key: str, value: object, low: int, high: int) -> int:
        if not is_int(value):
            self.fail(key, f"must be an integer, got {_type_name(value)}")
        if not low <= value <= high:
            self.fail(key, f"must be in [{low}, {high}], got {value}")
        return value

    def number(self, key: str, value: object, low: float = -math.inf, high: float = math.inf,
               low_open: bool = False) -> float:
        if not is_number(value):
            self.fail(key, f"must be a number, got {_type_name(value)}")
        value = float(value)
        if not math.isfinite(value) or value < low or value > high or (low_open and value == low):
            bound = f"in ({low:g}, {high:g}]" if low_open else f"in [{low:g}, {high:g}]"
            self.fail(key, f"must be {bound}, got {value:g}")
        return value

    def boolean(self, key: str, value: object) -> bool:
        if not isinstance(value, bool):
            self.fail(key, f"must be true or false, got {_type_name(value)}")
        return value

    def vector(self, key: str, value: object, size: int) -> list[float]:
        if not isinstance(value, list) or len(value) != size:
            got = f"{len(value)} values" if isinstance(value, list) else _type_name(value)
            self.fail(key, f"must be a list of {size} numbers, got {got}")
        return [self.number(f"{key}[{i}]", v) for i, v in enumerate(value)]


def _capture(check: _Checker, raw: object, base: Path | None, task: str) -> dict[str, Any]:
    table = check.table("capture", raw, _CAPTURE)
    out: dict[str, Any] = {"source": check.string("capture.source", table.get("source", "simulated"), SOURCES)}
    for key, source in (("files", "csv"), ("arm", "csv"), ("shape", "lasa")):
        if key in table and out["source"] != source:
            check.fail(f"capture.{key}", f"applies to source = \"{source}\" only")
    if "n_demos" in table and out["source"] == "csv":
        check.fail("capture.n_demos", "does not apply to source = \"csv\" (one demonstration per file)")
    default_n = None if out["source"] == "lasa" else 5             # LASA: all of the shape's demos
    out["n_demos"] = (check.integer("capture.n_demos", table["n_demos"], 1, 50) if "n_demos" in table
                      else default_n)
    out["arm"] = check.string("capture.arm", table.get("arm", "left"), ("left", "right"))
    if "sensor_noise" in table:
        if out["source"] != "simulated":
            check.fail("capture.sensor_noise", "applies to source = \"simulated\" only")
        from .stages import MAX_ENCODER_NOISE, MAX_POSITION_NOISE

        high = MAX_ENCODER_NOISE if task == "pour" else MAX_POSITION_NOISE          # rad | m
        out["sensor_noise"] = check.number("capture.sensor_noise", table["sensor_noise"], 0.0, high)
    out["shape"] = check.string("capture.shape", table.get("shape", "Sine"))
    files = table.get("files", [])
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        check.fail("capture.files", "must be a list of file names")
    if out["source"] == "csv" and not files:
        check.fail("capture.files", "source 'csv' needs at least one file")
    out["files"] = [str((base / f) if base is not None and not Path(f).is_absolute() else Path(f)) for f in files]
    if out["source"] == "csv":
        for i, name in enumerate(out["files"]):
            if not Path(name).is_file():
                check.fail(f"capture.files[{i}]", f"no such file {name}")
    if out["source"] == "lasa":
        if task != "draw":
            check.fail("capture.source", "LASA handwriting gives drawing demonstrations: use task = \"draw\"")
        from dmp_pipeline.demos import lasa_shape_names

        try:
            shapes = sorted(lasa_shape_names())
        except InvalidInputError as exc:
            check.fail("capture.source", str(exc))
        if out["shape"] not in shapes:
            check.fail("capture.shape", f"unknown LASA shape {out['shape']!r} (known: {', '.join(shapes)})")
        if out["n_demos"] is not None:
            from dmp_pipeline.demos import DemoSet

            available = DemoSet.from_lasa(out["shape"]).n_demos
            if out["n_demos"] > available:
                check.fail("capture.n_demos", f"the LASA shape {out['shape']!r} has {available} demonstrations, "
                                              f"got {out['n_demos']}")
    return out


def _fit(check: _Checker, raw: object) -> dict[str, Any]:
    table = check.table("fit", raw, _FIT)
    return {"method": check.string("fit.method", table.get("method", "gmm"), METHODS),
            "max_components": check.integer("fit.max_components",
                                            table.get("max_components", DEFAULT_MAX_COMPONENTS), 1, 50),
            "bic_patience": check.integer("fit.bic_patience", table.get("bic_patience", DEFAULT_BIC_PATIENCE),
                                          0, 50),
            "n_components": check.integer("fit.n_components", table.get("n_components", 0), 0, 50),
            "n_init": check.integer("fit.n_init", table.get("n_init", 1), 1, 20),
            "n_basis": check.integer("fit.n_basis", table.get("n_basis", 50), 2, 500),
            "smoothing": _smoothing(check, table.get("smoothing"))}


def _smoothing(check: _Checker, value: object) -> int | str | None:
    """``fit.smoothing``: None (the demonstrations' own estimator), ``"auto"``, ``"spline"`` or an
    odd window (``stages.parse_smoothing`` checks it; errors name the key)."""
    if value is None:
        return None
    from .stages import parse_smoothing

    try:
        window = parse_smoothing(value)
    except InvalidInputError as exc:
        check.fail("fit.smoothing", str(exc))
    return "spline" if window is None else window


def _retarget(check: _Checker, index: int, raw: object, task: str, n_model: int) -> dict[str, Any]:
    key = f"retarget[{index}]"
    table = check.table(key, raw, _RETARGET)
    if "name" not in table:
        check.fail(f"{key}.name", "is required")
    out: dict[str, Any] = {"name": check.string(f"{key}.name", table["name"], pattern=_NAME)}
    goals = [g for g in ("goal", "goal_xyz", "goal_cup") if g in table]
    if len(goals) > 1:
        check.fail(key, f"give one of goal, goal_xyz, goal_cup, not {' and '.join(goals)}")
    if "goal" in table:
        out["goal"] = check.vector(f"{key}.goal", table["goal"], n_model)
    if "goal_xyz" in table:
        out["goal_xyz"] = check.vector(f"{key}.goal_xyz", table["goal_xyz"], 3)
    if "goal_cup" in table:
        if task != "pour":
            check.fail(f"{key}.goal_cup", "is only for the pour task")
        out["goal_cup"] = check.vector(f"{key}.goal_cup", table["goal_cup"], 3)
        from envs.base import OptionError
        from envs.tasks.pour import validate_cup_pos

        try:
            validate_cup_pos(out["goal_cup"])
        except OptionError as exc:
            reason = str(exc).replace("option 'cup_pos': ", "").replace("option 'cup_pos' ", "")
            check.fail(f"{key}.goal_cup", reason)
    if "goal_cup_method" in table:
        if "goal_cup" not in table:
            check.fail(f"{key}.goal_cup_method", "needs goal_cup")
        from envs.tasks.pour import GOAL_CUP_METHODS

        out["goal_cup_method"] = check.string(f"{key}.goal_cup_method", table["goal_cup_method"],
                                              list(GOAL_CUP_METHODS))
    _placement(check, key, table, out, n_model)
    if "start" in table:
        out["start"] = check.vector(f"{key}.start", table["start"], n_model)
    if n_model == 7:                                           # joint angles: within the joint limits
        from .stages import StageError, check_joint_limits

        for name in ("goal", "start"):
            if name in out:
                try:
                    check_joint_limits(name, out[name])
                except StageError as exc:
                    check.fail(f"{key}.{name}", str(exc).removeprefix(f"{name}: "))
    if "duration" in table:
        out["duration"] = check.number(f"{key}.duration", table["duration"], MIN_DURATION, MAX_DURATION)
    return out


def _placement(check: _Checker, key: str, table: Mapping[str, Any], out: dict[str, Any], n_model: int) -> None:
    """A retarget's ``move_to`` ([x, y] m) and ``heading_deg`` (deg in [-360, 360]) into ``out``:
    task-space (x, y, z) models only."""
    from .stages import MAX_HEADING_DEG

    for name in ("move_to", "heading_deg"):
        if name in table and n_model != 3:
            check.fail(f"{key}.{name}", "places a task-space drawing motion (task draw, source simulated or lasa)")
    if "move_to" in table:
        out["move_to"] = check.vector(f"{key}.move_to", table["move_to"], 2)
    if "heading_deg" in table:
        out["heading_deg"] = check.number(f"{key}.heading_deg", table["heading_deg"], -MAX_HEADING_DEG,
                                          MAX_HEADING_DEG)


def _case(check: _Checker, index: int, raw: object, task: str, trajectories: Sequence[str],
          source: str | None) -> dict[str, Any]:
    key = f"cases[{index}]"
    table = check.table(key, raw, _CASE)
    if "name" not in table:
        check.fail(f"{key}.name", "is required")
    out: dict[str, Any] = {"name": check.string(f"{key}.name", table["name"], pattern=_NAME)}
    default_trajectory = "env-default" if task == "circle" else "reproduction"
    out["trajectory"] = check.string(f"{key}.trajectory", table.get("trajectory", default_trajectory),
                                     ["env-default", *trajectories])
    from envs import ENVIRONMENTS

    out["env"] = check.string(f"{key}.env", table.get("env", TASK_ENVS[task]), tuple(ENVIRONMENTS))
    if task == "circle" and out["env"] != TASK_ENVS["circle"]:
        check.fail(f"{key}.env", f"the circle task runs on {TASK_ENVS['circle']}, got {out['env']!r}")
    if out["env"] not in (TASK_ENVS[task], TASK_ENVS["circle"]):
        check.fail(f"{key}.env", f"the {task} task runs on {TASK_ENVS[task]} (or {TASK_ENVS['circle']} for "
                                 f"tracking alone), got {out['env']!r}")
    out["controller"] = check.string(f"{key}.controller", table.get("controller", "rbfnn"), CONTROLLERS)
    if "payload" in table:
        from envs import base as env_base  # its one payload bound, MAX_PAYLOAD_MASS

        out["payload"] = check.number(f"{key}.payload", table["payload"], 0.0, env_base.MAX_PAYLOAD_MASS)
    if "duration" in table:
        out["duration"] = check.number(f"{key}.duration", table["duration"], MIN_DURATION, MAX_DURATION)
    if "actuation" in table:
        out["actuation"] = _actuation(check, f"{key}.actuation", table["actuation"])
    if "gains" in table:
        from envs.robot.controllers import GAIN_CHOICES

        out["gains"] = check.string(f"{key}.gains", table["gains"], GAIN_CHOICES)
    options = check.table(f"{key}.env_options", table.get("env_options", {}), _any_keys(table.get("env_options")))
    for name in ("reference", "payload_mass"):
        if name in options:
            use = "trajectory" if name == "reference" else "payload"
            check.fail(f"{key}.env_options.{name}", f"set by the case's {use!r} key, not an env option")
    out["env_options"] = options
    expect = check.table(f"{key}.expect", table.get("expect", {}), _EXPECT)
    checks: dict[str, Any] = {}
    if "poured_min" in expect:
        checks["poured_min"] = check.number(f"{key}.expect.poured_min", expect["poured_min"], 0.0, 1.0)
    for name in ("within_band", "ink_error_below_demos", "smoother_than_demos"):
        if name in expect:
            checks[name] = check.boolean(f"{key}.expect.{name}", expect[name])
    needs = {"poured_min": ("BaxterPour-v0", None), "ink_error_below_demos": ("BaxterDraw-v0", "draw"),
             "smoother_than_demos": ("BaxterDraw-v0", "draw")}
    for name, (env, needed_task) in needs.items():
        if name not in checks:
            continue
        if out["env"] != env:
            check.fail(f"{key}.expect.{name}", f"is measured in {env}, not {out['env']}")
        if needed_task is not None and (task != needed_task or source == "csv"):
            check.fail(f"{key}.expect.{name}", "compares with task-space drawing demonstrations "
                                               "(task draw, source simulated or lasa)")
    if "within_band" in checks and out.get("duration", math.inf) <= TRANSIENT:
        check.fail(f"{key}.expect.within_band", f"is measured after the first {TRANSIENT:g} s; the case's "
                                                f"duration is {out['duration']:g} s")
    out["expect"] = checks
    return out


def _actuation(check: _Checker, key: str, value: object) -> str | dict[str, Any]:
    """A case's ``actuation``: a preset name, or a table of parameters (``preset`` plus overrides)."""
    from envs.robot.actuation import PRESETS, ActuationError, resolve_actuation

    if isinstance(value, str):
        return check.string(key, value, tuple(PRESETS))
    table = check.table(key, value, _any_keys(value))
    try:
        resolve_actuation(table)
    except ActuationError as exc:
        check.fail(key, str(exc).removeprefix("actuation "))
    return dict(table)


def _any_keys(value: object) -> tuple[str, ...]:
    return tuple(value) if isinstance(value, Mapping) else ()


def validate_scenario(raw: Mapping[str, Any], source: str = "<scenario>",
                      base: Path | None = None) -> dict[str, Any]:
    """The validated scenario with every default filled in (a new dict).

    ``source`` names the file in messages; ``base`` is the directory relative file names
    (``capture.files``) are resolved against. Raises :class:`ScenarioError`.
    """
    check = _Checker(source)
    table = check.table("", raw, _TOP)
    for required in ("name", "task"):
        if required not in table:
            check.fail(required, "is required")
    task = check.string("task", table["task"], TASKS)
    out: dict[str, Any] = {"name": check.string("name", table["name"], pattern=_NAME),
                           "description": check.string("description", table.get("description", "")),
                           "task": task,
                           "seed": check.integer("seed", table.get("seed", 0), 0, 2 ** 32 - 1)}
    if task == "circle":
        for section in ("capture", "fit", "retarget"):
            if section in table:
                check.fail(section, "the circle task tracks the environment's own reference: "
                                    "no capture, fit or retarget")
        out["capture"], out["fit"], out["retarget"] = None, None, []
    else:
        out["capture"] = _capture(check, table.get("capture", {}), base, task)
        out["fit"] = _fit(check, table.get("fit", {}))
        retargets = table.get("retarget", [])
        if not isinstance(retargets, list):
            check.fail("retarget", "must be an array of tables ([[retarget]])")
        n_model = 3 if task == "draw" and out["capture"]["source"] != "csv" else 7   # task space or joints
        out["retarget"] = [_retarget(check, i, r, task, n_model) for i, r in enumerate(retargets)]
        names = [r["name"] for r in out["retarget"]]
        if len(set(names)) != len(names):
            check.fail("retarget", f"names must be unique, got {names}")
    cases = table.get("cases", [])
    if not isinstance(cases, list) or not cases:
        check.fail("cases", "needs at least one [[cases]] table")
    trajectories = (["reproduction", *(f"retarget-{r['name']}" for r in out["retarget"])] if task != "circle"
                    else [])
    source = out["capture"]["source"] if out["capture"] else None
    out["cases"] = [_case(check, i, c, task, trajectories, source) for i, c in enumerate(cases)]
    names = [c["name"] for c in out["cases"]]
    if len(set(names)) != len(names):
        check.fail("cases", f"names must be unique, got {names}")
    if "sweep" in table:
        out["sweep"] = _sweep(check, table["sweep"], {k: v for k, v in table.items() if k != "sweep"}, base)
    return out


def _sweep(check: _Checker, raw: object, scenario: Mapping[str, Any], base: Path | None) -> dict[str, Any]:
    """The ``[sweep]`` table: ``grid`` maps override keys to non-empty lists of values. Each value
    is applied alone to the rest of the scenario (``scenario``, without ``[sweep]``) and the result
    validated, so a key that is not an override key or a value out of range fails here, naming
    ``sweep.grid.<key>``."""
    table = check.table("sweep", raw, _SWEEP)
    grid = check.table("sweep.grid", table.get("grid", {}), _any_keys(table.get("grid")))
    try:
        check_grid_axes(grid)
    except InvalidInputError as exc:
        check.fail("sweep.grid", str(exc))
    for key, values in grid.items():
        where = f"sweep.grid.{key}"
        if not isinstance(values, list) or not values:
            check.fail(where, f"must be a non-empty list of values, got {_type_name(values)} (quote a dotted "
                              f"key: \"{key}\" = [...])")
        for value in values:
            try:
                validate_scenario(apply_overrides(scenario, grid_sets(key, value)), check.source, base)
            except ScenarioError as exc:
                detail = str(exc).removeprefix(f"{check.source}: ")
                check.fail(where, f"value {toml_value(value)}: {detail}")
    return {"grid": grid}


def linked_keys(axis: str) -> list[str]:
    """The override keys of one sweep grid axis: ``"KEY1+KEY2"`` -> ``["KEY1", "KEY2"]`` (a plain
    key -> ``[KEY]``). Raises :class:`InvalidInputError` for an empty or repeated key."""
    keys = [key.strip() for key in axis.split("+")]
    if not all(keys):
        raise InvalidInputError(f"grid key {axis!r}: an empty key in a linked key (KEY1+KEY2)")
    if len(set(keys)) != len(keys):
        raise InvalidInputError(f"grid key {axis!r}: a key is linked to itself")
    return keys


def grid_sets(axis: str, value: Any) -> list[str]:
    """The ``--set`` texts that give ``value`` to every key of the grid axis ``axis``."""
    text = toml_value(value)
    return [f"{key}={text}" for key in linked_keys(axis)]


def check_grid_axes(axes: Sequence[str]) -> None:
    """Every override key is in one grid axis at most (``seed`` and ``seed+fit.n_init`` clash).
    Raises :class:`InvalidInputError`."""
    owner: dict[str, str] = {}
    for axis in axes:
        for key in linked_keys(axis):
            if key in owner:
                raise InvalidInputError(f"grid key {key!r} is in two grid axes ({owner[key]!r} and {axis!r}); "
                                        f"give it in one")
            owner[key] = axis


def toml_value(value: Any) -> str:
    """``value`` (a number, boolean, string, list or table) as TOML text: what ``--set KEY=<text>``
    reads back as ``value``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value) if math.isfinite(value) else ("nan" if math.isnan(value) else
                                                         ("inf" if value > 0 else "-inf"))
    if isinstance(value, str):
        return json.dumps(value)                        # a TOML basic string
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {toml_value(v)}" for k, v in value.items()) + "}"
    raise ScenarioError(f"cannot write {_type_name(value)} {value!r} as a scenario value")


def _parse_override(text: str) -> tuple[list[str], Any]:
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ScenarioError(f"--set {text!r}: expected KEY=VALUE, e.g. capture.n_demos=3")
    try:
        parsed = tomllib.loads(f"v = {value.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value.strip()                          # a bare word: a string
    return key.split("."), parsed


def _assign(node: Any, path: list[str], value: Any, text: str) -> None:
    head, rest = path[0], path[1:]
    if isinstance(node, list):
        if head == "*":
            targets = range(len(node))
        elif head.isdigit() and int(head) < len(node):
            targets = [int(head)]
        else:
            raise ScenarioError(f"--set {text!r}: no list entry {head!r} (have 0..{len(node) - 1} or *)")
        for index in targets:
            if rest:
                _assign(node[index], rest, value, text)
            else:
                node[index] = value
        return
    if not isinstance(node, dict):
        raise ScenarioError(f"--set {text!r}: {head!r} is not inside a table")
    if rest:
        node.setdefault(head, {})
        _assign(node[head], rest, value, text)
    else:
        node[head] = value


def apply_overrides(raw: Mapping[str, Any], overrides: Sequence[str]) -> dict[str, Any]:
    """A deep copy of the raw scenario with ``KEY=VALUE`` overrides applied (see the module docstring)."""
    out = copy.deepcopy(dict(raw))
    for text in overrides:
        path, value = _parse_override(text)
        if path == ["capture", "files"] and isinstance(value, list):    # names typed here: relative to cwd
            value = [str(Path(v).resolve()) if isinstance(v, str) else v for v in value]
        _assign(out, path, value, text)
    return out


def load_scenario(path: str | Path, overrides: Sequence[str] = ()) -> dict[str, Any]:
    """Read, override and validate a scenario file. Raises :class:`ScenarioError`."""
    path = Path(path)
    return validate_overridden(read_scenario(path), overrides, path)


def read_scenario(path: Path) -> dict[str, Any]:
    """The raw TOML table of a scenario file (not validated). Raises :class:`ScenarioError`."""
    if not path.is_file():
        raise ScenarioError(f"{path}: no such scenario file")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path}: cannot read ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML ({exc})") from None


def validate_overridden(raw: Mapping[str, Any], overrides: Sequence[str], path: Path) -> dict[str, Any]:
    """:func:`validate_scenario` of ``raw`` (read from ``path``) with ``overrides`` (``--set``
    texts) applied; an error a ``--set`` caused names it."""
    try:
        return validate_scenario(apply_overrides(raw, overrides), str(path), path.parent)
    except ScenarioError as exc:
        culprit = _override_culprit(str(exc), overrides)
        if culprit is None:
            raise
        raise ScenarioError(f"{exc} (from --set {culprit})") from None


def _override_culprit(message: str, overrides: Sequence[str]) -> str | None:
    """The ``--set`` argument whose key the message names, if any."""
    for text in overrides:
        parts = text.partition("=")[0].strip().split(".")
        pattern = re.escape(parts[0]) + "".join(
            r"\[\d+\]" if p == "*" else rf"\[{p}\]" if p.isdigit() else rf"\.{re.escape(p)}" for p in parts[1:])
        if re.search(rf": {pattern}(?=[:.\[])", message):
            return text
    return None


def scenario_dir() -> Path:
    """The directory of the bundled scenarios: the ``scenarios`` package (the repository's top-level
    ``scenarios/``, shipped in the wheel as package data), for editable and wheel installs alike."""
    try:
        return Path(str(importlib.resources.files("scenarios")))
    except ModuleNotFoundError:     # an editable install made before scenarios/ became a package
        return Path(__file__).resolve().parent.parent / "scenarios"


def find_scenario(name_or_path: str | None) -> Path:
    """A scenario path: an existing file, or a bundled scenario's name (``pour``, ``pour.toml``);
    None gives the default scenario (pouring)."""
    if name_or_path is None:
        return scenario_dir() / "pour.toml"
    path = Path(name_or_path)
    if path.is_file():
        return path.resolve()
    if path.is_dir():
        raise ScenarioError(f"{name_or_path}: is a directory, expected a scenario .toml file")
    bundled = scenario_dir() / (path.name if path.suffix == ".toml" else f"{path.name}.toml")
    if path.parent == Path(".") and bundled.is_file():
        return bundled
    available = ", ".join(sorted(p.stem for p in scenario_dir().glob("*.toml")))
    raise ScenarioError(f"{name_or_path}: no such scenario file (bundled scenarios: {available})")

"""``baxter-lfd sweep``: one scenario over a grid of overrides, the cases run in parallel on Ray.

A sweep is the Cartesian product of a grid ``{override key: [values]}`` (``--grid`` on the
command line and/or the scenario's ``[sweep]`` table, :mod:`cli.scenario`). Each combination
is one case: ``baxter-lfd run SCENARIO --set KEY=VALUE ...`` with those overrides (after the
sweep's own ``--set``), run in-process by :func:`cli.run.run_scenario` into
``SWEEP_DIR/runs/case-NNN/``. Every case is validated before any starts, so a bad key or value
is one input error. The results, one row per case, go to ``SWEEP_DIR/sweep.json`` (the rows,
the grid, versions, seeds) and ``SWEEP_DIR/sweep.csv`` (flat columns), written atomically after
every finished case, so an interrupted sweep keeps the finished rows.

Grid syntax on the command line: ``KEY=V1,V2,...`` where each value is a TOML value (``3``,
``0.94``, ``true``, ``"lwr"``, a vector ``[0.7, 0.1, -0.22]``, a table ``{cup_pos = [...]}``);
bare words are strings (``controller=rbfnn,no-nn``). Linked keys ``KEY1+KEY2=V1,V2,...`` make
one grid axis whose every value sets all its keys at once (the same syntax as a key of the
``[sweep]`` grid), e.g. a cup for both the retarget and the tracking case:
``'retarget.0.goal_cup+cases.0.env_options.cup_pos=[0.755,0.135,-0.22],[0.875,0.255,-0.22]'``; each
key is an override key as for ``--set``. An axis given by ``--grid`` replaces every axis of the
scenario's ``[sweep]`` grid that shares a key with it; a key may be in one axis only.

Parallelism: a Ray task per case (``num_cpus=1``) on a local Ray started here (``workers``
CPUs; default: all cores) or on an existing cluster (``address``; the nodes need baxter-lfd
installed). ``workers=0`` runs the same cases serially in this process, without Ray.

Determinism: a case's seed is the scenario's ``seed`` (or its override), never the schedule,
so the rows' metrics are the same serially and on Ray; only ``run_dir`` and ``seconds`` differ.

Python entry point::

    from cli.sweep import run_sweep
    rows = run_sweep("circle_payload", {"seed": [0, 1], "cases.*.payload": [0.0, 0.94]},
                     sets=["cases.*.duration=5"], workers=2)
    rows[0]["status"], rows[0]["metrics"]["rbfnn.max_error"]
"""

from __future__ import annotations

import contextlib
import csv
import datetime as dt
import io
import itertools
import json
import logging
import os
import platform
import sys
import time
import tomllib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dmp_pipeline.errors import InvalidInputError

from . import artifacts
from .progress import Reporter, Silent
from .scenario import (
    ScenarioError,
    check_grid_axes,
    find_scenario,
    grid_sets,
    linked_keys,
    read_scenario,
    toml_value,
    validate_overridden,
)

SWEEP_FORMAT = "baxter-lfd/sweep"
SWEEP_JSON = "sweep.json"
SWEEP_CSV = "sweep.csv"
RUNS = "runs"
#: Row statuses: the run passed its checks, finished but failed a check (or became unstable),
#: or raised an error (its one-line message is in the row).
OK, CHECK_FAILED, ERROR = "ok", "check failed", "error"
#: Seconds between looks for finished Ray tasks (and for a Ctrl-C).
POLL = 0.2
RAY_EXTRA = "pip install 'baxter-lfd[sweep]'"


@dataclass
class Case:
    """One combination of the grid: its overrides (key -> value), the ``--set`` texts that make it
    (the sweep's own first) and the validated scenario."""

    index: int
    overrides: dict[str, Any]
    sets: list[str]
    config: dict[str, Any]


@dataclass
class Plan:
    """A validated sweep: the scenario file, the sweep's own ``--set``, the grid and every case."""

    scenario_file: Path
    name: str
    sets: list[str]
    grid: dict[str, list[Any]]
    cases: list[Case] = field(default_factory=list)


# ----------------------------------------------------------------------------- the grid
def parse_grid_option(text: str) -> tuple[str, list[Any]]:
    """``"KEY=V1,V2"`` -> ``(KEY, [V1, V2])``: TOML values separated by commas (vectors in
    brackets), or bare words (strings); ``KEY`` may be linked keys ``KEY1+KEY2`` (one axis, see
    the module docstring). Raises :class:`InvalidInputError`."""
    key, sep, values = text.partition("=")
    key, values = key.strip(), values.strip()
    if not sep or not key or not values:
        raise InvalidInputError(f"--grid {text!r}: expected KEY=V1,V2,..., e.g. seed=0,1 or "
                                f"retarget.0.goal_cup=[0.7,0.1,-0.22],[0.8,0.2,-0.22]")
    try:
        key = "+".join(linked_keys(key))
    except InvalidInputError as exc:
        raise InvalidInputError(f"--{exc}") from None
    try:
        parsed = tomllib.loads(f"v = [{values}]")["v"]
    except tomllib.TOMLDecodeError:
        parsed = [word.strip() for word in values.split(",")]   # bare words: strings
        if any(not word or any(c in word for c in "[]{}\"'") for word in parsed):
            raise InvalidInputError(f"--grid {key}: cannot read the values {values!r} (comma-separated TOML "
                                    f"values, e.g. 0.0,0.94 or [0.7,0.1,-0.22],[0.8,0.2,-0.22])") from None
    if not parsed:
        raise InvalidInputError(f"--grid {key}: no values")
    return key, parsed


def merge_grids(file_grid: Mapping[str, Sequence[Any]], options: Sequence[str]) -> dict[str, list[Any]]:
    """The scenario's ``[sweep]`` grid with the ``--grid`` options applied (an axis given again, or
    sharing a key with a file axis, replaces the file's axis; a key given twice on the command line
    is an error)."""
    given: dict[str, list[Any]] = {}
    for text in options:
        key, values = parse_grid_option(text)
        if key in given:
            raise InvalidInputError(f"--grid {key} is given twice")
        given[key] = values
    check_grid_axes(list(given))
    return replace_axes({key: list(values) for key, values in file_grid.items()}, given)


def replace_axes(grid: Mapping[str, list[Any]], given: Mapping[str, list[Any]]) -> dict[str, list[Any]]:
    """``grid`` without the axes that share a key with an axis of ``given``, then ``given``."""
    keys = {key for axis in given for key in linked_keys(axis)}
    kept = {axis: values for axis, values in grid.items() if not keys.intersection(linked_keys(axis))}
    return {**kept, **given}


def expand_grid(grid: Mapping[str, Sequence[Any]]) -> list[dict[str, Any]]:
    """Every combination of the grid's values (the last key varies fastest); ``[{}]`` for an
    empty grid (one case: the scenario itself)."""
    keys = list(grid)
    return [dict(zip(keys, values, strict=True)) for values in itertools.product(*(grid[k] for k in keys))]


def _describe(overrides: Mapping[str, Any]) -> str:
    return " ".join(f"{key}={toml_value(value)}" for key, value in overrides.items()) or "(the scenario)"


def plan_sweep(scenario: str | os.PathLike | None, grid: Mapping[str, Sequence[Any]] | Sequence[str] = (),
               sets: Sequence[str] = ()) -> Plan:
    """Validate the sweep: the scenario (with ``sets``), its ``[sweep]`` grid merged with ``grid``
    (a mapping key -> values, or ``--grid`` texts) and every case's scenario. Raises
    :class:`InvalidInputError` (one line naming the case and the key) before anything runs."""
    path = find_scenario(None if scenario is None else str(scenario))
    raw = read_scenario(path)
    base = validate_overridden(raw, sets, path)              # also validates the [sweep] grid, once
    cases_raw = {key: value for key, value in raw.items() if key != "sweep"}
    file_grid = base.get("sweep", {}).get("grid", {})
    if isinstance(grid, Mapping):
        given = {k: _values(k, v) for k, v in grid.items()}
        check_grid_axes(list(given))
        merged = replace_axes({k: list(v) for k, v in file_grid.items()}, given)
    else:
        merged = merge_grids(file_grid, grid)
    plan = Plan(scenario_file=path, name=base["name"], sets=list(sets), grid=merged)
    for index, overrides in enumerate(expand_grid(merged)):
        case_sets = [*sets, *(text for axis, value in overrides.items() for text in grid_sets(axis, value))]
        try:
            config = validate_overridden(cases_raw, case_sets, path)
        except ScenarioError as exc:
            message = str(exc).replace("(from --set ", "(from ")
            raise ScenarioError(f"sweep case {index} ({_describe(overrides)}): {message}") from None
        plan.cases.append(Case(index, overrides, case_sets, config))
    return plan


def _values(key: str, values: Any) -> list[Any]:
    if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) or not values:
        raise InvalidInputError(f"grid {key}: must be a non-empty list of values, got {values!r}")
    return list(values)


# ----------------------------------------------------------------------------- one case
def run_case(config: Mapping[str, Any], run_dir: str, scenario_file: str) -> dict[str, Any]:
    """Run one case in this process (a Ray task calls this): ``{"status", "error", "reason",
    "metrics", "seconds"}``. An error becomes the row's one-line message (the sweep goes on) and,
    for a cup the pour's retarget refused, ``reason`` (:func:`error_reason`); an interrupt is
    raised."""
    from .main import BUG_MESSAGE, _one_line
    from .run import run_scenario

    start = time.perf_counter()
    try:
        outcome = run_scenario(config, run_dir=run_dir, scenario_file=scenario_file, quiet=True)
    except InvalidInputError as exc:
        return {"status": ERROR, "error": _one_line(str(exc)), "reason": error_reason(exc), "metrics": {},
                "seconds": time.perf_counter() - start}
    except Exception as exc:                        # a bug, or an unstable simulation
        message = BUG_MESSAGE.format(kind=type(exc).__name__, message=_one_line(str(exc)) or "(no message)")
        return {"status": ERROR, "error": message, "reason": None, "metrics": {},
                "seconds": time.perf_counter() - start}
    return {"status": OK if outcome["passed"] else CHECK_FAILED, "error": None, "reason": None,
            "metrics": key_metrics(outcome["metrics"]), "seconds": time.perf_counter() - start}


def error_reason(exc: BaseException) -> str | None:
    """Why the pour's retarget refused a cup, if ``exc`` came from that: the ``reason`` of an
    :class:`envs.tasks.pour.UnreachableCupError` in its chain (``"reach"``, ``"joint limit"``,
    ``"orientation"``; the stages re-raise it as a message-only input error), else None."""
    seen: set[int] = set()
    current: BaseException | None = exc
    while current is not None and id(current) not in seen:
        seen.add(id(current))
        if type(current).__name__ == "UnreachableCupError" and isinstance(getattr(current, "reason", None), str):
            return current.reason
        current = current.__cause__ or current.__context__
    return None


def key_metrics(metrics: Mapping[str, Any]) -> dict[str, Any]:
    """The flat numbers of a run's metrics.json that a sweep compares, per tracking case ``C``:
    ``C.max_error`` (rad: the largest joint error after the first 4 s, else over the whole run),
    ``C.rms_error`` (rad, the largest joint's), ``C.envelope_violations`` (steps),
    ``C.clipped_torque_fraction``, ``C.stable``, the task's scalars ``C.<name>`` (e.g.
    ``poured``, ``ink_error``) and each check ``C.check.<name>`` (passed) with
    ``C.check.<name>.value``; plus ``passed``. No timings."""
    out: dict[str, Any] = {"passed": bool(metrics.get("passed"))}
    for name, case in metrics["cases"].items():
        after = [v for v in case["max_abs_error_after_transient"] if v is not None]
        whole = [v for v in case["max_abs_error"] if v is not None]
        rms = [v for v in case["rms_error"] if v is not None]
        out[f"{name}.max_error"] = max(after or whole) if (after or whole) else None
        out[f"{name}.rms_error"] = max(rms) if rms else None
        out[f"{name}.envelope_violations"] = case["envelope_violations"]
        out[f"{name}.clipped_torque_fraction"] = case["clipped_torque_fraction"]
        out[f"{name}.stable"] = case["stable"]
        for key, value in (case.get("task") or {}).items():
            if isinstance(value, (int, float, str, bool)) or value is None:
                out[f"{name}.{key}"] = value
    for check in metrics["checks"]:
        out[f"{check['case']}.check.{check['check']}"] = check["passed"]
        out[f"{check['case']}.check.{check['check']}.value"] = check["value"]
    return artifacts.to_jsonable(out)


# ----------------------------------------------------------------------------- executors
def run_serial(plan: Plan, sweep_dir: Path) -> Iterator[tuple[int, dict[str, Any]]]:
    """Run the cases one after another in this process: ``(index, result)`` as each finishes."""
    for case in plan.cases:
        yield case.index, run_case(case.config, str(_case_dir(sweep_dir, case)), str(plan.scenario_file))


def _import_ray() -> Any:
    """Ray, or a one-line input error naming the extra to install."""
    try:
        import ray
    except ImportError as exc:
        if isinstance(exc.__cause__ or exc.__context__, KeyboardInterrupt):
            raise KeyboardInterrupt from exc
        raise InvalidInputError(f"sweeps on Ray need Ray: {RAY_EXTRA} (or run serially with --workers 0)") \
            from None
    return ray


#: System config of the local Ray a sweep starts. Ray nices its workers to 15 by default (they
#: are background work to it); a sweep's cases are the user's foreground work, and niced workers
#: lose their CPU to any other process: the 8-case benchmark fell from 1.6-1.7x to 0.96-1.17x
#: against a serial run while another job shared the 2 cores. A cluster (--address) keeps its own.
LOCAL_RAY_CONFIG = {"worker_niceness": 0}


def start_ray(workers: int | None, address: str | None) -> tuple[Any, bool, int]:
    """Connect to Ray: ``(ray, started_here, cpus)``. Without ``address`` a local Ray with
    ``workers`` CPUs (default: all cores), quiet, without dashboard; with one, that cluster. A Ray
    this process already initialised (a notebook) is reused."""
    ray = _import_ray()
    if ray.is_initialized():
        return ray, False, int(ray.cluster_resources().get("CPU", 1))
    quiet = {"include_dashboard": False, "logging_level": logging.WARNING, "log_to_driver": False,
             "configure_logging": True}
    if address is None:
        cpus = workers or os.cpu_count() or 1
        ray.init(num_cpus=cpus, _system_config=LOCAL_RAY_CONFIG, **quiet)
    else:
        try:
            ray.init(address=address, **quiet)
        except (ConnectionError, ValueError, RuntimeError) as exc:
            raise InvalidInputError(f"--address {address}: cannot connect to Ray ({exc})") from None
        cpus = int(ray.cluster_resources().get("CPU", 1))
    return ray, True, cpus


def run_on_ray(plan: Plan, sweep_dir: Path, ray: Any, limit: int) -> Iterator[tuple[int, dict[str, Any]]]:
    """Run each case as a Ray task (one CPU each, at most ``limit`` at a time): ``(index, result)``
    in the order they finish. On an interrupt (or any exit before the end) the pending tasks are
    cancelled."""
    task = ray.remote(num_cpus=1, max_retries=0)(run_case)
    queue = list(plan.cases)
    pending: dict[Any, int] = {}
    try:
        while queue or pending:
            while queue and len(pending) < limit:
                case = queue.pop(0)
                ref = task.remote(case.config, str(_case_dir(sweep_dir, case)), str(plan.scenario_file))
                pending[ref] = case.index
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=POLL)
            for ref in ready:
                index = pending.pop(ref)
                yield index, _ray_result(ray, ref)
    finally:
        for ref in pending:
            try:
                ray.cancel(ref)
            except Exception:                       # noqa: BLE001 - Ray may be gone already (Ctrl-C)
                pass


def _ray_result(ray: Any, ref: Any) -> dict[str, Any]:
    """A finished task's result; a task that died (its worker crashed) is an error row."""
    from .main import _one_line

    try:
        return ray.get(ref)
    except ray.exceptions.RayError as exc:
        return {"status": ERROR, "error": f"Ray task failed: {_one_line(str(exc))[:500]}", "metrics": {},
                "seconds": None}


# ----------------------------------------------------------------------------- results
def _case_dir(sweep_dir: Path, case: Case) -> Path:
    return sweep_dir / RUNS / f"case-{case.index:03d}"


def make_sweep_dir(output: str | os.PathLike | None, name: str, sweeps_dir: str | os.PathLike = "sweeps") -> Path:
    """``output`` (created; refused if it exists and is not empty: a sweep never overwrites
    results) or a new ``sweeps_dir/<name>-<time>`` (like run directories)."""
    from .run import new_run_dir

    if output is None:
        return new_run_dir(sweeps_dir, name).resolve()
    path = Path(output)
    if path.exists() and (not path.is_dir() or any(path.iterdir())):
        what = "is not a directory" if not path.is_dir() else "exists and is not empty"
        raise InvalidInputError(f"sweep directory {path}: {what}; choose a new one (a sweep never overwrites "
                                f"results)")
    path.mkdir(parents=True, exist_ok=True)
    return path.resolve()


def _row(plan: Plan, sweep_dir: Path, index: int, result: Mapping[str, Any]) -> dict[str, Any]:
    case = plan.cases[index]
    return {"case": index, "overrides": case.overrides, "seed": case.config["seed"], "status": result["status"],
            "error": result["error"], "reason": result.get("reason"),
            "run_dir": str(_case_dir(sweep_dir, case).relative_to(sweep_dir)),
            "seconds": result["seconds"], "metrics": result["metrics"]}


def _software() -> dict[str, Any]:
    from .run import package_versions, source_revision

    packages = package_versions()
    try:
        import importlib.metadata

        packages["ray"] = importlib.metadata.version("ray")
    except importlib.metadata.PackageNotFoundError:
        packages["ray"] = None
    return {"python": sys.version.split()[0], "platform": platform.platform(), "packages": packages,
            "source_revision": source_revision()}


def csv_text(rows: Sequence[Mapping[str, Any]], grid_keys: Sequence[str]) -> str:
    """The rows as CSV: ``case``, one column per grid key, ``seed``, ``status``, ``error``,
    ``run_dir``, ``seconds``, then every metric (in order of first appearance). Lists and tables
    are JSON; a missing value is empty."""
    metric_keys = list(dict.fromkeys(key for row in rows for key in row["metrics"]))
    seed = [] if "seed" in grid_keys else ["seed"]
    header = ["case", *grid_keys, *seed, "status", "error", "run_dir", "seconds", *metric_keys]
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(header)
    for row in rows:
        cells = [row["case"], *(row["overrides"].get(k) for k in grid_keys), *(row[k] for k in seed),
                 row["status"], row["error"], row["run_dir"], row["seconds"],
                 *(row["metrics"].get(k) for k in metric_keys)]
        writer.writerow([_cell(cell) for cell in cells])
    return out.getvalue()


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, (list, dict)):
        return json.dumps(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def write_results(sweep_dir: Path, record: Mapping[str, Any]) -> None:
    """``sweep.json`` (the whole record, rows sorted by case) and ``sweep.csv``, each atomically."""
    rows = sorted(record["rows"], key=lambda row: row["case"])
    artifacts.write_json_atomic(sweep_dir / SWEEP_JSON, {**record, "rows": rows})
    artifacts.write_text_atomic(sweep_dir / SWEEP_CSV, csv_text(rows, list(record["grid"])))


def load_results(sweep_dir: str | os.PathLike) -> dict[str, Any]:
    """Read a sweep's ``sweep.json`` (checks its format)."""
    path = Path(sweep_dir) / SWEEP_JSON
    data = json.loads(path.read_text(encoding="utf-8"))
    if not isinstance(data, dict) or data.get("format") != SWEEP_FORMAT:
        raise InvalidInputError(f"{path}: not a baxter-lfd sweep file")
    return data


# ----------------------------------------------------------------------------- the sweep
def execute(plan: Plan, sweep_dir: Path, *, workers: int | None = None, address: str | None = None,
            reporter: Reporter | None = None) -> dict[str, Any]:
    """Run a planned sweep into ``sweep_dir`` (made by :func:`make_sweep_dir`); returns the record
    written to ``sweep.json`` (``record["rows"]``: one per case, sorted). ``workers=0``: serially
    in this process; else on Ray (``workers`` CPUs of a local Ray, or at most ``workers`` tasks at
    a time on the cluster at ``address``). An interrupt cancels the pending cases, shuts down the
    Ray started here, writes the finished rows (status ``"interrupted"``) and is raised again."""
    reporter = reporter or Silent()
    start = time.perf_counter()
    record: dict[str, Any] = {
        "format": SWEEP_FORMAT, "version": 1, "status": "running", "scenario": plan.name,
        "scenario_file": str(plan.scenario_file), "sets": plan.sets, "grid": plan.grid,
        "n_cases": len(plan.cases), "backend": "serial" if workers == 0 else "ray", "address": address,
        "workers": workers, "created": dt.datetime.now().astimezone().isoformat(timespec="seconds"),
        "command": sys.argv, **_software(), "rows": []}
    ray, started = None, False
    if workers != 0:
        # before anything is written: a missing Ray or a bad --address leaves sweep_dir empty, so
        # the same command can be run again
        reporter.stage("sweep: starting Ray" if address is None else f"sweep: connecting to Ray at {address}")
        ray, started, cpus = start_ray(workers, address)
        record["workers"] = workers or cpus
    write_results(sweep_dir, record)
    try:
        results = (run_serial(plan, sweep_dir) if ray is None
                   else run_on_ray(plan, sweep_dir, ray, limit=record["workers"]))
        reporter.stage(f"sweep: {len(plan.cases)} cases of {plan.name} on {_backend(record)}")
        # closing() cancels the pending Ray tasks before Ray is shut down, whatever ends the loop
        with contextlib.closing(results), reporter.progress("  cases") as update:
            update(0, len(plan.cases))
            for done, (index, result) in enumerate(results, start=1):
                row = _row(plan, sweep_dir, index, result)
                record["rows"].append(row)
                write_results(sweep_dir, record)
                update(done, len(plan.cases))
                reporter.note(_case_line(row, done, len(plan.cases)))
        record["status"] = "complete"
    except BaseException:
        record["status"] = "interrupted" if sys.exc_info()[0] is KeyboardInterrupt else "failed"
        raise
    finally:
        if started:
            try:
                ray.shutdown()
            except Exception:                       # noqa: BLE001 - already gone after a Ctrl-C
                pass
        record["finished"] = dt.datetime.now().astimezone().isoformat(timespec="seconds")
        record["wall_time"] = time.perf_counter() - start
        write_results(sweep_dir, record)
    return {**record, "rows": sorted(record["rows"], key=lambda row: row["case"])}


def _backend(record: Mapping[str, Any]) -> str:
    if record["backend"] == "serial":
        return "this process, serially"
    where = record["address"] or "local Ray"
    return f"{where} ({record['workers']} workers)"


def _case_line(row: Mapping[str, Any], done: int, total: int) -> str:
    error = f": {row['error']}" if row["error"] else ""
    seconds = f" in {row['seconds']:.1f} s" if row["seconds"] is not None else ""
    return f"  case {row['case']} ({done}/{total}) {row['status']}{seconds}: {_describe(row['overrides'])}{error}"


def run_sweep(scenario: str | os.PathLike | None, grid: Mapping[str, Sequence[Any]] | Sequence[str] = (), *,
              sets: Sequence[str] = (), sweep_dir: str | os.PathLike | None = None,
              sweeps_dir: str | os.PathLike = "sweeps", workers: int | None = None, address: str | None = None,
              quiet: bool = True) -> list[dict[str, Any]]:
    """Run a sweep (for notebooks and scripts); returns the rows, one per case, sorted.

    ``scenario``: a scenario file or a bundled scenario's name. ``grid``: ``{override key:
    [values]}`` or ``--grid`` texts (``["seed=0,1"]``), merged over the scenario's ``[sweep]``
    grid. ``sets``: ``--set`` overrides of every case. Results go to ``sweep_dir`` (new or empty)
    or a new ``sweeps_dir/<name>-<time>``; each row's ``run_dir`` is relative to it (the row's
    ``"sweep_dir"`` key says where). ``workers``/``address``: see :func:`execute`. Raises
    :class:`InvalidInputError` for bad input, before any case runs.
    """
    plan = plan_sweep(scenario, grid, sets)
    directory = make_sweep_dir(sweep_dir, plan.name, sweeps_dir)
    record = execute(plan, directory, workers=workers, address=address, reporter=Reporter(quiet=quiet))
    return [{**row, "sweep_dir": str(directory)} for row in record["rows"]]


def format_rows(rows: Sequence[Mapping[str, Any]], grid_keys: Sequence[str]) -> str:
    """The rows as an aligned text table: case, the grid's values, status, seconds."""
    table = [["case", *grid_keys, "status", "s"]]
    for row in rows:
        seconds = f"{row['seconds']:.1f}" if row["seconds"] is not None else "-"
        status = row["status"] + (f" ({row['error']})" if row["error"] else "")
        table.append([str(row["case"]), *(toml_value(row["overrides"][k]) for k in grid_keys), status, seconds])
    widths = [max(len(line[i]) for line in table) for i in range(len(table[0]))]
    return "\n".join("  ".join(cell.ljust(w) for cell, w in zip(line, widths, strict=True)).rstrip()
                     for line in table)

"""``baxter-lfd sweep`` (cli/sweep.py): the grid, the [sweep] table, the rows and their files,
a failing case, an interrupt, and the same rows serially and on a local Ray (a subprocess of the
installed console script with 2 workers).

The cases are one 4.5 s circle each (BaxterTrack-v0 with a 0.94 kg payload, about 0.5-2 s):
with the rbfnn controller it passes ``within_band``, with computed torque it fails it.
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from cli import sweep as sweep_module
from cli.main import cli
from cli.scenario import load_scenario
from cli.sweep import expand_grid, load_results, parse_grid_option, run_sweep
from dmp_pipeline.errors import InvalidInputError

SCRIPT = Path(sys.executable).parent / "baxter-lfd"
TINY = """\
name = "tiny"
task = "circle"
seed = 0

[[cases]]
name = "c"
controller = "rbfnn"
payload = 0.94
duration = 4.5
expect = { within_band = true }
"""
#: One passing (rbfnn) and one failing (computed torque) controller, for two seeds.
GRID = {"seed": [0, 1], "cases.0.controller": ["rbfnn", "computed-torque"]}


@pytest.fixture
def tiny(tmp_path: Path) -> Path:
    path = tmp_path / "tiny.toml"
    path.write_text(TINY, encoding="utf-8")
    return path


def _scenario(tmp_path: Path, extra: str) -> Path:
    path = tmp_path / "with_sweep.toml"
    path.write_text(TINY + extra, encoding="utf-8")
    return path


def invoke(*args: str):
    return CliRunner().invoke(cli, list(args), catch_exceptions=False)


def _one_error_line(result, *needles: str) -> None:
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]


def _comparable(rows: list[dict]) -> list[dict]:
    """The rows without what depends on where and when they ran."""
    return [{k: v for k, v in row.items() if k not in ("run_dir", "seconds", "sweep_dir")} for row in rows]


# ----------------------------------------------------------------------------- the grid
@pytest.mark.parametrize(("text", "key", "values"), [
    ("seed=0,1,2", "seed", [0, 1, 2]),
    ("cases.*.payload=0.0, 0.94", "cases.*.payload", [0.0, 0.94]),
    ("cases.0.controller=rbfnn,no-nn", "cases.0.controller", ["rbfnn", "no-nn"]),
    ('fit.method="gmm","lwr"', "fit.method", ["gmm", "lwr"]),
    ("retarget.0.goal_cup=[0.7,0.1,-0.22],[0.8,0.2,-0.22]", "retarget.0.goal_cup",
     [[0.7, 0.1, -0.22], [0.8, 0.2, -0.22]]),
])
def test_grid_option_reads_toml_values_vectors_and_bare_words(text, key, values):
    assert parse_grid_option(text) == (key, values)


@pytest.mark.parametrize("text", ["seed", "=1,2", "seed=", "seed=[0,1", "seed=1,,2"])
def test_a_malformed_grid_option_is_an_input_error(text):
    with pytest.raises(InvalidInputError, match="--grid"):
        parse_grid_option(text)


def test_the_grid_expands_to_every_combination_last_key_fastest():
    assert expand_grid(GRID) == [{"seed": 0, "cases.0.controller": "rbfnn"},
                                 {"seed": 0, "cases.0.controller": "computed-torque"},
                                 {"seed": 1, "cases.0.controller": "rbfnn"},
                                 {"seed": 1, "cases.0.controller": "computed-torque"}]
    assert expand_grid({}) == [{}]


@pytest.mark.parametrize(("args", "needles"), [
    (["--grid", "nosuch.key=1,2"], ["sweep case 0", "nosuch"]),
    (["--grid", "cases.3.duration=5"], ["no list entry '3'"]),
    (["--grid", "cases.*.payload=0.5,99"], ["sweep case 1", "cases[0].payload", "99"]),
    (["--grid", "seed=0", "--grid", "seed=1"], ["--grid seed is given twice"]),
    (["--grid", "seed=[0"], ["--grid seed"]),
    (["--serial", "--address", "127.0.0.1:6379"], ["--address"]),
])
def test_bad_grid_is_one_line_exit_2_before_anything_runs(tiny, tmp_path, args, needles):
    out = tmp_path / "sweep"
    _one_error_line(invoke("sweep", str(tiny), "--workers", "0", "-o", str(out), *args), *needles)
    assert not out.exists()


@pytest.mark.parametrize(("table", "needles"), [
    ('[sweep]\ngrid = { "nosuch" = [1, 2] }\n', ["sweep.grid.nosuch", "unknown key"]),
    ('[sweep]\ngrid = { "seed" = 1 }\n', ["sweep.grid.seed", "non-empty list"]),
    ('[sweep]\ngrid = { "seed" = [] }\n', ["sweep.grid.seed", "non-empty list"]),
    ('[sweep]\ngrid = { "cases.*.payload" = [0.0, -1.0] }\n', ["sweep.grid.cases.*.payload", "value -1.0"]),
    ('[sweep]\ngrid = { seed = [0] }\nworkers = 2\n', ["sweep.workers", "unknown key"]),
    ('[sweep]\ngrid = [1, 2]\n', ["sweep.grid", "must be a table"]),
])
def test_a_bad_sweep_table_is_one_line_exit_2_for_sweep_and_run(tmp_path, table, needles):
    path = _scenario(tmp_path, table)
    _one_error_line(invoke("sweep", str(path), "--workers", "0", "-o", str(tmp_path / "s")), *needles)
    _one_error_line(invoke("run", str(path), "--runs-dir", str(tmp_path / "runs")), *needles)


def test_the_sweep_table_is_validated_and_kept(tmp_path):
    path = _scenario(tmp_path, '[sweep]\ngrid = { "seed" = [0, 1], "cases.*.payload" = [0.0, 0.94] }\n')
    assert load_scenario(path)["sweep"] == {"grid": {"seed": [0, 1], "cases.*.payload": [0.0, 0.94]}}


def test_a_sweep_never_writes_into_a_directory_with_results(tiny, tmp_path):
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "sweep.json").write_text("{}")
    _one_error_line(invoke("sweep", str(tiny), "--workers", "0", "-o", str(tmp_path / "old")), "not empty")
    assert (tmp_path / "old" / "sweep.json").read_text() == "{}"


def test_without_ray_the_error_names_the_extra(tiny, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)           # import ray raises ImportError
    _one_error_line(invoke("sweep", str(tiny), "-o", str(tmp_path / "s")), "baxter-lfd[sweep]", "--workers 0")
    assert not (tmp_path / "s").exists()


def test_a_sweep_that_cannot_start_ray_leaves_its_directory_empty_for_the_retry(tiny, tmp_path, monkeypatch):
    """Ray is started before sweep.json is first written: a missing Ray (or a bad --address) must
    not leave a record that makes the same -o refuse the next attempt."""
    from cli.sweep import run_sweep
    from dmp_pipeline.errors import InvalidInputError

    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(InvalidInputError, match="baxter-lfd"):
        run_sweep(tiny, sweep_dir=tmp_path / "s", workers=2)
    assert not (tmp_path / "s").exists() or not any((tmp_path / "s").iterdir())


def test_the_command_line_does_not_import_ray_at_start_up():
    code = "import sys, cli.main; assert 'ray' not in sys.modules and 'numpy' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


# ----------------------------------------------------------------------------- running
def test_a_serial_sweep_records_the_failing_case_and_writes_json_and_csv(tiny, tmp_path):
    out = tmp_path / "sweep"
    result = invoke("sweep", str(tiny), "--serial", "-q", "--json", "-o", str(out),
                    "--grid", "cases.0.controller=rbfnn,computed-torque")
    assert result.exit_code == 1, result.output                 # one case failed its check
    printed = json.loads(result.stdout)
    record = load_results(out)
    assert record["status"] == "complete" and record["backend"] == "serial"
    assert record["grid"] == {"cases.0.controller": ["rbfnn", "computed-torque"]}
    assert record["packages"]["baxter-lfd"] and "ray" in record["packages"]
    rows = record["rows"]
    assert [row["status"] for row in rows] == ["ok", "check failed"]
    assert _comparable(printed["rows"]) == _comparable(rows)
    assert rows[0]["metrics"]["c.check.within_band"] is True
    assert rows[1]["metrics"]["c.check.within_band"] is False
    assert rows[1]["metrics"]["c.max_error"] > 0.04 > rows[0]["metrics"]["c.max_error"]
    for row in rows:
        manifest = json.loads((out / row["run_dir"] / "manifest.json").read_text())
        assert manifest["status"] == "complete"
        assert manifest["scenario"]["cases"][0]["controller"] == row["overrides"]["cases.0.controller"]
    with open(out / "sweep.csv", newline="", encoding="utf-8") as file:
        table = list(csv.DictReader(file))
    assert [r["cases.0.controller"] for r in table] == ["rbfnn", "computed-torque"]
    assert [r["status"] for r in table] == ["ok", "check failed"]
    assert [r["c.check.within_band"] for r in table] == ["true", "false"]
    assert float(table[1]["c.max_error"]) == rows[1]["metrics"]["c.max_error"]
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]


def test_an_error_in_one_case_is_recorded_and_the_sweep_goes_on(tiny, tmp_path, monkeypatch):
    import cli.run  # run_case imports run_scenario when it runs

    original = cli.run.run_scenario

    def flaky(config, **kwargs):
        if config["seed"] == 1:
            raise InvalidInputError("cases[0]: the robot fell over")
        return original(config, **kwargs)

    monkeypatch.setattr(cli.run, "run_scenario", flaky)
    rows = run_sweep(tiny, {"seed": [1, 0]}, sweep_dir=tmp_path / "s", workers=0)
    assert [(row["seed"], row["status"]) for row in rows] == [(1, "error"), (0, "ok")]
    assert rows[0]["error"] == "cases[0]: the robot fell over" and rows[0]["metrics"] == {}
    assert load_results(tmp_path / "s")["rows"][1]["status"] == "ok"


def test_an_interrupt_keeps_the_finished_rows_and_exits_130(tiny, tmp_path, monkeypatch):
    original = sweep_module.run_case
    calls = []

    def interrupted_second(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return original(*args, **kwargs)

    monkeypatch.setattr(sweep_module, "run_case", interrupted_second)
    out = tmp_path / "s"
    result = invoke("sweep", str(tiny), "--workers", "0", "-q", "-o", str(out), "--grid", "seed=0,1,2")
    assert result.exit_code == 130 and "interrupted" in result.stderr
    record = load_results(out)
    assert record["status"] == "interrupted" and [row["case"] for row in record["rows"]] == [0]


def test_the_same_grid_gives_the_same_rows_serially_and_on_ray_in_a_subprocess(tiny, tmp_path):
    pytest.importorskip("ray")
    serial = run_sweep(tiny, GRID, sweep_dir=tmp_path / "serial", workers=0)
    assert [row["status"] for row in serial] == ["ok", "check failed", "ok", "check failed"]
    grid = [arg for key, values in GRID.items() for arg in ("--grid", f"{key}={','.join(map(str, values))}")]
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    done = subprocess.run([str(SCRIPT), "sweep", str(tiny), *grid, "--workers", "2", "-o", str(tmp_path / "ray"),
                           "--json"], capture_output=True, text=True, timeout=240, env=env, cwd=tmp_path)
    assert done.returncode == 1, done.stderr                        # the computed-torque cases fail
    record = load_results(tmp_path / "ray")
    assert record["backend"] == "ray" and record["workers"] == 2 and record["status"] == "complete"
    assert _comparable(record["rows"]) == _comparable(serial)
    assert _comparable(json.loads(done.stdout)["rows"]) == _comparable(serial)
    assert "Traceback" not in done.stderr


# ----------------------------------------------------------------------------- linked grid keys
LINKED = "retarget.0.goal_cup+cases.1.env_options.cup_pos"
CUPS = [[0.755, 0.135, -0.22], [0.875, 0.255, -0.22]]


def test_a_linked_grid_option_is_one_axis_with_several_keys():
    text = f"{LINKED}=[0.755,0.135,-0.22],[0.875,0.255,-0.22]"
    assert parse_grid_option(text) == (LINKED, CUPS)
    assert parse_grid_option(" seed + fit.n_init =1,2") == ("seed+fit.n_init", [1, 2])
    assert expand_grid({LINKED: CUPS, "seed": [0, 1]})[1] == {LINKED: CUPS[0], "seed": 1}


def test_a_linked_axis_sets_every_key_of_a_case_to_the_same_value():
    plan = sweep_module.plan_sweep("pour_other_cup", [f"{LINKED}=[0.755,0.135,-0.22],[0.875,0.255,-0.22]"])
    assert plan.grid == {LINKED: CUPS} and len(plan.cases) == 2
    for case, cup in zip(plan.cases, CUPS, strict=True):
        assert case.overrides == {LINKED: cup}
        assert case.config["retarget"][0]["goal_cup"] == cup
        assert case.config["cases"][1]["env_options"]["cup_pos"] == cup
        assert case.config["cases"][0]["env_options"]["cup_pos"] == [0.815, 0.195, -0.22]   # not linked


def test_the_bundled_table_map_is_a_7_by_7_linked_grid_around_the_demonstrated_cup():
    from envs.tasks.pour import DEMONSTRATED_CUP

    plan = sweep_module.plan_sweep("pour_table_map")
    (axis, cups), = plan.grid.items()
    assert axis == "retarget.0.goal_cup+cases.0.env_options.cup_pos" and len(plan.cases) == 49
    assert list(DEMONSTRATED_CUP) in cups
    xs, ys = sorted({c[0] for c in cups}), sorted({c[1] for c in cups})
    assert len(xs) == len(ys) == 7 and {c[2] for c in cups} == {-0.22}
    assert max(xs) - min(xs) == pytest.approx(0.36) and max(ys) - min(ys) == pytest.approx(0.36)
    for case in plan.cases:
        assert case.config["retarget"][0]["goal_cup"] == case.config["cases"][0]["env_options"]["cup_pos"]
    alone = load_scenario(plan.scenario_file)                    # run without sweep: the demonstrated cup
    assert alone["retarget"][0]["goal_cup"] == list(DEMONSTRATED_CUP)
    assert alone["cases"][0]["env_options"]["cup_pos"] == list(DEMONSTRATED_CUP)


def test_a_grid_option_replaces_the_file_axes_that_share_a_key():
    plan = sweep_module.plan_sweep("pour_table_map", ["retarget.0.goal_cup=[0.755,0.135,-0.22]"])
    assert plan.grid == {"retarget.0.goal_cup": [[0.755, 0.135, -0.22]]}
    assert plan.cases[0].config["cases"][0]["env_options"]["cup_pos"] == [0.815, 0.195, -0.22]


@pytest.mark.parametrize(("args", "needles"), [
    (["--grid", "seed+=1,2"], ["--grid key 'seed+'", "empty key"]),
    (["--grid", "seed+seed=1,2"], ["linked to itself"]),
    (["--grid", "seed=0", "--grid", "seed+cases.0.payload=0,1"], ["'seed' is in two grid axes"]),
    (["--grid", "seed+nosuch=1"], ["sweep case 0", "nosuch"]),
    (["--grid", "cases.0.duration+cases.0.payload=5,20"], ["sweep case 1", "cases[0].payload", "20"]),
])
def test_bad_linked_keys_are_one_line_exit_2(tiny, tmp_path, args, needles):
    out = tmp_path / "sweep"
    _one_error_line(invoke("sweep", str(tiny), "--workers", "0", "-o", str(out), *args), *needles)
    assert not out.exists()


@pytest.mark.parametrize(("table", "needles"), [
    ('[sweep]\ngrid = { "cases.0.duration+cases.0.payload" = [5, 20] }\n',
     ["sweep.grid.cases.0.duration+cases.0.payload", "value 20", "cases[0].payload"]),
    ('[sweep]\ngrid = { "seed" = [0], "seed+cases.0.payload" = [1] }\n', ["sweep.grid", "two grid axes"]),
    ('[sweep]\ngrid = { "seed+" = [0] }\n', ["sweep.grid", "empty key"]),
])
def test_a_bad_linked_key_in_the_sweep_table_is_one_line_exit_2(tmp_path, table, needles):
    _one_error_line(invoke("sweep", str(_scenario(tmp_path, table)), "--workers", "0", "-o",
                           str(tmp_path / "s")), *needles)


def test_a_linked_key_in_the_sweep_table_runs_serially_with_both_keys_set(tmp_path):
    path = _scenario(tmp_path, '[sweep]\ngrid = { "cases.0.duration+cases.0.payload" = [4.5, 5.0] }\n')
    rows = run_sweep(path, sweep_dir=tmp_path / "s", workers=0)
    assert [row["overrides"] for row in rows] == [{"cases.0.duration+cases.0.payload": 4.5},
                                                  {"cases.0.duration+cases.0.payload": 5.0}]
    for row, value in zip(rows, (4.5, 5.0), strict=True):
        manifest = json.loads((tmp_path / "s" / row["run_dir"] / "manifest.json").read_text())
        case = manifest["scenario"]["cases"][0]
        assert case["duration"] == case["payload"] == value
        assert row["reason"] is None
    with open(tmp_path / "s" / "sweep.csv", newline="", encoding="utf-8") as file:
        assert [r["cases.0.duration+cases.0.payload"] for r in csv.DictReader(file)] == ["4.5", "5.0"]


@pytest.mark.filterwarnings("ignore:BIC chose the cap")
def test_a_refused_cup_records_the_retarget_reason(tmp_path):
    far = "retarget.0.goal_cup+cases.1.env_options.cup_pos=[1.04,0.7,-0.22]"
    rows = run_sweep("pour_other_cup", [far], sets=["capture.n_demos=2", "fit.max_components=3"],
                     sweep_dir=tmp_path / "s", workers=0)
    assert rows[0]["status"] == "error" and rows[0]["reason"] in ("reach", "joint limit", "orientation")
    assert "goal-cup" in rows[0]["error"]

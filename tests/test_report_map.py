"""``baxter-lfd report SWEEP_DIR``: the pour's generalisation map (cli/report.py) from a synthetic
sweep.json (no simulation): the causes of failure, the summary's numbers, the PNG and the command."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from cli.main import cli
from cli.report import (
    MAP_FILE,
    format_cup_map_summary,
    is_sweep_dir,
    load_cup_map,
    make_cup_map,
    summarise_cup_map,
)
from cli.sweep import SWEEP_FORMAT
from envs.tasks.pour import DEMONSTRATED_CUP

pytest.importorskip("matplotlib")

AXIS = "retarget.0.goal_cup+cases.0.env_options.cup_pos"
X0, Y0, Z = DEMONSTRATED_CUP
JOINT_LIMIT = ("s.toml: retarget[0]: goal-cup: the cup at (0.815, 0.075, -0.22) m cannot be poured into within "
               "Baxter's joint limits: IK stops with left_s0 at its upper limit")


def _row(case: int, dx: float, dy: float, status: str = "ok", poured: float | None = 1.0, stable: bool = True,
         error: str | None = None, reason: str | None = None) -> dict:
    metrics = {} if status == "error" else {"passed": status == "ok", "cup.poured": poured, "cup.stable": stable,
                                            "cup.check.poured_min": status == "ok"}
    row = {"case": case, "overrides": {AXIS: [round(X0 + dx, 3), round(Y0 + dy, 3), Z]}, "seed": 0,
           "status": status, "error": error, "run_dir": f"runs/case-{case:03d}", "seconds": 1.0,
           "metrics": metrics}
    if reason is not None or status != "error":
        row["reason"] = reason
    return row


#: 7 cups: 6 within 12 cm of the demonstrated one (2 pass), one 25 cm away.
ROWS = [
    _row(0, 0.0, 0.0),                                                       # passes
    _row(1, 0.06, 0.0, poured=0.95),                                         # passes
    _row(2, 0.0, 0.06, status="check failed", poured=0.5),                   # poured < 90 %
    _row(3, -0.06, 0.0, status="check failed", poured=None, stable=False),   # unstable
    _row(4, 0.12, 0.0, status="error", error="goal-cup: the cup ... is out of reach for the pour", reason="reach"),
    _row(5, 0.0, -0.12, status="error", error=JOINT_LIMIT),                  # no reason: from the message
    _row(6, 0.18, 0.18, status="error", error="the robot fell over"),        # another error
]


def _write_sweep(path: Path, rows: list, grid: dict | None = None, n_cases: int | None = None) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    grid = grid if grid is not None else {AXIS: [row["overrides"][AXIS] for row in rows]}
    record = {"format": SWEEP_FORMAT, "version": 1, "status": "complete", "scenario": "pour_table_map",
              "grid": grid, "n_cases": len(rows) if n_cases is None else n_cases, "rows": rows}
    (path / "sweep.json").write_text(json.dumps(record), encoding="utf-8")
    return path


@pytest.fixture
def sweep_dir(tmp_path: Path) -> Path:
    return _write_sweep(tmp_path / "sweep", ROWS)


def test_each_cup_gets_its_cause_and_distance(sweep_dir):
    _, cups = load_cup_map(sweep_dir)
    assert [cup.cause for cup in cups] == [None, None, "poured", "unstable", "reach", "joint limit", "error"]
    assert [cup.poured for cup in cups] == [1.0, 0.95, 0.5, None, None, None, None]
    assert cups[4].distance == pytest.approx(0.12) and cups[6].distance == pytest.approx(0.18 * 2 ** 0.5)
    assert cups[0].cup == pytest.approx(DEMONSTRATED_CUP)


def test_the_summary_counts_the_cups_near_the_demonstrated_one(sweep_dir):
    record, cups = load_cup_map(sweep_dir)
    summary = summarise_cup_map(cups, record["n_cases"])
    assert (summary["n_cups"], summary["n_passed"]) == (7, 2)
    assert summary["near"] == {"radius": 0.12, "n": 6, "passed": 2, "share": pytest.approx(1 / 3)}
    assert summary["passed"] == [list(DEMONSTRATED_CUP), [round(X0 + 0.06, 3), Y0, Z]]
    assert [(f["case"], f["cause"]) for f in summary["failures"]] == [
        (2, "poured"), (3, "unstable"), (4, "reach"), (5, "joint limit"), (6, "error")]
    text = format_cup_map_summary(summary)
    assert "pour map: 2 of 7 cups poured >= 90%" in text
    assert "within 12 cm of the demonstrated cup: 2 of 6 cups (33%)" in text
    assert "(0.815, 0.255) 6.0 cm away: poured < 90%, poured 50%" in text
    assert "(0.935, 0.195) 12.0 cm away: refused: out of reach" in text
    assert "refused: joint limit" in text and "tracking unstable" in text and "other error" in text


def test_the_map_png_is_written_into_the_sweeps_report_folder(sweep_dir):
    path, summary = make_cup_map(sweep_dir, dpi=60)
    assert path == sweep_dir / "report" / MAP_FILE
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 5000
    assert summary["n_passed"] == 2
    assert not [p for p in path.parent.iterdir() if p.name != MAP_FILE]     # no temporary files left


def test_an_unfinished_sweep_says_how_many_cases_are_missing(tmp_path):
    record, cups = load_cup_map(_write_sweep(tmp_path / "s", ROWS[:3], n_cases=49))
    text = format_cup_map_summary(summarise_cup_map(cups, record["n_cases"]))
    assert "2 of 3 cups poured >= 90% (46 of 49 cases did not finish)" in text


def test_the_report_command_prints_the_summary_and_writes_the_map(sweep_dir):
    assert is_sweep_dir(sweep_dir)
    result = CliRunner().invoke(cli, ["report", str(sweep_dir), "-q"], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    assert "within 12 cm of the demonstrated cup: 2 of 6 cups (33%)" in result.stdout
    assert f"wrote {sweep_dir / 'report' / MAP_FILE}" in result.stdout
    result = CliRunner().invoke(cli, ["report", str(sweep_dir), "-q", "--json", "-o", str(sweep_dir / "other")],
                                catch_exceptions=False)
    printed = json.loads(result.stdout)
    assert printed["map"]["near"]["passed"] == 2 and printed["figures"] == [str(sweep_dir / "other" / MAP_FILE)]


@pytest.mark.parametrize(("grid", "rows", "needle"), [
    ({"seed": [0, 1]}, [{**ROWS[0], "overrides": {"seed": 0}}], "not a sweep over cup positions"),
    (None, [], "no finished cases"),
])
def test_a_sweep_without_a_map_is_one_line_exit_2(tmp_path, grid, rows, needle):
    path = _write_sweep(tmp_path / "s", rows, grid={AXIS: [[X0, Y0, Z]]} if grid is None else grid)
    result = CliRunner().invoke(cli, ["report", str(path), "-q"], catch_exceptions=False)
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], result.stderr

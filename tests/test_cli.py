"""The ``baxter-lfd`` command line: click's CliRunner for the commands and every error case,
and real subprocesses of the installed console script and of ``python -m cli``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import cli, parse_env_option
from dmp_pipeline import GMMDMP, DemoSet, Trajectory
from dmp_pipeline.models import DMPModel

COMMANDS = ("envs", "capture", "fit", "retarget", "track", "run", "report", "sweep")
SCRIPT = Path(sys.executable).parent / "baxter-lfd"


def invoke(*args: str, cwd: Path | None = None):
    runner = CliRunner()
    if cwd is None:
        return runner.invoke(cli, list(args), catch_exceptions=False)
    old = Path.cwd()
    os.chdir(cwd)
    try:
        return runner.invoke(cli, list(args), catch_exceptions=False)
    finally:
        os.chdir(old)


@pytest.fixture(scope="module")
def pour_files(tmp_path_factory):
    """demos.npz (2 simulated pours), model.npz, traj.npz (retargeted to the other cup) made by the CLI."""
    root = tmp_path_factory.mktemp("cli")
    result = invoke("capture", "pour", "-n", "2", "--seed", "1", "-o", str(root / "demos.npz"), "--json")
    assert result.exit_code == 0, result.output
    captured = json.loads(result.stdout)
    result = invoke("fit", str(root / "demos.npz"), "-o", str(root / "model.npz"), "--max-components", "6",
                    "--json")
    assert result.exit_code == 0, result.output
    fitted = json.loads(result.stdout)
    result = invoke("retarget", str(root / "model.npz"), "-o", str(root / "traj.npz"),
                    "--goal-cup", "0.779,0.019,-0.22", "--json")
    assert result.exit_code == 0, result.output
    return {"root": root, "capture": captured, "fit": fitted, "retarget": json.loads(result.stdout)}


# ----------------------------------------------------------------------------- help and envs
@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_has_help_saying_what_it_reads_writes_and_an_example(command):
    result = invoke(command, "--help")
    assert result.exit_code == 0
    text = result.output
    assert "Example" in text and "Reads" in text and "Writes" in text, text


def test_no_arguments_prints_the_help():
    result = invoke()
    assert result.exit_code == 0
    assert "Usage: baxter-lfd" in result.stdout and "capture" in result.stdout and result.stderr == ""


def test_group_help_and_version():
    result = invoke("--help")
    assert result.exit_code == 0
    for command in COMMANDS:
        assert command in result.output
    version = invoke("--version")
    assert version.exit_code == 0 and "baxter-lfd" in version.output


def test_envs_lists_every_registered_environment_one_line_each():
    import envs

    result = invoke("envs")
    assert result.exit_code == 0
    lines = result.output.strip().splitlines()
    assert [line.split()[0] for line in lines] == list(envs.ENVIRONMENTS)
    data = json.loads(invoke("envs", "--json").stdout)
    assert [row["id"] for row in data["environments"]] == list(envs.ENVIRONMENTS)


# ----------------------------------------------------------------------------- the chain
def test_capture_writes_a_demo_set(pour_files):
    demos = DemoSet.load(pour_files["root"] / "demos.npz")
    assert demos.n_demos == 2 and demos.n_dof == 7
    assert pour_files["capture"]["space"] == "joint" and pour_files["capture"]["n_demos"] == 2


def test_fit_reports_k_per_dof_and_the_fit_error(pour_files):
    fitted = pour_files["fit"]
    model = DMPModel.load(pour_files["root"] / "model.npz")
    assert fitted["n_components"] == [int(k) for k in model.n_components_]
    assert all(1 <= k <= 6 for k in fitted["n_components"])
    # the fit error, the RMS distance of each demo from the model's rollout to its start and goal,
    # is below 10 % of the joint's range over the demos, or 10 mrad for a joint that barely moves
    # (two demos, K <= 6: a rough model)
    demos = DemoSet.load(pour_files["root"] / "demos.npz")
    stacked = np.concatenate(demos.positions)
    ranges = stacked.max(axis=0) - stacked.min(axis=0)
    assert len(fitted["fit_error"]) == 7
    bounds = np.maximum(0.1 * ranges, 0.01)
    assert all(0 < e < b for e, b in zip(fitted["fit_error"], bounds, strict=True)), (fitted["fit_error"], ranges)


def test_fit_text_output_is_a_table(pour_files, tmp_path):
    result = invoke("fit", str(pour_files["root"] / "demos.npz"), "-o", str(tmp_path / "m.npz"),
                    "--method", "lwr", "-q")
    assert result.exit_code == 0, result.output
    assert "fit error (mrad)" in result.stdout and "left_s0" in result.stdout
    assert result.stderr == ""                                   # --quiet


def test_retarget_moves_the_goal_to_face_the_other_cup(pour_files):
    model = DMPModel.load(pour_files["root"] / "model.npz")
    trajectory = Trajectory.load(pour_files["root"] / "traj.npz")
    from envs.tasks.pour import OTHER_CUP, retarget_goal_ik

    np.testing.assert_allclose(trajectory.q[-1], retarget_goal_ik(model.goal_, OTHER_CUP), atol=1e-9)
    assert pour_files["retarget"]["duration"] == pytest.approx(model.duration_, abs=1e-3)


def test_retarget_goal_cup_method_s0_turns_s0_only(pour_files, tmp_path):
    from envs.tasks.pour import OTHER_CUP, retarget_goal

    model = DMPModel.load(pour_files["root"] / "model.npz")
    result = invoke("retarget", str(pour_files["root"] / "model.npz"), "-o", str(tmp_path / "s0.npz"),
                    "--goal-cup", "0.779,0.019,-0.22", "--goal-cup-method", "s0", "-q")
    assert result.exit_code == 0, result.output
    trajectory = Trajectory.load(tmp_path / "s0.npz")
    np.testing.assert_allclose(trajectory.q[-1], retarget_goal(model.goal_, OTHER_CUP), atol=1e-9)


def test_retarget_with_a_cartesian_goal_and_a_new_duration(pour_files, tmp_path):
    from cli.stages import tool_pose

    model = DMPModel.load(pour_files["root"] / "model.npz")
    position, rotation = tool_pose(model.goal_)
    target = position + np.array([0.0, -0.05, 0.03])
    out = tmp_path / "xyz.npz"
    result = invoke("retarget", str(pour_files["root"] / "model.npz"), "-o", str(out), "--goal-xyz",
                    ",".join(f"{v:.6f}" for v in target), "--duration", "3.5", "-q")
    assert result.exit_code == 0, result.output
    trajectory = Trajectory.load(out)
    assert trajectory.duration == pytest.approx(3.5)
    reached, reached_rotation = tool_pose(trajectory.q[-1])
    np.testing.assert_allclose(reached, target, atol=1e-4)
    np.testing.assert_allclose(reached_rotation, rotation, atol=1e-3)


def test_track_pours_the_retargeted_motion_into_the_other_cup_and_logs_it(pour_files, tmp_path):
    metrics_path, rrd = tmp_path / "metrics.json", tmp_path / "track.rrd"
    series = tmp_path / "series.npz"
    result = invoke("track", str(pour_files["root"] / "traj.npz"), "--env", "BaxterPour-v0",
                    "--env-option", "cup_pos=0.779,0.019,-0.22", "--controller", "rbfnn", "-o", str(metrics_path),
                    "--rerun", str(rrd), "--series", str(series), "--json")
    assert result.exit_code == 0, result.output
    metrics = json.loads(metrics_path.read_text())
    printed = json.loads(result.stdout)
    assert printed == {**metrics, "output": str(metrics_path), "series": str(series)}
    assert metrics["task"]["poured"] >= 0.9
    assert metrics["controller"] == "rbfnn" and len(metrics["max_abs_error"]) == 7
    assert metrics["envelope_violations"] == 0 and metrics["clipped_torque_fraction"] == 0.0
    assert rrd.stat().st_size > 0
    from cli.artifacts import load_tracking

    assert load_tracking(series)["q"].shape[1] == 7


def test_track_without_a_trajectory_tracks_the_circle_with_a_payload(tmp_path):
    out = tmp_path / "circle.json"
    result = invoke("track", "--env", "BaxterTrack-v0", "--payload", "0.5", "--controller", "no-nn",
                    "--duration", "0.5", "-o", str(out), "-q")
    assert result.stderr == ""
    assert result.exit_code == 0, result.output
    metrics = json.loads(out.read_text())
    assert metrics["payload_mass"] == pytest.approx(0.5) and metrics["controller"] == "no-nn"
    assert metrics["n_steps"] == 500
    assert "no-nn" in result.stdout                              # the summary table


def test_env_option_values():
    assert parse_env_option("cup_pos=0.7,0.3,-0.22") == ("cup_pos", [0.7, 0.3, -0.22])
    assert parse_env_option("payload_mass=1.5") == ("payload_mass", 1.5)
    assert parse_env_option("flag=true") == ("flag", True)
    assert parse_env_option("name=circle") == ("name", "circle")
    assert parse_env_option("xs=[1, 2]") == ("xs", [1, 2])


# ----------------------------------------------------------------------------- errors
def assert_bad_input(result, *fragments: str) -> None:
    """Exit code 2 and one error line, the last on stderr (before it only stage lines "[ t s] ...")."""
    assert result.exit_code == 2, (result.exit_code, result.output)
    lines = result.stderr.strip().splitlines()
    assert lines and lines[-1].startswith("error: "), result.stderr
    assert all(line.startswith("[") for line in lines[:-1]), result.stderr
    assert "Traceback" not in result.output
    for fragment in fragments:
        assert fragment in lines[-1], lines[-1]


def test_error_cases_exit_2_with_one_line(pour_files, tmp_path):
    root = pour_files["root"]
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip archive at all")
    traj, out = str(root / "traj.npz"), str(tmp_path / "x.json")
    cases = [
        (("fit", str(tmp_path / "missing.npz"), "-o", str(tmp_path / "m.npz")), ("missing.npz", "no such file")),
        (("fit", str(garbage), "-o", str(tmp_path / "m.npz")), ("garbage.npz", "not a readable .npz")),
        (("fit", str(root / "model.npz"), "-o", str(tmp_path / "m.npz")), ("model.npz", "not a")),
        (("track", str(root / "demos.npz"), "--env", "BaxterPour-v0", "-o", out),
         ("demos.npz", "not a")),
        (("track", traj, "-o", out), ("Missing option '--env'",)),
        (("retarget", str(root / "model.npz"), "-o", str(tmp_path / "t.npz"), "--goal", "0.1,0.2"),
         ("--goal must have 7 values, got 2",)),
        (("retarget", str(root / "model.npz"), "-o", str(tmp_path / "t.npz"), "--goal", "a,b"),
         ("--goal must be comma-separated numbers",)),
        (("retarget", str(root / "model.npz"), "-o", str(tmp_path / "t.npz"), "--goal-xyz", "3,3,3"),
         ("out of reach",)),
        (("retarget", str(root / "model.npz"), "-o", str(tmp_path / "t.npz"), "--goal-xyz", "0.7,0.2,0",
          "--goal-cup", "0.7,0.2,-0.22"), ("give one goal",)),
        (("track", traj, "--env", "BaxterJuggle-v0", "-o", out),
         ("unknown environment 'BaxterJuggle-v0'",)),
        (("track", traj, "--env", "CartPole-v1", "-o", out),
         ("unknown environment 'CartPole-v1'", "BaxterPour-v0")),
        (("track", traj, "--env", "BaxterPour-v0", "--controller", "pid", "-o", out),
         ("'pid' is not one of", "--controller")),
        (("track", traj, "--env", "BaxterPour-v0", "--env-option", "colour=red", "-o", out),
         ("unknown reset option", "colour")),
        (("track", traj, "--env", "BaxterPour-v0", "--env-option", "cup_pos", "-o", out),
         ("expected KEY=VALUE",)),
        (("track", traj, "--env", "BaxterPour-v0", "--env-option", "cup_pos=0.7,0.3,0.0", "-o", out),
         ("cup_pos",)),
        (("track", traj, "--env", "BaxterPour-v0", "--env-option", "cup_pos=0.7,0.3,-0.22",
          "--env-option", "cup_pos=0.7,0.2,-0.22", "-o", out), ("given twice",)),
        (("track", traj, "--env", "BaxterPour-v0", "--env-option", "reference=1",
          "-o", out), ("give the reference as TRAJ",)),
        (("track", traj, "--env", "BaxterPour-v0", "--env-option", "payload_mass=1",
          "--payload", "1", "-o", out), ("not both",)),
        (("track", traj, "--env", "BaxterPour-v0", "--duration", "100",
          "-o", out), ("longer than the episode",)),
        (("track", traj, "--env", "BaxterPour-v0", "-o", traj),
         ("is also an input",)),
        (("fit", str(root / "demos.npz"), "-o", str(root / "demos.npz")), ("is also an input",)),
        (("retarget", str(root / "model.npz"), "-o", str(tmp_path / "t.npz"), "--goal", "100," * 6 + "100"),
         ("goal: left_s0 = 100 rad is outside its joint limits",)),
        (("retarget", str(root / "model.npz"), "-o", str(tmp_path / "t.npz"), "--goal", "0.8,,0.9,1,1,1,1"),
         ("--goal has an empty value",)),
        (("retarget", str(root / "model.npz"), "-o", str(tmp_path / "t.npz"), "--goal-cup", "5,5,-0.22"),
         ("goal-cup", "off the table")),
        (("retarget", str(root / "model.npz"), "-o", str(tmp_path / "t.npz"), "--goal-cup", "1.04,0.74,-0.22"),
         ("goal-cup: the cup at (1.040, 0.740, -0.220) m is out of reach", "the arm reaches 0.745 m",
          "position residual")),
        (("retarget", str(root / "model.npz"), "-o", str(tmp_path / "t.npz"), "--goal-cup-method", "s0"),
         ("goal-cup-method needs goal-cup",)),
        (("retarget", str(root / "model.npz"), "-o", str(tmp_path / "t.npz"), "--goal-cup", "0.8,0.2,-0.22",
          "--goal-cup-method", "xyz"), ("'xyz' is not one of",)),
        (("retarget", str(root / "model.npz"), "-o", str(tmp_path / "t.npz"), "--duration", "0.01"),
         ("--duration must be a positive number of s in [0.1, 3600], got 0.01",)),
        (("capture", "pour", "--from-lasa", "Sine", "-o", str(tmp_path / "d.npz")), ("use the draw task",)),
        (("capture", "draw", "--from-lasa", "Sinus", "-o", str(tmp_path / "d.npz")),
         ("unknown LASA shape 'Sinus'",)),
        (("capture", "pour", "--from-csv", str(root / "x.csv"), "-n", "3", "-o", str(tmp_path / "d.npz")),
         ("does not apply to --from-csv",)),
        (("capture", "draw", "--from-lasa", "Sine", "--seed", "3", "-o", str(tmp_path / "d.npz")),
         ("--seed applies to simulated",)),
        (("capture", "pour", "-o", str(tmp_path / "nodir" / "d.npz")), ("does not exist",)),
        (("capture", "pour", "--sensor-noise", "-1", "-o", str(tmp_path / "d.npz")),
         ("--sensor-noise (pour: encoder noise std) must be a number of rad in [0, 0.05], got -1",)),
        (("capture", "draw", "--sensor-noise", "0.02", "-o", str(tmp_path / "d.npz")),
         ("--sensor-noise (draw: tool-point position noise std) must be a number of m in [0, 0.01]",)),
        (("capture", "draw", "--from-lasa", "Sine", "--sensor-noise", "1e-3", "-o", str(tmp_path / "d.npz")),
         ("--sensor-noise applies to simulated",)),
        (("fit", str(root / "demos.npz"), "-o", str(tmp_path / "m.npz"), "--rerun", str(root / "demos.npz")),
         ("demos.npz: is also an input",)),
        (("capture", "pour", "-o", str(tmp_path / "d.npz"), "--rerun", str(tmp_path / "d.npz")),
         ("d.npz: is also another output",)),
        (("track", traj, "--env", "BaxterPour-v0", "-o", out, "--series", out), ("is also another output",)),
        (("capture", "pour", "--arm", "right", "-o", str(tmp_path / "d.npz")), ("--arm applies to --from-csv",)),
        (("track", traj, "--env", "BaxterPour-v0", "--duration", "0.01", "-o", out), ("--duration",)),
        (("fit", str(root / "demos.npz"), "-o", str(garbage / "m.npz")), ("is not a directory",)),
        (("capture", "juggle"), ("'juggle' is not one of",)),
        (("capture", "draw", "--from-csv", str(tmp_path / "none.csv"), "-o", str(tmp_path / "d.npz")),
         ("none.csv",)),
        (("run", "juggling"), ("no such scenario file",)),
        (("run", "pour", "--set", "capture.n_demo=3", "--runs-dir", str(tmp_path / "runs")),
         ("capture.n_demo: unknown key",)),
        (("run", "pour", "--set", "cases.0.controller=pid", "--runs-dir", str(tmp_path / "runs")),
         ("cases[0].controller",)),
        (("report", str(tmp_path / "no-run")), ("no-run",)),
        (("fit",), ("Missing argument 'DEMOS'",)),
    ]
    for args, fragments in cases:
        assert_bad_input(invoke(*args), *fragments)
    # no output file was written by any failed command, and no run directory was created
    assert sorted(p.name for p in tmp_path.iterdir()) == ["garbage.npz"]


def test_an_invalid_scenario_file_is_one_line(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('name = "bad"\ntask = "pour"\n[[cases]]\nname = "a"\npayload = "heavy"\n')
    assert_bad_input(invoke("run", str(path), "--runs-dir", str(tmp_path / "runs")),
                     "bad.toml", "cases[0].payload: must be a number, got a string")
    assert not (tmp_path / "runs").exists()


def test_run_chains_every_stage_into_a_run_directory(tmp_path):
    result = invoke("run", "circle_payload", "--set", "cases.*.duration=4.2", "--runs-dir", str(tmp_path),
                    "--rerun", str(tmp_path / "copy.rrd"), "--json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    run_dir = Path(data["run_dir"])
    assert data["passed"] is True and run_dir.parent == tmp_path
    assert sorted(p.name for p in run_dir.iterdir()) == ["manifest.json", "metrics.json", "run.rrd", "tracking"]
    assert (tmp_path / "copy.rrd").read_bytes() == (run_dir / "run.rrd").read_bytes()
    cases = [f"{c}{preset}" for preset in ("", "-baxter") for c in ("rbfnn", "no-nn", "computed-torque")]
    assert data["artifacts"]["tracking"] == {c: f"tracking/{c}.npz" for c in cases}
    report = invoke("report", str(run_dir), "--json")
    assert report.exit_code == 0, report.output
    figures = [Path(p) for p in json.loads(report.stdout)["figures"]]
    assert figures and all(p.is_file() and p.parent == run_dir / "report" for p in figures)


def test_a_failed_check_exits_1(tmp_path):
    path = tmp_path / "strict.toml"
    path.write_text('name = "strict"\ntask = "circle"\n[[cases]]\nname = "no-nn"\ncontroller = "no-nn"\n'
                    'duration = 4.2\npayload = 0.94\nexpect = { within_band = false }\n')
    result = invoke("run", str(path), "--runs-dir", str(tmp_path / "runs"), "-q")
    assert result.exit_code == 1
    assert "SOME CHECKS FAILED" in result.stdout and "FAIL" in result.stdout


def test_a_run_without_checks_says_so(tmp_path):
    path = tmp_path / "free.toml"
    path.write_text('name = "free"\ntask = "circle"\n[[cases]]\nname = "a"\nduration = 0.3\n')
    result = invoke("run", str(path), "--runs-dir", str(tmp_path / "runs"), "-q")
    assert result.exit_code == 0, result.output
    assert "no checks in this scenario" in result.stdout


# ----------------------------------------------------------------------------- real processes
def _env() -> dict[str, str]:
    return {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


def test_the_installed_console_script_runs():
    assert SCRIPT.is_file(), f"{SCRIPT} missing: pip install -e . installs the console script"
    done = subprocess.run([str(SCRIPT), "envs"], capture_output=True, text=True, timeout=120, env=_env())
    assert done.returncode == 0, done.stderr
    assert "BaxterTrack-v0" in done.stdout
    bad = subprocess.run([str(SCRIPT), "fit", "/nonexistent/demos.npz"], capture_output=True, text=True,
                         timeout=120, env=_env())
    assert bad.returncode == 2
    assert bad.stderr.strip() == "error: /nonexistent/demos.npz: no such file"


def test_python_dash_m_cli_runs():
    done = subprocess.run([sys.executable, "-m", "cli", "--help"], capture_output=True, text=True, timeout=120,
                          env=_env())
    assert done.returncode == 0, done.stderr
    assert "capture" in done.stdout and "retarget" in done.stdout


def test_a_killed_run_is_marked_failed_and_report_refuses_it(tmp_path):
    import signal
    import time

    process = subprocess.Popen([str(SCRIPT), "run", "circle_payload", "--runs-dir", str(tmp_path), "-q"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env())
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not list(tmp_path.glob("*/manifest.json")):
        time.sleep(0.2)
    time.sleep(2.0)                                        # into the first tracking case
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    assert stderr.strip() == "error: interrupted"
    (run_dir,) = tmp_path.iterdir()
    manifest = json.loads((run_dir / "manifest.json").read_text())
    assert manifest["status"] == "failed" and manifest["error"] == "KeyboardInterrupt"
    assert "recording" not in manifest["artifacts"] and not (run_dir / "run.rrd").exists()
    assert not list(run_dir.rglob(".*.tmp"))
    assert_bad_input(invoke("report", str(run_dir)), "did not complete")


def test_the_default_scenario_runs_in_a_subprocess(tmp_path):
    done = subprocess.run([str(SCRIPT), "run", "--set", "capture.n_demos=3", "--runs-dir", str(tmp_path),
                           "--json"], capture_output=True, text=True, timeout=600, env=_env())
    assert done.returncode == 0, done.stderr
    data = json.loads(done.stdout)
    assert data["passed"] and data["metrics"]["scenario"] == "pour"
    assert data["metrics"]["cases"]["reproduction"]["task"]["poured"] >= 0.9
    # stderr got the stage lines but no progress bar (not a terminal)
    assert "capture" in done.stderr and "fit" in done.stderr and "\r" not in done.stderr
    rrd = Path(data["run_dir"]) / "run.rrd"
    verify = subprocess.run([str(Path(sys.executable).parent / "rerun"), "rrd", "verify", str(rrd)],
                            capture_output=True, text=True, timeout=120)
    assert verify.returncode == 0, verify.stderr


def test_track_without_a_trajectory_plays_the_environments_own_motion_at_its_speed(tmp_path):
    from envs.tasks.pour import HOLD_END, POUR_DURATION, PourTask

    full, cut = tmp_path / "full.json", tmp_path / "cut.json"
    assert invoke("track", "--env", "envs:BaxterPour-v0", "-o", str(full), "-q").exit_code == 0
    metrics = json.loads(full.read_text())
    episode = POUR_DURATION + HOLD_END + PourTask.settle_time         # the nominal pour holds its goal
    assert metrics["n_steps"] == pytest.approx(episode / 0.001, abs=2)
    assert metrics["task"]["poured"] >= 0.9
    # --duration cuts the episode; it does not speed the motion up
    assert invoke("track", "--env", "BaxterPour-v0", "--duration", "1", "-o", str(cut), "-q").exit_code == 0
    short = json.loads(cut.read_text())
    assert short["n_steps"] == 1000
    assert max(short["max_abs_error"]) < 0.01 and short["clipped_torque_fraction"] == 0.0
    assert short["within_band_after_transient"] is None            # nothing after the 4 s transient


def test_capture_sensor_noise_reaches_the_demonstrations(tmp_path):
    from cli import stages

    result = invoke("capture", "draw", "-n", "1", "--seed", "2", "--sensor-noise", "1e-3", "-o",
                    str(tmp_path / "d.npz"), "--json")
    assert result.exit_code == 0, result.output
    written = DemoSet.load(tmp_path / "d.npz")
    expected = stages.capture("draw", 1, 2, sensor_noise=1e-3)
    assert written.positions[0].tobytes() == expected.positions[0].tobytes()
    assert written.positions[0].tobytes() != stages.capture("draw", 1, 2).positions[0].tobytes()


def test_fit_reports_the_smoothing_it_chose_and_can_fix_it(pour_files, tmp_path):
    """Issue 11: the fit summary (--json and text) names the derivative estimator, its window in
    seconds and the noise it estimated per DOF; --smoothing replaces it; a bad value exits 2."""
    smoothing = pour_files["fit"]["smoothing"]
    assert smoothing["method"] == "savgol-gcv"
    assert len(smoothing["window_s"]) == 7 and all(0 < w < 10 for w in smoothing["window_s"])
    # the simulated pour's encoders have 2e-4 rad of white noise (envs.demos_pour)
    assert all(1.5e-4 < n < 2.5e-4 for n in smoothing["noise_std"])
    assert pour_files["fit"]["bic_at_cap"] == [k == 6 for k in pour_files["fit"]["n_components"]]
    result = invoke("fit", str(pour_files["root"] / "demos.npz"), "-o", str(tmp_path / "m.npz"),
                    "--smoothing", "21", "--json", "-q")
    assert result.exit_code == 0, result.output
    fixed = json.loads(result.stdout)["smoothing"]
    assert fixed["method"] == "savgol" and fixed["window"] == [21.0] * 7
    assert DMPModel.load(tmp_path / "m.npz").smoothing_["method"] == "savgol"
    result = invoke("fit", str(pour_files["root"] / "demos.npz"), "-o", str(tmp_path / "s.npz"),
                    "--smoothing", "spline", "--json", "-q", "--max-components", "2")
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["smoothing"]["method"] == "spline-gcv"
    text = invoke("fit", str(pour_files["root"] / "demos.npz"), "-o", str(tmp_path / "t.npz"), "-q")
    assert "smoothing: savgol-gcv" in text.stdout and "window (s)" in text.stdout
    for bad in ("4", "12", "gcv", "-3"):
        result = invoke("fit", str(pour_files["root"] / "demos.npz"), "-o", str(tmp_path / "b.npz"),
                        "--smoothing", bad)
        assert result.exit_code == 2 and "smoothing must be auto" in result.stderr, result.output
        assert "Traceback" not in result.output and not (tmp_path / "b.npz").exists()


def test_the_command_line_defaults_are_the_librarys():
    """cli.main repeats the BIC defaults and the goal-cup methods (it imports only click at start-up):
    they must agree."""
    from cli import main
    from dmp_pipeline import models

    assert (main.DEFAULT_MAX_COMPONENTS, main.DEFAULT_BIC_PATIENCE) == (models.DEFAULT_MAX_COMPONENTS,
                                                                        models.DEFAULT_BIC_PATIENCE)
    assert GMMDMP().max_components == models.DEFAULT_MAX_COMPONENTS
    assert GMMDMP().bic_patience == models.DEFAULT_BIC_PATIENCE
    from envs.tasks import pour

    assert main.GOAL_CUP_METHODS == pour.GOAL_CUP_METHODS
    assert main.GOAL_CUP_METHODS[0] == pour.DEFAULT_GOAL_CUP_METHOD

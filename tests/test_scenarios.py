"""Scenario files: the bundled ones validate, every schema error names its key, overrides,
and each bundled scenario at reduced size achieves what the issue asks (pouring >= 90 %,
retargeted pouring >= 90 % into the other cup, drawing closer and smoother than the
demonstrations, the circle within +-0.04 rad after the first period)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cli import artifacts
from cli.run import run_scenario
from cli.scenario import (
    ScenarioError,
    apply_overrides,
    find_scenario,
    load_scenario,
    scenario_dir,
    validate_scenario,
)
from dmp_pipeline import DemoSet, Trajectory
from dmp_pipeline.models import DEFAULT_MAX_COMPONENTS, DMPModel

BUNDLED = ("pour", "pour_other_cup", "pour_noisy", "pour_table_map", "pour_baxter", "draw_sine", "draw_noisy",
           "draw_moved", "draw_baxter", "circle_payload")


def minimal(**changes) -> dict:
    raw = {"name": "x", "task": "pour", "cases": [{"name": "a"}]}
    raw.update(changes)
    return raw


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_scenarios_validate_and_are_documented(name):
    path = scenario_dir() / f"{name}.toml"
    scenario = load_scenario(path)
    assert scenario["name"] == name
    assert path.read_text().startswith("#")                       # documented at its top
    assert scenario["description"]
    for case in scenario["cases"]:
        assert case["controller"] in ("rbfnn", "no-nn", "computed-torque")


def test_the_scenarios_directory_holds_exactly_the_bundled_ones():
    assert sorted(p.stem for p in scenario_dir().glob("*.toml")) == sorted(BUNDLED)


def test_defaults_are_filled_in():
    scenario = validate_scenario(minimal())
    assert scenario["seed"] == 0
    assert scenario["capture"] == {"source": "simulated", "n_demos": 5, "arm": "left", "shape": "Sine",
                                   "files": []}
    assert scenario["fit"]["method"] == "gmm" and scenario["fit"]["max_components"] == DEFAULT_MAX_COMPONENTS
    case = scenario["cases"][0]
    assert case["trajectory"] == "reproduction" and case["env"] == "BaxterPour-v0"
    assert case["controller"] == "rbfnn" and case["expect"] == {}
    circle = validate_scenario({"name": "c", "task": "circle", "cases": [{"name": "a"}]})
    assert circle["cases"][0]["trajectory"] == "env-default" and circle["cases"][0]["env"] == "BaxterTrack-v0"


@pytest.mark.parametrize("raw, message", [
    (minimal(colour="red"), "colour: unknown key"),
    (minimal(capture={"n_demo": 3}), "capture.n_demo: unknown key"),
    (minimal(cases=[{"name": "a", "controler": "rbfnn"}]), "cases[0].controler: unknown key"),
    (minimal(cases=[{"name": "a", "expect": {"poured": 0.9}}]), "cases[0].expect.poured: unknown key"),
    (minimal(seed="zero"), "seed: must be an integer, got a string"),
    (minimal(seed=-1), "seed: must be in"),
    (minimal(capture={"n_demos": 0}), "capture.n_demos: must be in [1, 50], got 0"),
    (minimal(capture={"n_demos": 2.5}), "capture.n_demos: must be an integer"),
    (minimal(capture={"source": "video"}), "capture.source: must be one of simulated, csv, lasa"),
    (minimal(capture={"source": "csv"}), "capture.files: source 'csv' needs at least one file"),
    (minimal(fit={"method": "dnn"}), "fit.method: must be one of gmm, lwr"),
    (minimal(fit={"max_components": 100}), "fit.max_components: must be in [1, 50]"),
    (minimal(task="juggle"), "task: must be one of pour, draw, circle"),
    ({"task": "pour", "cases": [{"name": "a"}]}, "name: is required"),
    (minimal(name="Bad Name"), "name: must be lower-case"),
    (minimal(cases=[]), "cases: needs at least one"),
    (minimal(cases=[{"name": "a"}, {"name": "a"}]), "cases: names must be unique"),
    (minimal(cases=[{"name": "a", "controller": "pid"}]), "cases[0].controller: must be one of rbfnn"),
    (minimal(cases=[{"name": "a", "trajectory": "retarget-x"}]), "cases[0].trajectory: must be one of"),
    (minimal(cases=[{"name": "a", "payload": -1}]), "cases[0].payload: must be in [0, 10]"),
    (minimal(cases=[{"name": "a", "duration": 0}]), "cases[0].duration: must be in [0.1, 3600], got 0"),
    (minimal(cases=[{"name": "a", "duration": 3.0, "expect": {"within_band": True}}]),
     "cases[0].expect.within_band: is measured after the first 4 s; the case's duration is 3 s"),
    (minimal(capture={"files": ["a.csv"]}), "capture.files: applies to source = \"csv\" only"),
    (minimal(capture={"arm": "right"}), "capture.arm: applies to source = \"csv\" only"),
    (minimal(capture={"shape": "Sine"}), "capture.shape: applies to source = \"lasa\" only"),
    (minimal(task="draw", capture={"source": "lasa", "n_demos": 40}),
     "capture.n_demos: the LASA shape 'Sine' has"),
    (minimal(retarget=[{"name": "r", "goal_cup": [5.0, 5.0, -0.22]}]),
     "retarget[0].goal_cup: the cup is off the table"),
    (minimal(retarget=[{"name": "r", "duration": 0.05}]), "retarget[0].duration: must be in [0.1, 3600]"),
    (minimal(task="draw", retarget=[{"name": "r", "goal": [0.0] * 7}]), "retarget[0].goal: must be a list of 3"),
    (minimal(cases=[{"name": "a", "expect": {"poured_min": 1.5}}]), "cases[0].expect.poured_min: must be in"),
    (minimal(cases=[{"name": "a", "expect": {"within_band": 1}}]), "cases[0].expect.within_band: must be true"),
    (minimal(retarget=[{"name": "r", "goal": [0.0] * 6}]), "retarget[0].goal: must be a list of 7 numbers"),
    (minimal(retarget=[{"name": "r", "goal_xyz": [0, 0, 0], "goal_cup": [0, 0, 0]}]), "give one of goal"),
    (minimal(retarget=[{"goal": [0.0] * 7}]), "retarget[0].name: is required"),
    (minimal(task="draw", retarget=[{"name": "r", "goal_cup": [0, 0, 0]}]), "goal_cup: is only for the pour"),
    ({"name": "c", "task": "circle", "capture": {}, "cases": [{"name": "a"}]}, "capture: the circle task"),
    (minimal(cases={"name": "a"}), "cases: needs at least one"),
    (minimal(cases=[{"name": "a", "env": "CartPole-v1"}]), "cases[0].env: must be one of BaxterTrack-v0"),
    ({"name": "c", "task": "circle", "cases": [{"name": "a", "env": "BaxterPour-v0"}]},
     "cases[0].env: the circle task runs on BaxterTrack-v0"),
    (minimal(cases=[{"name": "a", "env": "BaxterTrack-v0", "expect": {"poured_min": 0.9}}]),
     "cases[0].expect.poured_min: is measured in BaxterPour-v0"),
    (minimal(task="draw", cases=[{"name": "a", "env": "BaxterTrack-v0", "expect": {"smoother_than_demos": True}}]),
     "cases[0].expect.smoother_than_demos: is measured in BaxterDraw-v0"),
    (minimal(cases=[{"name": "a", "env": "BaxterDraw-v0"}]), "cases[0].env: the pour task runs on BaxterPour-v0"),
    (minimal(retarget=[{"name": "r", "goal": [5.0, 0, 0, 0, 0, 0, 0]}]),
     "retarget[0].goal: left_s0 = 5 rad is outside its joint limits"),
    (minimal(cases=[{"name": "a", "env_options": {"reference": 1}}]),
     "cases[0].env_options.reference: set by the case's 'trajectory' key"),
    (minimal(capture={"source": "lasa"}), "capture.source: LASA handwriting gives drawing demonstrations"),
    (minimal(task="draw", capture={"source": "lasa", "shape": "Sinus"}), "capture.shape: unknown LASA shape"),
    (minimal(capture={"sensor_noise": 0.06}), "capture.sensor_noise: must be in [0, 0.05], got 0.06"),
    (minimal(task="draw", capture={"sensor_noise": 0.02}), "capture.sensor_noise: must be in [0, 0.01], got 0.02"),
    (minimal(capture={"sensor_noise": -1e-3}), "capture.sensor_noise: must be in [0, 0.05]"),
    (minimal(capture={"sensor_noise": "low"}), "capture.sensor_noise: must be a number"),
    (minimal(task="draw", capture={"source": "lasa", "sensor_noise": 1e-3}),
     "capture.sensor_noise: applies to source = \"simulated\" only"),
    (minimal(retarget=[{"name": "r", "move_to": [0.6, 0.2]}]),
     "retarget[0].move_to: places a task-space drawing motion (task draw, source simulated or lasa)"),
    (minimal(retarget=[{"name": "r", "heading_deg": 45.0}]), "retarget[0].heading_deg: places a task-space"),
    (minimal(task="draw", retarget=[{"name": "r", "move_to": [0.6]}]),
     "retarget[0].move_to: must be a list of 2 numbers, got 1 values"),
    (minimal(task="draw", retarget=[{"name": "r", "move_to": [0.6, "y"]}]),
     "retarget[0].move_to[1]: must be a number"),
    (minimal(task="draw", retarget=[{"name": "r", "heading_deg": 400}]),
     "retarget[0].heading_deg: must be in [-360, 360], got 400"),
    (minimal(task="draw", retarget=[{"name": "r", "heading_deg": "north"}]),
     "retarget[0].heading_deg: must be a number, got a string"),
])
def test_invalid_scenarios_name_the_key(raw, message):
    with pytest.raises(ScenarioError) as info:
        validate_scenario(raw, "s.toml")
    text = str(info.value)
    assert text.startswith("s.toml: ") and message in text, text
    assert "\n" not in text


def test_bad_files(tmp_path):
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(tmp_path / "missing.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("name = \n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(broken)
    bundled = ", ".join(sorted(BUNDLED))
    with pytest.raises(ScenarioError, match=f"bundled scenarios: {bundled}"):
        find_scenario("juggling")
    assert find_scenario(None).name == "pour.toml"
    assert find_scenario("draw_sine") == scenario_dir() / "draw_sine.toml"
    assert find_scenario("draw_sine.toml") == scenario_dir() / "draw_sine.toml"


def test_csv_files_given_with_set_resolve_against_the_current_directory(tmp_path, write_recorder_csv,
                                                                        monkeypatch):
    write_recorder_csv("rec.csv")
    (tmp_path / "scenarios").mkdir()
    path = tmp_path / "scenarios" / "real.toml"
    path.write_text('name = "real"\ntask = "pour"\n[capture]\nsource = "csv"\nfiles = ["../rec.csv"]\n'
                    '[[cases]]\nname = "a"\n')
    assert load_scenario(path)["capture"]["files"] == [str(path.parent / "../rec.csv")]
    monkeypatch.chdir(tmp_path)
    scenario = load_scenario(path, ['capture.files=["rec.csv"]'])
    assert scenario["capture"]["files"] == [str(tmp_path / "rec.csv")]


def test_csv_files_resolve_against_the_scenario_directory(tmp_path, write_recorder_csv):
    write_recorder_csv("a.csv")
    path = tmp_path / "real.toml"
    path.write_text('name = "real"\ntask = "pour"\n[capture]\nsource = "csv"\nfiles = ["a.csv"]\n'
                    '[[cases]]\nname = "a"\n')
    assert load_scenario(path)["capture"]["files"] == [str(tmp_path / "a.csv")]
    (tmp_path / "a.csv").unlink()
    with pytest.raises(ScenarioError, match=r"capture.files\[0\]: no such file .*a.csv"):
        load_scenario(path)


def test_an_override_that_breaks_the_scenario_is_named():
    with pytest.raises(ScenarioError, match=r"capture.n_demo: unknown key .*\(from --set capture.n_demo=3\)"):
        load_scenario(find_scenario("pour"), ["capture.n_demo=3"])
    with pytest.raises(ScenarioError, match=r"cases\[0\].duration: must be in .*\(from --set cases.\*.dur"):
        load_scenario(find_scenario("circle_payload"), ["cases.*.duration=0"])
    # an override is named only for its own key
    with pytest.raises(ScenarioError) as info:
        load_scenario(find_scenario("circle_payload"), ["cases.*.duration=5", "cases.0.controller=pid"])
    assert str(info.value).endswith("(from --set cases.0.controller=pid)")


@pytest.mark.parametrize("options, message", [
    ({"cup_poss": [0.8, 0.2, -0.22]}, "cases[0].env_options: unknown reset option(s) 'cup_poss'"),
    ({"cup_pos": [0.815, 0.195]}, "cases[0].env_options: option 'cup_pos' must have shape (3,)"),
])
def test_environment_options_are_checked_before_any_work(tmp_path, options, message):
    scenario = validate_scenario(minimal(cases=[{"name": "a", "env_options": options}]))
    with pytest.raises(ScenarioError) as info:
        run_scenario(scenario, tmp_path, scenario_file="s.toml")
    assert str(info.value).startswith("s.toml: ") and message in str(info.value)
    assert not list(tmp_path.iterdir())                              # no run directory


def test_a_drawing_target_off_the_paper_is_refused_before_any_work(tmp_path):
    off_paper = {"target_start": [0.70, 0.15], "target_heading_deg": 30}
    scenario = validate_scenario({"name": "off", "task": "draw", "cases": [
        {"name": "a", "env": "BaxterDraw-v0", "env_options": off_paper}]})
    with pytest.raises(ScenarioError) as info:
        run_scenario(scenario, tmp_path, scenario_file="s.toml")
    assert str(info.value).startswith("s.toml: cases[0].env_options: options 'target_start' = (0.7, 0.15) m and "
                                      "'target_heading_deg' = 30: the target curve leaves the paper")
    assert not list(tmp_path.iterdir())                              # no run directory


def test_a_failure_while_writing_the_metrics_marks_the_run_failed(tmp_path, monkeypatch):
    write = artifacts.write_json_atomic

    def failing(path, value):
        if Path(path).name == artifacts.METRICS:
            raise OSError(28, "No space left on device")
        write(path, value)

    monkeypatch.setattr(artifacts, "write_json_atomic", failing)
    scenario = validate_scenario({"name": "full", "task": "circle", "cases": [{"name": "a", "duration": 0.2}]})
    with pytest.raises(OSError):
        run_scenario(scenario, tmp_path)
    (run_dir,) = tmp_path.iterdir()
    manifest = json.loads((run_dir / artifacts.MANIFEST).read_text())
    assert manifest["status"] == "failed" and "No space left" in manifest["error"]
    assert "metrics" not in manifest["artifacts"]


def test_a_stage_error_names_the_scenario_key(tmp_path, monkeypatch):
    from cli import stages
    from envs.robot import DEFAULT_Q_INIT, JOINT_NAMES

    def small_motions(*args, **kwargs) -> DemoSet:
        """Two short joint motions near Baxter's default posture (instead of simulated pours)."""
        s = np.linspace(0.0, 1.0, 200)[:, None]
        return DemoSet.from_arrays([np.asarray(DEFAULT_Q_INIT) + 0.1 * s * (1 + 0.1 * i) for i in range(2)],
                                   dt=0.01, names=JOINT_NAMES)

    monkeypatch.setattr(stages, "capture", small_motions)
    scenario = validate_scenario(minimal(retarget=[{"name": "far", "goal_xyz": [3.0, 3.0, 3.0]}],
                                         fit={"n_components": 2}))
    with pytest.raises(stages.StageError, match=r"^retarget\[0\]: goal-xyz \[3.0, 3.0, 3.0\] is out of reach"):
        run_scenario(scenario, tmp_path)
    (run_dir,) = tmp_path.iterdir()
    manifest = json.loads((run_dir / artifacts.MANIFEST).read_text())
    assert manifest["status"] == "failed" and "retarget[0]" in manifest["error"]
    assert set(manifest["artifacts"]) >= {"demos", "model"}           # what was written is listed


def test_overrides():
    raw = minimal(cases=[{"name": "a"}, {"name": "b"}])
    out = apply_overrides(raw, ["capture.n_demos=3", "cases.*.duration=2.5", "cases.1.controller=no-nn",
                                'fit.method="lwr"', "seed=7"])
    assert out["capture"]["n_demos"] == 3 and out["seed"] == 7 and out["fit"]["method"] == "lwr"
    assert [c["duration"] for c in out["cases"]] == [2.5, 2.5]
    assert out["cases"][1]["controller"] == "no-nn"
    assert "capture" not in raw                                       # the input is not changed
    for bad, message in [("capture", "expected KEY=VALUE"), ("cases.5.duration=1", "no list entry '5'"),
                         ("name.x=1", "'x' is not inside a table")]:
        with pytest.raises(ScenarioError, match=message):
            apply_overrides(raw, [bad])


# ----------------------------------------------------------------------------- reduced-size runs
def _run(name: str, overrides: list[str], tmp_path: Path) -> dict:
    scenario = load_scenario(find_scenario(name), overrides)
    outcome = run_scenario(scenario, tmp_path / "runs")
    run_dir = outcome["run_dir"]
    manifest = json.loads((run_dir / artifacts.MANIFEST).read_text())
    assert manifest["status"] == "complete" and manifest["passed"] is outcome["passed"]
    assert manifest["scenario"] == json.loads(json.dumps(scenario))
    assert manifest["packages"]["numpy"] == np.__version__
    assert run_dir.name.startswith(f"{scenario['name']}-")
    metrics = json.loads((run_dir / artifacts.METRICS).read_text())
    assert metrics["passed"] is outcome["passed"]
    assert (run_dir / artifacts.RECORDING).stat().st_size > 0
    assert not list(run_dir.rglob(".*.tmp"))
    return {"run_dir": run_dir, "manifest": manifest, "metrics": metrics}


def test_pour_other_cup_at_reduced_size(tmp_path):
    result = _run("pour_other_cup", ["capture.n_demos=3"], tmp_path)
    metrics, run_dir, manifest = result["metrics"], result["run_dir"], result["manifest"]
    assert metrics["passed"], metrics["checks"]
    cases = metrics["cases"]
    assert cases["reproduction"]["task"]["poured"] >= 0.9
    assert cases["other-cup"]["task"]["poured"] >= 0.9
    assert cases["other-cup-not-retargeted"]["task"]["poured"] < 0.5     # the goal matters
    # every artefact is loadable by the next stage
    demos = DemoSet.load(run_dir / manifest["artifacts"]["demos"])
    assert demos.n_demos == 3 and demos.n_dof == 7
    model = DMPModel.load(run_dir / manifest["artifacts"]["model"])
    retargeted = Trajectory.load(run_dir / manifest["artifacts"]["references"]["retarget-other-cup"])
    reproduction = Trajectory.load(run_dir / manifest["artifacts"]["references"]["reproduction"])
    assert retargeted.q[-1, 0] < model.goal_[0] - 0.2                     # s0 turned towards the other cup
    np.testing.assert_allclose(reproduction.q[-1], model.goal_, atol=1e-9)
    series = artifacts.load_tracking(run_dir / manifest["artifacts"]["tracking"]["other-cup"])
    assert series["body_pos"].shape[0] > 50 and series["q"].shape[1] == 7


def test_draw_sine_at_reduced_size(tmp_path):
    result = _run("draw_sine", ["capture.n_demos=3"], tmp_path)
    metrics = result["metrics"]
    assert metrics["passed"], metrics["checks"]
    task = metrics["cases"]["drawing"]["task"]
    assert task["ink_error"] < metrics["demos"]["demo_ink_error"]
    assert task["drawn_jerk"] < metrics["demos"]["demo_jerk"]
    assert metrics["fit"]["space"] == "task" and metrics["fit"]["names"] == ["x", "y", "z"]
    references = result["manifest"]["artifacts"]["references"]
    assert Trajectory.load(result["run_dir"] / references["reproduction"]).n_dof == 7
    series = artifacts.load_tracking(result["run_dir"] / result["manifest"]["artifacts"]["tracking"]["drawing"])
    assert series["ink"].shape[1] == 2 and len(series["ink"]) > 100


def test_draw_moved_at_reduced_size(tmp_path):
    """Three demos; the not-moved reproduction only for 0.5 s (enough to see it draw elsewhere)."""
    scenario = load_scenario(find_scenario("draw_moved"))
    (moved,) = scenario["retarget"]
    placement = {"target_start": moved["move_to"], "target_heading_deg": moved["heading_deg"]}
    assert all(case["env_options"] == placement for case in scenario["cases"])    # retarget and target agree
    result = _run("draw_moved", ["capture.n_demos=3", "cases.1.duration=0.5"], tmp_path)
    metrics = result["metrics"]
    assert metrics["passed"], metrics["checks"]
    drawn = metrics["cases"]["drawing-moved"]["task"]
    assert drawn["target_start"] == moved["move_to"] and drawn["target_heading_deg"] == moved["heading_deg"]
    assert drawn["ink_error"] < metrics["demos"]["demo_ink_error"] and drawn["ink_coverage"] > 0.95
    assert metrics["cases"]["not-moved"]["task"]["ink_coverage"] < 0.1              # the place matters
    motion = Trajectory.load(result["run_dir"] / result["manifest"]["artifacts"]["trajectories"]["retarget-moved"])
    np.testing.assert_allclose(motion.q[0, :2], moved["move_to"], atol=1e-12)
    chord = motion.q[-1, :2] - motion.q[0, :2]
    assert np.degrees(np.arctan2(chord[1], chord[0])) == pytest.approx(moved["heading_deg"], abs=0.05)


# draw_noisy runs at its full size (five demos, about 12 s): with three demos its 0.1 mm pen
# noise already fails the ink check (3.5 mm against the demos' 1.7 mm; draw_sine passes with three)
@pytest.mark.parametrize("name, noise, overrides", [("pour_noisy", 2e-3, ["capture.n_demos=3"]),
                                                    ("draw_noisy", 1e-4, [])])
def test_noisy_scenarios_at_reduced_size(tmp_path, name, noise, overrides):
    assert load_scenario(find_scenario(name))["capture"]["sensor_noise"] == noise
    result = _run(name, overrides, tmp_path)
    metrics = result["metrics"]
    assert metrics["passed"], metrics["checks"]


def test_sensor_noise_changes_the_demonstrations_deterministically():
    from cli import stages

    def raw(demos: DemoSet) -> bytes:
        return b"".join(q.tobytes() for q in demos.positions)

    pour_default = raw(stages.capture("pour", 1, 3))
    assert raw(stages.capture("pour", 1, 3, sensor_noise=2e-4)) == pour_default   # the default, explicitly
    assert raw(stages.capture("pour", 1, 3, sensor_noise=0.0)) != pour_default
    noisy = raw(stages.capture("pour", 1, 3, sensor_noise=2e-3))
    assert noisy != pour_default and raw(stages.capture("pour", 1, 3, sensor_noise=2e-3)) == noisy
    draw_default = stages.capture("draw", 1, 3)
    assert raw(stages.capture("draw", 1, 3, sensor_noise=0.0)) == raw(draw_default)   # no extra noise
    first, second = (stages.capture("draw", 1, 3, sensor_noise=1e-3) for _ in range(2))
    assert raw(first) == raw(second) != raw(draw_default)
    added = first.positions[0] - draw_default.positions[0]
    assert 0.8e-3 < added.std() < 1.2e-3                                           # m, white, per axis
    assert raw(stages.capture("draw", 1, 4, sensor_noise=1e-3)) != raw(first)


@pytest.mark.parametrize("task, value, message", [
    ("pour", -1, "sensor_noise (pour: encoder noise std) must be a number of rad in [0, 0.05], got -1"),
    ("pour", 0.06, "sensor_noise (pour: encoder noise std) must be a number of rad in [0, 0.05], got 0.06"),
    ("draw", 0.02, "sensor_noise (draw: tool-point position noise std) must be a number of m in [0, 0.01], "
                   "got 0.02"),
    ("draw", float("nan"), "must be a number of m in [0, 0.01], got nan"),
    ("draw", "1mm", "must be a number of m in [0, 0.01], got '1mm'"),
])
def test_sensor_noise_out_of_bounds_is_refused(task, value, message):
    from cli import stages

    with pytest.raises(stages.StageError) as info:
        stages.capture(task, 1, 0, sensor_noise=value)
    assert message in str(info.value) and "\n" not in str(info.value)
    with pytest.raises(stages.StageError, match="applies to simulated demonstrations only"):
        stages.capture("draw", 1, source="lasa", sensor_noise=1e-3)


def test_circle_payload_at_reduced_size(tmp_path):
    result = _run("circle_payload", ["cases.*.duration=5.0"], tmp_path)
    metrics = result["metrics"]
    assert metrics["passed"], metrics["checks"]
    rbfnn, no_nn = metrics["cases"]["rbfnn"], metrics["cases"]["no-nn"]
    assert max(rbfnn["max_abs_error_after_transient"]) <= 0.04
    assert max(rbfnn["max_abs_error_after_transient"]) < max(no_nn["max_abs_error_after_transient"])
    assert rbfnn["payload_mass"] == pytest.approx(0.94)
    assert [(c["case"], c["check"]) for c in metrics["checks"]] == [("rbfnn", "within_band"),
                                                                    ("rbfnn-baxter", "within_band")]
    # under the baxter actuation preset (designed gains and learning rates): inside the band, and
    # learning beats no learning on s1, the joint that holds most of the payload
    baxter, no_nn_baxter = metrics["cases"]["rbfnn-baxter"], metrics["cases"]["no-nn-baxter"]
    assert max(baxter["max_abs_error_after_transient"]) <= 0.04
    assert baxter["max_abs_error_after_transient"][1] < no_nn_baxter["max_abs_error_after_transient"][1]


def test_the_same_seed_gives_the_same_run(tmp_path):
    scenario = load_scenario(find_scenario("draw_sine"), ["capture.n_demos=2", "cases.*.duration=1.0"])
    first = run_scenario(scenario, tmp_path / "a")["metrics"]
    second = run_scenario(scenario, tmp_path / "b")["metrics"]
    for metrics in (first, second):
        for case in metrics["cases"].values():
            del case["wall_time"], case["real_time_factor"]
    assert json.dumps(artifacts.to_jsonable(first)) == json.dumps(artifacts.to_jsonable(second))


def test_a_failing_check_is_reported_not_hidden(tmp_path):
    scenario = validate_scenario({"name": "strict", "task": "circle", "cases": [
        {"name": "no-nn", "controller": "no-nn", "payload": 0.94, "duration": 4.5,
         "expect": {"within_band": False}}]})
    outcome = run_scenario(scenario, tmp_path)
    assert outcome["passed"] is False
    check = outcome["metrics"]["checks"][0]
    assert check["check"] == "within_band" and check["passed"] is False and check["value"] < check["threshold"]


def test_an_interrupted_run_is_marked_failed_and_leaves_only_complete_files(tmp_path, monkeypatch):
    from cli import stages

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(stages, "track", interrupted)
    scenario = validate_scenario({"name": "cut", "task": "circle", "cases": [{"name": "a", "duration": 1.0}]})
    with pytest.raises(KeyboardInterrupt):
        run_scenario(scenario, tmp_path)
    (run_dir,) = tmp_path.iterdir()
    manifest = json.loads((run_dir / artifacts.MANIFEST).read_text())
    assert manifest["status"] == "failed" and "KeyboardInterrupt" in manifest["error"]
    assert not (run_dir / artifacts.METRICS).exists()
    assert not (run_dir / artifacts.RECORDING).exists()
    assert not list(run_dir.rglob(".*.tmp"))


def test_fit_smoothing_key_fixes_the_derivative_estimator():
    assert load_scenario(find_scenario("pour"))["fit"]["smoothing"] is None        # the demos' own
    assert load_scenario(find_scenario("pour"), ['fit.smoothing="spline"'])["fit"]["smoothing"] == "spline"
    assert load_scenario(find_scenario("pour"), ["fit.smoothing=21"])["fit"]["smoothing"] == 21
    assert load_scenario(find_scenario("pour"), ['fit.smoothing="auto"'])["fit"]["smoothing"] == "auto"
    with pytest.raises(ScenarioError, match=r"fit.smoothing: smoothing must be auto .*got 20"):
        load_scenario(find_scenario("pour"), ["fit.smoothing=20"])

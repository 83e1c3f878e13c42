"""Issue 15: what a person sees first in a recording: the comparison view, the task's outcome,
the summary, the run's properties and stage log, one meaning per timeline, nothing empty."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
import pyarrow as pa
import rerun as rr

from cli.recording import CASE_COLORS, RunRecording


def _series(error_scale: float, learning: bool, n: int = 500) -> dict:
    """A tracking series of 7 joints over 5 s with errors of about ``error_scale`` rad."""
    t = np.linspace(0.0, 5.0, n)
    rng = np.random.default_rng(0)
    q_ref = np.column_stack([np.sin(t + j) for j in range(7)])
    error = error_scale * np.column_stack([np.sin(3 * t + j) for j in range(7)])
    error[t < 0.5] *= 20.0                                   # the transient, off the readable range
    compensation = rng.normal(size=(n, 7)) if learning else np.zeros((n, 7))
    return {"t": t, "q": q_ref + error, "q_ref": q_ref, "error": error, "delta": 0.04 + 0.16 * np.exp(-t),
            "tau": rng.normal(size=(n, 7)), "compensation": compensation,
            "w_g_column_norms": np.abs(compensation) if learning else np.zeros((n, 7)),
            "tool_pos": rng.normal(size=(n, 3)), "progress_poured": np.clip(t / 5.0, 0, 1)}


def _record(path: Path) -> RunRecording:
    recording = RunRecording(path, application_id="baxter-lfd-pour", recording_name="views")
    recording.log_tracking("rbfnn", _series(0.002, True))
    recording.log_tracking("no-nn", _series(0.02, False))
    recording.log_text("summary", "| case | max |e| |\n|---|---|\n| rbfnn | 2 |\n| no-nn | 20 |")
    recording.log_properties({"scenario": "pour", "seed": 3, "passed": True, "skipped": None})
    recording.log_event("capture: 5 demonstrations (1.2 s)")
    recording.log_event("a warning", level="WARN")
    return recording


def _entities(path: Path) -> dict[str, list]:
    chunks: dict[str, list] = defaultdict(list)
    for chunk in rr.chunk.RrdReader(path).stream():
        chunks[chunk.entity_path.lstrip("/")].append(chunk)
    return chunks


def test_the_first_tab_compares_the_cases_at_a_readable_range(tmp_path):
    recording = _record(tmp_path / "views.rrd")
    blueprint_tabs = recording._blueprint()
    compare = recording._comparison_tab()
    recording.close()
    assert compare.name == "compare"
    views = compare.contents
    errors = [view for view in views if str(view.name).startswith("e ")]
    assert len(errors) == 7
    s1 = errors[1]
    contents = [str(c) for c in s1.contents]
    assert any("tracking/rbfnn/s1/error" in c for c in contents)
    assert any("tracking/no-nn/s1/error" in c for c in contents)
    assert any("envelope" in c for c in contents)
    # the y-range shows the larger case's error after the transient, not the envelope's 0.2 rad
    (low, high), = np.asarray(s1.properties["ScalarAxis"].range.as_arrow_array().to_pylist())
    assert 0.02 < high < 0.03 and low == -high
    progress = [view for view in views if "poured" in str(view.name)]
    assert len(progress) == 1 and len(progress[0].contents) == 2
    assert any("summary" in str(view.name) for view in views)
    plots = blueprint_tabs.root_container                                # no scene: the plots' tabs only
    assert plots.name == "plots" and plots.contents[0].name == "compare"  # the first screen


def test_empty_nn_plots_are_not_logged_and_errors_take_the_case_colour(tmp_path):
    path = tmp_path / "views.rrd"
    _record(path).close()
    chunks = _entities(path)
    assert "tracking/rbfnn/compensation" in chunks and "tracking/rbfnn/w_g_column_norms" in chunks
    assert "tracking/no-nn/compensation" not in chunks and "tracking/no-nn/w_g_column_norms" not in chunks
    assert "tracking/no-nn/progress/poured" in chunks
    colors = {}
    for case in ("rbfnn", "no-nn"):
        for chunk in chunks[f"tracking/{case}/s0/error"]:
            batch = chunk.to_record_batch()
            for name in batch.schema.names:
                if name.endswith(":colors"):
                    colors[case] = batch.column(name).flatten().to_pylist()[0]
    expected = [int.from_bytes(bytes([*c, 255]), "big") for c in CASE_COLORS[:2]]
    assert [colors["rbfnn"], colors["no-nn"]] == expected


def test_properties_and_the_stage_log_read_back(tmp_path):
    path = tmp_path / "views.rrd"
    _record(path).close()
    chunks = _entities(path)
    batch = chunks["__properties/run"][0].to_record_batch()            # rerun's recording properties
    values = {name: batch.column(name).flatten().to_pylist()[0] for name in batch.schema.names
              if not name.startswith("rerun.")}
    assert values.get("scenario") == "pour" and values.get("seed") == 3 and values.get("passed") is True
    assert "skipped" not in values
    log = chunks["log/stages"]
    texts, levels, ticks = [], [], []
    for chunk in log:
        batch = chunk.to_record_batch()
        texts += batch.column("TextLog:text").flatten().to_pylist()
        levels += batch.column("TextLog:level").flatten().to_pylist()
        ticks += batch.column("event").cast(pa.int64()).to_pylist()
    assert texts == ["capture: 5 demonstrations (1.2 s)", "a warning"] and levels == ["INFO", "WARN"]
    assert ticks == [1, 2] and all("time" not in c.to_record_batch().schema.names for c in log)


def test_a_scenario_run_records_its_kind_properties_stages_and_a_markdown_summary(tmp_path):
    from cli.run import run_scenario
    from cli.scenario import validate_scenario

    scenario = validate_scenario({"name": "tiny", "task": "circle", "seed": 2, "cases": [
        {"name": "rbfnn", "controller": "rbfnn", "payload": 0.94, "duration": 4.2,
         "expect": {"within_band": True}},
        {"name": "no-nn", "controller": "no-nn", "payload": 0.94, "duration": 1.0}]})
    outcome = run_scenario(scenario, tmp_path)
    path = outcome["run_dir"] / "run.rrd"
    reader = rr.chunk.RrdReader(path)
    assert [store.application_id for store in reader.recordings()] == ["baxter-lfd-circle"]
    chunks = _entities(path)
    batch = chunks["__properties/run"][0].to_record_batch()
    values = {name: batch.column(name).flatten().to_pylist()[0] for name in batch.schema.names
              if not name.startswith("rerun.")}
    assert values["scenario"] == "tiny" and values["seed"] == 2 and values["passed"] is outcome["passed"]
    assert values["cases"] == "rbfnn (rbfnn), no-nn (no-nn)" and values["actuation"] == "ideal"
    assert values["check rbfnn.within_band"].startswith(("pass", "FAIL"))
    texts = [t for chunk in chunks["log/stages"] for t in chunk.to_record_batch().column("TextLog:text")
             .flatten().to_pylist()]
    assert any(text.startswith("track: rbfnn") and text.endswith(" s)") for text in texts)
    assert texts[-1].startswith("done in ")
    summary = chunks["text/summary"][0].to_record_batch().column("TextDocument:text").flatten().to_pylist()[0]
    assert summary.startswith("| case | controller |") and "\n|---|" in summary and "| rbfnn | rbfnn |" in summary


def test_a_filmed_run_has_its_video_in_the_recording_and_the_first_screen(tmp_path):
    """``run --video``: video/<case>.mp4 in the run directory and an AssetVideo in run.rrd."""
    from cli.run import run_scenario
    from cli.scenario import validate_scenario
    from cli.video import video_unavailable

    assert video_unavailable() is None, video_unavailable()     # CI has the encoder and EGL
    scenario = validate_scenario({"name": "filmed", "task": "circle", "cases": [
        {"name": "rbfnn", "controller": "rbfnn", "payload": 0.94, "duration": 0.6}]})
    outcome = run_scenario(scenario, tmp_path, video=True)
    run_dir = outcome["run_dir"]
    assert (run_dir / "video" / "rbfnn.mp4").stat().st_size > 1000
    chunks = _entities(run_dir / "run.rrd")
    names = {name for chunk in chunks["video/rbfnn"] for name in chunk.to_record_batch().schema.names}
    assert any(name.startswith("AssetVideo:") for name in names)
    assert any(name.startswith("VideoFrameReference:") for name in names)


def test_view_serves_a_run_and_connect_checks_its_url(tmp_path):
    import pytest
    from click.testing import CliRunner

    from cli.main import cli
    from dmp_pipeline.errors import InvalidInputError

    path = tmp_path / "views.rrd"
    _record(path).close()
    runner = CliRunner()
    result = runner.invoke(cli, ["view", str(path), "--print-command", "--port", "9911", "--web-port", "9912"])
    assert result.exit_code == 0, result.output
    command = result.output.split()
    assert command[1] == "--serve-web" and command[-1] == str(path) and "9911" in command and "9912" in command
    missing = runner.invoke(cli, ["view", str(tmp_path / "nothing")])
    assert missing.exit_code == 2 and "no recording at" in missing.output and "Traceback" not in missing.output
    with pytest.raises(InvalidInputError, match="rerun\\+http://HOST"):
        RunRecording(None, connect="http://elsewhere:9876")
    bad = runner.invoke(cli, ["run", "pour", "--connect", "localhost:9876"])
    assert bad.exit_code == 2 and "viewer URL" in bad.output


def _views(container) -> list:
    """Every view in a blueprint container (recursively)."""
    found = []
    for item in getattr(container, "contents", None) or []:
        if hasattr(item, "class_identifier"):
            found.append(item)
        else:
            found += _views(item)
    return found


def test_no_view_of_a_run_is_empty(tmp_path):
    """Every view of a real run's default blueprint shows at least one logged entity."""
    from cli.recording import RunRecording as Recording
    from cli.run import run_scenario
    from cli.scenario import find_scenario, load_scenario

    sent = {}
    original = Recording.send_blueprint

    def keep(self):
        sent["blueprint"] = self._blueprint()
        return original(self)

    Recording.send_blueprint = keep
    try:
        scenario = load_scenario(find_scenario("pour"), ["capture.n_demos=2"])
        outcome = run_scenario(scenario, tmp_path)
    finally:
        Recording.send_blueprint = original
    logged = set(_entities(outcome["run_dir"] / "run.rrd"))
    root = sent["blueprint"].root_container
    views = _views(root)
    assert len(views) > 10
    for view in views:
        patterns = [str(c) for c in (view.contents if isinstance(view.contents, list) else [view.contents])]
        origin = str(view.origin).strip("/")
        wanted = [p.replace("$origin", origin).strip("/").removesuffix("/**").lstrip("+ ") for p in patterns]
        hit = any(entity == w or entity.startswith(w + "/") or (w == "" and entity) for w in wanted
                  for entity in logged)
        assert hit, (view.name, wanted)


def test_warnings_during_a_run_go_to_the_stage_log(tmp_path):
    import warnings

    from cli.run import _warnings_logged

    path = tmp_path / "warned.rrd"
    recording = RunRecording(path)
    shown = []
    previous = warnings.showwarning
    warnings.showwarning = lambda message, *args, **kwargs: shown.append(str(message))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always")
            with _warnings_logged(recording):
                warnings.warn("BIC chose the cap\n of 30", UserWarning, stacklevel=1)
    finally:
        warnings.showwarning = previous
    recording.close()
    assert shown == ["BIC chose the cap\n of 30"]                           # still shown as before
    batch = _entities(path)["log/stages"][0].to_record_batch()
    assert batch.column("TextLog:text").flatten().to_pylist() == ["warning: BIC chose the cap of 30"]
    assert batch.column("TextLog:level").flatten().to_pylist() == ["WARN"]

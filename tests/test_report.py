"""``baxter-lfd report``: the figures :func:`cli.report.make_report` draws from a run directory."""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from cli import artifacts
from cli.report import MATPLOTLIB_HINT, load_run, make_report
from dmp_pipeline import DemoSet, InvalidInputError, Trajectory
from dmp_pipeline.control import Envelope, EpisodeLog, tracking_metrics
from envs.evaluate import TrackingResult

needs_matplotlib = pytest.mark.skipif(importlib.util.find_spec("matplotlib") is None,
                                      reason="needs the plots extra (matplotlib)")
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
TRACKING_FIGURES = {"fig06_tracking_rbfnn.png", "fig06_tracking_no-nn.png", "fig07_errors.png",
                    "fig08_nn_rbfnn.png"}
MOTION_FIGURES = {"fig10_reproduction.png", "fig11_generalisation.png"}


def assert_real_png(path: Path) -> None:
    """``path`` is a PNG (signature) whose pixels are not all one colour."""
    from matplotlib.image import imread

    assert path.read_bytes()[:8] == PNG_SIGNATURE, path
    pixels = imread(path)
    assert pixels.ndim == 3 and pixels.shape[0] > 100 and pixels.shape[1] > 200, (path, pixels.shape)
    assert float(pixels[..., :3].var()) > 1e-3, f"{path.name} looks blank"


def copy_run(small_run_dir: Path, tmp_path: Path) -> Path:
    """A writable copy of the session's read-only run directory."""
    return Path(shutil.copytree(small_run_dir, tmp_path / small_run_dir.name))


def edit_manifest(run_dir: Path, edit) -> None:
    path = run_dir / artifacts.MANIFEST
    manifest = json.loads(path.read_text())
    edit(manifest)
    artifacts.write_json_atomic(path, manifest)


# ----------------------------------------------------------------------------- a tracking + motion run
@pytest.fixture(scope="module")
def report(small_run_dir, tmp_path_factory) -> list[Path]:
    """The report of a copy of the small run (the fixture is read-only), in its default folder."""
    return make_report(copy_run(small_run_dir, tmp_path_factory.mktemp("copy")), dpi=80)


@needs_matplotlib
def test_report_writes_every_figure_the_run_allows(report):
    assert {p.name for p in report} == TRACKING_FIGURES | MOTION_FIGURES
    for path in report:
        assert_real_png(path)


@needs_matplotlib
def test_nn_figure_only_for_the_case_that_learns(report):
    names = {p.name for p in report}
    assert "fig08_nn_rbfnn.png" in names
    assert "fig08_nn_no-nn.png" not in names        # weights held at zero: no NN torque to show


@needs_matplotlib
def test_report_leaves_no_temporary_files(report):
    folder = report[0].parent
    assert sorted(p.name for p in folder.iterdir()) == sorted(p.name for p in report)


@needs_matplotlib
def test_default_output_is_the_run_report_folder(report):
    run_dir = report[0].parent.parent
    assert (run_dir / artifacts.MANIFEST).is_file()
    assert all(p.parent == run_dir / artifacts.REPORT for p in report)


@needs_matplotlib
def test_a_run_without_retargets_or_tracking_gets_the_figures_it_can(small_run_dir, tmp_path):
    run_dir = copy_run(small_run_dir, tmp_path)
    (run_dir / artifacts.TRAJECTORIES / "retarget-goal.npz").unlink()      # listed, but missing

    def drop_tracking(manifest):
        del manifest["artifacts"]["tracking"]

    edit_manifest(run_dir, drop_tracking)
    written = make_report(run_dir, tmp_path / "out", dpi=60)
    assert [p.name for p in written] == ["fig10_reproduction.png"]
    assert_real_png(written[0])


# ----------------------------------------------------------------------------- a drawing run
def sinusoid_paths(n: int = 3, samples: int = 120) -> list[np.ndarray]:
    """``n`` wobbly task-space drawings of the target sinusoid: (samples, 3) x, y, z in m."""
    rng = np.random.default_rng(0)
    s = np.linspace(0.0, 1.0, samples)
    y = 0.10 + 0.20 * s ** 2 * (3 - 2 * s)
    paths = []
    for _ in range(n):
        wobble = 0.002 * np.sin(2 * np.pi * (s * rng.uniform(1, 3) + rng.uniform()))
        x = 0.65 + rng.uniform(0.026, 0.034) * np.sin(2 * np.pi * (y - 0.10) / 0.20) + wobble * np.sin(np.pi * s)
        paths.append(np.column_stack([x, y, np.full(samples, -0.12)]))
    return paths


def tracking_series(samples: int = 50, n: int = 7) -> TrackingResult:
    """A small stand-in for an ``evaluate_tracking`` result of an adaptive controller on the drawing."""
    t = np.linspace(0.0, 2.0, samples)
    q_ref = 0.3 * np.sin(t[:, None] + np.arange(n))
    error = 2e-3 * np.exp(-t)[:, None] * np.cos(3 * t[:, None] + np.arange(n))
    learning = (1 - np.exp(-t))[:, None] * np.linspace(-3, 1, n)
    y = np.linspace(0.10, 0.30, 200)
    ink = np.column_stack([0.65 + 0.031 * np.sin(2 * np.pi * (y - 0.10) / 0.20), y])
    log = EpisodeLog(dt=float(t[1] - t[0]), error=error, torque=learning[:-1], t=t, q=q_ref + error, q_ref=q_ref,
                     tau=learning, compensation=learning, w_g_column_norms=np.abs(learning),
                     final_w_g_column_norms=np.abs(learning[-1]), clipped_per_joint=np.zeros(n, dtype=int),
                     extras={"tool_pos": np.zeros((samples, 3))})
    return TrackingResult(controller="rbfnn", adaptive=True, env_id="BaxterDraw-v0", seed=0, payload_mass=0.0,
                          log=log, metrics=tracking_metrics(log), envelope=Envelope(),
                          task={"ink": ink, "ink_error": 0.0007})


def build_draw_run(directory: Path) -> Path:
    """A minimal drawing run: task-space demos, a task-space reproduction, one tracking case."""
    (directory / artifacts.TRAJECTORIES).mkdir(parents=True)
    (directory / artifacts.TRACKING).mkdir()
    paths = sinusoid_paths()
    DemoSet.from_arrays(paths, dt=0.05, space="task").save(directory / artifacts.DEMOS)
    mean = np.mean(paths, axis=0)
    zeros = np.zeros_like(mean)
    Trajectory(np.arange(len(mean)) * 0.05, mean, zeros, zeros, space="task").save(
        directory / artifacts.TRAJECTORIES / "reproduction.npz")
    result = tracking_series()
    artifacts.save_tracking(directory / artifacts.TRACKING / "rbfnn.npz", result)
    manifest = {"format": artifacts.RUN_FORMAT, "version": 1, "status": "complete",
                "scenario": {"name": "draw-mini", "task": "draw"},
                "artifacts": {"demos": artifacts.DEMOS,
                              "trajectories": {"reproduction": f"{artifacts.TRAJECTORIES}/reproduction.npz"},
                              "tracking": {"rbfnn": f"{artifacts.TRACKING}/rbfnn.npz"}}}
    artifacts.write_json_atomic(directory / artifacts.MANIFEST, manifest)
    artifacts.write_json_atomic(directory / artifacts.METRICS,
                                {"cases": {"rbfnn": artifacts.tracking_summary(result)}})
    return directory


@needs_matplotlib
def test_drawing_run_gets_the_drawing_figure(tmp_path):
    run_dir = build_draw_run(tmp_path / "draw-mini-20260101-000000")
    written = {p.name: p for p in make_report(run_dir, tmp_path / "out", dpi=60)}
    assert set(written) == {"fig06_tracking_rbfnn.png", "fig07_errors.png", "fig08_nn_rbfnn.png",
                            "fig10_reproduction.png", "fig15_drawing.png"}
    for path in written.values():
        assert_real_png(path)


@needs_matplotlib
def test_drawing_legend_uses_the_recorded_ink_error(tmp_path):
    from cli.report import _ink_error

    run = load_run(build_draw_run(tmp_path / "draw"))
    ink = run.tracking["rbfnn"]["ink"]
    assert ink.shape == (200, 2)
    assert _ink_error(run, "rbfnn", ink) == pytest.approx(0.0007)
    run.metrics = {}
    assert 0 < _ink_error(run, "rbfnn", ink) < 0.002      # computed from the ink instead


# ----------------------------------------------------------------------------- bad input
def test_missing_run_directory(tmp_path):
    missing = tmp_path / "nope"
    with pytest.raises(InvalidInputError, match="no such run directory") as info:
        make_report(missing)
    assert str(missing) in str(info.value) and "\n" not in str(info.value)


def test_directory_without_manifest(tmp_path):
    with pytest.raises(InvalidInputError, match=r"not a run directory \(no manifest.json\)") as info:
        make_report(tmp_path)
    assert str(tmp_path) in str(info.value)


@pytest.mark.parametrize("text, message", [
    ('{"format": "something/else", "version": 1}', "not a baxter-lfd run"),
    ("[1, 2]", "manifest is not a JSON object"),
    ("{not json", "unreadable manifest"),
])
def test_foreign_or_broken_manifest(tmp_path, text, message):
    (tmp_path / artifacts.MANIFEST).write_text(text)
    with pytest.raises(InvalidInputError, match=message) as info:
        make_report(tmp_path)
    assert str(tmp_path / artifacts.MANIFEST) in str(info.value)
    assert not (tmp_path / artifacts.REPORT).exists()


@pytest.mark.parametrize("dpi", [0, -5, 1.5, True])
def test_bad_dpi(small_run_dir, dpi):
    with pytest.raises(InvalidInputError, match=f"dpi must be an integer >= 1, got {dpi!r}"):
        make_report(small_run_dir, dpi=dpi)


def test_missing_matplotlib_names_the_extra(small_run_dir, tmp_path, monkeypatch):
    for module in ("matplotlib", "matplotlib.figure", "matplotlib.backends", "matplotlib.backends.backend_agg"):
        monkeypatch.setitem(sys.modules, module, None)
    with pytest.raises(InvalidInputError) as info:
        make_report(small_run_dir, tmp_path / "out")
    assert str(info.value) == MATPLOTLIB_HINT
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("status, extra, detail", [
    ("running", {}, "status running"),
    ("failed", {"error": "KeyboardInterrupt: "}, "status failed: KeyboardInterrupt"),
    ("failed", {"error": "InvalidInputError: bad goal\nmore"}, "status failed: InvalidInputError: bad goal"),
    (None, {}, "no status"),
], ids=["running", "interrupted", "failed", "no_status"])
def test_an_incomplete_run_is_refused(small_run_dir, tmp_path, status, extra, detail):
    run_dir = copy_run(small_run_dir, tmp_path)

    def mark(manifest):
        manifest.pop("status")
        if status is not None:
            manifest["status"] = status
        manifest.update(extra)

    edit_manifest(run_dir, mark)
    with pytest.raises(InvalidInputError) as info:
        make_report(run_dir, tmp_path / "out")
    assert str(info.value) == f"{run_dir}: the run did not complete ({detail}); its artefacts may be partial"
    assert not (tmp_path / "out").exists() and not (run_dir / artifacts.REPORT).exists()
    assert load_run(run_dir, allow_incomplete=True).tracking            # still readable on request


def test_a_file_is_not_a_run_directory(tmp_path):
    path = tmp_path / "manifest.json"
    path.write_text("{}")
    with pytest.raises(InvalidInputError) as info:
        make_report(path)
    assert str(info.value) == f"{path}: not a run directory (a file)"


@needs_matplotlib
def test_a_run_with_nothing_to_draw_is_an_error(tmp_path):
    """Bug: make_report returned an empty list (and the CLI printed nothing, exit 0)."""
    run_dir = tmp_path / "empty-run"
    run_dir.mkdir()
    artifacts.write_json_atomic(run_dir / artifacts.MANIFEST, {"format": artifacts.RUN_FORMAT, "version": 1,
                                                               "status": "complete", "artifacts": {}})
    with pytest.raises(InvalidInputError) as info:
        make_report(run_dir)
    assert str(info.value) == (f"{run_dir}: nothing to draw "
                               "(no demonstrations, trajectories or tracking series)")
    assert sorted(p.name for p in run_dir.iterdir()) == [artifacts.MANIFEST]


@needs_matplotlib
@pytest.mark.skipif(os.name != "posix", reason="POSIX file modes")
def test_figures_get_the_usual_file_mode(tmp_path):
    """Bug: the PNG writer used mkstemp, so every figure came out 0600 whatever the umask."""
    run_dir = build_draw_run(tmp_path / "draw")
    old = os.umask(0o027)
    try:
        written = make_report(run_dir, tmp_path / "out", dpi=40)
    finally:
        os.umask(old)
    assert written and all(os.stat(p).st_mode & 0o777 == 0o640 for p in written)


@needs_matplotlib
def test_an_output_folder_that_is_a_file(small_run_dir, tmp_path):
    target = tmp_path / "out"
    target.write_text("")
    with pytest.raises(InvalidInputError, match=r"cannot create the report folder .*out: File exists"):
        make_report(small_run_dir, target, dpi=40)

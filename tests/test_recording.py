"""The rerun recording (cli.recording): the file verifies, holds the documented entity paths with
the logged values, is written atomically, and the no-op and viewer-less cases stay quiet."""

from __future__ import annotations

import os
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr

from cli import artifacts, rerun_geometry
from cli import recording as recording_module
from cli.recording import RunRecording, decimated_rows, dof_keys, ellipse_halves, ink_strokes, tracking_joint_keys
from dmp_pipeline import GMMDMP, LWRDMP, DemoSet, DMPModel, Trajectory
from dmp_pipeline.synthetic import synthetic_demos

RERUN = Path(sys.executable).parent / "rerun"
JOINTS = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")


# ---------------------------------------------------------------------------------- helpers
def rerun_env(tmp: Path) -> dict[str, str]:
    """Environment for the ``rerun`` CLI in tests: ``CI`` set (rerun then skips its analytics
    pipeline and first-run banner) and its config/data directories inside ``tmp``."""
    return dict(os.environ, CI="1", XDG_CONFIG_HOME=str(tmp / "xdg-config"), XDG_DATA_HOME=str(tmp / "xdg-data"))


def read_chunks(path: Path) -> dict[str, list]:
    """The recording's chunks by entity path (without the leading "/")."""
    chunks: dict[str, list] = defaultdict(list)
    for chunk in rr.chunk.RrdReader(path).stream():
        chunks[chunk.entity_path.lstrip("/")].append(chunk)
    return chunks


def column(chunks: list, component: str, timeline: str | None = "time") -> tuple[np.ndarray, np.ndarray]:
    """Times (s, sorted; empty for static data) and values (rows, k) of ``component`` of one entity."""
    times, values = [], []
    for chunk in chunks:
        batch = chunk.to_record_batch()
        if component not in batch.schema.names:
            continue
        if timeline is None:
            if not chunk.is_static:
                continue
        elif timeline not in batch.schema.names:
            continue
        else:
            ticks = recording_module.PHASE_TICKS if timeline == "phase" else 1e9   # phase: a sequence
            times.append(batch.column(timeline).cast(pa.int64()).to_numpy() / ticks)
        cells = batch.column(component)
        flat = cells.flatten()
        while pa.types.is_list(flat.type) or pa.types.is_fixed_size_list(flat.type):
            flat = flat.flatten()                                  # e.g. Vec3D, line strips
        values.append(np.asarray(flat.to_numpy(zero_copy_only=False)).reshape(len(cells), -1))
    t = np.concatenate(times) if times else np.zeros(0)
    v = np.concatenate(values)
    order = np.argsort(t, kind="stable") if t.size else np.arange(v.shape[0])
    return t[order] if t.size else t, v[order]


# ---------------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def run_files(small_run_dir):
    """The small run directory's files, loaded, and the MuJoCo model of its environment."""
    import gymnasium as gym

    import envs  # noqa: F401 - registers the environments

    tracking = {path.stem: artifacts.load_tracking(path)
                for path in sorted((small_run_dir / artifacts.TRACKING).glob("*.npz"))}
    env = gym.make(next(iter(tracking.values()))["env_id"])
    files = {
        "demos": DemoSet.load(small_run_dir / artifacts.DEMOS),
        "model": DMPModel.load(small_run_dir / artifacts.MODEL),
        "trajectories": {path.stem: Trajectory.load(path)
                         for path in sorted((small_run_dir / artifacts.TRAJECTORIES).glob("*.npz"))},
        "tracking": tracking,
        "env": env,
        "mj_model": env.unwrapped.model,
    }
    yield files
    env.close()


def log_everything(rec: RunRecording, files) -> None:
    """Every log_* call of a run command."""
    rec.log_demos(files["demos"])
    rec.log_model(files["model"], files["demos"])
    for name, trajectory in files["trajectories"].items():
        rec.log_trajectory(name, trajectory)
    for case, series in files["tracking"].items():
        rec.log_tracking(case, series)
        rec.log_scene(case, files["mj_model"], series)
    rec.log_text("summary", "| case | max e |\n|---|---|\n| rbfnn | 0.3 mrad |")
    rec.log_text("scenario", "name = 'tiny'\n", media_type="text/plain")
    rec.send_blueprint()


@pytest.fixture(scope="module")
def full_rrd(run_files, tmp_path_factory) -> tuple[Path, RunRecording]:
    """An .rrd with everything of the small run logged, and its (closed) recording."""
    path = tmp_path_factory.mktemp("rrd") / "run.rrd"
    with RunRecording(path, recording_name="tiny") as rec:
        log_everything(rec, run_files)
    return path, rec


@pytest.fixture(scope="module")
def chunks(full_rrd) -> dict[str, list]:
    return read_chunks(full_rrd[0])


# ---------------------------------------------------------------------------------- the file
def test_rrd_verify(full_rrd, tmp_path):
    result = subprocess.run([str(RERUN), "rrd", "verify", str(full_rrd[0])], env=rerun_env(tmp_path),
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr


def test_file_is_complete_and_readable(full_rrd):
    path, rec = full_rrd
    assert path.exists() and not rec.enabled
    assert os.stat(path).st_mode & 0o044, "the file keeps mkstemp's 0600 mode"
    assert not [p for p in path.parent.iterdir() if p.name.endswith(".tmp")]
    reader = rr.chunk.RrdReader(path)
    assert [store.application_id for store in reader.recordings()] == ["baxter-lfd"]
    assert reader.blueprints(), "no default blueprint in the file"


def test_expected_entity_paths(chunks, run_files):
    expected = {"model/summary", "text/summary", "text/scenario"}
    for joint in JOINTS:
        expected |= {f"demos/{joint}/demo{i}" for i in range(run_files["demos"].n_demos)}
        expected |= {f"model/{joint}/mean", f"model/{joint}/band", f"model/{joint}/components/0",
                     f"model/{joint}/data/demo0"}
        for name in run_files["trajectories"]:
            expected.add(f"trajectories/{name}/q/{joint}")
    for name in run_files["trajectories"]:
        expected |= {f"trajectories/{name}/qd", f"trajectories/{name}/qdd"}
    for case in ("rbfnn", "no-nn"):
        expected |= {f"tracking/{case}/{joint}/{field}" for joint in JOINTS for field in ("q", "q_ref", "error")}
        expected |= {f"tracking/{case}/envelope", f"tracking/{case}/tau", f"tracking/{case}/tool_pos",
                     f"scene/{case}/tool", f"scene/{case}/tool_path", f"scene/{case}/bodies/world/boxes",
                     f"scene/{case}/bodies/left_hand", f"scene/{case}/bodies/left_hand/cylinders",
                     f"scene/{case}/bodies/left_upper_shoulder/capsules"}
    expected |= {"tracking/rbfnn/compensation", "tracking/rbfnn/w_g_column_norms"}
    missing = expected - set(chunks)
    assert not missing, sorted(missing)
    k = int(run_files["model"].n_components_[0])
    assert f"model/s0/components/{k - 1}" in chunks and f"model/s0/components/{k}" not in chunks


def test_tracking_columns_hold_the_series(chunks, run_files):
    series = run_files["tracking"]["rbfnn"]
    for j, joint in enumerate(JOINTS):
        t, error = column(chunks[f"tracking/rbfnn/{joint}/error"], "Scalars:scalars")
        np.testing.assert_allclose(t, series["t"], atol=1e-9)
        np.testing.assert_array_equal(error[:, 0], series["error"][:, j])
        _, q_ref = column(chunks[f"tracking/rbfnn/{joint}/q_ref"], "Scalars:scalars")
        np.testing.assert_array_equal(q_ref[:, 0], series["q_ref"][:, j])
    _, envelope = column(chunks["tracking/rbfnn/envelope"], "Scalars:scalars")
    np.testing.assert_array_equal(envelope, np.column_stack([series["delta"], -series["delta"]]))
    _, norms = column(chunks["tracking/rbfnn/w_g_column_norms"], "Scalars:scalars")
    np.testing.assert_array_equal(norms, series["w_g_column_norms"])
    _, names = column(chunks["tracking/rbfnn/envelope"], "SeriesLines:names", timeline=None)
    assert list(names[0]) == ["+delta", "-delta"]


def test_model_mean_band_and_data(chunks, run_files):
    model, demos = run_files["model"], run_files["demos"]
    u, mean = column(chunks["model/s1/mean"], "Scalars:scalars", timeline="phase")
    grid = np.linspace(0.0, 1.0, u.size)
    np.testing.assert_allclose(u, grid, atol=0.5 / recording_module.PHASE_TICKS)   # a sequence of 1e-4 ticks
    expected, variance = model.forcing(np.exp(-model.alpha1 * grid))
    np.testing.assert_allclose(mean[:, 0], expected[:, 1], rtol=1e-12, atol=1e-12)
    _, band = column(chunks["model/s1/band"], "Scalars:scalars", timeline="phase")
    np.testing.assert_allclose(band[:, 0] - band[:, 1], 4 * np.sqrt(variance[:, 1]), rtol=1e-9, atol=1e-12)
    # the model's data is on its own timeline only (issue 15): not on the episode's time
    assert all("time" not in chunk.to_record_batch().schema.names for chunk in chunks["model/s1/mean"])
    u0, data = column(chunks["model/s1/data/demo0"], "Scalars:scalars", timeline="phase")
    assert data.shape[0] == demos.times[0].size
    assert u0[0] == 0.0 and abs(u0[-1] - 1.0) < 1e-8


def test_demos_and_trajectories(chunks, run_files):
    demos = run_files["demos"]
    t, q = column(chunks["demos/e1/demo2"], "Scalars:scalars")
    np.testing.assert_allclose(t, demos.times[2] - demos.times[2][0], atol=1e-9)
    np.testing.assert_array_equal(q[:, 0], demos.positions[2][:, 3])
    trajectory = run_files["trajectories"]["reproduction"]
    t, q = column(chunks["trajectories/reproduction/q/w0"], "Scalars:scalars")
    rows = decimated_rows(trajectory.t, recording_module.TRAJECTORY_MAX_RATE)
    np.testing.assert_array_equal(q[:, 0], trajectory.q[rows, 4])
    assert t[-1] == pytest.approx(trajectory.duration, abs=1e-9)
    assert np.diff(t)[:-1].min() >= 1 / recording_module.TRAJECTORY_MAX_RATE - 1e-9     # at most 250 Hz
    _, qd = column(chunks["trajectories/reproduction/qd"], "Scalars:scalars")
    np.testing.assert_array_equal(qd, trajectory.qd[rows])


def test_scene_body_poses(chunks, run_files):
    import mujoco

    series, model = run_files["tracking"]["rbfnn"], run_files["mj_model"]
    hand = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "left_hand")
    t, position = column(chunks["scene/rbfnn/bodies/left_hand"], "Transform3D:translation")
    np.testing.assert_allclose(t, series["scene_t"], atol=1e-9)
    np.testing.assert_allclose(position, series["body_pos"][:, hand], atol=1e-6)      # float32
    _, quaternion = column(chunks["scene/rbfnn/bodies/left_hand"], "Transform3D:quaternion")
    np.testing.assert_allclose(quaternion, series["body_quat"][:, hand][:, [1, 2, 3, 0]], atol=1e-6)
    torso = chunks["scene/rbfnn/bodies/torso"]
    assert all(chunk.is_static for chunk in torso), "a fixed body is logged once, static"
    _, tool = column(chunks["scene/rbfnn/tool"], "Points3D:positions")
    assert tool.shape == (series["scene_t"].size, 3)


# ---------------------------------------------------------------------------------- more content
def test_lwr_model_logs_its_mean_only(run_files, tmp_path):
    model = LWRDMP(n_basis=20).fit(run_files["demos"])
    path = tmp_path / "lwr.rrd"
    with RunRecording(path) as rec:
        rec.log_model(model)
    found = read_chunks(path)
    assert {f"model/{joint}/mean" for joint in JOINTS} <= set(found)
    assert {f"model/{joint}/data/demo0" for joint in JOINTS} <= set(found)     # fitted here: own data
    assert not [p for p in found if p.endswith("/band") or "/components/" in p]


def test_task_space_paths_and_ink(run_files, tmp_path):
    synthetic = synthetic_demos(2, 3, 60, seed=3)
    demos = DemoSet(synthetic.times, synthetic.positions, space="task")          # names x, y, z
    model = GMMDMP(n_components=2).fit(demos)
    series = dict(run_files["tracking"]["no-nn"])
    ink = np.column_stack([np.linspace(0.6, 0.7, 50), np.full(50, 0.2)])
    series["ink"] = np.vstack([ink, ink + [0.0, 0.05]])                       # two strokes
    path = tmp_path / "task.rrd"
    with RunRecording(path) as rec:
        rec.log_demos(demos)
        rec.log_model(model)
        rec.log_trajectory("reproduction", model.rollout())
        rec.log_scene("draw", run_files["mj_model"], series)
    found = read_chunks(path)
    assert {"demos/x/demo0", "demos/z/demo1", "demos/path", "model/y/mean",
            "trajectories/reproduction/q/z", "trajectories/reproduction/path", "scene/draw/ink"} <= set(found)
    _, strips = column(found["scene/draw/ink"], "LineStrips3D:strips", timeline=None)
    assert strips.size == 2 * 50 * 3


def test_a_20s_run_is_logged_completely(run_files, tmp_path):
    """A 20 s run's worth: 2,000 tracking samples and 400 scene samples all reach the file
    (the logging time is printed by benchmarks/bench_cli.py, not asserted here)."""
    model = run_files["mj_model"]
    rng = np.random.default_rng(0)
    n_t, n_s = 2000, 400
    t = np.arange(n_t) * 0.01
    quat = rng.standard_normal((n_s, model.nbody, 4))
    series = {"t": t, "q": rng.random((n_t, 7)), "q_ref": rng.random((n_t, 7)), "error": rng.random((n_t, 7)),
              "delta": np.full(n_t, 0.04), "tau": rng.random((n_t, 7)), "compensation": rng.random((n_t, 7)),
              "w_g_column_norms": rng.random((n_t, 7)), "tool_pos": rng.random((n_t, 3)),
              "scene_t": np.arange(n_s) * 0.05, "body_pos": rng.random((n_s, model.nbody, 3)),
              "body_quat": quat / np.linalg.norm(quat, axis=2, keepdims=True)}
    path = tmp_path / "long.rrd"
    with RunRecording(path) as rec:
        rec.log_tracking("rbfnn", series)
        rec.log_scene("rbfnn", model, series)
    found = read_chunks(path)
    times, values = column(found["tracking/rbfnn/s1/error"], "Scalars:scalars")
    assert times.size == n_t
    np.testing.assert_allclose(values.ravel(), series["error"][:, 1])


# ---------------------------------------------------------------------------------- lifecycle
def test_exception_leaves_no_file(run_files, tmp_path):
    directory = tmp_path / "out"
    directory.mkdir()
    with pytest.raises(RuntimeError, match="interrupted"):
        with RunRecording(directory / "run.rrd") as rec:
            rec.log_tracking("rbfnn", run_files["tracking"]["rbfnn"])
            raise RuntimeError("interrupted")
    assert list(directory.iterdir()) == []


def test_file_appears_only_on_close(run_files, tmp_path):
    path = tmp_path / "run.rrd"
    rec = RunRecording(path)
    rec.log_demos(run_files["demos"])
    assert not path.exists()
    rec.close()
    rec.close()                                                                   # idempotent
    rec.log_demos(run_files["demos"])                                             # a no-op now
    assert path.exists() and [p.name for p in tmp_path.iterdir()] == ["run.rrd"]


def test_noop_recording_writes_nothing(run_files, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with RunRecording() as rec:
        assert not rec.enabled
        log_everything(rec, run_files)
    assert list(tmp_path.iterdir()) == []
    assert rec.log_seconds == 0.0


def test_spawn_without_display_warns(run_files, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(rr, "spawn", lambda **kwargs: pytest.fail("spawn called without a display"))
    with RunRecording(tmp_path / "run.rrd", spawn=True) as rec:
        rec.log_tracking("rbfnn", run_files["tracking"]["rbfnn"])
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no display" in err[0]
    assert (tmp_path / "run.rrd").exists()


def test_spawn_failure_is_soft(tmp_path, monkeypatch, capsys):
    def failing_spawn(**kwargs):
        raise RuntimeError("Failed to find Rerun Viewer executable in PATH.\n\n    details")

    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(rr, "spawn", failing_spawn)
    with RunRecording(spawn=True) as rec:                                         # viewer only: none
        assert not rec.enabled                                                    # so a no-op
        rec.log_text("summary", "text")
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "could not start the rerun viewer" in err[0]


def test_linear_phase_gmm_components_map_onto_u(small_demos, tmp_path):
    model = GMMDMP(n_components=3, phase_coordinate="linear").fit(small_demos)
    path = tmp_path / "linear.rrd"
    with RunRecording(path) as rec:
        rec.log_model(model)
    found = read_chunks(path)
    u, halves = column(found["model/joint0/components/0"], "Scalars:scalars", timeline="phase")
    assert halves.shape == (u.size, 2) and np.all(np.diff(u) >= 0) and np.all(halves[:, 0] >= halves[:, 1] - 1e-9)
    assert u.min() >= 0.0 and u.max() <= 1.0                             # no negative phases


# ---------------------------------------------------------------------------------- pure helpers
def _field(archetype, name: str, width: int) -> np.ndarray:
    """A field of a logged archetype as float64 (n, width)."""
    values = getattr(archetype, name).as_arrow_array()
    values = values.flatten() if pa.types.is_fixed_size_list(values.type) else values
    return np.asarray(values.to_numpy(), dtype=float).reshape(-1, width)


def _rotate_xyzw(quat: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(quat).apply(vectors)


def test_geometry_matches_mujoco(run_files):
    """Every drawn geom's centre (and a capsule's axis) in the world, from the logged body pose
    and body-frame shapes, equals MuJoCo's geom_xpos (geom_xmat)."""
    import mujoco

    model = run_files["mj_model"]
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    checked = set()
    for body, geoms in rerun_geometry.visible_geoms_by_body(model).items():
        body_rotation = data.xquat[body][[1, 2, 3, 0]]
        shapes = rerun_geometry.geom_archetypes(model, geoms)
        g = mujoco.mjtGeom
        box_like = [int(t) for t in (g.mjGEOM_BOX, g.mjGEOM_PLANE, g.mjGEOM_MESH, g.mjGEOM_HFIELD, g.mjGEOM_SDF)]
        for shape, geom_type, members in (("boxes", g.mjGEOM_BOX, box_like), ("cylinders", g.mjGEOM_CYLINDER, [])):
            in_shape = geoms[np.isin(model.geom_type[geoms], members or [int(geom_type)])]
            ids = in_shape[model.geom_type[in_shape] == int(geom_type)]
            if ids.size:
                centres = _field(shapes[shape], "centers", 3)[model.geom_type[in_shape] == int(geom_type)]
                world = data.xpos[body] + _rotate_xyzw(np.tile(body_rotation, (ids.size, 1)), centres)
                np.testing.assert_allclose(world, data.geom_xpos[ids], atol=1e-6)
                checked.add(shape)
        ids = geoms[model.geom_type[geoms] == int(mujoco.mjtGeom.mjGEOM_CAPSULE)]
        if ids.size:
            capsules = shapes["capsules"]
            start, quat = _field(capsules, "translations", 3), _field(capsules, "quaternions", 4)
            length = _field(capsules, "lengths", 1)[:, 0]
            axis = _rotate_xyzw(quat, np.column_stack([np.zeros((ids.size, 2)), length]))
            rotation = np.tile(body_rotation, (ids.size, 1))
            np.testing.assert_allclose(data.xpos[body] + _rotate_xyzw(rotation, start + axis / 2),
                                       data.geom_xpos[ids], atol=1e-6)
            z_axis = data.geom_xmat[ids].reshape(-1, 3, 3)[:, :, 2]
            np.testing.assert_allclose(_rotate_xyzw(rotation, axis) / length[:, None], z_axis, atol=1e-6)
            np.testing.assert_allclose(length, 2 * model.geom_size[ids, 1], rtol=1e-6)
            checked.add("capsules")
    assert checked == {"boxes", "cylinders", "capsules"}


def test_ellipse_halves_lie_on_the_two_sigma_ellipse():
    mean = np.array([0.4, -3.0])
    covariance = np.array([[0.01, 0.05], [0.05, 0.5]])
    x, upper, lower = ellipse_halves(mean, covariance)
    inverse = np.linalg.inv(covariance)
    for f in (upper, lower):
        d = np.column_stack([x, f]) - mean
        np.testing.assert_allclose(np.einsum("ni,ij,nj->n", d, inverse, d), 4.0, atol=1e-9)
    assert np.all(np.diff(x) > 0) and np.all(upper >= lower - 1e-12)
    np.testing.assert_allclose([upper[0], upper[-1]], [lower[0], lower[-1]], atol=1e-9)


def test_decimation_and_strokes_and_names():
    t = np.arange(1001) * 1e-3
    rows = decimated_rows(t, 250.0)
    assert rows[0] == 0 and rows[-1] == 1000 and np.all(np.diff(rows) == 4)
    assert decimated_rows(t, None).size == 1001
    np.testing.assert_array_equal(decimated_rows(np.arange(7) * 0.05, 20.0), np.arange(7))
    strokes = ink_strokes(np.array([[0.0, 0.0], [0.001, 0.0], [0.02, 0.0], [0.021, 0.0]]), z=-0.2)
    assert [s.shape for s in strokes] == [(2, 3), (2, 3)] and strokes[0][0, 2] == -0.2
    assert ink_strokes(np.zeros((0, 2)), z=0.0) == []
    assert dof_keys([f"left_{j}" for j in JOINTS]) == JOINTS
    assert dof_keys([f"right_{j}" for j in JOINTS[:2]]) == JOINTS[:2]
    assert dof_keys(["left_s0", "right_s0"]) == ("left_s0", "right_s0")        # kept distinct
    assert dof_keys(["left_gripper", "x"]) == ("left_gripper", "x")
    assert dof_keys(("x", "y", "z")) == ("x", "y", "z") and dof_keys(["a", "b"]) == ("a", "b")
    assert tracking_joint_keys(7) == JOINTS and tracking_joint_keys(2) == ("dof0", "dof1")


# ---------------------------------------------------------------------------------- review fixes
def no_display(monkeypatch) -> None:
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(rr, "spawn", lambda **kwargs: pytest.fail("spawn called without a display"))


def test_spawn_without_a_file_says_no_file_is_written(tmp_path, monkeypatch, capsys):
    """Bug: --spawn alone advised to "open the .rrd file with `rerun FILE.rrd`", yet no file is written."""
    no_display(monkeypatch)
    monkeypatch.chdir(tmp_path)
    with RunRecording(spawn=True) as rec:
        assert not rec.enabled
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["baxter-lfd: warning: no viewer can start here (no display); "
                   "pass --rerun FILE.rrd to keep a recording"]
    assert list(tmp_path.iterdir()) == []


def test_spawn_with_a_file_names_it(tmp_path, monkeypatch, capsys):
    no_display(monkeypatch)
    path = tmp_path / "run.rrd"
    with RunRecording(path, spawn=True):
        pass
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no display" in err[0] and f"`rerun {path}`" in err[0]


def test_quiet_silences_the_viewer_warnings(tmp_path, monkeypatch, capsys):
    no_display(monkeypatch)
    with RunRecording(spawn=True, quiet=True):
        pass
    with RunRecording(tmp_path / "run.rrd", spawn=True, quiet=True):
        pass
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(rr, "spawn", lambda **kwargs: (_ for _ in ()).throw(RuntimeError("no viewer")))
    with RunRecording(spawn=True, quiet=True):
        pass
    assert capsys.readouterr().err == ""
    assert (tmp_path / "run.rrd").exists()


@pytest.mark.skipif(os.name != "posix", reason="POSIX file modes")
def test_rrd_gets_the_usual_file_mode_for_any_umask(tmp_path):
    old = os.umask(0o027)
    try:
        with RunRecording(tmp_path / "run.rrd") as rec:
            rec.log_text("summary", "text")
    finally:
        os.umask(old)
    assert os.stat(tmp_path / "run.rrd").st_mode & 0o777 == 0o640


def test_unwritable_destination_is_one_line(tmp_path):
    from dmp_pipeline import InvalidInputError

    with pytest.raises(InvalidInputError) as info:
        RunRecording(tmp_path / "missing" / "run.rrd")
    assert str(info.value) == (f"cannot write {tmp_path / 'missing' / 'run.rrd'}: "
                               f"directory {tmp_path / 'missing'} does not exist")
    with pytest.raises(InvalidInputError, match="it is a directory"):
        RunRecording(tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_log_image_and_environments(tmp_path):
    png = tmp_path / "fig07_errors.png"
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(64))                       # stored as is, not decoded
    path = tmp_path / "report.rrd"
    rows = [{"id": "BaxterTrack-v0", "summary": "joint tracking | payload"},
            {"id": "BaxterDraw-v0", "summary": "drawing a sinusoid\non paper"}]
    with RunRecording(path) as rec:
        rec.log_image("fig07_errors", png)
        rec.log_environments(rows)
    found = read_chunks(path)
    image = found["report/fig07_errors"]
    assert all(chunk.is_static for chunk in image)
    batch = image[0].to_record_batch()
    blob = batch.column("EncodedImage:blob").flatten().flatten().to_numpy(zero_copy_only=False)
    assert bytes(blob.astype(np.uint8)) == png.read_bytes()
    assert batch.column("EncodedImage:media_type").flatten().to_pylist() == ["image/png"]
    text = found["text/environments"]
    assert all(chunk.is_static for chunk in text)
    table = text[0].to_record_batch().column("TextDocument:text").flatten().to_pylist()[0]
    assert table.splitlines() == ["| id | summary |", "|---|---|",
                                  "| BaxterTrack-v0 | joint tracking \\| payload |",
                                  "| BaxterDraw-v0 | drawing a sinusoid on paper |"]


def test_module_docstring_lists_the_new_entities():
    doc = recording_module.__doc__
    assert "`report/<path>` | EncodedImage | static" in doc
    assert "`text/environments` | TextDocument | static" in doc


def test_the_model_summary_says_which_smoothing_was_chosen(chunks, run_files):
    """Issue 11: the recording reports the derivative estimator and, per DOF, its window and noise."""
    text = chunks["model/summary"][0].to_record_batch().column("TextDocument:text").flatten().to_pylist()[0]
    report = run_files["model"].smoothing_
    assert f"smoothing: **{report['method']}**" in text
    assert "| DOF | window (samples) | window (s) | noise std |" in text
    rows = [line for line in text.splitlines() if line.startswith(f"| {JOINTS[0]} |") and line.count("|") == 5]
    assert rows, text
    window = float(rows[0].split("|")[2])
    assert window == pytest.approx(float(np.median(report["window"][:, 0])), rel=1e-3)

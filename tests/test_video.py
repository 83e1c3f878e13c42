"""Videos of episodes (cli.video): the MP4 decodes back, the rerun recording references its frames
on the ``time`` timeline, filming changes nothing in the simulation, the CLI options write the
video where they say, and every failure (camera, encoder, OpenGL) is one line."""

from __future__ import annotations

import json
import os
from pathlib import Path

import av
import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
from click.testing import CliRunner

from cli import stages
from cli import video as video_module
from cli.main import _want_video, cli
from cli.report import video_strip
from cli.video import EpisodeVideo, VideoError, VideoWriter, log_video, read_frames

pytestmark = pytest.mark.skipif(os.environ.get("MUJOCO_GL", "") == "" and not os.environ.get("DISPLAY"),
                                reason="needs MUJOCO_GL=egl (or a display) for offscreen rendering")

#: A one-case circle scenario short enough for a test (no checks: within_band needs > 4 s).
SHORT_SCENARIO = """
name = "short"
task = "circle"
seed = 0

[[cases]]
name = "rbfnn"
env = "BaxterTrack-v0"
controller = "rbfnn"
duration = 0.5
"""


def invoke(*args: str):
    return CliRunner().invoke(cli, list(args), catch_exceptions=False)


def frames(n: int, size=(48, 64)) -> list[np.ndarray]:
    """``n`` distinct RGB frames: a moving gradient."""
    height, width = size
    y, x = np.mgrid[0:height, 0:width]
    return [np.stack([(x * 4 + 9 * i) % 256, (y * 5) % 256, np.full_like(x, 20 * i % 256)],
                     axis=-1).astype(np.uint8) for i in range(n)]


def decoded(path: Path) -> tuple[str, int, tuple[int, int]]:
    """Codec name, number of decoded frames and (height, width) of an MP4."""
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        images = [frame.to_ndarray(format="rgb24") for frame in container.decode(stream)]
        return stream.codec_context.name, len(images), images[0].shape[:2]


def assert_one_line_error(result, *needles: str) -> None:
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert "Traceback" not in result.output
    for needle in needles:
        assert needle in lines[0], lines[0]


# ----------------------------------------------------------------------------- encoding
def test_an_h264_mp4_decodes_back_frame_for_frame(tmp_path):
    path = tmp_path / "clip.mp4"
    with VideoWriter(path, fps=25, size=(48, 64)) as writer:
        for image in frames(12):
            writer.write(image)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clip.mp4"]        # no temporary file left
    codec, count, size = decoded(path)
    assert (codec, count, size) == ("h264", 12, (48, 64))
    back = read_frames(path, 3)                      # first, middle, last
    assert len(back) == 3 and back[0].shape == (48, 64, 3)
    assert np.abs(back[0].astype(int) - frames(12)[0]).mean() < 12       # lossy, but the same picture


def test_an_interrupted_video_leaves_no_file(tmp_path):
    with pytest.raises(RuntimeError), VideoWriter(tmp_path / "clip.mp4", size=(48, 64)) as writer:
        writer.write(frames(1)[0])
        raise RuntimeError("interrupted")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(VideoError, match="frame has shape"), VideoWriter(tmp_path / "b.mp4", size=(48, 64)) as w:
        w.write(np.zeros((10, 10, 3), np.uint8))
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(VideoError, match="even"):
        VideoWriter(tmp_path / "c.mp4", size=(47, 64))


# ----------------------------------------------------------------------------- rerun
def test_the_video_is_logged_as_an_asset_with_frame_references_on_the_time_timeline(tmp_path):
    mp4 = tmp_path / "clip.mp4"
    with VideoWriter(mp4, fps=25, size=(48, 64)) as writer:
        for image in frames(10):
            writer.write(image)
    times = np.arange(10) * 0.04 + 1.0               # the episode's times, not the video's
    stream = rr.RecordingStream("test_video")
    stream.save(str(tmp_path / "v.rrd"))
    log_video(stream, "video/rbfnn", mp4, times)
    stream.flush()
    stream.disconnect()
    blob, stamps, at = None, [], []
    for chunk in rr.chunk.RrdReader(tmp_path / "v.rrd").stream():
        if chunk.entity_path.lstrip("/") != "video/rbfnn":
            continue
        batch = chunk.to_record_batch()
        if "AssetVideo:blob" in batch.schema.names:
            assert chunk.is_static
            blob = batch.column("AssetVideo:blob").flatten().flatten().to_numpy(zero_copy_only=False)
        if "VideoFrameReference:timestamp" in batch.schema.names:
            at.append(batch.column("time").cast(pa.int64()).to_numpy() / 1e9)
            stamps.append(batch.column("VideoFrameReference:timestamp").flatten().to_numpy())
    assert blob is not None and bytes(blob.astype(np.uint8)) == mp4.read_bytes()
    np.testing.assert_allclose(np.concatenate(at), times, atol=1e-9)
    np.testing.assert_array_equal(np.concatenate(stamps), np.arange(10) * 40_000_000)   # 1/25 s in ns
    with pytest.raises(VideoError, match="11 frame times for a video of 10"):
        log_video(rr.RecordingStream("x"), "video", mp4, np.arange(11) * 0.04)


# ----------------------------------------------------------------------------- filming an episode
def test_filming_an_episode_changes_nothing_and_keeps_the_episode_time(tmp_path):
    film = EpisodeVideo(tmp_path / "circle.mp4", size=(48, 64))
    filmed = stages.track(None, "BaxterTrack-v0", duration=0.5, video=film)
    path = film.close()
    plain = stages.track(None, "BaxterTrack-v0", duration=0.5)
    np.testing.assert_array_equal(filmed.log.q, plain.log.q)
    np.testing.assert_array_equal(filmed.log.torque, plain.log.torque)
    np.testing.assert_allclose(film.frame_times, np.arange(13) * 0.04, atol=1e-9)   # 0 .. 0.48 s at 25 fps
    assert film.camera == "overview" and decoded(path) == ("h264", 13, (48, 64))


def test_an_unknown_camera_names_the_cameras_there_are(tmp_path):
    film = EpisodeVideo(tmp_path / "x.mp4", camera="nope", size=(48, 64))
    with pytest.raises(VideoError, match="'nope'.*overview"):
        stages.track(None, "BaxterTrack-v0", duration=0.1, video=film)
    assert list(tmp_path.iterdir()) == []


def test_a_strip_of_frames_for_the_report(tmp_path):
    mp4 = tmp_path / "clip.mp4"
    with VideoWriter(mp4, size=(48, 64)) as writer:
        for image in frames(20):
            writer.write(image)
    png = video_strip(mp4, tmp_path / "strip.png", n_frames=4)
    with av.open(str(png)) as container:
        (image,) = [frame.to_ndarray(format="rgb24") for frame in container.decode(video=0)]
    assert image.shape == (48, 4 * 64 + 3 * 4, 3)


# ----------------------------------------------------------------------------- command line
def test_track_video_writes_the_mp4_next_to_the_metrics(tmp_path):
    out = tmp_path / "circle.json"
    result = invoke("track", "--env", "BaxterTrack-v0", "--duration", "0.3", "--video", "-o", str(out), "--json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["video"] == str(tmp_path / "circle.mp4")
    assert decoded(tmp_path / "circle.mp4")[:2] == ("h264", 8)                    # 0 .. 0.28 s
    assert sorted(p.name for p in tmp_path.iterdir()) == ["circle.json", "circle.mp4"]
    plain = invoke("track", "--env", "BaxterTrack-v0", "--duration", "0.3", "-o", str(tmp_path / "p.json"))
    assert plain.exit_code == 0 and not (tmp_path / "p.mp4").exists()             # off by default


def test_run_video_films_each_case_into_the_run_directory(tmp_path):
    scenario = tmp_path / "short.toml"
    scenario.write_text(SHORT_SCENARIO)
    result = invoke("run", str(scenario), "--runs-dir", str(tmp_path / "runs"), "--video", "--video-camera",
                    "front", "--json", "-q")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    run_dir = Path(data["run_dir"])
    assert data["artifacts"]["videos"] == {"rbfnn": "video/rbfnn.mp4"}
    manifest = json.loads((run_dir / "manifest.json").read_text())
    assert manifest["video"]["cameras"] == {"rbfnn": "front"}
    assert decoded(run_dir / "video" / "rbfnn.mp4") == ("h264", 13, video_module.DEFAULT_SIZE)


def test_bad_video_options_are_one_line_before_any_work(tmp_path):
    scenario = tmp_path / "short.toml"
    scenario.write_text(SHORT_SCENARIO)
    runs = tmp_path / "runs"
    assert_one_line_error(invoke("run", str(scenario), "--runs-dir", str(runs), "--video-camera", "paper", "-q"),
                          "video camera 'paper'", "overview")
    assert not runs.exists() or not any(runs.iterdir())
    assert_one_line_error(invoke("run", str(scenario), "--no-video", "--video-camera", "front"), "--no-video")
    assert_one_line_error(invoke("track", "--env", "BaxterTrack-v0", "--duration", "0.1", "--video-camera", "x",
                                 "-o", str(tmp_path / "m.json")), "video camera 'x'")
    assert not (tmp_path / "m.json").exists() and not (tmp_path / "m.mp4").exists()


def test_a_missing_encoder_or_opengl_is_an_error_if_asked_for_and_a_warning_otherwise(tmp_path, monkeypatch,
                                                                                        capsys):
    monkeypatch.setattr(video_module, "ENCODERS", ("no-such-encoder",))
    assert "H.264 encoder" in video_module.video_unavailable()
    assert_one_line_error(invoke("track", "--env", "BaxterTrack-v0", "--video", "-o", str(tmp_path / "m.json")),
                          "--video:", "H.264 encoder")
    assert _want_video(None, None, True, quiet=False) is False            # a default-on video: a warning
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith("warning: no video:") and "H.264 encoder" in line
    monkeypatch.undo()

    import mujoco

    def no_context(*args, **kwargs):
        raise mujoco.FatalError("gladLoadGL error")

    monkeypatch.setattr(mujoco, "Renderer", no_context)
    reason = video_module.video_unavailable()
    assert reason.startswith("cannot render: no OpenGL context") and "MUJOCO_GL" in reason
    assert_one_line_error(invoke("track", "--env", "BaxterTrack-v0", "--video", "-o", str(tmp_path / "m.json")),
                          "no OpenGL context")
    assert _want_video(None, None, False, quiet=False) is False and capsys.readouterr().err == ""

"""Videos of closed-loop episodes: MuJoCo's offscreen renderer -> H.264 MP4 -> rerun.

:class:`EpisodeVideo` films one episode: it is the per-step hook of
:func:`envs.episode.run_episode` (``step_hook``, passed down by :func:`cli.stages.track`), and
every ``1 / fps`` s of simulated time it renders the scene with the environment's own
:meth:`envs.base.BaxterEnv.render` (the environment is made with :meth:`EpisodeVideo.env_kwargs`:
``render_mode="rgb_array"``, :data:`DEFAULT_SIZE`, ``render_quality="fast"``: no shadows or
reflections) from a named camera (default the task's own: ``overview`` for every task; the
pour also has ``pour``, the drawing ``paper``, every model ``front``) and streams the frame to
an H.264 encoder (:class:`VideoWriter`, PyAV's ``libx264``). The MP4 is written to a temporary
file next to its destination and renamed into place when the episode is over
(:class:`dmp_pipeline.atomic.AtomicFile`), so an interrupted run never leaves half a video.

Rates and cost (2-core machine, EGL on llvmpipe, the other core busy): 25 frames per simulated
second at 320x240 px. A frame costs ~4-7 ms to render and encode (~1 ms of it x264) for the
circle and the pour, ~11-14 ms for the drawing (its ink; see :data:`SLICES`,
:data:`INK_SEGMENTS`). ``baxter-lfd run pour`` (a 6.1 s episode, 154 frames) took 12.8 s
instead of 10.9 s (+17 %), ``draw_sine`` (6.4 s, 161 frames) 9.0 s instead of 7.6 s (+18 %),
``circle_payload`` (six 20 s cases, 3,000 frames) 47.9 s instead of 28.2 s (+70 %): so ``run``
films only when asked (``--video``). The MP4 is ~45-60 kB for the pour or the drawing, ~140 kB
for a 20 s circle.

Memory: frames are never collected. One frame at a time is in Python (320x240x3 = 230 kB);
the encoder holds at most its lookahead and frame threads (preset ``veryfast``: ~10-15 frames
in YUV 4:2:0, ~1-2 MB). A video stops at :data:`MAX_SECONDS` of simulated time (a warning says
so), which caps the file (and the blob logged into the rerun recording, which the viewer holds
whole) at ~15,000 frames, ~4-5 MB at the circle's ~7 kB/s.

In the rerun recording (:func:`log_video`): one static :class:`rerun.AssetVideo` (the MP4's
bytes) and a :class:`rerun.VideoFrameReference` per frame on the ``time`` timeline (duration,
s: the episode's time, the same as the tracking series and the 3-D scene). The native viewer
decodes H.264 with an ``ffmpeg`` executable on the PATH, the web viewer with the browser.

Failures are one line: without PyAV or its H.264 encoder, or without an OpenGL context
(``MUJOCO_GL=egl`` on a machine without a display), :func:`video_unavailable` says why, and an
unknown camera is a :class:`VideoError` naming the cameras there are.
"""

from __future__ import annotations

import functools
import inspect
import os
import sys
import time
from collections.abc import Sequence
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from dmp_pipeline.errors import InvalidInputError

#: Frames per second of simulated time.
DEFAULT_FPS = 25
#: Frame height and width (px); both even (H.264's 4:2:0 chroma).
DEFAULT_SIZE = (240, 320)
#: Encoders tried in this order (PyAV's wheels ship libx264).
ENCODERS = ("libx264", "h264")
#: Constant rate factor of x264 (lower: better and bigger; 23 is x264's default).
CRF = 23
#: x264's speed preset: ``veryfast`` encodes a 320x240 frame in ~1 ms with a 10-frame lookahead.
PRESET = "veryfast"
#: A key frame at least this often (s): rerun decodes from the previous key frame when scrubbing.
KEYFRAME_EVERY = 2.0
#: Longest video (s of simulated time); later frames are not rendered.
MAX_SECONDS = 600.0
#: Largest frame side (px) of :class:`EpisodeVideo`.
MAX_SIDE = 1920
#: Tessellation of the video renderer's spheres, capsules and cylinders (``vis.quality.numslices``,
#: ``numstacks``; MuJoCo's 28 and 16): the drawing's ink is ~450 capsules, which take ~85 ms a
#: frame at MuJoCo's tessellation on a CPU renderer and ~8 ms at this one, with no visible
#: difference at 320x240.
SLICES, STACKS = 12, 6
#: Most ink segments drawn into a frame (the drawing task's ``decorate_scene(max_segments=)``,
#: 1500 for its own renders): at 320x240 the curve is ~100 px long, and each segment costs
#: ~20 us of Python and its capsule's rendering.
INK_SEGMENTS = 150


class VideoError(InvalidInputError):
    """A video cannot be made with the given settings (the message says why, in one line)."""


def _warn(message: str) -> None:
    sys.stderr.write(f"baxter-lfd: warning: {message}\n")
    sys.stderr.flush()


# ----------------------------------------------------------------------------- availability
def encoder_name() -> str:
    """The H.264 encoder PyAV offers here (:data:`ENCODERS`), or :class:`VideoError`."""
    try:
        import av
    except ImportError as exc:
        raise VideoError(f"video needs PyAV (pip install 'av>=12'): {exc}") from None
    for name in ENCODERS:
        try:
            av.codec.Codec(name, "w")
        except Exception:                              # av.codec.codec.UnknownCodecError
            continue
        return name
    raise VideoError(f"video needs an H.264 encoder; PyAV {av.__version__} here has none of "
                     f"{', '.join(ENCODERS)} (pip install --force-reinstall 'av>=12')")


def video_unavailable() -> str | None:
    """Why no video can be made here (no H.264 encoder, no OpenGL context: one line), or None.

    Makes a 16x16 offscreen renderer of an empty model to try the OpenGL context (~20-50 ms).
    """
    try:
        encoder_name()
    except VideoError as exc:
        return str(exc)
    try:
        import mujoco

        model = mujoco.MjModel.from_xml_string("<mujoco><visual><global offwidth='16' offheight='16'/>"
                                               "<quality shadowsize='0' offsamples='0'/></visual></mujoco>")
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            renderer = mujoco.Renderer(model, height=16, width=16)
        renderer.close()
    except Exception as exc:                           # mujoco.FatalError, RuntimeError
        from envs.base import _render_hint

        return _render_hint(exc, [])
    return None


def camera_names(model: Any) -> tuple[str, ...]:
    """The named cameras of a MuJoCo model."""
    import mujoco

    return tuple(name for i in range(model.ncam)
                 if (name := mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i)))


def check_model_camera(model: Any, camera: str, owner: str) -> str:
    """``camera`` if the MuJoCo model has it, else :class:`VideoError` naming the cameras of
    ``owner`` (e.g. the environment's id) there are."""
    names = camera_names(model)
    if camera not in names:
        raise VideoError(f"video camera {camera!r}: {owner} has the cameras {', '.join(names) or '(none)'}")
    return camera


def check_camera(env: Any, camera: str | None) -> str:
    """``camera`` (None: the task's own) if the environment's model has it, else
    :class:`VideoError` naming the cameras there are."""
    unwrapped = env.unwrapped
    name = camera if camera is not None else unwrapped.task.camera
    owner = env.spec.id if getattr(env, "spec", None) is not None else type(unwrapped).__name__
    return check_model_camera(unwrapped.model, name, owner)


def check_size(size: Sequence[int]) -> tuple[int, int]:
    """``(height, width)`` in px: even, 16 to :data:`MAX_SIDE`."""
    try:
        height, width = (int(v) for v in size)
    except (TypeError, ValueError):
        raise VideoError(f"video size must be (height, width) in px, got {size!r}") from None
    for name, value in (("height", height), ("width", width)):
        if not 16 <= value <= MAX_SIDE or value % 2:
            raise VideoError(f"video {name} must be even and 16 to {MAX_SIDE} px, got {value}")
    return height, width


# ----------------------------------------------------------------------------- encoding
class VideoWriter:
    """An H.264 MP4 written frame by frame to a temporary file and renamed onto ``path`` by
    :meth:`close` (:meth:`discard`, or an exception inside ``with``, removes it).

    Frames are (height, width, 3) uint8 RGB arrays of ``size``; frame i is shown at i / fps s.
    """

    def __init__(self, path: str | os.PathLike, *, fps: int = DEFAULT_FPS,
                 size: Sequence[int] = DEFAULT_SIZE, crf: int = CRF, preset: str = PRESET) -> None:
        import av

        from dmp_pipeline.atomic import AtomicFile

        codec = encoder_name()
        self.height, self.width = check_size(size)
        self.fps = int(fps)
        if not 1 <= self.fps <= 240:
            raise VideoError(f"video fps must be 1 to 240, got {fps!r}")
        self._file = AtomicFile(path, open_file=False)
        self.path = self._file.path
        self.n_frames = 0
        try:
            self._container = av.open(str(self._file.tmp), mode="w", format="mp4",
                                      options={"movflags": "+faststart"})
            stream = self._container.add_stream(codec, rate=self.fps)
            stream.width, stream.height, stream.pix_fmt = self.width, self.height, "yuv420p"
            stream.time_base = Fraction(1, self.fps)
            stream.codec_context.gop_size = max(1, int(round(KEYFRAME_EVERY * self.fps)))
            stream.codec_context.max_b_frames = 0       # presentation order = decoding order
            if codec == "libx264" or "x264" in stream.codec_context.codec.long_name:
                stream.codec_context.options = {"crf": str(int(crf)), "preset": preset}
            self._stream = stream
        except BaseException:
            self._file.discard()
            raise
        self._closed = False

    def write(self, frame: np.ndarray) -> None:
        """Encode one RGB frame (height, width, 3) uint8."""
        import av

        frame = np.ascontiguousarray(frame, dtype=np.uint8)
        if frame.shape != (self.height, self.width, 3):
            raise VideoError(f"video frame has shape {frame.shape}, expected ({self.height}, {self.width}, 3)")
        picture = av.VideoFrame.from_ndarray(frame, format="rgb24")
        picture.pts = self.n_frames
        for packet in self._stream.encode(picture):
            self._container.mux(packet)
        self.n_frames += 1

    def close(self) -> Path:
        """Flush the encoder, finish the MP4 and rename it onto :attr:`path` (idempotent)."""
        if not self._closed:
            self._closed = True
            try:
                for packet in self._stream.encode(None):
                    self._container.mux(packet)
                self._container.close()
                self._file.commit()
            except BaseException:
                self._file.discard()
                raise
        return self.path

    def discard(self) -> None:
        """Stop and remove the temporary file: no MP4 is left behind."""
        if not self._closed:
            self._closed = True
            try:
                self._container.close()
            except Exception:                           # noqa: S110 - the file goes anyway
                pass
            self._file.discard()

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, exc_type, exc, traceback) -> None:
        if exc_type is None:
            self.close()
        else:
            self.discard()


# ----------------------------------------------------------------------------- filming an episode
class EpisodeVideo:
    """Film one episode into an MP4: the ``step_hook`` of :func:`envs.episode.run_episode`.

    Parameters
    ----------
    path : path
        The MP4 to write (on :meth:`close`).
    camera : str, optional
        A camera of the environment's model; default the task's own (``task.camera``).
    fps : int
        Frames per second of simulated time (frame i at t = i / fps s).
    size : (int, int)
        Frame height and width (px, even).

    Use: make the environment with :meth:`env_kwargs`, pass the object as ``step_hook``, then
    :meth:`close` (or :meth:`discard`). :attr:`frame_times` are the frames' episode times (s).
    The first call checks the camera (:class:`VideoError`) and opens the renderer (a
    :class:`envs.base.RenderError` without an OpenGL context). Rendering reads the simulation
    and changes nothing in it; the renderer is the environment's, freed by ``env.close()``.
    """

    def __init__(self, path: str | os.PathLike, *, camera: str | None = None, fps: int = DEFAULT_FPS,
                 size: Sequence[int] = DEFAULT_SIZE) -> None:
        self.path = Path(path)
        self.camera = camera
        self.fps = int(fps)
        self.size = check_size(size)
        self._writer: VideoWriter | None = None
        self._times: list[float] = []
        self._next = 0
        #: Wall time spent rendering and encoding so far (s).
        self.seconds = 0.0
        self._capped = False

    def env_kwargs(self) -> dict[str, Any]:
        """``gym.make`` arguments the environment needs for these frames."""
        return {"render_mode": "rgb_array", "render_size": self.size, "render_quality": "fast"}

    @property
    def frame_times(self) -> np.ndarray:
        """Episode time (s) of each frame written so far."""
        return np.asarray(self._times, dtype=float)

    @property
    def n_frames(self) -> int:
        return len(self._times)

    def _start(self, env: Any) -> np.ndarray:
        """Check the camera and the environment, open the MP4 and render the first frame."""
        unwrapped = env.unwrapped
        if getattr(unwrapped, "render_mode", None) != "rgb_array":
            raise VideoError("the environment was not made to render frames (make it with "
                             "EpisodeVideo.env_kwargs())")
        self.camera = check_camera(env, self.camera)
        # this episode's env only (made for it, closed after it): render() reads these
        task = unwrapped.task
        task.camera = self.camera
        if "max_segments" in inspect.signature(task.decorate_scene).parameters:
            task.decorate_scene = functools.partial(task.decorate_scene, max_segments=INK_SEGMENTS)
        if tuple(unwrapped.render_size) != self.size:
            raise VideoError(f"the environment renders {tuple(unwrapped.render_size)} px frames, the video "
                             f"is {self.size}")
        self._writer = VideoWriter(self.path, fps=self.fps, size=self.size)
        # the environment's renderer is made at its first render(): with a coarser tessellation
        # (read then, into the OpenGL context's meshes), the model's own settings restored after
        quality = unwrapped.model.vis.quality
        saved = quality.numslices, quality.numstacks
        try:
            quality.numslices, quality.numstacks = min(SLICES, saved[0]), min(STACKS, saved[1])
            return env.render()
        finally:
            quality.numslices, quality.numstacks = saved

    def __call__(self, env: Any, k: int, t: float) -> None:
        """Render a frame if the episode has reached the next frame's time."""
        if t + 1e-9 < self._next / self.fps:
            return
        if t > MAX_SECONDS:
            if not self._capped:
                self._capped = True
                _warn(f"video {self.path.name}: stopped at {MAX_SECONDS:g} s of the episode "
                      f"(cli.video.MAX_SECONDS)")
            return
        start = time.perf_counter()
        frame = self._start(env) if self._writer is None else env.render()
        self._writer.write(frame)
        self.seconds += time.perf_counter() - start
        self._times.append(float(t))
        self._next += 1
        while self._next / self.fps <= t + 1e-9:        # a control step longer than a frame
            self._next += 1

    def close(self) -> Path | None:
        """Finish the MP4 (None if no frame was rendered: nothing is written)."""
        if self._writer is None:
            return None
        return self._writer.close()

    def discard(self) -> None:
        """Remove the unfinished MP4."""
        if self._writer is not None:
            self._writer.discard()


# ----------------------------------------------------------------------------- rerun
def log_video(stream: Any, entity_path: str, mp4_path: str | os.PathLike,
              frame_times_s: Sequence[float] | np.ndarray) -> None:
    """Log an MP4 into a :class:`rerun.RecordingStream`: a static :class:`rerun.AssetVideo` at
    ``entity_path`` and one :class:`rerun.VideoFrameReference` per frame there, on the ``time``
    timeline (duration, s) at ``frame_times_s`` (the episode's time of each frame, as
    :attr:`EpisodeVideo.frame_times`; frame i is the video's i-th frame in presentation order).

    ``frame_times_s`` may be shorter than the video (the first frames are referenced) but not
    longer. Raises :class:`VideoError` for an unreadable MP4 or too many times.
    """
    import rerun as rr

    times = np.asarray(frame_times_s, dtype=float).ravel()
    asset = rr.AssetVideo(path=str(mp4_path), media_type="video/mp4")
    try:
        stamps = np.sort(np.asarray(asset.read_frame_timestamps_nanos(), dtype=np.int64))
    except Exception as exc:                            # RuntimeError from the reader
        raise VideoError(f"{mp4_path}: not a video rerun can read: {exc}") from None
    if times.size > stamps.size:
        raise VideoError(f"{mp4_path}: {times.size} frame times for a video of {stamps.size} frames")
    stream.log(entity_path, asset, static=True)
    if times.size:
        rr.send_columns(entity_path, indexes=[rr.TimeColumn("time", duration=times)],
                        columns=rr.VideoFrameReference.columns_nanos(stamps[:times.size]), recording=stream)


# ----------------------------------------------------------------------------- stills
def read_frames(mp4_path: str | os.PathLike, count: int | None = None) -> list[np.ndarray]:
    """``count`` frames (RGB uint8) evenly spread over the video from its first to its last
    (all frames if None), decoded one at a time (only the chosen ones are kept)."""
    import av

    try:
        with av.open(str(mp4_path)) as container:
            stream = container.streams.video[0]
            total = stream.frames
            if not total:                               # a container without a frame count: count them
                total = sum(1 for _ in container.decode(stream))
                container.seek(0)
            wanted = (set(range(total)) if count is None or count >= total
                      else {int(round(i)) for i in np.linspace(0, total - 1, int(count))})
            frames = []
            for index, frame in enumerate(container.decode(stream)):
                if index in wanted:
                    frames.append(frame.to_ndarray(format="rgb24"))
            return frames
    except av.error.FFmpegError as exc:
        raise VideoError(f"{mp4_path}: cannot read the video: {exc}") from None


def frame_strip(frames: Sequence[np.ndarray], gap: int = 4, background: int = 255) -> np.ndarray:
    """Frames side by side (all of one size) with ``gap`` px of ``background`` between them."""
    if not frames:
        raise VideoError("a frame strip needs at least one frame")
    height, width, _ = frames[0].shape
    strip = np.full((height, len(frames) * width + (len(frames) - 1) * gap, 3), background, dtype=np.uint8)
    for i, frame in enumerate(frames):
        strip[:, i * (width + gap):i * (width + gap) + width] = frame
    return strip


def write_png(path: str | os.PathLike, image: np.ndarray) -> Path:
    """An RGB image (h, w, 3) uint8 as a PNG file, atomically (PyAV's PNG encoder: no
    matplotlib or Pillow needed)."""
    import av

    from dmp_pipeline.atomic import atomic_output

    image = np.ascontiguousarray(image, dtype=np.uint8)
    codec = av.CodecContext.create("png", "w")
    codec.width, codec.height, codec.pix_fmt = image.shape[1], image.shape[0], "rgb24"
    packets = codec.encode(av.VideoFrame.from_ndarray(image, format="rgb24")) + codec.encode(None)
    with atomic_output(path) as out:
        for packet in packets:
            out.write(bytes(packet))
    return Path(path)

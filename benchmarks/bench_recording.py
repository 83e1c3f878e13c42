"""Cost of the rerun recording against the work it records (the CLI's logging must not dominate).

Usage::

    python benchmarks/bench_recording.py            # 20 s circle (BaxterTrack-v0, 0.94 kg), rbfnn
    python benchmarks/bench_recording.py --quick    # 4 s

Measured in one run: the closed-loop episode (controller + environment, series recorded
every 10 ms and the scene every 50 ms, as ``baxter-lfd run`` does), then logging its
tracking series and 3-D scene to an ``.rrd`` file (``RunRecording.log_tracking``,
``log_scene`` and ``close``). Prints both times, their ratio and the file size.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from cli.recording import RunRecording  # noqa: E402
from cli.stages import robot_model  # noqa: E402
from envs.evaluate import evaluate_tracking  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="4 s episode instead of 20 s")
    args = parser.parse_args()
    duration = 4.0 if args.quick else 20.0
    print(f"bench_recording: python {platform.python_version()}, {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.2f}")
    start = time.perf_counter()
    series = evaluate_tracking("BaxterTrack-v0", "rbfnn", duration=duration, env_options={"payload_mass": 0.94},
                               scene_every=0.05).to_dict()
    episode = time.perf_counter() - start
    model = robot_model("BaxterTrack-v0")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.rrd"
        start = time.perf_counter()
        with RunRecording(path) as recording:
            recording.log_tracking("rbfnn", series)
            recording.log_scene("rbfnn", model, series)
        logging = time.perf_counter() - start
        size = path.stat().st_size
    print(f"episode ({duration:g} s simulated, {len(series['t'])} samples, "
          f"{len(series['scene_t'])} scene samples): {episode:.2f} s")
    print(f"logging (tracking + scene + close): {logging:.3f} s = {100 * logging / episode:.1f}% of the episode; "
          f"file {size / 1e6:.1f} MB")


if __name__ == "__main__":
    main()

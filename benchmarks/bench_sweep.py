"""``baxter-lfd sweep``: 8 cases serially in one process against a local Ray with 2 workers.

Usage::

    python benchmarks/bench_sweep.py            # circle_payload's ideal cases (3 controllers, 20 s), seeds 0-7
    python benchmarks/bench_sweep.py --quick    # the same with 4.5 s circles

Measured (wall clock, s), in this order: Ray's start (``ray.init`` with 2
CPUs, no dashboard, plus the first trivial task, which starts the workers); the sweep on that Ray
(``workers=2``) and Ray's shutdown; then the serial sweep (``workers=0``) in this process. Printed:

* speed-up = serial / Ray, both with Ray's start and shutdown (what ``baxter-lfd sweep`` costs
  end to end) and without them (the sweep alone; target >= 1.6x);
* Ray's overhead per case = (Ray sweep - serial / 2) / cases: what the cases cost on Ray beyond
  a perfect split of the serial work over the 2 workers (task dispatch, results, each worker's
  first imports; target < 0.5 s), and a trivial task's round trip (mean of 100).

The rows of the two sweeps must agree (metrics, not timings): the benchmark checks it.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from _versions import package_version  # noqa: E402

from cli.sweep import Plan, execute, make_sweep_dir, plan_sweep, start_ray  # noqa: E402

WORKERS = 2
CASES = 8
#: The benchmark's own scenario: circle_payload's three ideal-actuation cases (the workload the
#: 1.6x target was set on). The bundled circle_payload also runs them under the baxter preset,
#: whose designed gains each fresh worker process computes once (~12 s: see benchmarks/README.md),
#: which would be counted here as Ray overhead.
SCENARIO = """
name = "bench_sweep_circle"
task = "circle"
seed = 0
[[cases]]
name = "rbfnn"
controller = "rbfnn"
payload = 0.94
duration = 20.0
[[cases]]
name = "no-nn"
controller = "no-nn"
payload = 0.94
duration = 20.0
[[cases]]
name = "computed-torque"
controller = "computed-torque"
payload = 0.94
duration = 20.0
"""


def _timed_sweep(plan: Plan, root: Path, name: str, workers: int) -> tuple[float, list[dict]]:
    """Wall time (s) and rows of the sweep into ``root/name``."""
    start = time.perf_counter()
    record = execute(plan, make_sweep_dir(root / name, plan.name), workers=workers)
    return time.perf_counter() - start, record["rows"]


def _metrics(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in row.items() if k not in ("run_dir", "seconds")} for row in rows]


def _seconds(rows: list[dict]) -> str:
    return " ".join(f"{row['seconds']:.1f}" for row in rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="4.5 s circles instead of 20 s")
    args = parser.parse_args()
    duration = 4.5 if args.quick else 20.0
    print(f"bench_sweep: python {platform.python_version()}, ray {package_version('ray')}, {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        scenario = root / "bench_sweep_circle.toml"
        scenario.write_text(SCENARIO)
        plan = plan_sweep(scenario, {"seed": list(range(CASES))}, [f"cases.*.duration={duration}"])
        print(f"{CASES} cases: circle_payload's ideal cases (rbfnn, no-nn, computed torque; {duration:g} s "
              f"circles), seeds 0-7")
        start = time.perf_counter()
        ray, _, _ = start_ray(WORKERS, None)             # the sweep command's own local Ray
        ray.get([ray.remote(num_cpus=1)(lambda: None).remote() for _ in range(WORKERS)])
        ray_start = time.perf_counter() - start
        on_ray, ray_rows = _timed_sweep(plan, root, "ray", WORKERS)
        trivial = ray.remote(num_cpus=1)(lambda: None)
        start = time.perf_counter()
        for _ in range(100):
            ray.get(trivial.remote())
        round_trip = (time.perf_counter() - start) / 100
        start = time.perf_counter()
        ray.shutdown()
        ray_stop = time.perf_counter() - start
        serial, serial_rows = _timed_sweep(plan, root, "serial", 0)    # after Ray: the driver idles while Ray runs
    assert _metrics(serial_rows) == _metrics(ray_rows), "serial and Ray rows differ"
    end_to_end = ray_start + on_ray + ray_stop
    overhead = (on_ray - serial / WORKERS) / CASES
    print(f"serial: {serial:.1f} s (cases {_seconds(serial_rows)} s)")
    print(f"ray ({WORKERS} workers): start {ray_start:.1f} s, sweep {on_ray:.1f} s, shutdown {ray_stop:.1f} s "
          f"(cases {_seconds(ray_rows)} s)")
    print(f"speed-up, sweep alone: {serial / on_ray:.2f}x (target >= 1.6x)")
    print(f"speed-up, with Ray's start and shutdown: {serial / end_to_end:.2f}x")
    print(f"ray overhead per case: {overhead:.2f} s (target < 0.5 s); trivial task round trip "
          f"{1e3 * round_trip:.1f} ms")
    print("rows: serial and Ray agree (metrics)")


if __name__ == "__main__":
    main()

"""Environment speed: ``env.step`` against a bare ``mujoco.mj_step`` on the same model and states.

Usage: python benchmarks/bench_envs.py [--steps N] [--repeats R] [--env ID ...] [--json FILE]
       [--wrappers] [--render [--frames F]] [--no-env-table]

For each registered environment (default arguments, ideal actuation), one run of a repeat is
``--steps`` control steps from ``reset(seed=0)`` with zero torque, timed three ways:

* ``env``: ``env.unwrapped.step(zero)`` in a plain loop (the environment's own cost);
* ``bare``: ``mujoco.mj_step(model, data)`` on the environment's own model and data after the
  same ``reset(seed=0)`` (ctrl stays 0): the same states as the env's run, step for step (the
  script checks that both runs end in the same state, bit for bit, or stops);
* ``gym.make``: the same as ``env`` through the wrappers of ``gym.make`` (order enforcing,
  the passive environment checker), what a user of ``gym.make(...)`` pays.

The three are interleaved (their order rotates from repeat to repeat, so a slow phase of a
shared machine hits each alike), ``--steps`` is capped at the episode's length (no reset
inside a timed run), and garbage collection stays on (it is part of what a step costs).
Reported per step: the best (min) and the median time of the ``--repeats`` runs, and the
ratio env / bare time both as the ratio of the best times and as the median of the
per-repeat ratios. Target for ``BaxterTrack-v0``: env step <= 1.5x a bare ``mj_step``.

``--wrappers`` adds a table of what the agent-side wrappers (:mod:`envs.wrappers`) cost per step
on top of ``gym.make`` (same env, same zero action, the same interleaving and end-state check),
in us and as a ratio to ``env.unwrapped.step``: ``NormalizedTorque`` (float32 actions), plus
gymnasium's ``FlattenObservation``, our ``FlatObservation`` (float64 and float32) and
``Float32Observation``. ``--render`` adds ms per frame of ``env.render()`` for both
``render_quality`` values at 84x84 and 480x640 (needs an OpenGL context: ``MUJOCO_GL=egl``,
the default here); the first frame (which makes the OpenGL context) is reported apart.
``--no-env-table`` skips the table above (for ``--wrappers`` / ``--render`` alone).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import mujoco
import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

import envs  # noqa: E402  (after MUJOCO_GL is set)

#: env.step / mj_step time that BaxterTrack-v0 must not exceed (issue 13).
TRACK_TARGET = 1.5


def _time_steps(step, argument, n_steps: int) -> float:
    """Seconds for ``n_steps`` calls ``step(argument)``."""
    start = time.perf_counter()
    for _ in range(n_steps):
        step(argument)
    return time.perf_counter() - start


def _time_bare(model: mujoco.MjModel, data: mujoco.MjData, n_steps: int) -> float:
    """Seconds for ``n_steps`` calls ``mujoco.mj_step(model, data)``."""
    mj_step = mujoco.mj_step
    start = time.perf_counter()
    for _ in range(n_steps):
        mj_step(model, data)
    return time.perf_counter() - start


def bench(env_id: str, n_steps: int, repeats: int, actuation: str = "ideal") -> dict:
    """Per-step times (s) of the three ways (see the module docstring) for ``env_id`` built with
    ``actuation`` (:mod:`envs.robot.actuation`; zero torque passes its command path unchanged,
    so the bare run still sees the same states, and the difference is the path's cost)."""
    import gymnasium as gym

    wrapped = gym.make(f"envs:{env_id}", actuation=actuation)
    env = wrapped.unwrapped
    model, data = env.model, env.data
    env.reset(seed=0)
    n_steps = max(1, min(n_steps, env.episode_steps))
    zero = np.zeros(7)
    times: dict[str, list[float]] = {"env": [], "bare": [], "gym.make": []}

    def state() -> bytes:
        return data.qpos.tobytes() + data.qvel.tobytes() + data.act.tobytes()

    def run(kind: str) -> bytes:
        if kind == "gym.make":
            wrapped.reset(seed=0)
            seconds = _time_steps(wrapped.step, zero, n_steps)
        elif kind == "env":
            env.reset(seed=0)
            seconds = _time_steps(env.step, zero, n_steps)
        else:
            env.reset(seed=0)
            seconds = _time_bare(model, data, n_steps)
        times[kind].append(seconds / n_steps)
        return state()

    kinds = list(times)
    for repeat in range(repeats):
        order = kinds[repeat % 3:] + kinds[:repeat % 3]
        ends = {kind: run(kind) for kind in order}
        if len(set(ends.values())) != 1:
            raise SystemExit(f"{env_id}: the env's and the bare mj_step's runs ended in different states")
    wrapped.close()
    per_repeat = np.array(times["env"]) / np.array(times["bare"])
    wrapped_ratio = np.array(times["gym.make"]) / np.array(times["bare"])
    best = {kind: float(np.min(values)) for kind, values in times.items()}
    median = {kind: float(np.median(values)) for kind, values in times.items()}
    return {"env": env_id, "actuation": actuation, "steps": n_steps, "repeats": repeats,
            "env_us_min": best["env"] * 1e6, "env_us_median": median["env"] * 1e6,
            "bare_us_min": best["bare"] * 1e6, "bare_us_median": median["bare"] * 1e6,
            "gym_make_us_min": best["gym.make"] * 1e6, "gym_make_us_median": median["gym.make"] * 1e6,
            "ratio_of_min": best["env"] / best["bare"], "ratio_median": float(np.median(per_repeat)),
            "gym_make_ratio_median": float(np.median(wrapped_ratio)),
            "real_time_factor": model.opt.timestep / best["env"],
            "bodies": int(model.nbody), "dofs": int(model.nv)}


#: The wrapper stacks of ``--wrappers``, outermost last: (label, [(wrapper, kwargs), ...]).
WRAPPER_STACKS = (
    ("NormalizedTorque", [("NormalizedTorque", {})]),
    ("NT + gym FlattenObservation", [("NormalizedTorque", {}), ("FlattenObservation", {})]),
    ("NT + FlatObservation", [("NormalizedTorque", {}), ("FlatObservation", {})]),
    ("NT + FlatObservation(f32)", [("NormalizedTorque", {}), ("FlatObservation", {"dtype": "float32"})]),
    ("NT + Float32Observation", [("NormalizedTorque", {}), ("Float32Observation", {})]),
)


def bench_wrappers(env_id: str, n_steps: int, repeats: int) -> dict:
    """Per-step times (s) of ``env.unwrapped.step``, of ``gym.make``'s env and of every stack of
    :data:`WRAPPER_STACKS` on top of it (one env shared by all; zero action: float64 zeros for
    the env, float32 zeros for the normalised ones), interleaved; every run from ``reset(seed=0)``
    must end in the same state."""
    import gymnasium as gym

    from envs import wrappers

    def build(stack: list) -> gym.Env:
        env = made
        for name, kwargs in stack:
            cls = gym.wrappers.FlattenObservation if name == "FlattenObservation" else getattr(wrappers, name)
            env = cls(env, **kwargs)
        return env

    made = gym.make(f"envs:{env_id}")
    env = made.unwrapped
    data = env.data
    env.reset(seed=0)
    n_steps = max(1, min(n_steps, env.episode_steps))
    zero64, zero32 = np.zeros(7), np.zeros(7, dtype=np.float32)
    ways = {"env": (env, zero64), "gym.make": (made, zero64)}
    ways.update({label: (build(stack), zero32) for label, stack in WRAPPER_STACKS})
    times: dict[str, list[float]] = {kind: [] for kind in ways}

    def run(kind: str) -> bytes:
        target, action = ways[kind]
        target.reset(seed=0)
        times[kind].append(_time_steps(target.step, action, n_steps) / n_steps)
        return data.qpos.tobytes() + data.qvel.tobytes() + data.act.tobytes()

    kinds = list(ways)
    for repeat in range(repeats):
        shift = repeat % len(kinds)
        ends = {kind: run(kind) for kind in kinds[shift:] + kinds[:shift]}
        if len(set(ends.values())) != 1:
            raise SystemExit(f"{env_id}: the wrapped runs ended in different states")
    made.close()
    raw = np.array(times["env"])
    return {"env": env_id, "steps": n_steps, "repeats": repeats,
            "ways": {kind: {"us_min": float(np.min(values)) * 1e6, "us_median": float(np.median(values)) * 1e6,
                            "ratio_of_min": float(np.min(values) / np.min(raw)),
                            "ratio_median": float(np.median(np.array(values) / raw))}
                     for kind, values in times.items()}}


def print_wrappers(rows: list[dict]) -> None:
    """The ``--wrappers`` table."""
    header = f"{'environment':<16} {'way':<28} {'us/step':>15} {'/ env.unwrapped.step':>21}"
    print(header)
    print(f"{'':<16} {'':<28} {'min  median':>15} {'min  median':>21}")
    print("-" * len(header))
    for row in rows:
        for kind, way in row["ways"].items():
            print(f"{row['env']:<16} {kind:<28} {way['us_min']:>7.2f} {way['us_median']:>7.2f} "
                  f"{way['ratio_of_min']:>13.2f} {way['ratio_median']:>7.2f}")
    print("NT = envs.wrappers.NormalizedTorque (float32 action); ratios: of the best runs ('min') and the "
          "median of the per-repeat ratios")


#: ``--render`` frame sizes (height, width) in pixels.
RENDER_SIZES = ((84, 84), (480, 640))


def bench_render(env_id: str, frames: int, repeats: int) -> list[dict]:
    """ms per ``env.render()`` frame for each ``render_quality`` and :data:`RENDER_SIZES` (one env
    each, after 100 zero-torque steps from ``reset(seed=0)``), interleaved over ``repeats`` runs of
    ``frames`` frames; the first frame (the OpenGL context's creation) apart. Also checks that the
    physics of every env is the same (the qualities' envs step alike)."""
    import time as clock

    import gymnasium as gym

    configs = [(quality, size) for size in RENDER_SIZES for quality in ("full", "fast")]
    made = {config: gym.make(f"envs:{env_id}", render_mode="rgb_array", render_size=config[1],
                             render_quality=config[0]) for config in configs}
    first: dict[tuple, float] = {}
    states = set()
    for config, env in made.items():
        env.reset(seed=0)
        for _ in range(100):
            env.step(np.zeros(7))
        start = clock.perf_counter()
        frame = env.render()
        first[config] = clock.perf_counter() - start
        if frame.shape != (*config[1], 3):
            raise SystemExit(f"{env_id} {config}: frame of shape {frame.shape}")
        data = env.unwrapped.data
        states.add(data.qpos.tobytes() + data.qvel.tobytes())
    if len(states) != 1:
        raise SystemExit(f"{env_id}: render_quality changed the physics")
    times: dict[tuple, list[float]] = {config: [] for config in configs}
    for repeat in range(repeats):
        shift = repeat % len(configs)
        for config in configs[shift:] + configs[:shift]:
            render = made[config].render
            start = clock.perf_counter()
            for _ in range(frames):
                render()
            times[config].append((clock.perf_counter() - start) / frames)
    for env in made.values():
        env.close()
    return [{"env": env_id, "quality": quality, "height": size[0], "width": size[1], "frames": frames,
             "repeats": repeats, "first_ms": first[(quality, size)] * 1e3,
             "ms_min": float(np.min(times[(quality, size)])) * 1e3,
             "ms_median": float(np.median(times[(quality, size)])) * 1e3}
            for quality, size in configs]


def print_render(rows: list[dict]) -> None:
    """The ``--render`` table."""
    header = f"{'environment':<16} {'quality':<8} {'size':>9} {'ms/frame':>15} {'first frame ms':>15}"
    print(header)
    print(f"{'':<16} {'':<8} {'':>9} {'min  median':>15}")
    print("-" * len(header))
    for row in rows:
        print(f"{row['env']:<16} {row['quality']:<8} {row['height']:>4}x{row['width']:<4} "
              f"{row['ms_min']:>7.1f} {row['ms_median']:>7.1f} {row['first_ms']:>15.0f}")
    print(f"MUJOCO_GL={os.environ.get('MUJOCO_GL')}; first frame: the renderer's creation (OpenGL context, "
          f"shadow maps) and one frame")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000, help="control steps per timed run (default 5000)")
    parser.add_argument("--repeats", type=int, default=7, help="interleaved runs of each way (default 7)")
    parser.add_argument("--env", nargs="+", default=sorted(envs.ENVIRONMENTS), choices=sorted(envs.ENVIRONMENTS),
                        help="environments (default: all registered)")
    parser.add_argument("--actuation", nargs="+", default=["ideal", "baxter"], choices=["ideal", "baxter"],
                        help="actuation presets to time (default: both; the target is for ideal)")
    parser.add_argument("--json", default=None, help="also write every number to this file")
    parser.add_argument("--wrappers", action="store_true",
                        help="also time the envs.wrappers stacks per step (ideal actuation)")
    parser.add_argument("--render", action="store_true",
                        help="also time env.render() per frame for render_quality 'full' and 'fast' (needs EGL)")
    parser.add_argument("--frames", type=int, default=10, help="frames per timed --render run (default 10)")
    parser.add_argument("--no-env-table", action="store_true", help="skip the env / bare mj_step table")
    args = parser.parse_args()
    print(f"python {platform.python_version()}, mujoco {mujoco.__version__}, numpy {np.__version__}, "
          f"{os.cpu_count()} cores, loadavg {tuple(round(x, 2) for x in os.getloadavg())}")
    results: dict[str, list] = {}
    if not args.no_env_table:
        results["envs"] = _env_table(args)
    if args.wrappers:
        results["wrappers"] = [bench_wrappers(env_id, args.steps, args.repeats) for env_id in args.env]
        print_wrappers(results["wrappers"])
    if args.render:
        results["render"] = [row for env_id in args.env
                             for row in bench_render(env_id, max(1, args.frames), max(1, min(args.repeats, 5)))]
        print_render(results["render"])
    if args.json:
        with open(args.json, "w") as handle:
            # the env table alone keeps the file's old form (a list of rows)
            json.dump(results["envs"] if list(results) == ["envs"] else results, handle, indent=2)


def _env_table(args: argparse.Namespace) -> list[dict]:
    """Time and print the env / bare ``mj_step`` table (the script's original output)."""
    rows = [bench(env_id, args.steps, args.repeats, actuation) for actuation in args.actuation
            for env_id in args.env]
    header = (f"{'environment':<16} {'actuation':<9} {'env us/step':>15} {'bare us/step':>15} {'env/bare':>13} "
              f"{'gym.make/bare':>13} {'x real time':>11} {'nv':>4}")
    print(header)
    print(f"{'':<16} {'':<9} {'min  median':>15} {'min  median':>15} {'min  median':>13} {'median':>13}")
    print("-" * len(header))
    for row in rows:
        print(f"{row['env']:<16} {row['actuation']:<9} {row['env_us_min']:>7.2f} {row['env_us_median']:>7.2f} "
              f"{row['bare_us_min']:>7.2f} {row['bare_us_median']:>7.2f} "
              f"{row['ratio_of_min']:>6.2f} {row['ratio_median']:>6.2f} {row['gym_make_ratio_median']:>13.2f} "
              f"{row['real_time_factor']:>10.1f}x {row['dofs']:>4}")
    print(f"env/bare = env.unwrapped.step time / bare mj_step time on the same states ('min': of the best "
          f"runs; 'median': of the per-repeat ratios); target <= {TRACK_TARGET} for BaxterTrack-v0 (ideal)")
    return rows


if __name__ == "__main__":
    main()

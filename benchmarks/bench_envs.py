"""Environment speed: ``env.step`` against a bare ``mujoco.mj_step`` on the same model and states.

Usage: python benchmarks/bench_envs.py [--steps N] [--repeats R] [--env ID ...] [--json FILE]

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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000, help="control steps per timed run (default 5000)")
    parser.add_argument("--repeats", type=int, default=7, help="interleaved runs of each way (default 7)")
    parser.add_argument("--env", nargs="+", default=sorted(envs.ENVIRONMENTS), choices=sorted(envs.ENVIRONMENTS),
                        help="environments (default: all registered)")
    parser.add_argument("--actuation", nargs="+", default=["ideal", "baxter"], choices=["ideal", "baxter"],
                        help="actuation presets to time (default: both; the target is for ideal)")
    parser.add_argument("--json", default=None, help="also write every number to this file")
    args = parser.parse_args()
    print(f"python {platform.python_version()}, mujoco {mujoco.__version__}, numpy {np.__version__}, "
          f"{os.cpu_count()} cores, loadavg {tuple(round(x, 2) for x in os.getloadavg())}")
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
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(rows, handle, indent=2)


if __name__ == "__main__":
    main()

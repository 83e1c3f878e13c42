"""Environment speed: env.step against bare ``mujoco.mj_step`` on the same compiled model.

Usage: python benchmarks/bench_envs.py [--steps N] [--json FILE]

For each registered environment, measures steps per second of
``env.unwrapped.step(zero torque)`` and of ``mujoco.mj_step(model, data)`` on the
environment's own model and data, in the same run, and prints the overhead
ratio (env time - bare time) / bare time (target for BaxterTrack-v0: <= 2).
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


def _rate(function, n_steps: int, repeats: int) -> float:
    """Best steps/s of ``repeats`` runs of ``n_steps`` calls."""
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(n_steps):
            function()
        best = min(best, time.perf_counter() - start)
    return n_steps / best


def bench(env_id: str, n_steps: int, repeats: int) -> dict:
    import gymnasium as gym

    env = gym.make(f"envs:{env_id}").unwrapped
    env.reset(seed=0)
    zero = np.zeros(7)
    steps_left = [env.reference.n_steps]

    def env_step() -> None:
        _, _, terminated, truncated, _ = env.step(zero)
        steps_left[0] -= 1
        if terminated or truncated:
            env.reset(seed=0)

    env_rate = _rate(env_step, n_steps, repeats)
    env.reset(seed=0)
    model, data = env.model, env.data
    bare_rate = _rate(lambda: mujoco.mj_step(model, data), n_steps, repeats)
    env.close()
    overhead = (1.0 / env_rate - 1.0 / bare_rate) * bare_rate
    return {"env": env_id, "env_steps_per_s": env_rate, "bare_steps_per_s": bare_rate,
            "overhead_ratio": overhead, "real_time_factor": env_rate * model.opt.timestep,
            "bodies": int(model.nbody), "dofs": int(model.nv)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    print(f"python {platform.python_version()}, mujoco {mujoco.__version__}, "
          f"{os.cpu_count()} cores, loadavg {os.getloadavg()}")
    rows = [bench(env_id, args.steps, args.repeats) for env_id in sorted(envs.ENVIRONMENTS)]
    header = (f"{'environment':<18} {'env steps/s':>12} {'bare mj_step/s':>15} {'overhead':>9} "
              f"{'x real time':>11} {'nv':>4}")
    print(header)
    print("-" * len(header))
    for row in rows:
        print(f"{row['env']:<18} {row['env_steps_per_s']:>12.0f} {row['bare_steps_per_s']:>15.0f} "
              f"{row['overhead_ratio']:>8.2f}x {row['real_time_factor']:>10.1f}x {row['dofs']:>4}")
    print("overhead = (env step time - bare mj_step time) / bare mj_step time; target <= 2 for BaxterTrack-v0")
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(rows, handle, indent=2)


if __name__ == "__main__":
    main()

"""A small RL result: PPO from scratch, residual PPO and reference PPO against the adaptive controller alone.

Usage: python benchmarks/bench_rl.py [--timesteps N] [--eval-episodes E] [--workers W] [--seed S] [--json FILE]

The task (one where learning can matter): ``BaxterPour-v0`` with the cup moved at every reset
uniformly within +-6 cm of the demonstrated cup (``cup_range=0.06``; its inner half width is
5.5 cm), 8 spheres, the agent acting at 20 Hz (``control_timestep=0.05``: 116 steps an episode).
The default reference pours where the demonstrations poured, so the controller alone spills
whenever the cup is far from there; the cup's position is in the observation
(``obs["task"][3:6]``). Four ways, each scored on the same ``--eval-episodes`` held-out cups
(reset seeds 10,000 + i), deterministic policies:

* ``controller``: the adaptive neural controller alone (``action_mode="reference"``, offset 0);
* ``ppo-torque``: PPO from scratch on joint torques (``action_mode="torque"``,
  :class:`envs.wrappers.NormalizedTorque`);
* ``ppo-residual``: PPO adding a torque to the controller's (``action_mode="residual"``,
  ``residual_fraction=0.1``: at most 10 % of each effort limit);
* ``ppo-reference``: PPO shifting the reference the controller tracks (``action_mode="reference"``,
  joint offsets within +-0.1 rad).

Procedure (not tuned to this task): stable-baselines3's PPO with its default hyper-parameters
(learning rate 3e-4, 2048 steps per update, batch 64, 10 epochs, gamma 0.99: a 5 s horizon at
20 Hz, about one episode), observations flattened to float32 (:class:`envs.wrappers.FlatObservation`)
and normalised with ``VecNormalize`` (observations and rewards, the SB3 zoo's convention for
MuJoCo tasks), one environment, ``--timesteps`` agent steps each. The ways run in parallel
worker processes (``--workers``, default 2), each with one torch thread. Reported: the mean
poured and spilled shares and return over the held-out cups, the share of cups with
``is_success`` (90 % poured) at the end, and the training time.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

#: The task of every way (module docstring).
TASK_KWARGS = {"n_spheres": 8, "cup_range": 0.06, "control_timestep": 0.05}
#: How each way builds its environment.
WAYS = {
    "controller": {"action_mode": "reference"},
    "ppo-torque": {"action_mode": "torque"},
    "ppo-residual": {"action_mode": "residual", "residual_fraction": 0.1},
    "ppo-reference": {"action_mode": "reference", "reference_range": 0.1},
}
#: Reset seed of the first held-out cup.
EVAL_SEED = 10_000


def _make(way: str):
    import gymnasium as gym

    import envs  # noqa: F401  (registers the environments)
    from envs.wrappers import FlatObservation, NormalizedTorque

    return FlatObservation(NormalizedTorque(gym.make("envs:BaxterPour-v0", **TASK_KWARGS, **WAYS[way])),
                           dtype="float32")


def _evaluate(env, policy, episodes: int) -> dict[str, float]:
    """Mean poured / spilled share, return and success over the held-out cups."""
    poured, spilled, returns, success = [], [], [], []
    for episode in range(episodes):
        obs, _ = env.reset(seed=EVAL_SEED + episode)
        total = 0.0
        while True:
            obs, reward, terminated, truncated, info = env.step(policy(obs))
            total += float(reward)
            if terminated or truncated:
                break
        poured.append(info["poured"])
        spilled.append(info["spilled"])
        returns.append(total)
        success.append(bool(info["is_success"]))
    return {"poured": float(np.mean(poured)), "spilled": float(np.mean(spilled)),
            "return": float(np.mean(returns)), "success": float(np.mean(success)),
            "poured_per_cup": [float(p) for p in poured]}


def run_way(way: str, timesteps: int, eval_episodes: int, seed: int) -> dict:
    """Train (PPO ways) and evaluate one way; returns its row."""
    import torch

    torch.set_num_threads(1)
    env = _make(way)
    start = time.perf_counter()
    if way == "controller":
        zero = np.zeros(7, dtype=np.float32)
        scores = _evaluate(env, lambda obs: zero, eval_episodes)
        return {"way": way, "train_s": 0.0, "timesteps": 0, **scores}
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    venv = VecNormalize(DummyVecEnv([lambda: _make(way)]), norm_obs=True, norm_reward=True)
    venv.seed(seed)
    model = PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=0)
    model.learn(total_timesteps=timesteps)
    train_s = time.perf_counter() - start
    venv.training = False

    def policy(obs: np.ndarray) -> np.ndarray:
        action, _ = model.predict(venv.normalize_obs(obs[None]), deterministic=True)
        return action[0]

    scores = _evaluate(env, policy, eval_episodes)
    return {"way": way, "train_s": train_s, "timesteps": int(model.num_timesteps), **scores}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=20_000, help="agent steps of training per PPO way")
    parser.add_argument("--eval-episodes", type=int, default=20, help="held-out cups (default 20)")
    parser.add_argument("--workers", type=int, default=2, help="parallel processes (default 2)")
    parser.add_argument("--seed", type=int, default=0, help="PPO seed (default 0)")
    parser.add_argument("--ways", nargs="+", default=list(WAYS), choices=list(WAYS))
    parser.add_argument("--json", default=None, help="also write every number to this file")
    args = parser.parse_args()
    print(f"python {platform.python_version()}, {os.cpu_count()} cores, loadavg "
          f"{tuple(round(x, 2) for x in os.getloadavg())}; BaxterPour-v0 {TASK_KWARGS}; "
          f"{args.timesteps} training steps per PPO way, {args.eval_episodes} held-out cups")
    with ProcessPoolExecutor(max_workers=max(args.workers, 1)) as pool:
        futures = [pool.submit(run_way, way, args.timesteps, args.eval_episodes, args.seed) for way in args.ways]
        rows = [future.result() for future in futures]
    header = f"{'way':<15} {'train s':>8} {'poured':>7} {'spilled':>8} {'return':>8} {'success':>8}"
    print(header)
    print("-" * len(header))
    for row in rows:
        print(f"{row['way']:<15} {row['train_s']:>8.0f} {row['poured']:>7.2f} {row['spilled']:>8.2f} "
              f"{row['return']:>8.1f} {row['success']:>8.2f}")
    print("poured / spilled: mean shares of the spheres at the end; return: mean episode return; success: "
          "share of held-out cups with 90 % poured")
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(rows, handle, indent=2)


if __name__ == "__main__":
    main()

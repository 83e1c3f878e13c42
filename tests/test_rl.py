"""The environments work with stable-baselines3 (installed by the ``rl`` extra, which CI installs)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import envs  # noqa: F401  (registers the environments)
from envs.wrappers import NormalizedTorque


def _agent_env(env_id: str = "BaxterTrack-v0", **kwargs) -> gym.Env:
    return gym.wrappers.FlattenObservation(NormalizedTorque(gym.make(f"envs:{env_id}", **kwargs)))


def test_stable_baselines3_env_checker_passes_on_the_flattened_env():
    env = _agent_env(duration=0.5)
    sb3_check_env(env, warn=True)
    env.close()


def test_ppo_runs_1000_steps():
    env = _agent_env(duration=0.5)
    model = PPO("MlpPolicy", env, n_steps=256, batch_size=64, n_epochs=1, seed=0, device="cpu",
                policy_kwargs={"net_arch": [32, 32]})
    model.learn(total_timesteps=1000)
    assert model.num_timesteps >= 1000
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (7,) and np.all(np.abs(action) <= 1.0)
    env.close()

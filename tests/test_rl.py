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


def test_ppo_learns_on_the_residual_and_reference_modes_without_error():
    """A residual and a reference agent through the same wrappers (1,000 steps each, 100 Hz)."""
    from envs.wrappers import FlatObservation

    for kwargs in ({"action_mode": "residual", "residual_fraction": 0.1},
                   {"action_mode": "reference", "reference_range": 0.05}):
        env = FlatObservation(NormalizedTorque(gym.make("envs:BaxterTrack-v0", duration=0.5,
                                                        control_timestep=0.01, **kwargs)), dtype="float32")
        sb3_check_env(env, warn=True)
        model = PPO("MlpPolicy", env, n_steps=250, batch_size=50, n_epochs=1, seed=0, device="cpu",
                    policy_kwargs={"net_arch": [16, 16]})
        model.learn(total_timesteps=1000)
        obs, _ = env.reset(seed=0)
        action, _ = model.predict(obs, deterministic=True)
        assert action.shape == (7,) and np.all(np.abs(action) <= 1.0)
        env.close()


def test_the_issue_s_newcomer_line_checks_and_trains():
    """Issue 14's "done when": the residual pour at 100 Hz through SB3's checker and 300 PPO steps."""
    from envs.wrappers import FlatObservation

    pour = gym.make("envs:BaxterPour-v0", control_timestep=0.01, action_mode="residual", n_spheres=4,
                    duration=0.5, settle_time=0.1)
    env = FlatObservation(NormalizedTorque(pour), dtype="float32")
    sb3_check_env(env, warn=True)
    model = PPO("MlpPolicy", env, n_steps=100, batch_size=50, n_epochs=1, seed=0, device="cpu",
                policy_kwargs={"net_arch": [16, 16]})
    model.learn(total_timesteps=300)
    _, _, _, _, info = env.step(env.action_space.sample())
    assert {"poured", "spilled", "over_cup", "tilted", "is_success"} <= set(info)
    env.close()

"""Wrappers for agents that expect normalised actions."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class NormalizedTorque(gym.ActionWrapper):
    """Rescale the action from [-1, 1]^7 to joint torques in N·m: tau = a * effort_limit.

    For RL agents (e.g. stable-baselines3's PPO), which assume a symmetric unit box.
    Actions outside [-1, 1] are clipped. ``wrapper.torque(a)`` gives the torque
    an action stands for.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        box = env.action_space
        if not isinstance(box, spaces.Box) or not np.allclose(box.low, -box.high):
            raise ValueError("NormalizedTorque needs a symmetric Box action space")
        self._scale = box.high.astype(float)
        self.action_space = spaces.Box(-1.0, 1.0, box.shape, dtype=np.float32)

    def action(self, action: np.ndarray) -> np.ndarray:
        return self.torque(action)

    def torque(self, action: np.ndarray) -> np.ndarray:
        """Torque (N·m, (7,)) for a normalised action (7,)."""
        return np.clip(np.asarray(action, dtype=float), -1.0, 1.0) * self._scale

"""A simple model-based joint tracker, used to replay demonstrations in the environments.

Not the paper's controller (that is :mod:`dmp_pipeline.control`): a PD law on the
joint error plus the model's gravity torque for the arm *and* whatever it holds
(an oracle: it reads the true payload), so demonstrations and references can be
checked in simulation independently of the adaptive controller.

tau = G_held(q) + Kp (q_ref - q) + Kd (qd_ref - qd) + M(q) qdd_ref    [N·m]

where G_held is the gravity torque not covered by the built-in compensation
(:meth:`envs.robot.BaxterPhysics.holding_torque`).
"""

from __future__ import annotations

import mujoco
import numpy as np

from .robot import BaxterPhysics

# Stiff enough that replayed demonstrations stay within ~15 mrad (measured on the pouring
# demos), scaled down towards the light wrist (w0..w2 effort limit 15 N·m, link inertia
# ~10x smaller) so the 1 ms Euler-like step stays well damped.
DEFAULT_KP = (400.0, 400.0, 300.0, 300.0, 80.0, 80.0, 40.0)   # N·m/rad
DEFAULT_KD = (40.0, 40.0, 30.0, 30.0, 6.0, 6.0, 3.0)          # N·m·s/rad


class ReplayController:
    """PD + gravity + inertial feed-forward tracker reading the true model.

    Parameters
    ----------
    physics : BaxterPhysics
        The environment's physics (``env.unwrapped.physics``).
    kp, kd : sequences of 7 floats
        Joint stiffness (N·m/rad) and damping (N·m·s/rad).
    """

    def __init__(self, physics: BaxterPhysics, kp=DEFAULT_KP, kd=DEFAULT_KD) -> None:
        self.physics = physics
        self.kp = np.asarray(kp, dtype=float)
        self.kd = np.asarray(kd, dtype=float)
        self._mass = np.zeros((physics.model.nv, physics.model.nv))
        self._dof = physics.handles.dof_adr

    def step(self, obs: dict) -> np.ndarray:
        """Torque (7,) N·m for the environment observation ``obs``."""
        q, qd = obs["qpos"], obs["qvel"]
        gravity = self.physics.holding_torque(q)
        mujoco.mj_fullM(self.physics.model, self.physics.data, self._mass)
        inertia = self._mass[np.ix_(self._dof, self._dof)]
        return (gravity + self.kp * (obs["q_ref"] - q) + self.kd * (obs["qd_ref"] - qd)
                + inertia @ obs["qdd_ref"])


def replay(env, reference, *, seed: int = 0, options: dict | None = None) -> tuple[dict, list]:
    """Run one episode of ``env`` tracking ``reference`` with :class:`ReplayController`.

    Returns the final ``info`` and the list of observed joint errors (max |q - q_ref|, rad).
    """
    obs, info = env.reset(seed=seed, options={**(options or {}), "reference": reference})
    controller = ReplayController(env.unwrapped.physics)
    errors = []
    while True:
        obs, _, terminated, truncated, info = env.step(controller.step(obs))
        errors.append(float(np.abs(obs["q_ref"] - obs["qpos"]).max()))
        if terminated or truncated:
            return info, errors

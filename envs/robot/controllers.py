"""Baxter's controllers: the arm as a :class:`~dmp_pipeline.control.robot.RobotDescription`,
our gains for it, and one-call constructors of the controllers of
:mod:`dmp_pipeline.control` (the maths layer knows no robot; this module supplies Baxter).

Gains (the paper gives none; chosen a priori from the closed-loop analysis below, then
checked, unchanged, on payloads 0-2 kg and five seeds; never tuned to one payload):

* Near ``e = 0`` (``sigma = 1``: ``L'(0) = 2``) the law of eq. (36) is a PD loop with
  stiffness ``2 k1 k2 + 4 k_b / delta^2`` (2,500 N·m/rad from the barrier alone at
  ``delta_inf = 0.04`` rad, with ``k_b = 1`` read in radians: our reading of the paper) and
  damping ``k2``. ``k1 = 5`` 1/s gives the position loop a 0.1 s time constant
  (``e_dot = -2 k1 e`` once ``theta_dot = v_d``).
* ``k2`` sets the velocity loop ``M e_v_dot = -k2 e_v``. Baxter's joint inertias along the
  circle (MuJoCo, with armature) are 0.9-3.0 kg·m² on s0-e1, ~0.2 on w0 and w1 and 0.011 on
  w2. ``k2 = 20`` N·m·s/rad on s0-e1 and 2 on w0-w2 give time constants ``I / k2`` of
  45-150 ms (w2: 5.5 ms) and keep the explicit 1 kHz velocity loop well damped on the
  lightest joint (``1 - k2 dt / I = 0.82`` on w2; 20 on the wrist gives 1 - 1.8).
* The learning rates and sigma-modification are :class:`dmp_pipeline.control.NetworkConfig`'s
  defaults (``Gamma_G = Gamma_r = 20``, ``Gamma_M = Gamma_C = 2``, ``rho = 1e-3``): G-hat and
  r-hat act like an integral term ``~2 k1 Gamma |S|^2`` on the position error
  (``|S_G|^2 = 4.6-4.9`` along the circle), so the learned compensation settles within 1-2 s,
  inside the first 4 s period. The M and C inputs are multiplied by ``v_d_dot`` and ``v_d``
  (~1), so they get a tenth of the rate. ``rho`` bounds the weights with a forgetting time
  ``1 / (Gamma rho)`` of 50 s (G, r) and 500 s (M, C), longer than an episode.

These hold in an idealised simulator (torque applied in the same 1 ms step, exact state):
the real arm's series-elastic joints cannot render a 2,500 N·m/rad loop.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from dmp_pipeline.control import (
    AdaptiveNeuralController,
    ComputedTorqueController,
    ControllerGains,
    RobotDescription,
)
from dmp_pipeline.errors import InvalidInputError

from .baxter import ARM_JOINTS, JOINT_NAMES, BaxterConfig, build_model

#: Our k2 for Baxter's left arm (N·m·s/rad): shoulder and elbow joints, then the wrist.
BAXTER_K2 = (20.0, 20.0, 20.0, 20.0, 2.0, 2.0, 2.0)
#: The controllers :func:`make_controller` builds by name.
CONTROLLERS = ("rbfnn", "no-nn", "computed-torque")


def baxter_description(config: BaxterConfig | None = None) -> RobotDescription:
    """Baxter's left arm: joint names, limits and effort limits (``config``'s s1 limit)."""
    config = config or BaxterConfig()
    return RobotDescription(
        joint_names=tuple(JOINT_NAMES),
        joint_limits=np.array([[j.lower, j.upper] for j in ARM_JOINTS]),
        velocity_limits=np.array([j.velocity for j in ARM_JOINTS]),
        effort_limits=np.array(config.effort_limits),
        name="baxter-left",
    )


def baxter_gains() -> ControllerGains:
    """Our gains for Baxter's left arm (see the module docstring for the procedure)."""
    return ControllerGains(k1=5.0, k2=BAXTER_K2)


def baxter_controller(dt: float = 0.001, **options: Any) -> AdaptiveNeuralController:
    """The adaptive neural controller for Baxter's left arm at control step ``dt`` (s): the
    paper's network sizes (3 nodes per dimension, N = 2187) and envelope, :func:`baxter_gains`.

    ``options`` override any :class:`~dmp_pipeline.control.AdaptiveNeuralController`
    parameter (e.g. ``torque_limits`` from an environment's action space, ``learning=False``).
    """
    options.setdefault("gains", baxter_gains())
    return AdaptiveNeuralController.from_robot(baxter_description(), dt, **options)


def baxter_computed_torque(dt: float = 0.001, config: BaxterConfig | None = None,
                           **options: Any) -> ComputedTorqueController:
    """The computed-torque baseline on the payload-free Baxter model (``config``: the
    environment's :class:`~envs.robot.BaxterConfig`, whose payload is set to 0)."""
    base = config if config is not None else BaxterConfig()
    nominal = dataclasses.replace(base, payload_mass=0.0, timestep=dt)
    options.setdefault("torque_limits", np.array(nominal.effort_limits))
    return ComputedTorqueController(build_model(nominal), joint_names=JOINT_NAMES, **options)


def make_controller(name: str, *, dt: float = 0.001, torque_limits: np.ndarray | None = None,
                    config: BaxterConfig | None = None,
                    **options: Any) -> AdaptiveNeuralController | ComputedTorqueController:
    """One of :data:`CONTROLLERS` for Baxter's left arm.

    ``"rbfnn"``: :func:`baxter_controller`; ``"no-nn"``: the same with ``learning=False``;
    ``"computed-torque"``: :func:`baxter_computed_torque` (``config`` is the environment's
    :class:`~envs.robot.BaxterConfig`). ``options`` go to the constructor.
    """
    if name not in CONTROLLERS:
        raise InvalidInputError(f"controller must be one of {', '.join(CONTROLLERS)}, got {name!r}")
    if torque_limits is not None:
        options["torque_limits"] = np.asarray(torque_limits, dtype=float)
    if name == "computed-torque":
        return baxter_computed_torque(dt, config, **options)
    if name == "no-nn":
        options["learning"] = False
    return baxter_controller(dt, **options)
